"""The paper's two-mass parameters of a real robot, from its URDF or MJCF (ROS-free).

:func:`fit_model` loads the description with MuJoCo (both formats; a URDF whose meshes cannot
be found is loaded again without its visual and collision geometry: masses and inertias come
from its ``<inertial>`` tags), poses it (``qpos0``, a keyframe and/or joint=angle pairs) and,
for each plane, splits the bodies with two groups of hinge joints, the **ankle group** (θ1:
one ankle, or both ankles in double support) and the **waist group** (θ2: one torso joint, or
the hip joints of the legs that carry the pelvis):

* the **stance feet** (the bodies below the ankle joints, away from the waist, or named) and
  whatever no grouped joint separates from them: left out, as the paper's model and a foot
  F/T sensor leave them out;
* the **lower body**, mass m1: between the ankle group and the waist group (the legs; with a
  torso joint as the waist also the pelvis; in single support what the waist group does not
  move, e.g. with a torso joint the other leg);
* the **upper body**, mass m2: beyond the waist group (torso, arms, head; with the hips as the
  waist also the pelvis, and in single support the other leg).

The tree may be rooted anywhere (a pelvis-rooted URDF, a foot-rooted MJCF): which side of each
grouped joint is the ground's follows from where the stance feet are, and with it the sign of
the joint: the model's angle is θ = s (q − q0) with q0 the joint's angle at the fit posture and

    s = (−1 if the joint's child body is on the ground side else +1) × sign(axis · plane axis)

(plane axis +y for pitch, +x for roll, REP 103, in the frame of the floor under the stance
foot). A pelvis-rooted ankle lives in the foot's body: with the foot on the floor the shank
turns by minus the joint's angle.

The model (``control/model.py``) has m1 at the waist joint, l1 above the ankle, and m2 at l2
above the waist, with the ankle on the floor. A real lower body's centre of mass lies below
the waist (h1 < h_w), so no choice of l1 puts m1 both at its centre of mass and at the waist.
The fit keeps the masses and makes the model's C1 of eq. (7) (how the ZMP moves with the joint
angles, the gravity part) the robot's exactly:

    l2 = c2: the upper body's CoM height above the waist axis (measured from the waist);
    l1 = (m1 h1 + m2 h_w) / (m1 + m2), measured from the ankle axis

(h1: the lower body's CoM height above the ankle axis, h_w: the waist axis's; a group's axis
point is the mean of its joints' anchors, which must lie on one line along the plane axis).
When h1 = h_w (the paper's robot, and the generated MJCF) l1 is both. What the point masses
miss is reported two ways (:class:`PlaneFit`):

* ``inertia_ratio_lower`` = J_A / (m1 l1²), ``inertia_ratio_upper`` = J_W / (m2 l2²): each
  body's real moment of inertia about its joint axis (its bodies' own inertias plus m ρ²)
  over the model's point mass's; 1 for point masses at the model's places;
* the relative error of each coefficient of eq. (7) (c1, c2, d1, d2) against the rigid bodies'
  linearised ZMP (:func:`rigid_body_coefficients`, the ankle on the floor as in the model):
  c1 and c2 are exact by construction, d1 and d2 carry the inertias and h1 ≠ h_w.

The **floor** is the stance foot's sole plane at the posture: the world as the model has it at
``qpos0`` (gravity down, x forward, y left), turned with the foot. Heights are along its "up";
the **ZMP frame** has its origin on the floor below the ankle point (the midpoint of the two
ankle axes in double support), x forward, y left. The **support polygon** is the convex hull
of the sole geoms' footprint in that frame (:class:`Support`).
"""

from __future__ import annotations

import fnmatch
import json
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from zmp_balance.config.schema import LATERAL_PREFIX as PARAMS_LATERAL_PREFIX
from zmp_balance.control.model import RobotParameters
from zmp_balance.errors import ParameterError

__all__ = [
    "DOUBLE",
    "LATERAL_PREFIX",
    "SINGLE",
    "SOLE_TOLERANCE",
    "FitError",
    "JointFit",
    "PlaneFit",
    "RobotFit",
    "Support",
    "convex_hull",
    "fit_model",
    "parameter_yaml",
    "parse_names",
    "parse_posture",
    "rigid_body_coefficients",
]

LATERAL_PREFIX = PARAMS_LATERAL_PREFIX
"""Parameter prefix of the lateral plane (``lateral.robot.m1``...; config.schema's)."""

MAX_AXIS_TILT = math.radians(10.0)
"""A joint's axis may lean this far from horizontal and from its plane's axis."""

AXIS_LINE_TOLERANCE = 0.01
"""[m] The anchors of a group's joints may lie this far off one line along the plane's axis
(the two ankle pitch axes of a double support are one line; two ankle roll axes are not)."""

GROUP_AXIS_SPREAD = math.radians(1.0)
"""A group's joint axes more than this apart from each other get a warning."""

SOLE_TOLERANCE = 0.002
"""[m] Sole geoms, and their footprint, are what lies within this of the foot's lowest point;
also the most two feet's soles may differ in height before a warning."""

FOOT_TILT_TOLERANCE = math.radians(0.5)
"""Two stance feet turned more than this from each other (at the posture against qpos0) get a
warning: they are not both flat on the floor."""

COM_OFFSET_WARNING = 0.05
"""A centre of mass more than this fraction of l1 ahead of or behind the ankle gets a
warning."""

SINGLE = "single"
DOUBLE = "double"
STANCES = (SINGLE, DOUBLE)

_PLANE_AXES = {"sagittal": ("+y", "pitch"), "lateral": ("+x", "roll")}
_OPTIONS = {"sagittal": ("--ankle", "--waist"), "lateral": ("--lateral-ankle", "--lateral-waist")}
_FOOT, _LOWER, _UPPER = 0, 1, 2
_SOLE_TYPES = ("sphere", "capsule", "ellipsoid", "cylinder", "box", "mesh")
_RIM_SAMPLES = 32


class FitError(ValueError):
    """The model or an option does not fit the two-mass model; one line."""


@dataclass(frozen=True)
class Bodies:
    """A set of rigid bodies at the fit pose: names, masses [kg], CoMs (N×3, world) [m] and
    inertias about their CoMs (N×3×3, world axes) [kg m²]."""

    names: tuple[str, ...]
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray

    @property
    def total(self) -> float:
        return float(self.mass.sum())

    def centre(self) -> np.ndarray:
        return (self.mass[:, None] * self.com).sum(axis=0) / self.total


@dataclass(frozen=True)
class JointFit:
    """One joint of a group: the model's angle is θ = sign (q − offset) [rad].

    ``ground_side_child``: the joint's child body is on the ground side (a pelvis-rooted ankle,
    a hip in the thigh), which makes the sign negative; ``axis_sign``: the sign of its axis
    against the plane's (+y pitch, +x roll). ``sign`` is their product."""

    name: str
    sign: float
    offset: float
    axis_sign: float
    ground_side_child: bool
    anchor: tuple[float, float, float]


