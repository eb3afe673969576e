"""The demo's video (zmp_balance.tooling.video): the MJCF posed from joint states is what the
picture shows (a forward lean moves the upper body to the right of the picture, x forward),
markers land where the ZMP is, and the GIF/MP4 writers keep every frame.

MuJoCo picks its OpenGL backend once, when first imported, and other tests of the run import
it without MUJOCO_GL; so the frames are rendered in a child process with MUJOCO_GL=egl."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

REPO = Path(__file__).resolve().parents[2]
HEIGHT, WIDTH = 120, 160
RED = (1.0, 0.0, 0.0, 1.0)


POSES = [[0.0, 0.0], [0.3, 0.0], [-0.3, 0.0], [0.0, 0.0], [0.0, 0.0]]
"""Frames 0-2: upright, leaning forward, back; 3-4: upright with the marker at heel, toe."""
MARKER = ([3.0, 4.0], [-0.05, 0.2], RED)


@pytest.fixture(scope="module")
def frames(tmp_path_factory) -> np.ndarray:
    return render(tmp_path_factory.mktemp("video"), POSES, [MARKER])


def render(tmp_path: Path, poses, markers=()) -> np.ndarray:
    """Frames (one per pose, at t = 0, 1, ...) rendered by a child with MUJOCO_GL=egl."""
    out = tmp_path / "frames.npy"
    script = textwrap.dedent(f"""
        import numpy as np
        from zmp_balance.config import plant_config
        from zmp_balance.plants.mujoco import robot_mjcf
        from zmp_balance.tooling import video
        config = plant_config({{"engine": "mujoco"}})
        poses = np.asarray({list(map(list, poses))!r}, dtype=float)
        times = np.arange(len(poses), dtype=float)
        markers = [(np.asarray(t), np.asarray(x), c) for t, x, c in {list(markers)!r}]
        try:
            frames = video.render_frames(robot_mjcf(config), config.joint_names, times, poses,
                                         times, markers=markers, height={HEIGHT},
                                         width={WIDTH})
        except video.NoRenderingError as error:
            print("NO-GL", error)
            raise SystemExit(0)
        np.save({str(out)!r}, np.asarray(frames))
    """)
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(REPO)}
    child = subprocess.run([sys.executable, "-c", script], env=env, cwd=tmp_path,
                           capture_output=True, text=True, timeout=60)
    assert child.returncode == 0, child.stderr[-2000:]
    if "NO-GL" in child.stdout:
        pytest.skip(f"no offscreen OpenGL here: {child.stdout.strip()}")
    return np.load(out)


def centroid_x(frame: np.ndarray, rows: slice) -> float:
    """Mean column of the pixels that differ from the row's first (background) pixel."""
    mask = np.any(frame[rows].astype(int) != frame[rows][:, :1].astype(int), axis=2)
    return float(np.nonzero(mask)[1].mean())


def test_a_forward_lean_moves_the_upper_body_to_the_right_of_the_picture(frames):
    upright, forward, back = frames[:3]
    top = slice(0, HEIGHT // 3)  # the upper body and m2
    mid = centroid_x(upright, top)
    assert centroid_x(forward, top) > mid + 5
    assert centroid_x(back, top) < mid - 5
    # Mirror symmetric both ways: the camera looks along +y at the ankle's plane.
    assert abs((centroid_x(forward, top) - mid) + (centroid_x(back, top) - mid)) < 3


def test_the_zmp_marker_follows_its_series(frames):
    heel, toe = frames[3:5]

    def red_x(frame):
        r, g, b = (frame[..., k].astype(int) for k in range(3))
        cols = np.nonzero((r > 120) & (g < 60) & (b < 60))[1]
        assert cols.size, "the marker must be visible"
        return cols.mean()

    assert red_x(toe) > red_x(heel) + 5  # 0.25 m further forward: to the right


def test_gif_and_mp4_keep_every_frame(frames, tmp_path):
    from PIL import Image

    from zmp_balance.tooling import video

    path = video.write_video(list(frames[:3]), tmp_path / "robot", fps=10.0)
    assert path.exists() and path.stat().st_size > 0
    if path.suffix == ".gif":
        with Image.open(path) as gif:
            assert gif.n_frames == 3
    else:
        import imageio.v2 as imageio

        assert len(imageio.mimread(path)) == 3
    png = video.save_png(frames[1], tmp_path / "still.png")
    with Image.open(png) as still:
        assert still.size == (WIDTH, HEIGHT)
