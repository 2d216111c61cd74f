"""The comparison study (studies.lqg_compare) on a small grid, and the delta_p / J targets."""

import numpy as np
import pytest

from controllers.fixed import PASSIVE_GRID
from controllers.lqg_loop import simulate_lqg
from hydraulics.model import ModelOptions
from hydraulics.simulate import simulate
from loads import profiles
from lqg.design import design_lqg
from rbs_base.errors import ParameterError
from studies.lqg_compare import COLUMNS, FORCES, compare, tradeoff


@pytest.fixture(scope="module")
def table():
    return compare(forces=(1000.0, 3000.0), passive_grid=(0.5, 1.0, 5.0, 10.0),
                   include_irregular=False, include_robot=False, t_end=0.8, workers=1,
                   progress=False)


def test_columns_and_rows(table):
    assert tuple(table.columns) == COLUMNS
    assert len(table) == 2 * (1 + 4 + 1)
    for sc in ("force_1000", "force_3000"):
        g = table[table["scenario"] == sc]
        assert list(g["controller"]) == ["none"] + ["passive"] * 4 + ["lqg"]
        assert g.loc[g["controller"] == "passive", "u_V"].tolist() == [0.5, 1.0, 5.0, 10.0]
        assert g.loc[g["controller"] != "passive", "u_V"].isna().all()
    steps = ["step_time_median_s", "step_time_p99_s"]
    margin = "accumulator_margin_Pa"
    assert np.isfinite(table.drop(columns=["scenario", "controller", "u_V", *steps, margin])
                       .to_numpy(dtype=float)).all()
    # step times only for the controller with an online step
    assert (table[steps].notna().all(axis=1) == (table["controller"] == "lqg")).all()
    # the margin only with the damper; at most the static p_A's, (W + A_B p_B0) / A_A - p0
    # by hand (the run starts there; its least p_A can only be lower)
    from hydraulics.params import HSDParams

    p = HSDParams()
    at_rest = (p.load.W + p.A_B * p.p_B0) / p.A_A - p.accumulator.p0
    assert (table[margin].isna() == (table["controller"] == "none")).all()
    damped = table.loc[table["controller"] != "none", margin]
    assert (damped <= at_rest * (1 + 1e-9)).all() and (damped > -p.accumulator.p0).all()


def test_fully_open_valve_has_the_least_delta_p_and_the_largest_dy(table):
    """docs/model.md §6: a valve can only add resistance, so 10 V wins on delta_p and pays
    with the largest position deviation of the passive grid."""
    for _, g in table.groupby("scenario"):
        pas = g[g["controller"] == "passive"]
        assert pas.loc[pas["delta_p"].idxmin(), "u_V"] == 10.0
        assert pas.loc[pas["peak_dy_m"].idxmax(), "u_V"] == 10.0


def test_lqg_beats_its_best_fixed_command_on_its_own_design_cost(table):
    """J_design (Eq. 52 with the input term) favours the LQG: the artifact the common
    J_eval removes (docs/control.md)."""
    for _, g in table.groupby("scenario"):
        best = g.loc[g["controller"] == "passive", "J_design"].min()
        assert g.loc[g["controller"] == "lqg", "J_design"].item() < best


def test_default_design_halves_delta_p_against_no_damper():
    """The default design (nominal 5 V, open fall-back) halves delta_p on a 1 kN pulse."""
    d = design_lqg()
    prof = profiles.pulse(amplitude=1000.0, duration=0.2, t_end=0.6)
    none = simulate(d.model.params, profile=prof, options=ModelOptions(damper="none"))
    lqg = simulate_lqg(d, profile=prof, seed=0)
    assert lqg.metrics.delta_p <= 0.5 * none.metrics.delta_p


@pytest.mark.parametrize("kw, msg", [
    (dict(passive_grid=()), "passive_grid is empty"),
    (dict(passive_grid=(0.0, 5.0)), "outside"),
    (dict(passive_grid=(11.0,)), "outside"),
    (dict(forces=(-5.0,)), "shock force"),
    (dict(forces=(), include_irregular=False, include_robot=False), "no scenario"),
])
def test_bad_input(kw, msg):
    base = dict(forces=(1000.0,), include_irregular=False, include_robot=False, t_end=0.3,
                workers=1, progress=False)
    base.update(kw)
    with pytest.raises(ParameterError, match=msg):
        compare(**base)


@pytest.fixture(scope="module")
def study():
    """The full study: every force of the set, the irregular train and the robot
    window, the default (requirement-derived) weights and the full 0.5-10 V grid."""
    return compare(forces=FORCES, workers=1, progress=False)


