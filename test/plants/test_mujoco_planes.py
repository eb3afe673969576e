"""The MuJoCo physics with both planes against hand calculations and the point-mass plant:
statics of a pitched and rolled robot (the CoP under the CoM, the hinge torques holding it),
the signs of the lateral CoP (REP 103), exact hinge accelerations, a small lateral step closed
around it against the point-mass lateral plane, the model's joints and foot, the same robot
from a model file, and position and velocity drives on the four hinges."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from zmp_balance.config import controller_config, plant_config
from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.control.law import ServoController
from zmp_balance.control.wrench import zmp_from_wrench
from zmp_balance.errors import ParameterError
from zmp_balance.plants.mujoco import MujocoPhysics, robot_mjcf
from zmp_balance.plants.plant import Plant, make_plant

M1, M2, L1, L2, G = 30.0, 40.0, 1.0, 0.5, 9.81  # the paper's robot, both planes
FOOT = 0.2  # kg
X_FOOT, Y_FOOT, Z_FOOT = 0.075, 0.0, 0.01  # box centre: x [-0.05, 0.2], y [-0.05, 0.05], 2 cm
TWO = {"planes": ["sagittal", "lateral"], "engine": "mujoco", "command_timeout": 100.0}


def make(**overrides) -> Plant:
    return make_plant(plant_config({**TWO, **overrides}))


def physics(plant: Plant) -> MujocoPhysics:
    assert isinstance(plant.physics, MujocoPhysics)
    return plant.physics


def rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def masses(theta1, theta2, phi1, phi2, foot=None, ankle=None):
    """m1 and m2 by hand: R1 = F R_x(φ1) R_y(θ1), R2 = R1 R_x(φ2) R_y(θ2) (roll next to the
    foot, docs/planes.md; F the foot's orientation, the ankle at ``ankle``)."""
    foot = np.eye(3) if foot is None else foot
    ankle = np.zeros(3) if ankle is None else ankle
    r1 = foot @ rx(phi1) @ ry(theta1)
    r2 = r1 @ rx(phi2) @ ry(theta2)
    p1 = ankle + r1 @ [0.0, 0.0, L1]
    return p1, p1 + r2 @ [0.0, 0.0, L2], r1


def test_the_model_has_two_hinges_per_joint_roll_first_and_the_lateral_foot():
    plant = make()
    assert physics(plant).computed_torque == "contacts"  # auto, two planes
    assert plant.joint_names == ("ankle_pitch", "waist_pitch", "ankle_roll", "waist_roll")
    m = physics(plant).model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    assert names == ["foot_free", "ankle_roll", "ankle_pitch", "waist_roll", "waist_pitch"]
    axes = {n: tuple(m.jnt_axis[j]) for j, n in enumerate(names) if n != "foot_free"}
    assert axes["ankle_roll"] == axes["waist_roll"] == (1.0, 0.0, 0.0)
    assert axes["ankle_pitch"] == axes["waist_pitch"] == (0.0, 1.0, 0.0)
    armature = {n: float(m.dof_armature[m.jnt_dofadr[j]]) for j, n in enumerate(names)}
    assert armature["ankle_roll"] == armature["ankle_pitch"] == 2.0  # ARMATURE_PLANES
    assert armature["waist_roll"] == armature["waist_pitch"] == 1.0
    sole = m.geom("sole")
    np.testing.assert_allclose(sole.size, [0.125, 0.05, 0.01])
    np.testing.assert_allclose(sole.pos, [X_FOOT, Y_FOOT, Z_FOOT])
    # An off-centre lateral support interval [-0.03, 0.07] (y) moves and sizes the sole.
    sole = physics(make(**{"lateral.support_interval": [-0.03, 0.07]})).model.geom("sole")
    np.testing.assert_allclose(sole.size[1], 0.05)
    np.testing.assert_allclose(sole.pos[1], 0.02)


def test_at_rest_the_cop_is_under_the_centre_of_mass_and_the_hinges_hold_it():
    pitch, roll = (0.02, -0.04), (0.06, -0.15)
    plant = make(initial_state=[*pitch, 0.0, 0.0],
                 **{"lateral.initial_state": [*roll, 0.0, 0.0]})
    p1, p2, _ = masses(*pitch, *roll)
    com = (M1 * p1 + M2 * p2 + FOOT * np.array([X_FOOT, Y_FOOT, Z_FOOT])) / (M1 + M2 + FOOT)
    assert com[1] < -0.02  # a positive roll leans the robot towards -y (REP 103)
    engine = physics(plant)
    foot_id = engine.model.body("foot").id
    xs, ys, taus = [], [], []
    for k in range(300):
        plant.command([0.0, 0.0, 0.0, 0.0], k * 1e-3)
        plant.advance_to((k + 1) * 1e-3)
        sample = plant.sample()
        xs.append(sample.zmp[0])
        ys.append(sample.zmp[1])
        taus.append(engine.tau[2:])  # the roll hinges'
        # Statics of the links above each hinge: the torque holding the weight's moment.
        if k == 150:
            wrench = (sample.force, sample.torque)
            # The foot as it sits in the soft floor (sunk, tilted 0.3 mrad): its pose only.
            foot = engine.data.xmat[foot_id].reshape(3, 3).copy()
            ankle = engine.data.xpos[foot_id].copy()
    # The CoM with the foot as it sits in the soft floor (sunk, tilted by the off-centre load):
    # the CoP within 0.5 mm of it on average over the 0.3 s (the robot held rigid rocks a
    # little on the contact), 1 mm at every sample.
    q1, q2, _ = masses(*pitch, *roll, foot, ankle)
    foot_com = ankle + foot @ [X_FOOT, Y_FOOT, Z_FOOT]
    com = (M1 * q1 + M2 * q2 + FOOT * foot_com) / (M1 + M2 + FOOT)
    assert np.mean(xs) == pytest.approx(com[0], abs=5e-4)
    assert np.mean(ys) == pytest.approx(com[1], abs=5e-4)
    assert max(abs(x - com[0]) for x in xs) < 1e-3
    assert max(abs(y - com[1]) for y in ys) < 1e-3
    # The ankle F/T wrench's CoP (ankle at the origin) is the floor's CoP, both coordinates.
    x_ft, y_ft = zmp_from_wrench(*wrench)
    assert x_ft == pytest.approx(xs[150], abs=1e-3) and y_ft == pytest.approx(ys[150], abs=1e-3)
    # The hinges did not move (exact computed torque), the commanded accelerations being 0.
    positions = plant.measure().positions
    assert positions[2:] == pytest.approx(roll, abs=1e-9)
    assert positions[:2] == pytest.approx(pitch, abs=1e-9)
    # Each roll hinge holds the weight's moment about its axis: τ = −axis · Σ r × m g, r from
    # a point on the axis (the ankle roll axis is +x at the ankle; the waist roll axis is the
    # lower link's x, R1 e_x, at m1).
    p1, p2, r1 = masses(*pitch, *roll, foot, ankle)
    weight = np.array([0.0, 0.0, -G])
    ankle_axis = foot @ [1.0, 0.0, 0.0]
    waist_axis = r1 @ [1.0, 0.0, 0.0]
    tau_waist = -waist_axis @ np.cross(p2 - p1, M2 * weight)
    tau_ankle = -ankle_axis @ (np.cross(p1 - ankle, M1 * weight)
                               + np.cross(p2 - ankle, M2 * weight))
    tau_roll = np.mean(taus, axis=0)  # over the rocking, as the CoP
    assert tau_roll[1] == pytest.approx(tau_waist, rel=1e-2)
    assert tau_roll[0] == pytest.approx(tau_ankle, rel=1e-2)
    # The robot leans to −y (positive ankle roll): the ankle holds it back with τ < 0; the
    # negative waist roll puts m2 at +y of m1: τ > 0.
    assert tau_roll[0] < 0.0 < tau_roll[1]


@pytest.mark.parametrize("index, towards", [(2, +1.0), (3, +1.0)])
def test_a_positive_roll_acceleration_moves_the_cop_to_plus_y(index, towards):
    """Accelerating the links towards −y (positive roll: ÿ = −z φ̈) needs the floor to push
    them from the +y side: the CoP moves to +y, p = −y to −p, as +pitch moves x to −x."""
    plant = make()
    engine = physics(plant)
    y0 = engine.cop()[1]
    u = [0.0, 0.0, 0.0, 0.0]
    u[index] = 0.05
    for k in range(40):
        plant.command(u, k * 1e-3)
        plant.advance_to((k + 1) * 1e-3)
        # The hinge accelerations are the command, exactly, whatever the foot does.
        np.testing.assert_allclose(engine.data.qacc[list(engine._dofs)], [0.0, 0.0, *u[2:]],
                                   atol=1e-9)
    assert towards * (engine.cop()[1] - y0) > 2e-4
    assert plant.sample().zmp[1] > 0.0  # the lateral plane's p = −y < 0
    assert abs(engine.cop()[0]) < 2e-4  # the sagittal CoP stays (the planes at rest decouple)


def _servo_run(plant, step_y: float, duration: float) -> np.ndarray:
    """The lateral servo (the paper's design, 500 Hz) closed around ``plant``, the sagittal
    servo holding x at 0; rows t, y, φ1."""
    config = controller_config({"planes": ["sagittal", "lateral"]})
    laws = [ServoController(two_mass_servo_design(c.robot, c.weights, 500.0).K,
                            c.acceleration_limits) for c in config.planes]
    rows = []
    for k in range(round(duration * 500)):
        t = k / 500
        plant.advance_to(t)
        s = plant.sample()
        u = []
        for j, (law, ref) in enumerate(zip(laws, (0.0, -step_y), strict=True)):
            plane = plant.config.planes[j]
            p = plane.sign * s.zmp[plane.axis]  # the plane's ZMP coordinate: x, or −y
            o = law.step(*s.positions[2 * j:2 * j + 2], *s.velocities[2 * j:2 * j + 2], p, ref,
                         0.002 if k else 0.0)
            u += [o.u1, o.u2]
        plant.command(u, t)
        rows.append((t, s.zmp[1], s.positions[2], s.zmp[0]))
    return np.array(rows)


def test_a_small_lateral_step_is_the_point_mass_lateral_plants():
    step = 0.01
    rigid = _servo_run(make(), step, 3.0)
    point = _servo_run(make_plant(plant_config(
        {"planes": ["sagittal", "lateral"], "command_timeout": 100.0})), step, 3.0)
    # The rigid bodies (spheres, a foot on a soft floor) against the point masses: the roll
    # angle within 1.5 % of its peak (21 mrad; measured 0.6 %), the CoP within 6 % of the step
    # (measured 4.2 %: the sole's compliance lags the CoP in the undershoot) and on the
    # reference at the end (0.6 % off after 3 s).
    peak = np.abs(point[:, 2]).max()
    assert peak > 0.015
    assert np.abs(rigid[:, 2] - point[:, 2]).max() < 0.015 * peak
    assert np.abs(rigid[:, 1] - point[:, 1]).max() < 0.06 * step
    assert rigid[-1, 1] == pytest.approx(step, rel=0.02)
    assert np.abs(rigid[:, 3]).max() < 2e-4  # x untouched


def test_the_generated_robot_is_one_robot():
    with pytest.raises(ParameterError) as error:
        plant_config({**TWO, "lateral.robot.m1": 35.0})
    assert str(error.value).startswith("parameter 'lateral.robot.m1' = 35.0: must equal robot.m1")


def test_hip_pushes_move_the_cop_the_way_they_push():
    for axis in (0, 1):
        plant = make()
        start = physics(plant).cop()
        assert plant.push_hip(axis, 0.02)  # 20 N for 1 ms: the CoP stays on the sole
        plant.command([0.0, 0.0, 0.0, 0.0], 0.0)
        plant.advance_to(1e-3)
        cop = physics(plant).cop()
        moved = (cop[0] - start[0], cop[1] - start[1])
        # A +x (+y) force at the hip, 1 m up, is resisted by the floor pushing back at the
        # sole: the ground moment tips the CoP towards +x (+y) (the robot leans that way).
        assert moved[axis] > 2e-4 and abs(moved[1 - axis]) < 0.1 * moved[axis]


def _script(plant: Plant) -> list:
    """0.3 s of small commands on all four hinges, a hip push along x and one along y."""
    samples = []
    for k in range(300):
        if k == 50:
            assert plant.push_hip(0, 2.0)
        if k == 150:
            assert plant.push_hip(1, -1.5)
        plant.command([0.05 * math.sin(0.02 * k), -0.1 * math.sin(0.03 * k),
                       0.04 * math.sin(0.025 * k), -0.05 * math.sin(0.015 * k)], plant.time)
        plant.step()
        if k % 50 == 49:
            samples.append(plant.sample())
    return samples


def test_the_generated_robot_from_a_model_file_moves_bit_for_bit_as_generated(tmp_path):
    """Both planes from mujoco.model_file (the generated 3-D MJCF written out): the same
    model, so the same trajectory, to the last bit."""
    path = tmp_path / "robot3d.xml"
    path.write_text(robot_mjcf(plant_config(TWO)))
    generated = make()
    from_file = make(**{"mujoco.model_file": str(path)})
    assert physics(from_file).computed_torque == "contacts"
    a, b = _script(generated), _script(from_file)
    assert a == b
    assert max(abs(s.zmp[1]) for s in a) > 1e-3  # the y push moved the CoP
    assert physics(generated).data.qpos.tolist() == physics(from_file).data.qpos.tolist()


# The generated 3-D robot's hinge inertias at q = 0 by hand (the mass matrix's diagonal, the
# foot held): the spheres are isotropic, so a roll hinge's equals its pitch hinge's.
ANKLE_INERTIA = M1 * L1**2 + 0.4 * M1 * 0.1**2 + M2 * (L1 + L2) ** 2 + 0.4 * M2 * 0.15**2 + 2.0
WAIST_INERTIA = M2 * L2**2 + 0.4 * M2 * 0.15**2 + 1.0
# Gravity's linearised (destabilising) stiffness of a plane's hinges about upright, in the
# links' absolute angles: the same for pitch and roll.
GRAVITY = G * np.array([[M1 * L1 + M2 * (L1 + L2), M2 * L2], [M2 * L2, M2 * L2]])


def _foot_angles(plant: Plant) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """The foot's orientation, position and its small (pitch, roll) on the soft floor."""
    engine = physics(plant)
    foot = engine.model.body("foot").id
    rotation = engine.data.xmat[foot].reshape(3, 3).copy()
    return rotation, engine.data.xpos[foot].copy(), (float(rotation[0, 2]),
                                                     float(-rotation[1, 2]))


def _com_xy(plant: Plant, q) -> np.ndarray:
    """The CoM (x, y) of joint angles q = [θ1, θ2, φ1, φ2] on the foot as it sits now, in
    the plant's frame (the initial sole origin)."""
    rotation, ankle, _ = _foot_angles(plant)
    p1, p2, _ = masses(*q, rotation, ankle)
    foot_com = ankle + rotation @ [X_FOOT, Y_FOOT, Z_FOOT]
    com = (M1 * p1 + M2 * p2 + FOOT * foot_com) / (M1 + M2 + FOOT)
    return com[:2] - physics(plant).origin


def test_two_planes_of_position_drives_hold_a_small_step_where_the_statics_say():
    """A 2 Hz position drive on each of the four hinges (k_p = I ω² with I by hand), a small
    step (2 mrad pitch, −1.5 mrad roll at the ankles) held for 2 s: the drives stand off by
    gravity's pull, K_p (r − θ) + G (θ + foot tilt) = 0 per plane (θ1 5 % past its
    setpoint), and the CoP (x, y) is the CoM of those angles on the foot."""
    bandwidth = 2.0
    plant = make(command_interface="position", **{"servo.bandwidth_hz": [bandwidth] * 2})
    omega = 2 * math.pi * bandwidth
    inertia = (ANKLE_INERTIA, WAIST_INERTIA) * 2
    assert physics(plant).inertia == pytest.approx(inertia, rel=1e-9)
    assert physics(plant).kp == pytest.approx([i * omega**2 for i in inertia], rel=1e-9)
    r = np.array([2e-3, 0.0, -1.5e-3, 0.0])
    plant.command(list(r), 0.0)
    for _ in range(2000):
        plant.step()
    _, _, tilts = _foot_angles(plant)
    kp = np.diag([ANKLE_INERTIA * omega**2, WAIST_INERTIA * omega**2])
    statics = np.concatenate([
        np.linalg.solve(kp - GRAVITY, kp @ r[2 * k:2 * k + 2] + GRAVITY @ [tilts[k], 0.0])
        for k in range(2)])
    q = np.array(plant.measure().positions)
    assert q == pytest.approx(statics, abs=1e-3 * 2e-3)  # 1e-8 rad measured
    assert q[0] > 1.04 * r[0] and q[1] > 0.1 * r[0]  # gravity's pull, not the setpoint
    assert abs(tilts[0]) < 2e-4 and abs(tilts[1]) < 2e-4
    s = plant.sample()
    assert np.array(s.zmp) == pytest.approx(_com_xy(plant, statics), abs=2e-5)  # 4 µm seen
    # +2 mrad pitch leans forward (+x), −1.5 mrad roll to +y (REP 103).
    assert s.zmp[0] > 2e-3 and s.zmp[1] > 1.5e-3
    assert not s.at_support_edge and not plant.fallen


def test_two_planes_of_velocity_drives_hold_a_small_rate_where_the_statics_say():
    """20 Hz velocity drives (k_d = I ω), a small rate (2 mrad/s pitch, −1.5 mrad/s roll at
    the ankles) ramped in over 0.2 s and held: the joints creep at w plus gravity's pull over
    k_d, K_d (θ̇ − w) = G (θ + foot tilt) per plane, and the CoP follows the CoM (the
    accelerations are ~1e-4 rad/s²)."""
    plant = make(command_interface="velocity")
    omega = 2 * math.pi * 20.0
    assert physics(plant).kd == pytest.approx(
        [i * omega for i in (ANKLE_INERTIA, WAIST_INERTIA) * 2], rel=1e-9)
    w = np.array([2e-3, 0.0, -1.5e-3, 0.0])
    gaps = []
    for k in range(1000):
        if k % 2 == 0:  # setpoints at 500 Hz along a cosine ramp, then held
            ramp = 0.5 * (1.0 - math.cos(math.pi * min(k / 200.0, 1.0)))
            plant.command(list(ramp * w), plant.time)
        plant.step()
        if k >= 600:
            m = plant.measure()
            gaps.append(np.array(m.zmp) - _com_xy(plant, m.positions))
    m = plant.measure()
    _, _, tilts = _foot_angles(plant)
    kd = np.array([ANKLE_INERTIA * omega, WAIST_INERTIA * omega])
    q = np.array(m.positions)
    statics = np.concatenate([
        w[2 * k:2 * k + 2] + GRAVITY @ (q[2 * k:2 * k + 2] + np.array([tilts[k], 0.0])) / kd
        for k in range(2)])
    assert np.array(m.velocities) == pytest.approx(statics, abs=1e-2 * 2e-3)  # 0.3 % seen
    assert abs(m.velocities[0] - w[0]) > 0.04 * w[0]  # the creep is not the setpoint alone
    gaps = np.array(gaps)
    assert np.abs(gaps).max() < 1.5e-4  # m: 0.09 mm seen
    assert np.abs(gaps.mean(axis=0)).max() < 1e-4  # 0.04 mm
    assert not plant.fallen and m.foot.in_contact
