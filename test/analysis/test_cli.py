"""``zmp_analysis``: JSON output agrees with the library and with independent expectations;
bad input exits with status 2 and one line on stderr."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import hand_built_loop
import numpy as np
import pytest

from zmp_balance.analysis.cli import main
from zmp_balance.control.design import LqWeights, two_mass_servo_design

REPO = Path(__file__).resolve().parents[2]


def run_json(capsys, *args: str) -> dict:
    code = main([*args, "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 1, out  # one JSON object and nothing else
    return json.loads(lines[0])


def run_cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "zmp_balance.analysis.cli", *args], cwd=REPO,
                          env=env,
                          capture_output=True, text=True, timeout=120, check=False)


def test_design_json_matches_the_library_and_the_closed_loop(capsys):
    payload = run_json(capsys, "design")
    design = two_mass_servo_design()
    k = np.array(payload["K"])
    assert k.shape == (2, 6)
    assert k == pytest.approx(design.K, rel=1e-12)
    assert payload["design"] == "continuous" and payload["closed_loop_poles_plane"] == "s"
    # Independent: the eigenvalues of A − B K from the JSON gain.
    a, b = design.servo.system.A, design.servo.system.B
    poles = np.array([complex(re, im) for re, im in payload["closed_loop_poles"]])
    want = np.linalg.eigvals(a - b @ k)
    assert max(np.min(np.abs(poles - p)) for p in want) < 1e-9
    assert all(re < 0 for re, _ in payload["closed_loop_poles"])
    assert payload["existence_min_eig"] >= 0.0
    assert payload["riccati_residual"] < 1e-9


def test_discrete_design_json_says_which_plane(capsys):
    payload = run_json(capsys, "design", "--rate", "250")
    assert payload["design"] == "discrete" and payload["rate_hz"] == 250.0
    assert payload["closed_loop_poles_plane"] == "z"
    z = np.array([complex(*p) for p in payload["closed_loop_poles"]])
    s = np.array([complex(*p) for p in payload["closed_loop_poles_s"]])
    assert np.all(np.abs(z) < 1.0)
    assert np.exp(s / 250.0) == pytest.approx(z, rel=1e-9)
    assert np.array(payload["K"]) == pytest.approx(two_mass_servo_design(rate_hz=250.0).K)


def test_design_rates_report_shrinks_with_the_period(capsys):
    payload = run_json(capsys, "design", "--rates", "100,200,500,1000")
    rates = payload["discrete_report"]["rates"]
    assert [r["rate_hz"] for r in rates] == [100.0, 200.0, 500.0, 1000.0]
    changes = [r["gain_change"] for r in rates]
    assert changes[0] / changes[1] == pytest.approx(2.0, rel=0.05)
    assert changes[0] / changes[3] == pytest.approx(10.0, rel=0.05)
    for r in rates:  # settled to within 1e-8 m after the 10 s run
        assert r["sampled_nonlinear"]["zmp_final"] == pytest.approx(0.1, abs=1e-6)


def test_simulate_json_defaults(capsys):
    payload = run_json(capsys, "simulate")
    for key in ("zmp_final", "rise_time", "settling_time", "undershoot", "theta1_peak",
                "theta2_peak", "u_peak"):
        assert key in payload
    assert payload["plant"] == "linear" and payload["controller"] == "continuous"
    # Against the loop built without zmp_balance (test/analysis/hand_built_loop.py), read on
    # the 1 ms grid: p(5 s) = 0.099983 m, 13.735 mm undershoot (the grid sees it at most 1e-7 m
    # short), p < 0 until 0.4254 s, the inputs reverse at 0.7664 s and 0.7656 s.
    hand = hand_built_loop.step_figures(step=0.1, duration=5.0)
    assert payload["zmp_final"] == pytest.approx(hand.final, abs=1e-9)
    assert hand.undershoot - 1e-7 < payload["undershoot"] <= hand.undershoot
    assert payload["theta2_peak"] > 2.5 * payload["theta1_peak"]
    assert len(payload["u_peak"]) == 2
    # The last grid sample below 0 is within 1 ms before the crossing; the first sample past
    # each reversal within 1 ms after it. The transient is over before the inputs reverse.
    end = hand_built_loop.last_negative()
    assert end - 1e-3 < payload["opposite_direction_until"] <= end
    for got, want in zip(payload["input_reversal_time"], hand_built_loop.input_reversals(),
                         strict=True):
        assert want <= got < want + 1e-3
    assert payload["opposite_direction_until"] < min(payload["input_reversal_time"])


def test_simulate_nonlinear_uses_the_control_rate_and_saturation(capsys, tmp_path):
    payload = run_json(capsys, "simulate", "--plant", "nonlinear", "--duration", "8")
    assert payload["rate_hz"] == 500.0  # control_rate_hz default
    assert payload["zmp_final"] == pytest.approx(0.1, abs=1e-3)
    params = tmp_path / "p.yaml"
    params.write_text("controller:\n  ros__parameters:\n    control_rate_hz: 200.0\n")
    slow = run_json(capsys, "simulate", "--plant", "nonlinear", "--params", str(params))
    assert slow["rate_hz"] == 200.0


def test_simulate_other_references_and_plot(capsys, tmp_path):
    ramp = run_json(capsys, "simulate", "--reference", "ramp", "--step", "0.02")
    assert ramp["rise_time"] is None and ramp["tracking_error_max"] > 0.0
    plot = tmp_path / "fig7.png"
    payload = run_json(capsys, "simulate", "--plot", str(plot))
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plot.stat().st_size > 20_000
    assert payload["plot"] == str(plot)


def test_params_file_changes_the_design(capsys, tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    weights:\n      W: 100.0\n"
                      "      Q_tilde: [1.0, 2.0, 0.01, 0.01, 500.0, 1.0]\n")
    payload = run_json(capsys, "design", "--params", str(params))
    expected = two_mass_servo_design(weights=LqWeights(W=100.0, Q_tilde=[1, 2, 0.01, 0.01, 500, 1]))
    assert np.array(payload["K"]) == pytest.approx(expected.K)


def test_zeros_one_mass(capsys):
    payload = run_json(capsys, "zeros", "--model", "one-mass", "--length", "1")
    assert np.array(payload["zeros"]) == pytest.approx(np.array([[-3.132, 0.0], [3.132, 0.0]]),
                                                       abs=1e-3)
    assert payload["zeros"][1][0] == pytest.approx(math.sqrt(9.81), rel=1e-12)
    assert "s^2 - 981/100" in payload["smith_mcmillan"]


def test_zeros_two_mass(capsys):
    assert run_json(capsys, "zeros", "--model", "two-mass")["zeros"] == []
    collapsed = run_json(capsys, "zeros", "--model", "two-mass", "--l2", "0", "--m1", "10",
                         "--m2", "60", "--l1", "0.5")
    q = math.sqrt(9.81 / 0.5)
    assert np.array(collapsed["zeros"]) == pytest.approx(np.array([[-q, 0.0], [q, 0.0]]),
                                                         rel=1e-9)
    table = run_json(capsys, "zeros", "--table")["table"]
    assert [row["paper_correct"] for row in table] == [True, False, True, True]


def test_waterbed(capsys, tmp_path):
    payload = run_json(capsys, "waterbed", "--omega-max", "10", "--s-band-db", "-1",
                       "--length", "1")
    theta = 2 * math.atan(10 / math.sqrt(9.81))
    assert payload["s_inf_lower_bound_db"] == pytest.approx(theta / (math.pi - theta))
    assert payload["s_inf_lower_bound_db"] > 4.0
    plot = tmp_path / "fig5.png"
    run_json(capsys, "waterbed", "--omega-max", "10", "--s-band-db", "-1", "--length", "1",
             "--plot", str(plot))
    assert plot.read_bytes()[:4] == b"\x89PNG"


def test_sensitivity(capsys):
    loops = run_json(capsys, "sensitivity")["loops"]
    one = loops["one-mass"]
    assert one["s_inf_db"] >= one["waterbed_bound_db"]
    assert one["closed_loop_rhp_zeros"] == pytest.approx([math.sqrt(9.81)], rel=1e-6)
    assert one["poisson_integral"] == pytest.approx(one["poisson_rhs"], abs=1e-6)


def test_compare_json(capsys):
    rows = run_json(capsys, "compare")["rows"]
    one = [r for r in rows if r["model"] == "one-mass"]
    two = [r for r in rows if r["model"] == "two-mass"]
    assert one and two
    assert all(r["undershoot"] >= r["bound_one_mass"] > 0.0 for r in one)
    assert min(r["undershoot"] for r in two) < 1e-4


def test_readable_summaries(capsys):
    assert main(["design"]) == 0
    out = capsys.readouterr().out
    assert "u = -K x" in out and "closed-loop poles (s-plane)" in out
    assert main(["waterbed", "--omega-max", "10", "--s-band-db", "-1", "--length", "1"]) == 0
    assert "4.175 dB" in capsys.readouterr().out


@pytest.mark.parametrize(("args", "needle"), [
    (["design", "--params", "/nonexistent/params.yaml"], "does not exist"),
    (["simulate", "--params", "{unknown}"], "robot.mass1"),
    (["design", "--params", "{bad}"], "robot.m1"),
    (["design", "--params", "{l2}"], "robot.l2"),
    (["design", "--rate", "-5"], "--rate"),
    (["waterbed", "--omega-max", "10", "--s-band-db", "1", "--length", "1"], "s_band_db"),
    (["zeros"], "--model"),
    (["simulate", "--plot", "out.jpg"], ".png"),
    (["nonsense"], "invalid choice"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, args, needle):
    files = {"unknown": "controller:\n  ros__parameters:\n    robot:\n      mass1: 3.0\n",
             "bad": "controller:\n  ros__parameters:\n    robot:\n      m1: -3.0\n",
             "l2": "controller:\n  ros__parameters:\n    robot:\n      l2: 0.0\n"}
    paths = {}
    for name, text in files.items():
        paths[name] = tmp_path / f"{name}.yaml"
        paths[name].write_text(text)
    argv = [a.format(**paths) for a in args]
    result = run_cli(*argv, "--json")
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert needle in lines[0] and "Traceback" not in result.stderr


def test_json_stdout_is_only_json_in_a_real_process():
    result = run_cli("simulate", "--plant", "nonlinear", "--json")
    assert result.returncode == 0, result.stderr
    payload = json.loads(result.stdout)
    assert payload["zmp_final"] == pytest.approx(0.1, abs=1e-3)


@pytest.mark.parametrize(("args", "needles"), [
    # The MemoryError traceback of issue 8: 1e12 samples asked of numpy.
    (["simulate", "--duration", "1e9"], ["--duration", "'1e9'", "600 s", "samples"]),
    (["simulate", "--duration", "0.0001"], ["--duration", "'0.0001'", ">= 0.001 s"]),
    (["simulate", "--rate", "1e6"], ["--rate", "'1e6'", "2000 Hz", "DDS"]),
    (["simulate", "--plant", "nonlinear", "--rate", "0.5"], ["--rate", "'0.5'", ">= 1 Hz"]),
    (["design", "--rate", "3000"], ["--rate", "'3000'", "2000 Hz"]),
    (["design", "--rates", "100,5000"], ["--rates", "'5000'", "2000 Hz"]),
    (["design", "--rates", ",".join(["100"] * 21)], ["--rates", "21 rates", "bound 20"]),
    (["waterbed", "--omega-max", "1e300", "--s-band-db", "-1", "--length", "1"],
     ["--omega-max", "'1e300'", "6283.19 rad/s", "Nyquist"]),
    (["waterbed", "--omega-max", "0", "--s-band-db", "-1", "--length", "1"],
     ["--omega-max", "'0'", "> 0 rad/s"]),
])
def test_arguments_that_size_a_computation_are_bounded(args, needles):
    result = run_cli(*args, "--json")
    assert result.returncode == 2, result.stderr
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    for needle in needles:
        assert needle in lines[0]


def test_the_bounds_themselves_are_accepted_and_fit_the_simulation(capsys):
    from zmp_balance.analysis import cli
    from zmp_balance.analysis.comparison import physics_rate_for
    from zmp_balance.analysis.simulation import MAX_SAMPLES

    parser = cli._parser()
    assert parser.parse_args(["simulate", "--duration", "600", "--rate", "2000"]).duration == 600
    assert parser.parse_args(["simulate", "--duration", "0.001", "--rate", "1"]).rate == 1.0
    assert parser.parse_args(["design", "--rates", ",".join(["2000"] * 20)]).rates == [2000] * 20
    # The longest run at the fastest rate (and on the 1 ms grid) stays within the library's
    # sample bound, so no accepted command line reaches its ValueError.
    low, high = cli.RATE_BOUNDS_HZ
    for rate in (low, high):
        assert cli.DURATION_BOUNDS_S[1] * physics_rate_for(rate) <= MAX_SAMPLES
    assert cli.DURATION_BOUNDS_S[1] / 1e-3 <= MAX_SAMPLES
    payload = run_json(capsys, "waterbed", "--omega-max", f"{cli.OMEGA_MAX_BOUND!r}",
                       "--s-band-db", "-1", "--length", "1")
    assert math.isfinite(payload["s_inf_lower_bound_db"])


@pytest.mark.parametrize(("args", "needles"), [
    # The model's sizes: these were OverflowError and slycot tracebacks.
    (["zeros", "--model", "two-mass", "--l1", "1e300"], ["--l1", "'1e300'", "100 m"]),
    (["zeros", "--model", "two-mass", "--l2", "1e300"], ["--l2", "'1e300'", "100 m"]),
    (["zeros", "--model", "one-mass", "--length", "1e-300"], ["--length", "'1e-300'", "0.001 m"]),
    (["zeros", "--model", "two-mass", "--m1", "1e308"], ["--m1", "'1e308'", "10000 kg"]),
    (["waterbed", "--omega-max", "10", "--s-band-db", "-1", "--length", "1", "--g", "1e300"],
     ["--g", "'1e300'", "100 m/s^2"]),
])
def test_the_model_sizes_are_bounded(capsys, args, needles):
    assert main([*args, "--json"]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out == "" and len(lines) == 1
    for needle in needles:
        assert needle in lines[0]


@pytest.mark.parametrize("corner", [(1e-3, 1e4, 1e-3, 100.0, 0.1), (1e4, 1e-3, 100.0, 0.0, 100.0),
                                    (1e-3, 1e-3, 100.0, 1e-3, 0.1), (1e4, 1e4, 1e-3, 0.0, 100.0)])
def test_the_model_size_bounds_are_computable(capsys, corner):
    m1, m2, l1, l2, g = (repr(x) for x in corner)
    payload = run_json(capsys, "zeros", "--model", "two-mass", "--m1", m1, "--m2", m2,
                       "--l1", l1, "--l2", l2, "--g", g)
    if corner[3] == 0.0:  # the one-mass limit: zeros ±√(g/l1)
        q = math.sqrt(corner[4] / corner[2])
        assert np.array(payload["zeros"]) == pytest.approx(np.array([[-q, 0.0], [q, 0.0]]),
                                                           rel=1e-6)
    one = run_json(capsys, "zeros", "--model", "one-mass", "--length", l1, "--g", g)
    q = math.sqrt(corner[4] / corner[2])
    assert np.array(one["zeros"]) == pytest.approx(np.array([[-q, 0.0], [q, 0.0]]), rel=1e-6)
