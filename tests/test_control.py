"""Honest evaluation: J_eval by hand, valve wear, the bound, the gap summary, the CLI."""

import json

import numpy as np
import pandas as pd
import pytest

from controllers.evaluation import (
    EvalWeights,
    eval_horizon,
    j_eval,
    rest_jumps,
    sim_j_eval,
    valve_jumps_per_s,
)
from controllers.lqg_loop import simulate_lqg
from controllers.optimal import optimal_bound, optimal_schedule
from controllers.registry import controller_info
from hydraulics.params import HSDParams
from loads import profiles
from lqg.design import design_lqg
from lqg.semiactive import SEMIACTIVE
from rbs_base.errors import SolverError
from rbs_hsd.cli import main
from rbs_hsd.plotting.comparison_figures import envelope_excess
from studies.lqg_compare import compare, gap_summary


def test_j_eval_by_hand():
    """Three samples at 1 ms; deviations from the first sample over x_max, squared, summed."""
    t = np.array([0.0, 1e-3, 2e-3])
    y = np.array([0.0, 0.88e-3, -1.76e-3])     # 0, 1, -2 y_max
    v = np.array([0.01, 0.07, 0.01])          # 0, 1, 0 v_max
    pA = np.array([10e6, 10.3e6, 10e6])       # 0, 1, 0 (3 % of 10 MPa)
    qc = np.array([0.0, 0.0, 38.0 / 6e4 * 3])  # 0, 0, 3 qc_max
    J = j_eval(t=t, y=y, v=v, pA=pA, qc=qc, p_set=10e6, horizon=2e-3)
    assert J == pytest.approx((1 + 4) + 1 + 1 + 9, rel=1e-12)
    # two legs: their terms add, each p_A against its own p_set
    J2 = j_eval(t=t, y=np.column_stack([y, y]), v=np.column_stack([v, v]),
                pA=np.column_stack([pA, pA * 2]), qc=np.column_stack([qc, qc]),
                p_set=[10e6, 20e6], horizon=2e-3)
    assert J2 == pytest.approx(2 * J, rel=1e-12)
    with pytest.raises(Exception, match="before the J_eval horizon"):
        j_eval(t=t, y=y, v=v, pA=pA, p_set=10e6, horizon=1.0)


def test_horizons_and_weights():
    assert eval_horizon("force_250", 1.0) == 2.0 and eval_horizon("force_5000", 3.0) == 2.0
    assert eval_horizon("irregular", 5.0) == 5.0 and eval_horizon("robot", 2.0) == 2.0
    w = EvalWeights()
    np.testing.assert_allclose(w.scales(10.34e6), [0.88e-3, 0.06, 0.3102e6, 38 / 6e4])


def test_valve_jumps_and_rest_jumps_by_hand():
    t = np.arange(6) * 1e-3
    u = np.array([0.0, 0.5, 2.0, 2.0, 0.0, 0.9])  # jumps > 1 V at samples 2 and 4
    assert valve_jumps_per_s(t, u) == pytest.approx(2 / 5e-3)
    F = np.array([0, 0, 0, 5, 5, 5.0])  # the load changes at t = 3 ms
    # before 3 ms: the jump at 2 ms; after 3 ms + 0.5 ms settling: the one at 4 ms
    assert rest_jumps(t, u, F, settling_s=0.5e-3) == 2
    assert rest_jumps(t, u, F, settling_s=5e-3) == 1


@pytest.fixture(scope="module")
def pulse():
    return HSDParams(), profiles.pulse(amplitude=1000.0, start=0.1, duration=0.2, t_end=2.0)


@pytest.fixture(scope="module")
def runs(pulse):
    p, prof = pulse
    passive = controller_info("passive")
    fixed = {u: passive.run(p, prof, u=u) for u in (0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 10.0)}
    d = design_lqg(p, u0=1.0, semiactive=SEMIACTIVE)
    lqg = simulate_lqg(d, profile=prof, seed=0).sim
    none = controller_info("none").run(p, prof)
    return fixed, lqg, none


