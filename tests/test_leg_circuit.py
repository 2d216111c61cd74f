"""The leg's directional valve, check valve, end stops and supply, against hand calculations.

Every reference below is the documented law (docs/circuit.md) written again here, or a
balance (oil, force) solved with scipy: none is produced by the code under test.
"""

import json
import math

import numpy as np
import pytest
from scipy.optimize import fsolve
from test_parts import TwoMasses

from controllers.leg_move import move_leg
from hydraulics.circuit import land_gains
from hydraulics.model import ModelOptions
from hydraulics.params import HSDParams
from rbs_hsd.cli import main

P = HSDParams()
W = P.load.W
K_OIL = P.oil.K
A_A, A_B = P.A_A, P.A_B
DV, CV, SUP = P.directional, P.check, P.supply
K_V = 35.0 / 60000.0 / math.sqrt(0.5e6)       # one land: 35 L/min at 0.5 MPa
K_C = 60.0 / 60000.0 / math.sqrt(0.5e6)       # the open check valve
G_LEAK = 0.1 / 60000.0 / 10e6                 # 0.1 L/min at 10 MPa, laminar
DL = 2e4                                      # laminar band of the land law


def orifice(K, dp):
    return K * dp / (dp * dp + DL * DL) ** 0.25


def series(K1, K2):
    return K1 * K2 / math.sqrt(K1 * K1 + K2 * K2)


def relief(pS):
    d = pS - SUP.p_relief
    return SUP.q_pump / SUP.dp_override * 0.5 * (d + math.sqrt(d * d + 2e4**2))


def _steady(res, t0=-0.5):
    """Means of the table over the last 0.5 s."""
    tab = res.table
    return tab[tab["t"] >= tab["t"].iloc[-1] + t0].mean()


# -- the valve ----------------------------------------------------------------------

def test_land_flow_at_the_datasheet_point_and_its_linearisation():
    g = land_gains(P, u0=10.0, dp0=0.5e6)
    # 35 L/min at 0.5 MPa per land; the laminar joint takes (1 + (DL/dp)^2)^(-1/4)
    assert g.q0 == pytest.approx(35.0 / 60000.0 * (1 + (DL / 0.5e6) ** 2) ** -0.25, rel=1e-12)
    assert g.q0 == pytest.approx(35.0 / 60000.0, rel=5e-4)
    # at half opening and 5 MPa: K_q = K_v sqrt(dp)/u_max, K_c = K_v a / (2 sqrt(dp))
    g = land_gains(P, u0=5.0, dp0=5e6)
    assert g.q0 == pytest.approx(K_V * 0.5 * math.sqrt(5e6), rel=1e-4)
    assert g.K_q == pytest.approx(K_V * math.sqrt(5e6) / 10.0, rel=1e-4)
    assert g.K_c == pytest.approx(K_V * 0.5 / (2 * math.sqrt(5e6)), rel=1e-4)
    assert g.K_p == pytest.approx(2 * 5e6 / 5.0, rel=2e-4)      # 2 dp0 / u0, Pa/V


# -- steady motion --------------------------------------------------------------------

def test_extending_at_a_constant_command_by_hand():
    """0.5 V, B -> T centre: the land + check valve meter in, the relief valve passes the rest."""
    u = 0.5
    res = move_leg(options=ModelOptions(rod_side="tank"), command=u, start_stroke=0.2, t_end=3.0)
    K_eq = series(K_V * u / 10.0, K_C)

    def eqs(z):
        v, pA, pB, pS = z[0], z[1] * 1e6, z[2] * 1e6, z[3] * 1e6
        q_a = orifice(K_eq, pS - pA - CV.dp_crack)
        q_b = orifice(K_V, pB) + G_LEAK * pB - G_LEAK * (pS - pB)
        seal = P.actuator.C_int * (pA - pB)
        return [(math.exp(-pA / K_OIL) * (q_a - seal) - A_A * v) * 1e4,
                (math.exp(-pB / K_OIL) * (seal - q_b) + A_B * v) * 1e4,
                (A_A * pA - A_B * pB - P.actuator.b * v - W) / W,
                (SUP.q_pump - relief(pS) - q_a - G_LEAK * (pS - pB)) * 1e4]

    v, pA, pB, pS = fsolve(eqs, [0.1, 4.0, 0.02, 25.5], xtol=1e-13) * [1, 1e6, 1e6, 1e6]
    s = _steady(res)
    assert 0.05 < v < SUP.q_pump / A_A                   # metered, not pump-limited
    assert s["vs"] == pytest.approx(v, rel=1e-3)
    assert s["q_PA"] == pytest.approx(A_A * v * math.exp(pA / K_OIL), rel=1e-3)   # speed = q / A_A
    assert s["pA"] == pytest.approx(pA, rel=1e-3)
    assert s["pB"] == pytest.approx(pB, abs=2e3)
    assert s["pS"] == pytest.approx(pS, rel=1e-4)


