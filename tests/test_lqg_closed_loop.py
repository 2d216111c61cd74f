"""The LQG loop on the nonlinear plant (controllers.lqg_loop) and the cost J (lqg.cost)."""

import casadi as ca
import numpy as np
import pytest
import scipy.linalg as sla

from controllers.lqg_loop import casadi_command, mapping_numbers, simulate_lqg
from hydraulics.simulate import SimResult
from loads import profiles
from lqg.cost import lqr_cost
from lqg.design import design_lqg
from rbs_base.errors import ParameterError


@pytest.fixture(scope="module")
def design():
    return design_lqg()


@pytest.mark.parametrize("kw", [{}, {"fallback": "nominal", "q_deadband": 0.0},
                                {"compensate_lag": True, "u_min": 0.5}])
def test_casadi_mapping_is_the_numpy_mapping(kw):
    sa = design_lqg(semiactive=kw).semiactive
    dp, q, ue = ca.SX.sym("dp"), ca.SX.sym("q"), ca.SX.sym("ue")
    f = ca.Function("m", [dp, q, ue], [casadi_command(
        mapping_numbers(sa), dp, q, ue, law=sa.law,
        compensate=bool(sa.compensate_lag and sa.tau > 0))])
    rng = np.random.default_rng(3)
    D = rng.normal(scale=3e6, size=400)
    Q = rng.normal(scale=5e-4, size=400)
    Q[:20] = rng.normal(scale=1e-7, size=20)  # inside the dead band
    D[20:30] = 0.0
    U = rng.uniform(0, 10, size=400)
    got = np.array([float(f(a, b, c)) for a, b, c in zip(D, Q, U, strict=True)])
    ref = sa.command(D, Q, u_eff=U).u
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)


def test_closed_loop_runs_within_the_valve_range(design):
    prof = profiles.pulse(amplitude=3000.0, start=0.05, duration=0.2, t_end=0.4)
    r = simulate_lqg(design, profile=prof, seed=1)
    assert r.u.shape == r.sim.t.shape == (401,)
    assert np.all((r.u >= 0.0) & (r.u <= 10.0))
    assert np.isfinite(r.sim.x).all() and np.isfinite(r.x_hat).all()
    # the spool follows the command through the lag: never outside 0..10 V either
    ue = r.sim.state("u_eff")
    assert ue.min() >= -1e-9 and ue.max() <= 10.0 + 1e-9
    df = r.to_dataframe()
    assert list(df.columns) == ["t", "y", "v", "pA", "pB", "qc", "pacc", "pL", "F", "u",
                                "yhat", "pAhat"]
    assert r.metrics.J == r.J == lqr_cost(design, r.sim)
    assert r.metrics.delta_p == r.sim.metrics.delta_p > 0
    # same seed, same run; another seed, another noise
    assert simulate_lqg(design, profile=prof, seed=1).J == r.J
    assert simulate_lqg(design, profile=prof, seed=2).J != r.J


def _linear_loop(design, F_kN):
    """Assembled linear loop (design.loop.A_cl) driven by the shock, linear between samples."""
    d = design
    nz = d.A.shape[0]
    Ac, Gc = d.red.A, d.red.G
    M = np.zeros((nz + 2, nz + 2))
    M[:nz, :nz], M[:nz, nz:nz + 1], M[nz, nz + 1] = Ac, Gc, 1.0
    E = sla.expm(M * d.Tp)
    np.testing.assert_allclose(E[:nz, :nz], d.A, rtol=1e-8, atol=1e-10)
    G0, G1 = E[:nz, nz], E[:nz, nz + 1] / d.Tp
    s = np.zeros(2 * nz)
    out = [s[:nz].copy()]
    for k in range(F_kN.size - 1):
        s = d.loop.A_cl @ s
        s[:nz] += G0 * F_kN[k] + G1 * (F_kN[k + 1] - F_kN[k])
        out.append(s[:nz].copy())
    return np.array(out)


