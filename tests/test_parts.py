"""Plants and controllers as parts: leg subsystem, mechanical loads, assembly, the driver.

References: the one-leg balance written out by hand (paper Eq. 47 with constant
volumes and the constant accumulator capacitance), statics (the leg force equals the
weight at rest), a plant of two independent masses on two legs equal to two one-leg
runs (coupled in the limit = uncoupled), the open-loop simulator for fixed commands,
and a feedback law written twice (CasADi and Python).
"""

from __future__ import annotations

from typing import ClassVar

import casadi as ca
import numpy as np
import pytest

from controllers.base import CasadiController, ControllerStep, PythonController
from controllers.fixed import FixedCommand, NoDamper
from controllers.loop import plant_for, run_closed_loop
from controllers.registry import controller_info, controller_names, make_controller, style_of
from hydraulics.leg import LegSubsystem
from hydraulics.mechanics import MovingMass
from hydraulics.model import ModelOptions, build_model, equilibrium
from hydraulics.params import HSDParams
from hydraulics.plant import assemble_plant
from hydraulics.simulate import simulate
from hydraulics.valve import ValveLaw
from loads import profiles
from rbs_base.constants import GRAVITY
from rbs_base.errors import ModelError, ParameterError

RNG = np.random.default_rng(7)


# -- the valve law: one implementation, two evaluations ----------------------------------

@pytest.mark.parametrize("law", ["orifice", "linear"])
def test_valve_law_numpy_equals_casadi(law):
    p = HSDParams()
    vl = ValveLaw(law=law, K=p.K_q * p.K_z, dp_n=p.valve.dp_n, dp_laminar=p.valve.dp_laminar)
    q = RNG.uniform(-1e-3, 1e-3, 200)
    u = np.concatenate([[0.0, 10.0], RNG.uniform(0, 10, 198)])
    dp = RNG.uniform(-3e6, 3e6, 200)
    qs, us, dps = ca.SX.sym("q"), ca.SX.sym("u"), ca.SX.sym("dp")
    f_dp = ca.Function("dp", [qs, us], [vl.dp(qs, us)])
    f_q = ca.Function("q", [dps, us], [vl.flow(dps, us)])
    f_u = ca.Function("u", [dps, qs], [vl.command_for(dps, qs)])
    for num, sym, a, b in ((vl.dp, f_dp, q, u), (vl.flow, f_q, dp, u), (vl.command_for, f_u, dp, q)):
        ref = np.array([float(sym(ai, bi)) for ai, bi in zip(a, b, strict=True)])
        got = num(a, b)
        assert isinstance(got, np.ndarray)
        np.testing.assert_allclose(got, ref, rtol=1e-13, atol=0)
    # the inverse inverts: the command that gives the drop dp at q, put back into dp(q, u)
    uu = vl.command_for(vl.dp(q, u), q)
    np.testing.assert_allclose(vl.dp(q, uu), vl.dp(q, u), rtol=1e-9)
    assert np.isinf(vl.command_for(0.0, 1e-4))


def test_semiactive_mapping_uses_the_model_valve_law():
    from lqg.semiactive import ClippedOptimal

    m = build_model()
    sa = ClippedOptimal.from_model(m, Tp=1e-3)
    q, u = RNG.uniform(-1e-3, 1e-3, 50), RNG.uniform(0, 10, 50)
    ref = np.array([float(m.valve_dp(qi, ui)) for qi, ui in zip(q, u, strict=True)])
    np.testing.assert_allclose(sa.dp_of(q, u), ref, rtol=1e-13)


# -- the leg, the mass, the assembled plant ----------------------------------------------

