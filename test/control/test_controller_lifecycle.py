"""BalanceController.activate / deactivate / check_joints: engaging from the measured posture
without a bump, disengaging, and the joints configure checks (the node's lifecycle,
docs/safety.md "Engaging and disengaging").

The robot here is the two point masses with ideal joints (θ̈ = u for the acceleration
interface; the joint at its setpoint for position, at its velocity setpoint for velocity)
and the exact ZMP of the point masses; time is simulated at the control rate."""

from __future__ import annotations

import math

import pytest

from zmp_balance.config import controller_config
from zmp_balance.control.controller import BalanceController
from zmp_balance.control.model import RobotParameters, nonlinear_zmp
from zmp_balance.control.supervisor import Mode

NAMES = ["ankle_pitch", "waist_pitch"]
LEAN = (0.02, 0.0)
"""θ1, θ2 [rad] of a robot standing still, leaning forward a little."""
MRAD = 1e-3


class IdealRobot:
    """θ, θ̇ of the two joints driven by the command of ``interface``; ZMP exact (nonlinear)."""

    def __init__(self, interface: str, theta: tuple[float, float], rate: float) -> None:
        self.interface = interface
        self.theta = list(theta)
        self.dtheta = [0.0, 0.0]
        self.accel = [0.0, 0.0]
        self.dt = 1.0 / rate
        self.robot = RobotParameters()

    def zmp(self) -> float:
        return nonlinear_zmp(self.robot, *self.theta, *self.dtheta, *self.accel)

    def apply(self, command: list[float] | None) -> None:
        dt = self.dt
        for j in range(2):
            if self.interface == "acceleration":
                u = command[j] if command is not None else 0.0
                self.theta[j] += dt * self.dtheta[j] + 0.5 * dt * dt * u
                self.dtheta[j] += dt * u
                self.accel[j] = u
            elif command is not None and self.interface == "velocity":
                self.theta[j] += dt * command[j]
                self.dtheta[j] = command[j]
            elif command is not None:  # position: at the setpoint
                self.dtheta[j] = (command[j] - self.theta[j]) / dt
                self.theta[j] = command[j]


def feed(core: BalanceController, robot: IdealRobot, t: float) -> None:
    core.on_zmp(robot.zmp(), 0.0, t)
    core.on_joint_state(NAMES, list(robot.theta), list(robot.dtheta), t)


def run(core: BalanceController, robot: IdealRobot, t0: float, duration: float
        ) -> tuple[list[list[float]], float]:
    """Feed, tick, apply for ``duration`` [s] from ``t0``; (the commands, the largest joint
    motion from where the robot stood at t0 [rad])."""
    start = list(robot.theta)
    commands = []
    worst = 0.0
    steps = round(duration / robot.dt)
    for k in range(steps):
        t = t0 + k * robot.dt
        feed(core, robot, t)
        command = core.tick(t)
        if command is not None:
            commands.append(command)
        robot.apply(command)
        worst = max(worst, *(abs(a - b) for a, b in zip(robot.theta, start, strict=True)))
    return commands, worst


def make(interface: str = "acceleration", **values) -> tuple[BalanceController, IdealRobot]:
    config = controller_config({"command_interface": interface, **values})
    return BalanceController(config, clock=lambda: 0.0), IdealRobot(interface, LEAN,
                                                                     config.control_rate_hz)


@pytest.mark.parametrize("interface", ["acceleration", "velocity", "position"])
def test_activate_holds_a_leaning_robot_where_it_stands(interface):
    core, robot = make(interface)
    core.activate(0.0)
    commands, worst = run(core, robot, 0.0, 0.1)
    first = commands[0]
    hold = {"acceleration": [0.0, 0.0], "velocity": [0.0, 0.0], "position": list(LEAN)}
    assert first == pytest.approx(hold[interface], abs=1e-12)
    assert worst < MRAD, worst
    # The integrators were set so that the law is zero at the measured (leaning) state.
    servo = core.servos[0]
    assert servo.law(*LEAN, 0.0, 0.0, servo.z, servo.v) == pytest.approx((0.0, 0.0), abs=1e-9)


