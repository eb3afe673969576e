"""``zmp_analysis fit`` on foot-rooted robots: robots built here from known masses, lengths and
inertias (MJCF and URDF, one and two planes) give them back to 1e-6, and every number the fit
printed before issue 16 bit for bit; the approximation figures agree with hand calculations and
the linearised ZMP with a finite-difference one; the printed YAML is a parameter file whose
keys the controller knows (the joint_groups/signs/offsets, support_polygon and posture keys
aside, which the schema is getting); bad joints exit with status 2 and one line. Pelvis-rooted
humanoids: test_fit_humanoid.py."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from zmp_balance.analysis.fit import Bodies, FitError, fit_model, rigid_body_coefficients
from zmp_balance.config import controller_config, plant_config
from zmp_balance.config.files import load_parameter_file
from zmp_balance.plants.mujoco import FOOT_HALF_WIDTH, SPHERE_RADII, robot_mjcf

REPO = Path(__file__).resolve().parents[2]
G = 9.81
TOL = 1e-6
def flat(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(flat(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def controller_values(text: str, tmp_path: Path) -> dict:
    """The parameters the controller gets from the printed YAML, read as a parameter file
    (``/**`` then ``/**/controller``; every key must be in the schema)."""
    document = yaml.safe_load(text)
    assert set(document) == {"/**", "/**/controller"}
    path = tmp_path / "fitted.yaml"
    path.write_text(text)
    return load_parameter_file(path, "controller")


def run_cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "zmp_balance.analysis.cli", *args], cwd=REPO,
                          env=env, capture_output=True, text=True, timeout=120, check=False)


def generated(tmp_path: Path, m1=25.3, m2=41.7, l1=0.87, l2=0.43, rods=False) -> Path:
    config = plant_config({"robot.m1": m1, "robot.m2": m2, "robot.l1": l1,
                                          "robot.l2": l2})
    path = tmp_path / "generated.xml"
    path.write_text(robot_mjcf(config, mass_distribution="rods" if rods else "spheres"))
    return path


def test_the_generated_mjcf_gives_its_parameters_back(tmp_path):
    fit = fit_model(generated(tmp_path), "ankle_pitch", "waist_pitch").sagittal
    assert (fit.m1, fit.m2, fit.l1, fit.l2, fit.g) == pytest.approx(
        (25.3, 41.7, 0.87, 0.43, G), abs=TOL)
    assert fit.lower_bodies == ("lower_link",) and fit.upper_bodies == ("upper_link",)
    # Solid spheres (I = 2/5 m r^2) at the model's points: J = m l^2 + 2/5 m r^2.
    r1, r2 = SPHERE_RADII
    assert fit.inertia_ratio_lower == pytest.approx(1 + 0.4 * r1**2 / 0.87**2, rel=1e-9)
    assert fit.inertia_ratio_upper == pytest.approx(1 + 0.4 * r2**2 / 0.43**2, rel=1e-9)
    # d of eq. (7) misses the spheres' own inertias: by hand,
    # d1 = -(m1 l1^2 + m2 (l1+l2)^2 + I1 + I2) / (M g), d2 = -(m2 (l1+l2) l2 + I2) / (M g).
    m1, m2, l1, l2 = 25.3, 41.7, 0.87, 0.43
    i1, i2 = 0.4 * m1 * r1**2, 0.4 * m2 * r2**2
    d1 = -(m1 * l1**2 + m2 * (l1 + l2) ** 2 + i1 + i2) / ((m1 + m2) * G)
    d2 = -(m2 * (l1 + l2) * l2 + i2) / ((m1 + m2) * G)
    c1, c2 = ((m1 + m2) * l1 + m2 * l2) / (m1 + m2), m2 * l2 / (m1 + m2)
    assert fit.rigid_coefficients == pytest.approx((c1, c2, d1, d2), rel=1e-9)
    e = fit.coefficient_errors
    assert e[0] == pytest.approx(0.0, abs=1e-12) and e[1] == pytest.approx(0.0, abs=1e-12)
    assert e[2] == pytest.approx(-(i1 + i2) / (m1 * l1**2 + m2 * (l1 + l2) ** 2 + i1 + i2),
                                 rel=1e-9)
    assert e[3] == pytest.approx(-i2 / (m2 * (l1 + l2) * l2 + i2), rel=1e-9)


def test_rods_put_the_lower_mass_below_the_waist(tmp_path):
    # robot_mjcf "rods": each mass is a uniform rod along its link, CoM at mid-link.
    fit = fit_model(generated(tmp_path, rods=True), "ankle_pitch", "waist_pitch").sagittal
    m1, m2, l1, l2 = 25.3, 41.7, 0.87, 0.43
    assert (fit.h1, fit.h_waist, fit.c2) == pytest.approx((l1 / 2, l1, l2 / 2), abs=TOL)
    assert fit.l2 == pytest.approx(l2 / 2, abs=TOL)
    assert fit.l1 == pytest.approx((m1 * l1 / 2 + m2 * l1) / (m1 + m2), abs=TOL)
    # Rod about its end: m (3 rho^2 + l^2)/12 + m (l/2)^2 (rho = 0.03 m).
    j1 = m1 * (3 * 0.03**2 + l1**2) / 12 + m1 * (l1 / 2) ** 2
    assert fit.inertia_ratio_lower == pytest.approx(j1 / (m1 * fit.l1**2), rel=1e-9)


THREE_D = """<mujoco model="three_d">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option gravity="0 0 -9.80665"/>
  <worldbody>
    <body name="foot" pos="0.3 -0.2 0.0">
      <inertial pos="0.05 0 0.02" mass="1.5" diaginertia="0.01 0.01 0.01"/>
      <body name="shank" pos="0 0 0.07">
        <joint name="ankle_roll" type="hinge" axis="1 0 0"/>
        <joint name="ankle_pitch" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0.25" mass="4.0" diaginertia="0.09 0.085 0.01"/>
        <body name="thigh" pos="0 0 0.5">
          <inertial pos="0 0 0.2" mass="7.0" diaginertia="0.2 0.18 0.03"/>
          <body name="pelvis" pos="0 0 0.45">
            <inertial pos="0 0 0" mass="9.0" diaginertia="0.1 0.06 0.08"/>
            <body name="torso" pos="0 0 0.0">
              <joint name="waist_roll" type="hinge" axis="1 0 0"/>
              <joint name="waist_pitch" type="hinge" axis="0 1 0"/>
              <inertial pos="0 0 0.3" mass="25.0" diaginertia="1.1 0.9 0.3"/>
              <body name="head" pos="0 0 0.55">
                <inertial pos="0 0 0.1" mass="5.0" diaginertia="0.03 0.03 0.02"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_a_3d_robot_with_two_planes_and_several_bodies(tmp_path):
    path = tmp_path / "three_d.xml"
    path.write_text(THREE_D)
    fit = fit_model(path, "ankle_pitch", "waist_pitch", "ankle_roll", "waist_roll")
    # By hand, heights above the ankle axis (at z = 0.07): shank 0.25, thigh 0.5 + 0.2,
    # pelvis 0.5 + 0.45; the waist axis at 0.95; torso CoM 0.3 and head 0.65 above it.
    m1 = 4.0 + 7.0 + 9.0
    h1 = (4.0 * 0.25 + 7.0 * 0.7 + 9.0 * 0.95) / m1
    m2 = 25.0 + 5.0
    c2 = (25.0 * 0.3 + 5.0 * 0.65) / m2
    l1 = (m1 * h1 + m2 * 0.95) / (m1 + m2)
    for plane in (fit.sagittal, fit.lateral):
        assert (plane.m1, plane.m2, plane.l1, plane.l2, plane.g) == pytest.approx(
            (m1, m2, l1, c2, 9.80665), abs=TOL)
        assert plane.h1 == pytest.approx(h1, abs=TOL) and plane.h_waist == pytest.approx(0.95)
        assert set(plane.lower_bodies) == {"shank", "thigh", "pelvis"}
        assert set(plane.upper_bodies) == {"torso", "head"}
        assert plane.coefficient_errors[:2] == pytest.approx((0.0, 0.0), abs=1e-12)
        assert plane.warnings == ()
    # Inertia about the waist axis: the bodies' own (pitch: Iyy, roll: Ixx) + m d^2.
    j_pitch = 0.9 + 25.0 * 0.3**2 + 0.03 + 5.0 * 0.65**2
    j_roll = 1.1 + 25.0 * 0.3**2 + 0.03 + 5.0 * 0.65**2
    assert fit.sagittal.inertia_ratio_upper == pytest.approx(j_pitch / (m2 * c2**2), rel=1e-9)
    assert fit.lateral.inertia_ratio_upper == pytest.approx(j_roll / (m2 * c2**2), rel=1e-9)
    assert fit.sagittal.axis == pytest.approx((0.0, 1.0, 0.0))
    assert fit.lateral.axis == pytest.approx((1.0, 0.0, 0.0))