def _ratios(study, sc):
    g = study[study["scenario"] == sc]
    pas = g[g["controller"] == "passive"]
    lqg = g[g["controller"] == "lqg"].iloc[0]
    none = g[g["controller"] == "none"].iloc[0]
    return lqg.J_design / pas["J_design"].min(), lqg.delta_p / none.delta_p


PULSES = [f"force_{F:g}" for F in FORCES]


def test_study_has_every_scenario(study):
    assert list(dict.fromkeys(study["scenario"])) == [*PULSES, "irregular", "robot"]
    assert len(study) == 8 * (1 + len(PASSIVE_GRID) + 1)


@pytest.mark.parametrize("sc", PULSES)
def test_target_J_no_higher_than_best_fixed_command_on_pulses(study, sc):
    assert _ratios(study, sc)[0] <= 1.01


@pytest.mark.parametrize("sc", ["irregular", "robot"])
def test_target_J_below_best_fixed_command_on_irregular_and_robot(study, sc):
    assert _ratios(study, sc)[0] < 1.0


@pytest.mark.parametrize("sc", [p for p in PULSES if p not in ("force_250", "force_500")])
def test_target_halves_delta_p_against_no_damper(study, sc):
    assert _ratios(study, sc)[1] <= 0.5


# On the small pulses the target was missed (ratio 0.53-0.55) with the chattering mapping;
# the rest band that removes the chatter meets it (docs/control.md).


@pytest.mark.parametrize("sc", ["force_250", "force_500"])
def test_target_halves_delta_p_on_a_small_pulse(study, sc):
    assert _ratios(study, sc)[1] <= 0.5


def test_tradeoff_shares_by_hand(table):
    """r = (A_A dp_A,peak + k_B dy_peak) / dF from the raw leg numbers (docs/model.md §4)."""
    import math

    A_A = math.pi / 4 * 0.05**2
    A_B = A_A - math.pi / 4 * 0.028**2
    V_B = 0.1e-3 + A_B * (1.25 - 0.6)  # dead volume + rod side at y_s = 0.6 m
    k_B = A_B**2 / (V_B / 1800e6)
    assert k_B == pytest.approx(3.35e6, rel=2e-3)
    tr = tradeoff(table)
    assert list(tr.columns) == ["scenario", "controller", "u_V", "dF_N", "pressure_share",
                                "rod_share", "line_ratio"]
    assert len(tr) == len(table)  # only pulses in this table
    row, src = tr.iloc[3], table.iloc[3]
    p_set = src.peak_pA / (1 + src.delta_p)
    assert row.dF_N == 1000.0
    assert row.pressure_share == pytest.approx(A_A * (src.peak_pA - p_set) / 1000.0, rel=1e-9)
    assert row.rod_share == pytest.approx(k_B * src.peak_dy_m / 1000.0, rel=1e-3)
    with pytest.raises(ParameterError, match="no force_<N>"):
        tradeoff(table.assign(scenario="irregular"))
    with pytest.raises(ParameterError, match="columns"):
        tradeoff(table.drop(columns=["peak_dy_m"]))


def test_no_run_gets_below_the_quasi_static_line(study):
    """Force balance m y'' + b y' = dF - A_A dp_A - k_B dy: at a pulse's plateau every
    controller is on the line, so the peaks give r >= 1; none, passive and LQG alike."""
    tr = tradeoff(study)
    assert set(tr["scenario"]) == set(PULSES)
    assert (tr["line_ratio"] > 1.0).all()
    # the undamped leg (closed chamber A, lightly damped): close to the step response's 2
    none = tr[tr["controller"] == "none"]["line_ratio"]
    assert ((none > 1.8) & (none <= 2.0)).all()


def test_design_about_best_passive_is_a_named_fixed_point():
    """Named result (design, J_passive); its nominal command is the least-J fixed
    command under its own design, J_passive re-evaluated here with lqr_cost."""
    import dataclasses

    from hydraulics.model import build_model
    from hydraulics.params import HSDParams
    from lqg.cost import lqr_cost
    from studies.lqg_compare import BestPassiveDesign, design_about_best_passive

    p = HSDParams()
    prof = profiles.pulse(amplitude=1000.0, duration=0.2, start=0.1, W=p.load.W, t_end=0.6)
    model = build_model(p, ModelOptions())
    runs = {u: simulate(model, profile=prof, u=u) for u in (0.5, 2.0, 10.0)}
    res = design_about_best_passive(p, runs, W=p.load.W)
    assert isinstance(res, BestPassiveDesign)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.design = None
    J = {u: lqr_cost(res.design, s) for u, s in runs.items()}
    assert res.J_passive == pytest.approx(J, rel=1e-12)
    assert res.design.semiactive.u_nom == min(J, key=J.get)
