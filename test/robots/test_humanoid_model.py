"""The project's humanoid, ``zmp_balance/robots/humanoid.xml`` and its URDF twin (docs/humanoid.md).

Every expected value below comes from the design, written here from its dimensions: joint
anchors by adding up segment lengths, inertias from the solid-body formulas, the standing pose
by trigonometry. Nothing is read back from one file to check the same file. The URDF is loaded
the way a user of a pelvis-rooted description has to: MuJoCo fixes a URDF's root link to the
world, so the loader adds the free joint (and, as URDF cannot state it, the rotor inertia).
No ROS.
"""

from __future__ import annotations

import ast
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from zmp_balance.robots import model_path

REPO = Path(__file__).resolve().parents[2]
G = 9.81  # MuJoCo's default gravity, which neither file changes

# ---------------------------------------------------------------- the design (docs/humanoid.md)
ANKLE_HEIGHT = 0.07   # ankle axes above the sole plane
SHANK = 0.40          # knee to ankle
THIGH = 0.40          # hip (roll and pitch axes) to knee
HIP_ROLL_DROP = 0.05  # hip yaw joint to the hip point
HIP_YAW_DROP = 0.07   # pelvis origin to the hip yaw joint
HIP_Y = 0.09          # hip point off the midline
PELVIS_HEIGHT = ANKLE_HEIGHT + SHANK + THIGH + HIP_ROLL_DROP + HIP_YAW_DROP  # 0.99, legs straight
WAIST_Z = 0.08        # torso pitch axis above the pelvis origin
SHOULDER_Y, SHOULDER_Z = 0.20, 0.32  # shoulder point in the torso frame
UPPER_ARM, FOREARM = 0.28, 0.30      # shoulder to elbow, elbow to the end of the hand
HEAD_Z, HEAD_R = 0.53, 0.10          # head centre above the torso pitch axis, its radius
HEEL, TOE, FOOT_WIDTH = 0.04, 0.15, 0.095  # sole edges from the ankle axis
SOLE_THICKNESS = 0.02
HEIGHT = PELVIS_HEIGHT + WAIST_Z + HEAD_Z + HEAD_R  # 1.70 m, top of the head

STAND_KNEE = 0.3
STAND_HIP = STAND_ANKLE = -STAND_KNEE / 2  # pelvis level, feet flat (docs/humanoid.md)
STAND_PELVIS_HEIGHT = (ANKLE_HEIGHT + (THIGH + SHANK) * math.cos(STAND_KNEE / 2)
                       + HIP_ROLL_DROP + HIP_YAW_DROP)


@dataclass(frozen=True)
class Segment:
    mass: float
    solid: str            # "box" (a, b, c along x, y, z), "cylinder" (r, length), "sphere" (r,)
    dims: tuple[float, ...]
    com: tuple[float, float, float]  # in the body frame (parallel to the world's at qpos0)
    axis: str = "z"       # a cylinder's axis


def principal_inertia(seg: Segment) -> np.ndarray:
    """Uniform solid's moments of inertia about its centre, along the body axes x, y, z."""
    m = seg.mass
    if seg.solid == "box":
        a, b, c = seg.dims
        return m / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    if seg.solid == "sphere":
        (r,) = seg.dims
        return np.full(3, 2 / 5 * m * r * r)
    r, length = seg.dims
    along, across = m * r * r / 2, m * (3 * r * r + length * length) / 12
    return np.array([along if seg.axis == k else across for k in "xyz"])


FOOT_LENGTH, FOOT_DEPTH = HEEL + TOE, 0.05
SEGMENTS: dict[str, Segment] = {
    "pelvis": Segment(7.2, "box", (0.16, 0.28, 0.12), (0, 0, 0)),
    "torso": Segment(12.8, "box", (0.18, 0.26, 0.36), (0, 0, 0.19)),
    "head": Segment(4.0, "sphere", (HEAD_R,), (0, 0, 0)),
}
for _side in ("left", "right"):
    SEGMENTS |= {
        f"{_side}_hip_yaw_link": Segment(0.6, "cylinder", (0.05, 0.05), (0, 0, -0.025)),
        f"{_side}_hip_roll_link": Segment(0.9, "cylinder", (0.05, 0.10), (0, 0, 0), "x"),
        f"{_side}_thigh": Segment(4.5, "cylinder", (0.06, THIGH), (0, 0, -THIGH / 2)),
        f"{_side}_shank": Segment(2.7, "cylinder", (0.05, SHANK), (0, 0, -SHANK / 2)),
        f"{_side}_ankle_link": Segment(0.3, "box", (0.06, 0.06, 0.06), (0, 0, 0)),
        f"{_side}_foot": Segment(1.0, "box", (FOOT_LENGTH, FOOT_WIDTH, FOOT_DEPTH),
                                 ((TOE - HEEL) / 2, 0, -ANKLE_HEIGHT + FOOT_DEPTH / 2)),
        f"{_side}_shoulder_link": Segment(0.4, "cylinder", (0.04, 0.06), (0, 0, 0), "y"),
        f"{_side}_upper_arm": Segment(1.5, "cylinder", (0.04, UPPER_ARM), (0, 0, -UPPER_ARM / 2)),
        f"{_side}_forearm": Segment(1.1, "cylinder", (0.035, FOREARM), (0, 0, -FOREARM / 2)),
    }
TOTAL_MASS = 50.0


@dataclass(frozen=True)
class Joint:
    body: str             # the body it moves (the joint lives in it)
    parent: str
    axis: tuple[float, float, float]    # world, at qpos0
    anchor: tuple[float, float, float]  # world, at qpos0
    range: tuple[float, float]
    effort: float         # N m
    velocity: float       # rad/s
    armature: float       # kg m^2: rotor inertia x gear ratio^2


