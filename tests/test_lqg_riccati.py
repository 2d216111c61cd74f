"""LQR / Kalman helpers against hand-solved Riccati equations and SciPy."""

import numpy as np
import pytest
import scipy.linalg as sla

from lqg.kalman import KalmanFilter
from lqg.riccati import check_symmetric_psd, dlqe_checked, dlqr_checked
from rbs_base.errors import DesignError


def _scalar_dare(a, b, q, r):
    # p = q + a^2 p - a^2 b^2 p^2 / (r + b^2 p)  <=>  b^2 p^2 + ((1 - a^2) r - q b^2) p - q r = 0
    B = (1 - a * a) * r - q * b * b
    return (-B + np.sqrt(B * B + 4 * b * b * q * r)) / (2 * b * b)


@pytest.mark.parametrize("a,b,q,r", [(1.2, 0.5, 2.0, 1.0), (0.9, 2.0, 0.1, 3.0), (-1.5, 1.0, 1.0, 0.2)])
def test_scalar_lqr_matches_hand_solution(a, b, q, r):
    p = _scalar_dare(a, b, q, r)
    res = dlqr_checked([[a]], [[b]], [[q]], [[r]])
    assert res.P[0, 0] == pytest.approx(p, rel=1e-10)
    assert res.K[0, 0] == pytest.approx(a * b * p / (r + b * b * p), rel=1e-10)
    assert abs(res.eigenvalues[0]) < 1


@pytest.mark.parametrize("a,h,g,qn,rn", [(1.1, 1.0, 1.0, 0.5, 2.0), (0.7, 3.0, 0.5, 4.0, 0.1)])
def test_scalar_kalman_matches_hand_solution(a, h, g, qn, rn):
    # a-priori P: p = a^2 p - a^2 h^2 p^2 / (rn + h^2 p) + g^2 qn (the dual of the LQR DARE)
    p = _scalar_dare(a, h, g * g * qn, rn)
    kf = p * h / (h * h * p + rn)
    res = dlqe_checked([[a]], [[g]], [[h]], [[qn]], [[rn]])
    assert res.P_pred[0, 0] == pytest.approx(p, rel=1e-10)
    assert res.K_F[0, 0] == pytest.approx(kf, rel=1e-10)
    # dlqe returns the predictor gain L = A K_F
    assert res.L[0, 0] == pytest.approx(a * kf, rel=1e-10)
    assert res.P_filt[0, 0] == pytest.approx((1 - kf * h) * p, rel=1e-10)
    assert res.eig_predictor[0] == pytest.approx(a - a * kf * h, rel=1e-10)


