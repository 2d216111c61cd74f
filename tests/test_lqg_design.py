"""The assembled LQG design on the hydraulic model, and the ``rbs-hsd lqg design`` CLI."""

import json

import control
import numpy as np
import pytest
import scipy.linalg as sla

from hydraulics.sensors import SensorNoise
from lqg.controller import match_eigenvalues
from lqg.design import design_lqg
from lqg.kalman import KalmanFilter
from lqg.weights import BrysonLimits, Weights, bryson, paper_weights
from rbs_base.errors import DesignError
from rbs_hsd.cli import main


@pytest.fixture(scope="module")
def design():
    return design_lqg()


def test_separation_on_the_hydraulic_design(design):
    d = design
    reg = np.linalg.eigvals(d.A - d.B @ d.K)
    est = np.linalg.eigvals((np.eye(4) - d.kalman.K_F @ d.H) @ d.A)
    assert match_eigenvalues(d.loop.eigenvalues, np.concatenate([reg, est])) < 1e-9
    assert np.abs(d.loop.eigenvalues).max() < 1.0


def test_design_gains_against_scipy_dare(design):
    """K and the Kalman P of the hydraulic design against a direct solve_discrete_are."""
    d = design
    P = sla.solve_discrete_are(d.A, d.B, d.Q, d.R)
    K = np.linalg.solve(d.R + d.B.T @ P @ d.B, d.B.T @ P @ d.A)
    np.testing.assert_allclose(d.K, K, rtol=1e-7, atol=1e-10 * np.abs(K).max())
    Pk = sla.solve_discrete_are(d.A.T, d.H.T, d.G @ d.Qn @ d.G.T, d.Rn)
    KF = Pk @ d.H.T @ np.linalg.inv(d.H @ Pk @ d.H.T + d.Rn)
    np.testing.assert_allclose(d.kalman.K_F, KF, rtol=1e-7, atol=1e-10 * np.abs(KF).max())
    np.testing.assert_allclose(d.kalman.L, d.A @ KF, rtol=1e-7,
                               atol=1e-10 * np.abs(d.kalman.L).max())


@pytest.mark.parametrize("form", ["filter", "predictor"])
def test_kalman_error_covariance_of_the_design_on_a_long_seeded_run(design, form):
    """The design model driven by its own noises (white shock force Qn, sensor noise
    Rn): the error of the steady filter of the form used has the design's covariance,
    P(k|k) for the filter form x(k|k), P(k|k-1) for the predictor form x(k|k-1)."""
    d = design
    rng = np.random.default_rng(2024)
    N, burn = 80_000, 500
    psi = rng.normal(size=N) * np.sqrt(d.Qn[0, 0])
    theta = rng.normal(size=(N, 2)) * np.sqrt(np.diag(d.Rn))
    KF, L, A, G, H = d.kalman.K_F, d.kalman.L, d.A, d.G[:, 0], d.H
    n = A.shape[0]
    x, xp = np.zeros(n), np.zeros(n)
    e = np.empty((N, n))
    for k in range(N):
        y = H @ x + theta[k]
        if form == "filter":
            xf = xp + KF @ (y - H @ xp)
            e[k] = x - xf
            xp = A @ xf
        else:
            e[k] = x - xp
            xp = A @ xp + L @ (y - H @ xp)
        x = A @ x + G * psi[k]
    C = np.cov(e[burn:].T)
    P = d.kalman.P_filt if form == "filter" else d.kalman.P_pred
    sd = np.sqrt(np.diag(P))
    # the error decorrelates within ~10 samples (slowest estimator mode -147 1/s), so
    # 8e4 samples give the variances to ~1.5 % (1 sigma); 6 % is a 4-sigma band
    np.testing.assert_allclose(np.sqrt(np.diag(C)), sd, rtol=0.06)
    np.testing.assert_allclose(C / np.outer(sd, sd), P / np.outer(sd, sd), atol=0.06)


