"""A video of a recorded run (ROS-free): the robot's MJCF posed from joint states, rendered
offscreen by MuJoCo.

:func:`render_frames` poses the model at each frame time (the recorded joint angles, linearly
interpolated; the foot's free joint from recorded foot poses when there are any, else where
the model puts it) and renders it with ``mujoco.Renderer`` from a camera on the robot's right
side (looking along +y: x forward to the right of the picture, z up). :func:`write_video`
writes an MP4 when imageio with its ffmpeg plugin is importable, else an animated GIF with
Pillow. Offscreen rendering needs an OpenGL context: ``MUJOCO_GL=egl`` (set by the caller
before MuJoCo is first imported) or osmesa; :func:`render_frames` raises
:class:`NoRenderingError` with the reason in one line when there is none.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["NoRenderingError", "frame_times", "render_frames", "save_png", "write_video"]


class NoRenderingError(RuntimeError):
    """No OpenGL context for offscreen rendering (or no MuJoCo): no video."""


def frame_times(t_start: float, t_end: float, fps: float) -> np.ndarray:
    """Frame instants from ``t_start`` to ``t_end`` [s] at ``fps``."""
    count = max(1, int(np.floor((t_end - t_start) * fps)) + 1)
    return t_start + np.arange(count) / fps


def render_frames(mjcf: str, joint_names: Sequence[str], times: np.ndarray,
                  joints: np.ndarray, at: np.ndarray, *, foot_times: np.ndarray | None = None,
                  foot_qpos: np.ndarray | None = None,
                  markers: Sequence[tuple[np.ndarray, np.ndarray, Sequence[float]]] = (),
                  height: int = 480, width: int = 640,
                  lookat: Sequence[float] = (0.1, 0.0, 0.75), distance: float = 2.7,
                  elevation: float = -8.0) -> list[np.ndarray]:
    """RGB frames (height × width × 3, uint8) of the model posed at the instants ``at``.

    ``times``/``joints``: the recorded joint_states (N, and N × 2 angles [θ1, θ2] in
    ``joint_names`` order); ``foot_times``/``foot_qpos`` (M, M × 7: x y z, quaternion w x y z
    of the foot's free joint, e.g. the plant's ``foot/pose``), optional. ``markers``: (times,
    x, rgba) series drawn as small spheres on the floor in front of the foot (e.g. the
    measured ZMP and its reference).
    """
    try:
        import mujoco
    except ImportError as error:
        raise NoRenderingError(f"no MuJoCo ({error})") from None
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    try:  # what MuJoCo read when it was first imported (it never reads it again)
        from mujoco.rendering.classic import gl_context

        backend = gl_context._MUJOCO_GL
    except (ImportError, AttributeError):
        pass
    if backend in ("", "glfw", "enable", "enabled", "on", "true", "1") \
            and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        # GLFW without a display aborts the whole process: refuse in one line instead.
        raise NoRenderingError("MuJoCo uses GLFW (MUJOCO_GL unset when it was imported) and "
                               "there is no display; set MUJOCO_GL=egl before importing it")
    model = mujoco.MjModel.from_xml_string(mjcf)
    model.vis.headlight.ambient[:] = 0.35  # a lit scene whatever lights the model has
    model.vis.headlight.diffuse[:] = 0.6
    data = mujoco.MjData(model)
    # Each heavy body (> 1 kg) is drawn as a translucent ball at its centre of mass, sized
    # by its mass, so the two masses of the model show whatever geoms it has.
    heavy = [(b, 0.1 * (float(model.body_mass[b]) / 30.0) ** (1 / 3))
             for b in range(1, model.nbody) if model.body_mass[b] > 1.0]
    hinges = []
    for name in joint_names:
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if joint < 0:
            raise ValueError(f"the model has no joint '{name}'")
        hinges.append(int(model.jnt_qposadr[joint]))
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    free_adr = int(model.jnt_qposadr[free[0]]) if free else None
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as error:  # no EGL/OSMesa/GLFW context: MuJoCo says why
        text = str(error).strip().splitlines()[0] if str(error).strip() else repr(error)
        raise NoRenderingError(text) from None
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = lookat
    camera.distance = distance
    camera.azimuth = 90.0  # from -y towards +y: x to the right, z up
    camera.elevation = elevation
    frames = []
    try:
        for t in at:
            data.qpos[:] = model.qpos0
            for k, adr in enumerate(hinges):
                data.qpos[adr] = np.interp(t, times, joints[:, k])
            if free_adr is not None and foot_times is not None and len(foot_times):
                i = int(np.clip(np.searchsorted(foot_times, t), 0, len(foot_times) - 1))
                data.qpos[free_adr:free_adr + 7] = foot_qpos[i]
            mujoco.mj_kinematics(model, data)
            renderer.update_scene(data, camera)
            scene = renderer.scene
            for body, radius in heavy:
                if scene.ngeom < scene.maxgeom:
                    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE,
                                        np.array([radius, 0.0, 0.0]), data.xipos[body].copy(),
                                        np.eye(3).ravel(),
                                        np.array([0.85, 0.55, 0.2, 0.85], dtype=np.float32))
                    scene.ngeom += 1
            for series_t, series_x, rgba in markers:
                if len(series_t) == 0 or scene.ngeom >= scene.maxgeom:
                    continue
                x = float(np.interp(t, series_t, series_x))
                mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE,
                                    np.array([0.025, 0.0, 0.0]), np.array([x, -0.1, 0.025]),
                                    np.eye(3).ravel(), np.asarray(rgba, dtype=np.float32))
                scene.ngeom += 1
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return frames


def write_video(frames: Sequence[np.ndarray], stem: Path, fps: float) -> Path:
    """``stem``.mp4 (imageio + ffmpeg) or, without them, ``stem``.gif (Pillow); the path."""
    stem = Path(stem)
    try:
        import imageio.v2 as imageio
        import imageio_ffmpeg  # noqa: F401  (the MP4 writer's ffmpeg)

        path = stem.with_suffix(".mp4")
        imageio.mimsave(path, list(frames), fps=fps, macro_block_size=8)
        return path
    except ImportError:
        pass
    from PIL import Image

    path = stem.with_suffix(".gif")
    images = [Image.fromarray(f).convert("P", palette=Image.Palette.ADAPTIVE, colors=128)
              for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:],
                   duration=round(1000 / fps), loop=0, optimize=True)
    return path


def save_png(frame: np.ndarray, path: Path) -> Path:
    from PIL import Image

    Image.fromarray(frame).save(path, optimize=True)
    return Path(path)
