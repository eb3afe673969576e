"""Limits: per-joint acceleration limits on every command, saturation reported in the
diagnostics, integrator anti-windup while saturated (against the same loop with anti-windup
off), and the plant's joint angle limits and command clipping."""

from __future__ import annotations

import time

import numpy as np
import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from reliability_support import assert_commands_safe, wait_settled
from ros_harness import diagnostic_values
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from support.one_plane import OnePlane

from zmp_balance.config import controller_config, plant_config
from zmp_balance.control.controller import design_for
from zmp_balance.control.law import ServoController
from zmp_balance.plants.plant import make_plant

domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

TIGHT = [0.3, 0.9]  # rad/s^2: a 0.15 m ZMP step saturates both joints for seconds
STEP = 0.15


def simulate(limits, anti_windup: bool, seconds: float = 12.0):
    """Closed loop of the core objects: Supervisor at 500 Hz on the plant at 1 kHz (the
    plant's own limits wide, so only the controller's saturate). (time, true ZMP) samples."""
    config = controller_config({"acceleration_limits": list(limits)})
    servo = ServoController(design_for(config).K, config.sagittal.acceleration_limits,
                            anti_windup=anti_windup)
    sup = OnePlane(config, servo)
    plant = make_plant(plant_config({"acceleration_limits": [100.0, 100.0],
                                     "command_timeout": 10.0}))
    names = list(config.joint_names)
    sup.on_reference(STEP)
    out, saturated = [], 0
    for k in range(int(seconds * 500)):
        t = k * 0.002
        s = plant.sample()
        sup.on_joint_state(names, list(s.positions), list(s.velocities), t)
        sup.on_zmp(s.zmp[0], t)
        u = sup.tick(t)
        assert abs(u[0]) <= limits[0] and abs(u[1]) <= limits[1]
        saturated += sup.saturated
        plant.command(u, plant.time)
        plant.step()
        plant.step()
        out.append((t, s.zmp_true[0]))
    return out, saturated


def _overshoot_and_settling(samples):
    overshoot = max(p for _, p in samples) - STEP
    outside = [t for t, p in samples if abs(p - STEP) > 0.05 * STEP]
    return overshoot, (outside[-1] if outside else 0.0)


def test_anti_windup_prevents_the_overshoot_of_a_saturated_loop():
    with_aw, saturated = simulate(TIGHT, anti_windup=True)
    without, _ = simulate(TIGHT, anti_windup=False)
    assert saturated > 200, "the test needs a loop that saturates for a while"
    overshoot, settled = _overshoot_and_settling(with_aw)
    overshoot_windup, settled_windup = _overshoot_and_settling(without)
    # Windup: the integrator z = ∫(p_ref − p) keeps growing while the command is clipped and
    # must be unwound by an overshoot. With anti-windup the response does not overshoot
    # (below 2 % of the step) and settles sooner.
    assert overshoot_windup > 0.1 * STEP, overshoot_windup
    assert overshoot < 0.02 * STEP, overshoot
    assert settled < settled_windup - 0.5, (settled, settled_windup)


@pytest.mark.dds
@pytest.mark.slow
def test_a_saturated_loop_over_dds_reports_it_keeps_the_limits_and_settles(launcher, observer):
    zmp = observer.collect(PointStamped, "zmp/measured")
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    limits = {"acceleration_limits": TIGHT}
    plant = launcher.start("plant_simulator", parameters=limits)
    controller = launcher.start("controller", parameters={**limits, "diagnostics_rate_hz": 10.0})
    live = [plant, controller]
    diagnostics.wait_for(lambda items: diagnostic_values(items[-1][1]).get("watchdog")
                         == "active", processes=live)
    reference = observer.publisher(PointStamped, "zmp/reference", 10)
    observer.wait_for_subscribers("zmp/reference", processes=live)
    msg = PointStamped()
    msg.point.x = STEP
    reference.publish(msg)
    t_ref = time.monotonic()
    wait_settled(zmp, STEP, 0.05 * STEP, t_ref, timeout=25.0, processes=live)
    saturated = [m for t, m in diagnostics.items()
                 if diagnostic_values(m).get("saturated") == "true"]
    assert saturated, "the diagnostics must report the saturation"
    status = saturated[0].status[0]
    level = status.level[0] if isinstance(status.level, bytes) else int(status.level)
    assert level == DiagnosticStatus.WARN[0] and "saturated" in status.message
    assert int(diagnostic_values(diagnostics.latest())["saturated_commands"]) > 100
    assert assert_commands_safe(commands.messages(), TIGHT) > 1000
    after = [m.point.x for t, m in zmp.items() if t > t_ref]
    assert max(after) - STEP < 0.05 * STEP, "no windup overshoot"


@pytest.mark.dds
def test_the_plant_clips_commands_and_stops_joints_at_their_angle_limits(launcher, observer):
    states = observer.collect(JointState, "joint_states")
    plant = launcher.start("plant_simulator", parameters={
        "joint_position_limits": [-0.2, 0.2, -0.4, 0.4], "acceleration_limits": [2.0, 5.0]})
    states.wait_for(count=5, processes=[plant])
    command = observer.publisher(Float64MultiArray, "joint_acceleration_command", 10)
    observer.wait_for_subscribers("joint_acceleration_command", processes=[plant])
    start = time.monotonic()
    timer = observer.node.create_timer(
        0.005, lambda: command.publish(Float64MultiArray(data=[100.0, -100.0])))
    try:
        states.wait_for(lambda items: items[-1][0] > start + 1.5, processes=[plant])
    finally:
        observer.node.destroy_timer(timer)
    samples = [(t, m) for t, m in states.items() if t > start]
    # Clipped to the plant's limits: θ̇ grows at 2 and −5 rad/s² (from rest), not at ±100.
    # Timed by the plant's stamps, not arrival (which jitters by tens of ms under load): θ̇ is
    # exactly linear in the plant's time while the clipped command holds, so the fitted slope
    # is the limit to within the stamp's offset from the integration time (one 1 ms physics
    # step at each end over >= 0.1 s: 2 %) and a command the plant missed (held, so none).
    for joint, limit, end in ((0, 2.0, 0.2), (1, -5.0, 0.4)):
        moving = [m for _, m in samples
                  if m.velocity[joint] != 0.0 and abs(m.position[joint]) < 0.8 * end]
        stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in moving])
        rates = np.array([m.velocity[joint] for m in moving])
        assert stamps[-1] - stamps[0] > 0.1, (joint, stamps[-1] - stamps[0])
        slope = np.polyfit(stamps - stamps[0], rates, 1)[0]
        print(f"joint {joint}: slope {slope:.5g} rad/s^2 over {stamps[-1] - stamps[0]:.3f} s "
              f"({len(moving)} states)")
        assert slope == pytest.approx(limit, rel=0.02), (joint, slope)
    # Never past the angle limits; at the end both joints sit on them.
    assert max(m.position[0] for _, m in samples) <= 0.2 + 1e-12
    assert min(m.position[1] for _, m in samples) >= -0.4 - 1e-12
    last = samples[-1][1]
    assert last.position[0] == pytest.approx(0.2) and last.position[1] == pytest.approx(-0.4)
    assert last.velocity[0] == 0.0 and last.velocity[1] == 0.0
