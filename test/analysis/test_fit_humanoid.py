"""``zmp_analysis fit`` on pelvis-rooted humanoids (issue 16), an MJCF and a URDF written here:
a pelvis, two legs (thigh, shank, foot), a torso with arms and head, point-like masses. Every
mass, CoM height, l1, l2, sign, offset and support polygon below is worked out by hand from
the models' numbers (not from the code under test), for double and single support, the hips
and a torso joint as the waist, at qpos0 and at a crouch; the printed YAML is the ``/**`` /
``/**/controller`` parameter file with those values; bad stances, feet, postures and soles
exit with status 2 and one line."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from zmp_balance.analysis.fit import SOLE_TOLERANCE, FitError, convex_hull, fit_model

REPO = Path(__file__).resolve().parents[2]
G = 9.81
TOL = 1e-9

# The MJCF humanoid. World heights (the pelvis welded at z = 1.0): hips at 0.95 (y = +-0.1),
# knees 0.55, ankles 0.15, the soles' bottom 0.07 (boxes 0.2 x 0.1 x 0.04, centre 4 cm ahead of
# and 6 cm below the ankle), the torso joint 1.1. Masses [kg] and CoM heights [m]:
#   pelvis 8 at 1.0; torso 20 at 1.35; arms 2 x 2.5 at 1.25 (y = +-0.2); head 3 at 1.75;
#   thighs 2 x 4 at 0.75; shanks 2 x 3 at 0.35; feet 2 x 1 at 0.11, 3 cm ahead of the ankle.
# Ankles and hips have a pitch (+y) and a roll (+x) hinge, the torso too; knees pitch.
HUMANOID_MJCF = """<mujoco model="pelvis_rooted">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option gravity="0 0 -9.81"/>
  <default><geom contype="1" conaffinity="1"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1" pos="0 0 0.07"/>
    <body name="pelvis" pos="0 0 1.0">
      <inertial pos="0 0 0" mass="8" diaginertia="0.1 0.1 0.1"/>
      <body name="torso" pos="0 0 0.1">
        <joint name="torso_pitch" axis="0 1 0"/>
        <joint name="torso_roll" axis="1 0 0"/>
        <inertial pos="0 0 0.25" mass="20" diaginertia="0.5 0.4 0.2"/>
        <body name="l_arm" pos="0 0.2 0.35">
          <inertial pos="0 0 -0.2" mass="2.5" diaginertia="0.02 0.02 0.01"/>
        </body>
        <body name="r_arm" pos="0 -0.2 0.35">
          <inertial pos="0 0 -0.2" mass="2.5" diaginertia="0.02 0.02 0.01"/>
        </body>
        <body name="head" pos="0 0 0.55">
          <inertial pos="0 0 0.1" mass="3" diaginertia="0.01 0.01 0.01"/>
        </body>
      </body>
      {legs}
    </body>
  </worldbody>
  <keyframe>
    <key name="crouch" qpos="0 0  0 -0.2 0.4 -0.2 0  0 -0.2 0.4 -0.2 0"/>
  </keyframe>