X, Y, Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def _mirror(side: str, lo: float, hi: float, mirrored: bool) -> tuple[float, float]:
    """Left ranges as designed; a right roll or yaw joint moves the other way for the same
    anatomical motion, so its range is the left one negated and swapped."""
    return (-hi, -lo) if side == "right" and mirrored else (lo, hi)


JOINTS: dict[str, Joint] = {}
for _side, _s in (("left", 1.0), ("right", -1.0)):
    _hip = PELVIS_HEIGHT - HIP_YAW_DROP - HIP_ROLL_DROP
    _y = _s * HIP_Y
    _leg = [  # kind, body, parent, axis, height, range (left), effort, velocity, rotor, gear
        ("hip_yaw", "hip_yaw_link", "pelvis", Z, _hip + HIP_ROLL_DROP, (-0.5, 0.8), 70, 10,
         4e-5, 50, True),
        ("hip_roll", "hip_roll_link", "hip_yaw_link", X, _hip, (-0.4, 0.6), 120, 10, 6e-5, 50,
         True),
        ("hip_pitch", "thigh", "hip_roll_link", Y, _hip, (-1.8, 0.6), 180, 10, 8e-5, 50, False),
        ("knee", "shank", "thigh", Y, _hip - THIGH, (-0.1, 2.3), 180, 10, 8e-5, 50, False),
        ("ankle_pitch", "ankle_link", "shank", Y, ANKLE_HEIGHT, (-0.7, 0.9), 100, 10, 6e-5, 50,
         False),
        ("ankle_roll", "foot", "ankle_link", X, ANKLE_HEIGHT, (-0.5, 0.3), 50, 10, 3.2e-5, 50,
         True),
    ]
    for kind, body, parent, axis, z, rng, effort, vel, rotor, gear, mirrored in _leg:
        JOINTS[f"{_side}_{kind}"] = Joint(
            f"{_side}_{body}", "pelvis" if parent == "pelvis" else f"{_side}_{parent}", axis,
            (0.0, _y, z), _mirror(_side, *rng, mirrored), effort, vel, rotor * gear**2)
JOINTS["torso_pitch"] = Joint("torso", "pelvis", Y, (0, 0, PELVIS_HEIGHT + WAIST_Z), (-0.5, 1.0),
                              150, 6, 2e-5 * 100**2)
for _side, _s in (("left", 1.0), ("right", -1.0)):
    _shoulder = (0.0, _s * SHOULDER_Y, PELVIS_HEIGHT + WAIST_Z + SHOULDER_Z)
    _elbow = (0.0, _s * SHOULDER_Y, _shoulder[2] - UPPER_ARM)
    _arm = [("shoulder_pitch", "shoulder_link", "torso", Y, _shoulder, (-3.0, 1.0), 40, False),
            ("shoulder_roll", "upper_arm", "shoulder_link", X, _shoulder, (-0.3, 2.5), 40, True),
            ("elbow", "forearm", "upper_arm", Y, _elbow, (-2.4, 0.05), 30, False)]
    for kind, body, parent, axis, anchor, rng, effort, mirrored in _arm:
        JOINTS[f"{_side}_{kind}"] = Joint(
            f"{_side}_{body}", "torso" if parent == "torso" else f"{_side}_{parent}", axis,
            anchor, _mirror(_side, *rng, mirrored), effort, 6, 5e-6 * 100**2)
# qpos order: depth first, left leg, right leg, torso, left arm, right arm
JOINT_ORDER = [f"{s}_{k}" for s in ("left", "right") for k in
               ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")]
JOINT_ORDER += ["torso_pitch"] + [f"{s}_{k}" for s in ("left", "right")
                                  for k in ("shoulder_pitch", "shoulder_roll", "elbow")]
STAND = {f"{s}_{k}": q for s in ("left", "right")
         for k, q in (("hip_pitch", STAND_HIP), ("knee", STAND_KNEE), ("ankle_pitch", STAND_ANKLE))}
SOLE_GEOMS = {s: (f"{s}_sole_heel", f"{s}_sole_toe") for s in ("left", "right")}


# ---------------------------------------------------------------- loading
def mjcf_spec() -> mujoco.MjSpec:
    return mujoco.MjSpec.from_file(str(model_path("humanoid")))


def urdf_spec(armature: bool = True) -> mujoco.MjSpec:
    """The URDF as a floating robot, the MJCF's twin: free joint on the pelvis, put where the
    MJCF's pelvis is at qpos0 (MuJoCo leaves a URDF root at the world origin), and the design's
    rotor inertia (URDF cannot state it)."""
    spec = mujoco.MjSpec.from_file(str(model_path("humanoid", "urdf")))
    pelvis = spec.body("pelvis")
    pelvis.pos = [0.0, 0.0, PELVIS_HEIGHT]
    pelvis.add_freejoint(name="floating_base")
    if armature:
        for name, joint in JOINTS.items():
            spec.joint(name).armature = joint.armature
    return spec


def add_floor(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """A plane z = 0 with MuJoCo's default contact properties (what a simulator adds)."""
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05])
    return spec


@pytest.fixture(scope="module")
def mjcf() -> mujoco.MjModel:
    return mjcf_spec().compile()


@pytest.fixture(scope="module")
def urdf() -> mujoco.MjModel:
    return urdf_spec().compile()


