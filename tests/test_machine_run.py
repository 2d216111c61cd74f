"""The whole work cycle in one run: continuity from the leveling into the work, the damper
options' physics by hand, the B-port lock and the preload valve, the CLI's bad input."""

import json

import numpy as np
import pytest

from controllers.leveling import LevelingSettings, level_machine
from controllers.machine import run_machine
from hydraulics.circuit import DirectionalLaw
from hydraulics.leveling_plant import Ground
from hydraulics.params import HSDParams
from hydraulics.platform import static_leg_forces
from loads.platform_case import robot_scenario_case
from machine.platform import default_platform
from rbs_hsd.cli import main
from robot.model import load_robot

#: One worker builds the machine's plants (the leveling plant with rod locks and with
#: preload valves): each ~10 s once per cache.
pytestmark = pytest.mark.xdist_group("machine")
P = HSDParams()
GROUND = Ground(offsets=(0.0, 0.03, -0.02, 0.0))
LIFT = LevelingSettings(damper_open="lift")


@pytest.fixture(scope="module")
def setting():
    pf = default_platform()
    sc = robot_scenario_case("cycle", robot=load_robot("irb4600"), platform=pf, n_bricks=1)
    return pf, sc


@pytest.fixture(scope="module")
def file_run(tmp_path_factory):
    """``rbs-hsd machine run`` with the file's precharge, one brick: (table, sidecar,
    path, stderr)."""
    import contextlib
    import io

    import pandas as pd

    out = tmp_path_factory.mktemp("machine") / "M.csv"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["machine", "run", "--ground", "0", "0.03", "-0.02", "0", "--n-bricks",
                     "1", "-o", str(out)]) == 0
    side = json.loads(out.with_name("M.csv.json").read_text())
    return pd.read_csv(out), side, out, err.getvalue()


@pytest.fixture(scope="module")
def charged_run(setting):
    pf, sc = setting
    return run_machine(platform=pf, params=P, scenario=sc, ground=GROUND, settings=LIFT,
                       rod_preload=12e6, rod_preload_mode="charged", rod_lock=True)


def test_the_work_starts_from_the_leveled_state(setting, file_run):
    """Continuity: the machine run's state at the work's first sample (its file) is the
    state a leveling alone (same plant, ground, noise) ends with at its verified lock:
    every leg's p_A, p_B and accumulator pressure to 1e-6 relative (nothing
    re-initialised); and the step into the work is no larger than the work's own largest
    step (no jump at the boundary)."""
    pf, sc = setting
    alone = level_machine(platform=pf, params=P, ground=GROUND, Q0=sc.case.Q_static,
                          robot_mass=sc.case.M_robot[0])
    tab, side, _, _ = file_run
    t0 = side["t_work_start_s"]
    assert alone.t[-1] == pytest.approx(t0, abs=1e-12)
    k0 = int(np.argmin(np.abs(tab["t"].to_numpy() - t0)))
    cols = [f"{q}{i}" for q in ("pA", "pB", "pacc") for i in range(1, 5)]
    names = alone.plant.state_names
    a = np.array([alone.x[-1, names.index(f"leg{c[-1]}.{c[:-1].replace('pacc', 'pa')}")]
                  for c in cols])
    b = tab[cols].to_numpy(float)
    assert np.max(np.abs(a - b[k0]) / np.abs(a)) < 1e-6
    steps = np.abs(np.diff(b, axis=0))
    assert (steps[k0 - 1] <= steps[k0:].max(axis=0)).all()


def test_file_precharge_leaves_the_accumulators_inactive(file_run):
    """The file's 10 MPa precharge above the leveled p_A (6-7 MPa): every margin negative."""
    s = file_run[1]
    assert all(m < 0 for m in s["accumulator_margin_Pa"])
    op = s["operating_point"]
    assert all(p < P.accumulator.p0 for p in op["pA_Pa"])
    # the seated diaphragm: the gas at its whole volume less the seat's oil
    assert op["gas_volume_m3"] == pytest.approx([P.accumulator.V0] * 4, rel=1e-3)


