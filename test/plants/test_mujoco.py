"""The MuJoCo physics (one plane, acceleration drive) against physics worked out by hand:
weights, the CoM, computed torque (foot fixed or through the contacts), the ZMP of point masses
(plus the spheres' inertia and the foot's weight), impulses, falls, blow-ups, URDF = MJCF, and
one-line parameter errors."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from zmp_balance.config import plant_config
from zmp_balance.control.model import nonlinear_zmp
from zmp_balance.control.wrench import zmp_from_wrench
from zmp_balance.errors import ParameterError
from zmp_balance.plants import mujoco as engine
from zmp_balance.plants.base import FOOT_POSE, HIP_PUSH, PlantDivergedError
from zmp_balance.plants.drives import make_drive
from zmp_balance.plants.mujoco import MujocoPhysics, mujoco_physics, robot_mjcf
from zmp_balance.plants.options import PlantConfig
from zmp_balance.plants.plant import Plant, make_plant

M1, M2, L1, L2, G = 30.0, 40.0, 1.0, 0.5, 9.81
FOOT = 0.2  # kg, the documented light foot
HEEL, TOE = -0.05, 0.2  # the default support_interval
X_FOOT = 0.5 * (HEEL + TOE)  # the foot box's centre of mass
I1 = 0.4 * M1 * 0.1**2  # solid spheres of radius 0.1 m and 0.15 m
I2 = 0.4 * M2 * 0.15**2
ARM1, ARM2 = 0.2, 0.1  # the documented rotor inertias


def config(**overrides) -> PlantConfig:
    return plant_config({"engine": "mujoco", "command_timeout": 100.0, **overrides})


def make(**overrides) -> Plant:
    return make_plant(config(**overrides))


def with_mjcf(cfg: PlantConfig, mjcf: str) -> Plant:
    """The plant of ``cfg`` on the MJCF text ``mjcf`` (as make_plant builds it)."""
    physics = mujoco_physics(cfg, mjcf=mjcf)
    drive = make_drive(cfg, physics.measure().positions)
    physics.attach(drive)
    return Plant(cfg, physics, drive)


def physics(plant: Plant) -> MujocoPhysics:
    assert isinstance(plant.physics, MujocoPhysics)
    return plant.physics


def state(plant: Plant) -> tuple[float, float, float, float]:
    """[θ1, θ2, θ̇1, θ̇2] now."""
    m = plant.measure()
    return (*m.positions, *m.velocities)  # type: ignore[return-value]


def dof(plant: Plant, j: int) -> int:
    """The dof address of model joint j's hinge."""
    return physics(plant)._ix.hinges[j][0][1]


def test_the_physics_is_mujoco_with_a_hip_to_push_and_a_foot_pose():
    plant = make()
    assert plant.capabilities == frozenset({HIP_PUSH, FOOT_POSE})
    assert physics(plant).computed_torque == "foot_fixed"  # auto, one plane
    pose = plant.foot_pose()
    assert pose is not None and pose[:2] == (0.0, 0.0)  # the frame's origin is the sole's


def test_the_model_has_the_documented_masses_inertias_and_rotor_inertia():
    plant = make()
    m = physics(plant).model
    body = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i): i for i in range(m.nbody)}
    assert m.body_mass[body["foot"]] == pytest.approx(FOOT)
    assert m.body_mass[body["lower_link"]] == pytest.approx(M1)
    assert m.body_mass[body["upper_link"]] == pytest.approx(M2)
    assert m.body_inertia[body["lower_link"]] == pytest.approx([I1] * 3)
    assert m.body_inertia[body["upper_link"]] == pytest.approx([I2] * 3)
    assert m.body_ipos[body["lower_link"]] == pytest.approx([0.0, 0.0, L1])
    assert m.body_ipos[body["upper_link"]] == pytest.approx([0.0, 0.0, L2])
    ankle = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "ankle_pitch")
    waist = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "waist_pitch")
    assert m.dof_armature[m.jnt_dofadr[ankle]] == ARM1
    assert m.dof_armature[m.jnt_dofadr[waist]] == ARM2
    # The ankle axis lies on the sole plane: the sole's bottom face is at the ankle's height.
    sole = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "sole")
    assert m.geom_pos[sole][2] - m.geom_size[sole][2] == pytest.approx(0.0, abs=1e-12)
    assert m.geom_pos[sole][0] - m.geom_size[sole][0] == pytest.approx(HEEL)
    assert m.geom_pos[sole][0] + m.geom_size[sole][0] == pytest.approx(TOE)
    assert m.opt.timestep == pytest.approx(1e-3)


