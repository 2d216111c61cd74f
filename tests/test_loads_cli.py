"""CLI: rbs-hsd legloads and rbs-hsd profile -- round trips, sidecars, bad input."""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from loads import profiles
from loads.legloads import LEG_COLUMNS
from machine.platform import default_platform
from rbs_hsd.cli import main
from rbs_hsd.files import read_profile

G = 9.81
PLATFORM_TOML = Path(__file__).resolve().parents[1] / "machine" / "data" / "platform.toml"
Q_REST = [0.4, 0.3, -0.5, 0.7, 0.6, -0.2]


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _rest_csv(path, *, n=5, q=Q_REST, extra=None):
    data = {"t": np.arange(n) * 1e-3}
    for j, v in enumerate(q):
        data[f"q{j + 1}"] = np.full(n, v)
        data[f"dq{j + 1}"] = np.zeros(n)
        data[f"ddq{j + 1}"] = np.zeros(n)
    data.update(extra or {})
    pd.DataFrame(data).to_csv(path, index=False)
    return path


@pytest.mark.parametrize("kind, opts, fn, kw", [
    ("step", ["--amplitude", 1200, "--start", 0.05, "--t-end", 0.5],
     profiles.step, dict(amplitude=1200.0, start=0.05, t_end=0.5)),
    ("pulse", ["--amplitude", -300, "--duration", 0.02, "--W", 6000, "--rate", 500],
     profiles.pulse, dict(amplitude=-300.0, duration=0.02, W=6000.0, rate=500.0)),
    ("risefall", ["--fall-amplitude", -250, "--t-end", 1.0],
     profiles.risefall, dict(fall_amplitude=-250.0, t_end=1.0)),
    ("irregular", ["--amplitude", 700, "--seed", 9, "--count", 4, "--duration-range", 0.02, 0.05],
     profiles.irregular, dict(amplitude_range=(-700.0, 700.0), seed=9, count=4,
                              duration_range=(0.02, 0.05))),
])
def test_synthetic_profile_round_trip(tmp_path, capsys, kind, opts, fn, kw):
    out = tmp_path / f"{kind}.csv"
    code, _, err = _run(capsys, "profile", kind, *opts, "-o", out)
    assert code == 0, err
    got = read_profile(out)
    ref = fn(**kw)
    assert got.W == ref.W
    np.testing.assert_array_equal(got.t, ref.t)
    np.testing.assert_array_equal(got.F, ref.F)
    side = json.loads((tmp_path / f"{kind}.csv.json").read_text())
    assert side["kind"] == "profile" and side["units"]["F"] == "N"
    assert side["parameters"]["kind"] == kind and "version" in side


def test_pulse_shape_from_cli(tmp_path, capsys):
    out = tmp_path / "p.csv"
    assert _run(capsys, "profile", "pulse", "--amplitude", 1000, "--start", 0.2,
                "--duration", 0.1, "--t-end", 1, "-o", out)[0] == 0
    df = pd.read_csv(out)
    on = (df.t >= 0.2 - 1e-9) & (df.t < 0.3 - 1e-9)
    assert (df.F[on] == 1000).all() and (df.F[~on] == 0).all() and (df.W == 7500).all()


def test_legloads_cli_static_pose(tmp_path, capsys):
    traj = _rest_csv(tmp_path / "T.csv")
    out = tmp_path / "L.csv"
    code, _, err = _run(capsys, "legloads", "--trajectory", traj, "--platform", PLATFORM_TOML,
                        "-o", out)
    assert code == 0, err
    df = pd.read_csv(out)
    assert list(df.columns) == LEG_COLUMNS
    plat = default_platform()
    W = df[[f"W{i}" for i in range(1, 5)]].to_numpy()
    # IRB-4600 with gripper: 450 kg (the paper's figure), on the platform's own mass.
    np.testing.assert_allclose((W * np.cos(plat.inclination_array)).sum(axis=1),
                               (plat.mass + 450.0) * G, rtol=1e-9)
    np.testing.assert_allclose(df[[f"F{i}" for i in range(1, 5)]].to_numpy(), 0.0, atol=1e-7)
    side = json.loads((tmp_path / "L.csv.json").read_text())
    assert side["kind"] == "legloads" and side["units"]["leg1"] == "N"
    assert side["platform"]["transverse_spacing_m"] == plat.transverse_spacing
    assert side["robot"]["total_mass_kg"] == pytest.approx(450.0)


def test_legloads_cli_payload_kg(tmp_path, capsys):
    traj = _rest_csv(tmp_path / "T.csv")
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert _run(capsys, "legloads", "--trajectory", traj, "-o", a)[0] == 0
    assert _run(capsys, "legloads", "--trajectory", traj, "--payload-kg", 20, "-o", b)[0] == 0
    cos_a = math.cos(default_platform().inclination[0])
    wa = pd.read_csv(a)[[f"W{i}" for i in range(1, 5)]].to_numpy().sum(axis=1)
    wb = pd.read_csv(b)[[f"W{i}" for i in range(1, 5)]].to_numpy().sum(axis=1)
    np.testing.assert_allclose((wb - wa) * cos_a, 20 * G, rtol=1e-9)