def urdf(mesh: str = "") -> str:
    collision = (f'<collision><geometry><mesh filename="{mesh}"/></geometry></collision>'
                 if mesh else "")
    limit = '<limit lower="-1" upper="1" effort="100" velocity="1"/>'
    return f"""<robot name="two_link">
  <link name="foot">
    <inertial><mass value="1.0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0"
      iyz="0"/></inertial>{collision}
  </link>
  <link name="lower">
    <inertial><origin xyz="0 0 0.4"/><mass value="20.0"/><inertia ixx="1.1" iyy="1.2"
      izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="upper">
    <inertial><origin xyz="0 0 0.3"/><mass value="35.0"/><inertia ixx="1.5" iyy="1.3"
      izz="0.2" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="ankle_pitch" type="revolute"><parent link="foot"/><child link="lower"/>
    <origin xyz="0 0 0.08"/><axis xyz="0 1 0"/>{limit}</joint>
  <joint name="waist_pitch" type="revolute"><parent link="lower"/><child link="upper"/>
    <origin xyz="0 0 0.9"/><axis xyz="0 1 0"/>{limit}</joint>
</robot>
"""


@pytest.mark.parametrize("mesh", ["", "package://nowhere/meshes/foot.stl"])
def test_a_urdf_gives_its_parameters_back(tmp_path, mesh):
    path = tmp_path / "robot.urdf"
    path.write_text(urdf(mesh))
    result = fit_model(path, "ankle_pitch", "waist_pitch")
    fit = result.sagittal
    # m1 20 kg at 0.4 m above the ankle axis (not the foot's origin: the ankle is 0.08 up),
    # waist 0.9 m above the ankle, m2 35 kg 0.3 m above the waist.
    assert (fit.m1, fit.m2, fit.l2, fit.g) == pytest.approx((20.0, 35.0, 0.3, G), abs=TOL)
    assert (fit.h1, fit.h_waist) == pytest.approx((0.4, 0.9), abs=TOL)
    assert fit.l1 == pytest.approx((20.0 * 0.4 + 35.0 * 0.9) / 55.0, abs=TOL)
    j1 = 1.2 + 20.0 * 0.4**2
    j2 = 1.3 + 35.0 * 0.3**2
    assert fit.inertia_ratio_lower == pytest.approx(j1 / (20.0 * fit.l1**2), rel=1e-9)
    assert fit.inertia_ratio_upper == pytest.approx(j2 / (35.0 * 0.09), rel=1e-9)
    assert ("without visual and collision geometry" in result.note) == bool(mesh)


