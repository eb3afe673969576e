"""A step response that is still outside its ±2 % band when the run ends has no settling time:
None in Python, null in JSON, "not settled" in every text that shows it (zmp_analysis, the
Fig. 7 caption, the demo's metrics table), never the run's length."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from zmp_balance.analysis import cli
from zmp_balance.analysis.comparison import ComparisonRow, discretization_report, head_to_head
from zmp_balance.analysis.plots import metrics_caption
from zmp_balance.analysis.simulation import (
    NOT_SETTLED,
    Reference,
    format_settling,
    simulate_linear,
    step_metrics,
)
from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.nodes.demo import metrics_table

T = np.linspace(0.0, 10.0, 10001)
THETA = np.zeros((T.size, 2))
U = np.zeros((T.size, 2))


def metrics(p):
    return step_metrics(T, p, THETA, U, 0.1)


def test_a_response_that_never_enters_the_band_has_no_settling_time():
    # 0.1 (1 − e^{−t/10}): 63 % of the step after the 10 s run, never within ±2 %.
    slow = metrics(0.1 * (1.0 - np.exp(-T / 10.0)))
    assert slow.settling_time is None
    assert math.isnan(slow.rise_time)  # 90 % needs t = 10 ln 10 = 23 s


def test_a_response_that_leaves_the_band_again_has_not_settled():
    # In the band from t = ln 50 = 3.9 s, then a disturbance pushes it out for good at 9 s.
    p = 0.1 * (1.0 - np.exp(-T)) + 0.005 * (T >= 9.0)
    assert metrics(p).settling_time is None
    # Out only at the very last sample: still not settled.
    p = 0.1 * (1.0 - np.exp(-T))
    p[-1] = 0.0
    assert metrics(p).settling_time is None
    # A NaN at the end is no value within the band either.
    p[-1] = math.nan
    assert metrics(p).settling_time is None


def test_a_settled_response_keeps_its_settling_time():
    # e^{−t} = 0.02 at t = ln 50; the last sample outside is the grid point just before.
    settled = metrics(0.1 * (1.0 - np.exp(-T)))
    assert settled.settling_time == pytest.approx(math.log(50.0), abs=1e-3)
    assert settled.settling_time <= math.log(50.0)
    assert metrics(np.full(T.size, 0.1)).settling_time == 0.0  # in the band throughout


def test_none_is_null_in_json_and_not_settled_in_text():
    pushed = metrics(0.1 * (1.0 - np.exp(-T)) + 0.005 * (T >= 9.0))  # rises, then leaves
    assert json.loads(json.dumps(pushed.as_dict(), allow_nan=False))["settling_time"] is None
    slow = metrics(0.1 * (1.0 - np.exp(-T / 10.0)))
    assert format_settling(None) == NOT_SETTLED == "not settled"
    assert format_settling(2.6194, 2) == "2.62"
    caption = metrics_caption(slow)
    assert "settling not settled" in caption and "10.00" not in caption
    settled = metrics(0.1 * (1.0 - np.exp(-T)))
    assert "settling 3.91 s" in metrics_caption(settled)


def test_simulation_cut_before_the_paper_loop_settles():
    # The paper's loop settles at 2.62 s (hand-built loop, test_simulation): a 2 s run has not.
    design = two_mass_servo_design()
    short = simulate_linear(design, Reference("step", 0.1), duration=2.0)
    assert short.metrics.settling_time is None
    assert simulate_linear(design, Reference("step", 0.1), duration=3.0).metrics.settling_time \
        == pytest.approx(2.619, abs=1e-3)


def test_zmp_analysis_simulate_reports_not_settled(capsys):
    assert cli.main(["simulate", "--duration", "2", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["settling_time"] is None and payload["duration"] == 2.0
    assert cli.main(["simulate", "--duration", "2"]) == 0
    lines = [line.split() for line in capsys.readouterr().out.splitlines()]
    assert ["settling_time", "not", "settled"] in lines
    # A ramp is no step: it has no settling time to speak of, which is not "not settled".
    assert cli.main(["simulate", "--reference", "ramp", "--step", "0.02"]) == 0
    lines = [line.split() for line in capsys.readouterr().out.splitlines()]
    assert ["settling_time", "n/a"] in lines


def test_zmp_analysis_design_rates_text_shows_not_settled(capsys):
    base, rows = discretization_report(rates=(200.0,), duration=2.0)
    assert base["settling_time"] is None and rows[0].d_settling is None
    assert rows[0].nonlinear["settling_time"] is None
    payload = {"design": "continuous", "rate_hz": None, "K": [[0.0] * 6, [0.0] * 6],
               "closed_loop_poles": [], "closed_loop_poles_s": [],
               "closed_loop_poles_plane": "s", "existence_min_eig": 0.0,
               "riccati_residual": 0.0,
               "discrete_report": {"continuous_linear": base, "rates": [
                   {"rate_hz": r.rate_hz, "gain_change": r.gain_change, "d_rise_time": 0.0,
                    "d_settling_time": r.d_settling, "d_undershoot": r.d_undershoot,
                    "sampled_linear": r.linear, "sampled_nonlinear": r.nonlinear}
                   for r in rows]}}
    cli._print_design(payload, cli._config(None))
    out = capsys.readouterr().out
    assert f"settling {NOT_SETTLED}," in out
    assert out.splitlines()[-1].count(NOT_SETTLED) == 2  # d settle and the nonlinear column


def test_comparison_row_that_has_not_settled_is_bound_by_nothing(monkeypatch, capsys):
    rows = head_to_head(duration=1.5, one_mass_w=(1000.0,), one_mass_qz=(5000.0,),
                        two_mass_tunings=(("paper", 1000.0, 5000.0, 0.0),))
    assert [r.settling_time for r in rows] == [None, None]
    # t_s → ∞ in (1 − δ) r / (e^{q t_s} − 1): no undershoot is forced.
    assert all(r.bound_one_mass == 0.0 for r in rows)
    assert json.loads(json.dumps(cli._finite(rows[0].as_dict())))["settling_time"] is None

    def fake_head_to_head(robot=None):
        return rows

    monkeypatch.setattr("zmp_balance.analysis.comparison.head_to_head", fake_head_to_head)
    assert cli.main(["compare"]) == 0
    table = [line for line in capsys.readouterr().out.splitlines() if "paper" in line]
    assert len(table) == 1 and NOT_SETTLED in table[0]
    assert isinstance(rows[0], ComparisonRow)


def test_demo_metrics_table_shows_not_settled():
    lines = metrics_table([("final ZMP [m]", 0.0995, 0.1),
                           ("settling time (2 %) [s]", None, 2.6194)])
    assert lines[0].startswith("| metric")
    cells = [c.strip() for c in lines[-1].strip("|").split("|")]
    assert cells == ["settling time (2 %) [s]", NOT_SETTLED, "2.6194"]
    assert len({len(line) for line in lines}) == 1  # the columns line up
