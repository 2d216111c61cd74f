"""Energy balance and conserved quantities (docs/model.md §4) on simulated runs."""

import numpy as np
import pytest

from hydraulics.energy import energy_balance, gas_energy, invariants
from hydraulics.model import ModelOptions, build_model
from hydraulics.params import HSDParams
from hydraulics.simulate import simulate
from loads import profiles

P = HSDParams()
RISEFALL = profiles.risefall(amplitude=1500.0, start=0.02, duration=0.08, t_end=0.3)


@pytest.mark.parametrize("opts", [
    ModelOptions(),  # the default: varying volumes, polytropic gas, orifice
    ModelOptions(accumulator="constant"),
    ModelOptions(valve="linear"),
    ModelOptions(valve_lag=True),
    ModelOptions(volumes="constant"),
    ModelOptions(volumes="constant", accumulator="constant", valve="linear"),
    ModelOptions(damper="none"),
])
@pytest.mark.parametrize("u", [1.0, 8.0])
def test_energy_balance_closes(opts, u):
    m = build_model(P, opts)
    r = simulate(m, profile=RISEFALL, u=u, dt=1e-4)
    eb = energy_balance(m, t=r.t, x=r.x, outputs=r.outputs, F_L=r.F_L)
    # the requirement is 1e-3; the trapezoidal quadrature at 0.1 ms leaves ~1e-5
    assert eb["relative"] < 1e-4
    assert eb["valve"] >= 0 and eb["tube"] >= 0 and eb["viscous"] > 0


def test_varying_volume_balance_terms_are_the_ones_derived_by_hand():
    m = build_model(P, ModelOptions())
    r = simulate(m, profile=RISEFALL, u=1.0, dt=1e-4)
    eb = energy_balance(m, t=r.t, x=r.x, outputs=r.outputs, F_L=r.F_L)
    K = P.oil.K
    dp = r.state("pA") - r.state("pa")
    # D_line = qc (K expm1(dp/K) - dp) ~ qc dp^2/(2K): bounded by max|dp|/(2K) (1 + eps)
    # times the energy qc dp that crosses the line (valve + tube loss + line energy)
    port = np.sum(np.abs(0.5 * (r.state("qc")[1:] * dp[1:] + r.state("qc")[:-1] * dp[:-1]))
                  * np.diff(r.t))
    assert 0 < abs(eb["line_defect"]) <= 1.01 * np.abs(dp).max() / (2 * K) * port
    # compression energy of the accumulator oil: V_oil(pa) (K expm1(pa/K) - pa), by hand
    Voil = np.asarray(m.oil_volume_acc(r.state("pa")[[0, -1]])).ravel()
    pa = r.state("pa")[[0, -1]]
    hand = Voil * (K * np.expm1(pa / K) - pa)
    assert eb["d_oil_acc"] == pytest.approx(hand[1] - hand[0], rel=1e-9)
    # without those two terms the balance closes only to O(p/K) (the old accounting)
    scale = eb["valve"] + eb["tube"] + eb["viscous"] + sum(
        abs(v) for k, v in eb.items() if k.startswith("d_"))
    bare = eb["residual"] + eb["d_oil_acc"] + eb["line_defect"]
    assert 30 * abs(eb["residual"]) < abs(bare) < P.p_A0 / P.oil.K * scale


@pytest.mark.parametrize("opts", [
    ModelOptions(), ModelOptions(volumes="constant", accumulator="constant"),
    ModelOptions(volumes="constant"), ModelOptions(accumulator="constant"),
    ModelOptions(damper="none"),
])
def test_invariants_hold(opts):
    m = build_model(P, opts)
    r = simulate(m, profile=RISEFALL, u=2.0, dt=1e-3)
    inv = invariants(m, r.x)
    # the oil that moves: A_A times the largest displacement
    moved = P.A_A * np.abs(r.state("y")).max()
    for k, arr in inv.items():
        assert np.abs(arr - arr[0]).max() < 1e-6 * moved, k


def test_gas_energy_matches_adiabatic_formula():
    m = build_model(P)
    p0a, pat = 10e6 + 101325.0, 101325.0
    p1, p2 = 11e6, 13e6  # above the seat band
    E = gas_energy(m, np.array([p2]), p_ref=p1)[0]
    # int p_gauge dV_oil = -int (p_abs - p_atm) dV_gas, V_gas = V0 (p0/p)^(1/k)
    Vg = lambda p: 1e-3 * (p0a / (p + pat)) ** (1 / 1.4)  # noqa: E731
    # adiabatic compression work on the gas: -int p_abs dV_gas = (p2 V2 - p1 V1) / (k - 1)
    work_abs = (Vg(p2) * (p2 + pat) - Vg(p1) * (p1 + pat)) / (1.4 - 1)
    ref = work_abs - pat * (Vg(p1) - Vg(p2))
    seat = 1e-5 / 1.8e9 * (p2**2 - p1**2) / 2
    assert E == pytest.approx(ref + seat, rel=1e-3)