def test_extending_with_the_pump_saturated_runs_at_pump_flow_over_A_A():
    res = move_leg(command=10.0, start_stroke=0.1, t_end=2.5)
    s = _steady(res)
    # relief shut, all the pump's flow less the P -> B leakage into A
    assert s["pS"] < SUP.p_relief - 0.5e6
    q_in = SUP.q_pump - G_LEAK * (s["pS"] - s["pB"])
    assert s["vs"] == pytest.approx(math.exp(-s["pA"] / K_OIL) * q_in / A_A, rel=2e-3)
    assert s["vs"] == pytest.approx(SUP.q_pump / A_A, rel=0.01)
    assert res.metrics["pump_saturated_s"] > 2.0


def test_retracting_pump_saturated_runs_at_pump_flow_over_the_rod_side_area():
    res = move_leg(command=-2.0, start_stroke=1.0, t_end=2.5)
    s = _steady(res)
    q_in = SUP.q_pump - G_LEAK * (s["pS"] - s["pB"])          # P -> B land and leak
    assert s["vs"] == pytest.approx(-(q_in + G_LEAK * (s["pS"] - s["pB"]) - G_LEAK * s["pB"])
                                    * math.exp(-s["pB"] / K_OIL) / A_B, rel=2e-3)
    assert -s["vs"] == pytest.approx(SUP.q_pump / A_B, rel=0.01)
    assert -s["vs"] > 1.4 * SUP.q_pump / A_A                  # the rod side, not the piston


def test_retracting_metered_by_hand():
    """-1 V, closed centre: P -> B meters in, A -> T (check opened by its pilot) meters out."""
    u = 1.0
    res = move_leg(command=-u, start_stroke=1.0, t_end=3.0)
    a = u / 10.0
    K_eq = series(K_V * a, K_C)

    def eqs(z):
        v, pA, pB, pS = z[0], z[1] * 1e6, z[2] * 1e6, z[3] * 1e6
        q_pb = orifice(K_V * a, pS - pB) + G_LEAK * (pS - pB) - G_LEAK * pB
        a_c = min(max((CV.pilot_ratio * pB - pA - CV.dp_crack) / CV.dp_open, 0.0), 1.0)
        q_at = orifice(series(K_V * a, K_C * a_c), pA) if a_c > 0 else 0.0
        seal = P.actuator.C_int * (pA - pB)
        return [(math.exp(-pA / K_OIL) * (q_at + seal) - A_A * v) * 1e4,
                (math.exp(-pB / K_OIL) * (q_pb + seal) - A_B * v) * 1e4,
                (A_A * pA - A_B * pB + P.actuator.b * v - W) / W,
                (SUP.q_pump - relief(pS) - orifice(K_V * a, pS - pB) - G_LEAK * (pS - pB)) * 1e4]

    v, pA, pB, pS = fsolve(eqs, [0.15, 15.0, 17.0, 25.3], xtol=1e-13) * [1, 1e6, 1e6, 1e6]
    assert K_eq > 0 and CV.pilot_ratio * pB - pA > CV.dp_crack + CV.dp_open   # check fully open
    s = _steady(res)
    assert -s["vs"] == pytest.approx(v, rel=1e-3)
    assert -s["q_BT"] == pytest.approx(A_B * v * math.exp(pB / K_OIL), rel=2e-3)
    assert s["pA"] == pytest.approx(pA, rel=1e-3)
    assert s["pB"] == pytest.approx(pB, rel=1e-3)
    assert s["pS"] == pytest.approx(pS, rel=1e-4)


# -- limits ---------------------------------------------------------------------------

def test_relief_caps_the_supply_and_the_stroke_end_stops_the_leg():
    res = move_leg(command=10.0, start_stroke=1.15, t_end=2.0)
    tab = res.table
    h = P.actuator.h
    cap = SUP.p_relief + SUP.dp_override                  # the whole pump flow over the relief
    assert tab["pS"].max() <= cap + 1e3
    end = _steady(res, t0=-0.3)
    assert end["pS"] == pytest.approx(cap - 2e4**2 / (4 * SUP.dp_override), abs=0.05e6)
    assert abs(end["vs"]) < 1e-6
    # on the stop: its force = the cylinder's net force, penetration = force / k_stop
    force = A_A * end["pA"] - A_B * end["pB"] - W
    assert force > 30e3
    assert end["ys"] - h == pytest.approx(force / P.actuator.k_stop + 0.5e-6, rel=0.02)


