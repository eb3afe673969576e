"""The paper's two-mass parameters of a real robot, from its URDF or MJCF (ROS-free).

:func:`fit_model` loads the description with MuJoCo (both formats; a URDF whose meshes cannot
be found is loaded again without its visual and collision geometry: masses and inertias come
from its ``<inertial>`` tags), poses it at ``qpos0`` (URDF: every joint at zero) and, for
each plane (a pair of hinge joints: ankle and waist), splits the bodies:

* the **foot side**: what removing the ankle joint separates from the waist joint (the foot,
  and anything fixed to the ground); it carries the robot and is left out, as the paper's
  model and a foot F/T sensor leave it out;
* the **lower body**: moved by the ankle but not by the waist (legs, pelvis; in single support
  the other leg too): mass m1;
* the **upper body**: moved by the waist: mass m2.

The model (``control/model.py``) has m1 at the waist joint, l1 above the ankle, and m2 at l2
above the waist, with the ankle on the floor. A real lower body's centre of mass lies below
the waist (h1 < h_w), so no choice of l1 puts m1 both at its centre of mass and at the waist.
The fit keeps the masses and makes the model's C1 of eq. (7) (how the ZMP moves with the joint
angles, the gravity part) the robot's exactly:

    l2 = c2: the upper body's CoM height above the waist axis (measured from the waist);
    l1 = (m1 h1 + m2 h_w) / (m1 + m2), measured from the ankle axis

(h1: the lower body's CoM height above the ankle axis, h_w: the waist axis's). When h1 = h_w
(the paper's robot, and the generated MJCF) l1 is both. What the point masses miss is
reported two ways (:class:`PlaneFit`):

* ``inertia_ratio_lower`` = J_A / (m1 l1²), ``inertia_ratio_upper`` = J_W / (m2 l2²): each
  body's real moment of inertia about its joint axis (its bodies' own inertias plus m ρ²)
  over the model's point mass's; 1 for point masses at the model's places;
* the relative error of each coefficient of eq. (7) (c1, c2, d1, d2) against the rigid bodies'
  linearised ZMP (:func:`rigid_body_coefficients`, the ankle on the floor as in the model):
  c1 and c2 are exact by construction, d1 and d2 carry the inertias and h1 ≠ h_w.

Heights are along "up" (against the model's gravity); a plane's "forward" is axis × up (for an
ankle pitch axis +y: +x, REP 103).
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from zmp_balance.config.schema import LATERAL_PREFIX as PARAMS_LATERAL_PREFIX
from zmp_balance.control.model import RobotParameters
from zmp_balance.errors import ParameterError

__all__ = [
    "LATERAL_PREFIX",
    "FitError",
    "PlaneFit",
    "RobotFit",
    "fit_model",
    "parameter_yaml",
    "rigid_body_coefficients",
]

LATERAL_PREFIX = PARAMS_LATERAL_PREFIX
"""Parameter prefix of the lateral plane (``lateral.robot.m1``..., params.LATERAL_PREFIX)."""

MAX_AXIS_TILT = math.radians(10.0)
"""A plane's joint axes may lean this far from horizontal and from each other."""


class FitError(ValueError):
    """The model or a joint does not fit the two-mass model; one line."""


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
class PlaneFit:
    """One plane's fit (see the module doc): the parameters and how far they are from the
    rigid bodies."""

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
        }


@dataclass(frozen=True)
class RobotFit:
    model: str
    sagittal: PlaneFit
    lateral: PlaneFit | None = None
    note: str = ""


# --------------------------------------------------------------------------------------------
# Loading


def _load(path: Path):
    import mujoco

    if not path.is_file():
        raise FileNotFoundError(f"model file '{path}' does not exist")
    is_urdf = path.suffix.lower() == ".urdf"
    if path.suffix.lower() not in (".urdf", ".xml", ".mjcf"):
        raise FitError(f"--model '{path}': must be an MJCF (.xml) or URDF (.urdf) file")
    try:
        return mujoco.MjModel.from_xml_path(str(path)), ""
    except ValueError as error:
        if not is_urdf:
            raise FitError(f"MuJoCo cannot load '{path}': {error}") from None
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
        model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    except ValueError as error:
        raise FitError(f"MuJoCo cannot load '{path}': {first}; without its geometry: "
                       f"{error}") from None
    return model, (f"loaded without visual and collision geometry (MuJoCo: "
                   f"{' '.join(str(first).split())[:200]})")


def _names(model, kind) -> list[str]:
    import mujoco

    return [mujoco.mj_id2name(model, kind, i) or "" for i in range(
        model.njnt if kind == mujoco.mjtObj.mjOBJ_JOINT else model.nbody)]