@pytest.fixture(scope="module")
def bound(pulse, runs):
    p, prof = pulse
    fixed, lqg, _ = runs
    Js = {u: sim_j_eval(s, horizon=2.0) for u, s in fixed.items()}
    u_best = min(Js, key=Js.get)
    return optimal_schedule(p, prof, horizon=2.0, starts={"best fixed": u_best, "lqg": lqg.u}), Js


def test_no_controller_beats_the_bound(runs, bound):
    opt, Js = bound
    _fixed, lqg, none = runs
    for J in [*Js.values(), sim_j_eval(lqg, horizon=2.0), sim_j_eval(none, horizon=2.0)]:
        assert opt.J_eval <= J
    # on this leg the bound is close to the best fixed command (about 7 % below)
    assert 0.85 < opt.J_eval / min(Js.values()) < 0.97
    assert (opt.u >= 0).all() and (opt.u <= 10).all()


def test_the_bound_resimulated_matches_the_optimiser(bound):
    opt, _ = bound
    assert opt.J_eval == pytest.approx(opt.J_optimizer, rel=1e-4)
    assert set(opt.starts) == {"best fixed", "lqg"}
    assert opt.J_eval == min(opt.starts.values())


def test_the_bound_leaves_out_a_start_that_does_not_resimulate():
    """A start whose schedule fails to re-simulate is named and skipped; the bound is the
    other start's, the same as when it alone was given; with none left it is an error."""
    from hydraulics.model import ModelOptions, build_model, equilibrium
    from hydraulics.simulate import simulate

    p = HSDParams()
    model = build_model(p, ModelOptions(valve_lag=True))
    t = 1e-3 * np.arange(201)
    F = p.load.W + np.where((t >= 0.03) & (t < 0.10), 1000.0, 0.0)
    x0 = equilibrium(model, W=float(F[0]), u=0.0)
    w = EvalWeights()
    scale = w.scales(float(x0[model.index("pA")]))

    def resim(u, x):
        if u[0, 0] > 5.0:    # the "bad" start's schedule (it stays near 10 V)
            raise SolverError("Newton did not converge at 0.1 s (a stand-in)")
        return simulate(model, profile=(t, F), u=u[:, 0], x0=x)

    def bound(starts):
        return optimal_bound(model, t=t, loads=F, x_start=x0, starts=starts, scale=scale,
                             resim=resim, j_eval=lambda s: sim_j_eval(s, horizon=0.2))

    both = bound({"good": 1.0, "bad": 10.0})
    alone = bound({"good": 1.0})
    assert both.best_start == "good" and set(both.failed_starts) == {"bad"}
    assert "Newton did not converge" in both.failed_starts["bad"]
    assert np.isnan(both.starts["bad"]) and both.J_eval == alone.J_eval
    np.testing.assert_array_equal(both.u, alone.u)
    assert alone.failed_starts == {}
    with pytest.raises(SolverError, match="no start's optimal schedule re-simulates .*bad"):
        bound({"bad": 10.0})