def test_rigid_body_coefficients_match_finite_differences_of_the_exact_zmp():
    # Point bodies off the axes (x offsets), no inertia: the exact ZMP of rotated points,
    # p = sum m (x (g + zdd) - z xdd) / sum m (g + zdd), differentiated numerically.
    rng = np.random.default_rng(3)
    lower_pts = np.column_stack([rng.uniform(-0.05, 0.05, 3), np.zeros(3),
                                 rng.uniform(0.1, 0.8, 3)])
    upper_pts = np.column_stack([rng.uniform(-0.05, 0.08, 2), np.zeros(2),
                                 rng.uniform(1.0, 1.5, 2)])
    m_lo, m_up = rng.uniform(2, 10, 3), rng.uniform(5, 20, 2)
    waist = np.array([0.02, 0.0, 0.9])

    def rot(theta):  # about +y: x' = x cos + z sin, z' = -x sin + z cos
        c, s = np.cos(theta), np.sin(theta)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def positions(t1, t2):
        lo = lower_pts @ rot(t1).T
        w = rot(t1) @ waist
        up = (upper_pts - waist) @ rot(t1 + t2).T + w
        return np.vstack([lo, up])

    masses = np.concatenate([m_lo, m_up])

    def zmp(t1, t2, a1, a2, h=1e-4):
        # Accelerations by central differences along θ(t) = θ + a t²/2 at t = 0 (θ̇ = 0).
        r = [positions(t1 + a1 * (k * h) ** 2 / 2, t2 + a2 * (k * h) ** 2 / 2)
             for k in (-1, 0, 1)]
        acc = (r[0] - 2 * r[1] + r[2]) / h**2
        x, z = r[1][:, 0], r[1][:, 2]
        num = (masses * (x * (G + acc[:, 2]) - z * acc[:, 0])).sum()
        return num / (masses * (G + acc[:, 2])).sum()

    eps = 1e-5
    want = ((zmp(eps, 0, 0, 0) - zmp(-eps, 0, 0, 0)) / (2 * eps),
            (zmp(0, eps, 0, 0) - zmp(0, -eps, 0, 0)) / (2 * eps),
            (zmp(0, 0, 1e-3, 0) - zmp(0, 0, -1e-3, 0)) / 2e-3,
            (zmp(0, 0, 0, 1e-3) - zmp(0, 0, 0, -1e-3)) / 2e-3)

    def bodies(pts, m):
        return Bodies(tuple("b" for _ in m), m, pts, np.zeros((len(m), 3, 3)))

    got = rigid_body_coefficients(bodies(lower_pts, m_lo), bodies(upper_pts, m_up),
                                  np.array([0.0, 1.0, 0.0]), np.zeros(3), waist,
                                  np.array([0.0, 0.0, 1.0]), G)
    assert got == pytest.approx(want, rel=1e-5, abs=1e-8)