def test_one_leg_plant_equals_the_balance_written_by_hand():
    """Eq. 47 with constant volumes and the constant C_a, written out independently."""
    p = HSDParams()
    m = build_model(p, ModelOptions(volumes="constant", accumulator="constant", valve="linear"))
    K, A_A, A_B, b, mass = p.oil.K, p.A_A, p.A_B, p.actuator.b, p.load.m
    C_A, C_B = float(p.V_A(0.0)) / K, float(p.V_B(0.0)) / K
    for _ in range(5):
        y, v = RNG.uniform(-1e-3, 1e-3), RNG.uniform(-0.05, 0.05)
        pA, pB, pa = RNG.uniform(9e6, 12e6, 3)
        qc, u, F_L = RNG.uniform(-5e-4, 5e-4), RNG.uniform(0.5, 10), RNG.uniform(5e3, 1e4)
        R = 2.0 * np.sqrt(p.valve.dp_n) / (p.K_q * p.K_z * np.sqrt(u * u + 1e-6))
        ref = np.array([
            v,
            (F_L - b * v - A_A * pA + A_B * pB) / mass,
            (A_A * v - qc) / C_A,
            -A_B * v / C_B,
            (pA - pa - p.R_h * qc - R * qc) / p.L_h,
            qc / p.C_a,
        ])
        got = m.rhs([y, v, pA, pB, qc, pa], u, F_L)
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_leg_force_at_rest_carries_the_weight():
    p = HSDParams()
    leg = LegSubsystem(p, ModelOptions())
    W = 8123.0
    xl = leg.rest_state(W=W, u=3.0)
    eq = leg.equations(ca.SX(0.0), ca.SX(0.0), ca.DM(xl), 3.0)
    assert float(eq.force) == pytest.approx(W, rel=1e-12)
    assert float(ca.vertcat(*eq.force_terms)[0]) == 0.0  # no friction at rest
    m = build_model(p)
    x0 = m.rest_state(W=W, u=3.0)
    np.testing.assert_allclose(x0, equilibrium(m, W=W, u=3.0), rtol=1e-15)
    assert np.abs(m.rhs(x0, 3.0, W) / m.state_scale).max() < 1e-9


def test_plant_names_units_and_parts():
    m = build_model(HSDParams(), ModelOptions(valve_lag=True))
    assert m.state_names == ("y", "v", "pA", "pB", "qc", "pa", "u_eff")
    assert m.input_names == ("u",) and m.load_names == ("F_L",)
    assert m.pressure_index == (2, 3)
    assert m.state_units["pA"] == "Pa gauge" and m.output_units["P_valve"] == "W"
    assert m.invariant_names == ("side_A", "side_B")
    assert m.power_names == ("input", "valve", "tube", "viscous")
    assert isinstance(m.load, MovingMass) and m.leg.has_lag
    with pytest.raises(ModelError, match="no state 'z'"):
        m.index("z")
    with pytest.raises(ParameterError, match="moving mass"):
        MovingMass(m=0.0)
    with pytest.raises(ParameterError, match="LegSubsystem"):
        assemble_plant(MovingMass(m=1.0), [])


def test_power_terms_by_hand():
    p = HSDParams()
    m = build_model(p)
    x = np.array([1e-4, 0.02, 10.5e6, 9.4e6, 2e-4, 10.4e6])
    P = np.asarray(m.power(x, 4.0, 7600.0)).ravel()
    dp_v = float(m.valve_dp(x[4], 4.0))
    np.testing.assert_allclose(P, [7600.0 * 0.02, dp_v * 2e-4, p.R_h * 4e-8,
                                   p.actuator.b * 4e-4], rtol=1e-13)


class TwoMasses:
    """Test load: two independent masses, each on its own leg (no coupling)."""

    state_names = ("y1", "v1", "y2", "v2")
    load_names = ("F1", "F2")

    def __init__(self, m1, m2):
        self.m = (m1, m2)
        self.state_scale = np.array([1e-3, 1e-2, 1e-3, 1e-2])

    def leg_kinematics(self, x):
        return [(x[0], x[1]), (x[2], x[3])]

    def dynamics(self, x, leg_forces, F):
        out = []
        for i in range(2):
            acc = F[i]
            for term in leg_forces[i]:
                acc = acc - term
            out += [x[2 * i + 1], acc / self.m[i]]
        return ca.vertcat(*out)

    def input_power(self, x, F):
        return F[0] * x[1] + F[1] * x[3]

    def kinetic_energy(self, x):
        return 0.5 * self.m[0] * x[:, 1] ** 2 + 0.5 * self.m[1] * x[:, 3] ** 2

    def rest_state(self):
        return [0.0] * 4