def test_separation_with_measurement_feedthrough_on_the_hydraulic_design():
    """K_m != 0 (Eq. 64): the loop's eigenvalues are those of the controller block
    A + B (K_m H - K) of Eq. (77) and the estimator's, eig((I - K_F H) A)."""
    Km = np.array([[0.02, 0.3]])  # MPa of w per mm of y_m, per MPa of p_m
    d = design_lqg(K_m=Km)
    reg = np.linalg.eigvals(d.A + d.B @ (Km @ d.H - d.K))
    est = np.linalg.eigvals((np.eye(4) - d.kalman.K_F @ d.H) @ d.A)
    assert match_eigenvalues(d.loop.eigenvalues, np.concatenate([reg, est])) < 1e-9
    # K_m moved the regulator block: the plain eig(A - B K) is not the loop's any more
    plain = np.linalg.eigvals(d.A - d.B @ d.K)
    assert match_eigenvalues(d.loop.eigenvalues, np.concatenate([plain, est])) > 1e-3


def test_weights_mapped_by_T(design):
    """z^T Q_z z equals the SI cost of the physical deviation x - x0 = T z."""
    d = design
    rng = np.random.default_rng(0)
    z = rng.normal(size=(5, 4))
    x = d.physical_state(z)
    dx = x - d.x0
    cost_si = np.einsum("ki,ij,kj->k", dx, d.weights.Q, dx)
    dp = np.zeros(5)
    w = d.virtual_input(dp, x[:, d.model.index("qc")])
    np.testing.assert_allclose(d.stage_cost(x, dp), cost_si + d.weights.R[0, 0] * (w * 1e6) ** 2,
                               rtol=1e-10)
    np.testing.assert_allclose(d.design_state(x), z, rtol=1e-10, atol=1e-12)
    # the paper's y weight is 1 per mm^2 = 1e6 per m^2
    assert paper_weights().Q[0, 0] == pytest.approx(1e6)
    assert paper_weights().R[0, 0] == pytest.approx(1e-12)


def test_bryson_rule_by_hand():
    w = bryson(BrysonLimits(y=2e-3, v=0.05, pA=5e5, qc=1e-5, dp_v=2e6))
    np.testing.assert_allclose(np.diag(w.Q), [1 / 4e-6, 1 / 0.0025, 1 / 2.5e11, 0, 1e10, 0])
    assert w.R[0, 0] == pytest.approx(1 / 4e12)
    lim = BrysonLimits.from_engineering(["y_mm=0.5", "dp_MPa=2", "pB_MPa=inf"])
    assert lim.y == pytest.approx(5e-4) and lim.dp_v == pytest.approx(2e6)
    for bad, msg in ((["y_mm=-1"], "> 0"), (["y_mm"], "KEY=VALUE"), (["zz=1"], "unknown"),
                     (["y_mm=abc"], "not a number")):
        with pytest.raises(DesignError, match=msg):
            BrysonLimits.from_engineering(bad)


def test_margins_agree_with_gain_scan(design):
    d = design
    m = d.margins()
    g = m["lqr"]["gain_margin"]
    rho = [np.abs(np.linalg.eigvals(d.A - k * d.B @ d.K)).max() for k in (0.98 * g, 1.02 * g)]
    assert rho[0] < 1.0 < rho[1]
    P = control.ss(d.A, d.B, d.H, np.zeros((2, 1)), d.Tp)
    g = m["lqg"]["gain_margin"]
    rho = [np.abs(control.feedback(P, k * d.controller(), sign=1).poles()).max()
           for k in (0.98 * g, 1.02 * g)]
    assert rho[0] < 1.0 < rho[1]


def test_time_varying_filter_on_design_model_converges(design):
    d = design
    kf = KalmanFilter.design(A=d.A, B=d.B, G=d.G, H=d.H, Qn=d.Qn, Rn=d.Rn)
    est = kf.initial(P0=np.diag([1.0, 100.0, 1.0, 10.0]))
    for _ in range(2000):
        c = kf.correct(est, [0.0, 0.0])
        est = kf.predict(c.estimate, [0.0])
    np.testing.assert_allclose(c.K_F, d.kalman.K_F, rtol=1e-6, atol=1e-9)


def test_noise_from_datasheets(design):
    d = design
    # 30 um and 70 kPa read as 3 sigma, in mm^2 and MPa^2
    np.testing.assert_allclose(np.diag(d.Rn), [(0.03 / 3) ** 2, (0.07 / 3) ** 2], rtol=1e-12)
    assert d.Qn[0, 0] == pytest.approx(1.0)  # (1 kN)^2
    with pytest.raises(DesignError, match="sigmas"):
        SensorNoise(sigmas=0.0)