def test_fourier_profile_round_trip_through_legloads(tmp_path, capsys):
    out = tmp_path / "X.csv"
    code, _, err = _run(capsys, "profile", "fourier", "--t-end", 1.0, "--period", 4.0,
                        "--fraction", 0.3, "--seed", 2, "-o", out)
    assert code == 0, err
    tpath = tmp_path / "X.trajectory.csv"
    tr = pd.read_csv(tpath)
    assert {"dq1", "ddq6"} <= set(tr.columns)
    again = tmp_path / "L.csv"
    assert _run(capsys, "legloads", "--trajectory", tpath, "-o", again)[0] == 0
    a, b = pd.read_csv(out), pd.read_csv(again)
    # Written in round-trip precision: the re-read trajectory gives the same numbers.
    np.testing.assert_allclose(b.to_numpy(), a.to_numpy(), rtol=1e-12, atol=1e-8)
    assert (tmp_path / "X.trajectory.csv.json").exists()
    side = json.loads((tmp_path / "X.csv.json").read_text())
    assert side["parameters"]["seed"] == 2 and side["parameters"]["fraction"] == 0.3


def test_bricklaying_profile_writes_payload(tmp_path, capsys):
    out = tmp_path / "B.csv"
    code, _, err = _run(capsys, "profile", "bricklaying", "--n-bricks", 1, "--rate", 200,
                        "-o", out)
    assert code == 0, err
    tr = pd.read_csv(tmp_path / "B.trajectory.csv")
    assert tr.payload_kg.max() > 0 and tr.payload_kg.iloc[0] == 0
    df = pd.read_csv(out)
    # At rest (dwell) samples with a brick held, the vertical leg total exceeds the
    # initial (empty-gripper) static load by exactly the brick's weight.
    cos_a = math.cos(default_platform().inclination[0])
    rest = (tr[[f"dq{j}" for j in range(1, 7)]].abs().max(axis=1) == 0) & \
           (tr[[f"ddq{j}" for j in range(1, 7)]].abs().max(axis=1) == 0)
    held = rest & (tr.payload_kg > 0)
    assert held.any()
    F = df[[f"F{i}" for i in range(1, 5)]].to_numpy()
    np.testing.assert_allclose(F[held.to_numpy()].sum(axis=1) * cos_a,
                               tr.payload_kg[held].to_numpy() * G, rtol=1e-9)


def _bad_platform(tmp_path, old, new):
    f = tmp_path / "bad.toml"
    text = PLATFORM_TOML.read_text()
    assert old in text
    f.write_text(text.replace(old, new, 1))
    return f


BAD_PLATFORMS = [
    ("transverse_spacing_m = 2.2", "", "transverse_spacing_m"),
    ("[robot_base]", "[robot_base]\ncolour = 1", "colour"),
    ("mass_kg = 1600.0", "mass_kg = -5.0", "mass_kg"),
    ("longitudinal_spacing_m = 2.8", "longitudinal_spacing_m = 0", "longitudinal_spacing_m"),
    ("inclination_deg = 10.0", "inclination_deg = 95.0", "inclination_deg"),
    ("[legs]", "[legs", "TOML"),
]


@pytest.mark.parametrize("old, new, match", BAD_PLATFORMS)
def test_bad_platform_file_cli(tmp_path, capsys, old, new, match):
    traj = _rest_csv(tmp_path / "T.csv")
    bad = _bad_platform(tmp_path, old, new)
    out = tmp_path / "L.csv"
    code, _, err = _run(capsys, "legloads", "--trajectory", traj, "--platform", bad, "-o", out)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and str(bad) in err and match in err
    assert not out.exists() and not (tmp_path / "L.csv.json").exists()


def _write(path, text):
    path.write_text(text)
    return path


def _traj_cases(tmp_path):
    t = tmp_path
    return [
        (lambda: _write(t / "T.csv", "t,q1,q2,q4,q5,q6,q7\n0,0,0,0,0,0,0\n"), "missing column"),
        (lambda: _rest_csv(t / "T.csv", extra={"t": [0, 1e-3, 1e-3, 3e-3, 4e-3]}),
         "not strictly increasing"),
        (lambda: _rest_csv(t / "T.csv", extra={"q3": [0, np.nan, 0, 0, 0]}), "NaN"),
        (lambda: _rest_csv(t / "T.csv", q=[0.1] * 5), "joint count"),
        (lambda: _rest_csv(t / "T.csv", q=[0, 0, 0, 0, 3.0, 0]), "limit"),
        (lambda: _write(t / "T.csv", "t,dq1\n0,0\n"), "q1"),
        (lambda: t / "nonexistent.csv", "not found"),
    ]


