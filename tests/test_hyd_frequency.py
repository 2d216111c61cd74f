"""Tests of hydraulics.frequency against hand-worked circuit formulas and python-control."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from hydraulics.frequency import (
    FREQUENCY_UNITS,
    G_a,
    Z_a,
    Z_p,
    Z_v,
    damping_index,
    figure5_6_data,
    figure7_data,
    figure8_data,
    frequency_response,
    ratio_grid,
)
from hydraulics.params import HSDParams
from rbs_base.errors import LimitError, ParameterError

RHO, NU, K = 866.0, 32e-6, 1.8e9
R_T, L_T = 0.0025, 0.01
V0, P0, KAPPA = 1e-3, 10e6, 1.4
K_Q, K_Z = 38e-3 / 60.0 / 1000.0, 0.1  # q_vn/sqrt(1 MPa), z_max/u_max

L_PHYS = RHO * L_T / (math.pi * R_T**2)
L_PRINTED = RHO * math.sqrt(K / RHO) / (math.pi * R_T**2)
R_H = 8 * L_T * NU * RHO / (math.pi * R_T**4)
C_A = V0 / (KAPPA * P0)


def R_hand(u, dp0):
    return 2 * math.sqrt(dp0) / (K_Q * K_Z * u)


@pytest.fixture(scope="module", params=["physical", "printed"])
def case(request):
    p = HSDParams().replace(**{"tube.inductance": request.param})
    L = L_PHYS if request.param == "physical" else L_PRINTED
    return p, L


def test_Za_equals_series_RLC_circuit(case):
    p, L = case
    wn = 1 / math.sqrt(C_A * L)
    w = wn * np.logspace(-2, 2, 57)
    circuit = R_H + 1j * w * L + 1 / (1j * w * C_A)
    assert np.allclose(Z_a(w, p), circuit, rtol=1e-10, atol=0)
    # Eqs. (16)-(17): modulus and argument
    x = w / wn - wn / w
    alpha, beta = 1 / (C_A * wn), C_A * R_H * wn
    assert np.allclose(np.abs(Z_a(w, p)), alpha * np.sqrt(beta**2 + x**2), rtol=1e-10)
    assert np.allclose(np.angle(Z_a(w, p)), np.arctan(x / beta), rtol=1e-10, atol=1e-12)


def test_Za_broadcasts_over_parameter_grids():
    w = np.array([1.0, 10.0, 100.0])[:, None]
    beta = np.array([0.1, 0.5])[None, :]
    z = Z_a(w, alpha=2.0, beta=beta, omega_n=10.0)
    assert z.shape == (3, 2)
    assert z[1, 0] == pytest.approx(2.0 * 0.1)  # at resonance only the real part
    assert z[2, 1] == pytest.approx(2.0 * (0.5 + 1j * (10.0 - 0.1)))


def test_Ga_bode_data_equals_inverse_Za(case):
    p, L = case
    G = G_a(p)
    wn = 1 / math.sqrt(C_A * L)
    w = wn * np.logspace(-1.5, 1.5, 41)
    resp = control.frequency_response(G, w)
    H = resp.magnitude.ravel() * np.exp(1j * resp.phase.ravel())
    assert np.allclose(H, 1.0 / Z_a(w, p), rtol=1e-8)
    # poles are those of s^2 + 2 zeta wn s + wn^2 (corrected Eq. 8 denominator)
    zeta = 0.5 * C_A * R_H * wn
    ref = np.roots([1.0, 2 * zeta * wn, wn**2])
    assert np.allclose(np.sort_complex(G.poles()), np.sort_complex(ref), rtol=1e-8)


@pytest.mark.parametrize("u", [1.0, 2.0, 5.0, 10.0])
@pytest.mark.parametrize("pA", [1e6, 4e6])
def test_damping_index_at_resonance_is_independent_of_inductance(case, u, pA):
    p, L = case
    wn = 1 / math.sqrt(C_A * L)
    D = damping_index(wn, p, u, pA)
    assert D == pytest.approx(20 * math.log10(1 + R_hand(u, pA) / R_H), rel=1e-10)


def test_eq33_modulus_equals_complex_ratio(case):
    p, L = case
    wn = 1 / math.sqrt(C_A * L)
    alpha, beta = 1 / (C_A * wn), C_A * R_H * wn
    w = wn * np.logspace(-1, 1, 33)
    x = w / wn - wn / w
    for u, pA in [(1.0, 1e6), (5.0, 1e6), (5.0, 6e6), (10.0, 2e6)]:
        R = R_hand(u, pA)
        eq33 = np.sqrt(1 + (R**2 + 2 * R * alpha * beta) / (alpha**2 * beta**2 + alpha**2 * x**2))
        za = R_H + 1j * w * L + 1 / (1j * w * C_A)
        assert np.allclose(np.abs(1 + R / za), eq33, rtol=1e-10)
        assert np.allclose(np.abs(Z_p(w, p, u, pA)), eq33, rtol=1e-10)
        assert np.allclose(damping_index(w, p, u, pA), 20 * np.log10(eq33), rtol=1e-10, atol=1e-12)


def test_grid_broadcasting_equals_pointwise_values():
    p = HSDParams()
    w = p.omega_n * np.array([0.3, 1.0, 2.5])
    u = np.array([1.0, 5.0])
    pA = np.array([1e6, 2e6, 8e6])
    D = damping_index(w[:, None, None], p, u[None, :, None], pA[None, None, :])
    assert D.shape == (3, 2, 3)
    for i, wi in enumerate(w):
        for j, uj in enumerate(u):
            for k, pk in enumerate(pA):
                za = R_H + 1j * wi * L_PHYS + 1 / (1j * wi * C_A)
                assert D[i, j, k] == pytest.approx(20 * math.log10(abs(1 + R_hand(uj, pk) / za)), rel=1e-10)


def test_damping_index_far_from_resonance_tends_to_zero_dB():
    # |Z_a| -> inf at omega -> 0 and omega -> inf, so Z_p -> 1 and D -> 0 dB
    p = HSDParams()
    D = damping_index(p.omega_n * np.array([1e-6, 1e6]), p, 5.0, 1e6)
    assert np.all(np.abs(D) < 1e-3) and np.all(D > 0)


def test_closed_valve_gives_infinite_Zp():
    p = HSDParams()
    assert np.isinf(damping_index(p.omega_n, p, 0.0, 1e6))
    assert np.isinf(Z_p(100.0, p, 0.0, 1e6).real)


def test_nominal_linearisation_uses_eq25():
    p = HSDParams()
    D = damping_index(p.omega_n, p, 5.0, np.array([1e6, 9e6]), linearisation="nominal")
    ref = 20 * math.log10(1 + R_hand(5.0, 1e6) / R_H)
    assert np.allclose(D, ref, rtol=1e-10)


def test_Zv_pt1_and_pure_resistance():
    R, T = 3e9, 0.01
    assert Z_v(123.0, R) == pytest.approx(R)
    z = Z_v(1 / T, R, T)  # corner frequency: |Z| = R/sqrt2, phase -45 deg
    assert abs(z) == pytest.approx(R / math.sqrt(2), rel=1e-12)
    assert np.angle(z) == pytest.approx(-math.pi / 4, rel=1e-12)
    w = np.logspace(0, 4, 9)
    assert np.allclose(Z_v(w, R, T), R / (1 + 1j * w * T), rtol=1e-14)
    assert np.isinf(Z_v(1.0, np.inf).real) and Z_v(1.0, np.inf).imag == 0


def test_pt1_valve_in_Zp():
    p = HSDParams()
    w, T = p.omega_n, 2e-3
    R = R_hand(5.0, 1e6)
    za = R_H + 1j * w * L_PHYS + 1 / (1j * w * C_A)
    ref = abs(1 + (R / (1 + 1j * w * T)) / za)
    assert abs(Z_p(w, p, 5.0, 1e6, T=T)) == pytest.approx(ref, rel=1e-10)


@pytest.mark.parametrize(
    "call,exc,match",
    [
        (lambda p: Z_a(0.0, p), ParameterError, "omega"),
        (lambda p: Z_a(-1.0, p), ParameterError, "omega"),
        (lambda p: Z_a(1.0), ParameterError, "params or all of"),
        (lambda p: Z_v(1.0, -1.0), ParameterError, "resistance"),
        (lambda p: Z_v(1.0, 1.0, -0.1), ParameterError, "time constant"),
        (lambda p: damping_index(1.0, p, 11.0, 1e6), LimitError, "valve command"),
        (lambda p: damping_index(1.0, p, 5.0, -1e5), ParameterError, "pA"),
        (lambda p: damping_index(1.0, p, 5.0, 1e6, linearisation="x"), ParameterError, "linearisation"),
        (lambda p: ratio_grid(0.0, 10.0), ParameterError, "ratio"),
        (lambda p: ratio_grid(5.0, 1.0), ParameterError, "ratio"),
        (lambda p: ratio_grid(0.1, 10.0, 1), ParameterError, "points"),
    ],
)
def test_bad_input_raises(call, exc, match):
    with pytest.raises(exc, match=match):
        call(HSDParams())


def test_ratio_grid_contains_exactly_one():
    for lo, hi, n in [(0.1, 10, 401), (0.1, 10, 400), (0.5, 3, 7), (2.0, 5.0, 5)]:
        r = ratio_grid(lo, hi, n)
        assert (r == 1.0).sum() == 1
        assert np.all(np.diff(r) > 0)


def test_frequency_result_table():
    p = HSDParams()
    res = frequency_response(p, u=[1.0, 5.0], pA=[1e6, 2e6, 3e6], ratio=ratio_grid(0.5, 2.0, 11))
    df = res.to_frame()
    assert list(df.columns) == list(FREQUENCY_UNITS)
    assert len(df) == 11 * 2 * 3
    at1 = df[df.ratio == 1.0]
    assert len(at1) == 6
    for _, row in at1.iterrows():
        assert row.D_dB == pytest.approx(20 * math.log10(1 + R_hand(row.u_V, row.pA_Pa) / R_H), rel=1e-10)
        assert row.Za_abs == pytest.approx(R_H, rel=1e-10)
        assert row.Za_arg_rad == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(df.omega_rad_s, df.ratio * p.omega_n, rtol=1e-15)
    assert np.allclose(df.D_dB, 20 * np.log10(df.Zp_abs), rtol=1e-12)


def test_figure5_6_dimensionless_shape():
    df = figure5_6_data(betas=(0.1, 0.5, 2.0), ratio=ratio_grid(0.1, 10.0, 41))
    for beta, g in df.groupby("beta"):
        r = g.ratio.to_numpy()
        x = r - 1 / r
        assert np.allclose(g.Za_over_alpha, np.sqrt(beta**2 + x**2), rtol=1e-12)
        assert np.allclose(g.log10_Za_over_alpha, np.log10(np.sqrt(beta**2 + x**2)), rtol=1e-12)
        assert np.allclose(g.Za_arg_rad, np.arctan(x / beta), rtol=1e-12, atol=1e-14)
        # minimum beta at resonance; phase -> -pi/2 / +pi/2 far below / above
        assert g.Za_over_alpha.min() == pytest.approx(beta, rel=1e-12)
        assert g.Za_arg_rad.iloc[0] < -1.3 and g.Za_arg_rad.iloc[-1] > 1.3


def test_figure7_closing_the_valve_raises_D_at_resonance():
    res = figure7_data()
    assert res.inductance == "physical"
    assert list(res.u) == [1.0, 2.0, 5.0, 10.0] and list(res.pA) == [1e6]
    i1 = int(np.flatnonzero(res.ratio == 1.0)[0])
    D = res.D_dB[i1, :, 0]
    assert np.all(np.diff(D) < 0)  # larger u = more open = lower R = lower D
    ref = [20 * math.log10(1 + R_hand(u, 1e6) / R_H) for u in (1, 2, 5, 10)]
    assert np.allclose(D, ref, rtol=1e-10)
    assert figure7_data(inductance="printed").inductance == "printed"


def test_figure8_uses_R_at_dp0_equal_pA():
    res = figure8_data(pA=(1e6, 4e6))
    assert res.u.tolist() == [5.0]
    assert res.R[0, 1] / res.R[0, 0] == pytest.approx(2.0, rel=1e-12)  # sqrt(4)
    i1 = int(np.flatnonzero(res.ratio == 1.0)[0])
    assert res.D_dB[i1, 0, 1] == pytest.approx(20 * math.log10(1 + R_hand(5.0, 4e6) / R_H), rel=1e-10)


def test_polytropic_capacitance_option_against_hand_formula():
    p = HSDParams()
    p_atm, kappa, V0 = 101325.0, 1.4, 1e-3
    w = p.omega_n * np.array([0.5, 1.0, 2.0])
    for pA in (12e6, 15e6):
        C = V0 * (10e6 + p_atm) ** (1 / kappa) / (kappa * (pA + p_atm) ** (1 + 1 / kappa))
        za = R_H + 1j * w * L_PHYS + 1 / (1j * w * C)
        ref = 20 * np.log10(np.abs(1 + R_hand(5.0, pA) / za))
        D = damping_index(w, p, 5.0, pA, capacitance="polytropic")
        assert np.allclose(D, ref, rtol=1e-10)
    # below the 10 MPa precharge the accumulator is seated: only the oil under the
    # diaphragm (10 mL) is compliant, so |Z_a| is huge and D small at omega_n(Eq. 6)
    C_seat = 1e-5 / K
    za = R_H + 1j * p.omega_n * L_PHYS + 1 / (1j * p.omega_n * C_seat)
    D = damping_index(p.omega_n, p, 5.0, 1e6, capacitance="polytropic")
    assert D == pytest.approx(20 * math.log10(abs(1 + R_hand(5.0, 1e6) / za)), rel=1e-10)
    assert D < 0.1 * damping_index(p.omega_n, p, 5.0, 1e6)


def test_frequency_response_polytropic_Za_depends_on_pA():
    p = HSDParams()
    res = frequency_response(p, u=[5.0], pA=[1e6, 12e6], ratio=[0.5, 1.0, 2.0],
                             capacitance="polytropic")
    assert res.Za.shape == (3, 2) and res.capacitance == "polytropic"
    df = res.to_frame()
    a = df[(df.ratio == 1.0) & (df.pA_Pa == 1e6)].Za_abs.item()
    b = df[(df.ratio == 1.0) & (df.pA_Pa == 12e6)].Za_abs.item()
    assert a > 100 * b
    with pytest.raises(ParameterError, match="capacitance"):
        damping_index(1.0, p, 5.0, 1e6, capacitance="isothermal")
