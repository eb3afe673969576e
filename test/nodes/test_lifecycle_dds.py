"""The controller as a managed (lifecycle) node over DDS, real processes: with ``autostart:
false`` it publishes nothing until a manager (here the test's observer, through
lifecycle_msgs/srv/ChangeState) configures and activates it; configure fails without
joint_states and succeeds once the plant runs; activated with the plant standing leaning
(θ1 = 0.02 rad) no joint moves more than 1 mrad in the first 100 ms (joint_states stamps, from
the stamp of the joint state the first command was computed from), on the acceleration and the
position interface; deactivated, nothing is published (1 s counted, the robot pushed
meanwhile); reactivated, the same check from the new posture; zmp/markers carry the support
polygon, the measured ZMP, the reference and the centre of mass with stable ids."""

from __future__ import annotations

import math
import time

import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import Marker, MarkerArray

pytestmark = [pytest.mark.dds]
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

LEAN = [0.02, 0.0, 0.0, 0.0]
"""The plant's initial_state: standing still, leaning forward 0.02 rad at the ankle."""
WINDOW = 0.1
"""Seconds after the first command over which the joints are watched."""
MRAD = 1e-3
ROBOT = (30.0, 40.0, 1.0, 0.5)  # m1, m2, l1, l2 of config/zmp_balance.yaml
SUPPORT = [(-0.05, -0.05), (0.2, -0.05), (0.2, 0.05), (-0.05, 0.05), (-0.05, -0.05)]
"""support_interval of config/zmp_balance.yaml x the default lateral.support_interval."""


# -- the manager's side --------------------------------------------------------------------


class Manager:
    """The lifecycle manager's clients of ``/controller`` on the observer node, made once (a
    client destroyed while the observer spins can race its executor)."""

    def __init__(self, observer, processes) -> None:
        self.observer = observer
        self.processes = processes
        self.change = observer.node.create_client(ChangeState, "controller/change_state")
        self.get = observer.node.create_client(GetState, "controller/get_state")

    def _call(self, client, request):
        self.observer.wait_for(client.service_is_ready, what=f"service {client.srv_name}",
                               processes=self.processes)
        future = client.call_async(request)
        self.observer.wait_for(future.done, what=f"a response from {client.srv_name}",
                               processes=self.processes)
        return future.result()

    def transition(self, transition_id: int) -> bool:
        request = ChangeState.Request()
        request.transition.id = transition_id
        return self._call(self.change, request).success

    def state(self) -> str:
        return self._call(self.get, GetState.Request()).current_state.label

    def configure_once_joint_states_arrive(self, timeout: float = 15.0) -> int:
        """Configure until it succeeds (the controller may not have its first joint state
        yet); the number of attempts."""
        deadline = time.monotonic() + timeout
        attempts = 0
        while True:
            attempts += 1
            if self.transition(Transition.TRANSITION_CONFIGURE):
                return attempts
            if time.monotonic() > deadline:
                pytest.fail(f"configure kept failing: "
                            f"{ros_harness.tail(self.processes[-1].stderr)}")
            time.sleep(0.2)


# -- what the robot did ----------------------------------------------------------------------


def label_stamp(msg: Float64MultiArray) -> float:
    """The stamp of the joint state a command was computed from (``joints@<sec>.<nsec>``)."""
    sec, nanosec = msg.layout.dim[0].label.split("@")[1].split(".")
    return int(sec) + 1e-9 * int(nanosec)


def motion_after_first_command(commands, joint_states, processes):
    """(first command, its joint-state stamp, the largest joint motion [rad] over WINDOW
    after it, the posture it was computed from): waits until the joint states cover the
    window. The observer may miss some joint states (the plant's publisher keeps one)."""
    first = commands.wait_for(processes=processes, what="the first command")[0][1]
    t0 = label_stamp(first)
    joint_states.wait_for(lambda items: ros_harness.stamp(items[-1][1]) > t0 + WINDOW + 0.01,
                          processes=processes, what="joint_states over the window")
    stamped = [(ros_harness.stamp(m), m) for m in joint_states.messages()]
    before = [(t, m) for t, m in stamped if t <= t0 + 1e-9]
    window = [(t, m) for t, m in stamped if t0 + 1e-9 < t <= t0 + WINDOW]
    # Not commanded before t0 (inactive, standing), the robot stood where the newest one
    # before says; on a loaded machine the observer may have missed the last few hundred ms
    # (the motion is then measured from earlier: an over-estimate by what it drifted).
    assert before and before[-1][0] > t0 - 0.5, "no joint state before the first command"
    assert len(window) >= 5 and window[-1][0] > t0 + WINDOW - 0.03, (
        f"{len(window)} joint states in the window, the last at "
        f"{window[-1][0] - t0 if window else None} s")
    start = list(before[-1][1].position)
    worst = max(abs(q - q0) for _, m in window
                for q, q0 in zip(m.position, start, strict=True))
    return list(first.data), t0, worst, start