@dataclass(frozen=True)
class PlaneFit:
    """One plane's fit (see the module doc): the parameters, the joints' signs and offsets, and
    how far the point masses are from the rigid bodies."""

    plane: str
    ankle: str
    waist: str
    axis: tuple[float, float, float]
    m1: float
    m2: float
    l1: float
    l2: float
    g: float
    h1: float
    h_waist: float
    c2: float
    com_offset: float
    lower_bodies: tuple[str, ...]
    upper_bodies: tuple[str, ...]
    inertia_ratio_lower: float
    inertia_ratio_upper: float
    model_coefficients: tuple[float, float, float, float]
    rigid_coefficients: tuple[float, float, float, float]
    warnings: tuple[str, ...] = ()
    ankle_joints: tuple[JointFit, ...] = ()
    waist_joints: tuple[JointFit, ...] = ()
    lower_com_offset: float = 0.0
    upper_com_offset: float = 0.0
    axis_line_offsets: tuple[float, float] = (0.0, 0.0)

    @property
    def joints(self) -> tuple[JointFit, ...]:
        """The θ1 group, then the θ2 group (``joint_names`` order)."""
        return self.ankle_joints + self.waist_joints

    @property
    def joint_groups(self) -> tuple[int, int]:
        return len(self.ankle_joints), len(self.waist_joints)

    @property
    def coefficient_errors(self) -> tuple[float, float, float, float]:
        """model / rigid − 1 of c1, c2, d1, d2: −0.01 is a model coefficient 1 % smaller in
        magnitude than the robot's (the two have the same sign)."""
        return tuple(m / r - 1.0 if r != 0.0 else math.inf if m else 0.0
                     for m, r in zip(self.model_coefficients, self.rigid_coefficients,
                                     strict=True))  # type: ignore[return-value]

    @property
    def robot(self) -> RobotParameters:
        return RobotParameters(self.m1, self.m2, self.l1, self.l2, self.g)

    def as_dict(self) -> dict:
        keys = ("c1", "c2", "d1", "d2")
        return {
            "plane": self.plane, "ankle": self.ankle, "waist": self.waist,
            "axis": list(self.axis),
            "robot": {"m1": self.m1, "m2": self.m2, "l1": self.l1, "l2": self.l2, "g": self.g},
            "lower_com_height": self.h1, "waist_height": self.h_waist,
            "upper_com_above_waist": self.c2, "com_offset": self.com_offset,
            "lower_bodies": list(self.lower_bodies), "upper_bodies": list(self.upper_bodies),
            "inertia_ratio_lower": self.inertia_ratio_lower,
            "inertia_ratio_upper": self.inertia_ratio_upper,
            "model_coefficients": dict(zip(keys, self.model_coefficients, strict=True)),
            "rigid_coefficients": dict(zip(keys, self.rigid_coefficients, strict=True)),
            "coefficient_errors": dict(zip(keys, self.coefficient_errors, strict=True)),
            "warnings": list(self.warnings),
            "joint_names": [j.name for j in self.joints],
            "joint_groups": list(self.joint_groups),
            "joint_signs": [j.sign for j in self.joints],
            "joint_offsets": [j.offset for j in self.joints],
            "joints": [{"name": j.name, "sign": j.sign, "offset": j.offset,
                        "axis_sign": j.axis_sign, "ground_side_child": j.ground_side_child,
                        "anchor": list(j.anchor)} for j in self.joints],
            "lower_com_offset": self.lower_com_offset,
            "upper_com_offset": self.upper_com_offset,
            "axis_line_offsets": {"ankle": self.axis_line_offsets[0],
                                  "waist": self.axis_line_offsets[1]},
        }


@dataclass(frozen=True)
class Support:
    """The stance feet's support polygon, in the ZMP frame (origin on the floor below the ankle
    point, x forward, y left) [m].

    ``polygon``: the convex hull of the sole geoms' footprint, counterclockwise (a point or a
    segment if the soles touch the floor in fewer than three non-collinear points);
    ``sole_geoms``: per foot (body name) the geoms taken as its sole; ``ankle_height``: the
    ankle point above the floor (the model puts it on the floor)."""

    polygon: tuple[tuple[float, float], ...]
    sole_geoms: dict[str, tuple[str, ...]]
    ankle_height: float

    @property
    def x_range(self) -> tuple[float, float]:
        """[heel, toe]: ``support_interval``."""
        xs = [p[0] for p in self.polygon]
        return min(xs), max(xs)

    @property
    def y_range(self) -> tuple[float, float]:
        """[min y, max y]: ``lateral.support_interval``."""
        ys = [p[1] for p in self.polygon]
        return min(ys), max(ys)

    def as_dict(self) -> dict:
        return {"polygon": [list(p) for p in self.polygon], "support_interval":
                list(self.x_range), "lateral_support_interval": list(self.y_range),
                "sole_geoms": {k: list(v) for k, v in self.sole_geoms.items()},
                "ankle_height": self.ankle_height}


@dataclass(frozen=True)
class RobotFit:
    """The fit of both planes: ``stance`` single or double on ``feet`` (body names);
    ``posture``: the joints not in any group that the posture set (name, position [rad or m],
    in model order: the robot holds them there); ``posture_source``: how the posture was given;
    ``static_cop``: the (x, y) [m] in the ZMP frame of the lower and upper bodies' centre of
    mass at the posture (the CoP at rest, the feet left out); ``support``: None when the feet
    have no sole geometry; ``warnings``: the fit's own (the planes have theirs)."""

    model: str
    sagittal: PlaneFit
    lateral: PlaneFit | None = None
    note: str = ""
    stance: str = SINGLE
    feet: tuple[str, ...] = ()
    posture: tuple[tuple[str, float], ...] = ()
    posture_source: str = "qpos0"
    static_cop: tuple[float, float] = (0.0, 0.0)
    support: Support | None = None
    warnings: tuple[str, ...] = ()

    @property
    def planes(self) -> list[PlaneFit]:
        return [self.sagittal] + ([self.lateral] if self.lateral is not None else [])

    @property
    def all_warnings(self) -> list[str]:
        return list(self.warnings) + [w for p in self.planes for w in p.warnings]

    def as_dict(self) -> dict:
        return {"model": self.model, "note": self.note, "stance": self.stance,
                "feet": list(self.feet), "posture_source": self.posture_source,
                "posture": {"joint_names": [n for n, _ in self.posture],
                            "positions": [v for _, v in self.posture]},
                "static_cop": list(self.static_cop),
                "support": self.support.as_dict() if self.support is not None else None,
                "warnings": list(self.warnings),
                "planes": {p.plane: p.as_dict() for p in self.planes}}


# --------------------------------------------------------------------------------------------
# Options


def parse_names(text: str | Sequence[str], option: str) -> tuple[str, ...]:
    """Joint or body names from ``"a,b"`` (or a sequence of names): stripped, non-empty,
    distinct; FitError naming ``option`` otherwise."""
    items = text.split(",") if isinstance(text, str) else list(text)
    names = tuple(str(n).strip() for n in items)
    if not names or any(not n for n in names):
        raise FitError(f"{option} '{text if isinstance(text, str) else ','.join(items)}': "
                       f"must be one name or comma-separated names, none empty")
    for i, name in enumerate(names):
        if name in names[:i]:
            raise FitError(f"{option} '{','.join(names)}': '{name}' is given twice")
    return names


def parse_posture(text: str | Sequence[str]) -> dict[str, float]:
    """``--posture`` values: ``"knee=0.3,hip=-0.1"`` (or several such strings) → {joint: angle}
    [rad for hinges, m for slides]; FitError for a pair that is not name=finite number or a
    joint given twice."""
    parts = [text] if isinstance(text, str) else list(text)
    posture: dict[str, float] = {}
    for part in parts:
        for pair in part.split(","):
            name, sep, value = pair.partition("=")
            name, value = name.strip(), value.strip()
            if not sep or not name:
                raise FitError(f"--posture '{pair.strip()}': must be joint=angle (comma-"
                               f"separated pairs, angles in rad)")
            try:
                angle = float(value)
            except ValueError:
                raise FitError(f"--posture '{pair.strip()}': '{value}' is not a number") from None
            if not math.isfinite(angle):
                raise FitError(f"--posture '{pair.strip()}': the angle must be finite")
            if name in posture:
                raise FitError(f"--posture: joint '{name}' is given twice")
            posture[name] = angle
    return posture


# --------------------------------------------------------------------------------------------
# Loading


