"""Tests of hydraulics.model and hydraulics.valve (hand-worked references)."""

import math

import numpy as np
import pytest

from hydraulics.model import ModelOptions, build_model, equilibrium
from hydraulics.params import HSDParams
from rbs_base.errors import LimitError, ParameterError

P = HSDParams()
A_A = math.pi * 0.05**2 / 4
A_B = math.pi * (0.05**2 - 0.028**2) / 4
LINEAR = ModelOptions(valve="linear", accumulator="constant", volumes="constant")


def test_state_layout_per_option():
    assert build_model(P, ModelOptions()).state_names == ("y", "v", "pA", "pB", "qc", "pa")
    assert build_model(P, ModelOptions(damper="none")).nx == 4
    lag = build_model(P, ModelOptions(valve_lag=True))
    assert lag.state_names[-1] == "u_eff" and lag.nx == 7


def test_equilibrium_closed_form_and_rest():
    m = build_model(P)
    x0 = equilibrium(m, W=7500.0)
    pA = (7500.0 + A_B * 9.5e6) / A_A  # force balance by hand
    np.testing.assert_allclose(x0, [0, 0, pA, 9.5e6, 0, pA], rtol=1e-12)
    assert np.abs(m.rhs(x0, 5.0, 7500.0) / m.state_scale).max() < 1e-9


def test_linear_model_eigenvalues_match_model_notes():
    m = build_model(P, LINEAR)
    A = m.linearize(equilibrium(m), u0=5.0)["A"]
    ev = np.linalg.eigvals(A)
    ev = ev[np.abs(ev) > 1e-6]
    # docs/model.md §4: about -14200, -193, -18.4 +/- 70.7j (plus two zeros).
    for ref in (-14200.0, -193.0, -18.4 + 70.7j):
        assert np.min(np.abs(ev - ref)) / abs(ref) < 0.02
    assert np.sum(np.abs(np.linalg.eigvals(A)) < 1e-6) == 2


def test_linear_fast_eigenvalue_grows_as_valve_closes():
    m = build_model(P, LINEAR)
    R1 = 2 * math.sqrt(1e6) / (38 / 60000 / (10 * 1000) * 1.0)  # Eq. 25 by hand at 1 V
    ev = np.linalg.eigvals(m.linearize(equilibrium(m), u0=1.0)["A"]).real.min()
    assert ev == pytest.approx(-(R1 + P.R_h) / P.L_h, rel=0.02)


@pytest.mark.parametrize("opts", [ModelOptions(), LINEAR, ModelOptions(damper="none"),
                                  ModelOptions(valve_lag=True)])
def test_jacobians_match_finite_differences(opts):
    m = build_model(P, opts)
    x0 = equilibrium(m) + np.r_[1e-4, 1e-3, 2e4, -1e4, 3e-6, 1e4, 0.3][: m.nx]
    J = np.asarray(m.jac_x(x0, 4.0, 8000.0))
    s = m.state_scale
    for j in range(m.nx):
        e = np.zeros(m.nx)
        e[j] = 1e-6 * s[j]
        fd = (m.rhs(x0 + e, 4.0, 8000.0) - m.rhs(x0 - e, 4.0, 8000.0)) / (2 * e[j])
        np.testing.assert_allclose(J[:, j], fd, rtol=1e-5, atol=1e-6 * np.abs(J).max())
    dFd = (m.rhs(x0, 4.0, 8001.0) - m.rhs(x0, 4.0, 7999.0)) / 2.0
    np.testing.assert_allclose(np.asarray(m.jac_F(x0, 4.0, 8000.0)).ravel(), dFd, atol=1e-12)
    assert np.asarray(m.jac_F(x0, 4.0, 8000.0))[1, 0] == pytest.approx(1 / 750.0)


def test_f_dp_equals_f_with_the_valve_drop():
    m = build_model(P)
    x = equilibrium(m) + np.r_[0, 0, 1e5, 0, 2e-5, 0]
    dp = float(m.valve_dp(2e-5, 3.0))
    np.testing.assert_allclose(np.asarray(m.f_dp(x, dp, 7500.0)), np.asarray(m.f(x, 3.0, 7500.0)))
    # d qcdot / d dp_v = -1/L_h, nothing else depends on dp_v
    jd = np.asarray(m.jac_dp(x, dp, 7500.0)).ravel()
    np.testing.assert_allclose(jd, [0, 0, 0, 0, -1 / P.L_h, 0])


def test_semi_active_input_matrix_is_zero_at_rest():
    m = build_model(P, LINEAR)
    np.testing.assert_allclose(m.linearize(equilibrium(m))["B_u"], 0.0, atol=1e-20)


def test_orifice_law_limits():
    m = build_model(P)
    K = 38 / 60000 / (10 * math.sqrt(1e6))
    # turbulent limit (Eq. 21) far above dp_laminar = 2e4 Pa
    # (the laminar joint lowers the flow by dp_laminar / (4 dp) to first order)
    q = float(m.valve_flow(1e6, 10.0))
    assert q == pytest.approx(38 / 60000 * (1 - 2e4 / 4e6), rel=1e-4)
    assert float(m.valve_flow(-4e6, 5.0)) == pytest.approx(-K * 5 * 2000 * (1 - 2e4 / 16e6), rel=1e-5)
    # laminar near zero: slope sqrt(dp_laminar) / G
    G = K * 5.0
    assert float(m.valve_dp(1e-9, 5.0)) / 1e-9 == pytest.approx(math.sqrt(2e4) / G, rel=1e-6)
    for qq in (-1e-3, -1e-6, 0.0, 3e-7, 5e-4):
        assert float(m.valve_flow(m.valve_dp(qq, 2.0), 2.0)) == pytest.approx(qq, rel=1e-9, abs=1e-18)