def test_at_rest_the_sensor_carries_the_weight_above_it_and_the_cop_is_under_the_com():
    theta1, theta2 = 0.02, -0.03
    plant = make(initial_state=[theta1, theta2, 0.0, 0.0])
    for _ in range(200):  # held still: no command, the timeout's damping of a zero velocity
        plant.step()
    s = plant.sample()
    weight = (M1 + M2) * G  # everything above the ankle
    assert math.hypot(*s.force) == pytest.approx(weight, rel=1e-6)
    assert s.force[2] == pytest.approx(weight, rel=1e-6)
    # The CoM by hand (the foot's own mass included), for the joint angles held.
    x1 = L1 * math.sin(theta1)
    x2 = x1 + L2 * math.sin(theta1 + theta2)
    z_com = (M1 * L1 * math.cos(theta1) + M2 * (L1 * math.cos(theta1)
             + L2 * math.cos(theta1 + theta2))) / (M1 + M2)
    com = (M1 * x1 + M2 * x2 + FOOT * X_FOOT) / (M1 + M2 + FOOT)
    # The sole sinks into the soft floor unevenly and tilts the whole robot by a few 1e-4 rad.
    tilt = s.foot.tilt
    assert tilt < 3e-4
    assert s.zmp_true[0] == pytest.approx(com, abs=z_com * tilt + 1e-5)
    assert s.zmp_true[1] == 0.0  # one plane: x only
    assert s.foot.in_contact and not s.foot.fallen and s.foot.slip < 1e-5
    assert not s.at_support_edge
    # The F/T sensor's CoP misses the foot's weight only.
    px, py = zmp_from_wrench(s.force, s.torque, 0.0)
    above = (M1 * x1 + M2 * x2) / (M1 + M2)
    assert px == pytest.approx(above, abs=z_com * tilt + 1e-5)
    assert py == pytest.approx(0.0, abs=1e-9)


def achieved_acceleration(plant: Plant, command: tuple[float, float]) -> list[float]:
    """The joint accelerations the plant achieves under ``command``: the finite difference of
    the joint rates over 0.3 s, after 0.1 s to get going."""
    plant.command(command, plant.time)
    for _ in range(100):
        plant.step()
    v1, t1 = state(plant)[2:], plant.time
    for _ in range(300):
        plant.step()
    v2, t2 = state(plant)[2:], plant.time
    return [(b - a) / (t2 - t1) for a, b in zip(v1, v2, strict=True)]


def test_a_commanded_acceleration_is_achieved_with_the_foot_down():
    plant = make()
    achieved = achieved_acceleration(plant, (0.3, -0.5))
    # The sole's contact compliance lets the foot pitch a little (~1e-4 rad): 1 % of the command.
    assert achieved == pytest.approx([0.3, -0.5], abs=3e-3)
    foot = plant.sample().foot
    assert foot.in_contact and not foot.fallen
    assert foot.tilt < 1e-3 and foot.slip < 1e-4


def test_the_torques_are_mujocos_inverse_dynamics_with_the_foot_held():
    plant = make(initial_state=[0.05, -0.1, 0.2, -0.3])
    plant.command([1.0, -2.0], plant.time)
    d = physics(plant).data
    reference = mujoco.MjData(physics(plant).model)
    reference.qpos[:], reference.qvel[:] = d.qpos, d.qvel
    reference.qacc[:] = 0.0
    ankle, waist = dof(plant, 0), dof(plant, 1)
    reference.qacc[ankle], reference.qacc[waist] = 1.0, -2.0
    mujoco.mj_inverse(physics(plant).model, reference)
    plant.step()
    assert physics(plant).tau == pytest.approx(
        [reference.qfrc_inverse[ankle], reference.qfrc_inverse[waist]], rel=1e-9)


def test_torques_are_clipped_to_the_limits():
    plant = make(**{"mujoco.torque_limits": [5.0, 5.0], "initial_state": [0.02, 0.0, 0.0, 0.0]})
    plant.command([0.0, 0.0], plant.time)
    plant.step()
    # Holding m1, m2 leaning 0.02 rad forward needs −(M1 L1 + M2 (L1 + L2)) g sin 0.02
    # = −17.7 N·m about +y (gravity turns them forward, +θ1).
    assert physics(plant).tau[0] == -5.0
    for _ in range(100):
        plant.step()
    assert state(plant)[2] > 0.0  # too weak to hold: it falls forward


def _expected_cop(theta1, theta2, dtheta1, dtheta2, a1, a2) -> tuple[float, float]:
    """The floor CoP of the generated model by hand: the point masses' ZMP, the spheres'
    angular momentum rate I φ̈ and the foot's weight at its centre. Returns (CoP, the
    normal force)."""
    p = nonlinear_zmp(_ROBOT, theta1, theta2, dtheta1, dtheta2, a1, a2)
    c1, s1 = math.cos(theta1), math.sin(theta1)
    ddz1 = -L1 * (s1 * a1 + c1 * dtheta1**2)
    phi, dphi = theta1 + theta2, dtheta1 + dtheta2
    ddz2 = ddz1 - L2 * (math.sin(phi) * (a1 + a2) + math.cos(phi) * dphi**2)
    weight = M1 * (ddz1 + G) + M2 * (ddz2 + G)
    moment = p * weight - I1 * a1 - I2 * (a1 + a2) + FOOT * G * X_FOOT
    total = weight + FOOT * G
    return moment / total, total


_ROBOT = config().sagittal.robot