def test_small_shock_matches_the_linear_design_loop(design):
    prof = profiles.pulse(amplitude=5.0, start=0.02, duration=0.1, t_end=0.3)
    r = simulate_lqg(design, profile=prof, noise=False, actuator="ideal")
    z_nl = design.design_state(r.sim.x)
    z_lin = _linear_loop(design, r.sim.F / 1e3)
    for j, name in enumerate(("y", "v", "pA", "qc")):
        scale = np.abs(z_lin[:, j]).max()
        assert scale > 0
        err = np.abs(z_nl[:, j] - z_lin[:, j]).max() / scale
        assert err < 0.02, (name, err)


@pytest.mark.parametrize("form", ["filter", "predictor"])
def test_small_shock_with_feedthrough_matches_the_linear_loop(form):
    """K_m != 0 (Eq. 64) and either estimator form in the CasADi loop: the same states
    as the assembled linear loop of that design, whose eigenvalues are the Eq. (77)
    block and the estimator's (tests/test_lqg_design.py)."""
    d = design_lqg(K_m=[[0.02, 0.3]], form=form)
    prof = profiles.pulse(amplitude=5.0, start=0.02, duration=0.1, t_end=0.3)
    r = simulate_lqg(d, profile=prof, noise=False, actuator="ideal", compile=False)
    z_nl = d.design_state(r.sim.x)
    z_lin = _linear_loop(d, r.sim.F / 1e3)
    for j, name in enumerate(("y", "v", "pA", "qc")):
        err = np.abs(z_nl[:, j] - z_lin[:, j]).max() / np.abs(z_lin[:, j]).max()
        assert err < 0.02, (name, err)
    # the feed-through acts: without it the loop is another one
    z_plain = _linear_loop(design_lqg(form=form), r.sim.F / 1e3)
    assert np.abs(z_plain[:, 2] - z_lin[:, 2]).max() > 0.05 * np.abs(z_lin[:, 2]).max()


def test_estimation_error_matches_the_filter_covariance(design):
    """No shock: the filtered error obeys e+ = F (A e) - K_F v with F = I - K_F H, so its
    covariance solves S = F A S A^T F^T + K_F Rn K_F^T (Lyapunov); with the shock's Qn added
    the same equation must give the design's P(k|k)."""
    d = design
    KF, H, A, G = d.kalman.K_F, d.H, d.A, d.G
    Fm = np.eye(4) - KF @ H
    P_full = sla.solve_discrete_lyapunov(Fm @ A, Fm @ G @ d.Qn @ G.T @ Fm.T + KF @ d.Rn @ KF.T)
    np.testing.assert_allclose(P_full, d.kalman.P_filt, rtol=1e-6, atol=1e-12)
    S = sla.solve_discrete_lyapunov(Fm @ A, KF @ d.Rn @ KF.T)
    prof = profiles.step(amplitude=0.0, start=0.1, t_end=4.0)
    r = simulate_lqg(d, profile=prof, seed=7, actuator="ideal")
    e = r.estimation_error[200:]
    var = e.var(axis=0)
    for j in (0, 2):  # the measured channels y and pA
        assert 0.8 < var[j] / S[j, j] < 1.25, (j, var[j], S[j, j])
    assert np.all(var <= 1.25 * np.diag(d.kalman.P_filt))


def _synthetic(design, *, with_damper=True, dt=1e-3):
    d = design
    n = 6
    t = np.arange(n) * dt
    x0 = d.x0
    rng = np.random.default_rng(0)
    y = 1e-3 * rng.normal(size=n)
    v = 1e-2 * rng.normal(size=n)
    pA = x0[2] + 1e6 * rng.normal(size=n)
    pB = x0[3] + 1e5 * rng.normal(size=n)
    qc = 1e-4 * rng.normal(size=n)
    pa = x0[5] + 1e5 * rng.normal(size=n)
    dpv = 1e6 * rng.normal(size=n)
    if with_damper:
        x = np.column_stack([y, v, pA, pB, qc, pa])
        names = ("y", "v", "pA", "pB", "qc", "pa")
    else:
        x = np.column_stack([y, v, pA, pB])
        names = ("y", "v", "pA", "pB")
        qc = np.zeros(n)
        dpv = np.zeros(n)
    outs = np.zeros((n, 6))
    outs[:, 4] = dpv
    sim = SimResult(t=t, x=x, outputs=outs, u=np.zeros(n), F_L=np.zeros(n), F=np.zeros(n),
                    state_names=names, output_names=d.model.output_names, metrics=None,
                    solver_wall_s=0.0, solver={}, options=None, params=None)
    return sim, t, y, v, pA, qc, dpv


