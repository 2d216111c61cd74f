"""Bad paths, pipes and flags give one line and exit 2 (or stop quietly), nothing written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from rbs_hsd.cli import main

EXE = str(Path(sys.executable).with_name("rbs-hsd"))


def _err(capsys) -> list[str]:
    return capsys.readouterr().err.strip().splitlines()


@pytest.fixture
def pulse(tmp_path):
    p = tmp_path / "pulse.csv"
    assert main(["profile", "pulse", "--t-end", "0.5", "-o", str(p)]) == 0
    return p


def test_input_folder_and_output_folder_are_refused(tmp_path, capsys, pulse):
    assert main(["basewrench", "--trajectory", str(tmp_path), "-o", str(tmp_path / "o.csv")]) == 2
    err = _err(capsys)
    assert len(err) == 1 and "is a folder, not a file" in err[0]
    assert main(["simulate", "--profile", str(pulse), "-o", str(tmp_path)]) == 2
    err = _err(capsys)
    assert len(err) == 1 and "is a folder" in err[0]
    assert not (tmp_path / "o.csv").exists()


def test_output_that_is_the_input_by_any_path_is_refused(tmp_path, capsys, pulse):
    before = pulse.read_bytes()
    link = tmp_path / "alias.csv"
    link.symlink_to(pulse)
    for out in (pulse, tmp_path / "." / pulse.name, link):
        assert main(["simulate", "--profile", str(pulse), "-o", str(out)]) == 2
        err = _err(capsys)
        assert len(err) == 1 and "is the input --profile" in err[0], err
    assert pulse.read_bytes() == before


def test_output_in_a_folder_that_cannot_be_written(tmp_path, capsys, pulse):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    assert main(["simulate", "--profile", str(pulse), "-o", str(blocker / "r.csv")]) == 2
    err = _err(capsys)
    assert len(err) == 1 and "cannot write in" in err[0] and "Traceback" not in err[0]


def test_negative_numbers_in_exponent_form_are_values(tmp_path, capsys):
    out = tmp_path / "neg.csv"
    assert main(["profile", "pulse", "--amplitude", "-1e3", "--t-end", "0.5", "-o", str(out)]) == 0
    F = pd.read_csv(out)["F"]
    assert F.min() == -1000.0 and F.max() == 0.0


def test_files_hold_the_shortest_round_trip_numbers_and_no_negative_zero(tmp_path):
    out = tmp_path / "neg.csv"
    assert main(["profile", "pulse", "--amplitude", "-511e-3", "--t-end", "0.3",
                 "-o", str(out)]) == 0
    text = out.read_text()
    assert "-0.511" in text and "0.51100000000000001" not in text
    assert ",-0.0\n" not in text and ",-0\n" not in text


def test_bad_sweep_values_are_refused_before_any_run(tmp_path, capsys):
    out = tmp_path / "x.csv"
    assert main(["sweep", "--grid", "u=abc", "--no-progress", "-o", str(out)]) == 2
    assert "must be a number" in _err(capsys)[0]
    assert main(["sweep", "--grid", "profile=foo", "--no-progress", "-o", str(out)]) == 2
    assert "is not one of" in _err(capsys)[0]
    assert list(tmp_path.iterdir()) == []


def test_a_closed_pipe_stops_quietly():
    # the reader is gone before the command writes (the design takes a moment)
    p = subprocess.Popen([EXE, "lqg", "design", "--json"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read().decode()
    code = p.wait(timeout=120)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert code == 141  # 128 + SIGPIPE, as a Unix tool killed by the closed pipe


def test_output_step_longer_than_the_profile_step_is_refused(capsys, pulse, tmp_path):
    out = tmp_path / "r.csv"
    assert main(["simulate", "--profile", str(pulse), "--dt", "1", "-o", str(out)]) == 2
    err = _err(capsys)
    assert len(err) == 1 and "--dt 1 s" in err[0] and "0.001 s" in err[0]
    assert not out.exists()


def test_sampling_time_check_is_monotone_in_Tp(capsys):
    """A T_p too long for the modes the controller acts on is refused by every command,
    and a longer T_p is never accepted after a shorter one was refused."""
    codes = {}
    for tp in ("1e-4", "1e-3", "1e-2", "0.1", "1"):
        codes[tp] = main(["lqg", "design", "--Tp", tp])
        capsys.readouterr()
    assert codes["1e-4"] == 0 and codes["1e-3"] == 0
    assert codes["1e-2"] == codes["0.1"] == codes["1"] == 2


def test_platform_that_puts_a_leg_in_tension_is_refused(tmp_path, capsys):
    from importlib import resources

    text = resources.files("machine").joinpath("data", "platform.toml").read_text()
    assert "\nx_m = -0.4" in text
    far = tmp_path / "far.toml"
    far.write_text(text.replace("\nx_m = -0.4", "\nx_m = -30.0", 1))
    assert main(["profile", "fourier", "--t-end", "0.2", "-o", str(tmp_path / "f.csv")]) == 0
    traj = tmp_path / "f.trajectory.csv"
    out = tmp_path / "l.csv"
    assert main(["legloads", "--trajectory", str(traj), "--platform", str(far),
                 "-o", str(out)]) == 2
    err = _err(capsys)
    assert len(err) == 1 and "in tension" in err[0] and str(far) in err[0]
    assert not out.exists()
    assert main(["legloads", "--trajectory", str(traj), "--platform", str(far),
                 "--allow-tension", "-o", str(out)]) == 0
    err = _err(capsys)
    assert len(err) == 1 and err[0].startswith("warning:") and out.exists()


def test_a_request_beyond_the_available_memory_is_refused(tmp_path, capsys):
    out = tmp_path / "f.csv"
    assert main(["frequency", "--points", "100000000", "-o", str(out)]) == 2
    err = _err(capsys)
    assert len(err) == 1 and "GiB" in err[0] and "available" in err[0]
    assert not out.exists()
