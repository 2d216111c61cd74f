"""The accumulator's gas temperature and margin: the isochoric precharge by hand, the
margin of a run from its own file, the warning and the refusal of a temperature out of
range."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

from hydraulics.params import HSDParams
from rbs_base.errors import ParameterError
from rbs_hsd.cli import main

P = HSDParams()


@pytest.mark.parametrize("T_C", [-30.0, 0.0, 20.0, 30.0, 80.0])
def test_precharge_moves_with_the_gas_at_constant_volume(T_C):
    """p0_abs T / T_charge with p0 = 10 MPa gauge set at 20 degC, p_atm 101325 Pa."""
    q = P.at_gas_temperature(T_C + 273.15)
    hand = (10e6 + 101325.0) * (T_C + 273.15) / 293.15 - 101325.0
    assert q.accumulator.p0 == pytest.approx(hand, rel=1e-12)
    assert q.accumulator.T_charge == pytest.approx(T_C + 273.15)
    # the margin the paper's point has (0.34 MPa above the precharge) is gone at +10 K
    assert (P.p_A0 - P.at_gas_temperature(303.15).accumulator.p0) < 0.01e6


@pytest.mark.parametrize("T_C", [-31.0, 81.0, float("nan")])
def test_a_temperature_outside_the_range_is_refused(T_C):
    with pytest.raises(ParameterError, match="-30..80 degC"):
        P.at_gas_temperature(T_C + 273.15)


def test_a_warm_gas_makes_the_margin_negative_and_the_run_says_so(tmp_path, capsys):
    """At 40 degC legs 3 and 4 (the lighter rear legs) lose their margin at rest: a warning
    per leg names the precharge above p_A, and the sidecar's margins are the run's least
    p_A minus the warm precharge, computed here from the file."""
    out = tmp_path / "P.csv"
    assert main(["platform", "simulate", "--operating-point", "paper", "--scenario", "impact",
                 "--t-end", "0.2", "--rigid-feet", "--gas-temperature", "40",
                 "-o", str(out)]) == 0
    err = capsys.readouterr().err
    side = json.loads(out.with_name("P.csv.json").read_text())
    run = pd.read_csv(out)
    p0 = (10e6 + 101325.0) * 313.15 / 293.15 - 101325.0
    margin = side["metrics"]["accumulator_margin_Pa"]
    lines = [ln for ln in err.splitlines() if "accumulator precharge" in ln]
    assert len(lines) == 1, err
    named = {int(v) for v in re.search(r"on legs ([\d, ]+) \(", lines[0]).group(1).split(",")}
    for i in range(1, 5):
        assert margin[i - 1] == pytest.approx(run[f"pA{i}"].min() - p0, abs=1.0)
        inactive = run[f"pA{i}"].iloc[0] < p0
        assert (i in named) == inactive
    assert min(margin) < 0 < max(margin)
    assert side["input"]["gas_temperature_C"] == 40.0
    assert side["input"]["precharge_per_leg_Pa"] == pytest.approx([p0] * 4)


def test_bad_gas_temperature_flag(tmp_path, capsys):
    out = tmp_path / "P.csv"
    assert main(["platform", "simulate", "--scenario", "impact", "--gas-temperature", "95",
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--gas-temperature 95" in err[0] and "-30..80 degC" in err[0]
    assert not out.exists()


def test_the_compare_table_carries_each_legs_margin(tmp_path):
    """platform compare: the coupled rows' margins are their runs' least p_A minus the
    precharge; the isolated legs' their own; at the file's precharge and 20 degC every
    margin of the default machine is positive (the paper's point)."""
    out = tmp_path / "C.csv"
    assert main(["platform", "compare", "--operating-point", "paper", "--scenarios", "impact",
                 "--rigid-feet", "-o",
                 str(out)]) == 0
    df = pd.read_csv(out)
    assert "accumulator_margin_Pa" in df.columns
    assert (df["accumulator_margin_Pa"] > 0).all()
    assert np.isfinite(df["accumulator_margin_Pa"]).all()


def test_one_leg_at_the_papers_point_loses_its_margin_10_K_warmer(tmp_path, capsys):
    """The default leg's static p_A is 0.34 MPa above the 10 MPa precharge; 10 K warmer the
    isochoric precharge is 0.345 MPa higher: the margin is gone, the run says so."""
    prof = tmp_path / "X.csv"
    assert main(["profile", "pulse", "--t-end", "0.3", "-o", str(prof)]) == 0
    margins = {}
    for T in (20, 30):
        out = tmp_path / f"S{T}.csv"
        assert main(["simulate", "--profile", str(prof), "--gas-temperature", str(T),
                     "-o", str(out)]) == 0
        err = capsys.readouterr().err
        side = json.loads(out.with_name(out.name + ".json").read_text())
        p0 = (10e6 + 101325.0) * (T + 273.15) / 293.15 - 101325.0
        hand = pd.read_csv(out)["pA"].min() - p0
        margins[T] = side["accumulator_margin_Pa"]
        assert margins[T] == pytest.approx(hand, abs=1.0)
        assert ("accumulator precharge" in err) == (T == 30)
    assert margins[20] > 0.3e6 and margins[30] < 0