@pytest.mark.parametrize("with_damper", [True, False])
def test_lqr_cost_is_the_hand_sum(design, with_damper):
    d = design
    sim, t, y, v, pA, qc, dpv = _synthetic(d, with_damper=with_damper)
    z = np.column_stack([(y - d.x0[0]) / 1e-3, v / 1e-3, (pA - d.x0[2]) / 1e6,
                         qc / (1e-3 / 60.0)])
    w = (dpv - d.lin.R_nom * qc) / 1e6
    J_hand = sum(z[k] @ d.Q @ z[k] + d.R[0, 0] * w[k] ** 2 for k in range(t.size))
    assert lqr_cost(d, sim) == pytest.approx(J_hand, rel=1e-12)


def test_lqr_cost_resamples_at_Tp(design):
    sim, *_ = _synthetic(design, dt=0.5e-3)
    sub = SimResult(t=sim.t[::2], x=sim.x[::2], outputs=sim.outputs[::2], u=sim.u[::2],
                    F_L=sim.F_L[::2], F=sim.F[::2], state_names=sim.state_names,
                    output_names=sim.output_names, metrics=None, solver_wall_s=0.0,
                    solver={}, options=None, params=None)
    assert lqr_cost(design, sim) == pytest.approx(lqr_cost(design, sub), rel=1e-12)


def test_bad_input(design):
    prof = profiles.pulse(amplitude=100.0, t_end=0.2)
    with pytest.raises(ParameterError, match="actuator"):
        simulate_lqg(design, profile=prof, actuator="magic")
    with pytest.raises(ParameterError, match="seed"):
        simulate_lqg(design, profile=prof, seed=1.5)
    with pytest.raises(ParameterError, match="x0 must have 7"):
        simulate_lqg(design, profile=prof, x0=np.zeros(3))
    with pytest.raises(ParameterError, match="t_end"):
        simulate_lqg(design, profile=prof, t_end=5.0)
    sim, *_ = _synthetic(design)
    short = SimResult(t=sim.t[:1], x=sim.x[:1], outputs=sim.outputs[:1], u=sim.u[:1],
                      F_L=sim.F_L[:1], F=sim.F[:1], state_names=sim.state_names,
                      output_names=sim.output_names, metrics=None, solver_wall_s=0.0,
                      solver={}, options=None, params=None)
    with pytest.raises(ParameterError, match="shorter than one sample"):
        lqr_cost(design, short)