def _hinge(model, name: str, option: str) -> int:
    import mujoco

    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    hinges = [n for i, n in enumerate(_names(model, mujoco.mjtObj.mjOBJ_JOINT))
              if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    if joint < 0:
        shown = ", ".join(hinges[:12]) + (", ..." if len(hinges) > 12 else "")
        raise FitError(f"{option} '{name}': no such joint in the model (hinge joints: "
                       f"{shown or 'none'})")
    if model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_HINGE:
        raise FitError(f"{option} '{name}': not a hinge (revolute) joint")
    return joint


def _components(parent: np.ndarray, nodes: set[int], cut: int) -> list[set[int]]:
    """Connected parts of the body tree restricted to ``nodes`` with body ``cut``'s edge to its
    parent removed (edges to the world, body 0, are never there)."""
    neighbours: dict[int, list[int]] = {b: [] for b in nodes}
    for b in nodes:
        p = int(parent[b])
        if b != cut and p != 0 and p in nodes:
            neighbours[b].append(p)
            neighbours[p].append(b)
    parts, seen = [], set()
    for start in sorted(nodes):
        if start in seen:
            continue
        part, stack = set(), [start]
        while stack:
            b = stack.pop()
            if b in part:
                continue
            part.add(b)
            stack.extend(neighbours[b])
        seen |= part
        parts.append(part)
    return parts


def _bodies(model, data, ids: set[int]) -> Bodies:
    import mujoco

    names = _names(model, mujoco.mjtObj.mjOBJ_BODY)
    order = sorted(ids)
    mass = np.array([model.body_mass[b] for b in order])
    com = np.array([data.xipos[b] for b in order])
    inertia = []
    for b in order:
        rotation = data.ximat[b].reshape(3, 3)
        inertia.append(rotation @ np.diag(model.body_inertia[b]) @ rotation.T)
    return Bodies(tuple(names[b] or f"body {b}" for b in order), mass, com,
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


def _plane(model, data, plane: str, ankle_name: str, waist_name: str, options: tuple[str, str],
           up: np.ndarray, g: float) -> PlaneFit:
    ankle = _hinge(model, ankle_name, options[0])
    waist = _hinge(model, waist_name, options[1])
    if ankle == waist:
        raise FitError(f"{options[1]} '{waist_name}': the same joint as {options[0]}")
    parent = model.body_parentid
    a_body, w_body = int(model.jnt_bodyid[ankle]), int(model.jnt_bodyid[waist])
    if a_body == w_body:
        raise FitError(f"{options[1]} '{waist_name}' moves the same body as {options[0]} "
                       f"'{ankle_name}': no lower body between them")
    everything = set(range(1, model.nbody))
    sides = _components(parent, everything, a_body)
    robot = next((s for s in sides if w_body in s), None)
    ends = {a_body, int(parent[a_body])}
    if robot is None or not ends & robot or len(ends & robot) == 2:
        raise FitError(f"{options[1]} '{waist_name}' is not connected to the robot through "
                       f"{options[0]} '{ankle_name}'")
    ankle_end = next(iter(ends & robot))
    parts = _components(parent, robot, w_body)
    lower_ids = next(s for s in parts if ankle_end in s)
    upper_ids = robot - lower_ids
    if not upper_ids:
        raise FitError(f"{options[1]} '{waist_name}': no body above it")
    lower, upper = _bodies(model, data, lower_ids), _bodies(model, data, upper_ids)
    for bodies, what in ((lower, "between the ankle and the waist"),
                         (upper, "above the waist")):
        if not bodies.total > 0.0:
            raise FitError(f"the bodies {what} ({', '.join(bodies.names)}) have no mass")

    axis = np.array(data.xaxis[ankle], dtype=float)
    waist_axis = np.array(data.xaxis[waist], dtype=float)
    warnings = []
    for name, option, vector in ((ankle_name, options[0], axis),
                                 (waist_name, options[1], waist_axis)):
        tilt = math.asin(min(1.0, abs(float(vector @ up))))
        if tilt > MAX_AXIS_TILT:
            raise FitError(f"{option} '{name}': its axis {np.round(vector, 4).tolist()} leans "
                           f"{math.degrees(tilt):.1f} deg from horizontal (at most "
                           f"{math.degrees(MAX_AXIS_TILT):g} for a {plane} joint pair)")
    cosine = float(axis @ waist_axis)
    if abs(cosine) < math.cos(MAX_AXIS_TILT):
        raise FitError(f"{options[1]} '{waist_name}': its axis is "
                       f"{math.degrees(math.acos(max(-1.0, min(1.0, abs(cosine))))):.1f} deg "
                       f"from {options[0]} '{ankle_name}''s: not one plane (at most "
                       f"{math.degrees(MAX_AXIS_TILT):g} deg)")
    if cosine < 0.0:
        warnings.append(f"the axes of '{ankle_name}' and '{waist_name}' point opposite ways: "
                        f"a positive waist angle turns the other way than a positive ankle "
                        f"angle, the model's theta2 is minus this joint's")
    axis = axis - (axis @ up) * up
    axis /= np.linalg.norm(axis)
    if plane == "sagittal" and float(axis @ np.array([0.0, 1.0, 0.0])) < math.cos(MAX_AXIS_TILT):
        warnings.append(f"the ankle axis is {np.round(axis, 4).tolist()}, not +y: positive "
                        f"angles do not pitch forward along +x (REP 103), as the controller "
                        f"assumes")

    anchor_a = np.array(data.xanchor[ankle], dtype=float)
    anchor_w = np.array(data.xanchor[waist], dtype=float)
    forward = np.cross(axis, up)
    m1, m2 = lower.total, upper.total
    total = m1 + m2
    h1 = float((lower.centre() - anchor_a) @ up)
    h_w = float((anchor_w - anchor_a) @ up)
    c2 = float((upper.centre() - anchor_w) @ up)
    if not c2 > 0.0:
        raise FitError(f"the bodies above {options[1]} '{waist_name}' have their centre of mass "
                       f"{c2:.4g} m above it (not above: are {options[0]} and {options[1]} "
                       f"swapped?)")
    l2 = c2
    l1 = (m1 * h1 + m2 * h_w) / total
    if not l1 > 0.0:
        raise FitError(f"the robot's mass is not above {options[0]} '{ankle_name}' (l1 = "
                       f"{l1:.4g} m)")
    com = (m1 * lower.centre() + m2 * upper.centre()) / total
    com_offset = float((com - anchor_a) @ forward)
    if abs(com_offset) > 0.05 * l1:
        warnings.append(f"at the fit pose the centre of mass is {com_offset:.4g} m "
                        f"{'ahead of' if com_offset > 0 else 'behind'} the ankle axis: the "
                        f"model assumes it above it (theta = 0 upright)")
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
        plane=plane, ankle=ankle_name, waist=waist_name,
        axis=tuple(float(v) for v in axis),  # type: ignore[arg-type]
        m1=m1, m2=m2, l1=l1, l2=l2, g=g, h1=h1, h_waist=h_w, c2=c2, com_offset=com_offset,
        lower_bodies=lower.names, upper_bodies=upper.names,
        inertia_ratio_lower=_about_axis(lower, axis, anchor_a) / (m1 * l1 * l1),
        inertia_ratio_upper=_about_axis(upper, axis, anchor_w) / (m2 * l2 * l2),
        model_coefficients=model_coefficients, rigid_coefficients=rigid,
        warnings=tuple(warnings))


def fit_model(path: str | Path, ankle: str, waist: str, lateral_ankle: str | None = None,
              lateral_waist: str | None = None) -> RobotFit:
    """Fit the two-mass model of each plane of the robot in ``path`` (see the module doc).

    FitError (one line) for a joint that is missing, not a hinge, or does not form a plane
    pair; FileNotFoundError for a missing file.
    """
    import mujoco

    if (lateral_ankle is None) != (lateral_waist is None):
        raise FitError("--lateral-ankle and --lateral-waist go together")
    path = Path(path)
    model, note = _load(path)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    gravity = np.array(model.opt.gravity, dtype=float)
    g = float(np.linalg.norm(gravity))
    if not g > 0.0:
        raise FitError(f"'{path}' has no gravity (option gravity = {gravity.tolist()})")
    up = -gravity / g
    sagittal = _plane(model, data, "sagittal", ankle, waist, ("--ankle", "--waist"), up, g)
    lateral = None
    if lateral_ankle is not None:
        lateral = _plane(model, data, "lateral", lateral_ankle, lateral_waist or "",
                         ("--lateral-ankle", "--lateral-waist"), up, g)
    return RobotFit(str(path), sagittal, lateral, note)


# --------------------------------------------------------------------------------------------
# Output


def _number(value: float) -> str:
    """A YAML float (always with a '.', so ROS and YAML 1.1 read a double, not an integer or
    a string) to 12 significant digits."""
    mantissa, e, exponent = f"{value:.12g}".partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + e + exponent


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
    ]
    lines += [f"  WARNING: {w}" for w in fit.warnings]
    return lines