def test_two_uncoupled_legs_equal_two_one_leg_runs():
    """Coupled in the limit (no coupling) = uncoupled: nu = nF = 2 through the integrator."""
    p1 = HSDParams().for_leg(7000.0)
    p2 = HSDParams().for_leg(9000.0).replace(**{"accumulator.V0": 1.5e-4})
    o = ModelOptions()
    load = TwoMasses(p1.load.m, p2.load.m)
    plant = assemble_plant(load, [LegSubsystem(p1, o), LegSubsystem(p2, o)])
    assert plant.input_names == ("leg1.u", "leg2.u") and plant.nF == 2
    assert plant.pressure_index == (4, 5, 8, 9)
    assert plant.chamber_names[2] == "leg 2 A (piston side)"
    pr1 = profiles.pulse(amplitude=800.0, W=7000.0, t_end=1.0)
    pr2 = profiles.pulse(amplitude=-600.0, start=0.3, W=9000.0, t_end=1.0)
    r1 = simulate(build_model(p1, o), profile=pr1, u=2.0)
    r2 = simulate(build_model(p2, o), profile=pr2, u=6.0)
    from hydraulics.horizon import call
    from hydraulics.integrator import interval_function

    step = interval_function(plant, dt=1e-3, substeps=2, newton=2)
    x = plant.rest_state(W=[7000.0, 9000.0], u=[2.0, 6.0])
    np.testing.assert_array_equal(x[4:], np.concatenate([r1.x[0, 2:], r2.x[0, 2:]]))
    X = [x]
    u = np.array([2.0, 6.0])
    xn, corr = np.empty(plant.nx), np.empty(1)
    for k in range(r1.t.size - 1):
        F0 = np.array([r1.F_L[k], r2.F_L[k]])
        F1 = np.array([r1.F_L[k + 1], r2.F_L[k + 1]])
        call(step, [X[-1], u, F0, F1], [xn, corr])
        X.append(xn.copy())
    X = np.array(X)
    both = np.column_stack([X[:, [0, 1]], X[:, 4:8]])
    scale = np.abs(r1.x).max(axis=0)
    np.testing.assert_allclose(both / scale, r1.x / scale, rtol=0, atol=1e-12)
    np.testing.assert_allclose(X[:, [2, 3, 8, 9, 10, 11]] / np.abs(r2.x).max(axis=0),
                               r2.x / np.abs(r2.x).max(axis=0), rtol=0, atol=1e-12)
    from hydraulics.energy import energy_balance, invariants

    c = invariants(plant, X)
    assert set(c) == {"leg1.side_A", "leg1.side_B", "leg2.side_A", "leg2.side_B"}
    for v in c.values():
        assert np.ptp(v) / abs(v[0]) < 1e-9
    # energy in = stored + dissipated on the two-leg plant, and its parts are the sums of
    # the two one-leg balances
    F2 = np.column_stack([r1.F_L, r2.F_L])
    outs = np.asarray(plant.outputs.map(X.shape[0])(X.T, np.tile(u[:, None], X.shape[0]),
                                                   F2.T)).T
    both_bal = energy_balance(plant, t=r1.t, x=X, outputs=outs, F_L=F2)
    b1 = energy_balance(build_model(p1, o), t=r1.t, x=r1.x, outputs=r1.outputs, F_L=r1.F_L)
    b2 = energy_balance(build_model(p2, o), t=r2.t, x=r2.x, outputs=r2.outputs, F_L=r2.F_L)
    assert both_bal["relative"] < 1e-3
    for k in ("work", "d_kinetic", "d_oil", "d_gas", "valve", "tube", "viscous"):
        assert both_bal[k] == pytest.approx(b1[k] + b2[k], rel=1e-8, abs=1e-12)
    assert both_bal["valve"] > 0.05  # the dampers did dissipate (not a rest)


