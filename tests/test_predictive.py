"""Predictive control: LQ preview gains, the MPC's prediction, its filter, the closed loops.

References: the preview gains against the batch least-squares solution of the same LQ
problem; the MPC's predicted cost against the ordinary simulator and its gradient
against central differences; the EKF's force estimate against the pulse it sees; the
closed loops against the grid of fixed commands on the same load and noise.
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

from controllers.evaluation import eval_horizon, evaluate, rest_jumps
from controllers.loop import plant_for, run_closed_loop
from controllers.mpc import MPCController, MPCSettings, qp_function
from controllers.registry import ControllerInfo, controller_info, register
from hydraulics.model import ModelOptions, build_model
from hydraulics.params import HSDParams
from hydraulics.simulate import simulate
from loads import profiles
from lqg.design import design_lqg
from lqg.preview import preview_gains
from rbs_base.errors import DesignError, ParameterError


def test_preview_gains_are_the_batch_lq_solution():
    d = design_lqg(HSDParams(), u0=1.5)
    A, B, G, P, Q, R = d.A, d.B, d.G, d.lqr.P, d.Q, d.R
    n, Np, N = A.shape[0], 40, 300
    rng = np.random.default_rng(1)
    dist = np.zeros(N)
    dist[:Np] = rng.standard_normal(Np)
    x0 = rng.standard_normal(n) * 0.1
    # x_k = A^k x0 + sum_j A^(k-1-j) (B w_j + G d_j): stack, then least squares in w
    Phi = np.zeros((N + 1, n, n))
    Phi[0] = np.eye(n)
    for k in range(N):
        Phi[k + 1] = A @ Phi[k]
    Sw = np.zeros((N + 1, n, N))
    free = np.zeros((N + 1, n))
    free[0] = x0
    for k in range(N):
        Sw[k + 1] = A @ Sw[k]
        Sw[k + 1][:, k] += B[:, 0]
        free[k + 1] = A @ free[k] + G[:, 0] * dist[k]
    Lq = np.linalg.cholesky(Q + 1e-14 * np.eye(n)).T
    Lp = np.linalg.cholesky(P).T
    rows = [Lq @ Sw[k] for k in range(N)] + [Lp @ Sw[N], np.sqrt(R[0, 0]) * np.eye(N)]
    rhs = [-Lq @ free[k] for k in range(N)] + [-Lp @ free[N], np.zeros(N)]
    w = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    pg = preview_gains(A=A, B=B, G=G, P=P, R=R, n=Np)
    w0 = float(-(d.lqr.K @ x0)[0] - pg.Kd @ dist[:Np])
    assert w[0] == pytest.approx(w0, rel=1e-7, abs=1e-10)
    # the 0.2 s preview of the controller carries (nearly) all the gains
    assert preview_gains(A=A, B=B, G=G, P=P, R=R, n=200).tail < 0.05
    with pytest.raises(DesignError, match="preview length"):
        preview_gains(A=A, B=B, G=G, P=P, R=R, n=0)


@pytest.fixture(scope="module")
def leg():
    p = HSDParams()
    return p, build_model(p, ModelOptions(valve_lag=True))


def test_mpc_prediction_is_the_simulator_and_its_gradient_is_exact(leg):
    p, m = leg
    st = MPCSettings()  # the default grid: the compiled function the other tests use
    grid = tuple(h * 1e-3 for h in st.grid_ms)
    qp = qp_function(m, grid_s=grid, weights=st.weights, newton=st.newton)
    W = p.load.W
    x0 = m.rest_state(W=W, u=2.0)
    nodes = np.concatenate([[0.0], np.cumsum(grid)])
    Fn = W + 800.0 * ((nodes > 0.004) & (nodes < 0.06))
    U = np.linspace(0.5, 6.0, len(grid))
    sc = st.weights.scales(float(x0[m.index("pA")]))
    H, g, J, x1, *_ = (np.asarray(a, dtype=float) for a in qp(x0, U, Fn, x0, U[0], sc, 0.0))
    # the same commands and load through the ordinary simulator at 0.1 ms
    t = np.arange(0.0, nodes[-1] + 1e-9, 1e-4)
    u_t = U[np.minimum(np.searchsorted(nodes, t, side="right") - 1, len(U) - 1)]
    sim = simulate(m, profile=(t, np.interp(t, nodes, Fn)), u=u_t, x0=x0, dt=1e-4)
    idx = [m.index(s) for s in ("y", "v", "pA", "qc")]
    xs = np.array([[np.interp(tn, sim.t, sim.x[:, i]) for i in idx] for tn in nodes[1:]])
    J_ref = float(np.sum(np.asarray(grid)[:, None] / 1e-3 * ((xs - x0[idx]) / sc) ** 2))
    assert J[()] == pytest.approx(J_ref, rel=0.03)
    assert x1.ravel()[0] == pytest.approx(np.interp(nodes[1], sim.t, sim.x[:, 0]), rel=0.02)
    # gradient of J = r'r is 2 J_r' r = 2 g: central differences of the prediction
    eps = 1e-4
    for i in (0, 3, 7):
        e = np.zeros_like(U)
        e[i] = eps
        Jp = float(qp(x0, U + e, Fn, x0, U[0], sc, 0.0)[2])
        Jm = float(qp(x0, U - e, Fn, x0, U[0], sc, 0.0)[2])
        assert (Jp - Jm) / (2 * eps) == pytest.approx(2 * g.ravel()[i], rel=2e-3, abs=1e-6)
    assert np.all(np.linalg.eigvalsh(H) > -1e-9)


def test_step_sensitivities_are_the_converged_steps_derivatives(leg):
    """The implicit function theorem's A, B, G against central differences of the step."""
    from hydraulics.integrator import step_sensitivity

    p, m = leg
    W = p.load.W
    x0 = m.rest_state(W=W + 3000.0, u=0.2)
    x0[m.index("v")] = 0.05  # the valve shutting on fast flow: the hard case
    s = np.asarray(m.state_scale)
    for h, u in ((1e-3, 0.2), (5e-3, 3.0)):
        f = step_sensitivity(m, h=h, newton=8, load_map=np.array([[2.0]]))
        _, A, B, G = (np.asarray(a, dtype=float) for a in f(x0, u, W, W + 500.0))

        def x1_of(x=x0, uu=u, dF=0.0, f=f, h=h):
            return np.asarray(f(x, uu, W + dF, W + 500.0 + dF)[0]).ravel()

        for j in range(m.nx):
            e = np.zeros(m.nx)
            e[j] = 1e-6 * s[j]
            col = (x1_of(x=x0 + e) - x1_of(x=x0 - e)) / (2e-6 * s[j])
            np.testing.assert_allclose(A[:, j] * s[j] / s, col * s[j] / s, atol=1e-5, rtol=1e-4)
        fd_u = (x1_of(uu=u + 1e-6) - x1_of(uu=u - 1e-6)) / 2e-6
        np.testing.assert_allclose(B.ravel() / s, fd_u / s, atol=1e-6, rtol=1e-4)
        # the load map: d enters as 2 d on both ends
        fd_d = (x1_of(dF=2e-2) - x1_of(dF=-2e-2)) / 2e-2
        np.testing.assert_allclose(G.ravel() / s, fd_d / s, atol=1e-9, rtol=1e-4)