def test_closed_valve_is_finite_and_nearly_tight():
    m = build_model(P)
    q0 = float(m.valve_flow(1e6, 0.0))
    assert math.isfinite(q0) and 0 < q0 < 1e-4 * 38 / 60000 * 1.01  # stated leakage 1e-3 V
    assert math.isfinite(float(m.valve_dp(1e-4, 0.0)))
    assert float(m.valve_flow(0.0, 0.0)) == 0.0


def test_linear_valve_resistance_matches_model_notes():
    m = build_model(P, LINEAR)
    assert float(m.valve_dp(1.0, 5.0)) == pytest.approx(6.3e9, rel=0.01)
    assert float(m.valve_dp(1.0, 10.0)) == pytest.approx(3.16e9, rel=0.01)


def test_polytropic_accumulator_capacitance():
    m = build_model(P)
    p0a = 10e6 + 101325.0
    for pa in (10.5e6, 12e6, 20e6):  # well above the seat band
        pabs = pa + 101325.0
        c_ref = 1e-3 * p0a ** (1 / 1.4) / (1.4 * pabs ** (1 + 1 / 1.4)) + 1e-5 / 1.8e9
        assert float(m.acc_capacitance(pa)) == pytest.approx(c_ref, rel=2e-3)
    assert float(m.acc_capacitance(5e6)) == pytest.approx(1e-5 / 1.8e9, rel=1e-3)  # on the seat
    c = build_model(P, LINEAR)
    assert float(c.acc_capacitance(3e6)) == pytest.approx(1e-3 / (1.4 * 10e6))  # Eq. 6


def test_valve_lag_state():
    m = build_model(P, ModelOptions(valve_lag=True))
    x = equilibrium(m, u=2.0)
    assert m.rhs(x, 7.0, 7500.0)[-1] == pytest.approx((7.0 - 2.0) / 0.005)


def test_bad_options_and_inputs():
    with pytest.raises(ParameterError, match="valve"):
        ModelOptions(valve="ball")
    with pytest.raises(ParameterError, match="damper"):
        ModelOptions(damper="active")
    with pytest.raises(ParameterError, match="seat_band"):
        ModelOptions(seat_band=0.0)
    with pytest.raises(LimitError, match="outside"):
        equilibrium(build_model(P), u=10.5)
    with pytest.raises(ParameterError):
        build_model({"m": 1})
    with pytest.raises(ParameterError, match="finite"):
        equilibrium(build_model(P), W=float("nan"))


def test_model_is_cached():
    assert build_model(P, ModelOptions()) is build_model(HSDParams(), ModelOptions())


def _hand_rhs(x, u, F_L):
    """Eq. 47 with varying volumes, polytropic gas and the regularised orifice, by hand
    from the model's docstring equations and the paper's numbers."""
    K, m, b = 1.8e9, 750.0, 2000.0
    y, v, pA, pB, qc, pa = x
    V_A = 1e-4 + A_A * (0.6 - y)
    V_B = 1e-4 + A_B * (1.25 - 0.6 + y)
    L_h = 866.0 * 0.01 / (math.pi * 0.0025**2)
    R_h = 8 * 0.01 * 32e-6 * 866.0 / (math.pi * 0.0025**4)
    G = 38e-3 / 60 / 1000.0 * 0.1 * math.sqrt(u * u + 1e-6)
    q_l2 = G * G * 2e4
    dp_v = qc * math.sqrt(qc * qc + q_l2) / G**2
    p0a, w = 10e6 + 101325.0, 5e4
    xs = pa - 10e6
    p_eff = p0a + 0.5 * (xs + math.sqrt(xs * xs + w * w))
    dpeff = 0.5 * (1 + xs / math.sqrt(xs * xs + w * w))
    V_oil = 1e-3 * (1 - (p0a / p_eff) ** (1 / 1.4)) + 1e-5 / K * pa
    C_acc = 1e-3 / 1.4 * (p0a / p_eff) ** (1 / 1.4) / p_eff * dpeff + 1e-5 / K
    return np.array([
        v,
        (F_L - b * v - A_A * pA + A_B * pB) / m,
        K * (A_A * v - qc) / V_A,
        -K * A_B * v / V_B,
        (pA - pa - R_h * qc - dp_v) / L_h,
        math.exp((pA - pa) / K) * qc / (C_acc + V_oil / K),
    ])


def test_rhs_matches_hand_written_equations():
    m = build_model(P)
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = np.array([rng.uniform(-2e-3, 2e-3), rng.uniform(-0.1, 0.1), rng.uniform(8e6, 13e6),
                      rng.uniform(6e6, 11e6), rng.uniform(-1e-4, 1e-4), rng.uniform(9.8e6, 13e6)])
        u, F = rng.uniform(0, 10), rng.uniform(5e3, 1e4)
        ref = _hand_rhs(x, u, F)
        np.testing.assert_allclose(m.rhs(x, u, F), ref, rtol=1e-10)
