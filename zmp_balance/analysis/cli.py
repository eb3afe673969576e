"""``zmp_analysis``: design, simulate and check the paper's claims from the command line.

Subcommands (each takes ``--json``: one JSON object on stdout and nothing else):

    design    [--params FILE] [--rate HZ] [--rates 100,200,500,1000]
    simulate  [--params FILE] [--step M] [--duration S] [--plant linear|nonlinear] [--rate HZ]
              [--reference step|ramp|sine] [--plot FILE.png]
    zeros     --model one-mass|two-mass [--m1 --m2 --l1 --l2 --length --g] | --table
    waterbed  --omega-max W --s-band-db DB --length L [--g] [--plot FILE.png]
    sensitivity [--params FILE] [--plot FILE.png]
    compare   [--params FILE] [--plot FILE.png]
    fit       --model FILE (URDF or MJCF) --ankle JOINT[,JOINT] --waist JOINT[,JOINT]
              [--lateral-ankle J[,J] --lateral-waist J[,J]] [--stance single|double]
              [--foot left|right|BODY | --feet BODY[,BODY]] [--posture J=ANGLE,...]
              [--keyframe NAME] [--sole PATTERN,...]
    identify  --input FILE.mcap|FILE.csv --interface position|velocity [--joints J,J,...]
              [--command-topic TOPIC] [--params FILE] [--setpoint linear|hold]

``--params FILE`` reads the controller's ROS 2 parameter YAML (``controller: ros__parameters:``
or ``/**:``). Bad input (missing file, unknown key, bad value, bad argument) exits with status 2
and one line on stderr. Arguments that size a computation have bounds, each with its reason in
the error: ``--rate`` and every ``--rates`` entry 1 to 2000 Hz, at most 20 ``--rates``,
``--duration`` 0.001 to 600 s, ``--omega-max`` up to π × 2000 rad/s; the model's masses
1 g to 10 t, lengths 1 mm to 100 m (``--l2`` from 0), ``--g`` 0.1 to 100 m/s².
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

import numpy as np

from zmp_balance.config.schema import SCHEMA_BY_NAME

__all__ = ["main"]

PROG = "zmp_analysis"


class UsageError(Exception):
    """A bad command line; reported as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (exit status 2), no usage dump."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")


# --------------------------------------------------------------------------------------------
# Helpers


