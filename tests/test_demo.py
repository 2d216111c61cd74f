"""The main job end to end on a short cycle: files, summary rows, physics sanity."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from rbs_hsd.cli import main
from rbs_hsd.demo import run_demo

G = 9.81
#: One worker runs the leveling and the demo (whose machine stage levels the machine): they
#: share the leveling plant's interval functions, built once per process (~11 s each).
pytestmark = pytest.mark.xdist_group("leveling")


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    return run_demo(out_dir=out, n_bricks=1, passive_grid=(0.5, 2.0, 10.0), log=None)


def test_demo_writes_every_file_with_a_sidecar(demo):
    names = {p.name for p in demo.files}
    for stem in ("trajectory", "basewrench", "legloads", f"profile_leg{demo.leg}",
                 "sim_none", "sim_passive", "sim_lqg", "summary", "compare"):
        assert f"{stem}.csv" in names
        assert (demo.out_dir / f"{stem}.csv.json").exists()
    for png in ("trajectory", "basewrench", "legloads", "pA_cases", "pA_step", "damping_index",
                "tradeoff"):
        path = demo.out_dir / f"{png}.png"
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    side = json.loads((demo.out_dir / "legloads.csv.json").read_text())
    assert side["kind"] == "legloads" and "platform" in side and side["units"]["leg1"] == "N"


def test_demo_summary_has_the_three_cases_and_consistent_metrics(demo):
    s = demo.summary.set_index("case")
    assert list(s.index) == ["none", "passive", "lqg"]
    assert s.loc["passive", "u_V"] in (0.5, 2.0, 10.0)
    # The passive row is the least-J fixed command under the same design.
    assert s.loc["passive", "J_eval"] == pytest.approx(demo.passive_table["J_eval"].min())
    for case in s.index:
        assert np.isfinite(s.loc[case, ["peak_pA_MPa", "delta_p", "min_pB_MPa", "J_eval"]]
                           .astype(float)).all()


def test_demo_static_leg_loads_carry_platform_and_robot_weight(demo):
    legs = pd.read_csv(demo.out_dir / "legloads.csv")
    side = json.loads((demo.out_dir / "legloads.csv.json").read_text())
    platform = side["platform"]
    mass = sum(item["mass_kg"] for item in platform["masses"])
    cos_alpha = np.cos(np.radians(np.asarray(platform["inclination_deg"], dtype=float)))
    W = legs[[f"W{i}" for i in range(1, 5)]].iloc[0].to_numpy()
    # Robot 450 kg (435 kg arm + 15 kg gripper) and no payload at the start of the cycle.
    assert float(np.sum(W * cos_alpha)) == pytest.approx((mass + 450.0) * G, rel=1e-9)


def test_demo_cli_reruns_into_the_same_folder(tmp_path, capsys):
    rc = main(["demo", "-o", str(tmp_path / "d"), "--n-bricks", "1", "--t-end", "3", "-q"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "none" in out and "passive" in out and "lqg" in out
    first = sorted(p.name for p in (tmp_path / "d").iterdir())
    (tmp_path / "d" / "mine.txt").write_text("kept")
    assert main(["demo", "-o", str(tmp_path / "d"), "--n-bricks", "1", "--t-end", "3", "-q"]) == 0
    again = sorted(p.name for p in (tmp_path / "d").iterdir())
    assert again == sorted(first + ["mine.txt"])


def test_demo_horizon_beyond_the_cycle_is_refused_before_the_long_stages(tmp_path, capsys):
    """--t-end beyond the cycle: refused after the cycle's IK (its length), before the
    leveling and the simulations, and the folder the run created is not left behind."""
    out = tmp_path / "d"
    assert main(["demo", "-o", str(out), "--n-bricks", "1", "--t-end", "1e6", "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "beyond the cycle's" in err[0]
    assert not out.exists()


def test_demo_loads_table_matches_the_files(demo):
    legs = pd.read_csv(demo.out_dir / "legloads.csv")
    wrench = pd.read_csv(demo.out_dir / "basewrench.csv")
    tab = demo.loads_table.set_index("quantity")
    for i in range(1, 5):
        assert tab.loc[f"leg{i}", "peak"] == legs[f"leg{i}"].max()
        assert tab.loc[f"leg{i}", "min"] == legs[f"leg{i}"].min()
    assert tab.loc["fz", "peak"] == wrench["fz"].max()
    assert tab.loc["my", "peak"] == wrench["my"].abs().max()
    # at rest at the start of the cycle the robot's whole weight is on its base
    assert wrench["fz"].iloc[0] == pytest.approx(450.0 * G, rel=1e-9)


def test_demo_shock_settling_of_the_undamped_leg_is_the_viscous_envelope(demo):
    """No damper: the leg is the mass m = W/g on the closed oil springs k_A + k_B with
    viscous friction b, so after the step p_A rings as e^(-b t / 2m) cos(omega t) about its
    final value. The 2 % band of the peak excursion (the step height itself) is left for
    good at t = ln(50) 2m / b, give or take half a period 2 pi / omega."""
    params = demo.objects["params"]
    m, b = params.load.m, params.actuator.b
    k = params.A_A**2 / float(params.C_A(0.0)) + params.A_B**2 / float(params.C_B(0.0))
    half_period = np.pi / np.sqrt(k / m)
    expected = np.log(50.0) * 2.0 * m / b
    s = demo.summary.set_index("case")
    got = s.loc["none", "settling_shock_s"]
    assert expected - half_period - 2e-3 <= got <= expected + 2e-3
    # the damped settings settle far sooner; on the cycle itself the load never rests
    for case in ("passive", "lqg"):
        assert s.loc[case, "settling_shock_s"] < 0.5 * got
    step = demo.objects["step_runs"]["none"]
    F = step.to_dataframe()["F"].to_numpy()
    assert F[-1] == pytest.approx(demo.objects["profile"].F[
        np.argmax(np.abs(demo.objects["profile"].F))])
    assert F[0] == 0.0


def test_every_csv_the_demo_writes_can_be_plotted(demo, tmp_path):
    from rbs_hsd.plotting import plot_file

    kinds = {}
    for csv in sorted(demo.out_dir.glob("*.csv")):
        res = plot_file(csv, output=tmp_path / f"{csv.stem}.png")
        assert res.detection.source == "sidecar", csv.name
        assert res.output.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        kinds[csv.stem] = res.detection.kind
    assert kinds["sim_lqg"] == "lqg_run" and kinds["sim_none"] == "simulation"
    assert kinds["summary"] == "demo_summary" and kinds["compare"] == "compare"
    # every sidecar says what made its file: the parameters, and the robot and the platform
    # where the machine is in it; no NaN written as text
    for name in ("summary", "machine", "platform_cycle", "platform_estop", "sim_lqg"):
        text = (demo.out_dir / f"{name}.csv.json").read_text()
        side = json.loads(text)
        assert side["parameters"], name
        assert '"nan"' not in text and "NaN" not in text, name
    for name in ("machine", "platform_cycle", "platform_estop"):
        side = json.loads((demo.out_dir / f"{name}.csv.json").read_text())
        assert side["robot"] and side["platform"], name
    # the machine stage: leveled, then the bricks with every accumulator working
    m = json.loads((demo.out_dir / "machine.csv.json").read_text())
    assert m["final_tilt_arcmin"] <= 1.0 and m["placements"]
    assert all(v > 0 for v in m["accumulator_margin_Pa"])
    compare = pd.read_csv(demo.out_dir / "compare.csv")
    cycle = compare[compare["scenario"] == f"cycle_leg{demo.leg}"]
    # the passive rows are the demo's grid, scored by the same J as the summary
    assert sorted(cycle.loc[cycle["controller"] == "passive", "u_V"]) == [0.5, 2.0, 10.0]
    s = demo.summary.set_index("case")
    assert cycle.loc[cycle["controller"] == "lqg", "J_eval"].iloc[0] == \
        pytest.approx(s.loc["lqg", "J_eval"])


def test_the_printed_verdict_names_ties_and_a_saturated_lqg():
    """A metric on which cases agree is a tie, not a win of the first; all at 0 valve jumps
    is a tie of all; an LQG that held one command says so."""
    from rbs_hsd.commands.demo import best_lines, printed_summary, verdict

    s = pd.DataFrame({"case": ["none", "passive", "lqg"], "u_V": [np.nan, 0.5, np.nan],
                      "delta_p": [0.03, 0.0012345, 0.0012345], "J_eval": [5.0, 1.0, 1.00000001],
                      "valve_jumps_per_s": [0.0, 0.0, 0.0], "peak_dy_mm": [0.2, 0.1, 0.3]})
    line = best_lines(printed_summary(s))
    assert "delta_p: a tie of passive, lqg" in line
    assert "valve jumps: a tie of all (0)" in line
    assert "peak deflection: passive" in line and "leveling" not in line
    said = verdict(s, lqg_u=(0.5, 0.5))
    assert "held its command at 0.5 V in every sample" in said and "passive 0.5 V row" in said
    assert "held" not in verdict(s, lqg_u=(0.5, 3.0))
