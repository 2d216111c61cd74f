"""Lifting and leveling the machine: statics by hand, the pump-limited lift, the CLI."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from hydraulics.ground import TrackParams
from hydraulics.leveling_plant import Ground, build_leveling_plant, ground_loads, rest_state
from hydraulics.params import HSDParams
from loads.platform_case import robot_scenario_case
from machine.platform import default_platform
from rbs_hsd.cli import main
from robot.model import load_robot

P = HSDParams()
#: One worker runs the leveling and the demo (whose first stage levels the machine): they
#: share the leveling plant's interval function, built once per process (~11 s).
pytestmark = pytest.mark.xdist_group("leveling")
ALPHA = math.radians(10.0)                     # the platform file's leg inclination
LEGS_XY = np.array([[1.4, 1.1], [1.4, -1.1], [-1.4, 1.1], [-1.4, -1.1]])
M_FOOT, G = 30.0, 9.81


def test_machine_on_its_tracks_carries_its_weight():
    """At rest on the tracks with the feet hanging: the eight track points carry the body's
    weight and each hanging foot's axial share, m_f g cos^2(alpha); the moments balance."""
    pf = default_platform()
    plant = build_leveling_plant(platform=pf)
    Q0 = np.array([-35000.0, -800.0, 3500.0])
    ground = Ground(roll=math.radians(2.0), pitch=math.radians(1.0))
    F = ground_loads(plant, platform=pf, ground=ground, Q0=Q0)
    x = rest_state(plant, loads=F)
    tr = TrackParams()
    pts = tr.points
    d = ((ground.roll - x[1]) * pts[:, 1] - (ground.pitch - x[2]) * pts[:, 0] + tr.bottom - x[0])
    assert (d > tr.width).all()                          # every point in contact
    N = tr.stiffness * (d - tr.width / 2)
    hang = M_FOOT * G * math.cos(ALPHA) ** 2
    assert N.sum() == pytest.approx(-Q0[0] + 4 * hang, rel=1e-9)
    assert (N * pts[:, 1]).sum() == pytest.approx(-Q0[1], abs=1e-6 * 35000)
    assert -(N * pts[:, 0]).sum() == pytest.approx(-Q0[2], abs=1e-6 * 35000)
    # on the slope, tilted further by the moments on the track springs:
    # roll = roll_g + Q_roll / (k sum y^2), pitch = pitch_g + Q_pitch / (k sum x^2)
    k = tr.stiffness
    assert x[1] == pytest.approx(ground.roll + Q0[1] / (k * (pts[:, 1] ** 2).sum()), abs=1e-9)
    assert x[2] == pytest.approx(ground.pitch + Q0[2] / (k * (pts[:, 0] ** 2).sum()), abs=1e-9)


@pytest.fixture(scope="module")
def leveled(tmp_path_factory):
    out = tmp_path_factory.mktemp("level") / "L.csv"
    assert main(["level", "-o", str(out)]) == 0
    side = json.loads(out.with_name("L.csv.json").read_text())
    return pd.read_csv(out), side, out


def test_level_ground_ends_level_and_untwisted(leveled):
    table, side, _ = leveled
    assert side["final_tilt_arcmin"] <= 0.3              # the inclinometer's resolution
    assert abs(side["twist_N"]) <= 0.01 * side["weight_N"]
    assert side["final_height_m"] == pytest.approx(side["target_height_m"], abs=5e-3)
    assert side["leveling_time_s"] < 30.0
    assert side["min_foot_force_N"] > 0.1 * side["weight_N"] / 4
    phases = table["phase"].to_numpy()
    order = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert order == ["feet_down", "lift", "level", "equalise", "locked"]


@pytest.fixture(scope="module")
def leveled_one_way(tmp_path_factory):
    """The leveling with the robot's fixed-base reaction alone: its lock settles closer to
    rest (the two-way body, 450 kg heavier, still accelerates at 1.7e-3 m/s^2 there, so
    its leg forces differ from the weight by that inertia, 1.9e-4 of it)."""
    out = tmp_path_factory.mktemp("level1") / "L.csv"
    assert main(["level", "--coupling", "one-way", "-o", str(out)]) == 0
    side = json.loads(out.with_name("L.csv.json").read_text())
    return pd.read_csv(out), side, out