def test_slow_motions_give_the_point_mass_zmp_within_the_inertia_and_foot_bound():
    # p swings about ±0.04 m: inside the sole (heel at −0.05 m).
    amplitude1, amplitude2, omega = 0.03, -0.05, 2.0
    plant = make(initial_state=[0.0, 0.0, amplitude1 * omega, amplitude2 * omega])
    engine_physics = physics(plant)
    data = engine_physics.data
    foot_body = engine_physics._ix.foot_body
    worst_exact = worst_pm = worst_bound = worst_ft = worst_pitched = 0.0
    tilt = worst_fz = foot_speed = 0.0
    for _ in range(3000):
        t = plant.time
        a1 = -amplitude1 * omega**2 * math.sin(omega * t)
        a2 = -amplitude2 * omega**2 * math.sin(omega * t)
        rotation = data.xmat[foot_body].reshape(3, 3)
        pitch = math.atan2(rotation[0, 2], rotation[2, 2])  # the foot's, on the soft floor
        plant.command([a1, a2], t)
        before = state(plant)  # the state the step's contact forces are computed at
        plant.step()
        exact, total = _expected_cop(*before, a1, a2)
        pitched, _ = _expected_cop(before[0] + pitch, *before[1:], a1, a2)
        worst_pitched = max(worst_pitched, abs(engine_physics.cop()[0] - pitched))
        point_mass = nonlinear_zmp(_ROBOT, *before, a1, a2)
        s = plant.sample()
        tilt = max(tilt, s.foot.tilt)
        p = engine_physics.cop()[0]
        worst_exact = max(worst_exact, abs(p - exact))
        # The bound of the point-mass formula: the spheres' inertia and the foot's weight.
        bound = ((I1 * abs(a1) + I2 * abs(a1 + a2)) + FOOT * G * abs(X_FOOT - point_mass)) / total
        worst_pm = max(worst_pm, abs(p - point_mass) - bound)
        worst_bound = max(worst_bound, bound)
        # The ankle F/T sensor's CoP differs from the floor's by the foot's weight only.
        px, _ = zmp_from_wrench(s.force, s.torque, 0.0)
        foot_x = data.xpos[foot_body][0] - engine_physics.origin[0]
        worst_ft = max(worst_ft, abs(px + foot_x - p)
                       - FOOT * G * abs(X_FOOT - p) / total)
        # No chatter of the light foot: the sensor carries Σ m (z̈ + g) of the masses above,
        # and the foot barely moves.
        worst_fz = max(worst_fz, abs(s.force[2] - (total - FOOT * G)))
        foot_speed = max(foot_speed, float(np.abs(data.qvel[:6]).max()))
    assert tilt < 5e-4 and s.foot.in_contact and not s.foot.fallen
    # Left over: the foot's pitch on the compliant floor tilts the robot (CoM height × tilt).
    residual = 1.3 * tilt + 2e-5
    assert worst_exact < residual
    assert worst_pitched < 5e-5  # with the foot's pitch in the lean: 30 µm left (soft contact)
    assert worst_pm < residual
    assert worst_bound < 1e-3  # the point-mass model is right to 1 mm for slow motions
    assert worst_ft < residual
    assert worst_fz < 0.1  # N of 687 N (0.06 seen: the foot's pitching on the soft floor)
    assert foot_speed < 1e-3  # m/s and rad/s


def test_a_small_hip_push_changes_the_joint_rates_by_the_inverse_inertia():
    plant = make()
    plant.command([0.0, 0.0], plant.time)
    impulse = 2.0  # N·s forward at the hip
    before = state(plant)
    assert plant.push_hip(0, impulse)
    for _ in range(25):  # the soft contact takes up the foot's share in ~20 ms
        plant.step()
    after = state(plant)  # the computed torque holds θ̈ = 0 after the impulse: rates stay
    # Foot held, θ = 0: M (joint space, rotor inertia included) and the hip's Jacobian (L1, 0).
    m11 = M1 * L1**2 + I1 + M2 * (L1 + L2) ** 2 + I2 + ARM1
    m12 = M2 * L2 * (L1 + L2) + I2
    m22 = M2 * L2**2 + I2 + ARM2
    expected = np.linalg.solve([[m11, m12], [m12, m22]], [L1 * impulse, 0.0])
    change = np.subtract(after[2:], before[2:])
    assert change == pytest.approx(expected, rel=2e-3)
    assert change[0] > 0.0  # forward push, forward lean (REP 103)
    assert plant.pushes == 1
    assert not plant.push_hip(0, math.nan)


def test_a_joint_push_is_a_velocity_impulse():
    plant = make()
    assert plant.push_joints(0, (0.1, -0.2))
    assert state(plant)[2:] == pytest.approx((0.1, -0.2))
    assert not plant.push_joints(0, (math.inf, 0.0))
    assert plant.pushes == 1


