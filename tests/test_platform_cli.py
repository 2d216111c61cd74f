"""CLI: rbs-hsd platform simulate / modes -- outputs, sidecars, bad input."""

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hydraulics.platform_sim import PLATFORM_UNITS
from rbs_hsd.cli import main

PLATFORM_TOML = Path(__file__).resolve().parents[1] / "machine" / "data" / "platform.toml"
Q_REST = [0.4, 0.3, -0.5, 0.7, 0.6, -0.2]


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _traj_csv(path, *, n=400, amp=0.05):
    """A short joint move (a raised cosine on joint 1 and 2) from rest to rest."""
    t = np.arange(n) * 1e-3
    s = 0.5 * (1 - np.cos(2 * np.pi * t / t[-1]))
    data = {"t": t}
    for j, v in enumerate(Q_REST):
        data[f"q{j + 1}"] = v + (amp * s if j < 2 else 0.0)
    pd.DataFrame(data).to_csv(path, index=False)
    return path


def test_simulate_writes_the_columns_and_the_sidecar(tmp_path, capsys):
    traj = _traj_csv(tmp_path / "T.csv")
    out = tmp_path / "P.csv"
    code, so, se = _run(capsys, "platform", "simulate", "--trajectory", traj,
                        "--u", 2, 3, 4, 5, "-o", out)
    assert code == 0, se
    df = pd.read_csv(out)
    assert list(df.columns) == list(PLATFORM_UNITS)
    np.testing.assert_allclose(df[["u1", "u2", "u3", "u4"]].iloc[0], [2, 3, 4, 5])
    side = json.loads(Path(str(out) + ".json").read_text())
    for key in ("static_leg_forces_N", "mass_properties", "solver_wall_s", "coupling",
                "placements", "parameters"):
        assert key in side
    assert side["kind"] == "platform"
    assert side["mass_properties"]["supported_mass_kg"] == pytest.approx(3550.0)
    # at rest the foot forces are the static ones
    np.testing.assert_allclose(df[["foot1", "foot2", "foot3", "foot4"]].iloc[0],
                               side["static_leg_forces_N"], rtol=1e-9)
    assert "tool error peak" in so


def test_modes_names_heave_roll_pitch(tmp_path, capsys):
    out = tmp_path / "M.csv"
    code, _so, se = _run(capsys, "platform", "modes", "-o", out)
    assert code == 0, se
    df = pd.read_csv(out)
    assert list(df.columns) == ["mode", "omega_rad_s", "frequency_hz", "zeta", "heave",
                                "roll", "pitch"]
    assert {"heave", "roll", "pitch"} <= set(df["mode"])
    assert (df["zeta"] < 0.5).all()
    heave = df[df["mode"] == "heave"].iloc[0]
    assert 5 < heave["frequency_hz"] < 20  # near 10 Hz with the defaults
    np.testing.assert_allclose(df[["heave", "roll", "pitch"]].abs().max(axis=1), 1.0)


def _platform_file(tmp_path, edit):
    text = PLATFORM_TOML.read_text()
    path = tmp_path / "pf.toml"
    path.write_text(edit(text))
    return path


@pytest.mark.parametrize("edit, match", [
    (lambda s: re.sub(r"\nbox_m = .*", "", s, count=1), "no inertia"),
    (lambda s: re.sub(r"\nbox_m = .*", "\ninertia_kg_m2 = [[1, 0, 0], [0, -1, 0], [0, 0, 1]]",
                      s, count=1), "not positive definite"),
    # the robot far ahead of the front legs and a light platform: the rear legs lift
    (lambda s: s.replace("x_m = -0.4", "x_m = 9.0").replace("mass_kg = 1600.0",
                                                            "mass_kg = 1.0"),
     "not in compression"),
])
def test_bad_platform_files_are_one_line_errors(tmp_path, capsys, edit, match):
    traj = _traj_csv(tmp_path / "T.csv", n=50, amp=0.0)
    pf = _platform_file(tmp_path, edit)
    out = tmp_path / "P.csv"
    code, _so, se = _run(capsys, "platform", "simulate", "--trajectory", traj, "--platform", pf,
                        "-o", out)
    assert code == 2
    assert match in se and len(se.strip().splitlines()) == 1 and "Traceback" not in se
    assert not out.exists()


@pytest.mark.parametrize("argv, match", [
    (["--static-loads", 1000, 1000, 1000, 1000], "do not carry the platform"),
    (["--u", 1, 2], "one command or four"),
    (["--u", 12], "u"),
    (["--twist", "nan"], "--twist"),
    (["--t-end", 5], "beyond the trajectory"),
])
def test_bad_arguments_are_one_line_errors(tmp_path, capsys, argv, match):
    traj = _traj_csv(tmp_path / "T.csv", n=50, amp=0.0)
    out = tmp_path / "P.csv"
    code, _so, se = _run(capsys, "platform", "simulate", "--trajectory", traj, *argv, "-o", out)
    assert code == 2, se
    assert match in se and len(se.strip().splitlines()) == 1
    assert not out.exists()


def test_plot_draws_platform_runs_and_modes(tmp_path, capsys):
    traj = _traj_csv(tmp_path / "T.csv")
    run, sealed, modes = tmp_path / "P.csv", tmp_path / "S.csv", tmp_path / "M.csv"
    assert _run(capsys, "platform", "simulate", "--trajectory", traj, "-o", run)[0] == 0
    # without dampers the accumulator columns are empty, and the file still plots
    assert _run(capsys, "platform", "simulate", "--trajectory", traj, "--damper", "none",
                "-o", sealed)[0] == 0
    assert pd.read_csv(sealed)["pacc1"].isna().all()
    assert _run(capsys, "platform", "modes", "--damper", "none", "-o", modes)[0] == 0
    for f in (run, sealed, modes):
        code, so, se = _run(capsys, "plot", f, "-o", f.with_suffix(".png"))
        assert code == 0, se
        assert f.with_suffix(".png").stat().st_size > 10_000
        assert "platform" in so


def test_the_clis_scenario_names_are_the_load_cases():
    """The parser's list is written out (no import of the robot's loads to build it)."""
    from loads.platform_case import SCENARIOS
    from rbs_hsd.commands.platform import SCENARIO_NAMES

    assert SCENARIO_NAMES == SCENARIOS
