"""Physics tests of studies.paper_figures (data of the paper's Figures 11-16).

References are worked out here by hand from the paper's numbers and docs/model.md §4
(hydraulic springs, the linearised Eq. 47 assembled independently of the code under
test), or are exact properties of the equations (linearity, definitions of the metrics).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from hydraulics.model import ModelOptions
from hydraulics.params import HSDParams
from studies import paper_figures as studies

# Paper / docs/model.md numbers, typed in by hand.
K, M, B = 1.8e9, 750.0, 2000.0
A_A = math.pi * 0.05**2 / 4
A_B = math.pi * (0.05**2 - 0.028**2) / 4
V_A = 1e-4 + A_A * 0.6             # piston side at y_s = 0.6 m
V_B = 1e-4 + A_B * (1.25 - 0.6)    # rod side
W, P_B0 = 7500.0, 9.5e6
P_A0 = (W + A_B * P_B0) / A_A      # force balance at rest
L_H = 866.0 * 0.01 / (math.pi * 0.0025**2)
R_H = 8 * 0.01 * 32e-6 * 866.0 / (math.pi * 0.0025**4)
P_ATM, P0, V0, KAPPA = 101325.0, 10e6, 1e-3, 1.4


@pytest.fixture(scope="module")
def fig11():
    return studies.figures_11_13()


def _ringing(t, v, t_from):
    """Damped angular frequency (rad/s) and decay rate (1/s) of the tail of ``v``.

    Frequency from the mean spacing of the upward zero crossings (linear interpolation),
    decay rate from a straight-line fit of log|v| at the half-cycle peaks.
    """
    sel = t >= t_from
    t, v = t[sel], v[sel]
    up = np.nonzero((v[:-1] < 0) & (v[1:] >= 0))[0]
    tz = t[up] - v[up] * (t[up + 1] - t[up]) / (v[up + 1] - v[up])
    omega = 2 * math.pi / np.mean(np.diff(tz))
    zc = np.nonzero(np.sign(v[:-1]) != np.sign(v[1:]))[0]
    peaks_t, peaks_a = [], []
    for a, b in itertools.pairwise(zc):
        k = a + 1 + int(np.argmax(np.abs(v[a + 1:b + 1])))
        peaks_t.append(t[k])
        peaks_a.append(abs(v[k]))
    slope = np.polyfit(peaks_t, np.log(peaks_a), 1)[0]
    return omega, -slope


def _hand_linear_damped_matrix(u: float) -> np.ndarray:
    """Eq. (47) linearised at rest by hand: states y, v, pA, pB, qc, pa.

    At rest the regularised orifice is laminar: resistance sqrt(dp_laminar)/G with
    G = K_q K_z u (docs/model.md §3); the accumulator capacitance is the polytropic one
    at the static gas pressure (docs/model.md §2).
    """
    G = (38e-3 / 60 / math.sqrt(1e6)) * (1.0 / 10.0) * u
    R_v = math.sqrt(2e4) / G
    p_abs, p0_abs = P_A0 + P_ATM, P0 + P_ATM
    C_acc = V0 * p0_abs ** (1 / KAPPA) / (KAPPA * p_abs ** (1 + 1 / KAPPA)) + 1e-5 / K
    C_A, C_B = V_A / K, V_B / K
    return np.array([
        [0, 1, 0, 0, 0, 0],
        [0, -B / M, -A_A / M, A_B / M, 0, 0],
        [0, A_A / C_A, 0, 0, -1 / C_A, 0],
        [0, -A_B / C_B, 0, 0, 0, 0],
        [0, 0, 1 / L_H, 0, -(R_H + R_v) / L_H, -1 / L_H],
        [0, 0, 0, 0, 1 / C_acc, 0],
    ])


def test_undamped_ringing_is_the_hydraulic_spring(fig11):
    r = fig11.runs["undamped"]
    # chamber A closed: two oil springs in parallel, k = A_A^2/C_A + A_B^2/C_B
    k = A_A**2 * K / V_A + A_B**2 * K / V_B
    sigma = B / (2 * M)
    omega_d = math.sqrt(k / M - sigma**2)
    omega, decay = _ringing(r.t, r.state("v"), t_from=0.35)  # after the pulse (0.1..0.3 s)
    assert omega == pytest.approx(omega_d, rel=1e-4)
    assert decay == pytest.approx(sigma, rel=3e-3)


def test_damped_ringing_matches_hand_linearisation(fig11):
    r = fig11.runs["damped"]
    ev = np.linalg.eigvals(_hand_linear_damped_matrix(5.0))
    osc = ev[np.abs(ev.imag) > 1.0]
    slow = osc[np.argmin(np.abs(osc.real))]
    # the tail (t > 1 s) is small: laminar valve, linear model
    omega, decay = _ringing(r.t, r.state("v"), t_from=1.0)
    # (seat-band smoothing and the orifice's residual nonlinearity: ~1e-3)
    assert omega == pytest.approx(abs(slow.imag), rel=1e-3)
    assert decay == pytest.approx(-slow.real, rel=1e-2)


def test_damper_makes_the_ringing_decay_faster_and_settle_sooner(fig11):
    _, d_none = _ringing(fig11.runs["undamped"].t, fig11.runs["undamped"].state("v"), 0.35)
    _, d_pass = _ringing(fig11.runs["damped"].t, fig11.runs["damped"].state("v"), 1.0)
    assert d_pass > 1.5 * d_none
    s = fig11.summary.set_index("run")
    assert s.loc["damped", "settling_s"] < s.loc["undamped", "settling_s"]
    # quasi-static share of a force step taken by p_A: k_side_A / (k_side_A + k_B) / A_A;
    # the accumulator makes side A soft, so the damped pressure rise is far smaller
    assert s.loc["damped", "delta_p"] < 0.1 * s.loc["undamped", "delta_p"]


def test_undamped_pressure_peak_is_twice_the_static_share():
    # A rectangular pulse on a lightly damped spring-mass overshoots to ~2x the static
    # deflection: dp_A = 2 dF (A_A K/V_A) / k, k the two oil springs (hand).
    F = 1000.0
    r = studies.figures_11_13(F=F, t_end=0.4).runs["undamped"]
    k = A_A**2 * K / V_A + A_B**2 * K / V_B
    dp_static = F * (A_A * K / V_A) / k
    zeta = B / (2 * math.sqrt(k * M))
    overshoot = 1 + math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert r.metrics.peak_pA - r.metrics.p_set == pytest.approx(overshoot * dp_static, rel=3e-3)


def test_figure14_peak_grows_with_force_and_orifice_is_superlinear():
    forces = (500.0, 1000.0, 2000.0, 4000.0)
    s = studies.figure_14(forces=forces, t_end=1.0).summary
    rise = (s["peak_pA"] - s["peak_pA"] / (1 + s["delta_p"])).to_numpy()
    assert np.all(np.diff(s["peak_pA"]) > 0)
    assert np.all(np.diff(s["min_pB"]) < 0)  # the rod side unloads as the shock grows
    # turbulent orifice: more flow, more resistance, less relief -> rise/F grows with F
    assert np.all(np.diff(rise / np.array(forces)) > 0)


def test_figure14_with_linear_model_is_exactly_proportional():
    # valve, accumulator and volumes linear: superposition, rise/F independent of F
    opts = ModelOptions(valve="linear", accumulator="constant", volumes="constant")
    forces = (500.0, 1000.0, 4000.0)
    s = studies.figure_14(forces=forces, t_end=0.6, options=opts).summary
    rise = (s["peak_pA"] - P_A0).to_numpy() / np.array(forces)
    np.testing.assert_allclose(rise, rise[0], rtol=1e-6)
    np.testing.assert_allclose(s["delta_p"] / np.array(forces), s["delta_p"][0] / forces[0],
                               rtol=1e-6)


@pytest.mark.parametrize("study", [
    lambda: studies.figure_15(t_end=2.0),
    lambda: studies.figure_16(t_end=1.0),
], ids=["figure15-irregular", "figure16-risefall"])
def test_irregular_and_risefall_report_the_metrics(study):
    res = study()
    s = res.summary.set_index("run")
    assert list(res.summary.columns) == list(studies.SUMMARY_COLUMNS)
    assert set(s.index) == {"damped", "undamped"}
    assert np.isfinite(res.summary.drop(columns="run").to_numpy()).all()
    for label, r in res.runs.items():
        pA, pB = r.state("pA"), r.state("pB")
        row = s.loc[label]
        assert row["peak_pA"] == pA.max() and row["min_pA"] == pA.min()
        assert row["min_pB"] == pB.min()
        assert row["delta_p"] == pytest.approx((pA.max() - pA[0]) / pA[0], rel=1e-12)
        assert 0 <= row["settling_s"] <= r.t[-1]
        assert pA[0] == pytest.approx(P_A0, rel=1e-12)
        # dissipated energy >= the viscous part computed here (trapezoid of b v^2)
        v = r.state("v")
        visc = float(np.sum(0.5 * (v[1:] ** 2 + v[:-1] ** 2) * np.diff(r.t)) * B)
        if label == "undamped":
            assert row["energy_J"] == pytest.approx(visc, rel=1e-12)
        else:
            assert row["energy_J"] > visc
    # both shock shapes unload the actuator as well: p_A falls below p_set, and the
    # damper narrows the swing in both directions
    for col, better in (("peak_pA", "lt"), ("min_pA", "gt")):
        d, n = s.loc["damped", col], s.loc["undamped", col]
        assert (d < n) if better == "lt" else (d > n)
    assert s.loc["undamped", "min_pA"] < P_A0


def test_studies_use_the_given_parameters():
    p = HSDParams().replace(**{"load.W": 8000.0})
    r = studies.figures_11_13(p, t_end=0.2).runs["damped"]
    assert r.metrics.p_set == pytest.approx((8000.0 + A_B * P_B0) / A_A, rel=1e-12)
