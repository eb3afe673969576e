"""The MuJoCo engine with both planes against hand calculations and the point-mass plant:
statics of a pitched and rolled robot (the CoP under the CoM, the hinge torques holding it),
the signs of the lateral CoP (REP 103), exact hinge accelerations, a small lateral step closed
around it against the point-mass lateral plant, and the model's joints and foot."""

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
from zmp_balance.plants.mujoco_planes import MujocoPlanesPlant
from zmp_balance.plants.planes import PlanesPlant

M1, M2, L1, L2, G = 30.0, 40.0, 1.0, 0.5, 9.81  # the paper's robot, both planes
FOOT = 0.2  # kg
X_FOOT, Y_FOOT, Z_FOOT = 0.075, 0.0, 0.01  # box centre: x [-0.05, 0.2], y [-0.05, 0.05], 2 cm
TWO = {"planes": ["sagittal", "lateral"], "engine": "mujoco", "command_timeout": 100.0}


def make(**overrides) -> MujocoPlanesPlant:
    return MujocoPlanesPlant(plant_config({**TWO, **overrides}))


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
    m = plant.model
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
    sole = make(**{"lateral.support_interval": [-0.03, 0.07]}).model.geom("sole")
    np.testing.assert_allclose(sole.size[1], 0.05)
    np.testing.assert_allclose(sole.pos[1], 0.02)


def test_at_rest_the_cop_is_under_the_centre_of_mass_and_the_hinges_hold_it():
    pitch, roll = (0.02, -0.04), (0.06, -0.15)
    plant = make(initial_state=[*pitch, 0.0, 0.0],
                 **{"lateral.initial_state": [*roll, 0.0, 0.0]})
    p1, p2, _ = masses(*pitch, *roll)
    com = (M1 * p1 + M2 * p2 + FOOT * np.array([X_FOOT, Y_FOOT, Z_FOOT])) / (M1 + M2 + FOOT)
    assert com[1] < -0.02  # a positive roll leans the robot towards -y (REP 103)
    xs, ys, taus = [], [], []
    for k in range(300):
        plant.command_planes((0.0, 0.0, 0.0, 0.0), k * 1e-3)
        plant.advance_to((k + 1) * 1e-3)
        sample = plant.sample()
        xs.append(sample.zmp)
        ys.append(plant.zmp_y)
        taus.append(plant.tau_lateral)
        # Statics of the links above each hinge: the torque holding the weight's moment.
        if k == 150:
            wrench = (sample.force, sample.torque)
            # The foot as it sits in the soft floor (sunk, tilted 0.3 mrad): its pose only.
            foot = plant.data.xmat[plant.model.body("foot").id].reshape(3, 3).copy()
            ankle = plant.data.xpos[plant.model.body("foot").id].copy()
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
    assert plant.lateral_sample.zmp == pytest.approx(-ys[-1])  # p = -y
    # The ankle F/T wrench's CoP (ankle at the origin) is the floor's CoP, both coordinates.
    x_ft, y_ft = zmp_from_wrench(*wrench)
    assert x_ft == pytest.approx(xs[150], abs=1e-3) and y_ft == pytest.approx(ys[150], abs=1e-3)
    # The hinges did not move (exact computed torque), the commanded accelerations being 0.
    state = plant.lateral_state()
    assert state[:2] == pytest.approx(roll, abs=1e-9) and plant.state()[:2] == pytest.approx(
        pitch, abs=1e-9)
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
    y0 = plant.cop_y()
    u = [0.0, 0.0, 0.0, 0.0]
    u[index] = 0.05
    for k in range(40):
        plant.command_planes(tuple(u), k * 1e-3)
        plant.advance_to((k + 1) * 1e-3)
        # The hinge accelerations are the command, exactly, whatever the foot does.
        np.testing.assert_allclose(plant.data.qacc[plant._dofs], [0.0, 0.0, *u[2:]],
                                   atol=1e-9)
    assert towards * (plant.cop_y() - y0) > 2e-4
    plant.sample()
    assert plant.lateral_sample.zmp < 0.0
    assert abs(plant.cop()) < 2e-4  # the sagittal CoP stays (the planes at rest decouple)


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
        lat = plant.lateral_sample
        u = []
        for law, smp, ref in zip(laws, (s, lat), (0.0, -step_y), strict=True):
            o = law.step(smp.theta1, smp.theta2, smp.dtheta1, smp.dtheta2, smp.zmp, ref,
                         0.002 if k else 0.0)
            u += [o.u1, o.u2]
        plant.command_planes(tuple(u), t)
        rows.append((t, plant.zmp_y, lat.theta1, s.zmp))
    return np.array(rows)


def test_a_small_lateral_step_is_the_point_mass_lateral_plants():
    step = 0.01
    rigid = _servo_run(make(), step, 4.0)
    point = _servo_run(PlanesPlant(plant_config(
        {"planes": ["sagittal", "lateral"], "command_timeout": 100.0})), step, 4.0)
    # The rigid bodies (spheres, a foot on a soft floor) against the point masses: the roll
    # angle within 1.5 % of its peak (21 mrad; measured 0.6 %), the CoP within 6 % of the step
    # (measured 4.2 %: the sole's compliance lags the CoP in the undershoot) and on the
    # reference at the end.
    peak = np.abs(point[:, 2]).max()
    assert peak > 0.015
    assert np.abs(rigid[:, 2] - point[:, 2]).max() < 0.015 * peak
    assert np.abs(rigid[:, 1] - point[:, 1]).max() < 0.06 * step
    assert rigid[-1, 1] == pytest.approx(step, rel=0.02)
    assert np.abs(rigid[:, 3]).max() < 2e-4  # x untouched


def test_the_engine_refuses_a_second_robot_and_model_files(tmp_path):
    with pytest.raises(ParameterError) as error:
        plant_config({**TWO, "lateral.robot.m1": 35.0})
    assert str(error.value).startswith("parameter 'lateral.robot.m1' = 35.0: must equal robot.m1")
    model = tmp_path / "robot.xml"
    model.write_text("<mujoco/>")
    with pytest.raises(ParameterError, match=r"mujoco without mujoco\.model_file"):
        plant_config({**TWO, "mujoco.model_file": str(model)})


def test_hip_pushes_move_the_cop_the_way_they_push():
    for method, axis in (("push_hip", 0), ("push_hip_lateral", 1)):
        plant = make()
        start = (plant.cop(), plant.cop_y())
        assert getattr(plant, method)(0.02)  # 20 N for 1 ms: the CoP stays on the sole
        plant.command_planes((0.0, 0.0, 0.0, 0.0), 0.0)
        plant.advance_to(1e-3)
        moved = (plant.cop() - start[0], plant.cop_y() - start[1])
        # A +x (+y) force at the hip, 1 m up, is resisted by the floor pushing back at the
        # sole: the ground moment tips the CoP towards +x (+y) (the robot leans that way).
        assert moved[axis] > 2e-4 and abs(moved[1 - axis]) < 0.1 * moved[axis]