def test_the_mpc_step_applies_the_box_qp_optimum(leg):
    """The sample's commands = the QP's solution by an independent solver (scipy's BVLS)."""
    from scipy.optimize import lsq_linear

    from controllers.mpc import RealTimeIteration, leg_cost_rows

    p, m = leg
    st = MPCSettings()
    grid = tuple(h * 1e-3 for h in st.grid_ms)
    N = len(grid)
    rti = RealTimeIteration(m, settings=st, grid_s=grid, cost_rows=leg_cost_rows(m),
                            load_map=np.ones((1, 1)), meas=None, R=np.array([1e-10, 1e8]),
                            d_scale=[1000.0], d_step_std=[300.0], d_white_std=[100.0],
                            u_max=10.0)
    qp = qp_function(m, grid_s=grid, weights=st.weights, newton=st.newton)
    W = p.load.W
    x0 = m.rest_state(W=W, u=1.5)
    sc = st.weights.scales(float(x0[m.index("pA")]))
    rng = np.random.default_rng(3)
    at_bound = 0
    for trial in range(6):
        rti.reset(x0=x0, P0=np.eye(m.nx + 1) * 1e-2, scale=sc, u_start=1.5, u_prev=1.5)
        rti.U = rng.uniform(0.0, 10.0, N)
        rti.U[rng.uniform(size=N) < 0.3] = 0.0
        U0 = rti.U.copy()
        plan = (W + rng.uniform(-2000.0, 3000.0, N + 1))[None, :]
        y_m = np.array([x0[m.index("y")], x0[m.index("pA")] + 1e5 * trial])
        x_hat, d_hat = rti.estimate(y_m)
        u, _, _ = rti.step(y_m, plan)
        H, g = (np.asarray(a, dtype=float)
                for a in qp(x_hat, U0, plan + d_hat[0], x0, 1.5, sc, st.rho)[:2])
        Hl = H + st.levenberg * np.eye(N)
        R = np.linalg.cholesky(Hl).T  # 0.5 x'Hx + g'x = 0.5 |R x + R^-T g|^2 + const
        ref = lsq_linear(R, -np.linalg.solve(R.T, g.ravel()), bounds=(-U0, 10.0 - U0),
                         method="bvls", tol=1e-14).x
        U_ref = np.clip(U0 + ref, 0.0, 10.0)
        assert u[0] == pytest.approx(U_ref[0], abs=1e-6)
        at_bound += int(np.sum((U_ref < 1e-9) | (U_ref > 10.0 - 1e-9)))
    assert rti.failures == 0
    assert at_bound > 0  # the box was active somewhere: the test saw the constraint


