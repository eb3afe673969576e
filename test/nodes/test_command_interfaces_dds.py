"""command_interface velocity and position over DDS, real processes: the controller integrates
its LQ acceleration into setpoints on joint_velocity_command / joint_position_command and the
plant simulator's servo joints (no acceleration path inside) take them through the 0.1 m ZMP
step. The measured ZMP is held against the same loop built by hand without zmp_balance
(test/analysis/hand_built_loop.py: the paper's continuous LQ, the integrator with its leak, the
servo lead, the drive's closed loop, the linear ZMP of eq. (7)): the whole response, not only
its end."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import diagnostic_values, point, stamp
from scipy.signal import medfilt
from std_msgs.msg import Bool, Float64MultiArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "analysis"))
import hand_built_loop

pytestmark = [pytest.mark.dds, pytest.mark.slow]
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

STEP = 0.1
DURATION = 5.0
POSITION_LIMITS = (-0.5, 0.5, -1.5, 1.5)  # joint_position_limits of config/zmp_balance.yaml
VELOCITY_LIMITS = (2.0, 4.0)  # velocity_limits of config/zmp_balance.yaml
RATE = 500.0  # control_rate_hz of config/zmp_balance.yaml
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)  # foot/fallen
MOVED = 1e-3 * STEP  # the step "starts" when the ZMP is this far from its rest value (0)

# (interface, servo bandwidth [Hz], servo.lead): the default lead on a 10 Hz servo on both
# interfaces, and plain integration on a slow 2 Hz position servo, whose lag the hand-built
# loop says costs 6 mm more undershoot (20.0 against 13.7 mm): the plant must be a servo.
CASES = [("velocity", 10.0, True), ("position", 2.0, True), ("position", 2.0, False)]


def hand_response(interface: str, bandwidth: float, lead: bool, dt: float = 1e-4):
    """(t, p) of the hand-built loop, t from the step, to DURATION + 1 s."""
    import control

    t = np.linspace(0.0, DURATION + 1.0, round((DURATION + 1.0) / dt) + 1)
    loop = hand_built_loop.servo_closed_loop(interface, bandwidth, lead=lead)
    p = STEP * np.asarray(control.step_response(loop, T=t).outputs).reshape(-1)
    return t, p


def start_loop(launcher, interface: str, bandwidth: float, lead: bool, **controller):
    shared = {"command_interface": interface, "servo.bandwidth_hz": [bandwidth, bandwidth]}
    plant = launcher.start("plant_simulator", parameters={
        **shared, "zmp_model": "linear", "servo.interpolation_period": 1.0 / RATE})
    node = launcher.start("controller", parameters={**shared, "servo.lead": lead,
                                                    "diagnostics_rate_hz": 10.0, **controller})
    return [plant, node]


def assert_setpoints_within(messages, interface: str, position=POSITION_LIMITS,
                            velocity=VELOCITY_LIMITS) -> int:
    """Every setpoint 2 finite values within its limits; returns how many."""
    count = 0
    for msg in messages:
        values = list(msg.data)
        assert len(values) == 2 and all(math.isfinite(x) for x in values), values
        for j, x in enumerate(values):
            if interface == "position":
                assert position[2 * j] <= x <= position[2 * j + 1], values
            else:
                assert abs(x) <= velocity[j], values
        count += 1
    return count


ATTEMPTS = 3
"""Runs of one case before it fails: a process starved for tens of ms on a loaded machine
disturbs the loop itself (undershoot 32 mm against 20 seen once in three runs at load 6),
which says nothing of the design; each run is held to the full tolerances, and a wrong loop
fails every run."""


def _step_run(launcher, observer, interface, bandwidth, lead):
    """One run of the step: the tracking faults found (empty if none) and what to check after."""
    zmp = observer.collect(PointStamped, "zmp/measured")
    setpoints = observer.collect(Float64MultiArray, f"joint_{interface}_command")
    accelerations = observer.collect(Float64MultiArray, "joint_acceleration_command")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    live = start_loop(launcher, interface, bandwidth, lead)
    setpoints.wait_for(count=50, processes=live, what="the loop to be live")
    rest = zmp.wait_for(count=20, processes=live)[-1][1].point.x
    assert abs(rest) < 1e-6, "the loop must start from the upright rest"
    reference = observer.publisher(PointStamped, "zmp/reference", 10)
    observer.wait_for_subscribers("zmp/reference", processes=live)
    reference.publish(point(STEP))
    published = time.time()

    def moved_at(items) -> float | None:
        return next((stamp(m) for _, m in items if abs(m.point.x) > MOVED), None)

    def done(items) -> bool:
        t_move = moved_at(items)
        return t_move is not None and stamp(items[-1][1]) > t_move + DURATION

    items = zmp.wait_for(done, timeout=30.0, processes=live, what=f"{DURATION} s of step")
    t_move = moved_at(items)
    assert published - 0.5 <= t_move, "the ZMP moved before the reference was sent"
    t = np.array([stamp(m) for _, m in items]) - t_move
    p = np.array([m.point.x for _, m in items])
    keep = (t >= 0.0) & (t <= DURATION)
    t, p = t[keep], p[keep]
    # The 1 kHz stream is there (the observer may lose samples on a loaded machine: the
    # publishers keep one; 2347 of 5000 seen at load 5).
    if t.size < 0.3 * DURATION * 1000:
        return [f"the observer saw {t.size} ZMP samples in {DURATION} s"], live, setpoints, \
            accelerations, diagnostics

    # The hand-built loop, on the same time origin: its own first sample MOVED away.
    t_hand, p_hand = hand_response(interface, bandwidth, lead)
    t_hand = t_hand - t_hand[np.argmax(np.abs(p_hand) > MOVED)]
    expected = np.interp(t, t_hand, p_hand)
    want = hand_built_loop.figures_of(t_hand[t_hand >= 0.0], p_hand[t_hand >= 0.0], STEP)
    # A 21 ms running median: a setpoint that arrives late makes a position drive's θ̈, and
    # with it p = C1 θ + D θ̈, spike for a millisecond or two (ω² times the setpoint's
    # velocity times the lateness; docs/command_interfaces.md, jitter); the response is
    # seconds long.
    smooth = medfilt(p, 21)
    got = hand_built_loop.figures_of(t, smooth, STEP)
    rms = float(np.sqrt(np.mean((smooth - expected)[10:-10] ** 2)))
    print(f"{interface} {bandwidth:g} Hz lead={lead}: undershoot {1e3 * got.undershoot:.2f} mm "
          f"(hand {1e3 * want.undershoot:.2f}), rise {got.rise_time:.3f} s (hand "
          f"{want.rise_time:.3f}), settling {got.settling_time:.3f} s (hand "
          f"{want.settling_time:.3f}), rms gap {1e3 * rms:.2f} mm, largest spike "
          f"{1e3 * np.max(np.abs(p - smooth)):.2f} mm, {setpoints.count} setpoints")
    # It differs from the hand-built loop by the discrete design (500 Hz ZOH), the drive's
    # interpolation (one period behind) and a few ms of DDS latency: the undershoot by
    # -0.5..+0.7 mm, 0.15-1.2 mm rms, in 9 runs on a loaded 2-core machine (load 4-6). The
    # lead against plain integration on the 2 Hz servo is 13.7 against 20.0 mm of
    # undershoot (without the lead the 2 Hz lead case gave 20.4 mm: fails here). A starved
    # process (load 8: controller or plant late by tens of ms) disturbs the loop itself:
    # 3.4 and 14 mm rms seen; the rms bound only catches a wrong loop.
    faults = []
    if abs(got.undershoot - want.undershoot) > 1.5e-3:
        faults.append(f"undershoot {got.undershoot:.5f} m, hand-built {want.undershoot:.5f} m")
    final = float(np.mean(p[t > DURATION - 0.5]))
    if abs(final - STEP) >= 0.02 * STEP:
        faults.append(f"final ZMP {final:.5f} m")
    if rms >= 0.05 * STEP:
        faults.append(f"rms gap {rms:.5f} m")
    return faults, live, setpoints, accelerations, diagnostics


@pytest.mark.parametrize(("interface", "bandwidth", "lead"), CASES,
                         ids=[f"{i}-{f:g}Hz-{'lead' if lead else 'plain'}" for i, f, lead in CASES])
def test_each_interface_balances_the_step_as_the_hand_built_servo_loop(
        launcher, observer, interface, bandwidth, lead):
    for attempt in range(1, ATTEMPTS + 1):
        faults, live, setpoints, accelerations, diagnostics = _step_run(
            launcher, observer, interface, bandwidth, lead)
        if not faults:
            break
        print(f"run {attempt}: {'; '.join(faults)}")
        assert attempt < ATTEMPTS, f"{ATTEMPTS} runs off the hand-built loop, the last: {faults}"
        for process in live:
            launcher.stop(process)

    assert assert_setpoints_within(setpoints.messages(), interface) > 1000
    assert accelerations.count == 0, "nothing goes out on the acceleration topic"
    values = diagnostic_values(diagnostics.wait_for(processes=live)[-1][1])
    assert values["command_interface"] == interface
    assert values["servo_lead"] == str(lead).lower()
    assert values["setpoint_unsafe"] == "0" and values["unsafe_commands"] == "0"
    assert values["setpoint_reinitialised"] == "1" and values["setpoint_resyncs"] == "0"


MUJOCO_CASES = [("velocity", 10.0), ("position", 2.0)]


@pytest.mark.parametrize(("interface", "bandwidth"), MUJOCO_CASES,
                         ids=[f"{i}-{f:g}Hz" for i, f in MUJOCO_CASES])
def test_the_mujoco_robot_with_servo_drives_takes_the_step(launcher, observer, interface,
                                                          bandwidth):
    """engine mujoco, hinges driven by position / velocity drives (a ServoDrive on MujocoPhysics,
    plants/drives.py and plants/mujoco.py): the rigid robot on its free foot through the 0.1 m
    step: the CoP ends within 2 % of it, the foot stays flat and put (tilt < 0.5 deg, slip
    < 5 mm, never off the floor)."""
    shared = {"command_interface": interface, "servo.bandwidth_hz": [bandwidth, bandwidth]}
    mujoco_step(launcher, observer, interface, shared,
                {"servo.interpolation_period": 1.0 / RATE})


@pytest.mark.parametrize("interface", [
    "velocity",
    pytest.param("position", marks=pytest.mark.xfail(
        strict=True, raises=(AssertionError, pytest.fail.Exception),
        reason="open: the 20 Hz position drive turns the setpoint's arrival-time jitter into "
               "omega^2 accelerations and tips the foot 1-2 s after the step (docs/"
               "command_interfaces.md, 'Integration of the drives')"))])
def test_the_mujoco_robot_at_the_default_servo_parameters_takes_the_step(launcher, observer,
                                                                         interface):
    """As above at the default drives (servo.bandwidth_hz [20, 20], damping_ratio 0.7, gains
    from the bandwidth, linear interpolation over the measured arrival interval): with the
    damping applied explicitly these chattered against the light foot and the robot fell
    ~1 s after start (tilt 20 deg, 50-85 contact losses) before any step."""
    mujoco_step(launcher, observer, interface, {"command_interface": interface}, {})


def mujoco_step(launcher, observer, interface: str, shared: dict, plant_extra: dict) -> None:
    """The MuJoCo 0.1 m step through the drives, up to ATTEMPTS runs (a starved plant or
    controller disturbs the loop itself), each held to the full tolerances."""
    pytest.importorskip("mujoco")
    for attempt in range(1, ATTEMPTS + 1):
        faults, live = _mujoco_run(launcher, observer, interface, shared, plant_extra)
        if not faults:
            return
        print(f"run {attempt}: {'; '.join(faults)}")
        assert attempt < ATTEMPTS, f"{ATTEMPTS} runs failed, the last: {faults}"
        for process in live:
            launcher.stop(process)


def _mujoco_run(launcher, observer, interface: str, shared: dict, plant_extra: dict
                ) -> tuple[list[str], list]:
    """One run: the faults found (empty if none) and the processes."""
    zmp = observer.collect(PointStamped, "zmp/measured")
    setpoints = observer.collect(Float64MultiArray, f"joint_{interface}_command")
    foot = observer.collect(DiagnosticArray, "plant_simulator/diagnostics")
    fallen = observer.collect(Bool, "foot/fallen", LATCHED)
    bandwidth = shared.get("servo.bandwidth_hz", [20.0])[0]
    plant = launcher.start("plant_simulator", env={"MUJOCO_GL": "egl"}, parameters={
        **shared, "engine": "mujoco", **plant_extra})
    controller = launcher.start("controller", parameters=shared)
    live = [plant, controller]
    setpoints.wait_for(count=50, processes=live, what="the loop to be live")
    start = zmp.wait_for(count=20, processes=live)[-1][1].point.x
    assert abs(start) < 1e-3
    reference = observer.publisher(PointStamped, "zmp/reference", 10)
    observer.wait_for_subscribers("zmp/reference", processes=live)
    reference.publish(point(STEP))

    def moved_at(items) -> float | None:
        return next((stamp(m) for _, m in items if abs(m.point.x - start) > 2e-3 * STEP), None)

    def done(items) -> bool:
        if any(m.data for m in fallen.messages()):
            return True  # a fallen robot is no longer simulated: no more samples to wait for
        t_move = moved_at(items)
        return t_move is not None and stamp(items[-1][1]) > t_move + 6.0

    # (a starved MuJoCo plant runs slower than real time: 780 samples in 40 s seen at load 8)
    items = zmp.wait_for(done, timeout=90.0, processes=live, what="6 s after the step")
    if any(m.data for m in fallen.messages()):
        return ["the robot fell"], live
    t_move = moved_at(items)
    window = [m.point.x for _, m in items if t_move + 5.0 <= stamp(m) <= t_move + 6.0]
    assert len(window) > 50
    error = max(abs(x - STEP) for x in window)
    undershoot = -min(m.point.x - start for _, m in items if stamp(m) >= t_move)
    values = {kv.key: kv.value for kv in foot.wait_for(
        lambda items: stamp(items[-1][1]) > t_move + 6.0, processes=live)[-1][1].status[0].values}
    print(f"mujoco {interface} {bandwidth:g} Hz: CoP error {1e3 * error:.2f} mm 5-6 s after "
          f"the step, undershoot {1e3 * undershoot:.2f} mm, max tilt {values['max_tilt_deg']} "
          f"deg, slip {values['max_slip_m']} m, contact losses {values['contact_losses']}")
    assert values["engine"] == "mujoco"
    assert assert_setpoints_within(setpoints.messages(), interface) > 1000
    faults = []
    if error >= 0.02 * STEP:
        faults.append(f"CoP error {error:.5f} m")
    if values["fallen"] != "false" or float(values["max_tilt_deg"]) >= 0.5 \
            or float(values["max_slip_m"]) >= 0.005 or values["contact_losses"] != "0":
        faults.append(f"foot {values}")
    return faults, live
