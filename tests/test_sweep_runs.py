"""Run functions (static stiffness, passive shock) and the one-at-a-time sensitivity study."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import pytest

from rbs_base.errors import ParameterError
from rbs_hsd.sweep.runs import (
    RUNS,
    get_run,
    passive_shock_run,
    static_stiffness_run,
)
from rbs_hsd.sweep.sensitivity import sensitivity, sensitivity_for_run, tornado_png

# Paper Sec. 2.3 / 3.1 numbers and the assumed defaults of hydraulics.params
K = 1.8e9
A_A = math.pi * 0.05**2 / 4
A_B = math.pi * (0.05**2 - 0.028**2) / 4
V_A = 1e-4 + A_A * 0.6  # dead volume 0.1 L + piston side at y_s = 0.6 m
V_B = 1e-4 + A_B * (1.25 - 0.6)
P_ATM = 101325.0
P_A0 = (7500.0 + A_B * 9.5e6) / A_A  # W = 7.5 kN, p_B0 = 9.5 MPa (docs/model.md §4)


def test_stiffness_closed_valve_is_the_oil_spring():
    r = static_stiffness_run({"u": 0.0})
    assert r["p_A0"] == pytest.approx(P_A0, rel=1e-12)
    assert r["p_A0"] == pytest.approx(10.34e6, rel=1e-3)  # "p_A0 = 10.3 MPa", docs/model.md §4
    assert r["k_A"] == pytest.approx(A_A**2 * K / V_A, rel=1e-12)
    assert r["k_B"] == pytest.approx(3.4e6, rel=0.02)  # docs/model.md §4
    assert r["C_a"] == 0.0 and r["accumulator_active"] is False
    k = A_A**2 * K / V_A + A_B**2 * K / V_B
    assert r["f_n"] == pytest.approx(math.sqrt(k / 750.0) / (2 * math.pi), rel=1e-12)


def test_stiffness_open_valve_adds_the_polytropic_accumulator():
    r = static_stiffness_run({"u": 5.0})
    p0 = 10e6 + P_ATM
    C_a = 1e-3 * p0 ** (1 / 1.4) / (1.4 * (P_A0 + P_ATM) ** (1 + 1 / 1.4))  # docs/model.md §2
    assert r["C_a"] == pytest.approx(C_a, rel=1e-9)
    assert r["k_A"] == pytest.approx(A_A**2 / (V_A / K + C_a), rel=1e-9)
    assert r["accumulator_active"] is True
    # below the precharge the diaphragm is seated: only 10 mL of oil under it (assumed)
    low = static_stiffness_run({"u": 5.0, "W": 5000.0})
    assert low["accumulator_active"] is False
    assert low["C_a"] == pytest.approx(1e-5 / K, rel=1e-9)


def test_passive_run_without_shock_stays_at_rest():
    r = passive_shock_run({"F": 0.0, "t_end": 0.3})
    assert abs(r["delta_p"]) < 1e-6 and r["peak_dy_m"] < 1e-8
    assert r["p_set"] == pytest.approx(P_A0, rel=1e-6)


def test_passive_run_closed_valve_bounded_by_the_oil_spring():
    # closed valve: quasi-static rise dp_A = F k_A / ((k_A + k_B) A_A); a lightly damped
    # second-order response to a step peaks between 1x and 2x its static value
    r = passive_shock_run({"u": 0.0, "F": 1000.0, "t_end": 0.3})
    k_A, k_B = A_A**2 * K / V_A, A_B**2 * K / V_B
    static = 1000.0 * k_A / ((k_A + k_B) * A_A) / P_A0
    assert static < r["delta_p"] < 2.0 * static * 1.01
    # an open valve lets the accumulator take oil: a lower pressure peak (docs/model.md §5)
    open_ = passive_shock_run({"u": 10.0, "F": 1000.0, "t_end": 0.3})
    assert open_["delta_p"] < 0.5 * r["delta_p"]
    assert open_["accumulator_active"] is True


def test_runs_refuse_bad_parameters():
    spec = get_run("passive")
    with pytest.raises(ParameterError, match="unknown parameter 'nope'"):
        spec.check_point({"nope": 1.0})
    with pytest.raises(ParameterError, match="fields of \\[valve\\]"):
        spec.check_point({"valve.nope": 1.0})
    with pytest.raises(ParameterError, match="outside its admissible range"):
        spec.check_point({"u": 12.0})
    with pytest.raises(ParameterError, match="p_A0"):  # 100 kN: p_A0 = 57 MPa > 25 MPa rating
        spec.check_point({"W": 1e5})
    with pytest.raises(ParameterError, match="unknown run"):
        get_run("nope")
    # the lazy LQG hook resolves to rbs_hsd.sweep.lqg_run's spec
    assert get_run("lqg").name == "lqg"


def test_a_lazy_run_that_cannot_be_imported_is_reported(monkeypatch):
    monkeypatch.setitem(RUNS, "ghost", "lqg.no_such_module:RUN_SPEC")
    with pytest.raises(ParameterError, match="not available"):
        get_run("ghost")


def test_sensitivity_of_stiffness_to_mass_and_dead_volume(tmp_path):
    res = sensitivity_for_run(get_run("stiffness"), names=["m", "V_B0"], progress=False)
    t = res.table.set_index(["metric", "parameter"])
    # f_n ~ 1/sqrt(m): exact relative changes at m = 300 and 1500 kg (default 750 kg)
    assert t.loc[("f_n", "m"), "change_low"] == pytest.approx(math.sqrt(750 / 300) - 1, rel=1e-12)
    assert t.loc[("f_n", "m"), "change_high"] == pytest.approx(math.sqrt(750 / 1500) - 1, rel=1e-12)
    # the mass does not enter the static stiffness; the rod-side dead volume does
    assert t.loc[("k_static", "m"), "swing"] == 0.0
    assert t.loc[("k_static", "V_B0"), "value_high"] < res.baseline["k_static"]
    assert len(res.runs) == 1 + 2 * 2
    png = tornado_png(res, tmp_path / "t.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sensitivity_bad_input():
    with pytest.raises(ParameterError, match="at least one parameter"):
        sensitivity(run=static_stiffness_run, ranges={}, defaults={}, metrics=["k_A"])
    with pytest.raises(ParameterError, match="low < high"):
        sensitivity(run=static_stiffness_run, ranges={"m": (2.0, 1.0)}, defaults={"m": 1.5},
                    metrics=["k_A"])
    with pytest.raises(ParameterError, match="no default"):
        sensitivity(run=static_stiffness_run, ranges={"m": (1.0, 2.0)}, defaults={},
                    metrics=["k_A"])
    with pytest.raises(ParameterError, match="does not return"):
        sensitivity(run=static_stiffness_run, ranges={"m": (300.0, 900.0)},
                    defaults={"m": 750.0}, metrics=["J"], progress=False)
    with pytest.raises(ParameterError, match="no plausible range"):
        sensitivity_for_run(get_run("stiffness"), names=["u"])


def test_passive_run_on_a_robot_leg_load_window():
    """profile / payload switch the load to the bricklaying cycle's most loaded leg."""
    from rbs_hsd.sweep.runs import passive_shock_run, robot_window

    A_A = math.pi * 0.05**2 / 4  # m^2
    A_B = math.pi * (0.05**2 - 0.028**2) / 4  # m^2
    runs = {m: passive_shock_run({"profile": m, "t_end": 1.0}) for m in ("quintic", "trapezoidal")}
    for motion, res in runs.items():
        prof = robot_window(3.5, motion, 1.0)
        # at rest under the first row's load, p_A0 = (F_L + A_B p_B0) / A_A (docs/model.md §4)
        assert res["p_set"] == pytest.approx((prof.W + prof.F[0] + A_B * 9.5e6) / A_A,
                                             rel=1e-9)
    # the trapezoid's acceleration steps excite the leg's hydraulic mode (notebook 01)
    assert runs["trapezoidal"]["delta_p"] > 2.0 * runs["quintic"]["delta_p"]
    with pytest.raises(ParameterError, match="profile 'jerky'"):
        passive_shock_run({"profile": "jerky"})
