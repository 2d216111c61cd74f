"""run_sweep: identical rows on every executor, resume after an interruption, outputs."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest

from rbs_base.errors import ParameterError, SolverError
from rbs_hsd.sweep import ParameterSpace, run_sweep
from rbs_hsd.sweep.runs import static_stiffness_run

K_OIL = 1.8e9  # Pa, paper Sec. 3.1
A_A = math.pi * 0.05**2 / 4  # m^2, D = 50 mm
A_B = math.pi * (0.05**2 - 0.028**2) / 4  # m^2, d = 28 mm
H = 1.25  # m stroke


def closed_stiffness(point: dict) -> dict:
    """Closed-chamber oil stiffness A_A^2 K / V_A + A_B^2 K / V_B (hand formula), N/m."""
    V_A = point["V_A0"] + A_A * point["y_s"]
    V_B = point["V_B0"] + A_B * (H - point["y_s"])
    return {"k_A": A_A**2 * K_OIL / V_A, "k_B": A_B**2 * K_OIL / V_B}


class Flaky:
    """closed_stiffness that fails after ``fail_after`` calls, or at y_s == ``bad_y_s``."""

    def __init__(self, fail_after=None, bad_y_s=None):
        self.fail_after, self.bad_y_s, self.calls = fail_after, bad_y_s, []

    def __call__(self, point):
        if self.fail_after is not None and len(self.calls) >= self.fail_after:
            raise RuntimeError("simulated crash")
        if self.bad_y_s is not None and point["y_s"] == self.bad_y_s:
            raise RuntimeError("simulated crash at a point")
        self.calls.append(dict(point))
        return closed_stiffness(point)


def _space():
    return ParameterSpace.grid(y_s=[0.2, 0.4, 0.6, 0.8, 1.0], V_A0=[1e-4, 2e-4], V_B0=[1e-4])


def test_rows_are_inputs_plus_metrics_in_point_order(tmp_path):
    sp = _space()
    df = run_sweep(run=closed_stiffness, space=sp, progress=False)
    assert list(df.columns) == ["point", "run_id", "y_s", "V_A0", "V_B0", "k_A", "k_B"]
    assert df["point"].tolist() == list(range(len(sp)))
    assert df["run_id"].tolist() == list(sp.run_ids)
    # k_B at y_s = 0.6 m with 0.1 L dead volume: 3.35e6 N/m (docs/model.md §4: "3.4e6")
    row = df[(df.y_s == 0.6) & (df.V_A0 == 1e-4)].iloc[0]
    assert row.k_B == pytest.approx(3.35e6, rel=2e-3)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_output_file_and_sidecar(tmp_path, suffix):
    sp = _space()
    out = tmp_path / f"S{suffix}"
    df = run_sweep(run=closed_stiffness, space=sp, out=out, progress=False,
                   units={"k_A": "N/m", "k_B": "N/m"})
    back = pd.read_csv(out, dtype={"run_id": str}) if suffix == ".csv" else pd.read_parquet(out)
    pd.testing.assert_frame_equal(back, df, check_dtype=False)
    side = json.loads((tmp_path / f"S{suffix}.json").read_text())
    assert side["kind"] == "sweep" and side["inputs"] == ["y_s", "V_A0", "V_B0"]
    assert side["metrics"] == ["k_A", "k_B"] and side["units"]["k_A"] == "N/m"
    assert side["run"].endswith("closed_stiffness")
    assert not (tmp_path / f"S{suffix}.partial.jsonl").exists()


@pytest.mark.xdist_group("dask")  # one Dask cluster at a time: two contend for port 8787
def test_serial_processes_and_dask_rows_are_identical():
    distributed = pytest.importorskip("distributed")
    sp = ParameterSpace.random(24, 11, y_s=(0.1, 1.1), V_A0=(5e-5, 5e-4), u=[0.0, 5.0, 10.0],
                               p_B0=(9.2e6, 12e6))
    serial = run_sweep(run=static_stiffness_run, space=sp, progress=False)
    procs = run_sweep(run=static_stiffness_run, space=sp, executor="processes", n_workers=2,
                      progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        dask = run_sweep(run=static_stiffness_run, space=sp, executor="dask",
                         scheduler=cluster.scheduler_address, progress=False)
    pd.testing.assert_frame_equal(serial, procs, check_exact=True)
    pd.testing.assert_frame_equal(serial, dask, check_exact=True)


def test_resume_after_a_crash_skips_finished_rows_and_equals_uninterrupted(tmp_path):
    sp = _space()
    ref = run_sweep(run=Flaky(), space=sp, out=tmp_path / "ref.csv", progress=False)
    out = tmp_path / "S.csv"
    crashing = Flaky(fail_after=4)
    with pytest.raises(RuntimeError, match="simulated crash"):
        run_sweep(run=crashing, space=sp, out=out, progress=False)
    assert not out.exists()  # no partial table, only the journal
    journal = tmp_path / "S.csv.partial.jsonl"
    assert len(journal.read_text().splitlines()) == 1 + 4
    again = Flaky()
    df = run_sweep(run=again, space=sp, out=out, progress=False)
    done_first = {json.dumps(p, sort_keys=True) for p in crashing.calls}
    rerun = {json.dumps(p, sort_keys=True) for p in again.calls}
    assert len(again.calls) == len(sp) - 4 and not (done_first & rerun)
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    assert out.read_text() == (tmp_path / "ref.csv").read_text()
    assert not journal.exists()
    # a finished sweep re-run resumes from the table itself: nothing runs
    idle = Flaky()
    pd.testing.assert_frame_equal(run_sweep(run=idle, space=sp, out=out, progress=False), ref)
    assert idle.calls == []


def test_resume_after_a_crash_in_worker_processes(tmp_path):
    sp = _space()
    out = tmp_path / "S.parquet"
    with pytest.raises(RuntimeError, match="at a point"):
        run_sweep(run=Flaky(bad_y_s=1.0), space=sp, out=out, executor="processes",
                  n_workers=2, progress=False)
    df = run_sweep(run=Flaky(), space=sp, out=out, executor="serial", progress=False)
    pd.testing.assert_frame_equal(df, run_sweep(run=Flaky(), space=sp, progress=False))


def test_torn_last_journal_line_is_ignored(tmp_path):
    sp = _space()
    out = tmp_path / "S.csv"
    with pytest.raises(RuntimeError):
        run_sweep(run=Flaky(fail_after=3), space=sp, out=out, progress=False)
    journal = tmp_path / "S.csv.partial.jsonl"
    journal.write_text(journal.read_text() + '{"point": 3, "run_id": "r12')  # killed mid-write
    again = Flaky()
    df = run_sweep(run=again, space=sp, out=out, progress=False)
    assert len(again.calls) == len(sp) - 3
    pd.testing.assert_frame_equal(df, run_sweep(run=Flaky(), space=sp, progress=False))


def test_resume_refuses_files_of_another_run_or_space(tmp_path):
    out = tmp_path / "S.csv"
    run_sweep(run=closed_stiffness, space=_space(), out=out, progress=False)
    with pytest.raises(ParameterError, match="made by run"):
        run_sweep(run=Flaky(), space=_space(), out=out, progress=False)
    smaller = ParameterSpace.grid(y_s=[0.2], V_A0=[1e-4], V_B0=[1e-4])
    with pytest.raises(ParameterError, match="not points of this sweep"):
        run_sweep(run=closed_stiffness, space=smaller, out=out, progress=False)
    # resume=False overwrites
    df = run_sweep(run=closed_stiffness, space=smaller, out=out, resume=False, progress=False)
    assert len(pd.read_csv(out)) == len(df) == 1


def nan_metric(point):
    return {"k": float("nan")}


def changing_metrics(point):
    return {"k": 1.0} if point["y_s"] < 0.5 else {"other": 1.0}


def test_bad_run_results_are_refused():
    with pytest.raises(SolverError, match="NaN"):
        run_sweep(run=nan_metric, space=_space(), progress=False)
    with pytest.raises(SolverError, match="returned metrics"):
        run_sweep(run=changing_metrics, space=_space(), progress=False)
    with pytest.raises(SolverError, match="expected a dict"):
        run_sweep(run=lambda p: 1.0, space=_space(), progress=False)


def test_bad_arguments():
    with pytest.raises(TypeError, match="cannot be pickled"):
        run_sweep(run=lambda p: {"k": 1.0}, space=_space(), executor="processes", progress=False)
    with pytest.raises(ParameterError, match="unknown executor"):
        run_sweep(run=closed_stiffness, space=_space(), executor="threads", progress=False)
    with pytest.raises(ParameterError, match=".csv or .parquet"):
        run_sweep(run=closed_stiffness, space=_space(), out="S.xlsx", progress=False)
    with pytest.raises(ParameterError, match="only used by executor 'dask'"):
        run_sweep(run=closed_stiffness, space=_space(), scheduler="tcp://127.0.0.1:1",
                  progress=False)
    with pytest.raises(ParameterError, match="n_workers"):
        run_sweep(run=closed_stiffness, space=_space(), executor="processes", n_workers=0,
                  progress=False)