def test_three_rigid_body_equations_hold_at_the_locked_states(leveled_one_way):
    """sum cos(a) F_i = weight; sum cos(a) F_i y_i = -Q_roll; sum cos(a) F_i x_i = Q_pitch,
    the axial leg forces (the feet carry the rest), at the verified lock and at the end."""
    table, side, _ = leveled_one_way
    assert side["coupling"] == "one-way"
    Q = np.array(side["Q_static"])
    k_ver = int(np.argmin(np.abs(table["t"] - side["t_verified_s"])))
    for k in (k_ver, len(table) - 1):
        F = np.array([table[f"foot{i}"].iloc[k] for i in range(1, 5)])
        v = math.cos(ALPHA) * F
        assert table["track"].iloc[k] == 0.0
        assert v.sum() == pytest.approx(-Q[0], rel=1e-4)
        assert (v * LEGS_XY[:, 1]).sum() == pytest.approx(-Q[1], abs=1e-4 * -Q[0])
        assert (v * LEGS_XY[:, 0]).sum() == pytest.approx(Q[2], abs=1e-4 * -Q[0])


def test_feet_come_down_at_the_pump_flow_over_four_pistons(leveled):
    """Four legs extending freely at 3 V share the saturated pump: each at q_pump / (4 A_A)."""
    table, _, _ = leveled
    w = table[(table["t"] >= 1.0) & (table["t"] <= 2.0)]
    assert (w["phase"] == "feet_down").all()
    speeds = [np.polyfit(w["t"], w[f"ys{i}"], 1)[0] for i in range(1, 5)]
    hand = P.supply.q_pump / (4 * P.A_A)
    for v in speeds:
        assert v == pytest.approx(hand, rel=2e-3)