</mujoco>
"""
LEG = """<body name="{s}_thigh" pos="0 {y} -0.05">
        <joint name="{s}_hip_roll" axis="1 0 0"/>
        <joint name="{s}_hip_pitch" axis="0 1 0"/>
        <inertial pos="0 0 -0.2" mass="4" diaginertia="0.05 0.05 0.01"/>
        <body name="{s}_shank" pos="0 0 -0.4">
          <joint name="{s}_knee" axis="0 1 0" range="0 2.5"/>
          <inertial pos="0 0 -0.2" mass="3" diaginertia="0.04 0.04 0.005"/>
          <body name="{s}_foot" pos="0 0 -0.4">
            <joint name="{s}_ankle_pitch" axis="0 1 0"/>
            <joint name="{s}_ankle_roll" axis="1 0 0"/>
            <inertial pos="0.03 0 -0.04" mass="1" diaginertia="0.002 0.004 0.004"/>
            {sole}
          </body>
        </body>
      </body>"""
BOX_SOLE = '<geom name="{s}_sole" type="box" size="0.1 0.05 0.02" pos="0.04 0 -0.06"/>'
# Four sole balls (r 1 cm, bottoms 8 cm below the ankle at x -0.05 and 0.13, y +-0.04) and a
# plate whose bottom is 1 cm higher: not a sole by the 2 mm rule, unless named with --sole.
BALL_SOLE = "\n".join(
    f'<geom name="{{s}}_ball{i}" type="sphere" size="0.01" pos="{x} {y} -0.07"/>'
    for i, (x, y) in enumerate([(-0.05, -0.04), (-0.05, 0.04), (0.13, -0.04), (0.13, 0.04)])
) + '\n<geom name="{s}_plate" type="box" size="0.08 0.03 0.005" pos="0.04 0 -0.065"/>'


def humanoid_mjcf(sole: str = BOX_SOLE) -> str:
    legs = "\n      ".join(LEG.format(s=s, y=y, sole=sole.format(s=s))
                           for s, y in (("l", 0.1), ("r", -0.1)))
    return HUMANOID_MJCF.replace("{legs}", legs)


# The URDF humanoid: the same legs, but each ankle is two links (pitch into a 0.2 kg ankle link
# at the ankle axis, roll into the foot), the left ankle pitch axis is -y, the torso is a 0.5 kg
# waist link on torso_pitch (at the pelvis + 0.1) carrying the torso on torso_roll, the arms a
# fixed link (MuJoCo fuses them into the torso: 25 kg, CoM (20 x 0.25 + 5 x 0.15)/25 = 0.23 above
# the torso joints). The pelvis is the root link at the origin: the ankles are 0.85 below it.
URDF_LINK = ('<link name="{name}"><inertial><origin xyz="{xyz}"/><mass value="{mass}"/>'
             '<inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial>'
             '{extra}</link>')
URDF_JOINT = ('<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
              '<origin xyz="{xyz}"/><axis xyz="{axis}"/>'
              '<limit lower="-2.5" upper="2.5" effort="100" velocity="1"/></joint>')


def humanoid_urdf() -> str:
    parts = ['<robot name="pelvis_rooted_urdf">']
    links = [("pelvis", "0 0 0", 8.0, ""), ("waist_link", "0 0 0", 0.5, ""),
             ("torso", "0 0 0.25", 20.0, ""), ("arms", "0 0 0.15", 5.0, "")]
    joints = [("torso_pitch", "revolute", "pelvis", "waist_link", "0 0 0.1", "0 1 0"),
              ("torso_roll", "revolute", "waist_link", "torso", "0 0 0", "1 0 0"),
              ("arms_fixed", "fixed", "torso", "arms", "0 0 0", "1 0 0")]
    sole = ('<collision><origin xyz="0.04 0 -0.06"/><geometry><box size="0.2 0.1 0.04"/>'
            '</geometry></collision>')
    for s, y, ankle_axis in (("l", 0.1, "0 -1 0"), ("r", -0.1, "0 1 0")):
        links += [(f"{s}_thigh", "0 0 -0.2", 4.0, ""), (f"{s}_shank", "0 0 -0.2", 3.0, ""),
                  (f"{s}_ankle", "0 0 0", 0.2, ""), (f"{s}_foot", "0.03 0 -0.04", 1.0, sole)]
        joints += [(f"{s}_hip_pitch", "revolute", "pelvis", f"{s}_thigh", f"0 {y} -0.05",
                    "0 1 0"),
                   (f"{s}_knee", "revolute", f"{s}_thigh", f"{s}_shank", "0 0 -0.4", "0 1 0"),
                   (f"{s}_ankle_pitch", "revolute", f"{s}_shank", f"{s}_ankle", "0 0 -0.4",
                    ankle_axis),
                   (f"{s}_ankle_roll", "revolute", f"{s}_ankle", f"{s}_foot", "0 0 0", "1 0 0")]
    parts += [URDF_LINK.format(name=n, xyz=xyz, mass=m, i=0.01, extra=e) for n, xyz, m, e in links]
    parts += [URDF_JOINT.format(name=n, kind=k, parent=p, child=c, xyz=xyz, axis=a)
              for n, k, p, c, xyz, a in joints]
    return "\n".join([*parts, "</robot>"]) + "\n"


@pytest.fixture
def mjcf(tmp_path) -> Path:
    path = tmp_path / "humanoid.xml"
    path.write_text(humanoid_mjcf())
    return path


@pytest.fixture
def urdf(tmp_path) -> Path:
    path = tmp_path / "humanoid.urdf"
    path.write_text(humanoid_urdf())
    return path


def run_cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "zmp_balance.analysis.cli", *args], cwd=REPO,
                          env=env, capture_output=True, text=True, timeout=120, check=False)


def robot(plane) -> tuple[float, float, float, float]:
    return plane.m1, plane.m2, plane.l1, plane.l2


def corners(polygon) -> list[float]:
    """[x1, y1, x2, y2, ...] of a polygon (pytest.approx takes flat sequences)."""
    return [float(c) for point in polygon for c in point]


# --------------------------------------------------------------------------------------------
# Double support


def test_double_support_with_the_hips_as_the_waist_mjcf(mjcf):
    fit = fit_model(mjcf, "l_ankle_pitch,r_ankle_pitch", "l_hip_pitch,r_hip_pitch")
    s = fit.sagittal
    assert fit.stance == "double" and fit.feet == ("l_foot", "r_foot")
    # Lower body: both legs (thighs 4 kg 0.6 m, shanks 3 kg 0.2 m above the ankles); upper:
    # pelvis, torso, arms, head above the hips (0.8 m above the ankles); the feet left out.
    m1, m2 = 2 * (4 + 3), 8 + 20 + 2 * 2.5 + 3
    h1 = (4 * 0.6 + 3 * 0.2) / 7
    c2 = (8 * 0.05 + 20 * 0.4 + 5 * 0.3 + 3 * 0.8) / m2
    assert (m1, m2) == (14, 36)
    assert robot(s) == pytest.approx((m1, m2, (m1 * h1 + m2 * 0.8) / (m1 + m2), c2), abs=TOL)
    assert (s.h1, s.h_waist, s.g) == pytest.approx((h1, 0.8, G), abs=TOL)
    assert s.l1 == pytest.approx(0.696, abs=TOL) and s.l2 == pytest.approx(12.3 / 36, abs=TOL)
    assert set(s.lower_bodies) == {"l_thigh", "l_shank", "r_thigh", "r_shank"}
    assert set(s.upper_bodies) == {"pelvis", "torso", "l_arm", "r_arm", "head"}
    # Pelvis-rooted: each ankle joint sits in its foot, each hip pitch in its thigh, both on
    # the ground side of the joint: theta = -q for all four (axes +y).
    assert [j.name for j in s.joints] == ["l_ankle_pitch", "r_ankle_pitch", "l_hip_pitch",
                                          "r_hip_pitch"]
    assert [j.sign for j in s.joints] == [-1.0] * 4 and s.joint_groups == (2, 2)
    assert [j.offset for j in s.joints] == [0.0] * 4
    # Two boxes x in [-0.06, 0.14] (4 cm ahead of the ankle, 10 cm long each way), y 0.1 +- 0.05
    # each side of the ZMP origin between the ankles: their hull is the outer rectangle, CCW.
    assert corners(fit.support.polygon) == pytest.approx(
        corners(((-0.06, -0.15), (0.14, -0.15), (0.14, 0.15), (-0.06, 0.15))), abs=1e-12)
    assert fit.support.x_range == pytest.approx((-0.06, 0.14), abs=1e-12)
    assert fit.support.y_range == pytest.approx((-0.15, 0.15), abs=1e-12)
    assert fit.support.ankle_height == pytest.approx(0.08, abs=1e-12)
    assert fit.support.sole_geoms == {"l_foot": ("l_sole",), "r_foot": ("r_sole",)}
    assert fit.static_cop == pytest.approx((0.0, 0.0), abs=1e-12)
    assert fit.posture == () and fit.all_warnings == []


def test_double_support_with_a_torso_joint_as_the_waist_mjcf(mjcf):
    s = fit_model(mjcf, "l_ankle_pitch,r_ankle_pitch", "torso_pitch").sagittal
    # The pelvis (8 kg, 0.85 m above the ankles) joins the legs; the torso joint is 0.95 up.
    m1, m2 = 14 + 8, 20 + 5 + 3
    h1 = (14 * 3 / 7 + 8 * 0.85) / m1
    c2 = (20 * 0.25 + 5 * 0.15 + 3 * 0.65) / m2
    assert robot(s) == pytest.approx((m1, m2, (m1 * h1 + m2 * 0.95) / 50, c2), abs=TOL)
    assert (s.l1, s.l2) == pytest.approx((0.788, 0.275), abs=TOL)
    assert set(s.lower_bodies) == {"pelvis", "l_thigh", "l_shank", "r_thigh", "r_shank"}
    # The torso joint's child (the torso) is on the far side: +1.
    assert [j.sign for j in s.joints] == [-1.0, -1.0, 1.0] and s.joint_groups == (2, 1)


def test_double_support_urdf_with_the_hips_and_a_crouch(urdf):
    # Knees bent 0.4 with the hips and ankles at -0.2 (the left ankle's axis is -y: +0.2):
    # feet flat, shanks leaning 0.2 forward, thighs 0.2 back, pelvis upright and 0.8 (1 -
    # cos 0.2) lower. Heights in the legs scale with cos 0.2; the upper body only drops.
    posture = {"l_hip_pitch": -0.2, "l_knee": 0.4, "l_ankle_pitch": 0.2,
               "r_hip_pitch": -0.2, "r_knee": 0.4, "r_ankle_pitch": -0.2}
    fit = fit_model(urdf, "l_ankle_pitch,r_ankle_pitch", "l_hip_pitch,r_hip_pitch",
                    posture=posture)
    s = fit.sagittal
    c = math.cos(0.2)
    # The ankle links (0.2 kg, on the ankle axes) are below the ankle pitch joints: feet.
    m1, m2 = 14.0, 8 + 0.5 + 25
    h1, h_w = 3 / 7 * c, 0.8 * c
    c2 = (8 * 0.05 + 0.5 * 0.15 + 25 * (0.15 + 0.23)) / m2
    assert robot(s) == pytest.approx((m1, m2, (m1 * h1 + m2 * h_w) / (m1 + m2), c2), abs=TOL)
    assert (s.h1, s.h_waist) == pytest.approx((h1, h_w), abs=TOL)
    assert set(s.upper_bodies) == {"pelvis", "waist_link", "torso"}
    # The left ankle: child on the ground side (-1) times its axis against +y (-1): +1.
    assert [j.sign for j in s.joints] == [1.0, -1.0, -1.0, -1.0]
    assert [j.offset for j in s.joints] == pytest.approx([0.2, -0.2, -0.2, -0.2], abs=1e-15)
    assert fit.feet == ("l_ankle", "r_ankle")
    assert fit.posture == (("l_knee", 0.4), ("r_knee", 0.4))
    # Thigh and shank CoMs halfway along links leaning 0.2: both 0.2 sin 0.2 ahead of the ankle;
    # the hips straight above the ankles.
    assert s.lower_com_offset == pytest.approx(0.2 * math.sin(0.2), abs=TOL)
    assert s.upper_com_offset == pytest.approx(0.0, abs=TOL)
    assert fit.static_cop == pytest.approx((m1 * 0.2 * math.sin(0.2) / (m1 + m2), 0.0), abs=TOL)
    assert fit.support.x_range == pytest.approx((-0.06, 0.14), abs=1e-9)
    assert fit.all_warnings == []


def test_the_keyframe_is_a_posture_and_its_other_joints_are_held(mjcf):
    fit = fit_model(mjcf, "l_ankle_pitch,r_ankle_pitch", "l_hip_pitch,r_hip_pitch",
                    keyframe="crouch")
    s = fit.sagittal
    c = math.cos(0.2)
    assert (s.h1, s.h_waist, s.l2) == pytest.approx((3 / 7 * c, 0.8 * c, 12.3 / 36), abs=TOL)
    assert [j.offset for j in s.joints] == pytest.approx([-0.2] * 4, abs=1e-15)
    # Every hinge the keyframe sets that is in no group, in model order.
    assert fit.posture == (("torso_pitch", 0.0), ("torso_roll", 0.0), ("l_hip_roll", 0.0),
                           ("l_knee", 0.4), ("l_ankle_roll", 0.0), ("r_hip_roll", 0.0),
                           ("r_knee", 0.4), ("r_ankle_roll", 0.0))
    assert fit.posture_source == "keyframe 'crouch'"


def test_a_floating_base_anywhere_gives_the_same_fit(tmp_path, mjcf):
    # The pelvis on a free joint, the keyframe putting it elsewhere and pitched 0.1 rad: the
    # floor follows the stance foot, so nothing changes but rounding.
    text = (humanoid_mjcf().replace('<body name="pelvis" pos="0 0 1.0">',
                                    '<body name="pelvis" pos="0 0 1.0"><freejoint/>')
            .replace('<key name="crouch" qpos="',
                     f'<key name="crouch" qpos="0.3 -0.2 0.9 {math.cos(0.05)} 0 '
                     f'{math.sin(0.05)} 0 '))
    free = tmp_path / "free.xml"
    free.write_text(text)
    groups = ("l_ankle_pitch,r_ankle_pitch", "l_hip_pitch,r_hip_pitch")
    a = fit_model(mjcf, *groups, keyframe="crouch")
    b = fit_model(free, *groups, keyframe="crouch")
    for key in ("m1", "m2", "l1", "l2", "h1", "h_waist", "com_offset", "inertia_ratio_lower",
                "inertia_ratio_upper"):
        assert getattr(b.sagittal, key) == pytest.approx(getattr(a.sagittal, key), abs=1e-12)
    assert corners(b.support.polygon) == pytest.approx(corners(a.support.polygon), abs=1e-12)
    assert b.static_cop == pytest.approx(a.static_cop, abs=1e-12)
    assert b.posture == a.posture and b.all_warnings == []


def test_the_lateral_plane_in_double_support_is_refused(mjcf):
    # The ankle roll axes are 0.2 m apart: legs, pelvis and floor are a parallelogram in which
    # the pelvis cannot roll about an ankle axis, which the two-mass model has it do.
    with pytest.raises(FitError, match=r"0\.1 m off one line.*closed chain.*--stance single"):
        fit_model(mjcf, "l_ankle_pitch,r_ankle_pitch", "l_hip_pitch,r_hip_pitch",
                  "l_ankle_roll,r_ankle_roll", "torso_roll")
    # MuJoCo's kinematics say why: both ankle rolls turned by theta (q = -theta) drive the
    # right foot 0.2 theta into the floor as the left foot sees it; both pitches keep it put.
    import mujoco
    import numpy as np

    m = mujoco.MjModel.from_xml_path(str(mjcf))
    d = mujoco.MjData(m)

    def right_foot_seen_from_the_left(turned: tuple[str, ...], theta: float):
        d.qpos[:] = m.qpos0
        for name in turned:
            d.qpos[m.jnt_qposadr[m.joint(name).id]] = -theta
        mujoco.mj_forward(m, d)
        left, right = m.body("l_foot").id, m.body("r_foot").id
        return d.xmat[left].reshape(3, 3).T @ (d.xpos[right] - d.xpos[left])

    still = right_foot_seen_from_the_left((), 0.0)
    rolled = right_foot_seen_from_the_left(("l_ankle_roll", "r_ankle_roll"), 1e-4) - still
    pitched = right_foot_seen_from_the_left(("l_ankle_pitch", "r_ankle_pitch"), 1e-4) - still
    assert rolled[2] == pytest.approx(-0.2 * 1e-4, rel=1e-6)
    assert np.abs(pitched).max() < 1e-15


# --------------------------------------------------------------------------------------------
# Single support


def test_single_support_with_the_hip_as_the_waist_both_planes_mjcf(mjcf):
    fit = fit_model(mjcf, "l_ankle_pitch", "l_hip_pitch", "l_ankle_roll", "l_hip_roll")
    assert fit.stance == "single" and fit.feet == ("l_foot",)
    # On the left foot: its shank and thigh are m1; the hip carries the pelvis, torso, arms,
    # head and the right leg with its foot (4 + 3 + 1 kg at 0.6, 0.2, -0.04 m above the ankle).
    m1, m2 = 7.0, 36 + 8
    h1 = 3 / 7
    c2 = (12.3 + 4 * (0.6 - 0.8) + 3 * (0.2 - 0.8) + 1 * (-0.04 - 0.8)) / m2
    for plane in (fit.sagittal, fit.lateral):
        assert robot(plane) == pytest.approx((m1, m2, (m1 * h1 + m2 * 0.8) / 51, c2), abs=TOL)
        assert set(plane.upper_bodies) == {"pelvis", "torso", "l_arm", "r_arm", "head",
                                           "r_thigh", "r_shank", "r_foot"}
        assert [j.sign for j in plane.joints] == [-1.0, -1.0]
    # Lateral "forward" is -y: the right leg (8 kg at y = -0.1) puts the upper body's CoM
    # 0.1 + 0.8/44 m to the right of the left ankle (y = +0.1); sagittally the right foot's
    # 3 cm: 0.03/44.
    assert fit.lateral.upper_com_offset == pytest.approx(0.1 + 0.8 / 44, abs=TOL)
    assert fit.lateral.com_offset == pytest.approx(0.1 + 0.1 / 51, abs=TOL)
    assert fit.sagittal.upper_com_offset == pytest.approx(0.03 / 44, abs=TOL)
    assert fit.static_cop == pytest.approx((0.03 / 51, -(0.1 + 0.1 / 51)), abs=TOL)
    # One box under the left ankle; standing on it at qpos0 the robot leans off it.
    assert corners(fit.support.polygon) == pytest.approx(
        corners(((-0.06, -0.05), (0.14, -0.05), (0.14, 0.05), (-0.06, 0.05))), abs=1e-12)
    assert any("to the right (-y) of the ankle axis" in w for w in fit.lateral.warnings)
    assert any("outside the support polygon" in w for w in fit.warnings)


def test_single_support_with_a_torso_joint_the_other_leg_is_lower_body(mjcf):
    fit = fit_model(mjcf, "r_ankle_pitch", "torso_pitch", foot="right")
    s = fit.sagittal
    m1 = 7 + 8 + 8  # the stance shank and thigh, the pelvis, the left leg with its foot
    h1 = (3 + 8 * 0.85 + 4 * 0.6 + 3 * 0.2 + 1 * -0.04) / m1
    assert (s.m1, s.m2, s.h1, s.h_waist) == pytest.approx((m1, 28, h1, 0.95), abs=TOL)
    assert set(s.lower_bodies) == {"r_thigh", "r_shank", "pelvis", "l_thigh", "l_shank",
                                   "l_foot"}
    assert [j.sign for j in s.joints] == [-1.0, 1.0] and fit.feet == ("r_foot",)


def test_single_support_urdf_both_planes_the_lowest_ankle_link_is_the_foot(urdf):
    # The right leg's ankle pitch turns the ankle link, its roll the foot: the foot below both
    # is the stance foot. Sagittal: the ankle link is below the pitch joint (left out); lateral:
    # it is between the roll joint and the waist (lower body), and so is the waist link, which
    # torso_pitch turns but torso_roll does not.
    fit = fit_model(urdf, "r_ankle_pitch", "torso_pitch", "r_ankle_roll", "torso_roll")
    assert fit.feet == ("r_foot",)
    s, lat = fit.sagittal, fit.lateral
    legs = 2 * 3 * 0.2 + 2 * 4 * 0.6  # shanks and thighs [kg m above the ankles]
    m1 = 3 + 4 + 8 + 4 + 3 + 0.2 + 1  # + the left ankle link and foot
    h1 = (legs + 8 * 0.85 + 0.2 * 0.0 + 1 * -0.04) / m1
    assert robot(s) == pytest.approx((m1, 25.5, (m1 * h1 + 25.5 * 0.95) / (m1 + 25.5),
                                      25 * 0.23 / 25.5), abs=TOL)
    m1_lat = m1 + 0.2 + 0.5
    h1_lat = (m1 * h1 + 0.2 * 0.0 + 0.5 * 0.95) / m1_lat
    assert robot(lat) == pytest.approx((m1_lat, 25.0, (m1_lat * h1_lat + 25 * 0.95)
                                        / (m1_lat + 25), 0.23), abs=TOL)
    assert "r_ankle" not in s.lower_bodies and "r_ankle" in lat.lower_bodies
    assert "waist_link" in s.upper_bodies and "waist_link" in lat.lower_bodies
    assert [j.sign for j in s.joints] == [-1.0, 1.0]
    assert [j.sign for j in lat.joints] == [-1.0, 1.0]
    # The right foot's box, in the frame under the right ankle.
    assert fit.support.x_range == pytest.approx((-0.06, 0.14), abs=1e-9)
    assert fit.support.y_range == pytest.approx((-0.05, 0.05), abs=1e-9)


def test_a_bent_knee_alone_tilts_the_floor_with_the_foot(mjcf):
    # Only the knee is set: the foot (and the floor it stands on) turns with the shank, so in
    # the foot's frame the shank stands upright and the thigh and everything above lean back
    # 0.3: the waist (torso joint, 0.15 above the hip) is 0.4 + 0.55 cos 0.3 above the ankle.
    # A point (x, z) from the hip in the pelvis frame is at 0.4 + z cos 0.3 + x sin 0.3 (the
    # right foot's CoM: x 0.03, z -0.84).
    fit = fit_model(mjcf, "l_ankle_pitch", "torso_pitch", posture={"l_knee": 0.3})
    s = fit.sagittal
    assert s.h_waist == pytest.approx(0.4 + 0.55 * math.cos(0.3), abs=TOL)
    assert s.h1 == pytest.approx(
        (3 * 0.2 + 4 * (0.4 + 0.2 * math.cos(0.3)) + 8 * (0.4 + 0.45 * math.cos(0.3))
         + 4 * (0.4 + 0.2 * math.cos(0.3)) + 3 * (0.4 - 0.2 * math.cos(0.3))
         + 1 * (0.4 + 0.4 * math.cos(0.3) - 0.84 * math.cos(0.3) + 0.03 * math.sin(0.3)))
        / 23, abs=TOL)
    assert s.axis == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
    assert fit.posture == (("l_knee", 0.3),)
    # The sole stays flat under the ankle in the foot's frame.
    assert fit.support.x_range == pytest.approx((-0.06, 0.14), abs=1e-9)


@pytest.mark.parametrize(("model", "args", "kwargs"), [
    ("mjcf", ("l_ankle_pitch,r_ankle_pitch", "l_hip_pitch,r_hip_pitch"), {}),
    ("mjcf", ("l_ankle_pitch,r_ankle_pitch", "torso_pitch"), {"keyframe": "crouch"}),
    ("mjcf", ("l_ankle_pitch", "l_hip_pitch", "l_ankle_roll", "l_hip_roll"), {}),
    ("mjcf", ("r_ankle_pitch", "torso_pitch"), {"posture": {"r_knee": 0.3}}),
    ("urdf", ("l_ankle_pitch,r_ankle_pitch", "l_hip_pitch,r_hip_pitch"),
     {"posture": {"l_hip_pitch": -0.2, "l_knee": 0.4, "l_ankle_pitch": 0.2,
                  "r_hip_pitch": -0.2, "r_knee": 0.4, "r_ankle_pitch": -0.2}}),
    ("urdf", ("r_ankle_pitch", "torso_pitch", "r_ankle_roll", "torso_roll"), {}),
])
def test_signs_and_c1_agree_with_mujoco_kinematics(mjcf, urdf, model, args, kwargs):
    # Independently of the split: turn each group by +-1e-6 rad through its joints
    # (q = q0 + sign * delta), let MuJoCo move the bodies, look at them from the stance foot
    # (as if it stayed on the floor) and difference the centre of mass of m1 + m2 along the
    # plane's forward: that is c1 (c2) of eq. (7), which the fit makes the model's exactly. A
    # wrong sign turns it negative; a wrong split changes the masses in it. In double support
    # the other foot must stay where it is (the group turns the legs together).
    import mujoco
    import numpy as np

    path = mjcf if model == "mjcf" else urdf
    fit = fit_model(path, *args, **kwargs)
    m = mujoco.MjModel.from_xml_path(str(path))
    if model == "urdf":  # as the fit loads it: the root link free, not fused into the world
        spec = mujoco.MjSpec.from_file(str(path))
        spec.worldbody.bodies[0].add_freejoint()
        m = spec.compile()
    d = mujoco.MjData(m)
    base = m.key_qpos[0].copy() if "keyframe" in kwargs else m.qpos0.copy()
    for name, value in kwargs.get("posture", {}).items():
        base[m.jnt_qposadr[m.joint(name).id]] = value
    feet = [m.body(f).id for f in fit.feet]

    def seen_from_the_foot(qpos):
        """Positions and rotations as the first stance foot sees them."""
        d.qpos[:] = qpos
        mujoco.mj_forward(m, d)
        r, p = d.xmat[feet[0]].reshape(3, 3).copy(), d.xpos[feet[0]].copy()
        return (lambda x: r.T @ (x - p)), (lambda b: r.T @ d.xmat[b].reshape(3, 3))

    def other_feet(qpos):
        where, turn = seen_from_the_foot(qpos)
        return [np.concatenate([where(d.xpos[f]), turn(f).ravel()]) for f in feet[1:]]

    feet0 = other_feet(base)
    d.qpos[:] = m.qpos0
    mujoco.mj_forward(m, d)  # up: the world's z as the foot sees it at qpos0 (flat on the floor)
    up = d.xmat[feet[0]].reshape(3, 3).T @ np.array([0.0, 0.0, 1.0])
    d.qpos[:] = base
    mujoco.mj_forward(m, d)
    r0 = d.xmat[feet[0]].reshape(3, 3).copy()
    delta = 1e-6
    for plane in fit.planes:
        bodies = [m.body(b).id for b in set(plane.lower_bodies) | set(plane.upper_bodies)]
        mass = np.array([m.body_mass[b] for b in bodies])
        forward = np.cross(r0.T @ np.array(plane.axis), up)
        total = plane.m1 + plane.m2
        want = ((total * plane.l1 + plane.m2 * plane.l2) / total, plane.m2 * plane.l2 / total)
        for joints, c in ((plane.ankle_joints, want[0]), (plane.waist_joints, want[1])):
            coms = []
            for step in (delta, -delta):
                qpos = base.copy()
                for j in joints:
                    qpos[m.jnt_qposadr[m.joint(j.name).id]] += j.sign * step
                where, _ = seen_from_the_foot(qpos)
                xs = np.array([where(d.xipos[b]) for b in bodies])
                coms.append((mass[:, None] * xs).sum(axis=0) / mass.sum())
                for moved, still in zip(other_feet(qpos), feet0, strict=True):
                    assert np.abs(moved - still).max() < 1e-10, (plane.plane, joints[0].name)
            measured = float((coms[0] - coms[1]) @ forward) / (2 * delta)
            assert measured == pytest.approx(c, rel=1e-6), (plane.plane, joints[0].name)


# --------------------------------------------------------------------------------------------
# Soles


def test_sole_balls_and_the_2_mm_rule_and_sole_patterns(tmp_path):
    path = tmp_path / "balls.xml"
    path.write_text(humanoid_mjcf(BALL_SOLE))
    fit = fit_model(path, "l_ankle_pitch,r_ankle_pitch", "l_hip_pitch,r_hip_pitch")
    # The balls' bottoms: x -0.05 and 0.13, y 0.1 +- 0.04 and -0.1 +- 0.04; the plate is 1 cm
    # higher (> SOLE_TOLERANCE) and left out.
    assert SOLE_TOLERANCE < 0.01
    assert corners(fit.support.polygon) == pytest.approx(
        corners(((-0.05, -0.14), (0.13, -0.14), (0.13, 0.14), (-0.05, 0.14))), abs=1e-12)
    assert fit.support.sole_geoms["l_foot"] == ("l_ball0", "l_ball1", "l_ball2", "l_ball3")
    assert fit.support.ankle_height == pytest.approx(0.08, abs=1e-12)
    # Named: the plates' bottoms (x 0.04 +- 0.08, y +-0.1 +- 0.03).
    named = fit_model(path, "l_ankle_pitch,r_ankle_pitch", "l_hip_pitch,r_hip_pitch",
                      sole="*_plate")
    assert named.support.x_range == pytest.approx((-0.04, 0.12), abs=1e-12)
    assert named.support.y_range == pytest.approx((-0.13, 0.13), abs=1e-12)
    assert named.support.ankle_height == pytest.approx(0.07, abs=1e-12)


FOOT_ROOTED_SOLE = """<mujoco>
  <compiler angle="radian" inertiafromgeom="false"/>
  <asset><mesh name="slab" vertex="-0.06 -0.04 0  0.16 -0.04 0  0.16 0.04 0  -0.06 0.04 0
                                   -0.06 -0.04 0.02  0.16 -0.04 0.02  0.16 0.04 0.02
                                   -0.06 0.04 0.02"/></asset>
  <worldbody>
    <body name="foot">
      <inertial pos="0 0 0.02" mass="1" diaginertia="0.01 0.01 0.01"/>
      {geom}
      <body name="lower"><joint name="ankle" axis="0 1 0"/>
        <inertial pos="0 0 0.5" mass="30" diaginertia="1 1 1"/>
        <body name="upper" pos="0 0 1"><joint name="waist" axis="0 1 0"/>
          <inertial pos="0 0 0.5" mass="40" diaginertia="1 1 1"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize(("geom", "polygon"), [
    # A vertical cylinder r 0.05 round x = 0.05: its bottom disc (32 rim points).
    ('<geom type="cylinder" size="0.05 0.01" pos="0.05 0 0.01"/>',
     [(0.05 + 0.05 * math.cos(2 * math.pi * k / 32), 0.05 * math.sin(2 * math.pi * k / 32))
      for k in range(16, 32)] + [(0.05 + 0.05 * math.cos(2 * math.pi * k / 32),
                                  0.05 * math.sin(2 * math.pi * k / 32)) for k in range(16)]),
    # A capsule lying along x: its bottom line from x -0.05 to 0.15 (no area).
    ('<geom type="capsule" size="0.01" fromto="-0.05 0 0.01 0.15 0 0.01"/>',
     [(-0.05, 0.0), (0.15, 0.0)]),
    # A mesh slab: its four bottom corners.
    ('<geom type="mesh" mesh="slab"/>', [(-0.06, -0.04), (0.16, -0.04), (0.16, 0.04),
                                          (-0.06, 0.04)]),
    # An ellipsoid touches in one point below its centre.
    ('<geom type="ellipsoid" size="0.1 0.05 0.02" pos="0.03 0.01 0.02"/>', [(0.03, 0.01)]),
])
def test_sole_shapes(tmp_path, geom, polygon):
    path = tmp_path / "foot.xml"
    path.write_text(FOOT_ROOTED_SOLE.replace("{geom}", geom))
    fit = fit_model(path, "ankle", "waist")
    start = min(range(len(polygon)), key=lambda i: polygon[i])
    want = polygon[start:] + polygon[:start]
    assert len(fit.support.polygon) == len(want)
    # (MuJoCo keeps mesh vertices in single precision.)
    assert corners(fit.support.polygon) == pytest.approx(corners(want), abs=1e-7)
    assert any("no area" in w for w in fit.warnings) == (len(want) < 3)


