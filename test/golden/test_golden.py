"""The restructured code gives the numbers the code before it gave (issue 15).

``record_golden.py`` stored, for each configuration that existed before the restructuring,
the trace of a closed loop (step of the reference, then a push) run by the controller core
against the plant engine in simulated time. This runs the same scenarios on the code of
today and asks for the same trace, bit for bit: every time, joint position and velocity,
measured ZMP and published command of every control period.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from golden.golden_cases import CASES
from golden.record_golden import run_case

DATA = Path(__file__).resolve().parent / "data"


@pytest.mark.parametrize("name", sorted(CASES))
def test_trace_matches_the_golden_one(name: str, tmp_path: Path) -> None:
    case = CASES[name]
    model_file = ""
    if case.model_file:
        from zmp_balance.config import plant_config
        from zmp_balance.plants.mujoco import robot_mjcf

        model_file = str(tmp_path / "two_link.xml")
        Path(model_file).write_text(robot_mjcf(plant_config({})))
    golden = np.load(DATA / f"{name}.npz")
    trace = run_case(case, model_file)
    assert list(trace["joints"]) == list(golden["joints"])
    expected, got = golden["trace"], trace["trace"]
    assert got.shape == expected.shape
    differs = ~((got == expected) | (np.isnan(got) & np.isnan(expected)))
    if differs.any():
        row, column = np.argwhere(differs)[0]
        pytest.fail(f"{name}: first difference at t = {expected[row, 0]:.3f} s, column "
                    f"{column}: {got[row, column]!r} against {expected[row, column]!r}; "
                    f"{int(differs.sum())} values differ, largest by "
                    f"{float(np.nanmax(np.abs(got - expected))):.3g}")
