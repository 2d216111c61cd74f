"""The rod-side preload: a pressure-reducing and relieving valve on each B line, regulating
or charging chamber B to a set pressure; the statics by hand, the regulation, the energy
balance, the bad input."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from hydraulics.energy import energy_balance
from hydraulics.model import ModelOptions, build_model
from hydraulics.params import HSDParams
from hydraulics.simulate import simulate
from loads.profiles import pulse
from rbs_hsd.cli import main

P = HSDParams()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    d = tmp_path_factory.mktemp("pre")
    for mode in ("regulated", "charged"):
        f = d / f"{mode}.csv"
        assert main(["platform", "simulate", "--scenario", "estop", "--rigid-feet",
                     "--t-end", "0.9", "--rod-preload", "12e6", "--rod-preload-mode", mode,
                     "-o", str(f)]) == 0
        out[mode] = (pd.read_csv(f), json.loads(f.with_name(f.name + ".json").read_text()))
    return out


@pytest.mark.parametrize("mode", ["regulated", "charged"])
def test_at_rest_the_rod_side_is_at_the_preload_and_p_A_carries_the_rest(runs, mode):
    """p_B = 12 MPa in every leg; p_A = (F + A_B p_B) / A_A with F the leg's axial force."""
    df, side = runs[mode]
    assert side["input"]["rod_side"] == ("preload" if mode == "regulated" else "locked")
    for i in range(1, 5):
        assert df[f"pB{i}"].iloc[0] == pytest.approx(12e6, rel=1e-9)
        hand = (df[f"foot{i}"].iloc[0] + P.A_B * 12e6) / P.A_A
        assert df[f"pA{i}"].iloc[0] == pytest.approx(hand, rel=1e-6)


def test_the_regulating_valve_holds_p_B_and_the_charged_leg_does_not(runs):
    """Through the e-stop the regulated rod side stays within 0.5 % of its set pressure
    (measured 0.2 %), the charged and locked one swings as a closed chamber (> 5 %)."""
    reg, _ = runs["regulated"]
    chg, _ = runs["charged"]
    for i in range(1, 5):
        assert np.abs(reg[f"pB{i}"] - 12e6).max() < 0.005 * 12e6
    assert max(np.abs(chg[f"pB{i}"] - 12e6).max() for i in range(1, 5)) > 0.05 * 12e6


def test_energy_balance_with_the_rod_side_regulated_closes():
    """The oil exchanged with the valve's source carries its energy K expm1(p_B/K) per
    volume: work of the load = stored + dissipated + that exchange, 1 kN pulse."""
    m = build_model(P, ModelOptions(rod_side="preload"))
    r = simulate(m, profile=pulse(amplitude=1000.0, start=0.05, duration=0.2, t_end=0.6),
                 u=2.0, dt=2e-4)
    eb = energy_balance(m, t=r.t, x=r.x, outputs=r.outputs, F_L=r.F_L)
    assert eb["relative"] < 1e-4 and eb["tank"] != 0.0


@pytest.mark.parametrize("argv, why", [
    (["--rod-preload", "3e7"], "(0, 2.5e+07] Pa gauge"),
    (["--rod-preload", "1e7", "--rod-side", "tank"], "--rod-side tank does not apply"),
])
def test_bad_preload(tmp_path, capsys, argv, why):
    out = tmp_path / "P.csv"
    assert main(["platform", "simulate", "--scenario", "impact", *argv, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and why in err[0], err
    assert not out.exists()
