"""Feet on the ground, leg circuits and the robot load cases of the platform."""

import numpy as np
import pandas as pd
import pytest

from hydraulics.energy import energy_balance
from hydraulics.feet import FootParams, static_penetration
from hydraulics.model import ModelOptions, build_model
from hydraulics.params import HSDParams
from hydraulics.platform_sim import TippingError, leg_params, simulate_platform
from hydraulics.simulate import simulate
from loads import profiles
from loads.legloads import platform_loads
from loads.platform_case import robot_scenario_case
from machine.case import PlatformCase, generalized_force
from machine.platform import default_platform
from rbs_base.constants import GRAVITY
from rbs_base.errors import ParameterError
from rbs_hsd.cli import main
from robot.cases import ESTOP_LIMITS, ImpactParams, press_impact, tool_force_wrench
from robot.foundation import EnduranceLimits
from robot.model import load_robot

PF = default_platform()
Q0 = generalized_force(platform_loads(wrench=np.array([0, 0, 450 * GRAVITY, 0, 0, 0]),
                                      platform=PF))
T = np.arange(0, 1.2, 1e-3)
RAMP = np.clip((T - 0.1) / 0.3, 0, 1) - np.clip((T - 0.7) / 0.3, 0, 1)


def _case(extra):
    Q = np.tile(Q0, (T.size, 1)) + extra
    return PlatformCase(t=T, Q=Q, Q_static=Q0, Q_robot=Q - Q0)


@pytest.fixture(scope="module")
def robot():
    return load_robot("irb4600")


def test_static_penetration_inverts_the_contact_law():
    k, eps = 1e9, 1e-6
    for N in (1.0, 300.0, 1e4):
        d = static_penetration(N, stiffness=k, width=eps)
        h = d * d / (2 * eps) if d < eps else d - eps / 2
        assert k * h == pytest.approx(N, rel=1e-12)


def test_feet_at_rest_stay_at_rest_and_carry_leg_force_plus_foot_weight():
    feet = FootParams()
    run = simulate_platform(platform=PF, case=_case(0.0), feet=feet, u=5.0, t_end=0.2)
    assert np.abs(run.x[:, :6]).max() < 1e-12
    N0 = run.loads[0, 3:]
    np.testing.assert_allclose(N0, run.static.forces / np.cos(PF.inclination_array)
                               + feet.unsprung_mass * GRAVITY, rtol=1e-12)
    assert run.lift_offs == []


def test_a_load_that_unloads_one_leg_is_a_reported_lift_off_and_the_run_goes_on():
    x1, y1 = PF.leg_xy[0]
    # an upward pull above leg 1, ramped: it unloads leg 1 only (the split gives leg 1
    # 3/4 of it and its diagonal neighbours 1/4 each)
    run = simulate_platform(platform=PF, case=_case(np.outer(RAMP * 14e3, [1.0, y1, -x1])),
                            feet=FootParams(), u=5.0)
    legs = {lo["leg"] for lo in run.lift_offs}
    assert legs == {1}
    first = run.lift_offs[0]
    assert 0.3 < first["t_start_s"] < 0.45 and 0.65 < first["t_end_s"] < 0.8
    # off the ground the leg holds its hanging foot: a small tension, about the foot's weight
    assert -2 * FootParams().unsprung_mass * GRAVITY < first["min_leg_force_N"] < 0
    assert run.t[-1] == pytest.approx(T[-1])  # it landed and the run went on


def test_a_load_that_lifts_two_legs_is_the_tipping_error():
    with pytest.raises(TippingError, match=r"legs \[2, 4\] are off the ground together at t = "):
        simulate_platform(platform=PF, case=_case(np.outer(-RAMP * 4.5e4, [0, 1.0, 0])),
                          feet=FootParams(), u=5.0)


@pytest.mark.parametrize("pull, dt, tol", [
    (12e3, 2e-4, 1e-4),   # leg 1 nearly unloaded, no lift-off: measured 4e-6
    (14e3, 1e-4, 1e-3),   # lift-off and landing: measured 4.3e-4 (4.4e-5 at 50 us: the
                          # landing's contact impulse is what the samples resolve)
])
def test_energy_balance_with_contacts_closes(pull, dt, tol):
    x1, y1 = PF.leg_xy[0]
    run = simulate_platform(platform=PF, case=_case(np.outer(RAMP * pull, [1.0, y1, -x1])),
                            feet=FootParams(), u=5.0, dt=dt)
    outs = np.asarray(run.plant.outputs.map(run.t.size)(run.x.T, run.u.T, run.loads.T)).T
    eb = energy_balance(run.plant, t=run.t, x=run.x, outputs=outs, F_L=run.loads)
    assert eb["contact"] > 0 and eb["d_contact"] != 0
    assert eb["relative"] < tol