def test_the_printed_yaml_is_a_controller_parameter_file(tmp_path):
    model = generated(tmp_path)
    result = run_cli("fit", "--model", str(model), "--ankle", "ankle_pitch", "--waist",
                     "waist_pitch")
    assert result.returncode == 0, result.stderr
    assert "inertia about the ankle / (m1 l1^2) = 1.0" in result.stdout
    values = controller_values(result.stdout, tmp_path)
    config = controller_config(values)
    robot = config.sagittal.robot
    assert (robot.m1, robot.m2, robot.l1, robot.l2) == pytest.approx((25.3, 41.7, 0.87, 0.43),
                                                                     abs=TOL)
    assert config.joint_names == ("ankle_pitch", "waist_pitch")
    assert all(isinstance(values[f"robot.{k}"], float) for k in ("m1", "m2", "l1", "l2", "g"))
    # The generated sole (the default support_interval, FOOT_HALF_WIDTH each side) comes back;
    # a foot-rooted tree: both joints' child bodies are on the far side, signs +1.
    assert config.sagittal.support_interval == pytest.approx((-0.05, 0.2), abs=1e-12)
    new = flat(yaml.safe_load(result.stdout)["/**"]["ros__parameters"])
    h = FOOT_HALF_WIDTH
    assert new["support_polygon"] == pytest.approx([-0.05, -h, 0.2, -h, 0.2, h, -0.05, h],
                                                   abs=1e-12)
    assert (new["joint_groups"], new["joint_signs"], new["joint_offsets"]) == (
        [1, 1], [1.0, 1.0], [0.0, 0.0])