def test_for_leg_owns_load_and_mass():
    p = HSDParams().for_leg(8000.0)
    assert p.load.W == 8000.0 and p.load.m == pytest.approx(8000.0 / GRAVITY, rel=1e-15)
    for bad in (0.0, -5.0, float("nan")):
        with pytest.raises(ParameterError, match="static leg load"):
            HSDParams().for_leg(bad)


def test_metrics_peak_and_rms_deflection_by_hand():
    r = simulate(build_model(), profile=profiles.pulse(t_end=1.0), u=3.0)
    dy = r.state("y") - r.state("y")[0]
    assert r.metrics.peak_dy_m == pytest.approx(np.abs(dy).max(), rel=1e-15)
    assert r.metrics.rms_y == pytest.approx(np.sqrt(np.mean(dy**2)), rel=1e-12)
    assert r.metrics.peak_dy_m > 1e-4


# -- the closed-loop driver -----------------------------------------------------------------

@pytest.mark.parametrize("ctrl", [FixedCommand(2.5), NoDamper()], ids=["passive", "none"])
def test_fixed_controllers_in_the_driver_equal_the_open_loop(ctrl):
    prof = profiles.pulse(amplitude=1500.0, t_end=1.0)
    plant = plant_for(ctrl)
    run = run_closed_loop(ctrl, plant=plant, profile=prof, substeps=2, newton=2, u0=ctrl.u)
    ref = simulate(plant, profile=prof, u=ctrl.u)
    np.testing.assert_allclose(run.sim.x / ref.x.std(axis=0).clip(1e-30),
                               ref.x / ref.x.std(axis=0).clip(1e-30), rtol=0, atol=1e-9)
    assert run.sim.metrics.delta_p == pytest.approx(ref.metrics.delta_p, rel=1e-9)
    assert run.settings["path"] == "casadi"


class _PGain:
    """A proportional valve law on the measured pressure, u = clip(u0 + k (pA - p0))."""

    Tp = 1e-3
    measurements = ("pA",)
    preview = 2
    plant_options: ClassVar[dict] = {"valve_lag": True}

    def noise(self, n, seed):
        return np.random.default_rng(seed).standard_normal((n, 1)) * 2e4


class PGainPython(_PGain, PythonController):
    name = "pgain_py"

    def __init__(self, p0):
        self.p0 = p0
        self.windows = []

    def reset(self, plant, x0):
        self.windows = []

    def step(self, k, t, y_m, preview):
        self.windows.append(preview.copy())
        return float(np.clip(3.0 + 4e-6 * (y_m[0] - self.p0), 0.0, 10.0))


class PGainCasadi(_PGain, CasadiController):
    name = "pgain_ca"

    def __init__(self, p0):
        self.p0 = p0

    def casadi_step(self, plant, x0):
        y, n, z, pv, P = (ca.SX.sym(s, k) for s, k in
                          (("y", 1), ("n", 1), ("z", 1), ("pv", 2), ("P", 1)))
        u = ca.fmin(ca.fmax(3.0 + 4e-6 * (y + n - P), 0.0), 10.0)
        f = ca.Function("pgain", [y, n, z, pv, P], [u, z, ca.vertcat(u, pv[0])])
        return ControllerStep(function=f, parameters=np.array([self.p0]), z0=np.zeros(1),
                              log_names=("u_cmd", "pv0"), log_units={"u_cmd": "V"})


def test_python_and_casadi_paths_run_the_same_feedback_law():
    prof = profiles.pulse(amplitude=2000.0, t_end=0.8)
    p0 = float(equilibrium(build_model(), W=prof.W)[2])
    py, cs = PGainPython(p0), PGainCasadi(p0)
    plant = plant_for(py)
    a = run_closed_loop(py, plant=plant, profile=prof, seed=3, u0=3.0)
    b = run_closed_loop(cs, plant=plant, profile=prof, seed=3, u0=3.0)
    assert a.settings["path"] == "python" and b.settings["path"] == "casadi"
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.sim.x / plant.state_scale, b.sim.x / plant.state_scale,
                               rtol=0, atol=1e-8)
    np.testing.assert_array_equal(b.log["u_cmd"], b.u[:, 0])
    assert a.step_time_s.shape == (a.sim.t.size,)
    # the valve moved (the law is not a fixed command in disguise)
    assert np.ptp(a.u) > 0.5
    # the preview: the planned load at the next two samples
    t = a.sim.t
    FL = np.interp(t, prof.t, prof.F_L)
    k = 150
    np.testing.assert_allclose(py.windows[k][:, 0], FL[k + 1:k + 3])
    np.testing.assert_allclose(py.windows[-1][:, 0], [FL[-1], FL[-1]])  # held at the end
    np.testing.assert_allclose(b.log["pv0"][:-1], FL[1:])


