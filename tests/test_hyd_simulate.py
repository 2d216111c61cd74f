"""Tests of hydraulics.simulate: cross-checks against solve_ivp, linearisation, statics."""

import math
import warnings

import numpy as np
import pytest
from scipy import signal

from hydraulics.model import AccumulatorInactiveWarning, ModelOptions, build_model, equilibrium
from hydraulics.params import HSDParams
from hydraulics.simulate import settling_time, simulate, simulate_scipy, step_function
from loads import profiles
from rbs_hsd.errors import LimitError, ParameterError, SolverError

P = HSDParams()
LINEAR = ModelOptions(valve="linear", accumulator="constant", volumes="constant")
PULSE = profiles.pulse(amplitude=1000.0, start=0.02, duration=0.1, t_end=0.25)


@pytest.mark.parametrize("u", [5.0, 1.0])
@pytest.mark.parametrize("opts", [ModelOptions(), LINEAR])
def test_matches_solve_ivp_bdf(u, opts):
    m = build_model(P, opts)
    r = simulate(m, profile=PULSE, u=u, dt=1e-3)
    ref = simulate_scipy(m, profile=PULSE, u=u, dt=1e-3, method="BDF")
    excursion = np.ptp(ref["x"][:, 2])
    assert np.abs(r.x[:, 2] - ref["x"][:, 2]).max() < 2e-3 * excursion
    assert np.abs(r.x[:, 0] - ref["x"][:, 0]).max() < 2e-3 * np.ptp(ref["x"][:, 0])


def test_undamped_matches_solve_ivp_radau():
    m = build_model(P, ModelOptions(damper="none"))
    r = simulate(m, profile=PULSE, dt=2e-4)
    ref = simulate_scipy(m, profile=PULSE, dt=2e-4, method="Radau")
    assert np.abs(r.x[:, 2] - ref["x"][:, 2]).max() < 2e-3 * np.ptp(ref["x"][:, 2])


@pytest.mark.parametrize("opts", [LINEAR, ModelOptions(volumes="constant", accumulator="constant")])
def test_small_shock_matches_own_linearisation(opts):
    m = build_model(P, opts)
    x0 = equilibrium(m)
    prof = profiles.pulse(amplitude=1.0, start=0.01, duration=0.05, t_end=0.2)
    r = simulate(m, profile=prof, u=5.0, dt=2e-4)
    L = m.linearize(x0, u0=5.0)
    sys = signal.StateSpace(L["A"], L["E"], np.eye(m.nx), np.zeros((m.nx, 1)))
    _, yl, _ = signal.lsim(sys, r.F_L - r.F_L[0], r.t)
    dev = r.x - x0
    for j in (0, 2, 3):
        assert np.abs(dev[:, j] - yl[:, j]).max() < 1e-3 * np.abs(yl[:, j]).max()


@pytest.mark.parametrize("damper", ["passive", "none"])
def test_static_deflection_matches_hand_stiffness(damper):
    opts = ModelOptions(damper=damper, valve="linear", accumulator="constant", volumes="constant")
    m = build_model(P, opts)
    dF = 2000.0
    prof = profiles.step(amplitude=dF, start=0.01, t_end=3.0 if damper == "passive" else 8.0)
    r = simulate(m, profile=prof, u=10.0, dt=2e-3)
    K, A_A, A_B = 1.8e9, math.pi * 0.05**2 / 4, math.pi * (0.05**2 - 0.028**2) / 4
    C_A = (1e-4 + A_A * 0.6) / K
    C_B = (1e-4 + A_B * (1.25 - 0.6)) / K
    C_a = 1e-3 / (1.4 * 10e6)
    # A_A dpA - A_B dpB = dF; dpB = -A_B dy / C_B; dpA = A_A dy / (C_A + C_a) (A and
    # accumulator at one pressure, oil volume conserved) or / C_A without damper.
    C_side_A = C_A + C_a if damper == "passive" else C_A
    dy = dF / (A_A**2 / C_side_A + A_B**2 / C_B)
    assert r.x[-1, 0] == pytest.approx(dy, rel=1e-3)
    assert r.x[-1, 3] - r.x[0, 3] == pytest.approx(-A_B * dy / C_B, rel=1e-3)


def test_settling_time_of_known_decay():
    t = np.linspace(0, 10, 100001)
    F = np.where(t >= 1.0, 1.0, 0.0)
    pA = 5.0 + np.where(t >= 1.0, np.exp(-(t - 1.0) / 0.5), 0.0)
    # |pA - final| <= 0.02 * peak after 0.5 ln 50 s
    assert settling_time(t, pA, F) == pytest.approx(0.5 * math.log(50), abs=2e-4)
    assert settling_time(t, pA, np.zeros_like(t)) == 0.0