def com_x(theta1: float, theta2: float) -> float:
    """The CoM's x of the two point masses, from their positions (independent of the code)."""
    m1, m2, l1, l2 = ROBOT
    x1 = l1 * math.sin(theta1)
    x2 = x1 + l2 * math.sin(theta1 + theta2)
    return (m1 * x1 + m2 * x2) / (m1 + m2)


def sent_stamp(msg) -> float:
    """When a message was computed [s, this host's clock]: a command by the stamp of its
    joint state, a MarkerArray by its markers', the rest by their header."""
    if isinstance(msg, Float64MultiArray):
        return label_stamp(msg)
    if isinstance(msg, MarkerArray):
        return ros_harness.stamp(msg.markers[0]) if msg.markers else math.inf
    return ros_harness.stamp(msg)


def sent_after(collectors, since: float, seconds: float) -> dict[str, int]:
    """Clear, wait ``seconds``; per topic, what arrived meanwhile that was computed after
    ``since`` [s] (a starved observer may still be taking what was sent before)."""
    for c in collectors:
        c.clear()
    time.sleep(seconds)
    return {c.topic: sum(sent_stamp(m) > since for m in c.messages()) for c in collectors}


def nothing_for(collectors, seconds: float) -> dict[str, int]:
    """Clear, wait ``seconds``, return what arrived per topic."""
    for c in collectors:
        c.clear()
    time.sleep(seconds)
    return {c.topic: c.count for c in collectors}


# -- tests -------------------------------------------------------------------------------------
# observer before launcher: the processes stop first, then the observer closes without 1 kHz
# of joint_states in flight (rclpy's executor shutdown does not wait for running callbacks).


def test_a_managed_controller_engages_without_a_bump_and_disengages_silently(observer,
                                                                             launcher):
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    markers = observer.collect(MarkerArray, "zmp/markers")
    joint_states = observer.collect(JointState, "joint_states")
    quiet = [commands, diagnostics, markers]
    controller = launcher.start("controller", parameters={
        "autostart": False, "markers_rate_hz": 20.0, "diagnostics_rate_hz": 10.0})
    live = [controller]
    manager = Manager(observer, live)
    assert manager.state() == "unconfigured"
    assert all(observer.node.count_publishers(c.topic) == 0 for c in quiet)

    # No plant yet: configure fails, saying why, and the node stays unconfigured.
    assert not manager.transition(Transition.TRANSITION_CONFIGURE)
    assert manager.state() == "unconfigured"
    assert "configure failed: no joint_states received yet" in controller.stderr
    assert not manager.transition(Transition.TRANSITION_ACTIVATE)  # not from here

    plant = launcher.start("plant_simulator", parameters={"initial_state": LEAN})
    live.insert(0, plant)
    joint_states.wait_for(processes=live, what="the plant")
    manager.configure_once_joint_states_arrive()
    assert manager.state() == "inactive"
    for c in quiet:
        observer.wait_for_match(c, processes=live)
    assert nothing_for(quiet, 0.5) == {c.topic: 0 for c in quiet}, "inactive must be silent"

    # Activate: the first command holds the leaning robot where it stands.
    assert manager.transition(Transition.TRANSITION_ACTIVATE)
    assert manager.state() == "active"
    first, _, worst, posture = motion_after_first_command(commands, joint_states, live)
    print(f"\nacceleration, first activate: first command {first} rad/s^2 at joint state "
          f"{posture}; largest joint motion in {WINDOW * 1e3:g} ms: {worst * 1e3:.4f} mrad")
    assert posture == pytest.approx(LEAN[:2], abs=1e-6)
    assert first == pytest.approx([0.0, 0.0], abs=1e-9)
    assert worst <= MRAD

    # The markers: stable ids and namespaces, ADD, a lifetime, frame_id, and the values.
    def complete(items) -> bool:
        return {m.ns for m in items[-1][1].markers} == {"support", "zmp", "reference", "com"}

    array = markers.wait_for(complete, processes=live, what="all four markers")[-1][1]
    by_ns = {m.ns: m for m in array.markers}
    for m in array.markers:
        assert m.id == 0 and m.action == Marker.ADD and m.header.frame_id == "base_footprint"
        assert 0.0 < m.lifetime.sec + 1e-9 * m.lifetime.nanosec <= 1.0
    assert by_ns["support"].type == Marker.LINE_STRIP
    assert [(p.x, p.y, p.z) for p in by_ns["support"].points] == [(x, y, 0.0)
                                                                  for x, y in SUPPORT]
    assert {ns: by_ns[ns].type for ns in ("zmp", "reference", "com")} == dict.fromkeys(
        ("zmp", "reference", "com"), Marker.SPHERE)
    assert (by_ns["zmp"].color.r, by_ns["reference"].color.g, by_ns["com"].color.b) == (
        1.0, 1.0, 1.0)
    theta = joint_states.latest().position
    expected_com = com_x(theta[0], theta[1])  # 0.0257 m at 0.02 rad
    positions = {ns: by_ns[ns].pose.position for ns in ("zmp", "reference", "com")}
    assert positions["com"].x == pytest.approx(expected_com, abs=2e-5)
    assert positions["zmp"].x == pytest.approx(expected_com, abs=1e-4)  # at rest: the CoM's
    assert positions["reference"].x == pytest.approx(expected_com, abs=1e-4)  # held there
    assert all(p.y == 0.0 and p.z == 0.0 for p in positions.values())

    # Deactivate: nothing on any topic for 1 s, while the robot is pushed (its own command
    # timeout then brings it to rest at a new posture).
    assert manager.transition(Transition.TRANSITION_DEACTIVATE)
    off = time.time()
    assert manager.state() == "inactive"
    push = observer.publisher(Float64MultiArray, "push", 10)
    observer.wait_for_subscribers("push", processes=live)
    time.sleep(0.3)  # the plant's command timeout (0.2 s) passes
    push.publish(Float64MultiArray(data=[0.05, 0.0]))
    silent = sent_after(quiet, off, 1.0)
    assert silent == {c.topic: 0 for c in quiet}, silent
    time.sleep(0.5)  # the push's motion dies out (timeout damping 4/s)

    # Reactivate: again bumpless, from the new posture.
    assert manager.transition(Transition.TRANSITION_ACTIVATE)
    again, _, worst_again, moved = motion_after_first_command(commands, joint_states, live)
    print(f"acceleration, reactivate: first command {again} rad/s^2 at joint state {moved}; "
          f"largest joint motion in {WINDOW * 1e3:g} ms: {worst_again * 1e3:.4f} mrad")
    assert abs(moved[0] - LEAN[0]) > 5e-3, "the push must have moved the robot"
    assert max(abs(u) for u in again) < 0.05
    assert worst_again <= MRAD

    # Cleanup and shutdown: the publishers go away; the process still exits cleanly.
    assert manager.transition(Transition.TRANSITION_DEACTIVATE)
    assert manager.transition(Transition.TRANSITION_CLEANUP)
    assert manager.state() == "unconfigured"
    observer.wait_for(lambda: observer.node.count_publishers(commands.topic) == 0,
                      what="the command publisher gone", processes=live)
    assert manager.transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
    assert manager.state() == "finalized"
    assert "Traceback" not in controller.stderr