def test_the_lateral_fit_is_the_controllers_lateral_plane(tmp_path):
    path = tmp_path / "three_d.xml"
    path.write_text(THREE_D)
    args = ("fit", "--model", str(path), "--ankle", "ankle_pitch", "--waist", "waist_pitch",
            "--lateral-ankle", "ankle_roll", "--lateral-waist", "waist_roll")
    result = run_cli(*args)
    assert result.returncode == 0, result.stderr
    config = controller_config(controller_values(result.stdout, tmp_path))
    fitted = json.loads(run_cli(*args, "--json").stdout)["planes"]["lateral"]["robot"]
    assert config.plane_names == ("sagittal", "lateral")
    assert config.planes[1].joints.names == ("ankle_roll", "waist_roll")
    lateral = config.planes[1].robot
    assert (lateral.m1, lateral.m2, lateral.l1, lateral.l2) == pytest.approx(
        tuple(fitted[k] for k in ("m1", "m2", "l1", "l2")), abs=1e-12)
    assert lateral.m2 == pytest.approx(30.0)


def test_json_output(tmp_path):
    path = tmp_path / "three_d.xml"
    path.write_text(THREE_D)
    result = run_cli("fit", "--model", str(path), "--ankle", "ankle_pitch", "--waist",
                     "waist_pitch", "--lateral-ankle", "ankle_roll", "--lateral-waist",
                     "waist_roll", "--json")
    assert result.returncode == 0, result.stderr
    payload = json.loads(result.stdout)
    assert set(payload["planes"]) == {"sagittal", "lateral"}
    assert payload["planes"]["lateral"]["robot"]["m2"] == pytest.approx(30.0)


@pytest.mark.parametrize(("args", "message"), [
    (("--ankle", "ankel_pitch", "--waist", "waist_pitch"),
     "--ankle 'ankel_pitch': no such joint in the model (hinge joints: ankle_roll, "
     "ankle_pitch, waist_roll, waist_pitch)"),
    (("--ankle", "ankle_pitch", "--waist", "hip"), "--waist 'hip': no such joint"),
    (("--ankle", "waist_pitch", "--waist", "ankle_pitch"), "swapped?"),
    (("--ankle", "ankle_pitch", "--waist", "ankle_roll"), "moves the same body"),
    (("--ankle", "ankle_pitch", "--waist", "waist_roll"), "not one plane"),
    (("--ankle", "ankle_pitch", "--waist", "waist_pitch", "--lateral-ankle", "ankle_roll"),
     "go together"),
])
def test_bad_joints_exit_2_with_one_line(tmp_path, args, message):
    path = tmp_path / "three_d.xml"
    path.write_text(THREE_D)
    result = run_cli("fit", "--model", str(path), *args)
    assert result.returncode == 2
    assert result.stdout == ""
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr


def test_missing_or_unreadable_model_exits_2(tmp_path):
    missing = run_cli("fit", "--model", str(tmp_path / "none.urdf"), "--ankle", "a",
                      "--waist", "b")
    assert missing.returncode == 2 and "does not exist" in missing.stderr
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    broken = run_cli("fit", "--model", str(bad), "--ankle", "a", "--waist", "b")
    assert broken.returncode == 2 and len(broken.stderr.strip().splitlines()) == 1
    assert "MuJoCo cannot load" in broken.stderr
    with pytest.raises(FitError, match="not a hinge"):
        generated_free = tmp_path / "g.xml"
        generated_free.write_text(robot_mjcf(plant_config({})))
        fit_model(generated_free, "foot_free", "waist_pitch")