def _load(path: Path):
    """The compiled model and a note. A URDF's root links get a free joint: MuJoCo would weld
    them to the world and fuse them into it, and with them their mass (a pelvis-rooted robot
    would lose its pelvis)."""
    import mujoco

    if not path.is_file():
        raise FileNotFoundError(f"model file '{path}' does not exist")
    is_urdf = path.suffix.lower() == ".urdf"
    if path.suffix.lower() not in (".urdf", ".xml", ".mjcf"):
        raise FitError(f"--model '{path}': must be an MJCF (.xml) or URDF (.urdf) file")
    if not is_urdf:
        try:
            return mujoco.MjModel.from_xml_path(str(path)), ""
        except ValueError as error:
            raise FitError(f"MuJoCo cannot load '{path}': {error}") from None
    try:
        return _free_urdf(mujoco.MjSpec.from_file(str(path))), ""
    except ValueError as error:
        first = error
    # A URDF's meshes (package://...) are often not where MuJoCo looks: masses and inertias
    # are in its <inertial> tags, so load it again without geometry.
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:
        raise FitError(f"'{path}' is not valid XML: {error}") from None
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    try:
        model = _free_urdf(mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode")))
    except ValueError as error:
        raise FitError(f"MuJoCo cannot load '{path}': {first}; without its geometry: "
                       f"{error}") from None
    return model, (f"loaded without visual and collision geometry (MuJoCo: "
                   f"{' '.join(str(first).split())[:200]})")


def _free_urdf(spec):
    """Compile a URDF's spec with a free joint on each root link that has no joint."""
    for body in spec.worldbody.bodies:
        if not body.joints:
            body.add_freejoint()
    return spec.compile()


def _names(model, kind) -> list[str]:
    import mujoco

    count = {mujoco.mjtObj.mjOBJ_JOINT: model.njnt, mujoco.mjtObj.mjOBJ_BODY: model.nbody,
             mujoco.mjtObj.mjOBJ_GEOM: model.ngeom, mujoco.mjtObj.mjOBJ_KEY: model.nkey}[kind]
    return [mujoco.mj_id2name(model, kind, i) or "" for i in range(count)]


def _body_name(model, body: int) -> str:
    import mujoco

    if body == 0:
        return "world"
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body {body}"


def _shown(names: Sequence[str], limit: int = 12) -> str:
    return ", ".join(names[:limit]) + (", ..." if len(names) > limit else "") or "none"


def _hinge(model, name: str, option: str) -> int:
    import mujoco

    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    hinges = [n for i, n in enumerate(_names(model, mujoco.mjtObj.mjOBJ_JOINT))
              if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    if joint < 0:
        raise FitError(f"{option} '{name}': no such joint in the model (hinge joints: "
                       f"{_shown(hinges)})")
    if model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_HINGE:
        raise FitError(f"{option} '{name}': not a hinge (revolute) joint")
    return joint


def _body(model, name: str, option: str) -> int:
    import mujoco

    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if body <= 0:
        raise FitError(f"{option} '{name}': no such body in the model (bodies: "
                       f"{_shown(_names(model, mujoco.mjtObj.mjOBJ_BODY)[1:])})")
    return body


def _pose(model, posture: Mapping[str, float] | None, keyframe: str | None
          ) -> tuple[np.ndarray | None, dict[int, float], list[str], str]:
    """qpos of the fit posture (None: qpos0), the 1-DoF joints it sets {joint id: position},
    warnings, and a description."""
    import mujoco

    qpos = None
    set_joints: dict[int, float] = {}
    warnings: list[str] = []
    source = []
    one_dof = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
    if keyframe is not None:
        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, keyframe)
        if key < 0:
            keys = [n for n in _names(model, mujoco.mjtObj.mjOBJ_KEY) if n]
            raise FitError(f"--keyframe '{keyframe}': no such keyframe in the model "
                           f"(keyframes: {_shown(keys)})")
        qpos = np.array(model.key_qpos[key], dtype=float)
        for j in range(model.njnt):
            if int(model.jnt_type[j]) in one_dof:
                set_joints[j] = float(qpos[model.jnt_qposadr[j]])
            elif int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_BALL):
                name = _names(model, mujoco.mjtObj.mjOBJ_JOINT)[j]
                warnings.append(f"the keyframe sets the ball joint '{name}', which posture.* "
                                f"cannot hold (not one angle)")
        source.append(f"keyframe '{keyframe}'")
    if posture:
        if qpos is None:
            qpos = np.array(model.qpos0, dtype=float)
        for name, value in posture.items():
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if joint < 0:
                hinges = [n for i, n in enumerate(_names(model, mujoco.mjtObj.mjOBJ_JOINT))
                          if int(model.jnt_type[i]) in one_dof]
                raise FitError(f"--posture '{name}={value:g}': no such joint in the model "
                               f"(hinge and slide joints: {_shown(hinges)})")
            if int(model.jnt_type[joint]) not in one_dof:
                raise FitError(f"--posture '{name}={value:g}': not a hinge or slide joint")
            if model.jnt_limited[joint]:
                low, high = (float(v) for v in model.jnt_range[joint])
                if not low <= value <= high:
                    warnings.append(f"--posture '{name}={value:g}' is outside the joint's range "
                                    f"[{low:.4g}, {high:.4g}]")
            qpos[model.jnt_qposadr[joint]] = value
            set_joints[joint] = float(value)
        source.append("--posture " + ",".join(f"{n}={v:g}" for n, v in posture.items()))
    return qpos, set_joints, warnings, " and ".join(source) or "qpos0"


# --------------------------------------------------------------------------------------------
# The body tree


def _components(parent: np.ndarray, nodes: set[int], cut: set[int]) -> dict[int, int]:
    """{node: its component's smallest node} over the body tree restricted to ``nodes``, with
    the edges of the bodies in ``cut`` to their parents removed (edges to the world, body 0,
    are never there: the world is a node of its own)."""
    neighbours: dict[int, list[int]] = {b: [] for b in nodes}
    for b in nodes:
        p = int(parent[b])
        if b not in cut and b != 0 and p != 0 and p in nodes:
            neighbours[b].append(p)
            neighbours[p].append(b)
    index: dict[int, int] = {}
    for start in sorted(nodes):
        if start in index:
            continue
        stack = [start]
        while stack:
            b = stack.pop()
            if b in index:
                continue
            index[b] = start
            stack.extend(neighbours[b])
    return index


def _side_of(parent: np.ndarray, nbody: int, body: int) -> tuple[set[int], set[int]]:
    """The two sides of the tree cut at ``body``'s edge to its parent: (the side holding
    ``body``, the side holding its parent)."""
    index = _components(parent, set(range(nbody)), {body})
    child = {b for b, c in index.items() if c == index[body]}
    par = {b for b, c in index.items() if c == index[int(parent[body])]}
    return child, par


@dataclass(frozen=True)
class _Foot:
    body: int
    side: frozenset[int]  # the bodies below the ankle that found it (cut at that ankle)


def _feet_below(model, plane: str, ankles: Sequence[int], waists: Sequence[int],
                names: Sequence[str]) -> list[_Foot]:
    """For each ankle joint, the body right across it on the side without the waist group
    (the body below the ankle) and that side."""
    parent = model.body_parentid
    ends = {int(b) for w in waists for b in (model.jnt_bodyid[w],
                                             parent[model.jnt_bodyid[w]])} - {0}
    option_a, option_w = _OPTIONS[plane]
    feet = []
    for joint, name in zip(ankles, names, strict=True):
        body = int(model.jnt_bodyid[joint])
        child, par = _side_of(parent, model.nbody, body)
        in_child, in_par = bool(ends & child), bool(ends & par)
        if in_child and in_par:
            raise FitError(f"{option_a} '{name}': joints of {option_w} lie on both sides of it "
                           f"(it is not between a foot and the waist)")
        if not (in_child or in_par):
            raise FitError(f"{option_w} is not connected to the robot through {option_a} "
                           f"'{name}'")
        if in_par:
            feet.append(_Foot(body, frozenset(child)))
        else:
            feet.append(_Foot(int(parent[body]), frozenset(par)))
    return feet


