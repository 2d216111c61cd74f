"""Disturbance observer (lqg.disturbance): feed-forward gain, separation, covariance."""

import numpy as np
import pytest

from controllers.lqg_loop import simulate_lqg
from hydraulics.model import ModelOptions
from hydraulics.simulate import simulate
from loads import profiles
from lqg.controller import match_eigenvalues
from lqg.design import design_lqg
from lqg.disturbance import DisturbanceModel, augment, feedforward_gain
from lqg.riccati import dlqr_checked
from rbs_base.errors import DesignError


@pytest.fixture(scope="module")
def designs():
    return {form: design_lqg(u0=1.0, form=form, disturbance=DisturbanceModel())
            for form in ("filter", "predictor")}


def _batch_first_input(A, B, G, Q, R, d, N):
    """First input of the N-step LQ problem from x0 = 0 with constant d, by least squares.

    x_k = sum_j A^(k-1-j) (B u_j + G d); minimise sum_k x_k'Q x_k + u_k'R u_k over the
    stacked inputs: an independent check of the Riccati feed-forward formula.
    """
    n, m = B.shape
    Phi = np.zeros((N * n, N * m))
    c = np.zeros(N * n)
    Ak = [np.linalg.matrix_power(A, k) for k in range(N)]
    for k in range(1, N + 1):
        for j in range(k):
            Phi[(k - 1) * n:k * n, j * m:(j + 1) * m] = Ak[k - 1 - j] @ B
        c[(k - 1) * n:k * n] = sum(Ak[i] for i in range(k)) @ G[:, 0] * d
    Wq = np.kron(np.eye(N), np.linalg.cholesky(Q).T)  # Q > 0 here
    Wr = np.kron(np.eye(N), np.linalg.cholesky(R).T)
    M = np.vstack([Wq @ Phi, Wr])
    rhs = -np.concatenate([Wq @ c, np.zeros(N * m)])
    u = np.linalg.lstsq(M, rhs, rcond=None)[0]
    return u[:m]


def test_feedforward_gain_is_the_infinite_horizon_optimum():
    A = np.array([[0.95, 0.1], [-0.2, 0.9]])
    B = np.array([[0.0], [0.5]])
    G = np.array([[0.3], [1.0]])
    Q = np.diag([2.0, 0.5])
    R = np.array([[0.7]])
    lqr = dlqr_checked(A, B, Q, R)
    Kd = feedforward_gain(A=A, B=B, G=G, K=lqr.K, P=lqr.P, R=R)
    u0 = _batch_first_input(A, B, G, Q, R, d=1.0, N=300)
    np.testing.assert_allclose(u0, -Kd[:, 0], rtol=1e-6)
    # the one-step formula -(R + B'PB)^-1 B'P G d is not the optimum here
    one_step = np.linalg.solve(R + B.T @ lqr.P @ B, B.T @ lqr.P @ G)
    assert abs(one_step[0, 0] - Kd[0, 0]) > 0.05 * abs(Kd[0, 0])


def test_scalar_feedforward_by_hand():
    """Scalar: K_d = b P g / ((r + b^2 P)(1 - a + b K))."""
    a, b, g, q, r = 0.9, 0.4, 0.7, 1.0, 0.3
    lqr = dlqr_checked([[a]], [[b]], [[q]], [[r]])
    P, K = lqr.P[0, 0], lqr.K[0, 0]
    Kd = feedforward_gain(A=[[a]], B=[[b]], G=[[g]], K=[[K]], P=[[P]], R=[[r]])
    assert Kd[0, 0] == pytest.approx(b * P * g / ((r + b * b * P) * (1 - a + b * K)), rel=1e-12)


@pytest.mark.parametrize("form", ["filter", "predictor"])
def test_separation_with_the_force_state(designs, form):
    d = designs[form]
    loop = d.loop
    assert loop.eigenvalues.size == d.A.shape[0] + d.n_est
    np.testing.assert_allclose(np.sort_complex(loop.eig_regulator),
                               np.sort_complex(d.lqr.eigenvalues), atol=1e-12)
    want = d.disturbance.kalman.eig_filter if form == "filter" else \
        d.disturbance.kalman.eig_predictor
    assert match_eigenvalues(loop.eig_estimator, want) < 1e-9
    assert match_eigenvalues(loop.eigenvalues,
                             np.concatenate([loop.eig_regulator, loop.eig_estimator])) < 1e-8