def test_a_stored_schedule_is_the_one_solved_and_any_change_of_input_solves_again(
        monkeypatch):
    """Each start's optimised schedule is kept in the cache: read back, it is the solved
    one to the bit (and the J_eval re-simulated from it the same); its name changes with
    every input the optimisation depends on."""
    import hydraulics.build_cache as bc
    from controllers.optimal import _stored_path
    from hydraulics.model import ModelOptions, build_model, equilibrium
    from hydraulics.simulate import simulate

    p = HSDParams()
    model = build_model(p, ModelOptions(valve_lag=True))
    t = 1e-3 * np.arange(151)
    F = p.load.W + np.where((t >= 0.03) & (t < 0.08), 800.0, 0.0)
    x0 = equilibrium(model, W=float(F[0]), u=0.0)
    scale = EvalWeights().scales(float(x0[model.index("pA")]))

    def bound():
        return optimal_bound(model, t=t, loads=F, x_start=x0, starts={"fixed": 1.5},
                             scale=scale,
                             resim=lambda u, x: simulate(model, profile=(t, F), u=u[:, 0], x0=x),
                             j_eval=lambda s: sim_j_eval(s, horizon=0.15))

    with monkeypatch.context() as m:
        m.setattr(bc, "load_arrays", lambda path: None)     # nothing stored: solve
        solved = bound()
    read = bound()
    assert solved.stored_starts == () and read.stored_starts == ("fixed",)
    np.testing.assert_array_equal(read.u, solved.u)
    assert read.J_eval == solved.J_eval and read.iterations == solved.iterations > 0
    assert np.ptp(solved.u) > 0.1          # an optimised schedule, not the start

    L = F.reshape(-1, 1)
    u0 = np.full((150, 1), 1.5)
    args = {"dt": 1e-3, "x0": x0, "loads": L, "u_start": u0, "scale": scale, "u_max": 10.0}
    base = _stored_path(model, **args)
    assert _stored_path(model, **args) == base
    for k, v in (("dt", 2e-3), ("x0", x0 * (1 + 1e-12)), ("loads", L + 1e-9),
                 ("u_start", u0 + 1e-9), ("scale", scale * 2), ("u_max", 9.0)):
        assert _stored_path(model, **{**args, k: v}) != base, k
    other = build_model(HSDParams(), ModelOptions(valve_lag=True, damper="none"))
    assert _stored_path(other, **args) != base


def test_no_command_jump_at_rest_and_the_chatter_it_replaced(pulse):
    p, prof = pulse
    for sa, expect_chatter in ((SEMIACTIVE, False),
                               ({**SEMIACTIVE, "rest_flow": 0.0, "rate_limit": 0.0}, True)):
        sim = simulate_lqg(design_lqg(p, u0=1.0, semiactive=sa), profile=prof, seed=0).sim
        n = rest_jumps(sim.t, sim.u, sim.F_L, settling_s=sim.metrics.settling_s)
        assert (n > 10) if expect_chatter else (n == 0)


def test_gap_summary_by_hand():
    rows = []
    for sc, scale in (("a", 1.0), ("b", 10.0)):
        for u, J in ((1.0, 10.0), (2.0, 12.0), (3.0, 20.0)):
            rows.append({"scenario": sc, "controller": "passive", "u_V": u, "J_eval": J * scale})
        rows.append({"scenario": sc, "controller": "lqg", "u_V": np.nan, "J_eval": 11.0 * scale})
        rows.append({"scenario": sc, "controller": "optimal", "u_V": np.nan, "J_eval": 9.0 * scale})
    t = pd.DataFrame(rows).assign(delta_p=0.01, peak_dy_m=1e-4, valve_jumps_per_s=0.0)
    # b's best fixed is 3 V instead: single setting = least mean of J / J_best
    t.loc[(t.scenario == "b") & (t.u_V == 3.0), "J_eval"] = 95.0
    g = gap_summary(t).set_index(["scenario", "controller"])
    # means of J/J_best: 1 V (1 + 100/95)/2 = 1.026, 2 V (1.2 + 1.263)/2, 3 V (2 + 1)/2
    assert g.loc[("a", "lqg"), "u_single_V"] == 1.0
    assert g.loc[("b", "passive (best fixed)"), "u_best_fixed_V"] == 3.0
    assert g.loc[("a", "lqg"), "gap_closed"] == pytest.approx((10 - 11) / (10 - 9))
    assert g.loc[("b", "lqg"), "gap_closed"] == pytest.approx((100 - 110) / (100 - 90))
    assert g.loc[("b", "passive (best fixed)"), "gap_closed"] == pytest.approx(0.5)
    assert g.loc[("a", "optimal"), "gap_closed"] == pytest.approx(1.0)
    # from the best fixed command (b: 95, the 3 V row) to the bound (90)
    assert g.loc[("b", "lqg"), "gap_closed_fixed"] == pytest.approx((95 - 110) / (95 - 90))
    assert g.loc[("b", "passive (best fixed)"), "gap_closed_fixed"] == pytest.approx(0.0)