def test_charged_preload_sets_the_locked_rod_sides(setting, charged_run):
    """(b) charged, rod locks closed: at the work's start p_B is the preload within the
    valve's regulation (a 12 MPa source behind one land: within 5 kPa once charged), each
    leg's p_A = (W_axial + A_B p_B) / A_A with W_axial its axial force there (1e-6) and
    with the rigid body's static split at the lock's twist (by hand from the platform's
    statics; 1e-3: the feet's masses and the legs' small motion), every accumulator
    active (p_A above its precharge)."""
    pf, sc = setting
    s = charged_run.summary
    op = s["operating_point"]
    assert np.allclose(op["pB_Pa"], 12e6, atol=5e3)
    # each leg's own balance with its axial force at the lock (W_axial), 1e-6
    W_axial = np.asarray(op["foot_N"])
    assert np.allclose(op["pA_Pa"], (W_axial + P.A_B * np.asarray(op["pB_Pa"])) / P.A_A,
                       rtol=1e-6)
    st = static_leg_forces(platform=pf, Q0=sc.case.Q_static, twist=op["twist_N"])
    pA_hand = (st.forces + P.A_B * np.asarray(op["pB_Pa"])) / P.A_A
    assert np.allclose(op["pA_Pa"], pA_hand, rtol=1e-3)
    assert all(m > 1e6 for m in s["accumulator_margin_Pa"])
    assert s["relevel_events"] == 0 and s["final_tilt_arcmin"] <= 1.0


def test_the_rod_lock_seals_the_b_port_by_hand():
    """hold = 1: no flow through B's land, leakage or make-up; the supply's draw loses
    exactly the P -> B leakage G_leak (p_S - p_B) of the centred spool."""
    law = DirectionalLaw(P)
    pA, pB, pS = 9e6, 6e6, 0.5e6
    open_ = law.flows(0.0, pA=pA, pB=pB, pS=pS)
    shut = law.flows(0.0, pA=pA, pB=pB, pS=pS, hold=1.0)
    assert float(shut.q_BT) == 0.0
    G = P.directional.G_leak
    assert float(open_.q_BT) == pytest.approx(G * (pB - 0.0) - G * (pS - pB), rel=1e-9)
    assert float(open_.q_P) - float(shut.q_P) == pytest.approx(G * (pS - pB), rel=1e-9)
    assert float(shut.q_PA) == float(open_.q_PA)


def _bad(tmp_path, capsys, argv, why):
    out = tmp_path / "M.csv"
    try:
        code = main(["machine", "run", *argv, "-o", str(out)])
    except SystemExit as exc:      # argparse's own usage errors (a choice)
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and why in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("argv, why", [
    (["--rod-preload", "30e6"], f"--rod-preload 3e+07 Pa: must be in (0, {P.supply.p_relief:g}]"),
    (["--gas-temperature", "95"], "--gas-temperature 95"),
    (["--precharge", "lots"], "--precharge 'lots'"),
    (["--scenario", "estop", "--n-bricks", "2"], "--n-bricks applies to --scenario cycle"),
    (["--n-bricks", "99"], "--n-bricks 99"),
    (["--u", "12"], "10"),
    (["--tol-arcmin", "0.01"], "--tol-arcmin"),
    (["--controller", "optimal"], "invalid choice: 'optimal'"),
])
def test_machine_run_bad_input(tmp_path, capsys, argv, why):
    _bad(tmp_path, capsys, argv, why)