@pytest.mark.parametrize("interface", ["acceleration", "position"])
def test_without_activate_the_same_start_is_a_bump(interface):
    """Not vacuous: the controller started as before (integrators at 0) moves the leaning
    robot by more than the 1 mrad in the first 100 ms (the LQ law at 0.02 rad of lean)."""
    core, robot = make(interface)
    commands, worst = run(core, robot, 0.0, 0.1)
    assert worst > MRAD, worst
    assert max(abs(u) for u in commands[0]) > 1e-3


def test_deactivate_stops_the_commands_and_activate_is_bumpless_again():
    core, robot = make("acceleration")
    core.activate(0.0)
    run(core, robot, 0.0, 0.5)
    core.on_reference(0.05, 0.0, 0.5)  # a reference sent: the robot moves towards it
    run(core, robot, 0.5, 1.0)
    assert max(abs(a - b) for a, b in zip(robot.theta, LEAN, strict=True)) > 0.01
    z_before = core.servos[0].z
    core.deactivate()
    assert not core.active
    feed(core, robot, 1.5)
    assert core.tick(1.5) is None  # inputs fresh, but inactive: nothing to publish
    # The robot's drives bring it to rest (its command timeout) while the controller is off.
    robot.dtheta = [0.0, 0.0]
    robot.accel = [0.0, 0.0]
    moved = list(robot.theta)
    core.activate(2.0)
    assert core.supervisor.mode is Mode.WAITING
    assert core.tick(2.0) is None  # the inputs before activate are forgotten: waiting
    core.on_joint_state(NAMES, list(robot.theta), [0.0, 0.0], 2.001)
    assert core.tick(2.002) is None  # a joint state, but no measured ZMP since activate
    commands, worst = run(core, robot, 2.004, 0.1)
    assert commands[0] == pytest.approx([0.0, 0.0], abs=1e-12)
    assert worst < MRAD, worst
    assert core.servos[0].z != z_before  # a fresh transfer at the new posture
    # The reference sent before stays the target: the robot then goes on towards it.
    assert core.supervisor.sagittal.reference == pytest.approx(0.05)
    assert robot.theta != moved


def test_a_reference_nobody_sent_is_taken_again_from_the_measured_zmp():
    core, robot = make("acceleration")
    core.activate(0.0)
    run(core, robot, 0.0, 0.05)
    held = core.supervisor.sagittal.reference
    assert held == pytest.approx(robot.zmp(), abs=1e-6)
    core.deactivate()
    robot.theta = [-0.01, 0.02]
    robot.dtheta = [0.0, 0.0]
    core.activate(1.0)
    run(core, robot, 1.0, 0.05)
    assert core.supervisor.sagittal.reference == pytest.approx(robot.zmp(), abs=1e-4)
    assert core.supervisor.sagittal.reference != pytest.approx(held, abs=1e-4)


def test_reactivated_position_setpoints_restart_from_the_measured_joints():
    core, robot = make("position")
    core.activate(0.0)
    run(core, robot, 0.0, 0.2)
    core.deactivate()
    robot.theta = [0.05, -0.1]  # moved by hand while the controller was off
    robot.dtheta = [0.0, 0.0]
    core.activate(1.0)
    commands, worst = run(core, robot, 1.0, 0.1)
    assert commands[0] == pytest.approx([0.05, -0.1], abs=1e-12)
    assert worst < MRAD, worst


def test_the_support_mpc_starts_bumpless_too():
    core, robot = make("acceleration", balance_mode="mpc")
    core.activate(0.0)
    commands, worst = run(core, robot, 0.0, 0.1)
    assert commands[0] == pytest.approx([0.0, 0.0], abs=1e-9)
    assert worst < MRAD, worst


