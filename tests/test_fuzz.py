"""Property-based tests of every reader and of the CLI's argument checks (Hypothesis).

For any input, a reader returns a valid result or raises one of the project's errors
(:class:`rbs_base.errors.RbsHsdError`) with a one-line message naming the file; never
another exception, never a NaN in a column the README says is always filled. Bad
command lines through ``main(argv)`` and through the installed console script exit
with code 2 and one line on stderr, write nothing and leave the input file unchanged.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rbs_base.errors import RbsHsdError
from rbs_hsd.cli import main

EXE = str(Path(sys.executable).with_name("rbs-hsd"))
FUZZ = settings(max_examples=60, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

TOKENS = st.sampled_from(["0", "1", "-1", "0.5", "1e3", "-1e-3", "nan", "NaN", "inf", "-inf",
                          "", "abc", "1,5", "1e400", "0x10", " 2 ", "-0", "1e-320", "7.5e3"])
NUMBERS = st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr)


def _csv(header: list[str], rows: list[list[str]]) -> str:
    return "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n"


def _table(columns: list[str]):
    """CSV text with (mostly) the given columns and rows of numbers and junk."""
    cell = st.one_of(NUMBERS, TOKENS)

    @st.composite
    def build(draw):
        cols = list(columns)
        if draw(st.booleans()):
            cols = draw(st.lists(st.sampled_from(columns + ["x", "q0", "t ", "W2"]),
                                 min_size=0, max_size=len(columns) + 2))
        n = draw(st.integers(min_value=0, max_value=6))
        monotone = draw(st.booleans())
        rows = []
        for k in range(n):
            row = [draw(cell) for _ in cols]
            if monotone and "t" in cols:
                row[cols.index("t")] = repr(0.01 * k)
            rows.append(row)
        return _csv(cols, rows)

    return build()


def _check_error(exc: BaseException, path: Path) -> None:
    assert isinstance(exc, RbsHsdError), f"{type(exc).__name__}: {exc}"
    msg = str(exc)
    assert "\n" not in msg and msg.strip(), repr(msg)
    assert "np.float64" not in msg and "Traceback" not in msg
    assert path.name in msg, f"the file is not named: {msg}"


def _read(fn, path: Path):
    try:
        return fn(path)
    except Exception as exc:
        _check_error(exc, path)
        return None


@FUZZ
@given(text=_table(["t", "q1", "q2", "q3", "q4", "q5", "q6", "payload_kg"]))
def test_trajectory_reader(tmp_path_factory, text):
    from rbs_hsd.files import trajectory_from_csv

    p = tmp_path_factory.mktemp("traj") / "t.csv"
    p.write_text(text)
    tr = _read(lambda q: trajectory_from_csv(q, n_joints=6), p)
    if tr is not None:
        for a in (tr.t, tr.q, tr.dq, tr.ddq):
            assert np.isfinite(a).all()
        assert (np.diff(tr.t) > 0).all()


@FUZZ
@given(text=_table(["t", "W", "F"]))
def test_profile_reader(tmp_path_factory, text):
    from rbs_hsd.files import read_profile

    p = tmp_path_factory.mktemp("prof") / "p.csv"
    p.write_text(text)
    prof = _read(read_profile, p)
    if prof is not None:
        assert np.isfinite(prof.t).all() and np.isfinite(prof.F).all()
        assert math.isfinite(prof.W)


@FUZZ
@given(text=_table(["t", "W1", "W2", "W3", "W4", "F1", "F2", "F3", "F4"]),
       leg=st.integers(min_value=1, max_value=4))
def test_leg_loads_reader(tmp_path_factory, text, leg):
    import argparse

    from rbs_hsd.commands.simulate import _read_profile

    p = tmp_path_factory.mktemp("legs") / "l.csv"
    p.write_text(text)
    args = argparse.Namespace(profile=None, loads=str(p), leg=leg)
    prof = _read(lambda q: _read_profile(args), p)
    if prof is not None:
        assert np.isfinite(prof.t).all() and np.isfinite(prof.F).all()


_TOML_VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                         st.sampled_from(['"text"', "true", "[1, 2]", "-1", "0", "1e30",
                                          "{a = 1}", "nan", "inf"]))


@FUZZ
@given(section=st.sampled_from(["oil", "tube", "accumulator", "valve", "actuator", "load",
                                "operating", "nope"]),
       key=st.sampled_from(["K", "rho", "r", "p0", "V0", "kappa", "u_max", "tau", "D", "d",
                            "m", "W", "p_B0", "inductance", "bogus"]),
       value=_TOML_VALUES, garbage=st.booleans())
def test_parameter_reader(tmp_path_factory, section, key, value, garbage):
    from rbs_hsd.files import load_params

    p = tmp_path_factory.mktemp("par") / "P.toml"
    p.write_text(f"[{section}]\n{key} = {value}\n" + ("[[[" if garbage else ""))
    params = _read(load_params, p)
    if params is not None:
        assert all(math.isfinite(v) for v in params.derived().values()
                   if isinstance(v, float))


@FUZZ
@given(section=st.sampled_from(["legs", "robot_base", "masses", "undercarriage", "bogus"]),
       key=st.sampled_from(["d_t", "d_l", "x_m", "y_m", "z_m", "mass_kg", "inclination_deg",
                            "bogus"]),
       value=_TOML_VALUES)
def test_platform_reader(tmp_path_factory, section, key, value):
    from importlib import resources

    from machine.platform import load_platform

    base = resources.files("machine").joinpath("data", "platform.toml").read_text()
    p = tmp_path_factory.mktemp("plat") / "P.toml"
    p.write_text(base + f"\n[{section}]\n{key} = {value}\n")
    _read(load_platform, p)


@FUZZ
@given(mass=NUMBERS, ixx=NUMBERS, lower=NUMBERS, junk=st.sampled_from(["", "<", "<robot>",
                                                                        "</link>"]))
def test_urdf_reader(tmp_path_factory, mass, ixx, lower, junk):
    from robot.model import load_robot

    text = f"""<robot name="r">
  <link name="base"/>
  <link name="l1"><inertial><mass value="{mass}"/><origin xyz="0 0 0.1"/>
    <inertia ixx="{ixx}" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="{lower}" upper="1" velocity="1" effort="1"/></joint>