def test_bad_design_inputs():
    names = ("y", "v", "pA", "pB", "qc", "pa")
    with pytest.raises(DesignError, match="semidefinite"):
        design_lqg(weights=Weights(Q=-np.eye(6), R=np.eye(1), state_names=names, source="x"))
    with pytest.raises(DesignError, match="positive definite"):
        design_lqg(weights=Weights(Q=np.eye(6), R=np.zeros((1, 1)), state_names=names,
                                   source="x"))
    with pytest.raises(DesignError, match="weights are for states"):
        design_lqg(weights=Weights(Q=np.eye(4), R=np.eye(1), state_names=names[:4], source="x"))
    with pytest.raises(DesignError, match="too long"):
        design_lqg(Tp=0.01)
    with pytest.raises(DesignError, match="form"):
        design_lqg(form="current")


def test_cli_design_json(capsys):
    assert main(["lqg", "design", "--json", "--paper-weights"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["K"][0]) == 4 and len(out["K_F"]) == 4
    assert out["estimator_form"] == "filter"
    assert max(abs(complex(*e)) for e in out["closed_loop_eigenvalues_z"]) < 1.0


def test_cli_design_text_and_errors(capsys):
    assert main(["lqg", "design", "--bryson", "y_mm=0.5", "dp_MPa=2"]) == 0
    out = capsys.readouterr().out
    assert "K_F" in out and "margins" in out
    assert main(["lqg", "design", "--Tp", "0.01"]) == 2
    assert "too long" in capsys.readouterr().err
    assert main(["lqg", "design", "--bryson", "y_mm=0"]) == 2
    assert "must be > 0" in capsys.readouterr().err


@pytest.mark.parametrize("argv, msg", [
    (["--Tp", "0.01", "--u0", "5"], "accumulator mode"),  # too long for the modes acted on
    (["--W", "-50000"], "no admissible operating point"),  # p_A0 below vacuum
    (["--W", "1e5"], "no admissible operating point"),  # p_A0 above the rating
    (["--u0", "0"], "u0"),
    (["--bryson", "dp_MPa=inf"], "R must be > 0"),  # input weight not definite
    (["--bryson", "y_mm=-1"], "must be > 0"),  # a negative "limit": Q not PSD
    (["--shock-std", "0"], "--shock-std"),
    (["--sigmas", "-1"], "sigmas"),
])
def test_cli_design_errors_exit_2_with_one_line(argv, msg, capsys):
    assert main(["lqg", "design", *argv]) == 2
    cap = capsys.readouterr()
    assert msg in cap.err and len(cap.err.strip().splitlines()) == 1
    assert cap.out == ""


def test_seated_accumulator_refusal_says_why_and_what_to_do():
    """W = 5 kN with the default p_B0 = 9.5 MPa: p_A0 = (W + A_B p_B0) / A_A = 9.07 MPa,
    below the 10 MPa precharge. The sampling refusal must say the accumulator is
    inactive (p_A0 vs p0) and name both remedies, with the p_B0 the force balance asks
    for; each remedy must then give a design."""
    import re
    import warnings

    from hydraulics.params import HSDParams
    from rbs_base.errors import DesignError

    W = 5000.0
    p = HSDParams().replace(**{"load.W": W, "load.m": W / 9.81})
    pA0 = (W + p.A_B * p.p_B0) / p.A_A  # hand force balance
    pB_need = (p.accumulator.p0 * p.A_A - W) / p.A_B
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(DesignError) as ei:
            design_lqg(p, W=W)
        msg = str(ei.value)
        assert "accumulator mode" in msg and "inactive" in msg
        assert f"p_A0 = {pA0 / 1e6:.4g} MPa" in msg and "p0 = 10 MPa" in msg
        assert re.search(rf"raise p_B0 .* more than {pB_need / 1e6:.4g} MPa", msg)
        assert "lower accumulator.p0" in msg
        design_lqg(p.replace(p_B0=1.02 * pB_need), W=W)
        design_lqg(p.replace(**{"accumulator.p0": 0.9 * pA0}), W=W)
    # an active accumulator refused for a too long T_p keeps the plain message
    with pytest.raises(DesignError) as ei:
        design_lqg(Tp=0.2)
    assert "inactive" not in str(ei.value)