def test_machine_run_cli_writes_the_work_and_warns_inactive(file_run, tmp_path):
    """The file's precharge: one warning line naming the legs, the margins in the sidecar,
    the columns of the format, tool errors empty before the work and finite in it."""
    import pandas as pd

    from controllers.machine import MACHINE_COLUMNS

    tab, side, out, stderr = file_run
    err = [ln for ln in stderr.splitlines() if ln.startswith("warning")]
    assert len(err) == 1 and "legs 1, 2, 3, 4 inactive" in err[0], err
    assert tuple(tab.columns) == MACHINE_COLUMNS
    assert side["kind"] == "machine" and len(side["accumulator_margin_Pa"]) == 4
    assert side["warnings"] and side["placements"]
    work = tab["t"] >= side["t_work_start_s"] - 1e-9
    assert tab.loc[~work, "tool_err"].isna().all() and tab.loc[work, "tool_err"].notna().all()
    assert set(tab["phase"]) >= {"feet_down", "lift", "level", "locked", "cycle"}
    # the machine file is an operating point for the platform's commands: its lock's
    # strokes and rod-side pressures start the modes (the accumulators inactive there)
    modes = tmp_path / "modes.csv"
    assert main(["platform", "modes", "--operating-point", str(out), "-o", str(modes)]) == 0
    ms = json.loads(modes.with_name("modes.csv.json").read_text())
    op = ms["input"]["operating_point"]
    k = int(np.argmin(np.abs(tab["t"].to_numpy() - side["t_verified_s"])))
    assert op["strokes_m"] == pytest.approx([tab[f"ys{i}"][k] for i in range(1, 5)], rel=1e-12)
    assert op["pB_Pa"] == pytest.approx([tab[f"pB{i}"][k] for i in range(1, 5)], rel=1e-12)
    # and for the controllers' platform runs: the run starts at the lock's rod-side
    # pressures (the impact in another pose: the legs re-split keeping the leveled twist)
    cs = tmp_path / "cs.csv"
    assert main(["control", "simulate", "--platform", "--scenario", "impact", "--controller",
                 "passive", "--u", "1.5", "--operating-point", str(out), "-o", str(cs)]) == 0
    run = pd.read_csv(cs)
    assert [run[f"pB{i}"].iloc[0] for i in range(1, 5)] == pytest.approx(op["pB_Pa"], rel=1e-9)
    cside = json.loads(cs.with_name("cs.csv.json").read_text())
    assert cside["input"]["operating_point"]["file"] == str(out)


def test_work_delta_p_by_hand():
    """Two work spans with a re-level between: the re-level's pressure rise is not a
    shock; each span from its own start."""
    from controllers.machine import work_delta_p

    pA = np.array([[10.0], [11.0], [10.0], [30.0], [20.0], [21.0], [20.0]]) * 1e6
    phase = np.array(["cycle", "cycle", "cycle", "relevel", "cycle", "cycle", "cycle"])
    assert work_delta_p(pA, phase) == pytest.approx([10.0])
    phase[3] = "cycle"
    assert work_delta_p(pA, phase) == pytest.approx([200.0])