@pytest.mark.parametrize("case", range(7))
def test_bad_trajectory_cli(tmp_path, capsys, case):
    make, match = _traj_cases(tmp_path)[case]
    traj = make()
    out = tmp_path / "L.csv"
    code, _, err = _run(capsys, "legloads", "--trajectory", traj, "-o", out)
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and match in err
    if case != 4:  # the limit message names joint, time and limit rather than the file
        assert str(traj) in err
    assert not out.exists()


def test_bad_urdf_cli(tmp_path, capsys):
    traj = _rest_csv(tmp_path / "T.csv")
    urdf = _write(tmp_path / "broken.urdf", "<robot name='x'><link name='a'>")
    out = tmp_path / "L.csv"
    code, _, err = _run(capsys, "legloads", "--trajectory", traj, "--urdf", urdf, "-o", out)
    assert code == 2 and "broken.urdf" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("argv, match", [
    (["profile", "step", "--harmonics", "3"], "--harmonics"),
    (["profile", "pulse", "--duration", "-1"], "duration"),
    (["profile", "step", "--rate", "0"], "rate"),
    (["profile", "step", "--start", "9", "--t-end", "1"], "start"),
    (["profile", "irregular", "--count", "0"], "count"),
    (["profile", "fourier", "--fraction", "1.5", "--t-end", "0.1"], "fraction"),
    (["profile", "fourier", "--platform", "nope.toml", "--t-end", "0.1"], "nope.toml"),
])
def test_bad_profile_options(tmp_path, capsys, argv, match):
    out = tmp_path / "X.csv"
    code, _, err = _run(capsys, *argv, "-o", out)
    assert code == 2 and match in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not (tmp_path / "X.trajectory.csv").exists()


def test_help_explains_units(capsys):
    for cmd in ("legloads", "profile"):
        with pytest.raises(SystemExit) as info:
            main([cmd, "--help"])
        assert info.value.code == 0
        text = capsys.readouterr().out
        assert "[N]" in text and "[s]" in text


def test_legloads_cli_chunked_equals_in_memory(tmp_path, capsys):
    from loads.legloads import leg_loads_from_trajectory
    from rbs_hsd.files import trajectory_to_csv
    from robot.fourier import fourier_for_limits
    from robot.model import load_robot
    from robot.payload import Payload

    robot = load_robot()
    tr = fourier_for_limits(robot, fraction=0.4, period=1.0, dt=0.01, seed=2)
    tr = type(tr)(t=tr.t, q=tr.q, dq=tr.dq, ddq=tr.ddq, joint_names=tr.joint_names,
                  meta=tr.meta, payload_kg=np.where(tr.t > 0.5, 3.5, 0.0))
    t = trajectory_to_csv(tr, tmp_path / "T.csv")
    # in memory, with the brick shape the CLI gives payload_kg masses
    ref = leg_loads_from_trajectory(robot, tr, payload=Payload.brick()).to_dataframe()
    texts = []
    for chunk in (9, 100_000):
        out = tmp_path / f"L{chunk}.csv"
        code, _msg, err = _run(capsys, "legloads", "--trajectory", t, "--chunk", chunk,
                              "-o", out)
        assert code == 0, err
        texts.append(out.read_text())
        np.testing.assert_allclose(pd.read_csv(out).to_numpy(), ref.to_numpy(), rtol=0,
                                   atol=1e-9 * ref.to_numpy().max())
    assert texts[0] == texts[1]
    side = json.loads((tmp_path / "L9.csv.json").read_text())
    leg = ref[[f"leg{i}" for i in range(1, 5)]].to_numpy()
    assert side["most_loaded_leg"] == int(np.argmax(leg.max(axis=0))) + 1
    # a NaN in a late chunk: exit 2, no output, the file-wide row named
    df = pd.read_csv(t)
    df.loc[77, "dq5"] = np.nan
    df.to_csv(tmp_path / "nan.csv", index=False)
    out = tmp_path / "bad.csv"
    code, _, err = _run(capsys, "legloads", "--trajectory", tmp_path / "nan.csv", "--chunk", 9,
                        "-o", out)
    assert code == 2 and "data row 78" in err and not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_legloads_iter_dataframes_is_to_dataframe_in_pieces():
    from loads.legloads import LegLoads

    t = np.arange(11) * 0.1
    F = np.arange(44.0).reshape(11, 4)
    ll = LegLoads(t=t, W=np.array([1.0, 2.0, 3.0, 4.0]), F=F)
    parts = list(ll.iter_dataframes(chunk=4))
    assert [len(p) for p in parts] == [4, 4, 3]
    pd.testing.assert_frame_equal(pd.concat(parts, ignore_index=True), ll.to_dataframe())
    from rbs_base.errors import ParameterError

    with pytest.raises(ParameterError, match="chunk"):
        next(ll.iter_dataframes(chunk=0))