def _stance_feet(model, data, sagittal: tuple[list[int], list[int], tuple[str, ...]],
                 lateral: tuple[list[int], list[int], tuple[str, ...]] | None,
                 stance: str | None, foot: str | None, feet: Sequence[str] | None,
                 up: np.ndarray) -> tuple[str, list[int]]:
    """The stance and the stance feet's bodies (see fit_model)."""
    ankles, waists, names = sagittal
    found = _feet_below(model, "sagittal", ankles, waists, names)
    for i, a in enumerate(found):
        for j, b in enumerate(found[:i]):
            if a.body in b.side or b.body in a.side:
                raise FitError(f"--ankle '{names[j]}' and '{names[i]}' are on the same foot "
                               f"(one is below the other)")
    if lateral is not None:  # a foot below both planes' ankles: the lowest of them
        deeper = _feet_below(model, "lateral", *lateral)
        for i, a in enumerate(found):
            for b in deeper:
                if b.body in a.side and b.side < a.side:
                    found[i] = _Foot(b.body, a.side)
    if stance is not None and stance not in STANCES:
        raise FitError(f"--stance '{stance}': must be one of {', '.join(STANCES)}")
    if foot is not None and feet is not None:
        raise FitError("--foot and --feet: give one of them")
    if feet is not None:
        bodies = []
        for name in feet:
            body = _body(model, name, "--feet")
            if not any(body in f.side for f in found):
                raise FitError(f"--feet '{name}': not below any --ankle joint (on the side "
                               f"away from --waist)")
            bodies.append(body)
        stance = stance or (DOUBLE if len(bodies) == 2 else SINGLE)
        want = 2 if stance == DOUBLE else 1
        if len(bodies) != want:
            raise FitError(f"--feet '{','.join(feet)}': --stance {stance} stands on {want} "
                           f"foot{'s' if want == 2 else ''}, not {len(bodies)}")
        return stance, bodies
    stance = stance or (DOUBLE if len(found) == 2 else SINGLE)
    if stance == DOUBLE:
        if foot is not None:
            raise FitError(f"--foot '{foot}': goes with --stance single (double support stands "
                           f"on both feet)")
        if len(found) != 2:
            raise FitError(f"--stance double: needs the ankle joint of each foot in --ankle "
                           f"(two, comma-separated), got {len(found)}")
        return stance, [f.body for f in found]
    if foot is None:
        if len(found) != 1:
            raise FitError(f"--stance single: --ankle has {len(found)} joints on "
                           f"{len(found)} feet; choose the stance foot with --foot "
                           f"left|right|BODY")
        return stance, [found[0].body]
    if foot in ("left", "right"):
        com = np.array(data.subtree_com[int(model.body_rootid[found[0].body])], dtype=float)
        left = np.cross(up, _horizontal(np.array([1.0, 0.0, 0.0]), up))
        ys = [float((data.xpos[f.body] - com) @ left) for f in found]
        pick = max(range(len(found)), key=lambda i: ys[i] if foot == "left" else -ys[i])
        others = [y for i, y in enumerate(ys) if i != pick]
        y = ys[pick]
        if abs(y) < 1e-3 or any(abs(y - o) < 1e-3 for o in others) \
                or (y < 0.0 if foot == "left" else y > 0.0):
            raise FitError(f"--foot {foot}: the --ankle joints' feet "
                           f"({', '.join(_body_name(model, f.body) for f in found)}) are at "
                           f"y = {', '.join(f'{v:+.3g}' for v in ys)} m of the robot's centre "
                           f"of mass, none clearly on the {foot} (+y is left)")
        return stance, [found[pick].body]
    body = _body(model, foot, "--foot")
    if not any(body in f.side for f in found):
        raise FitError(f"--foot '{foot}': not below any --ankle joint (on the side away from "
                       f"--waist)")
    return stance, [body]


def _horizontal(vector: np.ndarray, up: np.ndarray) -> np.ndarray:
    v = vector - (vector @ up) * up
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class _Floor:
    """The floor under the stance foot at the posture: up, forward (x) and left (y)."""

    up: np.ndarray
    ex: np.ndarray
    ey: np.ndarray


def _floor(model, data0, data, feet: Sequence[int], up0: np.ndarray
           ) -> tuple[_Floor, list[str]]:
    """The world of qpos0 turned with the first stance foot from qpos0 to the posture; warnings
    when the other foot is not on the same floor."""
    def turn(body: int) -> np.ndarray | None:
        """The foot's rotation from qpos0 to the posture; None: none at all."""
        r, r0 = data.xmat[body].reshape(3, 3), data0.xmat[body].reshape(3, 3)
        return None if body == 0 or np.array_equal(r, r0) else r @ r0.T

    rotation = turn(feet[0])
    x_axis = np.array([1.0, 0.0, 0.0])
    if abs(float(x_axis @ up0)) > math.cos(MAX_AXIS_TILT):
        raise FitError(f"the model's gravity {np.round(-up0, 4).tolist()} is along x: the fit "
                       f"takes x as forward (REP 103), which must be horizontal")
    if rotation is None:  # the foot as at qpos0: the world's axes as they are (exactly)
        up, ex = up0, _horizontal(x_axis, up0)
    else:
        up = rotation @ up0
        ex = _horizontal(rotation @ x_axis, up)
    floor = _Floor(up + 0.0, ex + 0.0, np.cross(up, ex) + 0.0)  # + 0.0: no negative zeros
    warnings = []
    eye = np.eye(3)
    for body in feet[1:]:
        other = turn(body)
        relative = (eye if other is None else other).T @ (eye if rotation is None else rotation)
        cosine = (float(np.trace(relative)) - 1.0) / 2.0
        angle = math.acos(max(-1.0, min(1.0, cosine)))
        if angle > FOOT_TILT_TOLERANCE:
            warnings.append(f"at the posture '{_body_name(model, body)}' is turned "
                            f"{math.degrees(angle):.2f} deg against '{_body_name(model, feet[0])}'"
                            f" (from qpos0): the feet are not both flat on the floor")
        rise = float((data.xpos[body] - data.xpos[feet[0]]) @ up) \
            - float((data0.xpos[body] - data0.xpos[feet[0]]) @ up0)
        if abs(rise) > SOLE_TOLERANCE:
            warnings.append(f"at the posture '{_body_name(model, body)}' is {1000 * rise:+.1f} mm "
                            f"higher against '{_body_name(model, feet[0])}' than at qpos0: the "
                            f"feet are not both on the floor")
    return floor, warnings


# --------------------------------------------------------------------------------------------
# One plane


def _bodies(model, data, ids: set[int]) -> Bodies:
    order = sorted(ids)
    mass = np.array([model.body_mass[b] for b in order])
    com = np.array([data.xipos[b] for b in order])
    inertia = []
    for b in order:
        rotation = data.ximat[b].reshape(3, 3)
        inertia.append(rotation @ np.diag(model.body_inertia[b]) @ rotation.T)
    return Bodies(tuple(_body_name(model, b) for b in order), mass, com,
                  np.array(inertia).reshape(-1, 3, 3))


def rigid_body_coefficients(lower: Bodies, upper: Bodies, axis: np.ndarray, ankle: np.ndarray,
                            waist: np.ndarray, up: np.ndarray, g: float
                            ) -> tuple[float, float, float, float]:
    """c1, c2, d1, d2 of the rigid bodies' linearised ZMP, p = c1 θ1 + c2 θ2 + d1 θ̈1 + d2 θ̈2
    (at rest, θ̇ = 0), in the plane normal to ``axis``, the ankle on the floor (the model's
    assumption). With x along axis × up and z along up from the ankle axis, a rotation θ̈ of
    joint j (axis at (x_j, z_j)) accelerates body b by ẍ = (z_b − z_j) θ̈, z̈ = −(x_b − x_j) θ̈,
    and the ZMP p = [Σ m x (g + z̈) − Σ m z ẍ − Σ I_e θ̈] / Σ m (g + z̈) linearises to

        c_j = Σ_j m (z − z_j) / M,
        d_j = −Σ_j [m (x − p0)(x − x_j) + m z (z − z_j) + I_e] / (M g)

    over the bodies joint j moves (the ankle: all, the waist: the upper body), p0 = Σ m x / M,
    I_e the body's inertia about its CoM around ``axis``.
    """
    forward = np.cross(axis, up)
    bodies = [(lower, False), (upper, True)]
    total = lower.total + upper.total
    x_w, z_w = float((waist - ankle) @ forward), float((waist - ankle) @ up)
    moments = [(b.com - ankle) @ forward for b, _ in bodies]
    p0 = sum(float((b.mass * x).sum()) for (b, _), x in zip(bodies, moments, strict=True)) / total
    c = [0.0, 0.0]
    d = [0.0, 0.0]
    for (b, is_upper), x in zip(bodies, moments, strict=True):
        z = (b.com - ankle) @ up
        i_e = np.einsum("i,nij,j->n", axis, b.inertia, axis)
        c[0] += float((b.mass * z).sum())
        d[0] += float((b.mass * ((x - p0) * x + z * z) + i_e).sum())
        if is_upper:
            c[1] += float((b.mass * (z - z_w)).sum())
            d[1] += float((b.mass * ((x - p0) * (x - x_w) + z * (z - z_w)) + i_e).sum())
    return c[0] / total, c[1] / total, -d[0] / (total * g), -d[1] / (total * g)