def test_retracted_stop_holds_the_leg():
    """Retracting onto stroke 0: A drains to the tank, B takes the supply pressure, and
    the stop carries W + A_B p_B - A_A p_A."""
    res = move_leg(command=-0.5, start_stroke=0.05, t_end=1.5)
    end = _steady(res, t0=-0.3)
    assert abs(end["vs"]) < 1e-6
    assert end["pA"] < 0.01e6 and end["pB"] > SUP.p_relief
    force = W + A_B * end["pB"] - A_A * end["pA"]
    assert -end["ys"] == pytest.approx(force / P.actuator.k_stop + 0.5e-6, rel=0.02)


@pytest.mark.parametrize("C_int", [1e-13, 0.0])
def test_locked_leg_drifts_by_the_seal_leakage_only(C_int):
    """Centred spool, rod side to tank: A holds behind the leak-free check valve; the seal
    leaks (p_A - p_B) C_int, so the leg sinks at exp(-p_A/K) C_int (p_A - p_B) / A_A."""
    p = P.replace(**{"actuator.C_int": C_int})
    res = move_leg(params=p, options=ModelOptions(rod_side="tank"), command=0.0,
                   start_stroke=0.6, t_end=2.0)
    s = _steady(res, t0=-1.0)
    drift = -math.exp(-s["pA"] / K_OIL) * C_int * (s["pA"] - s["pB"]) / A_A
    assert s["pA"] == pytest.approx(W / A_A, rel=1e-3)
    assert abs(res.table["q_PA"]).max() == 0.0            # the check valve is leak-free
    if C_int > 0:
        assert drift < -1e-4
        assert s["vs"] == pytest.approx(drift, rel=0.01)
    else:
        assert abs(res.table["vs"]).max() < 1e-9


def test_oil_is_conserved_with_the_supply_and_the_tank():
    """Oil in the chambers, the accumulator and the line changes by pump - relief - tank."""
    res = move_leg(target_stroke=0.4, start_stroke=0.1, t_end=4.0)
    plant = res.plant
    inv = np.asarray(plant.invariants.map(res.x.shape[0])(res.x.T), dtype=float).T.sum(axis=1)
    out = {n: res.outputs[:, i] for i, n in enumerate(plant.output_names)}
    net = SUP.q_pump - out["q_relief"] - out["q_T"]
    t = res.table["t"].to_numpy()
    moved = np.concatenate([[0.0], np.cumsum(0.5 * (net[1:] + net[:-1]) * np.diff(t))])
    throughput = np.abs(out["q_PA"]).sum() * 1e-3
    assert throughput > 5e-5
    assert np.abs((inv - inv[0]) - moved).max() < 1e-3 * throughput


def test_target_stroke_locks_within_tolerance_and_reports_the_damper_jump():
    res = move_leg(target_stroke=0.4, start_stroke=0.1, t_end=4.0)
    assert res.t_lock_s is not None and res.damper_open_s == pytest.approx(res.t_lock_s + 0.2)
    ys = res.table["ys"].to_numpy()
    k_open = int(round(res.damper_open_s / 1e-3))
    assert abs(ys[k_open] - 0.4) < 1e-3
    assert res.damper_jump_m == pytest.approx(ys[-1] - ys[k_open])
    # the accumulator kept the start's pressure while shut; opened, it meets the new p_A
    assert abs(res.damper_jump_m) > 1e-5


# -- the command line -----------------------------------------------------------------

def test_leg_move_cli_writes_the_columns(tmp_path, capsys):
    out = tmp_path / "R.csv"
    assert main(["leg", "move", "--command", "3", "--t-end", "0.5", "-o", str(out)]) == 0
    head = out.read_text().splitlines()[0]
    assert head == "t,ys,vs,pA,pB,pS,udir,q_PA,q_BT"
    side = json.loads((tmp_path / "R.csv.json").read_text())
    assert side["kind"] == "leg_move" and "supply" in side["parameters"]


