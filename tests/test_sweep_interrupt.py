"""Ctrl-C during a Dask sweep: one line "interrupted", exit 130, no worker tracebacks."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

EXE = str(Path(sys.executable).with_name("rbs-hsd"))


def _default_sigint():
    # a test runner's worker may run with SIGINT ignored, and an ignored signal stays
    # ignored across exec (Python then installs no KeyboardInterrupt handler): the child
    # gets the terminal's default, as a sweep started from a shell has (two CI runs
    # failed with exit 0 and no output: the signal never reached the sweep)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.xdist_group("dask")  # one Dask cluster at a time: two contend for port 8787
@pytest.mark.slow
def test_ctrl_c_during_a_dask_sweep(tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "dk.csv"
    journal = tmp_path / "dk.csv.partial.jsonl"
    grid = ",".join(f"{0.5 + 0.01 * k:g}" for k in range(400))
    # Ctrl-C in a terminal sends SIGINT to the whole foreground process group
    p = subprocess.Popen([EXE, "sweep", "--executor", "dask", "--workers", "2", "--grid",
                          f"u={grid}", "--set", "t_end=0.5", "--no-progress", "-o", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True, preexec_fn=_default_sigint)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and p.poll() is None:
        if journal.exists() and len(journal.read_text().splitlines()) > 3:
            break
        time.sleep(0.1)
    assert p.poll() is None, "the sweep ended before it could be interrupted"
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines == ["interrupted"], err
    assert not out.exists() and journal.exists()  # the finished rows are kept for a resume
