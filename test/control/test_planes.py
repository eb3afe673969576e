"""Planes without ROS: the parameters of the lateral plane, one watchdog over both planes'
supervisors, and both planes closed around the point-mass plants (the lateral sign checked
against the REP 103 rotation of the links, derived here with rotation matrices)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zmp_balance.config import controller_config, plant_config
from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.control.law import ServoController, rest_command
from zmp_balance.control.supervisor import Mode, Rejection, Supervisor
from zmp_balance.errors import ParameterError
from zmp_balance.plants.plant import make_plant

K = np.array([[40.0, 9.0, 19.0, 3.7, -40.0, -0.7], [-118.0, -20.0, -41.0, -6.3, 123.0, 3.3]])
NAMES = ["ankle_pitch", "waist_pitch", "ankle_roll", "waist_roll"]
TWO = {"planes": ["sagittal", "lateral"]}


def two_planes(**overrides) -> Supervisor:
    config = controller_config({**TWO, **overrides})
    return Supervisor(config, [ServoController(K, c.acceleration_limits) for c in config.planes])


# -- parameters ------------------------------------------------------------------------------


def test_the_lateral_plane_has_its_own_parameters_and_its_support_interval_mirrored():
    config = controller_config({
        **TWO, "lateral.robot.l1": 0.9, "lateral.weights.W": 500.0,
        "lateral.support_interval": [-0.04, 0.06], "lateral.acceleration_limits": [5.0, 20.0],
        "lateral.joint_names": ["r", "w"]})
    sagittal, lateral = config.planes
    assert config.plane_names == ("sagittal", "lateral")
    assert lateral.robot.l1 == 0.9 and sagittal.robot.l1 == 1.0
    assert lateral.weights.W == 500.0 and sagittal.weights.W == 1000.0
    assert lateral.acceleration_limits == (5.0, 20.0) and lateral.joints.names == ("r", "w")
    assert lateral.support_interval == (-0.06, 0.04)  # p = -y
    assert (lateral.axis, lateral.sign) == (1, -1.0)
    assert sagittal.support_interval == (-0.05, 0.2) and (sagittal.axis, sagittal.sign) == (0, 1)
    assert config.joint_names == ("ankle_pitch", "waist_pitch", "r", "w")
    assert controller_config({}).plane_names == ("sagittal",)


@pytest.mark.parametrize(("values", "message"), [
    ({"planes": ["lateral"]}, "parameter 'planes' = ['lateral']: must be [sagittal] or"),
    ({**TWO, "lateral.robot.m2": 0.0}, "parameter 'lateral.robot.m2' = 0.0: must be > 0"),
    ({**TWO, "lateral.support_interval": [0.1, -0.1]},
     "parameter 'lateral.support_interval' = [0.1, -0.1]: must be [low, high]"),
    ({**TWO, "lateral.joint_names": ["waist_pitch", "x"]},
     "parameter 'lateral.joint_names' = ['waist_pitch', 'x']: must differ from joint_names"),
    ({**TWO, "support_polygon": [0.0, 0.0, 0.1, 0.0]}, "parameter 'support_polygon' = [0.0, "),
    ({**TWO, "support_polygon": [0.2, 0.05, 0.2, -0.05, -0.05, -0.05]},
     "parameter 'support_polygon' = [0.2, 0.05, 0.2, -0.05, -0.05, -0.05]: support polygon "
     "must be convex with its vertices counterclockwise"),
    ({**TWO, "posture.joint_names": ["knee", "ankle_roll"], "posture.positions": [0.3, 0.0]},
     "parameter 'posture.joint_names' = ['knee', 'ankle_roll']: must not name joints of the "
     "joint groups"),
    ({**TWO, "posture.joint_names": ["knee"], "posture.positions": []},
     "parameter 'posture.positions' = []: must be 1 angles"),
    ({**TWO, "lateral.weights.R_tilde": [1.0]},
     "parameter 'lateral.weights.R_tilde' = "),
])
def test_bad_lateral_parameters_are_named(values, message):
    with pytest.raises(ParameterError) as error:
        controller_config(values)
    assert str(error.value).startswith(message)


def test_a_support_polygon_clamps_the_reference_inside_it_less_the_margin():
    # A diamond: the corner (0.2, 0.05) of the rectangle is outside it.
    diamond = [0.0, -0.08, 0.16, 0.0, 0.0, 0.08, -0.04, 0.0]
    config = controller_config({**TWO, "support_polygon": diamond, "reference_margin": 0.01})
    assert config.support_polygon == ((0.0, -0.08), (0.16, 0.0), (0.0, 0.08), (-0.04, 0.0))
    assert controller_config({"support_polygon": diamond}).support_polygon is None  # x only
    sup = Supervisor(config, [ServoController(K, c.acceleration_limits) for c in config.planes])
    sup.on_reference(0.02, 0.01)  # inside: kept
    assert (sup.planes[0].reference, -sup.planes[1].reference) == (0.02, 0.01)
    sup.on_reference(0.12, 0.06)  # outside: the nearest point of the diamond less 1 cm
    x, y = sup.planes[0].reference, -sup.planes[1].reference
    # The edge (0.16, 0) - (0, 0.08) has the outward normal (1, 2)/sqrt(5) and offset
    # 0.16/sqrt(5); shrunk by 0.01: (x + 2 y)/sqrt(5) = 0.16/sqrt(5) - 0.01, and the nearest
    # point lies along the normal from (0.12, 0.06), inside the edge's span.
    r5 = math.sqrt(5.0)
    assert (x + 2 * y) / r5 == pytest.approx(0.16 / r5 - 0.01, abs=1e-12)
    assert (0.12 - x) * 2 == pytest.approx(0.06 - y, abs=1e-12)  # (dx, dy) parallel to (1, 2)
    sup.on_reference(0.2, 0.05)  # nearest to the shrunk corner on the x axis
    corner = 0.16 - 0.01 * r5  # (x + 2y) and (x - 2y) both 0.16 - 0.01 sqrt(5)
    assert (sup.planes[0].reference, -sup.planes[1].reference) == pytest.approx((corner, 0.0),
                                                                                abs=1e-12)


def test_the_plant_takes_the_lateral_plane_on_every_engine_and_one_robot_on_mujoco():
    for values in ({"point_mass.tipping": True}, {"command_interface": "velocity"},
                   {"engine": "mujoco", "command_interface": "position",
                    "servo.bandwidth_hz": [2.0, 2.0]}):
        assert plant_config({**TWO, **values}).plane_names == ("sagittal", "lateral")
    with pytest.raises(ParameterError) as error:  # the generated 3-D robot is one set of bodies
        plant_config({**TWO, "engine": "mujoco", "lateral.robot.l2": 0.4})
    assert str(error.value).startswith("parameter 'lateral.robot.l2' = 0.4: must equal "
                                       "robot.l2 (0.5) with engine mujoco")
    config = plant_config({**TWO, "noise.seed": 3})
    assert config.noise.seed == 3  # plane k draws from seed + k (plants/plant.py)


# -- one watchdog ----------------------------------------------------------------------------


def test_a_stale_lateral_input_makes_every_plane_safe_and_both_resume_together():
    sup = two_planes(state_timeout=0.1)
    assert sup.tick(0.0) is None  # waiting
    state, now = [0.01, 0.02, -0.01, 0.03], 0.0
    velocities = [0.1, -0.2, 0.3, -0.4]
    for _ in range(50):
        now += 0.002
        assert sup.on_joint_state(NAMES, state, velocities, now) is None
        assert sup.on_zmp(0.0, 0.0, now) is None
        command = sup.tick(now)
        assert command is not None and len(command) == 4
    assert sup.mode is Mode.ACTIVE
    # The roll joints vanish from joint_states: the lateral plane rejects them, the sagittal
    # plane still reads its joints, but the whole robot goes safe once they are stale.
    for _ in range(100):
        now += 0.002
        rejected = sup.on_joint_state(NAMES[:2], state[:2], velocities[:2], now)
        assert rejected is not None and rejected[0] is sup.planes[1]
        assert rejected[1] is Rejection.MISSING_JOINT
        sup.on_zmp(0.0, 0.0, now)
        command = sup.tick(now)
    assert sup.mode is Mode.SAFE
    assert all(s.mode is Mode.SAFE for s in sup.planes)
    # The sagittal command is the rest command of its measured (fresh) rates: damping only.
    assert tuple(command[:2]) == rest_command(velocities[0], velocities[1], 4.0, (10.0, 30.0))
    for _ in range(10):
        now += 0.002
        sup.on_joint_state(NAMES, state, velocities, now)
        sup.on_zmp(0.0, 0.0, now)
        sup.tick(now)
    assert all(s.mode is Mode.RESUMING for s in sup.planes)
    assert [s.counters.safe_mode_entries for s in sup.planes] == [1, 1]


def test_the_lateral_plane_reads_minus_y():
    sup = two_planes()
    sup.on_zmp(0.02, 0.03, 0.0)
    sup.on_reference(0.05, -0.04)
    assert sup.sagittal.zmp == 0.02 and sup.planes[1].zmp == -0.03
    assert sup.sagittal.reference == 0.05 and sup.planes[1].reference == 0.04
    sup.on_reference(0.05, 0.2)  # y clamped to the lateral interval [-0.05, 0.05] less 0.01
    assert sup.planes[1].reference == pytest.approx(-0.04)
    assert sup.on_zmp(0.0, math.nan, 0.0) == (sup.planes[1], Rejection.NON_FINITE)


# -- both planes closed around the point-mass plants -----------------------------------------


def rotated_com_y(m1, m2, l1, l2, roll1, roll2) -> float:
    """y of the centre of mass of the two links rolled about +x (REP 103 rotation matrices)."""
    def rx(a):
        return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)],
                         [0, math.sin(a), math.cos(a)]])
    up = np.array([0.0, 0.0, 1.0])
    r1 = rx(roll1) @ (l1 * up)
    r2 = r1 + rx(roll1 + roll2) @ (l2 * up)
    return float((m1 * r1[1] + m2 * r2[1]) / (m1 + m2))


def test_the_plant_rolled_has_its_zmp_where_the_rotated_links_put_it():
    plant = make_plant(plant_config({
        **TWO, "lateral.robot.m1": 35.0, "lateral.robot.m2": 35.0, "lateral.robot.l1": 0.9,
        "lateral.robot.l2": 0.35, "lateral.initial_state": [0.05, -0.1, 0.0, 0.0]}))
    sample = plant.sample()
    # At rest the ZMP is the centre of mass: a positive roll takes it to -y.
    want = rotated_com_y(35.0, 35.0, 0.9, 0.35, 0.05, -0.1)
    assert want < 0.0
    assert sample.zmp[1] == pytest.approx(want, abs=1e-12)
    from zmp_balance.control.wrench import zmp_from_wrench
    assert zmp_from_wrench(sample.force, sample.torque) == pytest.approx((0.0, want), abs=1e-12)
    assert sample.force[2] == pytest.approx(70.0 * 9.81)


def test_both_planes_track_x_y_on_the_plants_and_settle_where_the_rotated_links_say():
    values = {**TWO, "lateral.robot.l1": 0.9, "lateral.robot.l2": 0.35}
    config = controller_config(values)
    plant = make_plant(plant_config(values))
    sup = Supervisor(config, [
        ServoController(two_mass_servo_design(c.robot, c.weights, 500.0).K,
                        c.acceleration_limits) for c in config.planes])
    sup.on_reference(0.1, 0.03)
    for k in range(4000):  # 8 s at 500 Hz, the plants at 1 kHz
        now = 0.002 * k
        plant.advance_to(now)
        s = plant.sample()
        sup.on_joint_state(NAMES, list(s.positions), list(s.velocities), now)
        sup.on_zmp(s.zmp[0], s.zmp[1], now)
        command = sup.tick(now)
        if command is not None:
            plant.command(command, now)
    assert s.zmp == pytest.approx((0.1, 0.03), abs=1e-4)
    # Standing still at y = 0.03: the centre of mass is there, the roll angle negative.
    roll1, roll2 = s.positions[2:]
    assert roll2 == pytest.approx(0.0, abs=1e-3)  # the v integrator brings theta2 to 0
    assert rotated_com_y(30.0, 40.0, 0.9, 0.35, roll1, roll2) == pytest.approx(0.03, abs=1e-4)
    assert roll1 < 0.0


def test_zmp_source_wrench_feeds_both_planes_from_the_foot_wrench():
    values = {**TWO, "zmp_source": "wrench", "lateral.robot.l1": 0.9}
    config = controller_config(values)
    plant = make_plant(plant_config(values))
    sup = Supervisor(config, [
        ServoController(two_mass_servo_design(c.robot, c.weights, 500.0).K,
                        c.acceleration_limits) for c in config.planes])
    sup.on_reference(0.1, -0.03)
    for k in range(4000):
        now = 0.002 * k
        plant.advance_to(now)
        s = plant.sample()
        sup.on_joint_state(NAMES, list(s.positions), list(s.velocities), now)
        assert sup.on_wrench(0, "foot_ft", s.force, s.torque, now) is None
        assert sup.planes[1].zmp == pytest.approx(-s.zmp[1], abs=1e-12)  # the wrench's y
        command = sup.tick(now)
        if command is not None:
            plant.command(command, now)
    assert s.zmp == pytest.approx((0.1, -0.03), abs=1e-4)
    assert s.positions[2] > 0.0  # the centre of mass at -y: a positive roll