def test_leveling_file_columns_and_plot(leveled, capsys):
    table, side, out = leveled
    assert list(table.columns) == [
        "t", "height", "roll", "pitch", "ys1", "ys2", "ys3", "ys4", "pA1", "pA2", "pA3",
        "pA4", "pB1", "pB2", "pB3", "pB4", "foot1", "foot2", "foot3", "foot4", "track",
        "udir1", "udir2", "udir3", "udir4", "phase"]
    for key in ("leveling_time_s", "final_tilt_arcmin", "final_height_m", "final_leg_forces_N",
                "twist_N", "min_foot_force_N", "max_tilt_deg", "relevel_events", "parameters"):
        assert key in side
    png = out.with_suffix(".png")
    assert main(["plot", str(out), "-o", str(png)]) == 0
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("argv, needle", [
    (["--ground", "0", "0", "0", "-1.5"], "--ground"),
    (["--ground", "0", "0", "0", "0.9"], "--ground"),
    (["--height", "2.0"], "--height"),
    (["--tol-arcmin", "0.1"], "below the inclinometer's resolution"),
    (["--tol-arcmin", "nan"], "must be a finite number"),
    (["--tol-arcmin", "1e6"], "above 60 arcmin"),
    (["--track-slope", "12", "0"], "--track-slope"),
])
def test_level_bad_input(tmp_path, capsys, argv, needle):
    out = tmp_path / "L.csv"
    assert main(["level", *argv, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_the_tolerance_at_the_inclinometers_resolution_is_accepted():
    """0.3 arcmin times ARCMIN falls a rounding below the resolution: still accepted."""
    from controllers.leveling import Inclinometer, LevelingSettings, check_leveling

    pf = default_platform()
    check_leveling(platform=pf, params=P, ground=Ground(), tracks=TrackParams(), Q0=None,
                   settings=LevelingSettings(tol_arcmin=0.3), inclinometer=Inclinometer())


def test_level_refuses_a_supply_that_cannot_lift(tmp_path, capsys):
    toml = tmp_path / "P.toml"
    toml.write_text("[supply]\np_relief = 4e6\n")
    out = tmp_path / "L.csv"
    assert main(["level", "--params", str(toml), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "cannot lift leg" in err and "p_relief A_A cos(alpha)" in err
    assert len(err.splitlines()) == 1 and not out.exists()


def test_platform_run_starts_from_the_leveled_machine(leveled, tmp_path, capsys):
    """--from-leveling: the leveled legs' loads, strokes and rod-side pressures start the run."""
    table, side, out = leveled
    res = tmp_path / "P.csv"
    assert main(["platform", "simulate", "--scenario", "cycle", "--from-leveling", str(out),
                 "--rigid-feet", "--damper", "none", "--t-end", "0.2", "-o", str(res)]) == 0
    run_side = json.loads(res.with_name("P.csv.json").read_text())
    got = run_side["input"]["operating_point"]
    k = int(np.argmin(np.abs(table["t"] - side["t_verified_s"])))
    assert got["static_loads_N"] == pytest.approx([table[f"foot{i}"].iloc[k] for i in range(1, 5)])
    assert got["strokes_m"] == pytest.approx([table[f"ys{i}"].iloc[k] for i in range(1, 5)])
    run = pd.read_csv(res)
    # at rest at t = 0: each leg's p_B is the leveled one, p_A balances its load (the
    # loads refitted to the run's static force, within the 0.1 % the run accepts)
    for i in range(1, 5):
        pB = table[f"pB{i}"].iloc[k]
        assert run[f"pB{i}"].iloc[0] == pytest.approx(pB)
        assert run[f"pA{i}"].iloc[0] == pytest.approx(
            (table[f"foot{i}"].iloc[k] + P.A_B * pB) / P.A_A, rel=1e-3)
    bad = tmp_path / "X.csv"
    bad.write_text("t,a\n0,1\n")
    assert main(["platform", "simulate", "--scenario", "cycle", "--from-leveling", str(bad),
                 "-o", str(tmp_path / "Q.csv")]) == 2
    assert "not an 'rbs-hsd level' or 'rbs-hsd machine run' file" in capsys.readouterr().err


def test_a_leveled_state_from_other_parameters_or_platform_is_refused(leveled, tmp_path,
                                                                      capsys):
    """The leveling's sidecar records the hashes of its parameters and platform: a run
    with another parameter set (p_B0 9.0 MPa), or a file without the hashes, is refused in
    one line, nothing written."""
    import shutil

    _, _, out = leveled
    params = tmp_path / "P.toml"
    assert main(["params", "--dump", "-o", str(params)]) == 0
    params.write_text(params.read_text().replace("p_B0 = 9500000.0", "p_B0 = 9.0e6"))
    assert "p_B0 = 9.0e6" in params.read_text()
    old = tmp_path / "old.csv"
    shutil.copy(out, old)
    side = json.loads(out.with_name("L.csv.json").read_text())
    del side["parameters_sha256"]
    old.with_name("old.csv.json").write_text(json.dumps(side))
    capsys.readouterr()
    for argv, why in ((["--from-leveling", str(out), "--params", str(params)],
                       "leveled with another parameter set than --params gives"),
                      (["--from-leveling", str(old)], "has no parameters_sha256")):
        res = tmp_path / "R.csv"
        assert main(["platform", "simulate", "--scenario", "cycle", *argv, "-o", str(res)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and why in err[0], err
        assert not res.exists()


def test_modes_of_the_leveled_machine(leveled, tmp_path, capsys):
    """platform modes --from-leveling: with every accumulator inactive at the leveled p_A
    (6-7 MPa below the 10 MPa precharge, each leg warned) the legs are as stiff as sealed
    ones (the seated diaphragm leaves 10 mL of oil: within 2 % of --damper none); with the
    precharge at 0.9 of the leveled p_A the platform is softer than both."""
    _, _, out = leveled
    f = {}
    for name, extra in (("file", []), ("sealed", ["--damper", "none"]),
                        ("auto", ["--precharge", "auto"])):
        res = tmp_path / f"M_{name}.csv"
        assert main(["platform", "modes", "--operating-point", str(out), *extra,
                     "-o", str(res)]) == 0
        err = capsys.readouterr().err
        assert ("on legs 1, 2, 3, 4 (" in err and err.count("accumulator precharge") == 1) \
            == (name == "file"), err
        f[name] = pd.read_csv(res).set_index("mode")["frequency_hz"]
        side = json.loads(res.with_name(res.name + ".json").read_text())
        assert side["input"]["operating_point"]["file"] == str(out)
    for m in ("heave", "roll", "pitch"):
        assert f["file"][m] == pytest.approx(f["sealed"][m], rel=0.02)
        assert f["auto"][m] < 0.7 * f["file"][m]


def test_auto_precharge_on_the_leveled_machine_uses_each_legs_own_rod_pressure(leveled,
                                                                             tmp_path):
    """--precharge auto from a leveled state: 0.9 of each leg's p_A at rest there, with its
    leveled p_B (2.8 MPa), not the paper's p_B0 (which put every precharge above the
    leveled p_A: all four accumulators inactive); the margins are then positive."""
    table, side, out = leveled
    res = tmp_path / "P.csv"
    assert main(["platform", "simulate", "--scenario", "cycle", "--from-leveling", str(out),
                 "--precharge", "auto", "--rigid-feet", "--t-end", "0.2", "-o", str(res)]) == 0
    meta = json.loads(res.with_name("P.csv.json").read_text())
    k = int(np.argmin(np.abs(table["t"] - side["t_verified_s"])))
    hand = [0.9 * (table[f"foot{i}"].iloc[k] + P.A_B * table[f"pB{i}"].iloc[k]) / P.A_A
            for i in range(1, 5)]
    assert meta["input"]["precharge_per_leg_Pa"] == pytest.approx(hand, rel=1e-3)
    assert min(meta["metrics"]["accumulator_margin_Pa"]) > 0


@pytest.mark.parametrize("scenario", ["estop", "impact"])
def test_every_scenario_starts_from_the_leveled_machine(leveled, tmp_path, capsys, scenario):
    """A case that starts in another robot pose than the leveling's: the legs carry that
    pose's static load (the three rigid-body equations at t = 0, by hand) with the leveled
    twist f1 - f2 - f3 + f4, the leveled strokes and rod-side pressures; the note says so."""
    table, side, out = leveled
    res = tmp_path / "P.csv"
    assert main(["platform", "simulate", "--scenario", scenario, "--operating-point", str(out),
                 "--rigid-feet", "--t-end", "0.05", "-o", str(res)]) == 0
    assert "re-split for it keeping the leveled twist" in capsys.readouterr().err
    meta = json.loads(res.with_name("P.csv.json").read_text())
    run = pd.read_csv(res)
    F = np.array([run[f"foot{i}"].iloc[0] for i in range(1, 5)])
    v = math.cos(ALPHA) * F
    Q = robot_scenario_case(scenario, robot=load_robot("irb4600"),
                            platform=default_platform()).case.Q_static
    assert not np.allclose(Q, side["Q_static"])          # another pose than the leveling's
    assert v.sum() == pytest.approx(-Q[0], rel=1e-6)
    assert (v * LEGS_XY[:, 1]).sum() == pytest.approx(-Q[1], abs=1e-6 * -Q[0])
    assert (v * LEGS_XY[:, 0]).sum() == pytest.approx(Q[2], abs=1e-6 * -Q[0])
    k = int(np.argmin(np.abs(table["t"] - side["t_verified_s"])))
    leveled_twist = sum(s * table[f"foot{i + 1}"].iloc[k] for i, s in enumerate((1, -1, -1, 1)))
    assert F @ np.array([1, -1, -1, 1]) == pytest.approx(leveled_twist, abs=1e-6 * -Q[0])
    for i in range(1, 5):
        assert run[f"pB{i}"].iloc[0] == pytest.approx(table[f"pB{i}"].iloc[k])
    assert "note" in meta["input"]["operating_point"]


def test_relevels_between_bricks_when_the_tilt_leaves_the_tolerance():
    """A synthetic 'cycle': a 40 kN m pitch moment appears at 0.5 s and stays (a load moved
    to the front); the check at the brick released at 2 s finds the tilt out of
    tolerance, the controller re-levels once and brings the tilt within tolerance."""
    from controllers.leveling import ARCMIN, LevelingSettings, level_machine
    from machine.case import PlatformCase

    pf = default_platform()
    Q0 = np.array([-34825.5, -827.2, 3481.5])
    t = np.arange(0.0, 8.0, 0.01)
    Q = np.tile(Q0, (t.size, 1))
    Q[t >= 0.5, 2] += 40e3 * np.minimum(1.0, (t[t >= 0.5] - 0.5) / 0.2)
    case = PlatformCase(t=t, Q=Q, Q_static=Q0, Q_robot=Q - Q0,
                        placements=({"brick": 1, "t_s": 2.0, "sample": 200},))
    run = level_machine(platform=pf, params=P, Q0=Q0, cycle=case,
                        settings=LevelingSettings(max_time=40.0))
    s = run.summary
    assert s["relevel_events"] == 1
    tab = run.table
    cyc = tab[tab["phase"].isin(["cycle", "relevel"])]
    tilt = np.hypot(cyc["roll"], cyc["pitch"]) / ARCMIN
    assert tilt.max() > 1.0                               # the load tilted it out of tolerance
    rel = tab[tab["phase"] == "relevel"]
    assert len(rel) > 0
    k = rel.index[-1]                                     # the re-level's last sample
    assert math.hypot(tab["roll"][k], tab["pitch"][k]) / ARCMIN <= 1.0


def test_the_locked_state_is_read_from_the_run_in_the_domain(leveled):
    """The leveled machine's lock, from the run's table: what the platform run starts from."""
    from controllers.leveling import locked_state
    from rbs_base.errors import ParameterError

    table, side, _ = leveled
    st = locked_state(table, t_verified=side["t_verified_s"])
    k = int(np.argmin(np.abs(table["t"] - side["t_verified_s"])))
    assert st.static_loads == tuple(table[f"foot{i}"].iloc[k] for i in range(1, 5))
    assert st.leg_changes[2] == {"actuator.y_s": table["ys3"].iloc[k], "p_B0": table["pB3"].iloc[k]}
    with pytest.raises(ParameterError, match="did not lock"):
        locked_state(table, t_verified=None)


def test_the_default_operating_point_is_the_default_leveling(leveled, tmp_path):
    """The platform commands' default operating point (rbs_hsd.operating_point) is the
    state `rbs-hsd level` with its defaults leaves: the same lock (leg loads, strokes, rod
    pressures) to the files' precision, and `platform modes` without the flag starts there."""
    from rbs_hsd.commands.platform import leveled_state
    from rbs_hsd.operating_point import default_operating_point_file

    _, _, out = leveled
    pf = default_platform()
    cached = default_operating_point_file(params=P, platform=pf)
    a, _ = leveled_state(out, rod_side="locked", params=P, platform=pf)
    b, _ = leveled_state(cached, rod_side="locked", params=P, platform=pf)
    assert b.static_loads == pytest.approx(a.static_loads, rel=1e-12)
    assert b.Q_static == pytest.approx(a.Q_static, rel=1e-12)
    for ca, cb in zip(a.leg_changes, b.leg_changes, strict=True):
        assert cb == pytest.approx(ca, rel=1e-12)
    res = tmp_path / "M.csv"
    assert main(["platform", "modes", "-o", str(res)]) == 0
    op = json.loads(res.with_name("M.csv.json").read_text())["input"]["operating_point"]
    assert op["default"].startswith("leveled on the default ground")
    assert op["pB_Pa"] == pytest.approx([c["p_B0"] for c in a.leg_changes], rel=1e-12)


def test_a_default_operating_point_that_cannot_be_leveled_is_one_line(tmp_path, capsys):
    """A parameter set whose supply cannot lift the machine: the default operating point
    says so before leveling, naming the flag (one line, exit 2, no file)."""
    params = tmp_path / "P.toml"
    params.write_text("[supply]\np_relief = 2e6\n")
    out = tmp_path / "M.csv"
    assert main(["platform", "modes", "--params", str(params), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--operating-point leveled" in err[0] \
        and "the supply cannot lift" in err[0] and "--operating-point paper" in err[0], err
    assert not out.exists()