def at(model: mujoco.MjModel, qpos: np.ndarray | None = None) -> mujoco.MjData:
    data = mujoco.MjData(model)
    if qpos is not None:
        data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    return data


def stand_qpos(model: mujoco.MjModel) -> np.ndarray:
    """The stand pose from the design, by joint name (so it fits any joint order)."""
    qpos = model.qpos0.copy()
    qpos[:7] = [0, 0, STAND_PELVIS_HEIGHT, 1, 0, 0, 0]
    for name, q in STAND.items():
        qpos[model.jnt_qposadr[model.joint(name).id]] = q
    return qpos


def hinges(model: mujoco.MjModel) -> list[int]:
    return [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]


def body_name(model: mujoco.MjModel, body: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)


def inertia_world(model: mujoco.MjModel, data: mujoco.MjData, body: int) -> np.ndarray:
    """A body's inertia tensor about its CoM, in world axes."""
    rot = data.ximat[body].reshape(3, 3)
    return rot @ np.diag(model.body_inertia[body]) @ rot.T


def box_corners(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> np.ndarray:
    """The 8 corners of box geom ``geom`` in world, (8, 3)."""
    half = model.geom_size[geom]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return data.geom_xpos[geom] + (signs * half) @ data.geom_xmat[geom].reshape(3, 3).T


def collision_geoms(model: mujoco.MjModel) -> list[int]:
    return [g for g in range(model.ngeom) if model.geom_contype[g] or model.geom_conaffinity[g]]


# ---------------------------------------------------------------- (1) the files load
def test_model_path_finds_both_files_and_refuses_unknown_ones():
    assert model_path("humanoid").name == "humanoid.xml" and model_path("humanoid").is_file()
    assert model_path("humanoid", "urdf").name == "humanoid.urdf"
    assert model_path("humanoid", "urdf").is_absolute()
    with pytest.raises(ValueError, match="format"):
        model_path("humanoid", "sdf")
    with pytest.raises(FileNotFoundError, match="humanoid"):
        model_path("no_such_robot")


def test_setup_installs_the_robot_files():
    setup = next(n for n in ast.walk(ast.parse((REPO / "setup.py").read_text()))
                 if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "setup")
    keywords = {k.arg: ast.unparse(k.value) for k in setup.keywords}
    assert "'*.xml', '*.urdf'" in keywords["package_data"]  # where model_path looks
    assert "share/{PACKAGE}/robots" in keywords["data_files"]  # for ROS tools
    assert model_path("humanoid").parent == REPO / "zmp_balance" / "robots"


def test_both_load_in_mujoco_rooted_at_the_pelvis(mjcf):
    pins = (REPO / "requirements-extras.txt").read_text().split()
    assert f"mujoco=={mujoco.__version__}" in pins  # the pinned MuJoCo (4.0.1 when written)
    assert tuple(mjcf.opt.gravity) == (0.0, 0.0, -G)
    assert mujoco.MjModel.from_xml_path(str(model_path("humanoid"))).nbody == mjcf.nbody
    pelvis = mjcf.body("pelvis").id
    assert mjcf.body_parentid[pelvis] == 0
    assert [b for b in range(1, mjcf.nbody) if mjcf.body_parentid[b] == 0] == [pelvis]
    free = mjcf.joint("floating_base")
    assert free.type[0] == mujoco.mjtJoint.mjJNT_FREE and free.bodyid[0] == pelvis
    assert mjcf.jnt_qposadr[free.id] == 0
    # no floor, nothing in the world but the robot
    assert not any(mjcf.geom_bodyid[g] == 0 for g in range(mjcf.ngeom))
    assert mujoco.mjtGeom.mjGEOM_PLANE not in set(mjcf.geom_type)
    # the URDF as MuJoCo imports it: root link pelvis fixed to the world, no joint of its own
    fixed = mujoco.MjModel.from_xml_path(str(model_path("humanoid", "urdf")))
    assert body_name(fixed, 1) == "pelvis" and fixed.body_parentid[1] == 0
    assert fixed.body_jntnum[1] == 0 and fixed.njnt == len(JOINTS)
    assert mujoco.mjtGeom.mjGEOM_PLANE not in set(fixed.geom_type)


def test_the_urdf_has_no_world_link_and_every_link_an_inertial_or_none_when_a_frame():
    root = ET.parse(model_path("humanoid", "urdf")).getroot()
    links = {link.get("name"): link for link in root.findall("link")}
    children = {j.find("child").get("link") for j in root.findall("joint")}
    assert set(links) - children == {"pelvis"}
    frames = {name for name, link in links.items() if link.find("inertial") is None}
    assert frames == {"left_sole", "right_sole"}  # massless frames for a force/torque sensor
    assert set(links) - frames == set(SEGMENTS)


def test_the_mjcf_states_every_inertial_explicitly():
    root = ET.parse(model_path("humanoid")).getroot()
    assert root.find("compiler").get("inertiafromgeom") == "false"
    bodies = root.iter("body")
    assert all(b.find("inertial") is not None for b in bodies)


# ---------------------------------------------------------------- (2) MJCF and URDF, one robot
def test_the_twins_have_the_same_joints(mjcf, urdf):
    names = [mjcf.joint(j).name for j in range(mjcf.njnt)]
    assert names == ["floating_base", *JOINT_ORDER]
    assert [urdf.joint(j).name for j in range(urdf.njnt)] == names
    np.testing.assert_array_equal(urdf.jnt_type, mjcf.jnt_type)
    np.testing.assert_array_equal(urdf.jnt_qposadr, mjcf.jnt_qposadr)
    for j in hinges(mjcf):
        assert body_name(urdf, urdf.jnt_bodyid[j]) == body_name(mjcf, mjcf.jnt_bodyid[j])
    np.testing.assert_array_equal(urdf.jnt_limited, mjcf.jnt_limited)
    np.testing.assert_allclose(urdf.jnt_range, mjcf.jnt_range, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(urdf.jnt_actfrclimited, mjcf.jnt_actfrclimited)
    np.testing.assert_allclose(urdf.jnt_actfrcrange, mjcf.jnt_actfrcrange, rtol=0, atol=1e-12)
    np.testing.assert_allclose(urdf.qpos0, mjcf.qpos0, rtol=0, atol=1e-12)
    d_m, d_u = at(mjcf), at(urdf)
    np.testing.assert_allclose(d_u.xaxis, d_m.xaxis, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d_u.xanchor, d_m.xanchor, rtol=0, atol=1e-12)


def test_the_twins_have_the_same_bodies(mjcf, urdf):
    d_m, d_u = at(mjcf), at(urdf)
    names = [body_name(mjcf, b) for b in range(mjcf.nbody)]
    extra = {body_name(urdf, b) for b in range(urdf.nbody)} - set(names)
    assert extra == {"left_sole", "right_sole"}  # the URDF's sole frames, the MJCF's sole sites
    for b, name in enumerate(names[1:], start=1):
        u = urdf.body(name).id
        assert body_name(urdf, urdf.body_parentid[u]) == body_name(mjcf, mjcf.body_parentid[b])
        assert urdf.body_mass[u] == pytest.approx(mjcf.body_mass[b], abs=1e-9)
        np.testing.assert_allclose(d_u.xpos[u], d_m.xpos[b], rtol=0, atol=1e-9)
        np.testing.assert_allclose(d_u.xipos[u], d_m.xipos[b], rtol=0, atol=1e-9)
        np.testing.assert_allclose(inertia_world(urdf, d_u, u), inertia_world(mjcf, d_m, b),
                                   rtol=0, atol=1e-9)
    for side in ("left", "right"):
        frame, site = urdf.body(f"{side}_sole").id, mjcf.site(f"{side}_sole").id
        assert urdf.body_mass[frame] == 0.0
        np.testing.assert_allclose(d_u.xpos[frame], d_m.site_xpos[site], rtol=0, atol=1e-12)
        np.testing.assert_allclose(d_u.xmat[frame], d_m.site_xmat[site], rtol=0, atol=1e-12)


def test_the_twins_have_the_same_collision_geometry(mjcf, urdf):
    d_m, d_u = at(mjcf), at(urdf)
    m_geoms = {mjcf.geom(g).name: g for g in collision_geoms(mjcf)}
    u_geoms = {urdf.geom(g).name: g for g in range(urdf.ngeom)}  # MuJoCo drops URDF visuals
    assert set(m_geoms) == set(u_geoms) and "" not in m_geoms
    for name, g in m_geoms.items():
        u = u_geoms[name]
        assert urdf.geom_type[u] == mjcf.geom_type[g], name
        assert body_name(urdf, urdf.geom_bodyid[u]) == body_name(mjcf, mjcf.geom_bodyid[g])
        np.testing.assert_allclose(urdf.geom_size[u], mjcf.geom_size[g], rtol=0, atol=1e-12)
        np.testing.assert_allclose(d_u.geom_xpos[u], d_m.geom_xpos[g], rtol=0, atol=1e-12)
        np.testing.assert_allclose(d_u.geom_xmat[u], d_m.geom_xmat[g], rtol=0, atol=1e-12)


def test_the_twins_have_the_same_velocity_limits(mjcf):
    # MuJoCo has no joint velocity limit: the MJCF carries them as custom numerics, the URDF
    # in <limit velocity>; MuJoCo's URDF import drops them, so compare the files.
    root = ET.parse(model_path("humanoid", "urdf")).getroot()
    urdf_limits = {j.get("name"): float(j.find("limit").get("velocity"))
                   for j in root.findall("joint") if j.get("type") == "revolute"}
    mjcf_limits = {name: float(mjcf.numeric(f"velocity_limit/{name}").data[0]) for name in JOINTS}
    assert urdf_limits == mjcf_limits == {name: j.velocity for name, j in JOINTS.items()}


# ---------------------------------------------------------------- (3) the design
def test_masses_centres_of_mass_and_inertias_are_the_designs(mjcf):
    data = at(mjcf)
    assert sum(s.mass for s in SEGMENTS.values()) == pytest.approx(TOTAL_MASS, abs=1e-12)
    assert mujoco.mj_getTotalmass(mjcf) == pytest.approx(TOTAL_MASS, abs=1e-9)
    assert {body_name(mjcf, b) for b in range(1, mjcf.nbody)} == set(SEGMENTS)
    for name, seg in SEGMENTS.items():
        b = mjcf.body(name).id
        np.testing.assert_allclose(data.xmat[b], np.eye(3).ravel(), atol=1e-15)  # axes = world
        assert mjcf.body_mass[b] == pytest.approx(seg.mass, abs=1e-12), name
        np.testing.assert_allclose(data.xipos[b] - data.xpos[b], seg.com, rtol=0, atol=1e-12)
        np.testing.assert_allclose(inertia_world(mjcf, data, b), np.diag(principal_inertia(seg)),
                                   rtol=0, atol=1e-12, err_msg=name)


def test_segment_masses_are_an_adult_humanoids():
    def group(*names: str) -> float:
        return sum(SEGMENTS[n].mass for n in names)

    assert 48.0 <= TOTAL_MASS <= 52.0 and 1.60 <= HEIGHT <= 1.80
    assert 7.0 <= group("pelvis") <= 8.0 and 16.0 <= group("torso", "head") <= 20.0
    for side in ("left", "right"):
        assert group(*(f"{side}_{p}" for p in ("shoulder_link", "upper_arm", "forearm"))) == (
            pytest.approx(3.0))
        assert 4.0 <= SEGMENTS[f"{side}_thigh"].mass <= 5.0
        assert 2.5 <= SEGMENTS[f"{side}_shank"].mass <= 3.0
        assert SEGMENTS[f"{side}_foot"].mass == pytest.approx(1.0)
        leg = ("hip_yaw_link", "hip_roll_link", "thigh", "shank", "ankle_link", "foot")
        assert group(*(f"{side}_{p}" for p in leg)) == pytest.approx(10.0)


def test_joints_chain_axes_anchors_and_limits_are_the_designs(mjcf):
    data = at(mjcf)
    for name, joint in JOINTS.items():
        j = mjcf.joint(name).id
        assert mjcf.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE, name
        body = mjcf.jnt_bodyid[j]
        assert body_name(mjcf, body) == joint.body
        assert body_name(mjcf, mjcf.body_parentid[body]) == joint.parent
        np.testing.assert_allclose(data.xaxis[j], joint.axis, rtol=0, atol=1e-15, err_msg=name)
        np.testing.assert_allclose(data.xanchor[j], joint.anchor, rtol=0, atol=1e-12,
                                   err_msg=name)
        assert mjcf.jnt_limited[j] and tuple(mjcf.jnt_range[j]) == pytest.approx(joint.range)
        assert mjcf.jnt_actfrclimited[j]
        assert tuple(mjcf.jnt_actfrcrange[j]) == pytest.approx((-joint.effort, joint.effort))
        assert mjcf.dof_armature[mjcf.jnt_dofadr[j]] == pytest.approx(joint.armature, rel=1e-12)
        assert 0.05 <= joint.armature <= 0.3
        # one motor per joint, its control range the joint's torque limit
        act = mjcf.actuator(name)
        assert mjcf.actuator_trnid[act.id, 0] == j and mjcf.actuator_gear[act.id, 0] == 1.0
        assert tuple(mjcf.actuator_ctrlrange[act.id]) == pytest.approx(
            (-joint.effort, joint.effort))
    assert mjcf.nu == len(JOINTS)
    # the ankle's pitch and roll axes meet at the ankle point, all pitch axes are parallel to +y
    for side in ("left", "right"):
        pitch, roll = mjcf.joint(f"{side}_ankle_pitch").id, mjcf.joint(f"{side}_ankle_roll").id
        np.testing.assert_allclose(data.xanchor[pitch], data.xanchor[roll], atol=1e-15)


def test_the_standing_height_is_the_designs(mjcf):
    data = at(mjcf)
    top = max(data.geom_xpos[g][2] + mjcf.geom_rbound[g] for g in range(mjcf.ngeom)
              if mjcf.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE)
    head = mjcf.geom("head").id
    assert data.geom_xpos[head][2] + mjcf.geom_size[head][0] == pytest.approx(top)
    sole = min(box_corners(mjcf, data, mjcf.geom(g).id)[:, 2].min()
               for geoms in SOLE_GEOMS.values() for g in geoms)
    assert sole == pytest.approx(0.0, abs=1e-12)  # qpos0: legs straight, soles on z = 0
    assert top - sole == pytest.approx(HEIGHT, abs=1e-12)
    assert HEIGHT == pytest.approx(1.70, abs=1e-12)
    # nothing sticks out above the head
    for g in range(mjcf.ngeom):
        assert data.geom_xpos[g][2] + mjcf.geom_rbound[g] <= top + 1e-12


# ---------------------------------------------------------------- (4) the feet
@pytest.mark.parametrize("side", ["left", "right"])
def test_feet_are_short_as_real_ones_measured_from_the_sole_geoms(mjcf, side):
    data = at(mjcf)
    foot = mjcf.body(f"{side}_foot").id
    sole_geoms = [mjcf.geom(name).id for name in SOLE_GEOMS[side]]
    assert {g for g in range(mjcf.ngeom) if mjcf.geom_bodyid[g] == foot} == set(sole_geoms)
    assert all(mjcf.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX for g in sole_geoms)
    ankle = data.xanchor[mjcf.joint(f"{side}_ankle_pitch").id]
    corners = np.vstack([box_corners(mjcf, data, g) for g in sole_geoms]) - ankle
    heel, toe = -corners[:, 0].min(), corners[:, 0].max()
    width = corners[:, 1].max() - corners[:, 1].min()
    ankle_height = -corners[:, 2].min()
    assert (heel, toe, width, ankle_height) == pytest.approx(
        (HEEL, TOE, FOOT_WIDTH, ANKLE_HEIGHT), abs=1e-12)
    assert 0.035 <= heel <= 0.05 and 0.14 <= toe <= 0.16
    assert 0.09 <= width <= 0.10 and 0.06 <= ankle_height <= 0.08
    # the foot is centred on the ankle across; both pads' bottoms lie in one plane
    assert corners[:, 1].max() == pytest.approx(-corners[:, 1].min(), abs=1e-12)
    for g in sole_geoms:
        bottom = box_corners(mjcf, data, g)[:, 2]
        assert bottom.min() == pytest.approx(ankle[2] - ANKLE_HEIGHT, abs=1e-12)
        assert bottom.max() - bottom.min() == pytest.approx(SOLE_THICKNESS, abs=1e-12)
    # the force/torque frame: on the sole plane below the ankle, x forward, z up
    site = mjcf.site(f"{side}_sole").id
    assert mjcf.site_bodyid[site] == foot
    np.testing.assert_allclose(data.site_xpos[site], ankle - [0, 0, ANKLE_HEIGHT], atol=1e-12)
    np.testing.assert_allclose(data.site_xmat[site], np.eye(3).ravel(), atol=1e-15)


# ---------------------------------------------------------------- contacts
def test_robot_geoms_touch_a_default_floor_and_never_each_other(mjcf):
    floor_type, floor_aff = 1, 1  # MuJoCo's default contype/conaffinity (the simulator's floor)
    geoms = collision_geoms(mjcf)
    assert len(geoms) == 15  # pelvis, torso, head, and per side thigh, shank, 2 soles, 2 arm
    for g in geoms:
        assert mjcf.geom_contype[g] & floor_aff or floor_type & mjcf.geom_conaffinity[g]
        for h in geoms:
            assert not (mjcf.geom_contype[g] & mjcf.geom_conaffinity[h])
    for g in set(range(mjcf.ngeom)) - set(geoms):  # drive housings, neck: visual only
        assert mjcf.geom_group[g] == 1
    # and so it does, compiled with a floor added through MjSpec with its defaults: standing
    # 0.1 mm into it, each sole pad touches it at its 4 corners and nothing else does
    model = add_floor(mjcf_spec()).compile()
    qpos = model.key("stand").qpos.copy()
    qpos[2] -= 1e-4
    data = at(model, qpos)
    touching = [g for pair in data.contact.geom for g in pair if g != model.geom("floor").id]
    assert sorted(touching) == sorted(4 * [model.geom(n).id for names in SOLE_GEOMS.values()
                                           for n in names])


def test_the_urdf_as_imported_has_no_self_contact_at_qpos0_or_standing(urdf):
    # URDF cannot state contype/conaffinity: MuJoCo gives every collision geom 1/1, so the
    # design keeps a gap between bodies that are not parent and child (docs/humanoid.md).
    assert set(urdf.geom_contype) == {1} and set(urdf.geom_conaffinity) == {1}
    assert at(urdf).ncon == 0
    assert at(urdf, stand_qpos(urdf)).ncon == 0
    fromto = np.zeros(6)
    for data in (at(urdf), at(urdf, stand_qpos(urdf))):  # at least 1 cm between them
        for g in range(urdf.ngeom):
            for h in range(g + 1, urdf.ngeom):
                a, b = urdf.geom_bodyid[g], urdf.geom_bodyid[h]
                if a == b or urdf.body_parentid[a] == b or urdf.body_parentid[b] == a:
                    continue  # MuJoCo never collides a body with itself or its parent
                gap = mujoco.mj_geomDistance(urdf, data, g, h, 1.0, fromto)
                assert gap >= 0.01, (urdf.geom(g).name, urdf.geom(h).name, gap)


# ---------------------------------------------------------------- (5) the stand pose, standing
def test_the_stand_keyframe_is_the_designs_pose(mjcf):
    key = mjcf.key("stand")
    np.testing.assert_allclose(key.qpos, stand_qpos(mjcf), rtol=0, atol=1e-12)
    data = at(mjcf, key.qpos)
    for side in ("left", "right"):  # feet flat, soles on z = 0
        np.testing.assert_allclose(data.xmat[mjcf.body(f"{side}_foot").id], np.eye(3).ravel(),
                                   atol=1e-15)
        for name in SOLE_GEOMS[side]:
            corners = box_corners(mjcf, data, mjcf.geom(name).id)
            assert corners[:, 2].min() == pytest.approx(0.0, abs=1e-12)
        # the shank turns by minus the ankle angle when the foot is flat
        shank = data.xmat[mjcf.body(f"{side}_shank").id].reshape(3, 3)
        assert math.atan2(shank[0, 2], shank[0, 0]) == pytest.approx(-STAND_ANKLE, abs=1e-12)
        # hip above the ankle: the knee bends forward by THIGH sin(knee/2)
        hip = data.xanchor[mjcf.joint(f"{side}_hip_pitch").id]
        knee = data.xanchor[mjcf.joint(f"{side}_knee").id]
        ankle = data.xanchor[mjcf.joint(f"{side}_ankle_pitch").id]
        assert hip[0] == pytest.approx(ankle[0], abs=1e-12)
        assert knee[0] - hip[0] == pytest.approx(THIGH * math.sin(STAND_KNEE / 2), abs=1e-12)
    np.testing.assert_allclose(data.xmat[mjcf.body("pelvis").id], np.eye(3).ravel(), atol=1e-15)
    # centre of mass by hand: thigh and shank CoMs THIGH/2 sin(knee/2) ahead of the ankle,
    # the foot's (TOE - HEEL)/2, everything else above the ankles
    ahead = (SEGMENTS["left_thigh"].mass + SEGMENTS["left_shank"].mass) * (
        THIGH / 2 * math.sin(STAND_KNEE / 2)) + SEGMENTS["left_foot"].mass * (TOE - HEEL) / 2
    assert data.subtree_com[0][0] == pytest.approx(2 * ahead / TOTAL_MASS, abs=1e-12)
    assert data.subtree_com[0][1] == pytest.approx(0.0, abs=1e-12)


def floor_contacts(model: mujoco.MjModel, data: mujoco.MjData, floor: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Floor contacts, one row each: the force on the robot (world, N), the contact point, the
    robot's geom."""
    forces, points, geoms = [], [], []
    wrench = np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        g1, g2 = contact.geom
        assert floor in (g1, g2), "a contact between two robot geoms"
        mujoco.mj_contactForce(model, data, i, wrench)
        # the contact frame's first row is the normal, from geom1 to geom2; the force acts on
        # geom2 along it
        force = contact.frame.reshape(3, 3).T @ wrench[:3]
        forces.append(force if g1 == floor else -force)
        points.append(contact.pos.copy())
        geoms.append(g2 if g1 == floor else g1)
    return np.array(forces).reshape(-1, 3), np.array(points).reshape(-1, 3), np.array(geoms)


def centre_of_pressure(forces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Force-plate CoP on z = 0: p = sum(x F_z - z F_x, y F_z - z F_y) / sum F_z."""
    fz = forces[:, 2].sum()
    return np.array([(points[:, 0] * forces[:, 2] - points[:, 2] * forces[:, 0]).sum(),
                     (points[:, 1] * forces[:, 2] - points[:, 2] * forces[:, 1]).sum()]) / fz


def momenta(model: mujoco.MjModel, data: mujoco.MjData
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The robot's CoM, linear momentum and angular momentum about the CoM, at data's state."""
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    mass = mujoco.mj_getTotalmass(model)
    return (data.subtree_com[0].copy(), mass * data.subtree_linvel[0],
            data.subtree_angmom[0].copy())


def support_polygon(model: mujoco.MjModel, data: mujoco.MjData) -> ConvexHull:
    corners = np.vstack([box_corners(model, data, model.geom(name).id)
                         for names in SOLE_GEOMS.values() for name in names])
    return ConvexHull(corners[:, :2])


@dataclass
class StandRun:
    """What ``stand_on_pd_drives`` measured."""

    warnings: list[int]            # mjData.warning counters at the end
    pelvis_sink: float             # largest |pelvis z - start| [m]
    pelvis_drift: float            # largest |pelvis x| [m]
    cop_margin: float              # smallest distance of the CoP inside the support polygon [m]
    cop_x: tuple[float, float]     # range of the CoP's x [m]
    contacts_ok: bool              # every sole pad and nothing else on the floor at each sample
    force_error: np.ndarray        # contacts' force - Newton-Euler force, last step [N]
    zmp_error: np.ndarray          # contacts' CoP - ZMP of the motion, last step [m]
    left_share: float              # left foot's share of the normal force, last step
    gains: dict[str, tuple[float, float, float]]  # joint: (I, kp, kd)
    com_x: np.ndarray              # the CoM's x after each step [m]


def stand_on_pd_drives(twin: str, steps: int = 2000) -> StandRun:
    """From the stand pose on a floor, every hinge held by a PD drive of 10 Hz, critically
    damped (kp = I w^2, kd = 2 zeta w I, I the joint's diagonal of the joint-space inertia with
    the rotor inertia), torques clipped to the joint's limit; ``steps`` steps of 1 ms, then one
    more to compare the contacts with the ZMP of the motion. ``twin``: "mjcf", "urdf" (with
    the design's rotor inertia) or "urdf_as_imported" (without)."""
    spec = mjcf_spec() if twin == "mjcf" else urdf_spec(armature=twin == "urdf")
    model = add_floor(spec).compile()
    model.opt.timestep = 0.001  # the plant simulator's physics rate
    qpos = stand_qpos(model)
    data = at(model, qpos)
    floor = model.geom("floor").id
    joints = hinges(model)
    qadr, dadr = model.jnt_qposadr[joints], model.jnt_dofadr[joints]
    mass_matrix = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_matrix)
    inertia = np.diag(mass_matrix)[dadr]
    omega, zeta = 2 * math.pi * 10.0, 1.0
    kp, kd = inertia * omega**2, 2 * zeta * omega * inertia
    low, high = model.jnt_actfrcrange[joints].T
    target = qpos[qadr].copy()
    pelvis = model.body("pelvis").id
    z0 = data.xpos[pelvis][2]
    soles = {side: {model.geom(n).id for n in names} for side, names in SOLE_GEOMS.items()}
    weight = mujoco.mj_getTotalmass(model) * G

    def drive() -> None:
        data.qfrc_applied[dadr] = np.clip(kp * (target - data.qpos[qadr]) - kd * data.qvel[dadr],
                                          low, high)

    sink = drift = 0.0
    com_x = np.zeros(steps)
    margin, cop_x, contacts_ok = math.inf, [math.inf, -math.inf], True
    for step in range(steps):
        drive()
        mujoco.mj_step(model, data)
        sink = max(sink, abs(data.xpos[pelvis][2] - z0))
        drift = max(drift, abs(data.xpos[pelvis][0]))
        com_x[step] = data.subtree_com[0][0]  # of the state the step started from
        if step % 10 == 9:  # the contacts and forces of the state mj_step started from
            forces, points, touching = floor_contacts(model, data, floor)
            contacts_ok &= set(touching) == soles["left"] | soles["right"]
            if not contacts_ok:  # fallen or lifted: no CoP to speak of
                continue
            cop = centre_of_pressure(forces, points)
            margin = min(margin, -(support_polygon(model, data).equations @ [*cop, 1.0]).max())
            cop_x = [min(cop_x[0], cop[0]), max(cop_x[1], cop[0])]
    # Newton-Euler over one more step: the floor's force is m (a + g) from the rate of the
    # linear momentum; its moment about the CoM is the rate of the angular momentum L about the
    # CoM, so at the CoP p on z = 0: p = c - (c_z F_xy + (dL_y, -dL_x)) / F_z
    com, linear, angular = momenta(model, data)
    drive()
    mujoco.mj_step(model, data)
    forces, points, touching = floor_contacts(model, data, floor)
    _, linear_after, angular_after = momenta(model, data)
    force = (linear_after - linear) / model.opt.timestep + [0, 0, weight]
    torque = (angular_after - angular) / model.opt.timestep
    zmp = com[:2] - (com[2] * force[:2] + [torque[1], -torque[0]]) / force[2]
    left = np.isin(touching, list(soles["left"]))
    normal = forces[:, 2].sum()
    return StandRun(
        warnings=[w.number for w in data.warning], pelvis_sink=sink, pelvis_drift=drift,
        cop_margin=margin, cop_x=(cop_x[0], cop_x[1]), contacts_ok=contacts_ok,
        force_error=forces.sum(axis=0) - force,
        zmp_error=centre_of_pressure(forces, points) - zmp if normal > 0 else np.full(2, np.nan),
        left_share=forces[left, 2].sum() / normal if normal > 0 else math.nan,
        gains={model.joint(j).name: (i, p, d) for j, i, p, d in zip(joints, inertia, kp, kd,
                                                                      strict=True)},
        com_x=com_x)


@pytest.mark.parametrize("twin", ["mjcf", "urdf"])
def test_it_stands_on_joint_pd_drives(twin):
    """2 s on the PD drives (``stand_on_pd_drives``): standing still, on both feet."""
    run = stand_on_pd_drives(twin)
    assert run.warnings == [0] * len(run.warnings)  # MuJoCo resets an unstable step silently
    assert run.contacts_ok  # both feet flat on the floor throughout, no limb on it
    assert run.pelvis_sink < 0.01 and run.pelvis_drift < 0.01  # the pelvis stays within 1 cm
    assert run.cop_margin > 0.03  # the CoP stays 3 cm inside the two feet's support polygon
    # the body sways slowly on the ankles' PD stiffness (zeta ~ 0.1, docs/humanoid.md), so it
    # is not at rest: the contacts against the Newton-Euler force and ZMP of the motion
    weight = TOTAL_MASS * G
    np.testing.assert_allclose(run.force_error, 0.0, rtol=0, atol=1e-5 * weight)
    np.testing.assert_allclose(run.zmp_error, 0.0, rtol=0, atol=1e-8)
    assert run.left_share == pytest.approx(0.5, rel=1e-9)  # symmetric: half on each foot


def test_without_the_rotor_inertia_the_same_drives_let_it_fall():
    # the URDF as imported: the ankle pitch's I is the foot's alone, kp = I w^2 ~ 33 N m/rad,
    # far below the body's toppling stiffness per ankle, m g h / 2 ~ 210 N m/rad
    run = stand_on_pd_drives("urdf_as_imported", steps=1000)
    assert run.gains["left_ankle_pitch"][1] < 50.0
    assert not run.contacts_ok and run.pelvis_sink > 0.1


def sway(com_x: np.ndarray, dt: float = 0.001) -> tuple[float, float]:
    """Period [s] and damping ratio of the CoM's fore-aft sway, from its turning points after
    0.2 s (log decrement of successive half-swings about the mean of the last 2 s)."""
    x = com_x[200:]
    mean = x[-2000:].mean()
    turns = [i for i in range(1, len(x) - 1) if (x[i] - x[i - 1]) * (x[i + 1] - x[i]) < 0]
    period = 2 * float(np.mean(np.diff(turns))) * dt
    amplitudes = np.abs(x[turns] - mean)
    delta = 2 * float(np.mean(np.log(amplitudes[:-1] / amplitudes[1:])))  # per full period
    return period, delta / math.sqrt(4 * math.pi**2 + delta**2)


if __name__ == "__main__":  # the figures of docs/humanoid.md (PYTHONPATH=. python <this file>)
    for twin in ("mjcf", "urdf"):
        run = stand_on_pd_drives(twin)
        print(f"{twin}: pelvis sink {run.pelvis_sink * 1e3:.2f} mm, drift "
              f"{run.pelvis_drift * 1e3:.2f} mm, CoP margin {run.cop_margin * 1e3:.1f} mm, CoP x "
              f"{run.cop_x[0] * 1e3:.1f}..{run.cop_x[1] * 1e3:.1f} mm, contacts ok "
              f"{run.contacts_ok}, warnings {sum(run.warnings)}")
        print(f"  force error {np.abs(run.force_error).max():.1e} N, ZMP error "
              f"{np.abs(run.zmp_error).max():.1e} m, left share {run.left_share:.12f}")
        for name in ("left_ankle_pitch", "left_ankle_roll", "left_knee", "left_hip_pitch",
                     "torso_pitch"):
            i, p, d = run.gains[name]
            print(f"  {name}: I {i:.4f} kg m^2, kp {p:.0f} N m/rad, kd {d:.1f} N m s/rad")
    long = stand_on_pd_drives("mjcf", steps=8000)
    period, zeta = sway(long.com_x)
    print(f"mjcf, 8 s: sway period {period:.2f} s, damping ratio {zeta:.3f}, final CoM x "
          f"{long.com_x[-2000:].mean() * 1e3:.2f} mm, pelvis sink {long.pelvis_sink * 1e3:.2f} mm")
    fall = stand_on_pd_drives("urdf_as_imported", steps=1000)
    print(f"urdf as imported: ankle pitch kp {fall.gains['left_ankle_pitch'][1]:.1f} N m/rad, "
          f"pelvis sink {fall.pelvis_sink:.2f} m in 1 s, contacts ok {fall.contacts_ok}")