def test_mpc_filter_estimates_the_unplanned_pulse(leg):
    p, _ = leg
    prof = profiles.pulse(amplitude=1000.0, t_end=0.5)
    ctrl = MPCController(p, settings=MPCSettings(preview=False), u_start=1.5)
    run = run_closed_loop(ctrl, plant=plant_for(ctrl, p), profile=prof, noise=False)
    d = np.asarray(ctrl.log["d_hat"])
    t = run.sim.t
    plateau = (t > 0.2) & (t < 0.3)  # the pulse is on from 0.1 to 0.3 s
    assert np.mean(d[plateau]) == pytest.approx(1000.0, rel=0.05)
    assert abs(np.mean(d[t > 0.45])) < 50.0
    assert ctrl.failures <= 2  # a failed QP keeps the shifted guess (counted)


@pytest.fixture(scope="module")
def pulse_runs():
    """The 1 kN pulse: the fixed-command grid and both MPCs, same load and noise seed."""
    p = HSDParams()
    prof = profiles.pulse(amplitude=1000.0, t_end=2.0)
    hz = eval_horizon("force_1000", 2.0)
    model = build_model(p, ModelOptions())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fixed = {u: evaluate(simulate(model, profile=prof, u=float(u)), horizon=hz).J_eval
                 for u in np.arange(0.5, 10.01, 0.5)}
    u_best = min(fixed, key=fixed.get)
    runs = {name: controller_info(name).run(p, prof, u_best=u_best, seed=0)
            for name in ("mpc", "mpc-preview")}
    return prof, hz, fixed, u_best, runs


def test_mpc_preview_beats_every_fixed_command_on_the_same_load_and_noise(pulse_runs):
    _, hz, fixed, _, runs = pulse_runs
    J = {n: evaluate(s, horizon=hz).J_eval for n, s in runs.items()}
    assert J["mpc-preview"] < min(fixed.values())
    # without the plan it cannot see the pulse coming: at most 5 % above the best fixed
    assert J["mpc"] < 1.05 * min(fixed.values())
    assert J["mpc-preview"] < J["mpc"]