def _finite(value: Any) -> Any:
    """JSON-safe copy: nan/inf become null, numpy scalars and arrays become Python values."""
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if isinstance(value, np.ndarray):
        return _finite(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _complex_list(values: Any) -> list[list[float]]:
    return [[float(np.real(v)), float(np.imag(v))] for v in np.atleast_1d(values)]


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be finite")
    return value


# Bounds of the arguments that size a computation, each with what a real loop or the memory
# can honour. Without them --duration 1e9 asked numpy for 1e12 samples (MemoryError traceback).
_CONTROL_RATE = SCHEMA_BY_NAME["control_rate_hz"]
RATE_BOUNDS_HZ = (1.0, float(_CONTROL_RATE.max_value))  # type: ignore[arg-type]
RATE_WHY = ("below 1 Hz one control period outlasts the whole step response (closed-loop poles "
            "at 1-3 rad/s)",
            _CONTROL_RATE.max_reason + " (the controller's control_rate_hz bound)")
DURATION_BOUNDS_S = (1e-3, 600.0)
DURATION_WHY = ("the output grid is 1 ms",
                "600 s is 6e5 samples on the 1 ms grid (1.2e6 at 2 kHz, about 100 MB) and a ZMP "
                "step settles within seconds")
MAX_RATES = 20
RATES_WHY = "each rate costs a design and two 10 s simulations (about a second each)"
OMEGA_MAX_BOUND = math.pi * RATE_BOUNDS_HZ[1]
OMEGA_WHY = ("", "no sampled loop shapes |S| above its Nyquist frequency, pi x 2 kHz for the "
                 "fastest control loop")


def _bounded_float(low: float, high: float, unit: str, why: tuple[str, str],
                   low_open: bool = False):
    """argparse type: a finite number in [low, high] (or (low, high] if ``low_open``); the
    error names the value, the bound it breaks and why that bound is there (``why``: the
    reasons for the low and the high bound)."""

    def parse(text: str) -> float:
        value = _finite_float(text)
        if value > high:
            raise argparse.ArgumentTypeError(f"{text!r} is above the bound {high:g} {unit}: "
                                             f"{why[1]}")
        if value < low or (low_open and value == low):
            reason = f": {why[0]}" if why[0] else ""
            raise argparse.ArgumentTypeError(
                f"{text!r} must be {'>' if low_open else '>='} {low:g} {unit}{reason}")
        return value

    parse.__name__ = "number"
    return parse


# The model's sizes (zeros, waterbed): outside these, l², g l or √(g/l) leave the range the
# zero computation handles (--l1 1e300 overflowed, --length 1e-300 broke slycot: tracebacks).
MASS_BOUNDS_KG = (1e-3, 1e4)
MASS_WHY = ("a point mass under 1 g is no body to balance", "10 t is beyond any walking robot")
LENGTH_BOUNDS_M = (1e-3, 100.0)
LENGTH_WHY = ("a link under 1 mm is no leg", "a link over 100 m is no robot standing on a foot")
G_BOUNDS = (0.1, 100.0)
G_WHY = ("below a small moon's gravity nothing stands on a foot",
         "10 g is beyond any robot's structure")

_rate = _bounded_float(*RATE_BOUNDS_HZ, "Hz", RATE_WHY)
_duration = _bounded_float(*DURATION_BOUNDS_S, "s", DURATION_WHY)
_omega_max = _bounded_float(0.0, OMEGA_MAX_BOUND, "rad/s", OMEGA_WHY, low_open=True)
_mass = _bounded_float(*MASS_BOUNDS_KG, "kg", MASS_WHY)
_length = _bounded_float(*LENGTH_BOUNDS_M, "m", LENGTH_WHY)
_upper_length = _bounded_float(0.0, LENGTH_BOUNDS_M[1], "m", ("", LENGTH_WHY[1]))
_gravity = _bounded_float(*G_BOUNDS, "m/s^2", G_WHY)


def _rate_list(text: str) -> list[float]:
    parts = [part.strip() for part in text.split(",") if part.strip()]
    if len(parts) > MAX_RATES:
        raise argparse.ArgumentTypeError(f"{len(parts)} rates in {text!r}, above the bound "
                                         f"{MAX_RATES}: {RATES_WHY}")
    try:
        rates = [_rate(part) for part in parts]
    except argparse.ArgumentTypeError as error:
        raise argparse.ArgumentTypeError(f"rates: {error}") from None
    if not rates:
        raise argparse.ArgumentTypeError("rates: give a comma-separated list, e.g. 100,200,500")
    return rates


def _config(path: str | None):
    from zmp_balance.config import controller_config, load_parameter_file

    values = {} if path is None else load_parameter_file(path, "controller")
    return controller_config(values)


def _print_json(payload: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(_finite(payload), allow_nan=False) + "\n")


def _settling(value: float | None, spec: str = ".3f") -> str:
    """A settling time (or a difference of two) as text; None: the run ended unsettled."""
    from zmp_balance.analysis.simulation import NOT_SETTLED

    return NOT_SETTLED if value is None else format(value, spec)


def _fmt(value: Any, unit: str = "", digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{value:.{digits}g}{(' ' + unit) if unit else ''}"


# --------------------------------------------------------------------------------------------
# design


def _design_payload(design, rate: float | None) -> dict[str, Any]:
    from zmp_balance.control.design import INPUT_NAMES, STATE_NAMES, riccati_residual

    payload: dict[str, Any] = {
        "design": "continuous" if rate is None else "discrete",
        "rate_hz": rate,
        "K": design.K.tolist(),
        "K_rows": list(INPUT_NAMES),
        "K_columns": list(STATE_NAMES),
        "closed_loop_poles": _complex_list(design.closed_loop_poles),
        "closed_loop_poles_plane": "s" if rate is None else "z",
        "closed_loop_poles_s": _complex_list(design.poles_s),
        "existence_min_eig": design.existence_min_eig,
        "riccati_residual": riccati_residual(design),
        "stable": design.is_stable,
    }
    return payload


def _cmd_design(args: argparse.Namespace) -> dict[str, Any]:
    from zmp_balance.analysis.comparison import discretization_report
    from zmp_balance.control.design import two_mass_servo_design

    config = _config(args.params)
    plane = config.sagittal
    design = two_mass_servo_design(plane.robot, plane.weights, rate_hz=args.rate)
    payload = _design_payload(design, args.rate)
    if args.rates is not None:
        base, rows = discretization_report(plane.robot, plane.weights, args.rates)
        payload["discrete_report"] = {
            "continuous_linear": base,
            "rates": [{"rate_hz": r.rate_hz, "gain_change": r.gain_change,
                       "d_rise_time": r.d_rise, "d_settling_time": r.d_settling,
                       "d_undershoot": r.d_undershoot, "sampled_linear": r.linear,
                       "sampled_nonlinear": r.nonlinear} for r in rows],
        }
    if not args.json:
        _print_design(payload, config)
    return payload


def _print_design(payload: dict[str, Any], config) -> None:
    r = config.sagittal.robot
    kind = payload["design"]
    where = "" if kind == "continuous" else f" at {payload['rate_hz']:g} Hz (ZOH, Van Loan cost)"
    print(f"LQ servo, two-mass model (m1 {r.m1:g} kg, m2 {r.m2:g} kg, l1 {r.l1:g} m, "
          f"l2 {r.l2:g} m, g {r.g:g} m/s^2), {kind} design{where}")
    print("u = -K x, x = [theta1, theta2, dtheta1, dtheta2, z, v]")
    for name, row in zip(("u1", "u2"), payload["K"], strict=True):
        print(f"  {name}: " + " ".join(f"{v:10.4f}" for v in row))
    plane = payload["closed_loop_poles_plane"]
    print(f"closed-loop poles ({plane}-plane):")
    for (re, im), (sre, sim) in zip(payload["closed_loop_poles"], payload["closed_loop_poles_s"],
                                    strict=True):
        extra = "" if plane == "s" else f"   (s: {sre:.4f} {sim:+.4f}j)"
        print(f"  {re:.6f} {im:+.6f}j{extra}")
    print(f"eq. (12) smallest eigenvalue of Q - S R^-1 S^T: {payload['existence_min_eig']:.4g}")
    print(f"Riccati residual (relative): {payload['riccati_residual']:.2e}")
    report = payload.get("discrete_report")
    if report:
        base = report["continuous_linear"]
        print(f"\nsampled designs against the continuous one (0.1 m step; continuous, linear: "
              f"rise {base['rise_time']:.3f} s, settling {_settling(base['settling_time'])}"
              f"{' s' if base['settling_time'] is not None else ''}, "
              f"undershoot {base['undershoot'] * 1000:.2f} mm)")
        print(f"{'rate Hz':>8} {'|dK|/|K|':>9} {'d rise s':>9} {'d settle s':>10} "
              f"{'d under mm':>10} | nonlinear: {'rise s':>7} {'settle s':>8} {'under mm':>8}")
        for row in report["rates"]:
            nl = row["sampled_nonlinear"]
            print(f"{row['rate_hz']:8g} {row['gain_change']:9.4f} {row['d_rise_time']:+9.3f} "
                  f"{_settling(row['d_settling_time'], '+.3f'):>10} "
                  f"{row['d_undershoot'] * 1000:+10.4f} | "
                  f"{'':10} {nl['rise_time']:7.3f} {_settling(nl['settling_time']):>8} "
                  f"{nl['undershoot'] * 1000:8.2f}")


# --------------------------------------------------------------------------------------------
# simulate


def _cmd_simulate(args: argparse.Namespace) -> dict[str, Any]:
    from zmp_balance.analysis.comparison import input_reversal_time, physics_rate_for
    from zmp_balance.analysis.simulation import Reference, simulate_linear, simulate_sampled
    from zmp_balance.control.design import two_mass_servo_design

    config = _config(args.params)
    if args.step == 0.0 and args.reference == "step":
        raise ValueError("step = 0: a step reference needs a non-zero --step in m")
    reference = Reference(args.reference, args.step)
    rate = args.rate
    if args.plant == "nonlinear" and rate is None:
        rate = config.control_rate_hz
    plane = config.sagittal
    if rate is None:
        design = two_mass_servo_design(plane.robot, plane.weights)
        result = simulate_linear(design, reference, duration=args.duration)
        controller = "continuous"
    else:
        design = two_mass_servo_design(plane.robot, plane.weights, rate_hz=rate)
        result = simulate_sampled(design, plane.robot, reference, duration=args.duration,
                                  rate_hz=rate, physics_rate_hz=physics_rate_for(rate),
                                  zmp_model=args.plant, limits=plane.acceleration_limits)
        controller = f"discrete at {rate:g} Hz"
    payload: dict[str, Any] = {"plant": args.plant, "controller": controller,
                               "rate_hz": rate, "reference": args.reference,
                               "step": args.step, "duration": args.duration}
    if result.metrics is not None:
        payload.update(result.metrics.as_dict())
        # When the ZMP is last on the wrong side of its start, and when each input first
        # reverses: the paper's Fig. 7(d) explanation, in numbers.
        wrong_side = result.t[(result.p - reference.offset) * math.copysign(1.0, args.step) < 0]
        payload["opposite_direction_until"] = float(wrong_side.max()) if wrong_side.size else 0.0
        payload["input_reversal_time"] = [input_reversal_time(result.t, result.u, j)
                                          for j in range(result.u.shape[1])]
    else:
        error = result.p_ref - result.p
        payload.update({
            "zmp_final": float(result.p[-1]), "rise_time": None, "settling_time": None,
            "undershoot": None,
            "theta1_peak": float(np.max(np.abs(result.theta[:, 0]))),
            "theta2_peak": float(np.max(np.abs(result.theta[:, 1]))),
            "u_peak": [float(x) for x in np.max(np.abs(result.u), axis=0)],
            "theta2_final": float(result.theta[-1, 1]),
            "tracking_error_max": float(np.max(np.abs(error))),
            "tracking_error_rms": float(np.sqrt(np.mean(error**2))),
        })
    if args.plot:
        from zmp_balance.analysis.plots import plot_step_response

        title = (f"Fig. 7: two-mass ZMP servo, {args.reference} {args.step:g}, {args.plant} "
                 f"plant, {controller} controller")
        payload["plot"] = str(plot_step_response(result, args.plot, title))
    if not args.json:
        unit = "m/s" if args.reference == "ramp" else "m"
        print(f"{args.reference} of {args.step:g} {unit} on the {args.plant} plant, "
              f"{controller} controller, {args.duration:g} s")
        for key, unit in (("zmp_final", "m"), ("rise_time", "s"), ("settling_time", "s"),
                          ("undershoot", "m"), ("theta1_peak", "rad"), ("theta2_peak", "rad"),
                          ("theta2_final", "rad"), ("opposite_direction_until", "s"),
                          ("tracking_error_max", "m"), ("tracking_error_rms", "m")):
            if key == "settling_time" and result.metrics is not None:
                value = payload[key]  # a step: None means it has not settled in this run
                print(f"  {key:24s} {_settling(value)}{' s' if value is not None else ''}")
            elif key in payload:
                print(f"  {key:24s} {_fmt(payload[key], unit)}")
        print(f"  {'u_peak':24s} [{_fmt(payload['u_peak'][0])}, {_fmt(payload['u_peak'][1])}] "
              f"rad/s^2")
        if "input_reversal_time" in payload:
            first, second = payload["input_reversal_time"]
            print(f"  {'input_reversal_time':24s} [{_fmt(first)}, {_fmt(second)}] s")
        if args.plot:
            print(f"  plot: {payload['plot']}")
    return payload


# --------------------------------------------------------------------------------------------
# zeros


def _cmd_zeros(args: argparse.Namespace) -> dict[str, Any]:
    from zmp_balance.analysis.zeros import (
        smith_mcmillan_one_mass,
        smith_mcmillan_two_mass,
        transmission_zeros,
        zero_case_table,
    )
    from zmp_balance.control.model import RobotParameters, one_mass_model, two_mass_model

    if args.table:
        rows = zero_case_table(g=args.g)
        payload = {"table": [{"case": r.case, "paper_delta": r.paper_delta, "ours": r.ours,
                              "paper_correct": r.paper_correct, "note": r.note,
                              "example": r.example, "zeros": _complex_list(r.numeric_zeros)}
                             for r in rows]}
        if not args.json:
            for r in rows:
                zeros = ", ".join(f"{z.real:+.4f}" for z in r.numeric_zeros) or "none"
                print(f"{r.case:18s} paper: {r.paper_delta}\n{'':18s} ours:  {r.ours}\n"
                      f"{'':18s} numeric zeros at {r.example}: {zeros}\n{'':18s} {r.note}")
        return payload
    if args.model is None:
        raise UsageError(f"{PROG} zeros: give --model one-mass|two-mass, or --table")
    if args.model == "one-mass":
        zeros = transmission_zeros(one_mass_model(args.length, args.g))
        form = smith_mcmillan_one_mass(args.length, args.g)
        parameters = {"length": args.length, "g": args.g}
    else:
        robot = RobotParameters(args.m1, args.m2, args.l1, args.l2, args.g)
        zeros = transmission_zeros(two_mass_model(robot))
        form = smith_mcmillan_two_mass(robot.m1, robot.m2, robot.l1, robot.l2, robot.g)
        parameters = {"m1": robot.m1, "m2": robot.m2, "l1": robot.l1, "l2": robot.l2,
                      "g": robot.g}
    payload = {"model": args.model, "parameters": parameters, "zeros": _complex_list(zeros),
               "smith_mcmillan": form.text}
    if not args.json:
        shown = ", ".join(f"{z:.6g}" if abs(z.imag) > 0 else f"{z.real:.6g}"
                          for z in np.atleast_1d(zeros).astype(complex)) or "none"
        print(f"{args.model} model {parameters}")
        print(f"  finite transmission zeros: {shown}")
        print(f"  Smith-McMillan form: {form.text}")
    return payload


# --------------------------------------------------------------------------------------------
# waterbed


def _cmd_waterbed(args: argparse.Namespace) -> dict[str, Any]:
    from zmp_balance.analysis.waterbed import waterbed_exponent, waterbed_lower_bound_db

    bound = waterbed_lower_bound_db(args.omega_max, args.s_band_db, args.length, args.g)
    zero = math.sqrt(args.g / args.length)
    payload: dict[str, Any] = {
        "omega_max": args.omega_max, "s_band_db": args.s_band_db, "length": args.length,
        "g": args.g, "zero": zero, "exponent": waterbed_exponent(args.omega_max, zero),
        "s_inf_lower_bound_db": bound,
    }
    if args.plot:
        from zmp_balance.analysis.plots import plot_waterbed

        payload["plot"] = str(plot_waterbed(args.plot, length=args.length, g=args.g,
                                            mark=(args.omega_max, args.s_band_db)))
    if not args.json:
        print(f"one-mass model, l = {args.length:g} m: RHP zero sqrt(g/l) = {zero:.4f} rad/s")
        print(f"|S| <= {args.s_band_db:g} dB on [0, {args.omega_max:g}] rad/s  =>  "
              f"||S||inf >= {bound:.3f} dB  (exponent {payload['exponent']:.4f})")
        if args.plot:
            print(f"plot: {payload['plot']}")
    return payload


# --------------------------------------------------------------------------------------------
# sensitivity


def _cmd_sensitivity(args: argparse.Namespace) -> dict[str, Any]:
    from zmp_balance.analysis.comparison import closed_loop_rhp_zeros
    from zmp_balance.analysis.waterbed import (
        band_edge,
        poisson_integral,
        sensitivity,
        sensitivity_peak,
        waterbed_lower_bound_db,
    )
    from zmp_balance.control.design import one_mass_servo_design, two_mass_servo_design

    config = _config(args.params)
    robot, w = config.sagittal.robot, config.sagittal.weights
    q = math.sqrt(robot.g / robot.l1)
    q_tilde = np.diag(w.Q_tilde)
    designs = {
        "one-mass": one_mass_servo_design(robot.l1, robot.g, W=w.W,
                                          q_tilde=(q_tilde[0], q_tilde[2], q_tilde[4]),
                                          r_tilde=float(w.R_tilde[0, 0])),
        "two-mass": two_mass_servo_design(robot, w),
    }
    loops = {}
    for name, design in designs.items():
        peak = sensitivity_peak(design)
        edge = band_edge(design)
        omega_max = 0.5 * edge
        band = float(np.max(np.abs(sensitivity(design, np.linspace(0.0, omega_max, 2001)))))
        band_db = 20.0 * math.log10(band)
        integral, rhs = poisson_integral(design, q)
        loops[name] = {
            "s_inf": peak.peak, "s_inf_db": peak.peak_db, "omega_peak": peak.omega,
            "band_edge": edge, "omega_max": omega_max, "band_peak_db": band_db,
            "waterbed_bound_db": waterbed_lower_bound_db(omega_max, band_db, robot.l1, robot.g),
            "poisson_integral": integral, "poisson_rhs": rhs,
            "closed_loop_rhp_zeros": list(closed_loop_rhp_zeros(design)),
        }
    payload: dict[str, Any] = {"zero": q, "loops": loops,
                               "note": "S = 1 - T, T: p_ref -> p; loop broken at e = p_ref - p"}
    if args.plot:
        from zmp_balance.analysis.comparison import direct_term_weights
        from zmp_balance.analysis.plots import plot_sensitivity
        from zmp_balance.control.design import LqWeights

        fast = direct_term_weights(robot, LqWeights(W=1000.0, Q_tilde=[1, 1, 0.01, 0.01, 5e4, 1],
                                                    R_tilde=[1.0, 0.01]), 1e5)
        payload["plot"] = str(plot_sensitivity(
            [("one-mass LQ servo", designs["one-mass"]),
             ("two-mass LQ servo (paper's weights)", designs["two-mass"]),
             ("two-mass, qz=5e4, rho=1e5 (direct term penalised)",
              two_mass_servo_design(robot, fast))], args.plot, zero=q))
    if not args.json:
        print(f"S = 1 - T (T: p_ref -> p), loop broken at the ZMP error; one-mass zero "
              f"sqrt(g/l1) = {q:.4f} rad/s")
        for name, loop in loops.items():
            print(f"{name}: ||S||inf = {loop['s_inf_db']:.3f} dB at {loop['omega_peak']:.3f} "
                  f"rad/s; |S| < 1 below {loop['band_edge']:.3f} rad/s")
            print(f"  band [0, {loop['omega_max']:.3f}] peak {loop['band_peak_db']:.3f} dB -> "
                  f"waterbed bound {loop['waterbed_bound_db']:.3f} dB; Poisson integral at q: "
                  f"{loop['poisson_integral']:.3g} (pi log|S_ap(q)^-1| = {loop['poisson_rhs']:.3g})"
                  f"; real RHP zeros of T: "
                  f"{', '.join(f'{z:.4f}' for z in loop['closed_loop_rhp_zeros']) or 'none'}")
        if args.plot:
            print(f"plot: {payload['plot']}")
    return payload


# --------------------------------------------------------------------------------------------
# compare


def _cmd_compare(args: argparse.Namespace) -> dict[str, Any]:
    from zmp_balance.analysis.comparison import head_to_head

    config = _config(args.params)
    rows = head_to_head(config.sagittal.robot)
    payload: dict[str, Any] = {
        "step": 0.1, "zero": math.sqrt(config.sagittal.robot.g / config.sagittal.robot.l1),
        "rows": [row.as_dict() for row in rows],
        "note": ("bound_one_mass = (1 - 0.02) * 0.1 / (exp(q t_s) - 1): least undershoot of any "
                 "one-mass loop settling (2 %) by t_s; binds the one-mass rows only"),
    }
    if args.plot:
        payload["plot"] = str(_compare_plot(config, args.plot))
    if not args.json:
        print("Same LQ servo, same 0.1 m step (linear models, continuous controllers). "
              "bound: least undershoot ANY one-mass loop settling as fast must show.")
        print(f"{'model':9} {'tuning':18} {'undershoot mm':>13} {'rise s':>7} {'settle s':>8} "
              f"{'bound mm':>9} {'us/bound':>9} {'theta2 pk':>9} {'RHP zeros of T':>15}")
        for r in rows:
            zeros = ", ".join(f"{z:.3f}" for z in r.rhp_zeros) or "none"
            print(f"{r.model:9} {r.tuning:18} {r.undershoot * 1000:13.3f} "
                  f"{_fmt(r.rise_time):>7} {_settling(r.settling_time):>8} "
                  f"{r.bound_one_mass * 1000:9.4f} "
                  f"{r.bound_ratio:9.3g} {r.theta2_peak:9.3f} {zeros:>15}")
        if args.plot:
            print(f"plot: {payload['plot']}")
    return payload


def _compare_plot(config, path: str):
    from zmp_balance.analysis.comparison import direct_term_weights
    from zmp_balance.analysis.plots import plot_head_to_head
    from zmp_balance.analysis.simulation import simulate_linear
    from zmp_balance.control.design import LqWeights, one_mass_servo_design, two_mass_servo_design

    robot = config.sagittal.robot
    fast = LqWeights(W=1000.0, Q_tilde=[1.0, 1.0, 0.01, 0.01, 5e4, 1.0], R_tilde=[1.0, 0.01])
    loops = [
        ("one-mass, W=1000, qz=5000", one_mass_servo_design(robot.l1, robot.g)),
        ("one-mass, W=1000, qz=5e4", one_mass_servo_design(robot.l1, robot.g,
                                                           q_tilde=(1.0, 0.01, 5e4))),
        ("two-mass, paper's weights", two_mass_servo_design(robot, LqWeights())),
        ("two-mass, qz=5e4, rho=1e5", two_mass_servo_design(
            robot, direct_term_weights(robot, fast, 1e5))),
    ]
    return plot_head_to_head([(label, simulate_linear(d)) for label, d in loops], path)


def _cmd_fit(args) -> dict:
    import shlex

    from zmp_balance.analysis.fit import fit_model, parameter_yaml, parse_posture

    posture = parse_posture(args.posture) if args.posture else None
    fit = fit_model(args.model, args.ankle, args.waist, args.lateral_ankle, args.lateral_waist,
                    stance=args.stance, foot=args.foot, feet=args.feet, posture=posture,
                    keyframe=args.keyframe, sole=",".join(args.sole) if args.sole else None)
    payload = fit.as_dict()
    if not args.json:
        words = ["zmp_analysis fit", f"--model {shlex.quote(args.model)}",
                 f"--ankle {shlex.quote(args.ankle)}", f"--waist {shlex.quote(args.waist)}"]
        for option, value in (("--lateral-ankle", args.lateral_ankle),
                              ("--lateral-waist", args.lateral_waist),
                              ("--stance", args.stance), ("--foot", args.foot),
                              ("--feet", args.feet), ("--keyframe", args.keyframe)):
            if value is not None:
                words.append(f"{option} {shlex.quote(value)}")
        for option, values in (("--posture", args.posture), ("--sole", args.sole)):
            words += [f"{option} {shlex.quote(v)}" for v in values or ()]
        sys.stdout.write(parameter_yaml(fit, " ".join(words)))
        for warning in fit.all_warnings:
            sys.stderr.write(f"{PROG} fit: warning: {warning}\n")
    return payload


# --------------------------------------------------------------------------------------------
# identify


def _joint_list(text: str) -> tuple[str, ...]:
    names = tuple(part.strip() for part in text.split(","))
    if not names or not all(names):
        raise argparse.ArgumentTypeError(f"{text!r}: give joint names separated by commas, "
                                         f"e.g. ankle_pitch,waist_pitch")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"{text!r}: a joint is named twice")
    return names


def _model_joints(args: argparse.Namespace) -> tuple[tuple[str, ...] | None, dict[str, str]]:
    """The commanded joints (None: from the recording) and which drive the model's ankle and
    waist: from --params (every plane's theta1 group: ankle, theta2 group: waist), else the
    command's two entries in joint_names order [ankle, waist]."""
    if args.params is None:
        return args.joints, {}
    config = _config(args.params)
    groups: dict[str, str] = {}
    for plane in config.planes:
        for group, names in (("ankle", plane.joints.theta1.names),
                             ("waist", plane.joints.theta2.names)):
            groups.update(dict.fromkeys(names, group))
    names = args.joints if args.joints is not None else config.joint_names
    unknown = [n for n in names if n not in groups]
    if unknown:
        raise ValueError(f"--joints {','.join(names)!r}: {', '.join(unknown)} in no joint group "
                         f"of --params '{args.params}' (its joint_names: "
                         f"{', '.join(config.joint_names)})")
    return tuple(names), groups


def _cmd_identify(args: argparse.Namespace) -> dict[str, Any]:
    import shlex

    from zmp_balance.analysis.drive_log import read_drive_log
    from zmp_balance.analysis.identify import IdentificationError, identify, servo_yaml

    joints, groups = _model_joints(args)
    option = "--joints" if args.joints is not None or args.params is None else (
        f"--params '{args.params}' joint_names")
    log = read_drive_log(args.input, args.interface, joints, args.command_topic, option)
    if groups:
        model_joints = [groups[name] for name in log.names]
    elif len(log.names) == 2:
        model_joints = ["ankle", "waist"]
    else:
        raise ValueError(f"--params: not given, and the command has {len(log.names)} joints "
                         f"({', '.join(log.names)}): which drive the ankle and which the waist? "
                         f"give the controller's parameter file (joint_names, joint_groups)")
    for group in ("ankle", "waist"):
        if group not in model_joints:
            raise ValueError(f"--joints {','.join(log.names)!r}: none drives the {group} "
                             f"(servo.bandwidth_hz needs both)")
    try:
        result = identify(log, args.interface, model_joints, args.setpoint)
    except IdentificationError as error:
        raise IdentificationError(f"--input '{args.input}': {error}") from None
    if not args.json:
        words = ["zmp_analysis identify", f"--input {shlex.quote(args.input)}",
                 f"--interface {args.interface}"]
        for option, value in (("--joints", ",".join(args.joints) if args.joints else None),
                              ("--command-topic", args.command_topic),
                              ("--params", args.params)):
            if value is not None:
                words.append(f"{option} {shlex.quote(value)}")
        if args.setpoint != "linear":
            words.append(f"--setpoint {args.setpoint}")
        sys.stdout.write(servo_yaml(result, " ".join(words)))
        for warning in result.servo.warnings:
            sys.stderr.write(f"{PROG} identify: warning: {warning}\n")
    return result.as_dict()


# --------------------------------------------------------------------------------------------
# Entry point


def _parser() -> _Parser:
    common = _Parser(add_help=False)
    common.add_argument("--json", action="store_true", default=argparse.SUPPRESS,
                        help="print one JSON object on stdout and nothing else")
    params = _Parser(add_help=False)
    params.add_argument("--params", metavar="FILE",
                        help="ROS 2 parameter YAML of the controller node")
    parser = _Parser(prog=PROG, description="ZMP balance control analysis (Napoleon, Nakaura "
                                            "and Sampei): design, simulate, check the paper.")
    parser.add_argument("--json", action="store_true", default=False,
                        help="print one JSON object on stdout and nothing else")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("design", parents=[common, params], help="LQ servo gain (eq. 10-12)")
    p.add_argument("--rate", type=_rate, metavar="HZ",
                   help="sampled (discrete) design at this control rate (1 to 2000 Hz); "
                        "default continuous")
    p.add_argument("--rates", type=_rate_list, metavar="HZ,HZ,...",
                   help="also report how gain and step response move from the continuous design "
                        "at these rates (e.g. 100,200,500,1000; at most 20, each 1 to 2000 Hz)")
    p.set_defaults(handler=_cmd_design)

    p = sub.add_parser("simulate", parents=[common, params], help="closed-loop ZMP response")
    p.add_argument("--step", type=_finite_float, default=0.1, metavar="M",
                   help="reference amplitude [m] (slope [m/s] for a ramp); default 0.1")
    p.add_argument("--duration", type=_duration, default=5.0, metavar="S",
                   help="simulated time [s], 0.001 to 600; default 5")
    p.add_argument("--plant", choices=("linear", "nonlinear"), default="linear",
                   help="linear model (eq. 7) or nonlinear ZMP of the two point masses")
    p.add_argument("--rate", type=_rate, metavar="HZ",
                   help="sampled controller (discrete design) at this rate, 1 to 2000 Hz; "
                        "default continuous for the linear plant, control_rate_hz for the "
                        "nonlinear one")
    p.add_argument("--reference", choices=("step", "ramp", "sine"), default="step")
    p.add_argument("--plot", metavar="FILE.png", help="draw Fig. 7 (a)-(d) to this PNG")
    p.set_defaults(handler=_cmd_simulate)

    p = sub.add_parser("zeros", parents=[common], help="finite zeros and Smith-McMillan form")
    p.add_argument("--model", choices=("one-mass", "two-mass"))
    p.add_argument("--table", action="store_true",
                   help="the four cases of eq. (9): the paper's delta against ours")
    p.add_argument("--m1", type=_mass, default=30.0, help="kg, default 30")
    p.add_argument("--m2", type=_mass, default=40.0, help="kg, default 40")
    p.add_argument("--l1", type=_length, default=1.0, help="m, default 1")
    p.add_argument("--l2", type=_upper_length, default=0.5, help="m (>= 0), default 0.5")
    p.add_argument("--length", type=_length, default=1.0,
                   help="one-mass pendulum length l [m], default 1")
    p.add_argument("--g", type=_gravity, default=9.81, help="m/s^2, default 9.81")
    p.set_defaults(handler=_cmd_zeros)

    p = sub.add_parser("waterbed", parents=[common], help="lower bound of ||S||inf (eq. 6)")
    p.add_argument("--omega-max", type=_omega_max, required=True, metavar="W",
                   help="end of the band [rad/s], at most pi x 2000")
    p.add_argument("--s-band-db", type=_finite_float, required=True, metavar="DB",
                   help="peak of |S| on [0, omega_max] [dB], < 0")
    p.add_argument("--length", type=_length, required=True, metavar="L",
                   help="one-mass pendulum length [m]")
    p.add_argument("--g", type=_gravity, default=9.81, help="m/s^2, default 9.81")
    p.add_argument("--plot", metavar="FILE.png", help="draw Fig. 5 to this PNG")
    p.set_defaults(handler=_cmd_waterbed)

    p = sub.add_parser("sensitivity", parents=[common, params],
                       help="|S(jw)| of the one-mass (diagonal weights on theta1, dtheta1, z) "
                            "and two-mass LQ loops, waterbed check")
    p.add_argument("--plot", metavar="FILE.png", help="draw |S(jw)| to this PNG")
    p.set_defaults(handler=_cmd_sensitivity)

    p = sub.add_parser("compare", parents=[common, params],
                       help="one-mass vs two-mass LQ servo over a sweep of tunings")
    p.add_argument("--plot", metavar="FILE.png", help="draw the ZMP step responses to this PNG")
    p.set_defaults(handler=_cmd_compare)

    p = sub.add_parser("fit", parents=[common],
                       help="two-mass parameters (m1, m2, l1, l2), joint signs and offsets and "
                            "the support polygon of a URDF or MJCF robot, as the controller's "
                            "parameter YAML (docs/fit.md)")
    p.add_argument("--model", required=True, metavar="FILE",
                   help="the robot: URDF (.urdf) or MJCF (.xml), loaded with MuJoCo; the tree "
                        "may be rooted anywhere (foot, pelvis)")
    p.add_argument("--ankle", required=True, metavar="JOINT[,JOINT]",
                   help="theta1 group: the stance ankle's pitch hinge, or both ankles' "
                        "(double support)")
    p.add_argument("--waist", required=True, metavar="JOINT[,JOINT]",
                   help="theta2 group: a torso pitch hinge, or the hip pitch hinges of the "
                        "legs in the lower body (the pelvis then moves with the upper body)")
    p.add_argument("--lateral-ankle", metavar="JOINT[,JOINT]",
                   help="lateral theta1 group: the ankle roll hinge(s)")
    p.add_argument("--lateral-waist", metavar="JOINT[,JOINT]",
                   help="lateral theta2 group: hip roll hinge(s) or a torso roll hinge")
    p.add_argument("--stance", choices=("single", "double"),
                   help="double: both feet on the floor, both legs are the lower body; single: "
                        "one foot, the other leg moves with the pelvis (default: double for "
                        "two --ankle joints, else single)")
    p.add_argument("--foot", metavar="left|right|BODY",
                   help="single support: the stance foot among the --ankle joints' feet (left: "
                        "+y of the robot's centre of mass), or a body below an --ankle joint")
    p.add_argument("--feet", metavar="BODY[,BODY]",
                   help="the stance feet's bodies (default: the bodies below the --ankle "
                        "joints, on the side away from --waist)")
    p.add_argument("--posture", action="append", metavar="JOINT=ANGLE[,...]",
                   help="fit at this posture (angles in rad, e.g. knees as the robot stands); "
                        "the grouped joints' angles there are their offsets; repeatable")
    p.add_argument("--keyframe", metavar="NAME",
                   help="fit at this MJCF keyframe (--posture then changes single joints)")
    p.add_argument("--sole", action="append", metavar="PATTERN[,PATTERN]",
                   help="the soles: geom or body name patterns (fnmatch) on the stance feet "
                        "(default: their collision geoms within 2 mm of the foot's lowest "
                        "point); repeatable")
    p.set_defaults(handler=_cmd_fit)

    p = sub.add_parser("identify", parents=[common],
                       help="the joint drives' bandwidth, damping, delay and offset from a "
                            "recording of their setpoints and joint states, as the "
                            "controller's servo.* parameter YAML (docs/command_interfaces.md)")
    p.add_argument("--input", required=True, metavar="FILE.mcap|FILE.csv",
                   help="MCAP (a ros2 bag, or its directory) with /joint_states and the "
                        "command topic, or CSV: t, then per joint <joint>.position, "
                        "<joint>.velocity, <joint>.command")
    p.add_argument("--interface", required=True, choices=("position", "velocity"),
                   help="the drives' setpoints: positions [rad] or velocities [rad/s]")
    p.add_argument("--joints", type=_joint_list, metavar="J,J,...",
                   help="the commanded joints, in the command's order (default: --params' "
                        "joint_names, else the joint states' names; CSV: its .command columns)")
    p.add_argument("--command-topic", metavar="TOPIC",
                   help="MCAP: the command's topic (std_msgs/Float64MultiArray; default "
                        "/joint_position_command or /joint_velocity_command)")
    p.add_argument("--params", metavar="FILE",
                   help="the controller's parameter YAML: its joint_names and joint_groups "
                        "say which joints drive the ankle and the waist (needed for more "
                        "than two joints)")
    p.add_argument("--setpoint", choices=("linear", "hold"), default="linear",
                   help="the drive between two commands: ramps linearly (interpolating "
                        "drives; default) or holds each at once")
    p.set_defaults(handler=_cmd_identify)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``zmp_analysis``; returns the exit status (0, or 2 on bad input)."""
    from zmp_balance.control.design import LqDesignError
    from zmp_balance.errors import ParameterError

    try:
        args = _parser().parse_args(argv)
        payload = args.handler(args)
    except UsageError as error:
        return _fail(str(error))
    except (ParameterError, LqDesignError, FileNotFoundError, ValueError) as error:
        return _fail(f"{PROG}: {error}")
    except OSError as error:
        return _fail(f"{PROG}: {error.strerror or error}: {error.filename or ''}".rstrip(": "))
    if args.json:
        _print_json(payload)
    return 0


def _fail(message: str) -> int:
    sys.stderr.write(" ".join(message.split()) + "\n")
    return 2


if __name__ == "__main__":
    sys.exit(main())