def test_envelope_excess_by_hand():
    pas = pd.DataFrame({"peak_dy_m": [1e-4, 2e-4, 4e-4], "delta_p": [0.04, 0.02, 0.01]})
    assert envelope_excess(pas, 3e-4, 0.03) == pytest.approx(0.03 / 0.015 - 1)
    assert envelope_excess(pas, 2e-4, 0.02) == pytest.approx(0.0)
    assert np.isnan(envelope_excess(pas, 5e-4, 0.01))


def test_lqg_compare_has_the_new_columns_and_the_bound_below_everything():
    t = compare(forces=(500.0,), passive_grid=(0.5, 1.0, 2.0, 10.0), include_irregular=False,
                include_robot=False, workers=1, progress=False,
                controllers=("none", "passive", "lqg", "optimal"))
    assert list(t["controller"]) == ["none"] + ["passive"] * 4 + ["lqg", "optimal"]
    J = t.set_index("controller")["J_eval"]
    assert (J["optimal"] <= t["J_eval"]).all()
    # J_design is the LQG design's own cost: finite for every row with the LQG present
    assert np.isfinite(t["J_design"]).all()


def test_control_cli_compare_and_simulate(tmp_path, capsys):
    out = tmp_path / "C.csv"
    assert main(["control", "compare", "--controllers", "passive,optimal", "--forces", "250",
                 "--scenarios", "force_250", "--grid-step", "2.5", "--no-progress",
                 "-o", str(out)]) == 0
    so = capsys.readouterr().out
    assert "gap closed" in so and "best single setting" in so
    df = pd.read_csv(out)
    assert set(df["controller"]) == {"passive", "optimal"}
    assert df.loc[df.controller == "optimal", "J_eval"].item() <= df["J_eval"].min()
    side = json.loads((tmp_path / "C.csv.json").read_text())
    assert side["kind"] == "compare" and side["gap_summary"]
    prof = tmp_path / "X.csv"
    profiles.pulse(amplitude=800.0, start=0.05, duration=0.1, t_end=0.4).to_dataframe().to_csv(
        prof, index=False)
    for ctrl, extra in (("passive", ["--u", "2"]), ("lqg", []), ("none", [])):
        r = tmp_path / f"R_{ctrl}.csv"
        assert main(["control", "simulate", "--controller", ctrl, "--profile", str(prof),
                     *extra, "-o", str(r)]) == 0, ctrl
        d = pd.read_csv(r)
        assert {"t", "y", "pA", "u", "yhat", "pAhat"} <= set(d.columns)
        side = json.loads((tmp_path / f"R_{ctrl}.csv.json").read_text())
        assert "J_eval" in side["metrics"] and side["kind"] == "controller_run"
        # estimates are empty for the controllers that make none; the file still plots,
        # and its legends name the estimates only where they are drawn
        assert main(["plot", str(r), "-o", str(r.with_suffix(".png"))]) == 0, ctrl
        from rbs_hsd.plotting.figures import figure_for

        fig = figure_for(side["kind"], d, sidecar=side)
        labels = [x.get_text() for ax in fig.axes if ax.get_legend()
                  for x in ax.get_legend().get_texts()]
        assert any("estimate" in s for s in labels) == (ctrl == "lqg"), (ctrl, labels)
    capsys.readouterr()


@pytest.mark.parametrize("argv, msg", [
    (["compare", "--controllers", "lqg,skyhook"], "unknown controller 'skyhook'"),
    (["compare", "--scenarios", "force_7"], "unknown scenario 'force_7'"),
    (["compare", "--grid-step", "0"], "--grid-step"),
    (["simulate", "--controller", "passive", "--profile", "{prof}"], "needs --u"),
    (["simulate", "--controller", "skyhook", "--profile", "{prof}"], "--controller 'skyhook'"),
])
def test_control_cli_bad_input(tmp_path, capsys, argv, msg):
    prof = tmp_path / "X.csv"
    profiles.pulse(amplitude=800.0, start=0.05, duration=0.1, t_end=0.2).to_dataframe().to_csv(
        prof, index=False)
    out = tmp_path / "o.csv"
    argv = [a.replace("{prof}", str(prof)) for a in argv]
    assert main(["control", *argv, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