def parameter_yaml(fit: RobotFit, command: str = "") -> str:
    """The controller's ROS 2 parameter YAML (``controller: ros__parameters:``) of ``fit``,
    its derivation as comments."""
    head = ["# two-mass parameters fitted by zmp_analysis fit (docs/fit.md)"]
    if command:
        head.append(f"#   {command}")
    head.append(f"# model: {fit.model}")
    if fit.note:
        head.append(f"# note: {fit.note}")
    planes = [fit.sagittal] + ([fit.lateral] if fit.lateral is not None else [])
    for plane in planes:
        head += ["# " + line for line in _describe(plane)]
    s = fit.sagittal
    body = ["controller:", "  ros__parameters:",
            f"    joint_names: [{json.dumps(s.ankle)}, {json.dumps(s.waist)}]",
            "    robot:"]
    body += [f"      {k}: {_number(getattr(s, k))}" for k in ("m1", "m2", "l1", "l2", "g")]
    lateral = fit.lateral
    if lateral is not None:  # both planes balanced: planes and the lateral plane's keys
        body.insert(2, "    planes: [sagittal, lateral]")
        body += [f"    {LATERAL_PREFIX.rstrip('.')}:",
                 f"      joint_names: [{json.dumps(lateral.ankle)}, {json.dumps(lateral.waist)}]",
                 "      robot:"]
        body += [f"        {k}: {_number(getattr(lateral, k))}" for k in ("m1", "m2", "l1", "l2")]
    return "\n".join(head + body) + "\n"

