"""Tests of ``rbs-hsd simulate``."""

import json

import numpy as np
import pandas as pd
import pytest

from loads import profiles
from rbs_hsd.cli import main
from rbs_hsd.files import write_profile


@pytest.fixture()
def prof_csv(tmp_path):
    path = tmp_path / "p.csv"
    write_profile(profiles.pulse(amplitude=1000.0, start=0.02, duration=0.1, t_end=0.2), path)
    return path


def _legloads(tmp_path, **overrides):
    t = np.arange(0, 0.2001, 1e-3)
    cols = {"t": t}
    for i in range(1, 5):
        cols[f"W{i}"] = np.full(t.shape, 7000.0 + 100 * i)
        cols[f"F{i}"] = 500.0 * (t > 0.05)
        cols[f"leg{i}"] = cols[f"W{i}"] + cols[f"F{i}"]
    cols.update(overrides)
    path = tmp_path / "L.csv"
    pd.DataFrame(cols).to_csv(path, index=False)
    return path


def test_profile_run_writes_csv_and_sidecar(tmp_path, prof_csv, capsys):
    out = tmp_path / "r.csv"
    assert main(["simulate", "--profile", str(prof_csv), "--u", "3", "-o", str(out)]) == 0
    df = pd.read_csv(out)
    assert list(df.columns) == ["t", "y", "v", "pA", "pB", "qc", "pacc", "pL", "F"]
    side = json.loads((tmp_path / "r.csv.json").read_text())
    assert side["kind"] == "simulation" and side["solver_wall_s"] > 0
    assert side["options"]["valve"] == "orifice" and "valve" in side["parameters"]
    assert side["metrics"]["peak_pA"] == pytest.approx(df["pA"].max())
    assert "delta_p" in capsys.readouterr().out


def test_legloads_leg_selection_and_rest_state(tmp_path):
    out = tmp_path / "r.csv"
    path = _legloads(tmp_path)
    assert main(["simulate", "--loads", str(path), "--leg", "3", "--damper", "none",
                 "-o", str(out)]) == 0
    df = pd.read_csv(out)
    from hydraulics.params import HSDParams
    p = HSDParams()
    assert df["pA"].iloc[0] == pytest.approx((7300.0 + p.A_B * p.p_B0) / p.A_A)
    assert df["F"].max() == pytest.approx(500.0)


@pytest.mark.parametrize("args, match", [
    (["--leg", "5"], "leg"),
    (["--leg", "1", "--u", "11"], "outside"),
])
def test_bad_arguments_exit_2_without_file(tmp_path, capsys, args, match):
    out = tmp_path / "r.csv"
    assert main(["simulate", "--loads", str(_legloads(tmp_path)), *args, "-o", str(out)]) == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


def test_bad_files_exit_2(tmp_path, capsys):
    out = tmp_path / "r.csv"
    path = _legloads(tmp_path)
    df = pd.read_csv(path).drop(columns=["F2"])
    df.to_csv(path, index=False)
    assert main(["simulate", "--loads", str(path), "--leg", "2", "-o", str(out)]) == 2
    assert "F2" in capsys.readouterr().err
    nan = _legloads(tmp_path, F1=np.r_[np.nan, np.zeros(200)])
    assert main(["simulate", "--loads", str(nan), "--leg", "1", "-o", str(out)]) == 2
    assert "NaN" in capsys.readouterr().err
    bad_t = _legloads(tmp_path, t=np.r_[0.0, 0.0, np.arange(2, 201) * 1e-3])
    assert main(["simulate", "--loads", str(bad_t), "--leg", "1", "-o", str(out)]) == 2
    assert "increasing" in capsys.readouterr().err
    toml = tmp_path / "P.toml"
    toml.write_text("[valve]\nbogus = 1.0\n")
    assert main(["simulate", "--loads", str(_legloads(tmp_path)), "--leg", "1", "--params",
                 str(toml), "-o", str(out)]) == 2
    assert "bogus" in capsys.readouterr().err
    toml.write_text("[actuator]\nd = 0.06\n")
    assert main(["simulate", "--loads", str(_legloads(tmp_path)), "--leg", "1", "--params",
                 str(toml), "-o", str(out)]) == 2
    assert not out.exists()


def test_cavitation_exits_2_naming_chamber_and_time_without_file(tmp_path, capsys):
    prof = tmp_path / "big.csv"
    write_profile(profiles.step(amplitude=20000.0, start=0.01, t_end=0.1), prof)
    out = tmp_path / "r.csv"
    assert main(["simulate", "--profile", str(prof), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "cavitation in chamber B" in err and "t = 0.0" in err
    assert not out.exists()


@pytest.mark.parametrize("opt", [["--valve", "linear"], ["--accumulator", "constant"],
                                 ["--volumes", "constant"], ["--damper", "none", "--u", "3"]])
def test_each_model_option_is_recorded(tmp_path, prof_csv, opt):
    out = tmp_path / "r.csv"
    assert main(["simulate", "--profile", str(prof_csv), *opt, "-o", str(out)]) == 0
    side = json.loads((tmp_path / "r.csv.json").read_text())
    assert side["options"][opt[0].lstrip("-")] == opt[1]
    assert side["solver"]["min_pB_internal"] <= side["metrics"]["min_pB"]


def test_precharge_above_working_pressure_warns_once_and_is_recorded(tmp_path, prof_csv, capsys):
    toml = tmp_path / "P.toml"
    toml.write_text("[operating]\np_B0 = 2e6\n")  # p_A0 = 5.2 MPa < p0 = 10 MPa
    out = tmp_path / "r.csv"
    assert main(["simulate", "--profile", str(prof_csv), "--params", str(toml), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("warning: accumulator precharge") == 1 and "inactive" in err
    side = json.loads((tmp_path / "r.csv.json").read_text())
    assert len(side["warnings"]) == 1 and "inactive" in side["warnings"][0]