def test_convex_hull_is_counterclockwise_without_inner_or_collinear_points():
    points = [(0, 0), (1, 0), (2, 0), (2, 1), (1, 1), (0.5, 0.5), (0, 1), (2, 0.5), (1, 0)]
    assert convex_hull(points) == ((0, 0), (2, 0), (2, 1), (0, 1))
    assert convex_hull([(1, 1), (1, 1)]) == ((1.0, 1.0),)
    assert convex_hull([(0, 0), (1, 1), (2, 2)]) == ((0.0, 0.0), (2.0, 2.0))


# --------------------------------------------------------------------------------------------
# The YAML


def test_the_yaml_is_a_namespace_free_parameter_file_with_the_fitted_values(mjcf):
    result = run_cli("fit", "--model", str(mjcf), "--ankle", "l_ankle_pitch,r_ankle_pitch",
                     "--waist", "l_hip_pitch,r_hip_pitch", "--keyframe", "crouch")
    assert result.returncode == 0, result.stderr
    document = yaml.safe_load(result.stdout)
    assert list(document) == ["/**", "/**/controller"]
    assert document["/**/controller"] == {"ros__parameters": {}}
    p = document["/**"]["ros__parameters"]
    c = math.cos(0.2)
    m1, m2, h1, h_w = 14.0, 36.0, 3 / 7 * c, 0.8 * c
    assert set(p) == {"joint_names", "joint_groups", "joint_signs", "joint_offsets", "robot",
                      "support_interval", "support_polygon", "posture"}
    assert p["robot"] == pytest.approx({"m1": m1, "m2": m2, "l1": (m1 * h1 + m2 * h_w) / 50,
                                        "l2": 12.3 / 36, "g": G}, abs=1e-11)
    assert p["joint_names"] == ["l_ankle_pitch", "r_ankle_pitch", "l_hip_pitch", "r_hip_pitch"]
    assert p["joint_groups"] == [2, 2] and all(isinstance(n, int) for n in p["joint_groups"])
    assert p["joint_signs"] == [-1.0, -1.0, -1.0, -1.0]
    assert p["joint_offsets"] == [-0.2, -0.2, -0.2, -0.2]
    assert p["support_interval"] == [-0.06, 0.14]
    assert p["support_polygon"] == [-0.06, -0.15, 0.14, -0.15, 0.14, 0.15, -0.06, 0.15]
    assert p["posture"]["joint_names"] == ["torso_pitch", "torso_roll", "l_hip_roll", "l_knee",
                                           "l_ankle_roll", "r_hip_roll", "r_knee",
                                           "r_ankle_roll"]
    assert p["posture"]["positions"] == [0.0, 0.0, 0.0, 0.4, 0.0, 0.0, 0.4, 0.0]
    floats = (p["joint_signs"] + p["joint_offsets"] + p["support_interval"]
              + p["support_polygon"] + p["posture"]["positions"] + list(p["robot"].values()))
    assert all(isinstance(v, float) for v in floats)
    for words in ("double support on 'l_foot', 'r_foot'", "keyframe 'crouch'",
                  "theta = sign * (q - offset)", "x forward, y left",
                  "midpoint of the two ankle axes", "l_thigh, l_shank, r_thigh, r_shank"):
        assert words in result.stdout