def test_driver_refuses_bad_input():
    prof = profiles.pulse(t_end=0.5)
    plant = build_model()
    with pytest.raises(ParameterError, match="seed"):
        run_closed_loop(FixedCommand(1.0), plant=plant, profile=prof, seed=1.5)
    with pytest.raises(ParameterError, match="CasadiController or PythonController"):
        run_closed_loop(object(), plant=plant, profile=prof)
    with pytest.raises(ParameterError, match="x0 must have"):
        run_closed_loop(FixedCommand(1.0), plant=plant, profile=prof, x0=[0.0])
    with pytest.raises(ParameterError, match="finite"):
        FixedCommand(float("nan"))


def test_lqg_is_a_driver_controller():
    from controllers.lqg_loop import LQGController, plant_model, simulate_lqg
    from lqg.design import design_lqg

    d = design_lqg(HSDParams(), u0=2.0)
    prof = profiles.pulse(t_end=0.5)
    ctrl = LQGController(d)
    run = run_closed_loop(ctrl, plant=plant_model(d), profile=prof, seed=0, u0=2.0)
    lq = simulate_lqg(d, profile=prof, seed=0)
    np.testing.assert_array_equal(run.sim.x, lq.sim.x)
    np.testing.assert_array_equal(run.log["u"], lq.u)


# -- the registry ------------------------------------------------------------------------

def test_registry():
    assert controller_names()[:3] == ("none", "passive", "lqg")
    assert controller_info("passive").fixed and not controller_info("lqg").fixed
    with pytest.raises(ParameterError, match="unknown controller 'pid'.*none, passive, lqg"):
        controller_info("pid")
    assert isinstance(make_controller("passive", u=2.0), FixedCommand)
    assert isinstance(make_controller("none"), NoDamper)
    assert style_of("lqg")[0] == "LQG" and style_of("mystery", 1)[0] == "mystery"
    prof = profiles.pulse(t_end=0.5)
    a = controller_info("passive").run(HSDParams(), prof, u=4.0)
    b = simulate(HSDParams(), profile=prof, u=4.0)
    np.testing.assert_array_equal(a.x, b.x)


def test_interval_functions_of_large_plants_are_kept_on_disk(tmp_path, monkeypatch):
    """Stored and loaded again, an interval function gives the built one's numbers, and a
    change of the plant's equations is a different file."""
    import hydraulics.integrator as integ

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(integ, "STORE_MIN_STATES", 1)
    m = build_model(HSDParams().replace(**{"load.m": 612.0}))
    m.cache.clear()                      # built here, not found in this process's memory
    f = integ.interval_function(m, dt=1e-3, substeps=2, newton=2)
    files = list(tmp_path.rglob("interval_*.casadi"))
    assert len(files) == 1
    m.cache.clear()
    g = integ.interval_function(m, dt=1e-3, substeps=2, newton=2)
    assert g is not f
    x0 = m.rest_state(W=7500.0, u=5.0)
    np.testing.assert_array_equal(np.asarray(f(x0, 5.0, 8500.0, 8500.0)[0]),
                                  np.asarray(g(x0, 5.0, 8500.0, 8500.0)[0]))
    other = build_model(HSDParams().replace(**{"load.m": 613.0}))
    other.cache.clear()
    integ.interval_function(other, dt=1e-3, substeps=2, newton=2)
    assert len(list(tmp_path.rglob("interval_*.casadi"))) == 2