</robot>{junk}
"""
    p = tmp_path_factory.mktemp("urdf") / "r.urdf"
    p.write_text(text)
    _read(load_robot, p)


# -- the CLI's argument checks --------------------------------------------------------------

BAD = ("-1", "0", "nan", "inf", "-inf", "abc", "1e400", "-1e5", "1e9", "")
#: Commands that refuse a bad argument at once; where a value is valid they run, so each
#: runs on a small input (the demo on one brick over 3 s: its default cycle takes 40 s).
CHEAP = [
    (["profile", "pulse", "-o", "{out}"], ["--amplitude", "--start", "--duration", "--W",
                                            "--t-end", "--rate"]),
    (["profile", "step", "-o", "{out}"], ["--amplitude", "--start", "--t-end", "--rate"]),
    (["profile", "irregular", "-o", "{out}"], ["--count", "--seed", "--t-end", "--rate"]),
    (["simulate", "--profile", "{inp}", "-o", "{out}"], ["--u", "--dt", "--t-end",
                                                         "--substeps"]),
    (["frequency", "-o", "{out}"], ["--u", "--pA", "--points", "--ratio-min", "--ratio-max",
                                    "--valve-T"]),
    (["lqg", "design"], ["--Tp", "--u0", "--W", "--shock-std", "--sigmas"]),
    (["lqg", "simulate", "--profile", "{inp}", "-o", "{out}"], ["--Tp", "--u0", "--t-end",
                                                                "--seed"]),
    (["demo", "-q", "--n-bricks", "1", "--t-end", "3", "-o", "{outdir}"],
     ["--n-bricks", "--seed"]),
    (["sweep", "--no-progress", "-o", "{out}"], ["--grid", "--random", "--set"]),
]


@pytest.fixture(scope="module")
def small_profile(tmp_path_factory):
    p = tmp_path_factory.mktemp("inp") / "pulse.csv"
    assert main(["profile", "pulse", "--t-end", "0.3", "-o", str(p)]) == 0
    return p


def _exit_code(argv) -> int:
    """The CLI's exit code of ``argv``, argparse's own usage errors (SystemExit) included."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def _argv(case, flag, value, folder: Path, inp: Path):
    base, _ = CHEAP[case]
    if flag in ("--grid", "--set"):
        value = f"u={value}"
    out = folder / "out.csv"
    argv = [a.format(out=out, inp=inp, outdir=folder / "demo") for a in base]
    return argv + [flag, value], out


@pytest.mark.parametrize("case, flag, value", [
    (case, flag, value) for case, (_, flags) in enumerate(CHEAP) for flag in flags
    for value in BAD])
