"""``rbs-hsd lqg simulate`` and ``rbs-hsd lqg compare`` end to end, and their bad input."""

import json

import numpy as np
import pandas as pd
import pytest

from loads import profiles
from rbs_hsd.cli import main
from rbs_hsd.files import write_profile


@pytest.fixture(scope="module")
def profile_csv(tmp_path_factory):
    p = tmp_path_factory.mktemp("lqgcli") / "p.csv"
    write_profile(profiles.pulse(amplitude=1000.0, start=0.05, duration=0.1, t_end=0.3), p)
    return p


def test_simulate_writes_columns_and_sidecar(profile_csv, tmp_path, capsys):
    out = tmp_path / "r.csv"
    assert main(["lqg", "simulate", "--profile", str(profile_csv), "--seed", "3",
                 "-o", str(out)]) == 0
    df = pd.read_csv(out)
    assert list(df.columns) == ["t", "y", "v", "pA", "pB", "qc", "pacc", "pL", "F", "u",
                                "yhat", "pAhat"]
    assert len(df) == 301 and df["u"].between(0, 10).all()
    side = json.loads((tmp_path / "r.csv.json").read_text())
    assert side["kind"] == "lqg_run" and side["seed"] == 3
    assert side["solver_wall_s"] > 0 and "K" in side["design"]
    assert side["parameters"]["valve"]["tau"] == 0.005
    assert side["units"]["u"] == "V"
    assert side["warnings"] == []
    assert "J =" in capsys.readouterr().out


def test_simulate_precharge_warning_is_one_line_and_in_the_sidecar(tmp_path, capsys):
    """W = 1 kN: p_A0 = (1000 + A_B 9.5 MPa) / A_A = 7.03 MPa, under the 10 MPa precharge."""
    src = tmp_path / "low.csv"
    write_profile(profiles.pulse(amplitude=500.0, start=0.05, duration=0.1, W=1000.0, t_end=0.2), src)
    out = tmp_path / "r.csv"
    assert main(["lqg", "simulate", "--profile", str(src), "--u0", "5", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("warning: accumulator precharge")
    side = json.loads((tmp_path / "r.csv.json").read_text())
    assert len(side["warnings"]) == 1 and "7.03 MPa" in side["warnings"][0]


def test_simulate_from_leg_loads(tmp_path):
    t = np.arange(301) * 1e-3
    F = np.where((t > 0.05) & (t < 0.15), 800.0, 0.0)
    cols = {"t": t}
    for i in range(1, 5):
        cols[f"W{i}"] = np.full(t.shape, 7000.0 + 100 * i)
        cols[f"F{i}"] = F * i / 4
        cols[f"leg{i}"] = cols[f"W{i}"] + cols[f"F{i}"]
    src = tmp_path / "legs.csv"
    pd.DataFrame(cols).to_csv(src, index=False)
    out = tmp_path / "r.csv"
    assert main(["lqg", "simulate", "--loads", str(src), "--leg", "2", "--no-noise",
                 "-o", str(out)]) == 0
    side = json.loads((tmp_path / "r.csv.json").read_text())
    assert side["input"]["W"] == 7200.0
    assert side["design"]["operating_point"]["W_N"] == 7200.0


def test_compare_cli(tmp_path):
    out = tmp_path / "c.csv"
    assert main(["lqg", "compare", "--forces", "500", "--grid-step", "5", "--no-robot",
                 "--no-irregular", "--t-end", "0.4", "--workers", "1", "--no-progress",
                 "-o", str(out)]) == 0
    df = pd.read_csv(out)
    assert list(df.columns) == ["scenario", "controller", "u_V", "J_eval", "J_design",
                                "delta_p", "peak_pA", "peak_dy_m", "settling_s", "rms_y",
                                "min_pB", "energy_J", "valve_jumps_per_s",
                                "step_time_median_s", "step_time_p99_s",
                                "accumulator_margin_Pa"]
    # the margin where there is a damper, empty without
    assert df["accumulator_margin_Pa"].isna().tolist() == [True, False, False, False]
    # step times only where there is an online step (the LQG)
    assert df["step_time_median_s"].notna().tolist() == [False, False, False, True]
    assert df["controller"].tolist() == ["none", "passive", "passive", "lqg"]
    assert df["u_V"].isna().tolist() == [True, False, False, True]
    assert json.loads((tmp_path / "c.csv.json").read_text())["kind"] == "compare"


@pytest.mark.parametrize("argv, msg", [
    (["simulate", "--profile", "{missing}"], "not found"),
    (["simulate", "--loads", "{profile}"], "--leg"),
    (["simulate", "--profile", "{profile}", "--leg", "2"], "--leg"),
    (["simulate", "--profile", "{profile}", "--Tp", "-1"], "--Tp"),
    (["simulate", "--profile", "{profile}", "--u0", "12"], "u0"),
    (["simulate", "--profile", "{profile}", "--t-end", "9"], "t_end"),
    (["compare", "--grid-step", "0"], "--grid-step"),
    (["compare", "--forces", "-3", "--no-robot", "--no-irregular"], "shock force"),
])
def test_bad_input_exits_2_without_output(argv, msg, profile_csv, tmp_path, capsys):
    out = tmp_path / "o.csv"
    argv = [a.format(missing=tmp_path / "nope.csv", profile=profile_csv) for a in argv]
    assert main(["lqg", *argv, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not (tmp_path / "o.csv.json").exists()