def _about_axis(bodies: Bodies, axis: np.ndarray, point: np.ndarray) -> float:
    """Moment of inertia [kg m²] of ``bodies`` about the line through ``point`` along ``axis``."""
    r = bodies.com - point
    rho2 = (r * r).sum(axis=1) - (r @ axis) ** 2
    return float(np.einsum("i,nij,j->n", axis, bodies.inertia, axis).sum()
                 + (bodies.mass * rho2).sum())


def _split(model, plane: str, ankles: dict[int, str], waists: dict[int, str], feet: list[int],
           stance_text: str) -> dict[int, int]:
    """{body: _FOOT, _LOWER or _UPPER} of the bodies the feet reach: the tree with the grouped
    joints' edges cut falls into parts; the stance feet's are the foot side, the parts across an
    ankle joint from them the lower body, the parts across a waist joint from those the upper
    body. FitError (naming the option) for a joint that is not between two such parts."""
    option_a, option_w = _OPTIONS[plane]
    parent = model.body_parentid
    part = _components(parent, set(range(model.nbody)), set(ankles) | set(waists))
    label: dict[int, int] = {}
    for i, f in enumerate(feet):
        for g in feet[:i]:
            if part[f] == part[g]:
                raise FitError(f"{option_a}: the stance feet '{_body_name(model, g)}' and "
                               f"'{_body_name(model, f)}' are not separated by its joints")
        label[part[f]] = _FOOT
    for body, name in ankles.items():
        ends = part[body], part[int(parent[body])]
        on_feet = [label.get(e) == _FOOT for e in ends]
        if all(on_feet):
            raise FitError(f"{option_a} '{name}': a stance foot on both sides of it (in double "
                           f"support each foot's ankle joint must be in {option_a})")
        if not any(on_feet):
            raise FitError(f"{option_a} '{name}': no stance foot below it ({stance_text}; in "
                           f"single support {option_a} is the stance foot's ankle only)")
        other = ends[1] if on_feet[0] else ends[0]
        label[other] = _LOWER
    for body, name in waists.items():
        ends = part[body], part[int(parent[body])]
        labels = [label.get(e) for e in ends]
        if labels[0] == _LOWER and labels[1] in (None, _UPPER):
            label[ends[1]] = _UPPER
        elif labels[1] == _LOWER and labels[0] in (None, _UPPER):
            label[ends[0]] = _UPPER
        else:
            raise FitError(f"{option_w} '{name}': not between the lower body (beyond "
                           f"{option_a}) and the rest ({stance_text}; the other leg, if not on "
                           f"the floor, moves with the pelvis)")
    return {b: label[p] for b, p in part.items() if p in label and b != 0}


def _group_line(anchors: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, float]:
    """A group's axis point (its anchors' mean; the anchor itself for one joint) and the
    largest distance [m] of an anchor from the line through it along ``axis``."""
    if len(anchors) == 1:
        return np.array(anchors[0], dtype=float), 0.0
    point = anchors.mean(axis=0)
    r = anchors - point
    off = r - np.outer(r @ axis, axis)
    return point, float(np.sqrt((off * off).sum(axis=1)).max())


def _group_joints(model, plane: str, ankle_names: Sequence[str], waist_names: Sequence[str]
                  ) -> tuple[list[int], list[int]]:
    """The joint ids of a plane's two groups: hinges, each moving a body of its own."""
    options = _OPTIONS[plane]
    ankles = [_hinge(model, n, options[0]) for n in ankle_names]
    waists = [_hinge(model, n, options[1]) for n in waist_names]
    for name, joint in zip(waist_names, waists, strict=True):
        if joint in ankles:
            raise FitError(f"{options[1]} '{name}': the same joint as {options[0]}")
    edges: dict[int, tuple[str, str]] = {}
    for option, names, joints in ((options[0], ankle_names, ankles),
                                  (options[1], waist_names, waists)):
        for name, joint in zip(names, joints, strict=True):
            body = int(model.jnt_bodyid[joint])
            if body in edges:
                first_option, first = edges[body]
                raise FitError(f"{option} '{name}' moves the same body as {first_option} "
                               f"'{first}': no lower body between them")
            edges[body] = (option, name)
    return ankles, waists


def _plane(model, data, plane: str, ankle_names: Sequence[str], waist_names: Sequence[str],
           feet: list[int], stance_text: str, floor: _Floor, g: float) -> PlaneFit:
    options = _OPTIONS[plane]
    ankles, waists = _group_joints(model, plane, ankle_names, waist_names)
    ankle_edges = {int(model.jnt_bodyid[j]): n for j, n in zip(ankles, ankle_names, strict=True)}
    waist_edges = {int(model.jnt_bodyid[j]): n for j, n in zip(waists, waist_names, strict=True)}
    labels = _split(model, plane, ankle_edges, waist_edges, feet, stance_text)
    lower_ids = {b for b, v in labels.items() if v == _LOWER}
    upper_ids = {b for b, v in labels.items() if v == _UPPER}
    if not upper_ids:
        raise FitError(f"{options[1]} '{','.join(waist_names)}': no body above it")
    lower, upper = _bodies(model, data, lower_ids), _bodies(model, data, upper_ids)
    for bodies, what in ((lower, "between the ankle and the waist"),
                         (upper, "above the waist")):
        if not bodies.total > 0.0:
            raise FitError(f"the bodies {what} ({', '.join(bodies.names)}) have no mass")

    up = floor.up
    axis = floor.ey if plane == "sagittal" else floor.ex
    axis_text, kind = _PLANE_AXES[plane]
    warnings = []
    joint_fits: list[list[JointFit]] = [[], []]
    for group, (option, names, joints) in enumerate(((options[0], ankle_names, ankles),
                                                     (options[1], waist_names, waists))):
        for name, joint in zip(names, joints, strict=True):
            vector = np.array(data.xaxis[joint], dtype=float)
            tilt = math.asin(min(1.0, abs(float(vector @ up))))
            if tilt > MAX_AXIS_TILT:
                raise FitError(f"{option} '{name}': its axis {np.round(vector, 4).tolist()} "
                               f"leans {math.degrees(tilt):.1f} deg from horizontal (at most "
                               f"{math.degrees(MAX_AXIS_TILT):g} for a {plane} joint)")
            cosine = float(vector @ axis)
            if abs(cosine) < math.cos(MAX_AXIS_TILT):
                raise FitError(f"{option} '{name}': its axis {np.round(vector, 4).tolist()} is "
                               f"{math.degrees(math.acos(min(1.0, abs(cosine)))):.1f} deg from "
                               f"the {plane} plane's {axis_text} ({kind}): not one plane (at "
                               f"most {math.degrees(MAX_AXIS_TILT):g} deg)")
            body = int(model.jnt_bodyid[joint])
            child_ground = labels.get(body) == group  # _FOOT (0) below an ankle, _LOWER a waist
            axis_sign = 1.0 if cosine > 0.0 else -1.0
            joint_fits[group].append(JointFit(
                name=name, sign=(-1.0 if child_ground else 1.0) * axis_sign,
                offset=float(data.qpos[model.jnt_qposadr[joint]]), axis_sign=axis_sign,
                ground_side_child=child_ground,
                anchor=tuple(float(v) for v in data.xanchor[joint])))  # type: ignore[arg-type]
    points, line_offsets = [], []
    for option, names, joints in ((options[0], ankle_names, ankles),
                                  (options[1], waist_names, waists)):
        anchors = np.array([data.xanchor[j] for j in joints], dtype=float)
        point, offset = _group_line(anchors, axis)
        if offset > AXIS_LINE_TOLERANCE:
            raise FitError(
                f"{option} '{','.join(names)}': the joints' axes are {offset:.3g} m off one line "
                f"along {axis_text} (at most {AXIS_LINE_TOLERANCE:g} m): the legs and the pelvis "
                f"form a closed chain that cannot turn about them"
                + (" (the lateral plane in double support: fit it with --stance single)"
                   if plane == "lateral" else ""))
        vectors = np.array([data.xaxis[j] for j in joints], dtype=float)
        signs = np.sign(vectors @ axis)[:, None]
        spread = max(math.acos(max(-1.0, min(1.0, float((a * sa) @ (b * sb)))))
                     for a, sa in zip(vectors, signs, strict=True)
                     for b, sb in zip(vectors, signs, strict=True))
        if spread > GROUP_AXIS_SPREAD:
            warnings.append(f"the axes of {option} '{','.join(names)}' are "
                            f"{math.degrees(spread):.2f} deg apart: the joints of a group turn "
                            f"together only about parallel axes")
        points.append(point)
        line_offsets.append(offset)
    anchor_a, anchor_w = points

    forward = np.cross(axis, up)
    m1, m2 = lower.total, upper.total
    total = m1 + m2
    h1 = float((lower.centre() - anchor_a) @ up)
    h_w = float((anchor_w - anchor_a) @ up)
    c2 = float((upper.centre() - anchor_w) @ up)
    if not c2 > 0.0:
        raise FitError(f"the bodies above {options[1]} '{','.join(waist_names)}' have their "
                       f"centre of mass {c2:.4g} m above it (not above: are {options[0]} and "
                       f"{options[1]} swapped?)")
    l2 = c2
    l1 = (m1 * h1 + m2 * h_w) / total
    if not l1 > 0.0:
        raise FitError(f"the robot's mass is not above {options[0]} '{','.join(ankle_names)}' "
                       f"(l1 = {l1:.4g} m)")
    com = (m1 * lower.centre() + m2 * upper.centre()) / total
    com_offset = float((com - anchor_a) @ forward)
    if abs(com_offset) > COM_OFFSET_WARNING * l1:
        where = (("ahead of", "behind") if plane == "sagittal"
                 else ("to the right (-y) of", "to the left (+y) of"))[com_offset <= 0]
        warnings.append(f"at the fit pose the centre of mass is {com_offset:.4g} m {where} the "
                        f"ankle axis: the model assumes it above it (theta = 0 upright)")
    try:
        robot = RobotParameters(m1, m2, l1, l2, g)
    except ParameterError as error:
        raise FitError(f"the fitted {plane} robot is not a valid two-mass model: {error}"
                       ) from None
    from zmp_balance.control.model import two_mass_output_matrices

    c1m, dm = two_mass_output_matrices(robot)
    model_coefficients = (float(c1m[0, 0]), float(c1m[0, 1]), float(dm[0, 0]), float(dm[0, 1]))
    rigid = rigid_body_coefficients(lower, upper, axis, anchor_a, anchor_w, up, g)
    return PlaneFit(
        plane=plane, ankle=",".join(ankle_names), waist=",".join(waist_names),
        axis=tuple(float(v) for v in axis),  # type: ignore[arg-type]
        m1=m1, m2=m2, l1=l1, l2=l2, g=g, h1=h1, h_waist=h_w, c2=c2, com_offset=com_offset,
        lower_bodies=lower.names, upper_bodies=upper.names,
        inertia_ratio_lower=_about_axis(lower, axis, anchor_a) / (m1 * l1 * l1),
        inertia_ratio_upper=_about_axis(upper, axis, anchor_w) / (m2 * l2 * l2),
        model_coefficients=model_coefficients, rigid_coefficients=rigid,
        warnings=tuple(warnings), ankle_joints=tuple(joint_fits[0]),
        waist_joints=tuple(joint_fits[1]),
        lower_com_offset=float((lower.centre() - anchor_a) @ forward),
        upper_com_offset=float((upper.centre() - anchor_a) @ forward),
        axis_line_offsets=(line_offsets[0], line_offsets[1]))