def test_a_large_push_tips_the_foot_and_the_robot_stays_fallen():
    plant = make()
    plant.command([0.0, 0.0], plant.time)
    plant.push_hip(0, 60.0)
    fallen_at = None
    for k in range(3000):
        plant.step()
        if plant.sample().foot.fallen:
            fallen_at = k
            break
    assert fallen_at is not None
    s = plant.sample()
    assert s.foot.tilt > engine.FALL_TILT or "other" in plant.fall_reason
    frozen = physics(plant).data.qpos.copy()
    time = plant.time
    for _ in range(10):
        plant.step()
    assert np.array_equal(physics(plant).data.qpos, frozen)  # no silent simulating on
    assert plant.time == pytest.approx(time + 10e-3)
    assert plant.sample().foot.fallen and plant.fallen
    assert not plant.push_hip(0, 1.0) and not plant.push_joints(0, (0.1, 0.0))


def test_a_gentle_lean_past_the_toe_tips_the_foot_forward():
    # A slow lean: the CoM passes the toe (x = 0.2 m) and the foot rotates about it.
    plant = make(**{"joint_position_limits": [-0.5, 0.5, -1.5, 1.5]})
    plant.command([0.0, 0.0], plant.time)
    plant.push_joints(0, (0.3, 0.0))
    cop_max = -math.inf
    for _ in range(4000):
        plant.step()
        s = plant.sample()
        if s.foot.fallen:
            break
        cop_max = max(cop_max, s.zmp_true[0])
    assert s.foot.fallen and "tilted" in plant.fall_reason
    assert engine.FALL_TILT < s.foot.tilt < engine.FALL_TILT + 0.02  # caught as it passed 20°
    assert cop_max == pytest.approx(TOE, abs=2e-3)  # the CoP rode the toe edge as it tipped


def test_a_blow_up_raises_plant_diverged_error_in_one_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    plant = make()
    physics(plant).data.qvel[dof(plant, 0)] = 1e30
    with pytest.raises(PlantDivergedError) as info:
        plant.step()
    assert "\n" not in str(info.value) and "diverged" in str(info.value)
    plant = make()
    physics(plant).data.qpos[physics(plant)._ix.hinges[1][0][0]] = math.nan
    with pytest.raises(PlantDivergedError):
        plant.step()
    assert (tmp_path / "MUJOCO_LOG.TXT").exists()  # MuJoCo's own record of it


URDF = """<?xml version="1.0"?>
<robot name="two_link">
  <link name="foot">
    <inertial><origin xyz="{xf} 0 0.01"/><mass value="{mf}"/>
      <inertia ixx="{ifx}" ixy="0" ixz="0" iyy="{ify}" iyz="0" izz="{ifz}"/></inertial>
    <collision name="{sole}"><origin xyz="{xf} 0 0.01"/>
      <geometry><box size="0.25 0.1 0.02"/></geometry></collision>
  </link>
  <link name="lower_link">
    <inertial><origin xyz="0 0 {l1}"/><mass value="{m1}"/>
      <inertia ixx="{i1}" ixy="0" ixz="0" iyy="{i1}" iyz="0" izz="{i1}"/></inertial>
  </link>
  <link name="upper_link">
    <inertial><origin xyz="0 0 {l2}"/><mass value="{m2}"/>
      <inertia ixx="{i2}" ixy="0" ixz="0" iyy="{i2}" iyz="0" izz="{i2}"/></inertial>
  </link>
  <joint name="ankle_pitch" type="revolute"><parent link="foot"/><child link="lower_link"/>
    <origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="500" velocity="10"/></joint>
  <joint name="waist_pitch" type="revolute"><parent link="lower_link"/>
    <child link="upper_link"/><origin xyz="0 0 {l1}"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="300" velocity="10"/></joint>
</robot>
"""


def _urdf(tmp_path, sole: str = "sole") -> str:
    box = (0.25, 0.1, 0.02)  # the foot box by hand: support interval, 2 × half width, height
    text = URDF.format(
        xf=X_FOOT, mf=FOOT, sole=sole, l1=L1, l2=L2, m1=M1, m2=M2, i1=I1, i2=I2,
        ifx=FOOT / 12 * (box[1] ** 2 + box[2] ** 2), ify=FOOT / 12 * (box[0] ** 2 + box[2] ** 2),
        ifz=FOOT / 12 * (box[0] ** 2 + box[1] ** 2))
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    return str(path)


def _script(plant: Plant) -> list:
    samples = []
    plant.push_hip(0, 5.0)
    for k in range(1500):
        plant.command([0.5 * math.sin(4e-3 * k), -math.sin(3e-3 * k)], plant.time)
        plant.step()
        if k % 100 == 0:
            samples.append(plant.sample())
    return samples


def test_a_urdf_of_the_same_robot_gives_the_same_samples(tmp_path):
    generated = _script(make())
    from_urdf = _script(make(**{"mujoco.model_file": _urdf(tmp_path)}))
    for a, b in zip(generated, from_urdf, strict=True):
        assert (*a.positions, *a.velocities) == pytest.approx(
            (*b.positions, *b.velocities), abs=1e-9)
        assert a.zmp == pytest.approx(b.zmp, abs=1e-9)
        assert a.force == pytest.approx(b.force, abs=1e-6)
        assert a.torque == pytest.approx(b.torque, abs=1e-6)
        assert a.foot.tilt == pytest.approx(b.foot.tilt, abs=1e-9)