def test_the_yaml_of_both_planes_in_single_support(mjcf):
    result = run_cli("fit", "--model", str(mjcf), "--ankle", "l_ankle_pitch", "--waist",
                     "l_hip_pitch", "--lateral-ankle", "l_ankle_roll", "--lateral-waist",
                     "l_hip_roll", "--posture", "l_knee=0.0")
    assert result.returncode == 0, result.stderr
    p = yaml.safe_load(result.stdout)["/**"]["ros__parameters"]
    assert p["planes"] == ["sagittal", "lateral"]
    lateral = p["lateral"]
    assert set(lateral) == {"joint_names", "joint_groups", "joint_signs", "joint_offsets",
                            "robot", "support_interval"}
    assert lateral["joint_names"] == ["l_ankle_roll", "l_hip_roll"]
    assert (lateral["joint_groups"], lateral["joint_signs"]) == ([1, 1], [-1.0, -1.0])
    assert lateral["robot"] == pytest.approx(
        {"m1": 7.0, "m2": 44.0, "l1": 38.2 / 51, "l2": 8.86 / 44}, abs=1e-11)
    assert lateral["support_interval"] == [-0.05, 0.05] and p["support_interval"] == [-0.06, 0.14]
    assert p["posture"] == {"joint_names": ["l_knee"], "positions": [0.0]}
    assert result.stderr.count("warning:") == 2  # the lean off the foot, twice said