def test_rod_side_to_tank_balance_and_statics():
    p = HSDParams().replace(**{"accumulator.p0": 3.4e6})
    m = build_model(p, ModelOptions(rod_side="tank"))
    x0 = m.rest_state(W=7500.0, u=5.0)
    assert x0[m.index("pB")] == 0.0
    assert x0[m.index("pA")] == pytest.approx(7500.0 / p.A_A, rel=1e-12)
    assert m.invariant_names == ("side_A",)
    r = simulate(m, profile=profiles.pulse(amplitude=1000.0, start=0.05, duration=0.2,
                                           t_end=1.0), u=5.0, dt=2e-4)
    eb = energy_balance(m, t=r.t, x=r.x, outputs=r.outputs, F_L=r.F_L)
    assert eb["tank"] > 0 and eb["relative"] < 1e-3


def test_precharge_auto_is_a_fraction_of_each_legs_static_pA():
    W = np.array([9000.0, 8000.0, 7000.0, 6000.0])
    p = HSDParams()
    for rod, pB in (("locked", p.p_B0), ("tank", 0.0)):
        legs = leg_params(p, static_forces=W, rod_side=rod, precharge="auto")
        np.testing.assert_allclose([q.accumulator.p0 for q in legs],
                                   0.9 * (W + p.A_B * pB) / p.A_A, rtol=1e-12)
    with pytest.raises(ParameterError, match="must be <=|above|rating"):
        leg_params(p, static_forces=W, precharge=40e6)


def test_estop_reaches_the_estop_envelope_and_exceeds_the_endurance_one(robot):
    sc = robot_scenario_case("estop", robot=robot, platform=PF)
    use_e, use_d = sc.info["estop_utilisation"], sc.info["endurance_utilisation"]
    assert max(use_e.values()) == pytest.approx(1.0, abs=0.01)
    assert max(use_e.values()) <= 1.0
    assert max(use_d.values()) > 1.0
    assert ESTOP_LIMITS.force_xy > EnduranceLimits().force_xy
    assert 0 < sc.info["stop_time_s"] < 2.0


def test_estop_legs_brakes_until_the_legs_loads_reach_the_envelope(robot):
    """The hardest stop for the legs: the vertical force (dynamic part) and the tilting
    torque (whole wrench) of the base wrench, by hand from its samples, within ABB's
    e-stop envelope with the tilting torque at it; the yaw torque and the horizontal
    force beyond it, as the case says; a shorter stop than the envelope-bound e-stop."""
    from robot.foundation import at_rest
    from robot.wrench import base_wrench

    legs = robot_scenario_case("estop-legs", robot=robot, platform=PF)
    w = legs.wrench.wrench
    ws = base_wrench(robot, at_rest(legs.trajectory)).wrench
    fz = np.abs(w[:, 2] - ws[:, 2]).max()
    txy = np.hypot(w[:, 3], w[:, 4]).max()
    assert fz <= ESTOP_LIMITS.force_z and 0.99 * ESTOP_LIMITS.torque_xy <= txy <= ESTOP_LIMITS.torque_xy
    tz = np.abs(w[:, 5] - ws[:, 5]).max()
    beyond = legs.info["beyond_estop_envelope"]
    assert set(beyond) == {"force_xy", "torque_z"}
    assert beyond["torque_z"] == pytest.approx(tz / ESTOP_LIMITS.torque_z, rel=1e-9)
    full = robot_scenario_case("estop", robot=robot, platform=PF)
    assert legs.info["stop_time_s"] < 0.5 * full.info["stop_time_s"]


def test_impact_wrench_is_the_tool_force_transported_to_the_base(robot):
    """At a static pose RNEA with fext = the gravity wrench minus the tool force moved to
    the base origin (statics by hand)."""
    im = press_impact(robot, params=ImpactParams(force=300.0))
    k = int(np.argmax(im.tool_force[:, 2]))
    f = im.tool_force[k]
    assert f[2] == pytest.approx(300.0)
    from robot.kinematics import tool_positions
    from robot.payload import Payload, attach_payload

    held = attach_payload(robot, Payload.brick().with_mass(float(im.trajectory.payload_kg[0])))
    p = tool_positions(held, im.trajectory.q[k:k + 1])[0]
    rest = im.wrench[0]
    expected = rest - np.concatenate([f, np.cross(p, f)])
    np.testing.assert_allclose(im.wrench[k], expected, atol=1e-6)
    # and zero force gives the gravity wrench
    np.testing.assert_allclose(tool_force_wrench(held, im.trajectory.q[:1], np.zeros((1, 3)))[0],
                               rest, atol=1e-9)


@pytest.mark.parametrize("kw, msg", [
    (dict(force=-1.0), "impact force"), (dict(duration=float("nan")), "impact duration"),
    (dict(duration=0.0), "duration"), (dict(ramp=0.2, duration=0.2), "ramps")])
def test_bad_impact_settings(kw, msg):
    with pytest.raises(ParameterError, match=msg):
        ImpactParams(**kw)


@pytest.mark.parametrize("kw, msg", [(dict(stiffness=0.0), "stiffness"),
                                     (dict(unsprung_mass=-3.0), "unsprung mass")])