@pytest.mark.parametrize("a,q1,q2,r", [(1.3, 2.0, 0.5, 1.0), (0.6, 0.1, 3.0, 0.05)])
def test_two_state_lqr_matches_hand_solution(a, q1, q2, r):
    """x1(k+1) = x2(k), x2(k+1) = a x2(k) + u(k), Q = diag(q1, q2), R = r.

    With A = [[0, 1], [0, a]], B = [0; 1] the DARE gives p11 = q1, p12 = 0 and
    p22 = (q1 + q2) + a^2 p22 - a^2 p22^2 / (r + p22): the scalar DARE with q = q1 + q2,
    b = 1; K = [0, a p22 / (r + p22)], eig(A - B K) = {0, a r / (r + p22)}.
    """
    p22 = _scalar_dare(a, 1.0, q1 + q2, r)
    res = dlqr_checked([[0.0, 1.0], [0.0, a]], [[0.0], [1.0]], np.diag([q1, q2]), [[r]])
    np.testing.assert_allclose(res.P, [[q1, 0.0], [0.0, p22]], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res.K, [[0.0, a * p22 / (r + p22)]], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(np.sort(np.abs(res.eigenvalues)),
                               np.sort([0.0, abs(a * r / (r + p22))]), atol=1e-10)


@pytest.mark.parametrize("a,q1,q2,rn", [(1.3, 2.0, 0.5, 1.0), (0.6, 0.1, 3.0, 0.05)])
def test_two_state_kalman_matches_hand_solution(a, q1, q2, rn):
    """The dual of the 2-state LQR case: A = [[0, 0], [1, a]], H = [0, 1], G = I,
    Qn = diag(q1, q2): P(k|k-1) = diag(q1, p22), K_F = [0; p22 / (rn + p22)] (Eq. 70),
    L = A K_F = [0; a p22 / (rn + p22)], P(k|k) = diag(q1, rn p22 / (rn + p22))."""
    p22 = _scalar_dare(a, 1.0, q1 + q2, rn)
    A = np.array([[0.0, 0.0], [1.0, a]])
    res = dlqe_checked(A, np.eye(2), [[0.0, 1.0]], np.diag([q1, q2]), [[rn]])
    np.testing.assert_allclose(res.P_pred, np.diag([q1, p22]), rtol=1e-10, atol=1e-12)
    kf = p22 / (rn + p22)
    np.testing.assert_allclose(res.K_F, [[0.0], [kf]], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res.L, [[0.0], [a * kf]], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res.P_filt, np.diag([q1, rn * kf]), rtol=1e-10, atol=1e-12)


def test_two_state_lqr_against_scipy():
    T = 0.1
    A = np.array([[1.0, T], [0.0, 1.0]])  # double integrator
    B = np.array([[T * T / 2], [T]])
    Q = np.diag([1.0, 0.1])
    R = np.array([[0.01]])
    P = sla.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(B.T @ P @ B + R, B.T @ P @ A)
    res = dlqr_checked(A, B, Q, R)
    np.testing.assert_allclose(res.P, P, rtol=1e-9)
    np.testing.assert_allclose(res.K, K, rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(res.eigenvalues),
                               np.sort_complex(np.linalg.eigvals(A - B @ K)), atol=1e-12)


def test_two_state_kalman_against_scipy():
    A = np.array([[0.95, 0.1], [-0.2, 0.9]])
    G = np.array([[0.0], [1.0]])
    H = np.array([[1.0, 0.0], [0.0, 2.0]])
    Qn = np.array([[0.3]])
    Rn = np.diag([0.05, 0.2])
    P = sla.solve_discrete_are(A.T, H.T, G @ Qn @ G.T, Rn)
    KF = P @ H.T @ np.linalg.inv(H @ P @ H.T + Rn)
    res = dlqe_checked(A, G, H, Qn, Rn)
    np.testing.assert_allclose(res.P_pred, P, rtol=1e-9)
    np.testing.assert_allclose(res.K_F, KF, rtol=1e-9)
    np.testing.assert_allclose(res.L, A @ KF, rtol=1e-9)


def test_not_stabilisable_is_refused():
    A = np.diag([1.0, 0.5])  # the mode at z = 1 is not reached by the input
    B = np.array([[0.0], [1.0]])
    with pytest.raises(DesignError, match="not stabilisable"):
        dlqr_checked(A, B, np.eye(2), [[1.0]])


def test_unit_circle_mode_unweighted_is_refused():
    A = np.diag([1.0, 0.5])
    B = np.array([[1.0], [1.0]])
    with pytest.raises(DesignError, match="not weighted by Q"):
        dlqr_checked(A, B, np.diag([0.0, 1.0]), [[1.0]])


def test_not_detectable_is_refused():
    A = np.diag([1.05, 0.5])
    with pytest.raises(DesignError, match="not detectable"):
        dlqe_checked(A, np.eye(2), [[0.0, 1.0]], np.eye(2), [[1.0]])


@pytest.mark.parametrize("M,definite,msg", [
    (np.diag([1.0, -0.1]), False, "semidefinite"),
    (np.array([[1.0, 0.5], [0.0, 1.0]]), False, "not symmetric"),
    (np.diag([1.0, 0.0]), True, "positive definite"),
    (np.ones((2, 3)), False, "square"),
])
def test_bad_weights(M, definite, msg):
    with pytest.raises(DesignError, match=msg):
        check_symmetric_psd("Q", M, definite=definite)


def test_bad_R_in_lqr():
    with pytest.raises(DesignError, match="R must be positive definite"):
        dlqr_checked([[0.5]], [[1.0]], [[1.0]], [[0.0]])


def test_time_varying_filter_converges_to_steady_gains():
    A = np.array([[0.95, 0.1], [-0.2, 0.9]])
    G = np.array([[0.0], [1.0]])
    H = np.array([[1.0, 0.0]])
    kf = KalmanFilter.design(A=A, B=np.zeros((2, 1)), G=G, H=H, Qn=[[0.3]], Rn=[[0.05]])
    est = kf.initial(P0=10 * np.eye(2))
    for _ in range(400):
        st = kf.step(est, y_m=[0.0], u=[0.0])
        est = st.prior
    np.testing.assert_allclose(st.K_F, kf.gains.K_F, rtol=1e-8)
    np.testing.assert_allclose(est.P, kf.gains.P_pred, rtol=1e-8)
    np.testing.assert_allclose(st.posterior.P, kf.gains.P_filt, rtol=1e-8)


def test_filter_step_is_corrector_then_law_then_predictor():
    """Eqs. (67)-(71) by hand on a 2-state model; the law sees x(k|k)."""
    A = np.array([[0.95, 0.1], [-0.2, 0.9]])
    B = np.array([[0.0], [0.5]])
    G = np.array([[0.0], [1.0]])
    H = np.array([[1.0, 0.0]])
    Qn, Rn = np.array([[0.3]]), np.array([[0.05]])
    kf = KalmanFilter.design(A=A, B=B, G=G, H=H, Qn=Qn, Rn=Rn)
    x0, P0, y = np.array([0.2, -0.1]), np.diag([2.0, 1.0]), np.array([0.7])
    K = np.array([[0.4, 0.3]])
    st = kf.step(kf.initial(x0=x0, P0=P0), y_m=y, law=lambda x: -K @ x)
    KF = P0 @ H.T / (H @ P0 @ H.T + Rn)  # Eq. (70), scalar innovation
    xf = x0 + KF @ (y - H @ x0)  # Eq. (69)
    Pf = (np.eye(2) - KF @ H) @ P0  # Eq. (71)
    u = -K @ xf
    np.testing.assert_allclose(st.K_F, KF, rtol=1e-12)
    np.testing.assert_allclose(st.posterior.x, xf, rtol=1e-12)
    np.testing.assert_allclose(st.posterior.P, Pf, rtol=1e-12)
    np.testing.assert_allclose(st.u, u, rtol=1e-12)
    np.testing.assert_allclose(st.prior.x, A @ xf + B @ u, rtol=1e-12)  # Eq. (67)
    np.testing.assert_allclose(st.prior.P, A @ Pf @ A.T + G @ Qn @ G.T, rtol=1e-12)  # (68)
    with pytest.raises(DesignError, match="exactly one of u"):
        kf.step(kf.initial(), y_m=y)
    with pytest.raises(DesignError, match="exactly one of u"):
        kf.step(kf.initial(), y_m=y, u=[0.0], law=lambda x: -K @ x)


def test_kalman_error_covariance_on_long_seeded_run():
    """Empirical error covariance of both forms matches P(k|k-1) and P(k|k)."""
    rng = np.random.default_rng(12345)
    A = np.array([[0.9, 0.2], [-0.1, 0.8]])
    B = np.array([[0.0], [1.0]])
    G = np.array([[0.5], [1.0]])
    H = np.array([[1.0, 0.0], [1.0, 1.0]])
    Qn = np.array([[0.4]])
    Rn = np.diag([0.1, 0.3])
    kf = KalmanFilter.design(A=A, B=B, G=G, H=H, Qn=Qn, Rn=Rn)
    N = 100_000
    w = rng.normal(scale=np.sqrt(Qn[0, 0]), size=N)
    v = rng.normal(size=(N, 2)) * np.sqrt(np.diag(Rn))
    u = np.sin(0.01 * np.arange(N))  # a known input must not bias the estimate
    x = np.zeros(2)
    xp = np.zeros(2)
    ep = np.empty((N, 2))
    ef = np.empty((N, 2))
    KF = kf.gains.K_F
    for k in range(N):
        y = H @ x + v[k]
        xf = xp + KF @ (y - H @ xp)
        ep[k] = x - xp
        ef[k] = x - xf
        x = A @ x + B[:, 0] * u[k] + G[:, 0] * w[k]
        xp = A @ xf + B[:, 0] * u[k]
    burn = 1000
    Cp = np.cov(ep[burn:].T)
    Cf = np.cov(ef[burn:].T)
    # 1e5 correlated samples: a few per cent statistical scatter
    np.testing.assert_allclose(Cp, kf.gains.P_pred, rtol=0.05, atol=0.02 * kf.gains.P_pred.max())
    np.testing.assert_allclose(Cf, kf.gains.P_filt, rtol=0.05, atol=0.02 * kf.gains.P_filt.max())
    assert np.abs(ep[burn:].mean(axis=0)).max() < 0.02