def test_the_generated_mjcf_text_loads_by_itself(tmp_path):
    path = tmp_path / "robot.xml"
    path.write_text(robot_mjcf(config()))
    a = _script(make())
    b = _script(make(**{"mujoco.model_file": str(path)}))
    assert a[-1] == b[-1]


@pytest.mark.parametrize(("overrides", "name", "words"), [
    ({"joint_names": ["knee", "waist_pitch"]}, "joint_names", "no joint 'knee'"),
    ({"joint_names": ["waist_pitch", "ankle_pitch"]}, "joint_names", "must move a child"),
    ({"mujoco.sole": "heel"}, "mujoco.sole", "no geom, site or body"),
])
def test_missing_names_are_one_line_parameter_errors(tmp_path, overrides, name, words):
    with pytest.raises(ParameterError) as info:
        make(**{"mujoco.model_file": _urdf(tmp_path), **overrides})
    assert info.value.name == name and words in str(info.value)
    assert "\n" not in str(info.value)


def test_names_in_a_model_file_are_checked(tmp_path):
    path = _urdf(tmp_path, sole="base")
    with pytest.raises(ParameterError) as info:
        make(**{"mujoco.model_file": path})
    assert info.value.name == "mujoco.sole"
    make(**{"mujoco.model_file": path, "mujoco.sole": "base"})  # found under its own name


