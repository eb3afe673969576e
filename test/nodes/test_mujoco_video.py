"""The demo's video (zmp_balance.tooling.video): the MJCF posed from joint states is what the
picture shows (a forward lean moves the upper body to the right of the picture, x forward),
markers land where the ZMP is, and the GIF/MP4 writers keep every frame."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # before MuJoCo is imported
pytest.importorskip("mujoco")

from zmp_balance.params import PlantConfig
from zmp_balance.plants.mujoco import robot_mjcf
from zmp_balance.tooling import video

CONFIG = PlantConfig.from_parameters({"engine": "mujoco"})
SIZE = {"height": 120, "width": 160}


def frames_at(poses, **kw):
    times = np.arange(len(poses), dtype=float)
    try:
        return video.render_frames(robot_mjcf(CONFIG), CONFIG.joint_names, times,
                                   np.asarray(poses, dtype=float), times, **SIZE, **kw)
    except video.NoRenderingError as error:
        pytest.skip(f"no offscreen OpenGL here: {error}")


def centroid_x(frame: np.ndarray, rows: slice) -> float:
    """Mean column of the pixels that differ from the empty scene's (the robot)."""
    mask = np.any(frame[rows].astype(int) != frame[rows][:, :1].astype(int), axis=2)
    return float(np.nonzero(mask)[1].mean())


def test_a_forward_lean_moves_the_upper_body_to_the_right_of_the_picture():
    upright, forward, back = frames_at([[0.0, 0.0], [0.3, 0.0], [-0.3, 0.0]])
    top = slice(0, SIZE["height"] // 3)  # the upper body and m2
    assert centroid_x(forward, top) > centroid_x(upright, top) + 5
    assert centroid_x(back, top) < centroid_x(upright, top) - 5
    # Same mirror symmetry both ways (the camera looks along +y at the ankle's plane).
    mid = centroid_x(upright, top)
    assert abs((centroid_x(forward, top) - mid) + (centroid_x(back, top) - mid)) < 3


def test_the_zmp_marker_follows_its_series():
    red = (1.0, 0.0, 0.0, 1.0)
    series = (np.array([0.0, 1.0]), np.array([-0.05, 0.2]))
    heel, toe = frames_at([[0.0, 0.0], [0.0, 0.0]], markers=[(*series, red)])

    def red_x(frame):
        r, g, b = (frame[..., k].astype(int) for k in range(3))
        cols = np.nonzero((r > 120) & (g < 60) & (b < 60))[1]
        assert cols.size, "the marker must be visible"
        return cols.mean()

    assert red_x(toe) > red_x(heel) + 5  # 0.25 m further forward: to the right


def test_gif_and_mp4_keep_every_frame(tmp_path):
    from PIL import Image

    frames = frames_at([[0.0, 0.0], [0.1, -0.2], [0.2, -0.4]])
    path = video.write_video(frames, tmp_path / "robot", fps=10.0)
    assert path.exists() and path.stat().st_size > 0
    if path.suffix == ".gif":
        with Image.open(path) as gif:
            assert gif.n_frames == 3
    else:
        import imageio.v2 as imageio

        assert len(imageio.mimread(path)) == 3
    png = video.save_png(frames[1], tmp_path / "still.png")
    with Image.open(png) as still:
        assert still.size == (SIZE["width"], SIZE["height"])