def test_two_planes_start_from_zero_on_both():
    config = controller_config({"planes": ["sagittal", "lateral"]})
    core = BalanceController(config, clock=lambda: 0.0)
    core.activate(0.0)
    names = [*NAMES, "ankle_roll", "waist_roll"]
    positions = [0.02, 0.0, 0.01, -0.02]
    core.on_zmp(0.015, -0.01, 0.0)
    core.on_joint_state(names, positions, [0.0] * 4, 0.0)
    assert core.tick(0.0) == pytest.approx([0.0] * 4, abs=1e-9)


# -- configure's joint check ---------------------------------------------------------------


def check(values: dict | None = None, names=NAMES, positions=(0.0, 0.0), velocities=(0.0, 0.0)):
    core = BalanceController(controller_config(values or {}), clock=lambda: 0.0)
    return core.check_joints(names, positions, velocities)


def test_check_joints_accepts_a_standing_robot():
    assert check(positions=LEAN) is None
    assert check(names=["x", *NAMES], positions=(math.nan, 0.1, -0.2),
                 velocities=(0.0, 0.0, 0.0)) is None  # other joints are not read


def test_check_joints_without_a_joint_state():
    core = BalanceController(controller_config({}), clock=lambda: 0.0)
    assert "no joint_states received yet" in core.check_joints(None)


@pytest.mark.parametrize(("kwargs", "expected"), [
    ({"names": ["ankle_pitch"], "positions": (0.0,), "velocities": (0.0,)},
     "joint 'waist_pitch' is not in joint_states (names ['ankle_pitch'])"),
    ({"positions": (0.0, math.nan)},
     "joint 'waist_pitch': position nan rad, velocity 0.0 rad/s: must be finite"),
    ({"velocities": (math.inf, 0.0)},
     "joint 'ankle_pitch': position 0.0 rad, velocity inf rad/s: must be finite"),
    ({"velocities": ()},
     "joint_states has 2 names but 2 positions and 0 velocities: the controller needs one"),
    ({"positions": (0.6, 0.0)},
     "joint 'ankle_pitch' at 0.6 rad: outside joint_position_limits [-0.5, 0.5] rad (theta1)"),
    ({"positions": (0.0, -1.6)},
     "joint 'waist_pitch' at -1.6 rad: outside joint_position_limits [-1.5, 1.5] rad (theta2)"),
])
def test_check_joints_names_the_joint_and_the_rule(kwargs, expected):
    assert expected in check(**kwargs)


def test_check_joints_uses_the_model_angles_of_groups_and_checks_posture_joints():
    values = {"joint_names": ["l_ankle", "r_ankle", "hip"], "joint_groups": [2, 1],
              "joint_signs": [-1.0, -1.0, 1.0], "joint_offsets": [0.1, 0.1, 0.0],
              "posture.joint_names": ["knee"], "posture.positions": [0.3]}
    names = ["l_ankle", "r_ankle", "hip", "knee"]
    # q = 0.5 is θ1 = −(0.5 − 0.1) = −0.4: inside [−0.5, 0.5] although q alone is not far.
    assert check(values, names, (0.5, 0.5, 0.0, 0.3), (0.0,) * 4) is None
    # q = 0.7 is θ1 = −0.6: outside.
    assert check(values, names, (0.5, 0.7, 0.0, 0.3), (0.0,) * 4) == (
        "joint 'r_ankle' at 0.7 rad, theta1 = -0.6 rad: outside joint_position_limits "
        "[-0.5, 0.5] rad (theta1)")
    assert check(values, names[:3], (0.5, 0.5, 0.0), (0.0,) * 3).startswith(
        "joint 'knee' is not in joint_states")
    assert "must be finite" in check(values, names, (0.5, 0.5, 0.0, math.nan), (0.0,) * 4)


def test_check_joints_of_the_lateral_plane_name_its_limits():
    values = {"planes": ["sagittal", "lateral"]}
    names = [*NAMES, "ankle_roll", "waist_roll"]
    assert check(values, names, (0.0, 0.0, 0.0, 0.0), (0.0,) * 4) is None
    assert "lateral.joint_position_limits" in check(values, names, (0.0, 0.0, 0.9, 0.0),
                                                    (0.0,) * 4)