def test_ros_parses_the_yaml(tmp_path, mjcf):
    # rcl's own YAML parser (what --params-file uses) takes the file: the /** and
    # /**/controller sections, the empty {} and the integer and double arrays. rclpy.init
    # creates no node, so nothing goes on the network.
    pytest.importorskip("rclpy")
    result = run_cli("fit", "--model", str(mjcf), "--ankle", "l_ankle_pitch,r_ankle_pitch",
                     "--waist", "torso_pitch", "--posture", "l_knee=0.1,r_knee=0.1")
    assert result.returncode == 0, result.stderr
    path = tmp_path / "fitted.yaml"
    path.write_text(result.stdout)
    code = ("import sys, rclpy\nfrom rclpy.context import Context\nc = Context()\n"
            "rclpy.init(args=['x', '--ros-args', '--params-file', sys.argv[1]], context=c)\n"
            "rclpy.shutdown(context=c)\nprint('parsed')\n")
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    parsed = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                            text=True, timeout=60, check=False, env=env, cwd=tmp_path)
    assert parsed.returncode == 0 and "parsed" in parsed.stdout, parsed.stderr[-2000:]


# --------------------------------------------------------------------------------------------
# Errors


@pytest.mark.parametrize(("args", "message"), [
    (("--ankle", "l_ankle_pitch,r_ankle_pitch", "--waist", "torso_pitch", "--stance", "single",
      "--foot", "left"), "--ankle 'r_ankle_pitch': no stance foot below it (single support on "
                         "'l_foot'"),
    (("--ankle", "l_ankle_pitch", "--waist", "torso_pitch", "--stance", "double"),
     "--stance double: needs the ankle joint of each foot in --ankle"),
    (("--ankle", "l_ankle_pitch", "--waist", "torso_pitch", "--foot", "right"),
     "--foot right: the --ankle joints' feet (l_foot) are at y = +0.1"),
    (("--ankle", "l_ankle_pitch,r_ankle_pitch", "--waist", "torso_pitch", "--foot", "left"),
     "--foot 'left': goes with --stance single"),
    (("--ankle", "l_ankle_pitch,r_ankle_pitch", "--waist", "torso_pitch", "--stance",
      "single"), "choose the stance foot with --foot"),
    (("--ankle", "l_ankle_pitch", "--waist", "l_hip_pitch,r_hip_pitch"),
     "--waist 'r_hip_pitch': not between the lower body"),
    (("--ankle", "l_ankle_pitch,l_knee", "--waist", "torso_pitch"),
     "--ankle 'l_ankle_pitch' and 'l_knee' are on the same foot"),
    (("--ankle", "l_ankle_pitch", "--waist", "torso_pitch", "--feet", "l_thigh"),
     "--feet 'l_thigh': not below any --ankle joint"),
    (("--ankle", "l_ankle_pitch", "--waist", "torso_pitch", "--feet", "l_fot"),
     "--feet 'l_fot': no such body in the model"),
    (("--ankle", "l_ankle_pitch", "--waist", "torso_pitch", "--posture", "l_knee=abc"),
     "--posture 'l_knee=abc': 'abc' is not a number"),
    (("--ankle", "l_ankle_pitch", "--waist", "torso_pitch", "--posture", "l_kne=0.1"),
     "--posture 'l_kne=0.1': no such joint in the model"),
    (("--ankle", "l_ankle_pitch", "--waist", "torso_pitch", "--posture", "l_knee"),
     "--posture 'l_knee': must be joint=angle"),
    (("--ankle", "l_ankle_pitch", "--waist", "torso_pitch", "--keyframe", "stand"),
     "--keyframe 'stand': no such keyframe in the model (keyframes: crouch)"),
    (("--ankle", "l_ankle_pitch", "--waist", "torso_pitch", "--sole", "l_heel"),
     "--sole 'l_heel': no geom of the stance foot 'l_foot' matches (its geoms: l_sole)"),
    (("--ankle", "l_ankle_pitch,l_ankle_pitch", "--waist", "torso_pitch"),
     "'l_ankle_pitch' is given twice"),
    (("--ankle", "l_ankle_pitch,", "--waist", "torso_pitch"), "none empty"),
    (("--ankle", "l_ankle_pitch", "--waist", "torso_roll"), "not one plane"),
])
def test_bad_stances_feet_postures_and_soles_exit_2_with_one_line(mjcf, args, message):
    result = run_cli("fit", "--model", str(mjcf), *args)
    assert result.returncode == 2, result.stdout
    assert result.stdout == ""
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr


def test_a_posture_outside_the_joint_range_is_warned_about(mjcf):
    fit = fit_model(mjcf, "l_ankle_pitch", "torso_pitch", posture={"l_knee": -0.1})
    assert any("'l_knee=-0.1' is outside the joint's range [0, 2.5]" in w for w in fit.warnings)