def test_the_position_interface_engages_from_the_measured_joints(observer, launcher):
    shared = {"command_interface": "position", "servo.bandwidth_hz": [10.0, 10.0]}
    commands = observer.collect(Float64MultiArray, "joint_position_command")
    joint_states = observer.collect(JointState, "joint_states")
    plant = launcher.start("plant_simulator", parameters={
        **shared, "initial_state": LEAN, "servo.interpolation_period": 0.002})
    controller = launcher.start("controller", parameters={**shared, "autostart": False})
    live = [plant, controller]
    manager = Manager(observer, live)
    joint_states.wait_for(processes=live, what="the plant")
    manager.configure_once_joint_states_arrive()
    observer.wait_for_match(commands, processes=live)
    assert nothing_for([commands], 0.3) == {commands.topic: 0}
    for round_ in ("first activate", "reactivate"):
        commands.clear()
        assert manager.transition(Transition.TRANSITION_ACTIVATE)
        first, _, worst, posture = motion_after_first_command(commands, joint_states, live)
        print(f"\nposition, {round_}: first command {first} rad at joint state {posture}; "
              f"largest joint motion in {WINDOW * 1e3:g} ms: {worst * 1e3:.4f} mrad")
        assert first == pytest.approx(posture, abs=1e-5)  # the setpoint: where it stands
        assert worst <= MRAD
        assert manager.transition(Transition.TRANSITION_DEACTIVATE)
        off = time.time()
        assert sent_after([commands], off, 1.0) == {commands.topic: 0}


def test_a_bad_parameter_fails_configure_and_the_node_stays_up(observer, launcher):
    controller = launcher.start("controller", parameters={"autostart": False,
                                                          "robot.m1": 0.0})
    live = [controller]
    manager = Manager(observer, live)
    assert not manager.transition(Transition.TRANSITION_CONFIGURE)
    assert manager.state() == "unconfigured"
    lines = [line for line in controller.stderr.splitlines() if "configure failed" in line]
    assert len(lines) == 1 and "parameter 'robot.m1' = 0.0: must be > 0" in lines[0], lines
    assert controller.running