def test_metrics_and_dataframe():
    r = simulate(P, profile=PULSE, u=5.0)
    pA = r.state("pA")
    assert r.metrics.p_set == pytest.approx(P.p_A0)
    assert r.metrics.delta_p == pytest.approx((pA.max() - pA[0]) / pA[0])
    assert r.metrics.min_pB == pytest.approx(r.state("pB").min())
    assert r.metrics.energy_J > 0 and r.solver_wall_s > 0
    df = r.to_dataframe()
    assert list(df.columns) == ["t", "y", "v", "pA", "pB", "qc", "pacc", "pL", "F"]
    np.testing.assert_allclose(df["pL"], df["pA"] - P.area_ratio * df["pB"])
    np.testing.assert_allclose(df["F"].max(), 1000.0)


def test_command_forms_agree_and_vm_equals_compiled():
    t_prof = (PULSE.t, PULSE.F_L)
    a = simulate(P, profile=t_prof, u=3.0)
    b = simulate(P, profile=t_prof, u=lambda t: 3.0, compile=False)
    c = simulate(P, profile=t_prof, u=np.full(PULSE.t.size, 3.0))
    np.testing.assert_allclose(a.x, b.x, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.x, c.x, rtol=0, atol=0)


def test_step_function_matches_simulate_under_constant_load():
    m = build_model(P)
    x0 = equilibrium(m)
    step = step_function(m, 1e-3, 2, newton=2)
    x = x0.copy()
    for _ in range(50):
        x = np.asarray(step(x, 5.0, 8500.0)).ravel()
    r = simulate(m, profile=(np.array([0.0, 0.05]), np.array([8500.0, 8500.0])), u=5.0,
                 x0=x0, fallback=False)
    np.testing.assert_allclose(x, r.x[-1], rtol=1e-12)


def test_valve_lag_run_and_u0_closed_valve():
    r = simulate(P, profile=PULSE, u=5.0, options=ModelOptions(valve_lag=True))
    assert r.x.shape[1] == 7
    closed = simulate(P, profile=PULSE, u=0.0, options=LINEAR)
    none = simulate(P, profile=PULSE, options=ModelOptions(damper="none", volumes="constant"))
    # u = 0 is the closed valve: the damped model behaves as the one without damper,
    # up to the stated leakage (1e-3 V equivalent): well within 1 % of the excursion
    exc = np.ptp(none.state("pA"))
    assert np.abs(closed.state("pA") - none.state("pA")).max() < 1e-2 * exc


def test_precharge_above_working_pressure_warns():
    p = P.replace(p_B0=2e6)  # p_A0 = 5.2 MPa < p0 = 10 MPa
    with pytest.warns(AccumulatorInactiveWarning, match="inactive"):
        simulate(p, profile=PULSE, u=5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccumulatorInactiveWarning)
        simulate(P, profile=PULSE, u=5.0)


def test_cavitation_raises_with_time_and_chamber():
    prof = profiles.step(amplitude=20000.0, start=0.01, t_end=0.1)
    with pytest.raises(SolverError, match=r"chamber B .* at t = 0\.0"):
        simulate(P, profile=prof, u=5.0)


def test_unconverged_newton_is_reported_not_returned():
    with pytest.raises(SolverError, match=r"reached t = 0\.0"):
        simulate(P, profile=PULSE, u=1.0, newton=1, substeps=1, dt=5e-3, fallback=False)


def test_bad_inputs():
    with pytest.raises(LimitError, match="outside"):
        simulate(P, profile=PULSE, u=11.0)
    with pytest.raises(LimitError):
        simulate(P, profile=PULSE, u=lambda t: -1.0)
    with pytest.raises(ParameterError, match="increasing"):
        simulate(P, profile=(np.array([0.0, 0.2, 0.1]), np.full(3, 7500.0)))
    with pytest.raises(ParameterError, match="finite"):
        simulate(P, profile=(np.array([0.0, 0.1]), np.array([7500.0, np.nan])))
    with pytest.raises(ParameterError, match="beyond"):
        simulate(P, profile=PULSE, t_end=5.0)
    with pytest.raises(ParameterError, match="dt"):
        simulate(P, profile=PULSE, dt=0.0)
    with pytest.raises(ParameterError, match="method"):
        simulate(P, profile=PULSE, method="euler")
    with pytest.raises(ParameterError, match="substeps"):
        simulate(P, profile=PULSE, substeps=0)