def test_bad_arguments_in_process(tmp_path_factory, small_profile, capsys, case, flag, value):
    """Every flag of every cheap command with every bad value (all 380 combinations)."""
    folder = tmp_path_factory.mktemp("cli")
    before = small_profile.read_bytes()
    argv, out = _argv(case, flag, value, folder, small_profile)
    capsys.readouterr()
    code = _exit_code(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert small_profile.read_bytes() == before
    if code == 0:
        # a value that happens to be valid for this flag (e.g. --seed 0): a result
        return
    assert code == 2, (argv, code, err)
    assert "Traceback" not in "\n".join(err)
    problem = [ln for ln in err if not ln.startswith("usage:") and ln.strip()
               and not ln.startswith(" ")]
    assert len(problem) == 1, (argv, err)
    assert not out.exists(), (argv, err)
    assert not (folder / "demo").exists() or not any((folder / "demo").iterdir())


@pytest.mark.parametrize("case, flag, value", [
    (0, "--amplitude", "nan"), (0, "--t-end", "-1"), (0, "--rate", "0"), (1, "--start", "inf"),
    (2, "--count", "-1"), (3, "--u", "11"), (3, "--dt", "1"), (3, "--dt", "-1e-3"),
    (3, "--substeps", "0"), (4, "--points", "1"), (4, "--u", "0"), (4, "--ratio-min", "-1"),
    (5, "--Tp", "1"), (5, "--u0", "-1"), (5, "--sigmas", "0"), (6, "--Tp", "0.1"),
    (6, "--seed", "-1"), (6, "--t-end", "5"), (7, "--t-end", "0"), (7, "--n-bricks", "0"),
    (7, "--seed", "abc"), (8, "--grid", "abc"), (8, "--set", "nan"), (4, "--valve-T", "-1"),
    (0, "--duration", "0"), (1, "--t-end", "1e400"), (2, "--seed", "1.5"),
    (5, "--W", "nan"), (3, "--t-end", "99"), (6, "--u0", "11"),
])
def test_bad_arguments_through_the_console_script(tmp_path, small_profile, case, flag, value):
    before = small_profile.read_bytes()
    argv, out = _argv(case, flag, value, tmp_path, small_profile)
    r = subprocess.run([EXE, *argv], capture_output=True, text=True, timeout=120)
    lines = [ln for ln in r.stderr.strip().splitlines()
             if ln.strip() and not ln.startswith("usage:") and not ln.startswith(" ")]
    assert r.returncode == 2, (argv, r.returncode, r.stderr)
    assert len(lines) == 1 and "Traceback" not in r.stderr, (argv, r.stderr)
    assert not out.exists()
    assert small_profile.read_bytes() == before


@pytest.mark.parametrize("argv", [
    ["level"], ["lqg", "simulate"], ["lqg", "compare"], ["control", "compare"],
    ["control", "simulate", "--controller", "passive"], ["control", "robustness"], ["demo"],
    ["profile", "irregular"], ["sweep"],
])
@pytest.mark.parametrize("value, why", [("-1", "must be >= 0"), ("1.5", "not an integer")])
def test_every_seed_flag_refuses_a_negative_or_fractional_seed(tmp_path, capsys, argv, value,
                                                               why):
    """One argparse type for every --seed: one line naming the flag, exit 2, no file."""
    out = tmp_path / "out.csv"
    code = _exit_code([*argv, "--seed", value, "-o", str(out)])
    err = [ln for ln in capsys.readouterr().err.splitlines()
           if ln.strip() and not ln.startswith("usage:") and not ln.startswith(" ")]
    assert code == 2 and len(err) == 1 and "--seed" in err[0] and why in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("header, row, argv", [
    ("t,W,F,F", "7500,0,1000", ["simulate", "--profile", "{inp}"]),
    ("t,W,W,F", "7500,7000,0", ["lqg", "simulate", "--profile", "{inp}"]),
    ("t,q1,q2,q3,q4,q5,q6,q1", "0.4,0.3,-0.5,0.7,0.6,-0.2,0.1",
     ["platform", "simulate", "--trajectory", "{inp}"]),
    ("t,W1,F1,W1,F1", "9000,0,9000,0", ["simulate", "--loads", "{inp}", "--leg", "1"]),
])
def test_a_column_named_twice_is_refused(tmp_path, capsys, header, row, argv):
    """pandas reads a repeated name as 'F.1' and the first would be used silently: every
    reader refuses it, naming the file and the column."""
    inp = tmp_path / "in.csv"
    inp.write_text(header + "\n" + "".join(f"{k * 0.1:g},{row}\n" for k in range(5)))
    out = tmp_path / "out.csv"
    code = main([a.format(inp=inp) for a in argv] + ["-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "appears 2 times" in err[0] and str(inp) in err[0]
    assert not out.exists()


def test_a_static_load_in_tension_is_refused(tmp_path, capsys):
    """A profile whose W is negative (the leg pulled) was run with its sidecar showing the
    parameters' W: refused from the file (named) and from the flag."""
    inp = tmp_path / "neg.csv"
    inp.write_text("t,W,F\n0,-7500,0\n0.1,-7500,500\n0.2,-7500,0\n")
    out = tmp_path / "out.csv"
    for argv in (["simulate", "--profile", str(inp)], ["profile", "pulse", "--W", "-7500"]):
        code = main([*argv, "-o", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and "in tension" in err[0], err
        assert argv[0] != "simulate" or str(inp) in err[0]
        assert not out.exists()


@pytest.mark.parametrize("argv, name, why", [
    (["control", "compare", "--platform"], "x.parquet", "must end in .csv (got '.parquet')"),
    (["simulate", "--profile", "{inp}"], "x.xlsx", "must end in .csv (got '.xlsx')"),
    (["params", "--dump"], "x.csv", "must end in .toml (got '.csv')"),
    (["level"], "L", "must end in .csv (got 'no suffix')"),
    (["sweep", "--run", "stiffness", "--grid", "u=1"], "S.json", ".csv or .parquet"),
])
def test_an_output_in_another_format_is_refused(tmp_path, small_profile, capsys, argv, name,
                                                why):
    """A command writes one format: a file name that promises another (CSV text in a
    .parquet file) is refused before any work, naming the flag and the formats."""
    out = tmp_path / name
    code = main([a.format(inp=small_profile) for a in argv] + ["-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and why in err[0] and str(out) in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("header, row, argv", [
    ("t,W,F", "0,7500,0", ["simulate", "--profile", "{inp}"]),
    ("t,W,F", "0,7500,0", ["control", "simulate", "--controller", "passive", "--u", "1",
                           "--profile", "{inp}"]),
    ("t,W1,W2,W3,W4,F1,F2,F3,F4", "0,9000,9000,9000,9000,0,0,0,0",
     ["simulate", "--loads", "{inp}", "--leg", "2"]),
])
def test_a_one_row_profile_is_refused_naming_the_file(tmp_path, capsys, header, row, argv):
    inp = tmp_path / "one.csv"
    inp.write_text(f"{header}\n{row}\n")
    out = tmp_path / "out.csv"
    code = main([a.format(inp=inp) for a in argv] + ["-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and str(inp) in err[0] and "two samples" in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("argv, why", [
    (["platform", "simulate", "--scenario", "impact", "--contact-stiffness", "1e300"],
     "beyond |value| <= 1e+15"),
    (["platform", "simulate", "--scenario", "impact", "--unsprung-mass", "1e15"], "above 1000 kg"),
    (["platform", "simulate", "--scenario", "impact", "--contact-stiffness", "1e14"],
     "above 1e+12 N/m"),
    (["frequency", "--pA", "1e14"], "(0, 1e+08] Pa"),
    (["basewrench", "--trajectory", "{traj}", "--gravity", "1e14"], "0..100 m/s^2"),
    (["profile", "pulse", "--amplitude", "-1e300"], "beyond |value| <= 1e+15"),
])
def test_numbers_beyond_any_physical_range_are_refused_where_they_enter(tmp_path, capsys, argv,
                                                                         why):
    """A flag of 1e300 ran as if it were a number (an unsprung mass of 1e15 kg gave zeros
    and NaN, a traceback at 1e300): every float flag is bounded at parse time, and the
    quantities with a physical range check it, naming the unit and the range."""
    traj = tmp_path / "T.csv"
    traj.write_text("t,q1,q2,q3,q4,q5,q6\n" + "".join(f"{k * 0.1:g},0,0,0,0,0,0\n"
                                                      for k in range(5)))
    out = tmp_path / "out.csv"
    code = _exit_code([a.format(traj=traj) for a in argv] + ["-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and why in err[0], err
    assert not out.exists()


def test_substeps_beyond_what_the_integrator_unrolls_are_refused(tmp_path, small_profile, capsys):
    """--substeps 1000000000 built an interval function for days with nothing said."""
    out = tmp_path / "out.csv"
    code = main(["simulate", "--profile", str(small_profile), "--substeps", "1000000000",
                 "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--substeps 1000000000: 1..64" in err[0], err
    assert not out.exists()


def test_written_times_are_the_clean_grid(tmp_path, small_profile):
    """k * 0.001 is 0.009000000000000001 for k = 9: the written t column is the decimal grid
    (each value the shortest decimal of k / 1000), so that it joins with clean input times."""
    import pandas as pd

    out = tmp_path / "out.csv"
    assert main(["simulate", "--profile", str(small_profile), "--dt", "1e-3", "-o", str(out)]) == 0
    t = pd.read_csv(out, dtype={"t": str})["t"]
    assert len(t) > 100
    assert all(s == repr(k / 1000) for k, s in enumerate(t)), [s for s in t if len(s) > 8][:3]


def test_special_files_and_sidecar_paths_are_refused(tmp_path, small_profile, capsys):
    """An output that exists and is not a regular file (a FIFO here; a device as root)
    is not replaced; an output whose sidecar is a folder, an output that is an input's
    sidecar, and an input that is the output's sidecar are refused before any work."""
    import os

    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    (tmp_path / "side.csv.json").mkdir()
    side_in = tmp_path / "in.csv"
    side_in.write_bytes(small_profile.read_bytes())
    (tmp_path / "in.csv.json").write_text("{}")
    cases = [
        (["-o", str(fifo)], "not a regular file"),
        (["-o", str(tmp_path / "side.csv")], "its sidecar"),
        (["-o", str(tmp_path / "in.csv.json")], "its sidecar"),
    ]
    for argv, why in cases:
        before = (tmp_path / "in.csv.json").read_text()
        code = main(["simulate", "--profile", str(side_in), *argv])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and why in err[0], (argv, err)
        assert (tmp_path / "in.csv.json").read_text() == before
    assert fifo.exists() and not fifo.is_file()


@pytest.mark.parametrize("argv, why", [
    (["leg", "move", "--target-stroke", "0.3", "--dt", "1e-9", "--t-end", "1e6"], "GiB"),
    (["leg", "move", "--command", "1", "--t-end", "1e12"], "GiB"),
    (["control", "compare", "--grid-step", "1e-9"], "at most 1000"),
    (["lqg", "compare", "--t-end", "1e12"], "GiB"),
    (["simulate", "--profile", "{inp}", "--t-end", "1e12"], "GiB"),
    (["leg", "move", "--command", "1", "--t-end", "1e300"], "beyond |value| <= 1e+15"),
    (["lqg", "compare", "--t-end", "1e300"], "beyond |value| <= 1e+15"),
])
def test_requests_too_large_are_refused_before_any_work(tmp_path, small_profile, capsys, argv,
                                                        why):
    """A request whose size is known from its arguments is refused at once, its step
    count written as a number (not a 300-digit integer)."""
    out = tmp_path / "out.csv"
    code = _exit_code([a.format(inp=small_profile) for a in argv] + ["-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and why in err[0], err
    assert len(err[0]) < 300 and not out.exists()


@pytest.mark.parametrize("argv", [
    ["params", "--check", "{params}"],
    ["simulate", "--profile", "{inp}", "--params", "{params}", "-o", "{out}"],
    ["frequency", "--params", "{params}", "-o", "{out}"],
    ["lqg", "design", "--params", "{params}"],
    ["platform", "modes", "--platform", "{platform}", "-o", "{out}"],
    ["platform", "simulate", "--scenario", "impact", "--platform", "{platform}", "-o", "{out}"],
])
def test_huge_finite_numbers_in_files_are_refused_where_they_enter(tmp_path, small_profile,
                                                                   capsys, argv):
    """1e300 in a parameter or platform file overflowed inside the checks (a traceback):
    each is refused as it is read, naming the file, the key, the unit and the range."""
    params = tmp_path / "P.toml"
    params.write_text("[actuator]\nD = 1e300\n")
    pf = tmp_path / "platform.toml"
    text = (Path(__file__).resolve().parents[1] / "machine" / "data" / "platform.toml").read_text()
    pf.write_text(text.replace("mass_kg = 1600.0", "mass_kg = 1e300", 1))
    out = tmp_path / "out.csv"
    code = main([a.format(params=params, inp=small_profile, platform=pf, out=out) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "out of range" in err[0] and "1e+15" in err[0], err
    assert ("actuator.D" in err[0] and " m " in err[0]) or "mass_kg" in err[0]
    assert not out.exists()
