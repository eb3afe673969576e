"""The main job: plant, controller and a ZMP step in closed loop over DDS.

Starts ``plant_simulator`` and ``controller`` as separate processes with the package's YAML,
waits until the loop is live, starts ``setpoint`` with a step profile, shows a live progress
line, then stops everything with SIGINT and writes

* a table of tracking metrics (measured on ``zmp/measured``) beside the offline simulation's,
* ``step_response.png`` (Fig. 7 layout, from the recorded topics),
* ``closed_loop.mcap`` (every topic, CDR, opens in Foxglove and PlotJuggler),
* ``robot.mp4`` (or ``robot.gif`` without imageio-ffmpeg) and ``robot_still.png``: the robot's
  MJCF posed from the recorded joint states, rendered offscreen by MuJoCo (``MUJOCO_GL=egl``
  unless set), with the measured ZMP (red) and its reference (green) on the floor. Without
  MuJoCo or an OpenGL context one line says so and the rest is written.

``--engine mujoco`` runs the plant on the rigid-body engine (foot free on the floor) instead
of the point masses (docs/plant_simulator.md).

Run: ``ros2 run zmp_balance demo [--engine point_mass|mujoco] [--step 0.1] [--hold 5]
[--out results] [--no-video]`` (or ``python -m zmp_balance.nodes.demo``; ``scripts/demo.sh``
sets up a venv and runs it).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from zmp_balance.analysis.simulation import (
    NOT_SETTLED,
    Reference,
    simulate_sampled,
    step_metrics,
)
from zmp_balance.config import controller_config, load_parameter_file, plant_config
from zmp_balance.control.options import ControllerConfig
from zmp_balance.tooling.processes import NodeProcess, config_path, dds_environment
from zmp_balance.tooling.recording import McapRecorder

TOPICS = {
    "joint_states": "sensor_msgs/msg/JointState",
    "zmp/measured": "geometry_msgs/msg/PointStamped",
    "zmp/reference": "geometry_msgs/msg/PointStamped",
    "joint_acceleration_command": "std_msgs/msg/Float64MultiArray",
    "diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "foot/wrench": "geometry_msgs/msg/WrenchStamped",
    "foot/fallen": "std_msgs/msg/Bool",
    "foot/pose": "geometry_msgs/msg/PoseStamped",
    "zmp/at_support_edge": "std_msgs/msg/Bool",
    "plant_simulator/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
VIDEO_FPS = 25.0


@dataclass
class Series:
    t: list[float] = field(default_factory=list)
    rows: list[tuple[float, ...]] = field(default_factory=list)

    def add(self, t: float, row: tuple[float, ...]) -> None:
        self.t.append(t)
        self.rows.append(row)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        n = min(len(self.t), len(self.rows))  # the spin thread may be appending
        if n == 0:
            return np.zeros(0), np.zeros((0, 1))
        return np.asarray(self.t[:n]), np.asarray(self.rows[:n], dtype=float)


class Recorder:
    """Observer node: raw subscriptions to every topic, copied to MCAP and decoded for plots."""

    def __init__(self, mcap_path: Path) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.serialization import deserialize_message

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("zmp_demo_recorder", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._file = open(mcap_path, "wb")
        self.mcap = McapRecorder(self._file)
        self.lock = threading.Lock()
        self.t0 = time.monotonic()
        self.t0_wall_ns = time.time_ns()  # the same instant on the clock of the header stamps
        self.series = {name: Series() for name in TOPICS}
        self.count = dict.fromkeys(TOPICS, 0)
        self.last_diagnostic: dict[str, str] = {}
        self.foot_diagnostic: dict[str, str] = {}
        self.fallen = False
        self._deserialize = deserialize_message
        for topic, type_name in TOPICS.items():
            msg_type = _message_class(type_name)
            channel = self.mcap.add_channel(f"/{topic}", type_name)
            self.node.create_subscription(
                msg_type, topic, self._callback(topic, msg_type, channel), 100, raw=True)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.1)
        except Exception:
            pass

    def _callback(self, topic, msg_type, channel):
        def callback(data: bytes) -> None:
            now_ns = time.time_ns()
            msg = self._deserialize(data, msg_type)
            stamp_ns = _stamp_ns(msg, now_ns)
            # Samples are placed by their header stamps (when they were taken), so a recorder
            # that falls behind does not shift them; commands have no header: receive time.
            t = (stamp_ns - self.t0_wall_ns) * 1e-9
            with self.lock:
                self.mcap.write(channel, data, now_ns, stamp_ns)
                self.count[topic] += 1
                self._decode(topic, t, msg)
        return callback

    def _decode(self, topic: str, t: float, msg) -> None:
        if topic == "joint_states" and len(msg.position) >= 2 and len(msg.velocity) >= 2:
            self.series[topic].add(t, (*msg.position[:2], *msg.velocity[:2]))
        elif topic in ("zmp/measured", "zmp/reference"):
            self.series[topic].add(t, (msg.point.x,))
        elif topic == "joint_acceleration_command" and len(msg.data) >= 2:
            self.series[topic].add(t, tuple(msg.data[:2]))
        elif topic == "foot/pose":
            o, q = msg.pose.position, msg.pose.orientation
            self.series[topic].add(t, (o.x, o.y, o.z, q.w, q.x, q.y, q.z))
        elif topic == "foot/fallen" and msg.data:
            self.fallen = True
        elif topic == "plant_simulator/diagnostics":
            for status in msg.status:
                self.foot_diagnostic = {kv.key: kv.value for kv in status.values}
        elif topic == "diagnostics":
            for status in msg.status:
                for kv in status.values:
                    self.last_diagnostic[kv.key] = kv.value

    def latest(self, topic: str) -> tuple[float, ...] | None:
        with self.lock:
            rows = self.series[topic].rows
            return rows[-1] if rows else None

    def close(self) -> None:
        with self.lock:
            self.mcap.close()
            self._file.close()
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)
        self._thread.join(timeout=2.0)


def _message_class(type_name: str):
    """The Python class of 'pkg/msg/Name' (rosidl_runtime_py is not among the PyPI wheels)."""
    import importlib

    package, _, name = type_name.partition("/msg/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _stamp_ns(msg, default: int) -> int:
    header = getattr(msg, "header", None)
    if header is None:
        return default
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _wait(predicate, timeout: float, what: str, processes: list[NodeProcess]) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        for proc in processes:
            if not proc.running:
                raise RuntimeError(f"{proc.node} exited with status {proc.process.returncode}: "
                                   f"{proc.stderr.strip().splitlines()[-1:] or ''}")
        time.sleep(0.05)
    raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")


def _progress(recorder: Recorder, t_step: float | None, interactive: bool) -> str:
    js = recorder.latest("joint_states")
    p = recorder.latest("zmp/measured")
    ref = recorder.latest("zmp/reference")
    cmd = recorder.latest("joint_acceleration_command")
    t = time.monotonic() - recorder.t0 - (t_step or 0.0)
    parts = [f"t={t:+6.2f} s" if t_step is not None else "t=  ---  ",
             f"p_ref={ref[0]:+.4f} m" if ref else "p_ref=  ---  ",
             f"p={p[0]:+.4f} m" if p else "p= --- ",
             f"θ1={js[0]:+.3f} θ2={js[1]:+.3f} rad" if js else "",
             f"u=[{cmd[0]:+.2f}, {cmd[1]:+.2f}] rad/s²" if cmd else "",
             recorder.last_diagnostic.get("watchdog", "")]
    return "  ".join(x for x in parts if x)


def _step_time(recorder: Recorder, step: float, offset: float) -> float | None:
    t, ref = recorder.series["zmp/reference"].arrays()
    if t.size == 0:
        return None
    jumped = np.nonzero(np.abs(ref[:, 0] - offset) > 0.5 * abs(step))[0]
    return float(t[jumped[0]]) if jumped.size else None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="demo", description=__doc__.split("\n")[0])
    parser.add_argument("--step", type=float, default=0.1, help="ZMP step [m] (default 0.1)")
    parser.add_argument("--hold", type=float, default=5.0, help="seconds recorded after the step")
    parser.add_argument("--params", type=Path, default=None, help="ROS 2 parameter YAML")
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: "
                        "$ROS_DOMAIN_ID or one derived from the pid)")
    parser.add_argument("--engine", choices=("point_mass", "mujoco"), default="point_mass",
                        help="plant engine: the point masses of eq. (7) (default) or MuJoCo "
                             "rigid bodies with the foot free on the floor")
    parser.add_argument("--no-video", dest="video", action="store_false",
                        help="skip the rendered video of the run")
    args = parser.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports MuJoCo

    params_file = args.params or config_path()
    try:
        config = controller_config(load_parameter_file(params_file, "controller"))
    except (ValueError, FileNotFoundError) as error:
        print(f"demo: {error}", file=sys.stderr)
        return 2
    low, high = config.sagittal.support_interval
    margin = config.supervisor.reference_margin
    if not low + margin <= args.step <= high - margin:
        print(f"demo: --step {args.step} m is outside the support interval "
              f"[{low}, {high}] less the margin {margin}", file=sys.stderr)
        return 2
    domain = args.domain_id if args.domain_id is not None else int(
        os.environ.get("ROS_DOMAIN_ID", 30 + os.getpid() % 70))
    env = dds_environment(domain)
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    args.out.mkdir(parents=True, exist_ok=True)
    logs = args.out / "logs"
    interactive = sys.stdout.isatty()
    print(f"zmp_balance demo: ROS_DOMAIN_ID={domain} (localhost only), parameters {params_file}")

    recorder = Recorder(args.out / "closed_loop.mcap")
    common = ["--params-file", str(params_file)]
    logs.mkdir(parents=True, exist_ok=True)
    engine_file = logs / "engine.yaml"  # a later file wins over a /**/plant_simulator section
    engine_file.write_text(f"/**/plant_simulator:\n  ros__parameters:\n    engine: {args.engine}\n")
    plant = NodeProcess("plant_simulator", [*common, "--params-file", str(engine_file)], env,
                        logs).start()
    controller = NodeProcess("controller", common, env, logs).start()
    processes = [plant, controller]
    setpoint: NodeProcess | None = None
    status = 0
    try:
        _wait(lambda: recorder.count["joint_acceleration_command"] > 10, 30.0,
              "the controller's first commands", processes)
        print("loop is live: plant_simulator and controller are talking; starting setpoint")
        # No params file here: its /**/setpoint section would win over these -p overrides.
        setpoint = NodeProcess("setpoint", ["-p", "profile:=step", "-p",
                                            f"amplitude:={args.step}", "-p", "offset:=0.0", "-p",
                                            "step_time:=1.0"], env, logs).start()
        processes.append(setpoint)
        t_step = None
        deadline = time.monotonic() + 30.0
        last_line = 0.0
        while True:
            now = time.monotonic()
            if t_step is None:
                t_step = _step_time(recorder, args.step, 0.0)
                if t_step is None and now > deadline:
                    raise TimeoutError("the step reference never arrived")
            elif now - recorder.t0 - t_step >= args.hold:
                break
            if interactive:
                print("\r" + _progress(recorder, t_step, True).ljust(110), end="", flush=True)
            elif now - last_line >= 1.0:
                print(_progress(recorder, t_step, False), flush=True)
                last_line = now
            for proc in processes:
                if not proc.running:
                    raise RuntimeError(f"{proc.node} exited early with status "
                                       f"{proc.process.returncode}; see {logs}")
            time.sleep(0.05)
        if interactive:
            print()
    except (RuntimeError, TimeoutError) as error:
        print(f"\ndemo: {error}", file=sys.stderr)
        status = 1
    finally:
        for proc in reversed(processes):
            proc.stop()
        recorder.close()
    for proc in processes:
        clean = proc.exited_cleanly()
        print(f"  {proc.node:16s} exit status {proc.process.returncode}"
              f"{'' if clean else '  (NOT clean: see ' + str(logs) + ')'}")
        status = status or (0 if clean else 1)
    if status:
        return status
    status = _report(recorder, config, args, t_step)
    _foot_summary(recorder, args.engine)
    if args.video:
        _video(recorder, params_file, args, t_step)
    return status


def _foot_summary(recorder: Recorder, engine: str) -> None:
    foot = recorder.foot_diagnostic
    if not foot:
        return
    print(f"foot ({engine}): max tilt {float(foot['max_tilt_deg']):.3f} deg, max slip "
          f"{1000 * float(foot['max_slip_m']):.2f} mm, contact losses {foot['contact_losses']}"
          f", {'FALLEN' if recorder.fallen or foot['fallen'] == 'true' else 'standing'}")


def _video(recorder: Recorder, params_file: Path, args, t_step: float) -> None:
    """robot.mp4/.gif and robot_still.png of the run, or one line saying why not."""
    from zmp_balance.tooling import video

    try:
        values = load_parameter_file(params_file, "plant_simulator")
        values["engine"] = args.engine
        plant = plant_config(values)
        from zmp_balance.plants.mujoco import robot_mjcf

        mjcf = (Path(plant.mujoco.model_file).read_text() if plant.mujoco.model_file
                and plant.mujoco.model_file.lower().endswith((".xml", ".mjcf"))
                else robot_mjcf(plant))
    except (ImportError, RuntimeError) as error:  # RuntimeError: MuJoCo refused MUJOCO_GL
        why = str(error).splitlines()[0] if str(error) else repr(error)
        print(f"video:     none (no MuJoCo: {why})")
        return
    tj, joints = recorder.series["joint_states"].arrays()
    tz, zmp = recorder.series["zmp/measured"].arrays()
    tr, ref = recorder.series["zmp/reference"].arrays()
    tf, foot = recorder.series["foot/pose"].arrays()  # engine mujoco: the foot as it moved
    if tj.size < 2:
        print("video:     none (no joint states recorded)")
        return
    at = video.frame_times(max(tj[0], t_step - 0.5), tj[-1], VIDEO_FPS)
    try:
        frames = video.render_frames(mjcf, plant.joint_names, tj, joints[:, :2], at,
                                     foot_times=tf if foot.shape[1] == 7 else None,
                                     foot_qpos=foot if foot.shape[1] == 7 else None,
                                     markers=[(tz, zmp[:, 0], (0.9, 0.1, 0.1, 1.0)),
                                              (tr, ref[:, 0], (0.1, 0.8, 0.2, 0.8))])
    except video.NoRenderingError as error:
        print(f"video:     none (no offscreen OpenGL, MUJOCO_GL={os.environ.get('MUJOCO_GL')}:"
              f" {error})")
        return
    path = video.write_video(frames, args.out / "robot", VIDEO_FPS)
    # The still: when the upper body leans furthest (the two links' swing is most visible).
    lean = np.abs(np.interp(at, tj, joints[:, 1]))
    still = video.save_png(frames[int(np.argmax(lean))], args.out / "robot_still.png")
    print(f"video:     {path} ({len(frames)} frames at {VIDEO_FPS:g} fps), still {still}")


def _report(recorder: Recorder, config: ControllerConfig, args, t_step: float) -> int:
    tz, zmp = recorder.series["zmp/measured"].arrays()
    tj, joints = recorder.series["joint_states"].arrays()
    tc, cmd = recorder.series["joint_acceleration_command"].arrays()
    tr, ref = recorder.series["zmp/reference"].arrays()
    # Time zero: when the loop starts moving the ZMP after the step was published (the
    # controller's discovery of a new setpoint is not part of the tracking).
    moved = np.nonzero((tz >= t_step) & (np.abs(zmp[:, 0]) > 1e-3 * abs(args.step)))[0]
    if moved.size:
        t_step = float(tz[moved[0]])
    tz, tj, tc, tr = tz - t_step, tj - t_step, tc - t_step, tr - t_step
    window = tz >= -0.5
    theta = np.interp(tz, tj, joints[:, 0]), np.interp(tz, tj, joints[:, 1])
    u = np.column_stack([np.interp(tz, tc, cmd[:, 0]), np.interp(tz, tc, cmd[:, 1])])
    measured = step_metrics(tz[window], zmp[window, 0], np.column_stack(theta)[window], u[window],
                            args.step, 0.0, 0.0)
    rate = config.control_rate_hz
    from zmp_balance.control.design import two_mass_servo_design

    plane = config.sagittal
    design = two_mass_servo_design(plane.robot, plane.weights,
                                   rate if config.design == "discrete" else None)
    offline = simulate_sampled(design, plane.robot, Reference("step", args.step),
                               duration=args.hold, rate_hz=rate,
                               limits=plane.acceleration_limits).metrics
    in_loop = tc[(tc >= 0.0) & (tc <= args.hold)]
    achieved = (in_loop.size - 1) / (in_loop[-1] - in_loop[0]) if in_loop.size > 2 else math.nan
    rows = [
        ("final ZMP [m]", measured.zmp_final, offline.zmp_final),
        ("final error [% of step]", 100 * abs(measured.zmp_final - args.step) / args.step,
         100 * abs(offline.zmp_final - args.step) / args.step),
        ("rise time (90 %) [s]", measured.rise_time, offline.rise_time),
        ("settling time (2 %) [s]", measured.settling_time, offline.settling_time),
        ("undershoot [m]", measured.undershoot, offline.undershoot),
        ("peak |θ1| [rad]", measured.theta1_peak, offline.theta1_peak),
        ("peak |θ2| [rad]", measured.theta2_peak, offline.theta2_peak),
        ("peak |u1| [rad/s²]", measured.u_peak[0], offline.u_peak[0]),
        ("peak |u2| [rad/s²]", measured.u_peak[1], offline.u_peak[1]),
    ]
    print(f"\nZMP step of {args.step} m, {config.design} LQ servo at {rate:g} Hz "
          f"(commands received at {achieved:.0f} Hz)\n")
    print("\n".join(metrics_table(rows)))
    png = args.out / "step_response.png"
    _plot(png, tz, zmp[:, 0], tr, ref[:, 0], tj, joints, tc, cmd, args.step)
    print(f"\nplot:      {png}\nrecording: {args.out / 'closed_loop.mcap'} "
          f"(Foxglove or PlotJuggler)\nlogs:      {args.out / 'logs'}")
    return 0


def metrics_table(rows: list[tuple[str, float | None, float | None]]) -> list[str]:
    """The Markdown table of (metric, over DDS, offline sim) rows; None (a settling time of a
    response still outside its band at the end of the run) shows as ``not settled``."""

    def cell(value: float | None, width: int) -> str:
        return f"{NOT_SETTLED:>{width}s}" if value is None else f"{value:{width}.4f}"

    lines = [f"| {'metric':26s} | {'over DDS':>11s} | {'offline sim':>11s} |",
             f"|{'-' * 28}|{'-' * 13}|{'-' * 13}|"]
    lines += [f"| {name:26s} | {cell(a, 11)} | {cell(b, 11)} |" for name, a, b in rows]
    return lines


def _plot(path: Path, tz, zmp, tr, ref, tj, joints, tc, cmd, step: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    (a, b), (c, d) = axes
    a.plot(tj - 0, joints[:, 0], label="θ1 (ankle)")
    a.plot(tj, joints[:, 1], label="θ2 (waist)")
    a.set(title="(a) link angles", ylabel="rad")
    b.plot(tj, joints[:, 2], label="θ̇1")
    b.plot(tj, joints[:, 3], label="θ̇2")
    b.set(title="(b) angular velocities", ylabel="rad/s")
    c.plot(tc, cmd[:, 0], label="u1 = θ̈1")
    c.plot(tc, cmd[:, 1], label="u2 = θ̈2")
    c.set(title="(c) commanded accelerations", ylabel="rad/s²", xlabel="time from step [s]")
    d.plot(tz, zmp, label="p measured")
    d.step(tr, ref, where="post", label="p_ref", linestyle="--")
    d.axhline(step * 1.02, color="grey", linewidth=0.5)
    d.axhline(step * 0.98, color="grey", linewidth=0.5)
    d.set(title="(d) ZMP", ylabel="m", xlabel="time from step [s]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        ax.set_xlim(-0.5, tz[-1])
    fig.suptitle("zmp_balance: closed loop over DDS (plant_simulator + controller + setpoint)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