def test_bad_feet(kw, msg):
    with pytest.raises(ParameterError, match=msg):
        FootParams(**kw)


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("argv, msg", [
    (["--contact-stiffness", "0"], "--contact-stiffness"),
    (["--unsprung-mass", "-2"], "--unsprung-mass"),
    (["--precharge", "40e6"], "--precharge 40e6"),
    (["--precharge", "soon"], "--precharge 'soon'"),
    (["--impact-force", "-5"], "--impact-force"),
    (["--impact-duration", "nan"], "--impact-duration"),
])
def test_platform_cli_bad_feet_and_circuit_input(tmp_path, capsys, argv, msg):
    out = tmp_path / "P.csv"
    code, _, err = _run(capsys, "platform", "simulate", "--scenario", "impact", *argv, "-o", out)
    assert code == 2 and msg in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_platform_compare_cli(tmp_path, capsys):
    out = tmp_path / "C.csv"
    code, _so, se = _run(capsys, "platform", "compare", "--scenarios", "impact", "-o", out)
    assert code == 0, se
    df = pd.read_csv(out)
    assert list(df.columns) == ["scenario", "leg", "model", "peak_foot_N", "delta_p",
                                "peak_dy_m", "min_pB", "lift_off_s", "peak_tool_err_m",
                                "accumulator_margin_Pa"]
    assert len(df) == 8 and set(df["model"]) == {"coupled", "isolated"}
    assert df.loc[df.model == "isolated", "peak_tool_err_m"].isna().all()
    tool = df.loc[df.model == "coupled", "peak_tool_err_m"]
    assert tool.notna().all() and tool.nunique() == 1
    # the pressed brick unloads the platform: no leg's force rises much above its static
    assert (df["lift_off_s"] == 0).all()


def test_impact_flags_apply_to_the_impact_case_only(tmp_path, capsys):
    out = tmp_path / "P.csv"
    code, _, err = _run(capsys, "platform", "simulate", "--scenario", "cycle",
                        "--impact-force", "100", "-o", out)
    assert code == 2 and "--scenario impact only" in err and not out.exists()
    code, _, err = _run(capsys, "profile", "impact", "--impact-force", "-1", "-o", out)
    assert code == 2 and "--impact-force" in err and not out.exists()


def test_profile_estop_and_impact_write_leg_loads(tmp_path, capsys):
    for kind in ("estop", "impact"):
        out = tmp_path / f"{kind}.csv"
        code, _so, se = _run(capsys, "profile", kind, "-o", out)
        assert code == 0, se
        df = pd.read_csv(out)
        assert {"t", "W1", "F1", "leg1"} <= set(df.columns)
        assert (tmp_path / f"{kind}.trajectory.csv").exists()
    imp = pd.read_csv(tmp_path / "impact.csv")
    # the press lifts the robot's load off the platform by 300 N in total (vertical)
    total = (imp[[f"F{i}" for i in range(1, 5)]].sum(axis=1) * np.cos(PF.inclination_array[0]))
    assert total.min() == pytest.approx(-300.0, rel=1e-6)


def test_modes_of_the_soft_tank_circuit_name_only_body_modes():
    """Rod side to tank, precharge at 0.9 p_A: the leg is soft (heave near 0.9 Hz, by
    the quasi-static stiffness); pitch and roll are overdamped (zeta > 0.5), and the
    line modes near 285 Hz stay hydraulic, not named after a coordinate."""
    from hydraulics.platform import build_platform_plant, platform_modes, static_leg_forces
    from hydraulics.platform_sim import quasi_static_stiffness

    st = static_leg_forces(platform=PF, Q0=Q0)
    legs = leg_params(HSDParams(), static_forces=st.forces, rod_side="tank", precharge="auto")
    plant = build_platform_plant(platform=PF, params=legs,
                                 options=ModelOptions(rod_side="tank"))
    x0 = plant.rest_state(W=st.forces, u=5.0)
    modes = platform_modes(plant, x0, u=[5.0] * 4, Q0=Q0,
                           lever=(PF.transverse_spacing / 2, PF.longitudinal_spacing / 2))
    names = [m.name for m in modes]
    assert names[0] == "heave" and "roll" not in names and "pitch" not in names
    k = [quasi_static_stiffness(leg, pA=float(x0[sl][0]))
         for leg, sl in zip(plant.legs, plant.leg_slices, strict=True)]
    rayleigh = np.sqrt(np.sum(np.array(k) * np.cos(PF.inclination_array) ** 2) / PF.mass) / (2 * np.pi)
    assert modes[0].frequency_hz == pytest.approx(rayleigh, rel=0.1)
    assert all(m.frequency_hz > 200 for m in modes[1:])


def test_platform_simulate_without_placements_says_so(tmp_path, capsys):
    """The impact case places no brick: the summary line names that instead of a NaN."""
    out = tmp_path / "P.csv"
    code, so, se = _run(capsys, "platform", "simulate", "--scenario", "impact", "-o", out)
    assert code == 0, se
    assert "no placements in this case" in so and "nan" not in so.lower()