def test_an_unloadable_model_file_is_a_one_line_parameter_error(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco><worldbody><body><geom type='sphere'/></body>\n")
    with pytest.raises(ParameterError) as info:
        make(**{"mujoco.model_file": str(path)})
    assert info.value.name == "mujoco.model_file" and "cannot load" in str(info.value)
    assert "\n" not in str(info.value)


def test_samples_are_finite_and_noise_is_seeded():
    a = make(**{"noise.joint_position_std": 0.01, "noise.zmp_std": 0.001, "noise.seed": 3})
    b = make(**{"noise.joint_position_std": 0.01, "noise.zmp_std": 0.001, "noise.seed": 3})
    sa, sb = a.sample(), b.sample()
    assert sa == sb and sa.zmp[0] != sa.zmp_true[0]
    assert sa.zmp[1] == sa.zmp_true[1] == 0.0  # one plane: no y
    assert all(math.isfinite(x) for x in (*sa.force, *sa.torque, *sa.zmp, *sa.positions))


def test_a_limb_on_the_floor_is_a_fall_even_with_the_sole_flat():
    # The same robot with the lower link's capsule reaching below the floor at the ankle.
    text = robot_mjcf(config()).replace('fromto="0 0 0.1 0 0 1.0"', 'fromto="0 0 -0.05 0 0 1.0"')
    assert 'fromto="0 0 -0.05' in text
    plant = with_mjcf(config(), text)
    s = plant.sample()
    assert s.foot.fallen and s.foot.tilt < engine.FALL_TILT
    assert "other than the foot" in plant.fall_reason
    upright = make().sample()
    assert not upright.foot.fallen


def test_the_zmp_frame_is_the_initial_sole_origin_wherever_the_model_puts_the_foot():
    text = robot_mjcf(config()).replace('<body name="foot" pos="0 0 0">',
                                        '<body name="foot" pos="0.3 -0.2 0">')
    assert 'pos="0.3 -0.2 0"' in text
    shifted = with_mjcf(config(), text)
    plain = make()
    for plant in (shifted, plain):
        plant.command([0.2, -0.3], plant.time)
        for _ in range(300):
            plant.step()
    a, b = shifted.sample(), plain.sample()
    assert a.zmp == pytest.approx(b.zmp, abs=1e-9)
    assert a.foot.slip == pytest.approx(b.foot.slip, abs=1e-9)
    assert a.force == pytest.approx(b.force, abs=1e-6)


@pytest.mark.parametrize("source", ["generated", "urdf"])
def test_on_a_slippery_floor_the_foot_slides_with_coulomb_friction(tmp_path, source):
    # Swinging back at 0.5 rad/s² puts the CoP at −D1 · 0.5 = 0.087 m (on the sole) and needs
    # a traction F_x / F_z = (x_com − p) / z_com ≈ 0.087 / 1.3 = 0.067: above μ = 0.02, far
    # below μ = 1. (A forward swing would tip the foot over the heel first.)
    mu = 0.02
    model = {} if source == "generated" else {"mujoco.model_file": _urdf(tmp_path)}
    slippery = make(**{"mujoco.friction": mu, **model})
    grippy = make(**model)
    ratios = []
    for plant in (slippery, grippy):
        plant.command([-0.5, 0.0], plant.time)
        model, data = physics(plant).model, physics(plant).data
        for _ in range(150):
            plant.step()
            if plant is slippery:
                fx = fz = 0.0
                wrench = np.zeros(6)
                for k in range(data.ncon):
                    mujoco.mj_contactForce(model, data, k, wrench)
                    frame = data.contact[k].frame.reshape(3, 3)
                    world = frame.T @ wrench[:3]
                    fx, fz = fx + world[0], fz + world[2]
                if fz > 100.0:
                    ratios.append(abs(fx) / fz)
    assert slippery.sample().foot.slip > 1e-3
    assert grippy.sample().foot.slip < 1e-4
    # Sliding: the traction stays on Coulomb's cone, never outside it.
    assert max(ratios) <= mu * 1.001
    assert float(np.median(ratios)) == pytest.approx(mu, rel=0.01)


def test_a_sole_on_a_body_welded_to_the_foot_is_the_foot():
    # The sole box moved into a joint-less child body of the foot, named by the body.
    text = robot_mjcf(config())
    start = text.index('      <geom name="sole"')
    end = text.index("/>", start) + 2
    sole = text[start:end].replace('name="sole"', 'name="sole_box"')
    text = text[:start] + '<body name="sole_plate">' + sole + "</body>" + text[end:]
    welded = with_mjcf(config(**{"mujoco.sole": "sole_plate"}), text)
    a, b = welded.sample(), make().sample()
    assert not a.foot.fallen and a.foot.in_contact
    assert a.zmp == pytest.approx(b.zmp, abs=1e-6)  # another body tree: solver round-off only


def test_a_sole_off_the_foot_is_a_parameter_error():
    with pytest.raises(ParameterError) as info:
        make(**{"mujoco.sole": "lower_link_geom"})
    assert info.value.name == "mujoco.sole" and "must be on the foot" in str(info.value)


def test_without_commands_the_timeout_damping_brings_the_joints_to_rest():
    plant = make_plant(plant_config(
        {"engine": "mujoco", "initial_state": [0.0, 0.0, 0.05, -0.08]}))
    # The plant's stepping drives this physics too: a 1 kHz timer calling advance_to.
    assert sum(plant.advance_to(k * 1e-3) for k in range(1, 501)) == 500
    # θ̈ = −4 θ̇ from the start (no command ever came): θ̇ = θ̇0 (1 − 4 h)^n ≈ θ̇0 e^(−4 t).
    decay = (1.0 - 4.0 * 1e-3) ** 500
    assert state(plant)[2:] == pytest.approx((0.05 * decay, -0.08 * decay), rel=0.01)
    assert not plant.sample().commanded


def test_joint_damping_and_actuators_in_a_file_do_not_change_the_achieved_acceleration(tmp_path):
    # A file's viscous joint damping is compensated like gravity (mj_inverse subtracts the
    # passive force); its own position servo is switched off (the engine drives the joints).
    text = robot_mjcf(config()).replace('armature="0.2"', 'armature="0.2" damping="20"')
    text = text.replace("<sensor>", '<actuator><position joint="ankle_pitch" kp="5000"/>'
                                    "</actuator>\n  <sensor>")
    assert 'damping="20"' in text
    path = tmp_path / "damped.xml"
    path.write_text(text)
    plant = make(**{"mujoco.model_file": str(path)})
    model = physics(plant).model
    assert model.dof_damping[dof(plant, 0)] == 20.0 and model.nu == 1
    achieved = achieved_acceleration(plant, (0.3, -0.5))
    assert achieved == pytest.approx([0.3, -0.5], abs=3e-3)


@pytest.mark.parametrize("l2", [0.5, 0.0])
def test_the_rods_model_spreads_each_mass_along_its_link(l2):
    cfg = config(**{"robot.l2": l2, "allow_l2_zero": True})
    plant = with_mjcf(cfg, robot_mjcf(cfg, mass_distribution="rods"))
    m = physics(plant).model
    body = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i): i for i in range(m.nbody)}
    lower, upper = body["lower_link"], body["upper_link"]
    assert m.body_ipos[lower] == pytest.approx([0.0, 0.0, L1 / 2])
    assert m.body_ipos[upper] == pytest.approx([0.0, 0.0, l2 / 2])
    # Solid cylinders of radius 0.03 m: m (3 r² + l²) / 12 across, m r² / 2 along.
    assert sorted(m.body_inertia[lower]) == pytest.approx(
        sorted([M1 * 0.03**2 / 2, *[M1 * (3 * 0.03**2 + L1**2) / 12] * 2]))
    assert sorted(m.body_inertia[upper]) == pytest.approx(
        sorted([M2 * 0.03**2 / 2, *[M2 * (3 * 0.03**2 + l2**2) / 12] * 2]))
    assert plant.sample().force[2] == pytest.approx((M1 + M2) * G, rel=1e-6)