def test_operating_point_needs_the_platform(tmp_path, capsys):
    out = tmp_path / "C.csv"
    assert main(["control", "simulate", "--controller", "passive", "--profile", "x.csv",
                 "--operating-point", "M.csv", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--operating-point applies with --platform" in err[0], err


def test_a_machine_files_precharges_start_the_platform_run(file_run, tmp_path):
    """A machine run's operating point carries its own accumulators: the platform run from
    it has each leg's recorded precharge (here the file's, changed in a copy to 9.05 MPa
    on legs 1-2 and 9.5 MPa on 3-4), not the parameter file's."""
    import shutil

    _, side, out, _ = file_run
    copy = tmp_path / "M.csv"
    shutil.copy(out, copy)
    side = {**side, "precharge_Pa": [9.05e6, 9.05e6, 9.5e6, 9.5e6]}
    copy.with_name("M.csv.json").write_text(json.dumps(side))
    res = tmp_path / "P.csv"
    assert main(["platform", "simulate", "--scenario", "impact", "--t-end", "0.05",
                 "--rigid-feet", "--operating-point", str(copy), "-o", str(res)]) == 0
    ps = json.loads(res.with_name("P.csv.json").read_text())
    assert ps["input"]["precharge_per_leg_Pa"] == pytest.approx([9.05e6, 9.05e6, 9.5e6, 9.5e6])
    assert ps["input"]["operating_point"]["precharge_Pa"] == side["precharge_Pa"]


class _HoldAndRecord:
    """A causal platform controller that holds the fixed command and records what it is
    given: the machine's readings and its model."""

    def __init__(self, u: float) -> None:
        from controllers.platform_control import PlatformSensors
        from hydraulics.sensors import SensorNoise

        outer = self

        class Hold(PlatformSensors):
            name, Tp, preview = "hold-test", 1e-3, 0
            sensor_noise = SensorNoise()

            def reset(self, plant, x0):
                outer.model, outer.x0 = plant, np.asarray(x0, dtype=float)

            def step(self, k, t, y_m, preview):
                outer.seen.append((float(t), np.array(y_m, dtype=float)))
                return np.full(4, u)

        self.controller = Hold()
        self.seen = []


@pytest.fixture(scope="module")
def held_run(setting):
    """The file-precharge machine (as ``file_run``) with its work driven by a registered
    controller that holds 5 V: (MachineRun, recorder)."""
    from controllers.registry import CONTROLLERS, ControllerInfo, register

    pf, sc = setting
    rec = _HoldAndRecord(5.0)
    register(ControllerInfo("hold-test", "hold", "holds 5 V (test)", lambda **_: None,
                            plants=frozenset({"platform"}),
                            platform_runner=lambda *a, **k: None,
                            platform_maker=lambda **_: rec.controller))
    try:
        run = run_machine(platform=pf, params=P, scenario=sc, ground=GROUND,
                          controller="hold-test")
    finally:
        CONTROLLERS.pop("hold-test")
    return run, rec


def test_a_controller_in_the_work_is_the_fixed_command_when_it_holds_it(setting, file_run,
                                                                        held_run):
    """The work under a controller (its 1 ms, the phase machine at 10 ms) against the fixed
    command's run (the CLI's, 10 ms): the leveling to the verified lock is the same run
    (1e-12: same steps, same noise); in the work, until the first tilt check between
    bricks (the noise streams differ from there), p_A, height, roll and pitch at the fixed
    run's samples agree within 2 % of their excursion over the span (measured 0.3-1.1 %:
    the fixed run sees the robot's 1 ms load through its 10 ms samples and steps 2.5 ms
    pieces, the controller's run 1 ms; the cycle moves p_A by 1.1-1.5 MPa); the damping
    valves read 5 V all through the work (this run has no re-level to shut them)."""
    tab, side, _, _ = file_run
    run, _ = held_run
    s = run.summary
    held = run.table
    t0 = side["t_work_start_s"]
    assert s["t_work_start_s"] == pytest.approx(t0, abs=1e-12)
    before = tab[tab["t"] < t0 - 1e-9]
    h_before = held[held["t"] < t0 - 1e-9]
    num = [c for c in tab.columns if c not in ("phase",) and not c.startswith("tool")]
    assert len(before) == len(h_before)
    assert np.allclose(h_before[num].to_numpy(float), before[num].to_numpy(float),
                       rtol=1e-12, atol=1e-12, equal_nan=True)
    assert list(h_before["phase"]) == list(before["phase"])
    _, sc = setting
    t_check = t0 + float(sc.case.placements[0]["t_s"])
    fixed = tab[(tab["t"] >= t0) & (tab["t"] < t_check - 0.02)]
    tf = fixed["t"].to_numpy(float)
    th = held["t"].to_numpy(float)
    for c in [f"pA{i}" for i in range(1, 5)] + ["height", "roll", "pitch"]:
        f = fixed[c].to_numpy(float)
        d = np.max(np.abs(np.interp(tf, th, held[c].to_numpy(float)) - f))
        assert d < 0.02 * np.ptp(f), (c, d, np.ptp(f))
    assert np.ptp(fixed["pA1"].to_numpy(float)) > 1e5
    work = held[held["t"] >= t0]
    assert side["relevel_events"] == 0     # no re-level: the valves at 5 V all through
    assert (work.loc[work["phase"] == "cycle", [f"u{i}" for i in range(1, 5)]].to_numpy()
            == 5.0).all()
    assert s["controller"] == "hold-test" and s["controller_Tp_s"] == 1e-3
    assert s["relevel_events"] == side["relevel_events"]


def test_a_controller_in_the_work_reads_the_machines_transducers(held_run):
    """What the controller is given at each 1 ms sample: each leg's p_A as the machine's
    transducer reads it (the plant's p_A plus noise of the transducer's standard deviation,
    mean zero) and its stroke as its model's rest stroke minus the stroke's change since
    the work's start (plus the position transducer's noise): checked against the run's
    own columns at the same times (4 sigma on the mean; the spread within 15 %)."""
    from hydraulics.sensors import SensorNoise

    run, rec = held_run
    tab = run.table
    t = np.array([ts for ts, _ in rec.seen])
    Y = np.array([y for _, y in rec.seen])
    k = np.searchsorted(tab["t"].to_numpy(float), t - 1e-9)
    assert np.allclose(tab["t"].to_numpy(float)[k], t, atol=1e-9)
    C = rec.controller.measurement_matrix(rec.model)
    y_rest = (C @ rec.x0)[:4]
    noise = SensorNoise()
    k0 = k[0]
    for i in range(4):
        ys = tab[f"ys{i + 1}"].to_numpy(float)
        for r, sd in ((Y[:, 4 + i] - tab[f"pA{i + 1}"].to_numpy(float)[k], noise.pressure_std),
                      (Y[:, i] - (y_rest[i] - (ys[k] - ys[k0])), noise.position_std)):
            assert abs(r.mean()) < 4 * sd / np.sqrt(r.size), (i, r.mean(), sd)
            assert r.std() == pytest.approx(sd, rel=0.15)


def test_machine_run_with_the_mpc_in_the_work(tmp_path, capsys):
    """``machine run --controller mpc`` on the press impact: the leveling on its 10 ms
    grid, the work on the controller's 1 ms, the damping valves the MPC's (moving, inside
    0..10 V) in the work and the fixed command's (the --u it starts from) before it; the
    sidecar names the controller; the summary line names it with its failed solves."""
    import pandas as pd

    out = tmp_path / "M.csv"
    assert main(["machine", "run", "--scenario", "impact", "--controller", "mpc", "--u", "2",
                 "-o", str(out)]) == 0
    line = capsys.readouterr().out
    assert "damping valves mpc (" in line and "failed solves" in line
    side = json.loads(out.with_name("M.csv.json").read_text())
    assert side["controller"] == "mpc" and side["input"]["controller"] == "mpc"
    tab = pd.read_csv(out)
    t = tab["t"].to_numpy(float)
    t0 = side["t_work_start_s"]
    assert np.allclose(np.diff(t[t < t0 - 1e-9]), 0.01)
    assert np.allclose(np.diff(t[t >= t0 - 1e-9]), 1e-3)
    u = tab[[f"u{i}" for i in range(1, 5)]].to_numpy(float)
    work = tab["phase"].to_numpy() == "cycle"
    assert (u[work] >= 0).all() and (u[work] <= 10).all() and np.ptp(u[work]) > 1.0
    opened = (tab["phase"].to_numpy() == "locked") & (t > side["damper_open_s"] + 0.6)
    assert np.allclose(u[opened], 2.0)


def test_a_decentralised_models_leg_is_the_mean_leg_at_the_operating_point():
    """The one-leg model a decentralised MPC predicts each leg with, at a leveled point:
    the parameters with each leg change (stroke, p_B, precharge) averaged over the legs,
    by hand; everything else the file's."""
    from controllers.operating_point import operating_point_from_lock

    op = operating_point_from_lock(static_loads=[1e4, 1.1e4, 1.2e4, 1.3e4],
                                   strokes=[0.10, 0.11, 0.12, 0.13],
                                   pB=[2e6, 3e6, 4e6, 5e6], Q_static=[-4.6e4, 0.0, 0.0],
                                   precharge=[8e6, 8.2e6, 8.4e6, 8.6e6], T_charge=300.0)
    m = op.model_params(P)
    assert m.actuator.y_s == pytest.approx(0.115, rel=1e-12)
    assert m.p_B0 == pytest.approx(3.5e6, rel=1e-12)
    assert m.accumulator.p0 == pytest.approx(8.3e6, rel=1e-12)
    assert m.accumulator.T_charge == pytest.approx(300.0, rel=1e-12)
    assert m.replace(**{"actuator.y_s": P.actuator.y_s, "p_B0": P.p_B0,
                        "accumulator.p0": P.accumulator.p0,
                        "accumulator.T_charge": P.accumulator.T_charge}) == P
