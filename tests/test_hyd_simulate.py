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
from rbs_base.errors import LimitError, ParameterError, SolverError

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


@pytest.mark.parametrize("opts", [LINEAR, ModelOptions(volumes="constant", accumulator="constant"),
                                  ModelOptions(), ModelOptions(valve="linear")])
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


# ---- integrator implementation details (LU solve, pieces, stage-value minima) -------

@pytest.mark.parametrize("opts", [ModelOptions(), ModelOptions(damper="none"),
                                  ModelOptions(valve_lag=True), LINEAR])
def test_lu_and_dense_inverse_newton_solves_agree(opts):
    from hydraulics.integrator import interval_function

    m = build_model(P, opts)
    lu = interval_function(m, dt=1e-3, substeps=2, newton=2)
    inv = interval_function(m, dt=1e-3, substeps=2, newton=2, linsolve="inv")
    x = equilibrium(m, u=2.0) + np.r_[2e-5, 3e-3, 5e4, -4e4, 2e-5, 1e4, 0.5][: m.nx]
    for u in (0.0, 1.0, 5.0, 10.0):
        a, b = (np.asarray(f(x, u, 8000.0, 9000.0)[0]).ravel() for f in (lu, inv))
        # same iteration, different rounding: far below the Newton tolerance (1e-3 scaled);
        # at u = 0 the leakage makes the iteration matrix ill-conditioned (~1e5)
        assert np.all(np.abs(a - b) <= 1e-12 * np.abs(b) + 1e-9 * m.state_scale)


def test_tracked_interval_is_the_same_step_and_bounds_the_pressures():
    from hydraulics.integrator import interval_function

    m = build_model(P)
    plain = interval_function(m, dt=1e-3)
    tracked = interval_function(m, dt=1e-3, track_min=True)
    x = equilibrium(m) + np.r_[0, 0.02, 0, 0, 0, 0]  # piston moving in: pB falls
    x1, c1 = (np.asarray(v).ravel() for v in plain(x, 5.0, 7500.0, 7500.0))
    x2, c2, pmin = (np.asarray(v).ravel() for v in tracked(x, 5.0, 7500.0, 7500.0))
    np.testing.assert_array_equal(x1, x2)
    np.testing.assert_array_equal(c1, c2)
    assert pmin[0] <= min(x[2], x1[2]) and pmin[1] <= min(x[3], x1[3])
    assert pmin[1] < x[3]


@pytest.mark.parametrize("opts", [ModelOptions(), ModelOptions(valve_lag=True)])
def test_interval_with_its_length_as_input_is_the_fixed_length_function(opts):
    from hydraulics.integrator import interval_function

    m = build_model(P, opts)
    anyl = interval_function(m, dt=None, substeps=2, newton=3, track_min=True)
    assert anyl.name_in() == ["x0", "u", "F0", "F1", "dt"]
    x = equilibrium(m, u=2.0) + np.r_[2e-5, 3e-3, 5e4, -4e4, 2e-5, 1e4, 0.5][: m.nx]
    for dt in (1e-3, 2.5e-4, 1e-3 / 64):
        fixed = interval_function(m, dt=dt, substeps=2, newton=3, track_min=True)
        for u in (0.5, 5.0):
            a = [np.asarray(v) for v in fixed(x, u, 8000.0, 9000.0)]
            b = [np.asarray(v) for v in anyl(x, u, 8000.0, 9000.0, dt)]
            for va, vb in zip(a, b, strict=True):
                np.testing.assert_allclose(va, vb, rtol=1e-15, atol=0.0)  # to rounding


@pytest.mark.parametrize("compile, n", [(False, 4800), (True, 50_000)])
def test_rescue_levels_with_a_shared_step_give_the_same_run(compile, n):
    # integrate's refined grids run one interval function with its length as an input:
    # the same states as the function of that fixed length to rounding (CasADi folds
    # some operations on a constant step that it keeps on a symbolic one; measured: two
    # of the 4800 steps differ, in the last bit, 3.4e-16 relative, in the VM and compiled)
    from hydraulics.simulate import _sdirk_run

    m = build_model(P)
    prof = profiles.pulse(amplitude=4000.0, start=0.05, duration=0.1, t_end=3.2)
    # the 16-fold level, where this run converges; compiled, 50 000 intervals: a rescue
    # level that long compiles its whole piece of 1024 intervals (4800: the fixed step's
    # run does, from 4096)
    t = np.arange(n + 1) * (1e-3 / 16)
    F = prof.W + np.interp(t, prof.t, prof.F)
    x0 = equilibrium(m, u=0.1)
    u = np.full(t.size, 0.1)
    runs = [_sdirk_run(m, t, x0, u, F, substeps=2, newton=4, compile=compile,
                       shared_step=shared) for shared in (False, True)]
    for a, b in ((runs[0][0], runs[1][0]), (runs[0][3], runs[1][3])):
        np.testing.assert_allclose(a, b, rtol=1e-15, atol=0.0)