def test_in_loop_retry_uses_the_fine_step_only_where_needed(design):
    """retry_step = the coarse interval where it converged, else the fine one
    (RETRY_SUBSTEPS x the substeps, RETRY_NEWTON more Newton iterations, looped by a
    mapaccum), compared with the two unrolled interval functions."""
    from controllers.loop import RETRY_NEWTON, RETRY_SUBSTEPS, retry_step
    from controllers.lqg_loop import plant_model
    from hydraulics.integrator import interval_function
    from hydraulics.simulate import NEWTON_TOL

    plant = plant_model(design)
    step = retry_step(plant, dt=1e-3, substeps=1, newton=1)
    coarse = interval_function(plant, dt=1e-3, substeps=1, newton=1)
    fine = interval_function(plant, dt=1e-3, substeps=RETRY_SUBSTEPS,
                            newton=1 + RETRY_NEWTON)
    x0 = np.append(design.x0, 5.0)
    W = design.op.W
    cases = {"rest": (x0, 5.0, W, W), "hit": (x0, 0.5, W, W + 20e3)}
    seen = set()
    for name, (x, u, F0, F1) in cases.items():
        xn, corr, retried = (np.asarray(a, dtype=float).ravel() for a in step(x, u, F0, F1))
        xc, cc = (np.asarray(a, dtype=float).ravel() for a in coarse(x, u, F0, F1))
        xf, cf = (np.asarray(a, dtype=float).ravel() for a in fine(x, u, F0, F1))
        if cc[0] <= NEWTON_TOL:
            assert retried[0] == 0.0 and np.array_equal(xn, xc) and corr[0] == cc[0], name
            seen.add("kept")
        else:
            assert retried[0] == 1.0, name
            # same substeps and iterations; only the load interpolation's rounding differs
            np.testing.assert_allclose(xn, xf, rtol=1e-12, atol=1e-12 * np.abs(xf).max())
            assert corr[0] == pytest.approx(cf[0], rel=1e-6, abs=1e-15), name
            seen.add("retried")
    assert seen == {"kept", "retried"}  # both branches were exercised


def test_long_run_in_pieces_equals_one_piece(design):
    """A horizon longer than PIECE samples is chained from cached pieces: the same
    states as a run short enough for one piece, over the common samples."""
    from hydraulics.horizon import CHUNK

    prof = profiles.pulse(amplitude=2000.0, start=0.05, duration=0.2, t_end=1.3)
    long = simulate_lqg(design, profile=prof, seed=4)  # 1300 samples: 1024 + 256 + 16 + 4
    short = simulate_lqg(design, profile=prof, seed=4, t_end=0.9)  # 900: 512+256+128+4
    n = short.sim.t.size
    scale = np.abs(short.sim.x).max(axis=0) + 1e-12
    assert (np.abs(long.sim.x[:n] - short.sim.x) <= 1e-9 * scale).all()
    assert long.sim.t.size - 1 > CHUNK


def test_ideal_valve_tau_0_converges_and_is_the_short_lag_limit():
    """tau = 0 (no spool state, the command steps at every sample) used to fail the
    in-loop retry (the simplified Newton after a valve step converges only linearly).
    It must converge, and as the lag -> 0 the loop tends to the ideal valve's: J,
    delta_p and peak |dy| of tau = 0.1 ms within 0.5 % of tau = 0 (a physical limit,
    not a stored number); a spike-free J (the drop logged at t_k is the left limit)
    also stays near that of the default 5 ms lag."""
    from hydraulics.params import HSDParams
    from lqg.semiactive import SEMIACTIVE

    out = {}
    for tau in (0.0, 1e-4, 5e-3):
        p = HSDParams().replace(**{"valve.tau": tau})
        prof = profiles.pulse(amplitude=1000.0, start=0.1, duration=0.2, W=p.load.W,
                              t_end=0.6)
        d = design_lqg(p, W=prof.W, u0=5.0, semiactive=SEMIACTIVE)
        r = simulate_lqg(d, profile=prof, seed=0)
        assert "u_eff" not in r.sim.state_names if tau == 0 else "u_eff" in r.sim.state_names
        assert np.isfinite(r.sim.x).all() and r.sim.solver["max_newton_correction"] <= 1e-3
        out[tau] = r.metrics
    for name in ("J", "delta_p", "peak_dy_m"):
        a, b = getattr(out[0.0], name), getattr(out[1e-4], name)
        assert b == pytest.approx(a, rel=5e-3), name
    assert out[0.0].J == pytest.approx(out[5e-3].J, rel=0.05)


def test_sweep_point_with_tau_0_runs():
    from rbs_hsd.sweep.lqg_run import lqg_shock_run

    m = lqg_shock_run({"tau": 0.0, "t_end": 0.5})
    assert all(np.isfinite(v) for v in m.values()) and m["delta_p"] > 0
