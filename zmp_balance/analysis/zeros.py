"""Zero analysis of the ZMP models: numeric transmission zeros and the Smith–McMillan form.

Numerically, the finite zeros of G(s) = C (sI − A)⁻¹ B + D are the values of s where the
Rosenbrock system matrix

    R(s) = [[A − sI, B], [C, D]]

drops below its normal rank. For a square system with a regular pencil they are the finite
generalised eigenvalues of ([[A, B], [C, D]], [[I, 0], [0, 0]]) (scipy.linalg.eig). A
non-square pencil (the two-mass plant is 1×2) has no eigenvalues as such: SLICOT's AB08ND
(slycot) first compresses it with orthogonal transformations to a regular pencil that carries
exactly the invariant zeros. Removing the uncontrollable and unobservable parts first (TB01PD)
makes the invariant zeros the transmission zeros, the roots of ε_i in the Smith–McMillan form.

Symbolically (sympy), the two-mass plant of eq. (8), P(s) = [(d1 s² + c1)/s², (d2 s² + c2)/s²],
has the Smith–McMillan form [ε(s)/ψ(s), 0] with ε/ψ = gcd(n1, n2)/s² in lowest terms, ε and ψ
monic. The paper's eq. (9) table is checked against it in :func:`zero_case_table`:

* l2 ≠ 0: n1 and n2 share a root iff c1/d1 = c2/d2, which reduces to m1 l1 l2 = 0; so ε = 1
  whatever m1, m2 (no finite zeros). The paper's δ = 1/((m1+m2) g) and 1/(2g) are
  un-normalised constants (a unimodular scaling removes them); the m1 = m2 split is irrelevant.
* l2 = 0: n2 ≡ 0 and n1 = (g l1 − l1² s²)/g for any m1, m2 (m2 sits on m1), so ε = s² − g/l1,
  zeros ±√(g/l1). The paper's row 2 prints m1 l1² where (m1 + m2) l1² belongs.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from zmp_balance.control.model import LinearSystem

__all__ = [
    "SmithMcMillanForm",
    "ZeroCase",
    "common_root_condition",
    "invariant_zeros",
    "minimal_realization",
    "smith_mcmillan_one_mass",
    "smith_mcmillan_two_mass",
    "symbolic_two_mass_coefficients",
    "transmission_zeros",
    "zero_case_table",
]


# --------------------------------------------------------------------------------------------
# Numeric zeros


def _sorted(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=complex)
    order = np.lexsort((values.imag, values.real))
    out = values[order]
    return out.real.copy() if np.all(np.abs(out.imag) <= 1e-12 * (1 + np.abs(out))) else out


def minimal_realization(system: LinearSystem, tol: float = 1e-9) -> LinearSystem:
    """Controllable and observable part of ``system`` (SLICOT TB01PD, orthogonal)."""
    from slycot import tb01pd

    n, m, p = system.n_states, system.n_inputs, system.n_outputs
    if n == 0:
        return system
    width = max(m, p)
    b = np.zeros((n, width))
    b[:, :m] = system.B
    c = np.zeros((max(1, m, p), n))
    c[:p, :] = system.C
    ar, br, cr, nr = tb01pd(n, m, p, system.A.copy(), b, c, job="M", equil="S", tol=tol)
    if nr == 0:
        return LinearSystem(A=np.zeros((0, 0)), B=np.zeros((0, m)), C=np.zeros((p, 0)),
                            D=system.D)
    return LinearSystem(A=ar[:nr, :nr], B=br[:nr, :m], C=cr[:p, :nr], D=system.D)


def _finite_generalized_eigenvalues(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """Finite eigenvalues of the pencil a − s b, or None when the pencil is singular."""
    if a.size == 0:
        return np.zeros(0)
    w = scipy.linalg.eig(a, b, right=False, homogeneous_eigvals=True)
    alpha, beta = w[0], w[1]
    scale = max(1.0, float(np.max(np.abs(a))), float(np.max(np.abs(b))))
    eps = 1e3 * np.finfo(float).eps * scale
    if np.any((np.abs(alpha) < eps) & (np.abs(beta) < eps)):
        return None  # det(a − s b) ≡ 0: eigenvalues are meaningless
    finite = np.abs(beta) > eps * np.maximum(1.0, np.abs(alpha)) / scale
    return alpha[finite] / beta[finite]


def invariant_zeros(system: LinearSystem) -> np.ndarray:
    """Finite invariant zeros of this realisation: where [[A − sI, B], [C, D]] loses rank.

    Square systems with a regular pencil: generalised eigenvalues (scipy.linalg.eig).
    Otherwise SLICOT AB08ND reduces the pencil orthogonally to a regular one first.
    Returns a sorted array (real dtype when every zero is real), empty when there is none.
    """
    a, b, c, d = system.A, system.B, system.C, system.D
    n, m, p = system.n_states, system.n_inputs, system.n_outputs
    if m == p:
        pencil = np.block([[a, b], [c, d]])
        mass = np.zeros_like(pencil)
        mass[:n, :n] = np.eye(n)
        zeros = _finite_generalized_eigenvalues(pencil, mass)
        if zeros is not None:
            return _sorted(zeros)
    from slycot import ab08nd

    out = ab08nd(n, m, p, a.copy(), b.copy(), c.copy(), d.copy(), equil="S")
    nu, af, bf = out[0], out[8], out[9]
    if nu == 0:
        return np.zeros(0)
    zeros = _finite_generalized_eigenvalues(af[:nu, :nu], bf[:nu, :nu])
    return _sorted(zeros if zeros is not None else np.zeros(0))


def transmission_zeros(system: LinearSystem) -> np.ndarray:
    """Finite transmission zeros of G(s): invariant zeros of a minimal realisation.

    These are the roots of the numerators ε_i(s) of the Smith–McMillan form of G. Sorted by
    real then imaginary part; a real array when all zeros are real; empty when none.
    """
    return invariant_zeros(minimal_realization(system))


# --------------------------------------------------------------------------------------------
# Symbolic: Smith–McMillan form of eq. (8)-(9)


def _sympy():
    import sympy

    return sympy


def _as_sympy(value: Any):
    sp = _sympy()
    if isinstance(value, sp.Basic):
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{value!r}: must be a number or a sympy expression")
    if not math.isfinite(value):
        raise ValueError(f"{value!r}: must be finite")
    return sp.nsimplify(value, rational=True)


_NAMES = ("m1", "m2", "l1", "l2", "g")


@functools.lru_cache(maxsize=1)
def _general_coefficients() -> tuple[Any, ...]:
    """(c1, c2, d1, d2, velocity terms) with positive symbols, derived once."""
    sp = _sympy()
    M1, M2, L1, L2, G = (sp.Symbol(k, positive=True) for k in _NAMES)
    t = sp.Symbol("t")
    th1, th2 = sp.Function("theta1")(t), sp.Function("theta2")(t)
    x1, z1 = L1 * sp.sin(th1), L1 * sp.cos(th1)
    x2, z2 = x1 + L2 * sp.sin(th1 + th2), z1 + L2 * sp.cos(th1 + th2)
    num = sum(m * (x * (sp.diff(z, t, 2) + G) - z * sp.diff(x, t, 2))
              for m, x, z in ((M1, x1, z1), (M2, x2, z2)))
    den = sum(m * (sp.diff(z, t, 2) + G) for m, z in ((M1, z1), (M2, z2)))
    q1, q2, w1, w2, a1, a2 = sp.symbols("q1 q2 w1 w2 a1 a2")
    subs = {sp.Derivative(th1, (t, 2)): a1, sp.Derivative(th2, (t, 2)): a2,
            sp.Derivative(th1, t): w1, sp.Derivative(th2, t): w2}
    p = (num / den).subs(subs).subs({th1: q1, th2: q2})
    rest = {q1: 0, q2: 0, w1: 0, w2: 0, a1: 0, a2: 0}

    def at_rest(var):
        return sp.simplify(sp.diff(p, var).subs(rest))

    return (at_rest(q1), at_rest(q2), at_rest(a1), at_rest(a2), (at_rest(w1), at_rest(w2)))


def symbolic_two_mass_coefficients(m1: Any = None, m2: Any = None, l1: Any = None,
                                   l2: Any = None, g: Any = None) -> dict[str, Any]:
    """c1, c2, d1, d2 of eq. (8), by linearising the exact ZMP of the two point masses.

    p = Σ m_i (x_i (z̈_i + g) − z_i ẍ_i) / Σ m_i (z̈_i + g), with m1 at the tip of link 1
    (angle θ1 from vertical) and m2 at the tip of link 2 (angle θ2 relative to link 1), is
    differentiated at rest: c_j = ∂p/∂θ_j, d_j = ∂p/∂θ̈_j. Arguments left None are positive
    sympy symbols. This derivation does not use :mod:`zmp_balance.control.model`.
    """
    sp = _sympy()
    given = dict(zip(_NAMES, (m1, m2, l1, l2, g), strict=True))
    general = {k: sp.Symbol(k, positive=True) for k in _NAMES}
    syms = {k: (general[k] if v is None else _as_sympy(v)) for k, v in given.items()}
    values = {general[k]: syms[k] for k in _NAMES if given[k] is not None}
    c1, c2, d1, d2, velocity = _general_coefficients()

    def put(expr):
        return sp.simplify(expr.subs(values)) if values else expr

    return {"c1": put(c1), "c2": put(c2), "d1": put(d1), "d2": put(d2),
            "velocity_terms": [put(v) for v in velocity], "symbols": syms}


@dataclass(frozen=True)
class SmithMcMillanForm:
    """Smith–McMillan form [ε(s)/ψ(s), 0, ...] of a 1×m rational row (ε, ψ monic, coprime).

    ``epsilon``, ``psi``: sympy expressions in ``s``; ``matrix``: the 1×m sympy Matrix;
    ``zeros``: roots of ε (sympy expressions), the finite transmission zeros; ``text``: readable.
    ``rank``: normal rank (0 when every entry is identically zero).
    """

    epsilon: Any
    psi: Any
    matrix: Any
    zeros: tuple[Any, ...]
    rank: int
    text: str

    def numeric_zeros(self) -> np.ndarray:
        """The zeros as a numpy complex array (needs numeric parameters)."""
        return _sorted(np.array([complex(z.evalf()) for z in self.zeros], dtype=complex))


def _smith_mcmillan_row(entries: list[Any], s: Any) -> SmithMcMillanForm:
    sp = _sympy()
    entries = [sp.together(sp.sympify(e)) for e in entries]
    denominator = sp.Integer(1)
    for e in entries:
        denominator = sp.lcm(denominator, sp.fraction(e)[1])
    numerators = [sp.expand(sp.cancel(e * denominator)) for e in entries]
    width = len(entries)
    if all(n == 0 for n in numerators):
        return SmithMcMillanForm(sp.Integer(0), sp.Integer(1), sp.zeros(1, width), (), 0,
                                 "[" + ", ".join(["0"] * width) + "] (normal rank 0)")
    common = sp.Integer(0)
    for n in numerators:
        common = sp.gcd(common, n)
    ratio = sp.cancel(common / denominator)
    eps, psi = sp.fraction(ratio)
    eps_poly, psi_poly = sp.Poly(eps, s), sp.Poly(psi, s)
    eps_m = eps_poly.monic().as_expr()
    psi_m = psi_poly.monic().as_expr()
    roots = tuple(sp.roots(sp.Poly(eps_m, s), multiple=True)) if eps_poly.degree() > 0 else ()
    entry = eps_m / psi_m
    matrix = sp.Matrix([[entry] + [0] * (width - 1)])
    top = _show(eps_m) if eps_poly.degree() <= 0 else f"({_show(eps_m)})"
    bottom = _show(psi_m) if len(sp.Add.make_args(psi_m)) == 1 else f"({_show(psi_m)})"
    shown = top if psi_m == 1 else f"{top}/{bottom}"
    text = "[" + ", ".join([shown] + ["0"] * (width - 1)) + "]"
    if roots:
        text += ", zeros " + ", ".join(_show_root(r) for r in roots)
    else:
        text += ", no finite zeros"
    return SmithMcMillanForm(eps_m, psi_m, matrix, roots, 1, text)


def _show(expr: Any) -> str:
    sp = _sympy()
    return sp.sstr(expr, order="grlex").replace("**", "^")


def _show_root(root: Any) -> str:
    text = _show(root)
    if not root.free_symbols:
        value = complex(root.evalf())
        number = f"{value.real:.6g}" if abs(value.imag) < 1e-12 else f"{value:.6g}"
        if number != text:
            text += f" = {number}"
    return text


def smith_mcmillan_two_mass(m1: Any = None, m2: Any = None, l1: Any = None, l2: Any = None,
                            g: Any = None) -> SmithMcMillanForm:
    """Smith–McMillan form of eq. (8) for the two-mass plant, symbolically.

    Each argument is a number (converted to an exact rational), a sympy expression, or None
    (a positive symbol). The plant is built from :func:`symbolic_two_mass_coefficients`.
    """
    sp = _sympy()
    co = symbolic_two_mass_coefficients(m1, m2, l1, l2, g)
    s = sp.Symbol("s")
    row = [(co["d1"] * s**2 + co["c1"]) / s**2, (co["d2"] * s**2 + co["c2"]) / s**2]
    return _smith_mcmillan_row(row, s)


def smith_mcmillan_one_mass(length: Any = None, g: Any = None) -> SmithMcMillanForm:
    """Smith–McMillan form of eq. (5), P(s) = (g l − l² s²)/(g s²): zeros ±√(g/l)."""
    sp = _sympy()
    ell = sp.Symbol("l", positive=True) if length is None else _as_sympy(length)
    grav = sp.Symbol("g", positive=True) if g is None else _as_sympy(g)
    s = sp.Symbol("s")
    return _smith_mcmillan_row([(grav * ell - ell**2 * s**2) / (grav * s**2)], s)


def common_root_condition() -> Any:
    """Factored resultant of n1 = d1 s² + c1 and n2 = d2 s² + c2 in s (symbolic parameters).

    n1 and n2 share a root iff it vanishes; it factors as a positive constant times
    (m1 l1 l2)² (up to positive factors), so only l2 = 0 gives a common root.
    """
    sp = _sympy()
    co = symbolic_two_mass_coefficients()
    s = sp.Symbol("s")
    n1 = sp.fraction(sp.together(co["d1"] * s**2 + co["c1"]))[0]
    n2 = sp.fraction(sp.together(co["d2"] * s**2 + co["c2"]))[0]
    return sp.factor(sp.resultant(n1, n2, s))


@dataclass(frozen=True)
class ZeroCase:
    """One row of eq. (9)'s table: the paper's δ against the Smith–McMillan entry we derive.

    ``example``: the numeric parameters used for the numeric check; ``numeric_zeros``: the
    transmission zeros of :func:`zmp_balance.control.model.two_mass_model` at them.
    """

    case: str
    paper_delta: str
    ours: str
    paper_correct: bool
    note: str
    example: dict[str, float]
    numeric_zeros: tuple[complex, ...]


# The paper's eq. (9) table as printed: (display text, the same as a sympy expression).
_PAPER_DELTAS = {
    ("ne", "ne"): ("1/((m1+m2) g)", "1/((m1+m2)*g)"),
    ("ne", "zero"): ("((m1+m2) g l1 - m1 l1^2 s^2)/((m1+m2) g)",
                     "((m1+m2)*g*l1 - m1*l1**2*s**2)/((m1+m2)*g)"),
    ("eq", "ne"): ("1/(2g)", "1/(2*g)"),
    ("eq", "zero"): ("(g l1 - l1^2 s^2)/g", "(g*l1 - l1**2*s**2)/g"),
}


def zero_case_table(m1: float = 30.0, m2: float = 40.0, l1: float = 1.0, l2: float = 0.5,
                    g: float = 9.81) -> list[ZeroCase]:
    """The four cases of eq. (9) (m1 ≠ m2 or m1 = m2; l2 ≠ 0 or l2 = 0).

    Symbolic entries use symbols under the case's constraint (m2 := m1, l2 := 0); the numeric
    check uses (m1, m2, l1, l2, g), with m2 := m1 and/or l2 := 0 as the case demands.
    """
    from zmp_balance.control.model import RobotParameters, two_mass_model

    sp = _sympy()
    M1, L1, G = (sp.Symbol(k, positive=True) for k in ("m1", "l1", "g"))
    s = sp.Symbol("s")
    rows = []
    for mass_case in ("ne", "eq"):
        for length_case in ("ne", "zero"):
            form = smith_mcmillan_two_mass(None, M1 if mass_case == "eq" else None, None,
                                           0 if length_case == "zero" else None, None)
            label = (("m1 != m2" if mass_case == "ne" else "m1 = m2") + ", "
                     + ("l2 != 0" if length_case == "ne" else "l2 = 0"))
            paper_text, paper_code = _PAPER_DELTAS[(mass_case, length_case)]
            paper_expr = sp.sympify(paper_code,
                                    locals={"m1": M1, "m2": sp.Symbol("m2", positive=True),
                                            "l1": L1, "g": G, "s": s})
            if mass_case == "eq":
                paper_expr = paper_expr.subs(sp.Symbol("m2", positive=True), M1)
            # Up to a nonzero constant (unimodular scaling), the paper's δ must equal ε.
            quotient = sp.simplify(paper_expr / form.epsilon)
            correct = bool(quotient.free_symbols.isdisjoint({s})) and quotient != 0
            if length_case == "ne":
                note = ("delta is an un-normalised constant: epsilon = 1, no finite zeros "
                        "(the m1 = m2 split is irrelevant)")
                if mass_case == "eq":
                    note += "; row 1 with m2 = m1 would give 1/(2 m1 g), not 1/(2g)"
            elif correct:
                note = "correct up to normalisation: zeros +-sqrt(g/l1)"
            else:
                note = ("wrong: with l2 = 0, m2 sits on m1, so (m1+m2) l1^2 belongs where "
                        "m1 l1^2 is printed; zeros +-sqrt(g/l1) for any m1, m2")
            example = {"m1": m1, "m2": m1 if mass_case == "eq" else m2, "l1": l1,
                       "l2": 0.0 if length_case == "zero" else l2, "g": g}
            numeric = transmission_zeros(two_mass_model(RobotParameters(**example)))
            rows.append(ZeroCase(label, paper_text, form.text, correct, note,
                                 example, tuple(complex(z) for z in numeric)))
    return rows