def test_a_joint_axis_against_the_plane_gets_sign_minus_one_and_a_lean_a_warning(tmp_path):
    # Ankle pitch axis -y (positive angles pitch backward) and the torso's CoM 0.2 m forward.
    # Before issue 16 this gave two warnings about the axes (and measured "forward" along the
    # flipped axis); now the sign carries it: theta1 = -q, and only the lean is warned about.
    text = (THREE_D.replace('name="ankle_pitch" type="hinge" axis="0 1 0"',
                            'name="ankle_pitch" type="hinge" axis="0 -1 0"')
            .replace('<inertial pos="0 0 0.3" mass="25.0"',
                     '<inertial pos="0.2 0 0.3" mass="25.0"'))
    path = tmp_path / "warned.xml"
    path.write_text(text)
    fit = fit_model(path, "ankle_pitch", "waist_pitch").sagittal
    assert [j.sign for j in fit.joints] == [-1.0, 1.0]
    assert fit.axis == (0.0, 1.0, 0.0)
    # 25 kg 0.2 m ahead of 50 kg in m1 + m2: 0.1 m ahead of the ankle.
    assert fit.com_offset == pytest.approx(0.1, abs=1e-12)
    assert len(fit.warnings) == 1 and "0.1 m ahead of" in fit.warnings[0]
    result = run_cli("fit", "--model", str(path), "--ankle", "ankle_pitch", "--waist",
                     "waist_pitch")
    assert result.returncode == 0
    # The lean, and that the foot has no geometry for a support polygon.
    assert result.stderr.count("warning:") == 2
    assert "joint_signs: [-1.0, 1.0]" in result.stdout


@pytest.mark.parametrize("case", ["three_d", "urdf"])
def test_the_foot_rooted_fits_are_the_old_ones_bit_for_bit(tmp_path, case):
    # Recorded from edcfcf4's --json (test/analysis/data/fit_foot_rooted.json): every key it
    # printed, compared by repr (the same float bits), now that the tree may be rooted anywhere
    # and URDF roots get a free joint.
    old = json.loads((Path(__file__).parent / "data" / "fit_foot_rooted.json").read_text())[case]
    path = tmp_path / ("three_d.xml" if case == "three_d" else "robot.urdf")
    path.write_text(THREE_D if case == "three_d" else urdf())
    lateral = ("ankle_roll", "waist_roll") if case == "three_d" else (None, None)
    fit = fit_model(path, "ankle_pitch", "waist_pitch", *lateral)
    new = {p.plane: p.as_dict() for p in fit.planes}

    def same(a, b, where):
        if isinstance(a, dict):
            for key in a:
                same(a[key], b[key], f"{where}.{key}")
        elif isinstance(a, list):
            assert len(a) == len(b), where
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                same(x, y, f"{where}[{i}]")
        else:
            assert repr(a) == repr(b), f"{where}: {a!r} then, {b!r} now"

    same(old, new, case)
    assert all(p.warnings == () for p in fit.planes)


def test_the_fitted_parameters_control_the_rods_robot_better_than_the_papers(tmp_path):
    # The MuJoCo robot with each mass spread along its link (docs/mujoco.md's hardest
    # mismatch). The controller designed for the fitted model settles; the one designed for the
    # paper's point masses is still outside the 2 % band after 5 s (9.2 s in docs/mujoco.md).
    from zmp_balance.analysis.rigid_body import closed_loop, controller_design, mujoco_factory
    from zmp_balance.control.model import RobotParameters

    config = plant_config({})
    path = tmp_path / "rods.xml"
    path.write_text(robot_mjcf(config, mass_distribution="rods"))
    fitted = fit_model(path, "ankle_pitch", "waist_pitch").sagittal.robot
    make = mujoco_factory(config, "rods")
    runs = {name: closed_loop(make(), controller_design(robot=robot), duration=5.0).metrics
            for name, robot in (("fit", fitted), ("paper", RobotParameters()))}
    assert runs["paper"].settling_time is None
    assert runs["fit"].settling_time is not None and runs["fit"].settling_time < 3.0
    # Its rise time is the one the design promises on the nominal robot (1.70 s).
    assert runs["fit"].rise_time == pytest.approx(1.70, rel=0.05)