def test_the_ft_sensor_reads_in_the_foot_axes_while_the_foot_is_tilted():
    """Newton on the foot, from MuJoCo's contact forces (not the sensor): the foot passes the
    robot above F = F_contact + m_f g − m_f a_f, read in the foot's axes. At rest the axes
    coincide; only a tilted foot tells foot axes from world or site axes."""
    plant = make(**{"joint_position_limits": [-0.5, 0.5, -1.5, 1.5]})
    plant.command([0.0, 0.0], plant.time)
    plant.push_joints(0, (0.3, 0.0))  # the slow lean of the toe-tip test
    model, data = physics(plant).model, physics(plant).data
    foot = model.geom("sole").bodyid[0]
    for _ in range(4000):
        plant.step()
        s = plant.sample()
        if s.foot.tilt > math.radians(8.0) or s.foot.fallen:
            break
    assert not s.foot.fallen and s.foot.tilt > math.radians(8.0)
    contact = np.zeros(3)
    floor = model.geom("floor").id
    wrench = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if foot not in (model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]):
            continue
        mujoco.mj_contactForce(model, data, i, wrench)
        on_second = c.frame.reshape(3, 3).T @ wrench[:3]  # world axes, on geom2
        contact += on_second if c.geom1 == floor else -on_second
    R = data.xmat[foot].reshape(3, 3)  # world_R_foot
    passed = contact + FOOT * np.array([0.0, 0.0, -G])  # the foot's own acceleration: < 2 N
    assert np.array(s.force) == pytest.approx(R.T @ passed, abs=3.0)
    # A reading in world axes would differ by about |F| sin(8°) ~ 100 N in x.
    assert abs((R.T @ passed)[0] - passed[0]) > 50.0


def _force_plate_cop(plant: Plant, soles: set[int]) -> tuple[float, float]:
    """The CoP x and normal force from mjData's contacts one by one (mj_contactForce, not the
    engine's sensors): p = Σ (x_i F_z,i − z_i F_x,i) / Σ F_z,i over the sole-floor contacts,
    in the plant's frame (x from the initial sole origin)."""
    model, data = physics(plant).model, physics(plant).data
    floor = model.geom("floor").id
    wrench = np.zeros(6)
    total = moment = 0.0
    for i in range(data.ncon):
        c = data.contact[i]
        if {c.geom1, c.geom2} & soles and floor in (c.geom1, c.geom2):
            mujoco.mj_contactForce(model, data, i, wrench)
            force = c.frame.reshape(3, 3).T @ wrench[:3]  # world axes, on geom2
            fx, fz = (force[0], force[2]) if c.geom1 == floor else (-force[0], -force[2])
            total += fz
            moment += c.pos[0] * fz - c.pos[2] * fx
    return moment / total - physics(plant).origin[0], total


def _split_sole(text: str) -> str:
    """The generated model with its sole box cut into a heel and a toe half, both geoms of a
    welded plate body named ``sole_plate``."""
    start = text.index('      <geom name="sole"')
    end = text.index("/>", start) + 2
    half, centre_heel, centre_toe = 0.25 * (TOE - HEEL), HEEL + 0.25 * (TOE - HEEL), \
        TOE - 0.25 * (TOE - HEEL)
    boxes = "".join(
        f'<geom name="{name}" type="box" pos="{x!r} 0 0.01" size="{half!r} 0.05 0.01" '
        f'friction="1 0.005 0.0001" solref="{engine.SOLREF}" solimp="{engine.SOLIMP}"/>'
        for name, x in (("heel_box", centre_heel), ("toe_box", centre_toe)))
    return text[:start] + f'<body name="sole_plate">{boxes}</body>' + text[end:]


@pytest.mark.parametrize("split", [False, True])
def test_the_cop_is_the_force_plate_formula_over_every_sole_contact(split):
    # Swinging back at 0.5 rad/s² needs ~50 N of traction (see the slippery-floor test), so
    # the contact points' depth (z_i ~ −3e-5 m) enters the moment: the CoP of every step must
    # be the per-contact formula to round-off, with one sole geom or two.
    text = robot_mjcf(config())
    plant = with_mjcf(config(**{"mujoco.sole": "sole_plate"}), _split_sole(text)) \
        if split else with_mjcf(config(), text)
    model = physics(plant).model
    soles = {model.geom(n).id for n in (("heel_box", "toe_box") if split else ("sole",))}
    plant.command([-0.5, 0.0], plant.time)
    traction = 0.0
    for _ in range(200):
        plant.step()
        expected, normal = _force_plate_cop(plant, soles)
        assert physics(plant).cop()[0] == pytest.approx(expected, abs=1e-12)
        assert plant.sample().foot.in_contact == (normal > engine.CONTACT_FORCE)
        traction = max(traction, abs(plant.sample().force[0]))
    assert traction > 30.0 and not plant.fallen
    assert physics(plant).data.ncon >= (4 if split else 2)


def test_a_foot_geom_that_is_not_the_sole_may_touch_the_floor():
    # A second box on the foot (not the sole) resting on the floor beside the sole: it is
    # the foot, not a fall, and its contact is not part of the CoP.
    text = robot_mjcf(config())
    start = text.index('      <geom name="sole"')
    guard = (f'<geom name="guard" type="box" pos="{X_FOOT!r} 0.08 0.01" '
             f'size="0.02 0.02 0.01" solref="{engine.SOLREF}" solimp="{engine.SOLIMP}"/>')
    plant = with_mjcf(config(), text[:start] + guard + text[start:])
    model, data = physics(plant).model, physics(plant).data
    guard_id, sole_id = model.geom("guard").id, model.geom("sole").id
    touching = {g for c in data.contact for g in (c.geom1, c.geom2)}
    assert guard_id in touching and sole_id in touching
    s = plant.sample()
    assert not s.foot.fallen and not plant.fallen
    assert s.zmp_true[0] == pytest.approx(_force_plate_cop(plant, {sole_id})[0], abs=1e-12)


