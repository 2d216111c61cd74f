"""Failed points of a sweep: recorded as rows (on_error="record"), journaled, not re-run.

The failing run is a hand model with a physical refusal: the accumulator is seated when
the static piston-side pressure p_A0 = (W + A_B p_B0) / A_A is below the precharge
(docs/model.md §4), and the run refuses to "design" there with a DesignError, as the LQG
design does. Elsewhere it returns the closed-chamber oil stiffness by hand formula.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from rbs_base.errors import DesignError, SolverError
from rbs_hsd.cli import main
from rbs_hsd.sweep import ParameterSpace, run_sweep
from rbs_hsd.sweep.sensitivity import sensitivity, tornado_png

K_OIL = 1.8e9  # Pa, paper Sec. 3.1
A_A = math.pi * 0.05**2 / 4  # m^2, D = 50 mm
A_B = math.pi * (0.05**2 - 0.028**2) / 4  # m^2, d = 28 mm
P0 = 10e6  # Pa, precharge (paper Sec. 3.1)
P_B0 = 9.5e6  # Pa, the default rod-side pressure
V_A = 1e-4 + A_A * 0.6  # m^3, 0.1 L dead volume at y_s = 0.6 m


def seated_refused(point: dict) -> dict:
    """k_A = A_A^2 K / V_A, or DesignError when p_A0 is below the precharge."""
    p_A0 = (point["W"] + A_B * P_B0) / A_A
    if p_A0 < P0:
        raise DesignError(f"accumulator seated: p_A0 = {p_A0:.4g} Pa < precharge {P0:g} Pa")
    return {"p_A0": p_A0, "k_A": A_A**2 * K_OIL / V_A}


class Counting:
    """seated_refused that records its calls and crashes (a bug) after ``crash_after``."""

    def __init__(self, crash_after=None):
        self.crash_after, self.calls = crash_after, []

    def __call__(self, point):
        if self.crash_after is not None and len(self.calls) >= self.crash_after:
            raise RuntimeError("simulated crash")
        self.calls.append(dict(point))
        return seated_refused(point)


# W at which p_A0 equals the precharge: A_A P0 - A_B P_B0 = 6.83 kN
W_SEAT = A_A * P0 - A_B * P_B0
SPACE = ParameterSpace.grid(W=[5000.0, 6000.0, 7500.0, 9000.0, 10000.0])


def test_record_keeps_failed_points_as_rows_on_every_executor():
    assert 6000.0 < W_SEAT < 7500.0
    serial = run_sweep(run=seated_refused, space=SPACE, on_error="record", progress=False)
    procs = run_sweep(run=seated_refused, space=SPACE, on_error="record", executor="processes",
                      n_workers=2, progress=False)
    pd.testing.assert_frame_equal(serial, procs, check_exact=True)
    assert list(serial.columns) == ["point", "run_id", "W", "p_A0", "k_A", "error"]
    bad = serial["W"] < W_SEAT
    assert serial.loc[bad, ["p_A0", "k_A"]].isna().all().all()
    assert serial.loc[bad, "error"].str.startswith("DesignError: accumulator seated").all()
    good = serial[~bad]
    assert (good["error"] == "").all()
    np.testing.assert_allclose(good["p_A0"], (good["W"] + A_B * P_B0) / A_A, rtol=1e-15)
    np.testing.assert_allclose(good["k_A"], A_A**2 * K_OIL / V_A, rtol=1e-15)


def test_default_raise_stops_at_the_first_failure():
    with pytest.raises(DesignError, match="accumulator seated"):
        run_sweep(run=seated_refused, space=SPACE, progress=False)


def test_other_exceptions_still_propagate_when_recording():
    with pytest.raises(RuntimeError, match="simulated crash"):
        run_sweep(run=Counting(crash_after=0), space=SPACE, on_error="record", progress=False)


def test_failed_rows_are_journaled_written_and_not_rerun(tmp_path):
    out = tmp_path / "S.csv"
    first = Counting(crash_after=3)  # 5000 N and 6000 N fail, 7500 N runs, then a crash
    with pytest.raises(RuntimeError):
        run_sweep(run=first, space=SPACE, out=out, on_error="record", progress=False)
    journal = [json.loads(x) for x in (tmp_path / "S.csv.partial.jsonl").read_text().splitlines()]
    assert [set(r["metrics"]) for r in journal[1:]] == [{"error"}, {"error"}, {"p_A0", "k_A"}]
    again = Counting()
    df = run_sweep(run=again, space=SPACE, out=out, on_error="record", progress=False)
    assert [p["W"] for p in again.calls] == [9000.0, 10000.0]
    ref = run_sweep(run=seated_refused, space=SPACE, on_error="record", progress=False)
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    side = json.loads((tmp_path / "S.csv.json").read_text())
    assert side["n_failed"] == 2 and "error" in side["units"]
    # the finished table (empty metric fields, error text) resumes without running anything
    idle = Counting()
    pd.testing.assert_frame_equal(
        run_sweep(run=idle, space=SPACE, out=out, on_error="record", progress=False), ref)
    assert idle.calls == []


def test_sensitivity_marks_a_failed_range_end_and_draws_it(tmp_path):
    res = sensitivity(run=seated_refused, ranges={"W": (5000.0, 9000.0)},
                      defaults={"W": 7500.0}, metrics=["p_A0"], on_error="record",
                      progress=False)
    row = res.table.iloc[0]
    assert math.isnan(row["change_low"]) and math.isnan(row["swing"])
    assert row["change_high"] == pytest.approx(1500.0 / (7500.0 + A_B * P_B0), rel=1e-12)
    assert row["failed"].startswith("low 5000: DesignError")
    png = tornado_png(res, tmp_path / "T.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(SolverError, match="baseline run"):
        sensitivity(run=seated_refused, ranges={"W": (5000.0, 9000.0)}, defaults={"W": 6000.0},
                    metrics=["p_A0"], on_error="record", progress=False)


def test_cli_records_a_cavitating_point_or_stops(tmp_path, capsys):
    # 60 kN on the 7.5 kN default leg empties the rod side: cavitation (a SolverError)
    args = ["sweep", "--grid", "F=1000,60000", "--set", "t_end=0.3", "--executor", "serial",
            "--no-progress"]
    assert main(args + ["-o", str(tmp_path / "S.csv")]) == 0
    out = capsys.readouterr().out
    assert "1 of 2 points failed" in out and "CavitationError" in out
    df = pd.read_csv(tmp_path / "S.csv")
    assert np.isfinite(df.loc[0, "delta_p"]) and math.isnan(df.loc[1, "delta_p"])
    assert df.loc[1, "error"].startswith("CavitationError")
    assert main(args + ["--on-error", "stop", "-o", str(tmp_path / "T.csv")]) == 2
    assert "cavitation" in capsys.readouterr().err
    assert not (tmp_path / "T.csv").exists()
