"""Ctrl-C on the command line: "interrupted", exit 130, no traceback, the previous output
kept, at any instant (while importing, mid-run, after a library swallowed it); the
temporaries of a writer that was killed are removed by the next write."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rbs_hsd import interrupt
from rbs_hsd.io import atomic_text_file

EXE = str(Path(sys.executable).with_name("rbs-hsd"))


def _default_sigint():
    # a test runner's worker may run with SIGINT ignored, which exec keeps: the child
    # gets the terminal's default, as a command started from a shell has
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("delay", [0.3, 0.8, 1.4])
def test_ctrl_c_at_any_instant_keeps_the_previous_output(tmp_path, delay):
    """leg move at 0.2 ms over 3 s (a few seconds of work): SIGINT while Python imports
    the stack, while it builds, while it integrates (CasADi's C++ turns a Ctrl-C there
    into a RuntimeError that the step-failure fallback used to take for a failed step).
    Not earlier than 0.3 s: in the interpreter's own start-up (before the console
    script's first line; tens of ms, more on a busy machine that compiles every module
    anew, PYTHONDONTWRITEBYTECODE) Python prints its own KeyboardInterrupt traceback."""
    out = tmp_path / "out.csv"
    out.write_text("previous\n")
    p = subprocess.Popen([EXE, "leg", "move", "--target-stroke", "0.3", "--t-end", "3",
                          "--dt", "2e-4", "-o", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    time.sleep(delay)
    if p.poll() is not None:
        p.communicate()
        pytest.skip(f"the command ended within {delay} s on this machine")
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    lines = [ln for ln in err.splitlines()
             if ln.strip() and not ln.startswith(("rbs-hsd: compiling", "rbs-hsd: building"))]
    if p.returncode == -signal.SIGINT:
        # the signal came before the interpreter had started (a slow exec): the default
        # action ended it, which a shell reports as 130; nothing printed
        assert lines == [], err
    else:
        assert p.returncode == 130, err
        assert lines == ["interrupted"], err
    assert out.read_text() == "previous\n"
    assert not [f.name for f in tmp_path.iterdir() if ".tmp." in f.name]


def test_a_swallowed_ctrl_c_still_keeps_the_previous_file(tmp_path):
    """A library that catches the KeyboardInterrupt (as CasADi's evaluation does) cannot
    make the write replace the file: the recorded interrupt stops it."""
    out = tmp_path / "out.csv"
    out.write_text("previous\n")
    old = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        interrupt.install()
        with pytest.raises(KeyboardInterrupt), atomic_text_file(out) as fh:
            fh.write("new\n")
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.1)
            except KeyboardInterrupt:
                pass                         # swallowed, as a library might
        assert interrupt.interrupted()
    finally:
        signal.signal(signal.SIGINT, old)
        interrupt.install()                  # clear the record for the other tests
    assert out.read_text() == "previous\n"
    assert not [f.name for f in tmp_path.iterdir() if ".tmp." in f.name]


def test_a_killed_writers_temporary_is_removed_by_the_next_write(tmp_path):
    out = tmp_path / "out.csv"
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dead = tmp_path / f".out.csv.{gone}.tmp.abc123"
        running = tmp_path / f".out.csv.{live.pid}.tmp.def456"
        other = tmp_path / f".other.csv.{gone}.tmp.ghi789"
        for f in (dead, running, other):
            f.write_text("partial")
        with atomic_text_file(out) as fh:
            fh.write("new\n")
        assert out.read_text() == "new\n"
        assert not dead.exists()                 # its writer is gone
        assert running.exists() and other.exists()   # a live writer's, another file's
    finally:
        live.kill()
        live.wait()


def test_ctrl_c_stops_the_worker_pool_at_once(tmp_path):
    """A comparison on two worker processes: once the workers run, Ctrl-C (to the whole
    process group, as a terminal sends it) ends the command within seconds, not after the
    jobs the workers hold (this took 100 s), with one line and nothing written."""
    out = tmp_path / "R.csv"
    p = subprocess.Popen([EXE, "control", "robustness", "--no-progress", "-o", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=_default_sigint, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and p.poll() is None:
        kids = subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True, text=True)
        if len(kids.stdout.split()) >= 2:
            break
        time.sleep(0.2)
    assert p.poll() is None, "the comparison ended before it could be interrupted"
    time.sleep(1.0)                            # the workers are in their jobs
    t0 = time.monotonic()
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=120)
    waited = time.monotonic() - t0
    lines = [ln for ln in err.splitlines()
             if ln.strip() and not ln.startswith(("rbs-hsd: compiling", "rbs-hsd: building"))]
    assert p.returncode == 130 and lines == ["interrupted"], err
    assert waited < 10.0, waited
    assert not out.exists()