def test_computed_torque_through_the_contacts_gives_the_command_foot_fixed_only_on_average():
    """mujoco.computed_torque: ``contacts`` solves the hinge torques through MuJoCo's forward
    dynamics with the contacts, so the hinges accelerate as commanded from the first step
    (to round-off); ``foot_fixed`` (auto on one plane) assumes the foot does not accelerate,
    and on the soft contact the light foot rocks: its first step's ankle acceleration is
    ~13x the command (measured 0.677 rad/s² for 0.05), settling within ~50 ms to 0.2 % of it."""
    u = [0.05, -0.05]  # the flat-foot ZMP stays 9 mm from the CoM: far inside the sole
    contacts = make(**{"mujoco.computed_torque": "contacts"})
    fixed = make(**{"mujoco.computed_torque": "foot_fixed"})
    assert physics(contacts).computed_torque == "contacts"
    for plant in (contacts, fixed):
        plant.command(u, 0.0)
    achieved = {"contacts": [], "foot_fixed": []}
    for _ in range(200):
        for plant, name in ((contacts, "contacts"), (fixed, "foot_fixed")):
            plant.step()
            data, dofs = physics(plant).data, list(physics(plant)._dofs)
            achieved[name].append(data.qacc[dofs].copy())
    exact = np.array(achieved["contacts"])
    assert np.abs(exact - u).max() < 1e-9  # rad/s²: 1e-14 measured
    rocking = np.array(achieved["foot_fixed"])
    assert 5.0 < rocking[0, 0] / u[0] < 20.0  # 13.5 measured
    assert np.abs(rocking[100:] - u).max() < 3e-3 * abs(u[0])  # 1.7e-3 measured
    # Both hold the foot down and flat.
    for plant in (contacts, fixed):
        s = plant.sample()
        assert s.foot.in_contact and s.foot.tilt < 2e-4 and not plant.fallen


@pytest.mark.parametrize("interface", ["acceleration", "position"])
def test_a_hinge_with_a_sign_and_an_offset_is_the_model_joint_turned_back(tmp_path, interface):
    """The generated robot in a file with the ankle hinge's axis flipped (q = −θ1: sign −1)
    and the waist hinge's zero moved (ref 0.1: q = 0.1 + θ2, offset 0.1): with joint_signs
    [−1, 1] and joint_offsets [0, 0.1] it is the same robot, so the same motion, and the joint
    states are the hinges' own angles, q = q0 + s θ."""
    text = robot_mjcf(config())
    flipped = text.replace('<joint name="ankle_pitch" type="hinge" axis="0 1 0"',
                           '<joint name="ankle_pitch" type="hinge" axis="0 -1 0"')
    flipped = flipped.replace('<joint name="waist_pitch" type="hinge" axis="0 1 0" '
                              'range="-1.5 1.5"', '<joint name="waist_pitch" type="hinge" '
                              'axis="0 1 0" range="-1.4 1.6" ref="0.1"')
    assert flipped.count('axis="0 -1 0"') == 1 and flipped.count('ref="0.1"') == 1
    path = tmp_path / "flipped.xml"
    path.write_text(flipped)
    common = {"initial_state": [0.02, -0.03, 0.1, -0.2], "command_interface": interface}
    plain = make(**common)
    mapped = make(**common, **{"mujoco.model_file": str(path), "joint_signs": [-1, 1],
                               "joint_offsets": [0.0, 0.1]})
    hinges = physics(mapped)._ix.qpos
    for k in range(300):
        if interface == "acceleration":
            u = [0.5 * math.sin(4e-3 * k), -math.sin(3e-3 * k)]
            # The same model-joint command sent as the robot's joints: −u1 on the flipped ankle.
            commands = (u, [-u[0], u[1]])
        else:
            r = [0.02 + 0.01 * math.sin(5e-3 * k), -0.03 + 0.02 * math.sin(4e-3 * k)]
            commands = (r, [-r[0], 0.1 + r[1]])  # q = q0 + s θ
        for plant, command in zip((plain, mapped), commands, strict=True):
            plant.command(command, plant.time)
            plant.step()
        a, b = plain.sample(), mapped.sample()
        assert b.positions == pytest.approx(a.positions, abs=1e-9)
        assert b.velocities == pytest.approx(a.velocities, abs=1e-9)
        assert b.zmp == pytest.approx(a.zmp, abs=1e-9)
    positions, velocities = mapped.joint_states(mapped.sample())
    q = physics(mapped).data.qpos
    assert positions == pytest.approx([q[hinges[0]], q[hinges[1]]], abs=1e-15)
    theta = plain.measure()
    assert positions == pytest.approx([-theta.positions[0], 0.1 + theta.positions[1]],
                                      abs=1e-9)
    assert velocities == pytest.approx([-theta.velocities[0], theta.velocities[1]], abs=1e-9)
    assert abs(theta.positions[0] - 0.02) > 1e-3  # it moved