@pytest.mark.parametrize("argv, needle", [
    (["--command", "10.5"], "--command"),
    (["--command", "1", "--pump-flow", "0"], "--pump-flow"),
    (["--command", "1", "--relief", "-2e6"], "--relief"),
    (["--command", "1", "--relief", "3e6"], "cannot hold the load"),
    (["--command", "1", "--load", "8e4"], "cannot hold the load"),
    (["--target-stroke", "1.3"], "--target-stroke"),
    (["--command", "1", "--start-stroke", "-0.1"], "--start-stroke"),
])
def test_leg_move_bad_input(tmp_path, capsys, argv, needle):
    out = tmp_path / "R.csv"
    assert main(["leg", "move", *argv, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_leg_move_bad_pump_flow_in_the_parameter_file(tmp_path, capsys):
    toml = tmp_path / "P.toml"
    toml.write_text("[supply]\nq_pump = -1.0\n")
    out = tmp_path / "R.csv"
    assert main(["leg", "move", "--command", "1", "--params", str(toml), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "supply.q_pump" in err and len(err.splitlines()) == 1
    assert not out.exists()


# -- two legs on one supply --------------------------------------------------------------
# (the two independent masses of tests/test_parts.py: the legs share nothing but the supply)

def test_two_legs_share_the_pump_by_their_loads():
    """Both legs at 2 V, 4 and 8 kN: the lighter leg takes more of the saturated pump's
    flow; the split solves sum of the land flows = pump flow at one supply pressure."""
    from hydraulics.circuit import SupplyNode
    from hydraulics.integrator import interval_function
    from hydraulics.leg import LegSubsystem
    from hydraulics.plant import assemble_plant

    loads = (4000.0, 8000.0)
    p = P.replace(**{"actuator.y_s": 0.3})
    opts = ModelOptions(rod_side="tank", directional=True)
    legs = [LegSubsystem(p, opts) for _ in loads]
    plant = assemble_plant(TwoMasses(*(w / 9.81 for w in loads)), legs, supply=SupplyNode(p))
    assert plant.input_names == ("leg1.u", "leg1.udir", "leg2.u", "leg2.udir", "unload")
    x = plant.rest_state(W=loads, u=0.0).tolist() + [SupplyNode(p).rest_pressure()]
    x = np.array(x)
    f = interval_function(plant, dt=1e-3, substeps=2, newton=3, full_newton=True)
    u = [0.0, 2.0, 0.0, 2.0, 0.0]
    for _ in range(1200):
        x, corr = f(x, u, loads, loads)
        assert float(corr) < 1e-3
    x = np.asarray(x).ravel()
    v = -x[[1, 3]]
    names = plant.state_names
    pA = x[[names.index("leg1.pA"), names.index("leg2.pA")]]
    pB = x[[names.index("leg1.pB"), names.index("leg2.pB")]]
    pS = x[-1]
    # by hand, at the simulated pressures: each leg's land + check flow and its speed
    K_eq = series(K_V * 0.2, K_C)
    q = [orifice(K_eq, pS - pA[i] - CV.dp_crack) for i in range(2)]
    for i in range(2):
        assert v[i] == pytest.approx(math.exp(-pA[i] / K_OIL) * q[i] / A_A, rel=2e-3)
        assert pA[i] == pytest.approx((loads[i] + A_B * pB[i] + P.actuator.b * v[i]) / A_A,
                                      rel=1e-3)
    # the pump's flow is shared: relief shut, both draws add up to it
    leak = sum(G_LEAK * (pS - b) for b in pB)
    assert relief(pS) < 1e-3 * SUP.q_pump
    assert q[0] + q[1] == pytest.approx(SUP.q_pump - leak, rel=2e-3)
    assert v[0] > 1.3 * v[1] > 0


def test_a_target_not_reached_is_said(tmp_path, capsys):
    """0.5 s is too short for 0.3 m: the run is written, its sidecar says target_reached
    false and stderr says how far short it stopped; a reached target says nothing."""
    out = tmp_path / "M.csv"
    assert main(["leg", "move", "--target-stroke", "0.3", "--t-end", "0.5", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    meta = json.loads(out.with_name(out.name + ".json").read_text())
    assert meta["metrics"]["target_reached"] is False and meta["t_lock_s"] is None
    short = 0.3 - meta["metrics"]["final_stroke_m"]
    assert "not reached" in err and f"{short:.4f} m short" in err
    assert len(err.strip().splitlines()) == 1
    assert main(["leg", "move", "--target-stroke", "0.05", "--t-end", "2", "-o", str(out)]) == 0
    assert "not reached" not in capsys.readouterr().err
    assert json.loads(out.with_name(out.name + ".json").read_text())["metrics"]["target_reached"]
