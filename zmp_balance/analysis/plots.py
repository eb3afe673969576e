"""Figures of the paper, redrawn: Fig. 5 (waterbed bound), Fig. 7 (step response), |S(jω)|.

matplotlib is imported only when a figure is drawn, and only through ``matplotlib.figure.Figure``
with the Agg canvas: no pyplot, no display, no global state, safe in a headless process.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from zmp_balance.analysis.simulation import SimulationResult, StepMetrics, format_settling
from zmp_balance.control.design import LqDesign

__all__ = ["metrics_caption", "plot_head_to_head", "plot_sensitivity", "plot_step_response",
           "plot_waterbed"]


def metrics_caption(m: StepMetrics) -> str:
    """The figures printed on Fig. 7 (d): rise, settling (or ``not settled``), undershoot."""
    settling = format_settling(m.settling_time, 2)
    return (f"rise {m.rise_time:.2f} s, settling "
            f"{settling + ' s' if m.settling_time is not None else settling}\n"
            f"undershoot {m.undershoot * 1000:.1f} mm")


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"plot file '{path}': must end in .png")
    if not path.parent.exists():
        raise FileNotFoundError(f"plot file '{path}': directory '{path.parent}' does not exist")
    fig.savefig(path, dpi=120)
    return path


def plot_waterbed(path: str | Path, levels_db: Sequence[float] = (-0.5, -1.0, -2.0, -3.0, -6.0),
                  length: float = 1.0, g: float = 9.81,
                  omega_range: tuple[float, float] = (0.1, 100.0),
                  mark: tuple[float, float] | None = (10.0, -1.0)) -> Path:
    """Fig. 5: lower bound of ‖S‖∞ [dB] against ω_max, one curve per band level (eq. 6).

    ``mark``: (ω_max, band level) to annotate, by default the paper's check (10 rad/s, −1 dB).
    """
    from zmp_balance.analysis.waterbed import waterbed_lower_bound_db

    omegas = np.geomspace(*omega_range, 400)
    fig = _figure(7.0, 4.6)
    ax = fig.add_subplot()
    for level in levels_db:
        bound = [waterbed_lower_bound_db(w, level, length, g) for w in omegas]
        ax.semilogx(omegas, bound, label=f"band peak {level:g} dB")
    q = math.sqrt(g / length)
    ax.axvline(q, color="0.5", linestyle=":", linewidth=1.0)
    ax.annotate(f"RHP zero √(g/l) = {q:.2f} rad/s", (q, 0.97), xycoords=("data", "axes fraction"),
                rotation=90, va="top", ha="right", fontsize=8, color="0.35")
    if mark is not None:
        w, level = mark
        value = waterbed_lower_bound_db(w, level, length, g)
        ax.plot([w], [value], "ko")
        ax.annotate(f"ω_max = {w:g} rad/s, {level:g} dB → ‖S‖∞ ≥ {value:.2f} dB", (w, value),
                    xytext=(-12, 18), textcoords="offset points", ha="right", fontsize=9,
                    arrowprops={"arrowstyle": "->", "color": "k"})
    ax.set_ylim(0.0, 40.0)
    ax.set_xlim(*omega_range)
    ax.set_xlabel("ω_max: end of the band where |S| ≤ band peak [rad/s]")
    ax.set_ylabel("lower bound of ‖S‖∞ [dB]")
    ax.set_title(f"Fig. 5: waterbed bound, one-mass model (l = {length:g} m, g = {g:g} m/s²)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left")
    return _save(fig, path)


def plot_step_response(result: SimulationResult, path: str | Path, title: str | None = None
                       ) -> Path:
    """Fig. 7 (a)–(d): link angles, angular velocities, inputs, ZMP against its reference."""
    fig = _figure(10.0, 7.0)
    axes = fig.subplots(2, 2, sharex=True)
    t = result.t
    if result.n_joints == 2:
        labels = (("θ1 (ankle)", "θ2 (waist)"), ("dθ1/dt", "dθ2/dt"), ("u1 = θ̈1", "u2 = θ̈2"))
    else:
        labels = (("θ",), ("dθ/dt",), ("u = θ̈",))
    panels = (
        (axes[0, 0], result.theta, "(a) link angles", "angle [rad]"),
        (axes[0, 1], result.dtheta, "(b) angular velocities", "angular velocity [rad/s]"),
        (axes[1, 0], result.u, "(c) inputs", "angular acceleration [rad/s²]"),
    )
    for (ax, data, heading, ylabel), names in zip(panels, labels, strict=True):
        for j, name in enumerate(names):
            ax.plot(t, data[:, j], label=name)
        ax.set_title(heading)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
    ax = axes[1, 1]
    ax.plot(t, result.p_ref, "k--", linewidth=1.0, label="p_ref")
    ax.plot(t, result.p, label="p (ZMP)")
    ax.set_title("(d) ZMP")
    ax.set_ylabel("ZMP x [m]")
    ax.grid(True, alpha=0.3)
    if result.metrics is not None:
        m = result.metrics
        ax.text(0.98, 0.05, metrics_caption(m),
                transform=ax.transAxes, ha="right", va="bottom", fontsize=9,
                bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.8"})
    ax.legend(loc="center right")
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "Fig. 7: step response of the two-mass ZMP servo")
    return _save(fig, path)


def plot_sensitivity(designs: Sequence[tuple[str, LqDesign]], path: str | Path,
                     zero: float | None = None,
                     omega_range: tuple[float, float] = (0.01, 100.0)) -> Path:
    """|S(jω)| [dB] of continuous designs (loop broken at the ZMP error), optional zero mark."""
    from zmp_balance.analysis.waterbed import sensitivity

    omegas = np.geomspace(*omega_range, 1500)
    fig = _figure(7.0, 4.4)
    ax = fig.add_subplot()
    for label, design in designs:
        ax.semilogx(omegas, 20.0 * np.log10(np.abs(sensitivity(design, omegas))), label=label)
    ax.axhline(0.0, color="k", linewidth=0.8)
    if zero is not None:
        ax.axvline(zero, color="0.5", linestyle=":", linewidth=1.0)
        ax.annotate(f"one-mass RHP zero {zero:.2f} rad/s", (zero, 0.32),
                    xycoords=("data", "axes fraction"), rotation=90, ha="right", va="bottom",
                    fontsize=8, color="0.35")
    ax.set_xlim(*omega_range)
    ax.set_ylim(-60.0, 10.0)
    ax.set_xlabel("frequency ω [rad/s]")
    ax.set_ylabel("|S(jω)| [dB]")
    ax.set_title("Sensitivity S = 1 − T (p_ref → p_ref − p), loop broken at the ZMP error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower right")
    return _save(fig, path)


def plot_head_to_head(results: Sequence[tuple[str, SimulationResult]], path: str | Path,
                      title: str = "Same LQ servo, same 0.1 m ZMP step") -> Path:
    """ZMP step responses of several loops on one axis, with a zoom on the first second."""
    fig = _figure(10.0, 4.2)
    full, zoom = fig.subplots(1, 2)
    for label, result in results:
        full.plot(result.t, result.p, label=label)
        early = result.t <= 1.0
        zoom.plot(result.t[early], result.p[early] * 1000.0, label=label)
    reference = results[0][1]
    full.plot(reference.t, reference.p_ref, "k--", linewidth=1.0, label="p_ref")
    zoom.axhline(0.0, color="k", linewidth=0.8)
    deepest = max(float(np.max(-r.p[r.t <= 1.0])) for _, r in results)
    if deepest > 0.0:
        zoom.set_ylim(-1.5 * deepest * 1000.0, 1.5 * deepest * 1000.0)
    full.set_xlabel("time [s]")
    full.set_ylabel("ZMP x [m]")
    full.set_title("ZMP")
    zoom.set_xlabel("time [s]")
    zoom.set_ylabel("ZMP x [mm]")
    zoom.set_title("first second: opposite-direction transient")
    for ax in (full, zoom):
        ax.grid(True, alpha=0.3)
    full.legend(loc="lower right", fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)