# --------------------------------------------------------------------------------------------
# The support polygon


def convex_hull(points: Sequence[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    """The convex hull of 2-D ``points``, counterclockwise from the lowest-x (then lowest-y)
    vertex, without collinear points; one or two points when they are (nearly) one point or on
    one line."""
    pts = sorted(set((float(x), float(y)) for x, y in points))
    if len(pts) <= 2:
        return tuple(pts)
    scale = max(max(abs(c) for p in pts for c in p), 1e-9)

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    eps = 1e-12 * scale * scale
    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= eps:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= eps:
            upper.pop()
        upper.append(p)
    hull = lower[:-1] + upper[:-1]
    return tuple(hull) if len(hull) >= 3 else (pts[0], pts[-1])


def _geom_points(model, data, geom: int, up: np.ndarray) -> np.ndarray | None:
    """Points of a geom's surface (world, N×3) among which its lowest along ``up`` is, with its
    flat bottom's corners: box corners, sphere and capsule bottoms, cylinder rims, the
    ellipsoid's lowest point, mesh vertices. None for planes, height fields and SDFs."""
    import mujoco

    kind = mujoco.mjtGeom(int(model.geom_type[geom])).name[len("mjGEOM_"):].lower()
    if kind not in _SOLE_TYPES:
        return None
    c = np.array(data.geom_xpos[geom], dtype=float)
    r = np.array(data.geom_xmat[geom], dtype=float).reshape(3, 3)
    size = np.array(model.geom_size[geom], dtype=float)
    if kind == "sphere":
        return (c - size[0] * up)[None, :]
    if kind == "capsule":
        a = r[:, 2] * size[1]
        return np.array([c + a - size[0] * up, c - a - size[0] * up])
    if kind == "ellipsoid":
        m = r * size  # columns scaled: x = c + M u, |u| = 1
        w = m.T @ up
        return (c - m @ w / np.linalg.norm(w))[None, :]
    if kind == "box":
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return c + (signs * size) @ r.T
    if kind == "cylinder":
        a, u, v = r[:, 2], r[:, 0], r[:, 1]
        phi = np.linspace(0.0, 2.0 * math.pi, _RIM_SAMPLES, endpoint=False)
        rim = size[0] * (np.outer(np.cos(phi), u) + np.outer(np.sin(phi), v))
        across = up - (up @ a) * a
        norm = float(np.linalg.norm(across))
        extra = [size[0] * across / norm] if norm > 1e-12 else []
        rim = np.vstack([rim] + [-np.array(e)[None, :] for e in extra])
        return np.vstack([c + size[1] * a + rim, c - size[1] * a + rim])
    mesh = int(model.geom_dataid[geom])
    start, count = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
    return c + np.array(model.mesh_vert[start:start + count], dtype=float) @ r.T


def _support(model, data, feet: list[int], regions: list[set[int]], floor: _Floor,
             ankle: np.ndarray, sole: Sequence[str] | None
             ) -> tuple[Support | None, list[str]]:
    """The support polygon of the stance feet (see :class:`Support`), from their sole geoms:
    ``sole`` patterns (fnmatch, on geom or body names), or every collision geom of the foot's
    bodies whose lowest point is within SOLE_TOLERANCE of the foot's lowest."""
    import mujoco

    geom_names = _names(model, mujoco.mjtObj.mjOBJ_GEOM)
    up = floor.up
    warnings: list[str] = []
    matched: set[str] = set()
    chosen: list[list[tuple[int, np.ndarray]]] = []
    for body, region in zip(feet, regions, strict=True):
        candidates = []
        for geom in range(model.ngeom):
            b = int(model.geom_bodyid[geom])
            if b not in region:  # the world only when it is the foot (a fused URDF foot)
                continue
            if sole is not None:
                names = (geom_names[geom], _body_name(model, b))
                hits = [p for p in sole if any(n and fnmatch.fnmatchcase(n, p) for n in names)]
                if not hits:
                    continue
                matched.update(hits)
            elif not (model.geom_contype[geom] or model.geom_conaffinity[geom]):
                continue
            points = _geom_points(model, data, geom, up)
            if points is not None:
                candidates.append((geom, points))
        if not candidates:
            if sole is not None:
                own = [geom_names[i] or f"geom {i}" for i in range(model.ngeom)
                       if model.geom_bodyid[i] in region]
                raise FitError(f"--sole '{','.join(sole)}': no geom of the stance foot "
                               f"'{_body_name(model, body)}' matches (its geoms: "
                               f"{_shown(own)})")
            warnings.append(f"the stance foot '{_body_name(model, body)}' has no collision "
                            f"geometry: support_interval and support_polygon are not printed "
                            f"(set them by hand, or name the sole with --sole)")
            return None, warnings
        chosen.append(candidates)
    if sole is not None:
        for pattern in sole:
            if pattern not in matched:
                raise FitError(f"--sole '{pattern}': matches no geom or body of the stance feet")
    footprint: list[tuple[float, float]] = []
    soles: dict[str, tuple[str, ...]] = {}
    lows = []
    for body, candidates in zip(feet, chosen, strict=True):
        low = min(float((p @ up).min()) for _, p in candidates)
        lows.append(low)
        names = []
        for geom, points in candidates:
            heights = points @ up
            if heights.min() > low + SOLE_TOLERANCE:
                continue
            names.append(geom_names[geom] or f"geom {geom}")
            for p in points[heights <= low + SOLE_TOLERANCE]:
                r = p - ankle
                footprint.append((float(r @ floor.ex), float(r @ floor.ey)))
        soles[_body_name(model, body)] = tuple(names)
    if max(lows) - min(lows) > SOLE_TOLERANCE:
        warnings.append(f"the soles of the stance feet are {1000 * (max(lows) - min(lows)):.1f} "
                        f"mm apart in height: not both on the floor")
    polygon = convex_hull(footprint)
    if len(polygon) < 3:
        warnings.append(f"the soles ({', '.join(n for v in soles.values() for n in v)}) touch "
                        f"the floor in {'a point' if len(polygon) == 1 else 'a line'}: the "
                        f"support polygon has no area")
    return Support(polygon, soles, float(ankle @ up) - min(lows)), warnings


# --------------------------------------------------------------------------------------------
# The fit


def fit_model(path: str | Path, ankle: str | Sequence[str], waist: str | Sequence[str],
              lateral_ankle: str | Sequence[str] | None = None,
              lateral_waist: str | Sequence[str] | None = None, *, stance: str | None = None,
              foot: str | None = None, feet: str | Sequence[str] | None = None,
              posture: Mapping[str, float] | None = None, keyframe: str | None = None,
              sole: str | Sequence[str] | None = None) -> RobotFit:
    """Fit the two-mass model of each plane of the robot in ``path`` (see the module doc).

    ``ankle``/``waist`` (and the lateral pair): joint names, comma-separated or a sequence.
    ``stance``: "single" or "double" (default: double for two ankle joints, else single);
    the stance feet are the bodies below the ankle joints (on the side away from the waist;
    the lowest of the two planes' when they differ) or ``feet``; in single support ``foot``
    picks one: "left", "right" (+y, -y of the robot's centre of mass) or a body. ``keyframe``
    (an MJCF keyframe) and/or ``posture`` ({joint: angle}) pose the robot instead of qpos0.
    ``sole``: geom or body name patterns of the soles (default: the feet's lowest collision
    geoms).

    FitError (one line, naming the option) for a joint, body, keyframe or posture that is
    missing or does not fit; FileNotFoundError for a missing file.
    """
    import mujoco

    if (lateral_ankle is None) != (lateral_waist is None):
        raise FitError("--lateral-ankle and --lateral-waist go together")
    ankles, waists = parse_names(ankle, "--ankle"), parse_names(waist, "--waist")
    lateral = None
    if lateral_ankle is not None and lateral_waist is not None:
        lateral = (parse_names(lateral_ankle, "--lateral-ankle"),
                   parse_names(lateral_waist, "--lateral-waist"))
    feet_names = parse_names(feet, "--feet") if feet is not None else None
    soles = parse_names(sole, "--sole") if sole is not None else None
    path = Path(path)
    model, note = _load(path)
    data0 = mujoco.MjData(model)
    mujoco.mj_forward(model, data0)
    gravity = np.array(model.opt.gravity, dtype=float)
    g = float(np.linalg.norm(gravity))
    if not g > 0.0:
        raise FitError(f"'{path}' has no gravity (option gravity = {gravity.tolist()})")
    up0 = -gravity / g
    qpos, set_joints, warnings, source = _pose(model, posture, keyframe)
    data = data0
    if qpos is not None:
        data = mujoco.MjData(model)
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)

    sagittal_joints = (*_group_joints(model, "sagittal", ankles, waists), ankles)
    lateral_joints = None
    if lateral is not None:
        lateral_joints = (*_group_joints(model, "lateral", *lateral), lateral[0])
    stance, stance_feet = _stance_feet(model, data, sagittal_joints, lateral_joints, stance,
                                       foot, feet_names, up0)
    feet_text = ", ".join(f"'{_body_name(model, f)}'" for f in stance_feet)
    stance_text = f"{stance} support on {feet_text}"
    floor, floor_warnings = _floor(model, data0, data, stance_feet, up0)
    warnings += floor_warnings
    sagittal = _plane(model, data, "sagittal", ankles, waists, stance_feet, stance_text, floor, g)
    lateral_fit = None
    if lateral is not None:
        lateral_fit = _plane(model, data, "lateral", lateral[0], lateral[1], stance_feet,
                             stance_text, floor, g)

    # The ZMP frame: on the floor below the sagittal ankle point.
    anchors = np.array([j.anchor for j in sagittal.ankle_joints], dtype=float)
    ankle_point, _ = _group_line(anchors, floor.ey)
    cut = {int(model.jnt_bodyid[j]) for j in sagittal_joints[0] + sagittal_joints[1]}
    part = _components(model.body_parentid, set(range(model.nbody)), cut)
    regions = [{b for b, p in part.items() if p == part[f]} for f in stance_feet]
    support, support_warnings = _support(model, data, stance_feet, regions, floor, ankle_point,
                                         soles)
    warnings += support_warnings
    lower_upper = set(sagittal.lower_bodies) | set(sagittal.upper_bodies)
    bodies = [b for b in range(1, model.nbody) if _body_name(model, b) in lower_upper]
    mass = np.array([model.body_mass[b] for b in bodies])
    com = (mass[:, None] * np.array([data.xipos[b] for b in bodies])).sum(axis=0) / mass.sum()
    r = com - ankle_point
    static_cop = (float(r @ floor.ex), float(r @ floor.ey))
    if support is not None and len(support.polygon) >= 3 \
            and not _inside(static_cop, support.polygon):
        warnings.append(f"at the posture the centre of mass is above ({static_cop[0]:.4g}, "
                        f"{static_cop[1]:.4g}) m, outside the support polygon: the robot "
                        f"would tip there")
    grouped = set(ankles) | set(waists) | (set(lateral[0]) | set(lateral[1]) if lateral else set())
    joint_names = _names(model, mujoco.mjtObj.mjOBJ_JOINT)
    held = tuple((joint_names[j], v) for j, v in sorted(set_joints.items())
                 if joint_names[j] not in grouped)
    return RobotFit(str(path), sagittal, lateral_fit, note, stance=stance,
                    feet=tuple(_body_name(model, f) for f in stance_feet), posture=held,
                    posture_source=source, static_cop=static_cop, support=support,
                    warnings=tuple(warnings))


def _inside(point: tuple[float, float], polygon: Sequence[tuple[float, float]]) -> bool:
    """``point`` inside or on the counterclockwise convex ``polygon``."""
    x, y = point
    n = len(polygon)
    for i in range(n):
        (x0, y0), (x1, y1) = polygon[i], polygon[(i + 1) % n]
        if (x1 - x0) * (y - y0) - (y1 - y0) * (x - x0) < -1e-12:
            return False
    return True


# --------------------------------------------------------------------------------------------
# Output


def _number(value: float) -> str:
    """A YAML float (always with a '.', so ROS and YAML 1.1 read a double, not an integer or
    a string) to 12 significant digits; no negative zero."""
    mantissa, e, exponent = f"{value + 0.0:.12g}".partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + e + exponent


def _rounded(value: float) -> float:
    """``value`` [m] with the rounding noise below a picometre shown as 0 (comments only)."""
    return 0.0 if abs(value) < 1e-12 else value


def _numbers(values: Sequence[float]) -> str:
    return "[" + ", ".join(_number(v) for v in values) + "]"


def _strings(values: Sequence[str]) -> str:
    return "[" + ", ".join(json.dumps(v) for v in values) + "]"


def _describe(fit: PlaneFit) -> list[str]:
    errors = fit.coefficient_errors
    lines = [
        f"{fit.plane} plane: ankle '{fit.ankle}', waist '{fit.waist}', axis "
        f"[{', '.join(f'{v:.4g}' for v in fit.axis)}]",
        f"  lower body (m1): {len(fit.lower_bodies)} bodies, {fit.m1:.6g} kg, CoM "
        f"{fit.h1:.6g} m above the ankle axis; waist axis {fit.h_waist:.6g} m above it",
        f"  upper body (m2): {len(fit.upper_bodies)} bodies, {fit.m2:.6g} kg, CoM "
        f"{fit.c2:.6g} m above the waist axis (= l2)",
        f"  l1 = (m1 h1 + m2 h_waist)/(m1 + m2) = {fit.l1:.6g} m: the model's C1 is the robot's",
        f"  point-mass approximation: inertia about the ankle / (m1 l1^2) = "
        f"{fit.inertia_ratio_lower:.4f}, about the waist / (m2 l2^2) = "
        f"{fit.inertia_ratio_upper:.4f}",
        "  eq. (7) coefficients, model against rigid bodies: "
        + ", ".join(f"{k} {100 * e:+.2f} %" for k, e in zip(("c1", "c2", "d1", "d2"), errors,
                                                            strict=True)),
        f"  lower bodies: {', '.join(fit.lower_bodies)}",
        f"  upper bodies: {', '.join(fit.upper_bodies)}",
    ]
    axis_text, _ = _PLANE_AXES[fit.plane]
    for group, joints in (("theta1", fit.ankle_joints), ("theta2", fit.waist_joints)):
        for j in joints:
            shift = f"q {'+' if j.offset < 0 else '-'} {abs(j.offset):.6g}" if j.offset else "q"
            lines.append(
                f"  {group} = {j.sign:+.0f} ({shift}) of '{j.name}': its child body "
                f"is on the {'ground' if j.ground_side_child else 'far'} side, its axis along "
                f"{'+' if j.axis_sign > 0 else '-'}{axis_text[1:]}")
    ahead = "ahead of" if fit.plane == "sagittal" else "to the right (-y) of"
    lower, upper, both = (_rounded(v) for v in (fit.lower_com_offset, fit.upper_com_offset,
                                                fit.com_offset))
    lines.append(f"  centres of mass {ahead} the ankle axis at the posture: lower "
                 f"{lower:.4g} m, upper {upper:.4g} m, both {both:.4g} m")
    for what, joints, offset in (("ankle", fit.ankle_joints, fit.axis_line_offsets[0]),
                                 ("waist", fit.waist_joints, fit.axis_line_offsets[1])):
        if len(joints) > 1:
            lines.append(f"  the {what} axes are {1000 * offset:.3g} mm off one line (their "
                         f"midpoint is the {what} point)")
    lines += [f"  WARNING: {w}" for w in fit.warnings]
    return lines


def _stance_comment(fit: RobotFit) -> list[str]:
    feet = ", ".join(f"'{f}'" for f in fit.feet)
    s = fit.sagittal
    if fit.stance == DOUBLE:
        text = (f"stance: double support on {feet} (both feet on the floor, left out); the "
                f"lower body is what lies between the ankle joints and the waist joints")
    else:
        text = (f"stance: single support on {feet} (left out); another leg, if any, moves with "
                f"the body it hangs from")
    return [text, f"  (sagittal: {len(s.lower_bodies)} bodies in m1, {len(s.upper_bodies)} in "
                  f"m2)"]


def parameter_yaml(fit: RobotFit, command: str = "") -> str:
    """The ROS 2 parameter YAML of ``fit`` that the controller runs with in any namespace:
    everything fitted under ``/**`` (plant_simulator reads it too), an empty ``/**/controller``
    section for the controller's own settings; the derivation as comments."""
    head = ["# two-mass parameters fitted by zmp_analysis fit (docs/fit.md)"]
    if command:
        head.append(f"#   {command}")
    head.append(f"# model: {fit.model}")
    if fit.note:
        head.append(f"# note: {fit.note}")
    head += ["# " + line for line in _stance_comment(fit)]
    head.append(f"# posture: {fit.posture_source}"
                + ("" if fit.posture_source == "qpos0" else
                   " (the grouped joints' angles there are joint_offsets; the others are "
                   "posture.*)"))
    head += [
        "# signs: the model's angle is theta = sign * (q - offset), q the joint's angle [rad];",
        "#   sign -1 when the joint's child body is on the ground side (a pelvis-rooted ankle,",
        "#   a hip in the thigh), times -1 when its axis points against the plane's (+y pitch,",
        "#   +x roll; REP 103: positive pitch leans forward)",
        "# ZMP frame (support_*): origin on the floor below the ankle point"
        + (" (the midpoint of the two ankle axes)" if len(fit.sagittal.ankle_joints) > 1
           else "") + ", x forward, y left [m]",
    ]
    for plane in fit.planes:
        head += ["# " + line for line in _describe(plane)]
    support = fit.support
    if support is not None:
        head.append("# support polygon: the convex hull of the soles' footprint ("
                    + "; ".join(f"{foot}: {', '.join(geoms)}"
                                for foot, geoms in support.sole_geoms.items()) + ")")
        head.append(f"#   the ankle point is {support.ankle_height:.4g} m above the floor "
                    f"(the model puts it on the floor)")
    x, y = (_rounded(v) for v in fit.static_cop)
    head.append(f"# static CoP at the posture (centre of mass of m1 and m2): x {x:.4g} m, "
                f"y {y:.4g} m in the ZMP frame")
    head += [f"#   WARNING: {w}" for w in fit.warnings]

    s = fit.sagittal
    body = ["/**:", "  ros__parameters:"]
    if fit.lateral is not None:
        body.append("    planes: [sagittal, lateral]          # both planes balanced "
                    "(docs/planes.md)")
    body += _plane_keys(s, "    ", with_g=True)
    if support is not None:
        body.append(f"    support_interval: {_numbers(support.x_range)}   # soles' x range "
                    f"[heel, toe], ZMP frame [m]")
        body.append(f"    support_polygon: {_numbers([c for p in support.polygon for c in p])}"
                    f"   # [x1, y1, x2, y2, ...] counterclockwise, ZMP frame [m]")
    if fit.posture:
        body += ["    posture:                             # joints in no group, held at the "
                 "fit posture",
                 f"      joint_names: {_strings([n for n, _ in fit.posture])}",
                 f"      positions: {_numbers([v for _, v in fit.posture])}   # [rad] "
                 f"(slides [m])"]
    lateral = fit.lateral
    if lateral is not None:  # both planes balanced: planes and the lateral plane's keys
        body.append(f"    {LATERAL_PREFIX.rstrip('.')}:")
        body += _plane_keys(lateral, "      ", with_g=False)
        if support is not None:
            body.append(f"      support_interval: {_numbers(support.y_range)}   # soles' y "
                        f"range [min y, max y], ZMP frame [m]")
    body += ["/**/controller:",
             "  ros__parameters: {}   # the controller's own settings (weights, "
             "acceleration_limits, ...) go here"]
    return "\n".join(head + body) + "\n"


def _plane_keys(fit: PlaneFit, indent: str, *, with_g: bool) -> list[str]:
    joints = fit.joints
    lines = [
        f"{indent}joint_names: {_strings([j.name for j in joints])}   # theta1 group (ankle), "
        f"then theta2 group (waist)",
        f"{indent}joint_groups: [{fit.joint_groups[0]}, {fit.joint_groups[1]}]   # how many of "
        f"joint_names are theta1, theta2",
        f"{indent}joint_signs: {_numbers([j.sign for j in joints])}   # theta = sign * (q - "
        f"offset)",
        f"{indent}joint_offsets: {_numbers([j.offset for j in joints])}   # q at the fit "
        f"posture [rad]",
        f"{indent}robot:",
        f"{indent}  m1: {_number(fit.m1)}   # lower-body point mass [kg]",
        f"{indent}  m2: {_number(fit.m2)}   # upper-body point mass [kg]",
        f"{indent}  l1: {_number(fit.l1)}   # ankle axis to m1 [m]",
        f"{indent}  l2: {_number(fit.l2)}   # waist axis to m2 [m]",
    ]
    if with_g:
        lines.append(f"{indent}  g: {_number(fit.g)}   # gravity [m/s^2]")
    return lines