def test_horizon_pieces_cover_the_run_exactly():
    from hydraulics.horizon import CHUNK as _CHUNK
    from hydraulics.horizon import pieces as _pieces

    for n in (1, 2, 1023, 1024, 1025, 3 * 1024 + 77):
        pcs = _pieces(n)
        assert sum(pcs) == n and all(p_ & (p_ - 1) == 0 and p_ <= _CHUNK for p_ in pcs)


def test_long_run_across_pieces_equals_plain_stepping():
    from hydraulics.integrator import interval_function

    m = build_model(P)
    prof = profiles.pulse(amplitude=1500.0, start=1.0, duration=0.05, t_end=1.1)  # 1100 steps
    r = simulate(m, profile=prof, u=4.0)
    f = interval_function(m, dt=1e-3, newton=2)  # CasADi VM, untracked: another path
    x = r.x[0].copy()
    for k in range(r.t.size - 1):
        x = np.asarray(f(x, 4.0, r.F_L[k], r.F_L[k + 1])[0]).ravel()
    np.testing.assert_allclose(r.x[-1], x, rtol=1e-10, atol=1e-10 * m.state_scale.max())


def test_cavitation_between_output_samples_is_caught():
    from hydraulics.simulate import CavitationError

    # 10 ms output samples of the undamped ringing (period 58 ms): the rod-side pressure
    # dips below the vapour pressure between samples while every sample stays above it
    opts = ModelOptions(damper="none")
    prof = profiles.step(amplitude=18300.0, start=0.02, t_end=0.2)
    ref = simulate(P, profile=prof, dt=0.01, options=opts, method="radau")
    assert (ref.state("pB") + P.oil.p_atm > P.oil.p_vapour_abs).all()
    with pytest.raises(CavitationError, match=r"chamber B \(rod side\) at t = 0\.04\.\.0\.05 s"):
        simulate(P, profile=prof, dt=0.01, options=opts)
    assert issubclass(CavitationError, SolverError)


def test_failed_fallback_names_every_attempt():
    # 8 kN at 0.1 V on a 10 ms output grid with one substep: every rescue level fails
    prof = profiles.pulse(amplitude=8000.0, start=0.1, duration=0.2, t_end=0.4)
    with pytest.raises(SolverError, match=r"reached t = 0\.3\d* s .* 64 substeps per output "
                                          r"interval .* 3 Newton.*earlier attempts: .*1 substeps"
                                          r".*; .*4 substeps per output interval.*; .*16 "
                                          r"substeps per output interval"):
        simulate(P, profile=prof, u=0.1, newton=1, substeps=1, dt=0.01)


@pytest.mark.parametrize("F, u", [(4000.0, 0.1), (8000.0, 0.03), (8000.0, 0.2)])
def test_nearly_closed_orifice_under_large_shock_is_rescued(F, u):
    # these failed with the single 4x fallback; the 16x level integrates them, and the
    # rescued run agrees with a run at 64 substeps (reference accuracy)
    prof = profiles.pulse(amplitude=F, start=0.05, duration=0.2, t_end=0.4)
    r = simulate(P, profile=prof, u=u)
    assert r.solver["fallback_used"]
    # (CasADi VM: compiling a 64-substep interval function would take far longer)
    ref = simulate(P, profile=prof, u=u, substeps=64, newton=4, fallback=False, compile=False)
    assert np.abs(r.state("pA") - ref.state("pA")).max() < 1e-3 * np.ptp(ref.state("pA"))


def test_simulate_radau_method_runs_and_agrees():
    # method="radau" used to pass "RADAU" to solve_ivp (a ValueError): fixed
    m = build_model(P, LINEAR)
    a = simulate(m, profile=PULSE, u=5.0, method="radau")
    b = simulate(m, profile=PULSE, u=5.0)
    assert a.solver["method"] == "solve_ivp Radau"
    assert np.abs(a.state("pA") - b.state("pA")).max() < 2e-3 * np.ptp(a.state("pA"))


def test_solver_reports_internal_minima():
    r = simulate(P, profile=PULSE, u=5.0)
    assert r.solver["min_pB_internal"] <= r.metrics.min_pB
    assert r.solver["min_pA_internal"] <= r.metrics.min_pA