def test_augmented_filter_covariance_on_long_seeded_run(designs):
    """The augmented model driven by its own noises: the filter-form error covariance
    matches the steady P(k|k) of the augmented Kalman gains."""
    ob = designs["filter"].disturbance
    d = designs["filter"]
    rng = np.random.default_rng(7)
    N = 60_000
    na = ob.A.shape[0]
    psi = rng.normal(size=(N, 2)) * np.sqrt(np.diag(ob.Qn))
    theta = rng.normal(size=(N, 2)) * np.sqrt(np.diag(d.Rn))
    KF = ob.kalman.K_F
    x, xp = np.zeros(na), np.zeros(na)
    ef = np.empty((N, na))
    for k in range(N):
        y = ob.H @ x + theta[k]
        xf = xp + KF @ (y - ob.H @ xp)
        ef[k] = x - xf
        w = -(ob.K @ xf)
        x = ob.A @ x + ob.B @ w + ob.G @ psi[k]
        xp = ob.A @ xf + ob.B @ w
    C = np.cov(ef[500:].T)
    Pf = ob.kalman.P_filt
    sd = np.sqrt(np.diag(Pf))
    # compare correlation-normalised, so states of very different size count alike
    np.testing.assert_allclose(np.sqrt(np.diag(C)), sd, rtol=0.06)
    np.testing.assert_allclose(C / np.outer(sd, sd), Pf / np.outer(sd, sd), atol=0.06)


def test_force_estimate_is_offset_free(designs):
    """A constant shock force on the linear design model: the estimate of d converges
    to it (kN) and the state estimate to the true state."""
    d = designs["filter"]
    ob = d.disturbance
    F = 0.8  # kN
    x = np.zeros(d.A.shape[0])
    xp = np.zeros(ob.A.shape[0])
    for _ in range(3000):
        y = d.H @ x
        xf = xp + ob.kalman.K_F @ (y - ob.H @ xp)
        w = -(ob.K @ xf)
        x = d.A @ x + d.B @ w + d.G[:, 0] * F
        xp = ob.A @ xf + ob.B @ w
    assert xf[-1] == pytest.approx(F, rel=1e-6)
    np.testing.assert_allclose(xf[:-1], x, atol=1e-6 * np.abs(x).max())


def test_augment_shapes_and_random_walk():
    aug = augment(A=np.eye(2) * 0.5, B=[[1.0], [0.0]], G=[[0.0], [2.0]], H=[[1.0, 0.0]])
    np.testing.assert_array_equal(aug.A, [[0.5, 0, 0], [0, 0.5, 2.0], [0, 0, 1.0]])
    np.testing.assert_array_equal(aug.B[:, 0], [1.0, 0, 0])
    np.testing.assert_array_equal(aug.G, [[0, 0], [2.0, 0], [0, 1.0]])
    np.testing.assert_array_equal(aug.H, [[1.0, 0, 0]])
    with pytest.raises(DesignError, match="one disturbance input"):
        augment(A=np.eye(2), B=[[1.0], [0.0]], G=np.eye(2), H=[[1.0, 0.0]])


def test_nonlinear_loop_with_force_state_halves_delta_p_at_1kN(designs):
    d = design_lqg(u0=1.0, disturbance=DisturbanceModel(),
                   semiactive={"fallback": "nominal", "q_deadband": 0.0})
    prof = profiles.pulse(amplitude=1000.0, duration=0.2, t_end=0.6)
    none = simulate(d.model.params, profile=prof, options=ModelOptions(damper="none"))
    run = simulate_lqg(d, profile=prof, seed=0)
    assert run.x_hat.shape == (run.sim.t.size, d.model.nx)
    assert run.estimation_error.shape == (run.sim.t.size, d.A.shape[0])
    assert run.metrics.delta_p <= 0.5 * none.metrics.delta_p


@pytest.mark.parametrize("kw, msg", [
    (dict(step_std=0.0), "step_std"),
    (dict(step_std=float("nan")), "step_std"),
])
def test_bad_disturbance_model(kw, msg):
    with pytest.raises(DesignError, match=msg):
        DisturbanceModel(**kw)


def test_feedthrough_with_force_state_is_refused():
    with pytest.raises(DesignError, match="K_m must be zero"):
        design_lqg(disturbance=DisturbanceModel(), K_m=[[0.1, 0.0]])
