"""``rbs-hsd sweep``: end to end on the fast runs, and bad input -> exit code 2."""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")
import pandas as pd
import pytest

from rbs_hsd.cli import main
from rbs_hsd.sweep.runs import static_stiffness_run


def test_grid_sweep_writes_rows_and_sidecar(tmp_path):
    out = tmp_path / "S.csv"
    rc = main(["sweep", "--run", "stiffness", "--grid", "u=0,5", "--grid", "y_s=0.2,1.0",
               "--set", "W=8000", "--executor", "serial", "--no-progress", "-o", str(out)])
    assert rc == 0
    df = pd.read_csv(out)
    assert df[["u", "y_s", "W"]].values.tolist() == [
        [0, 0.2, 8000], [0, 1.0, 8000], [5, 0.2, 8000], [5, 1.0, 8000]]
    for row in df.itertuples():
        ref = static_stiffness_run({"u": row.u, "y_s": row.y_s, "W": row.W})
        assert row.k_static == ref["k_static"]
    side = json.loads((tmp_path / "S.csv.json").read_text())
    assert side["units"]["k_static"] == "N/m" and side["units"]["y_s"] == "m"


def test_random_sweep_parquet_matches_across_executors(tmp_path):
    args = ["sweep", "--run", "stiffness", "--random", "6", "--seed", "4",
            "--range", "m=300:1500", "--choice", "u=0,10", "--no-progress"]
    assert main([*args, "--executor", "serial", "-o", str(tmp_path / "a.parquet")]) == 0
    assert main([*args, "--executor", "processes", "--workers", "2",
                 "-o", str(tmp_path / "b.parquet")]) == 0
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "a.parquet"),
                                  pd.read_parquet(tmp_path / "b.parquet"), check_exact=True)


def test_sensitivity_writes_table_tornado_and_runs(tmp_path):
    out = tmp_path / "T.csv"
    rc = main(["sweep", "--run", "passive", "--sensitivity", "--only", "m,b",
               "--executor", "serial", "--no-progress", "-o", str(out)])
    assert rc == 0
    t = pd.read_csv(out)
    assert set(t["parameter"]) == {"m", "b"}
    assert set(t["metric"]) == {"delta_p", "energy_J", "peak_dy_m"}
    assert (tmp_path / "T.png").read_bytes()[:4] == b"\x89PNG"
    assert len(pd.read_csv(tmp_path / "T.runs.csv")) == 5


@pytest.mark.parametrize("args, message", [
    (["--grid", "xyz=1,2"], "unknown parameter 'xyz'"),
    (["--grid", "valve.nope=1"], "fields of [valve]"),
    (["--grid", "u=11"], "outside its admissible range"),
    (["--grid", "u"], "--grid expects NAME=v1,v2"),
    (["--random", "5", "--range", "m=1500:300"], "need finite LO < HI"),
    (["--random", "5", "--range", "m=a:b"], "must be numbers"),
    (["--random", "5", "--range", "u=5:15"], "outside its admissible range"),
    (["--random", "5"], "needs at least one --range"),
    (["--random", "5", "--range", "m=300:900", "--grid", "u=1"], "not both"),
    (["--range", "m=300:900"], "belong to --random"),
    (["--grid", "u=1", "--grid", "u=2"], "more than once"),
    ([], "nothing to sweep"),
    (["--sensitivity", "--only", "u"], "no plausible range"),
    (["--grid", "u=1", "--workers", "0"], "--workers must be >= 1"),
])
def test_bad_input_exits_2_with_a_specific_message(tmp_path, capsys, args, message):
    out = tmp_path / "S.csv"
    rc = main(["sweep", "--run", "stiffness", *args, "--executor", "serial", "--no-progress",
               "-o", str(out)])
    assert rc == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_bad_output_and_unknown_run_exit_2(tmp_path, capsys):
    assert main(["sweep", "--run", "stiffness", "--grid", "u=1", "-o", str(tmp_path / "S.txt")]) == 2
    assert ".csv or .parquet" in capsys.readouterr().err
    assert main(["sweep", "--run", "nope", "--grid", "u=1", "-o", str(tmp_path / "S.csv")]) == 2
    assert "unknown run 'nope'" in capsys.readouterr().err