def test_mpc_does_not_chatter_at_rest(pulse_runs):
    prof, _, _, _, runs = pulse_runs
    for name, sim in runs.items():
        F_L = np.interp(sim.t, prof.t, prof.F_L)
        lead = MPCSettings().horizon_s if name == "mpc-preview" else 0.0
        assert rest_jumps(sim.t, sim.u, F_L, settling_s=sim.metrics.settling_s,
                          lead_s=lead) == 0, name
        assert sim.extra["qp_failures"] <= 5, name
        assert sim.extra["step_time_s"].shape == sim.t.shape


def test_the_plan_not_the_load_feeds_the_preview(leg):
    p, _ = leg
    prof = profiles.pulse(amplitude=1000.0, t_end=0.4)
    late = profiles.pulse(amplitude=1000.0, start=0.12, t_end=0.4)
    seen = []

    class Spy(MPCController):
        def step(self, k, t, y_m, preview):
            seen.append(np.asarray(preview)[0, 0])
            return 1.0

    ctrl = Spy(p, u_start=1.0)
    run = run_closed_loop(ctrl, plant=plant_for(ctrl, p), profile=prof, plan=late)
    t = run.sim.t
    np.testing.assert_allclose(seen[:-1], np.interp(t[1:], late.t, late.F_L))
    # the plant ran the real load
    np.testing.assert_allclose(run.sim.F_L, np.interp(t, prof.t, prof.F_L))


def test_bad_mpc_settings_and_names_are_refused(leg):
    p, _ = leg
    with pytest.raises(ParameterError, match="grid_ms"):
        MPCSettings(grid_ms=(1.0, -2.0))
    with pytest.raises(ParameterError, match="solver"):
        MPCSettings(solver="osqp")
    with pytest.raises(ParameterError, match="must equal T_p"):
        MPCController(p, settings=MPCSettings(grid_ms=(2.0, 5.0)))
    with pytest.raises(ParameterError, match="u_start"):
        MPCController(p, u_start=11.0)
    with pytest.raises(ParameterError, match="lower-case"):
        register(ControllerInfo("MPC", "x", "x", lambda **_: None))


def test_cli_refuses_an_unknown_controller(tmp_path):
    out = tmp_path / "c.csv"
    r = subprocess.run([sys.executable, "-m", "rbs_hsd.cli", "control", "compare",
                        "--controllers", "mpc-previe", "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "unknown controller 'mpc-previe'" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_robustness_cases_change_what_they_say():
    from studies.robustness import CASES, _actual_and_plan

    p = HSDParams()
    by = {c.name: c for c in CASES}
    assert by["model m +30 %"].model_params(p).load.m == pytest.approx(1.3 * p.load.m)
    assert by["model p_B0 -0.3 MPa"].model_params(p).p_B0 == pytest.approx(p.p_B0 - 0.3e6)
    assert by["nominal"].model_params(p) is p
    prof = profiles.pulse(amplitude=1000.0, start=0.1, t_end=0.5)
    actual, plan = _actual_and_plan(prof, by["plan executed 20 ms early"])
    assert actual is prof
    # the plan announces the rise 20 ms after it happens
    t_rise_plan = plan[0][np.argmax(plan[1] > prof.W + 500.0)]
    t_rise = prof.t[np.argmax(prof.F > 500.0)]
    assert t_rise_plan == pytest.approx(t_rise + 0.02, abs=1e-9)
    heavy, plan = _actual_and_plan(prof, by["load 10 % above plan"])
    assert heavy.F.max() == pytest.approx(1100.0)
    np.testing.assert_allclose(plan[1], prof.W + prof.F)


def test_mpc_with_a_wrong_rod_side_pressure_still_holds_the_leg():
    from studies.lqg_compare import scenarios
    from studies.robustness import CASES, run_case

    sc = next(s for s in scenarios(include_irregular=False, include_robot=False)
              if s.name == "force_1000")
    case = next(c for c in CASES if c.name == "model p_B0 +0.3 MPa")
    (row,) = run_case(sc, case, controllers=("mpc",))
    # before the rest-state start this case chattered at ~280 jumps/s, 1.5 x the best fixed
    assert row["valve_jumps_per_s"] < 2.0
    assert row["ratio"] < 1.05
