"""A sweep killed hard (SIGKILL) resumes without losing or duplicating a finished row."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from rbs_hsd.cli import main

EXE = str(Path(sys.executable).with_name("rbs-hsd"))
GRID = ["--grid", "u=" + ",".join(f"{0.5 + 0.25 * k:g}" for k in range(32)),
        "--set", "t_end=0.3", "--executor", "serial", "--no-progress"]


def _journal_rows(path: Path) -> int:
    return max(0, len(path.read_text().splitlines()) - 1) if path.exists() else 0


def _start(out):
    return subprocess.Popen([EXE, "sweep", *GRID, "-o", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _kill_after(p, journal, rows):
    deadline = time.monotonic() + 120
    while _journal_rows(journal) < rows and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.02)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()


def test_sigkill_mid_sweep_then_resume(tmp_path):
    from rbs_hsd.sweep.engine import _read_journal

    out = tmp_path / "s.csv"
    journal = tmp_path / "s.csv.partial.jsonl"
    _kill_after(_start(out), journal, 4)
    done_before = _journal_rows(journal)
    assert 4 <= done_before < 32, f"kill came at {done_before} rows"
    assert not out.exists()
    # a row torn by a kill in the middle of its write: half a JSON record, no newline
    with journal.open("a") as fh:
        fh.write('{"point": 31, "run_id": "to')
    # resume, and kill again once it has appended rows after the torn one
    _kill_after(_start(out), journal, done_before + 3)
    run_text = json.loads(journal.read_text().splitlines()[0])["run"]
    rows = _read_journal(journal, run_text)  # every line but a torn last one parses
    assert len(rows) >= done_before + 2
    assert main(["sweep", *GRID, "-o", str(out)]) == 0
    resumed = pd.read_csv(out)
    ref = tmp_path / "ref.csv"
    assert main(["sweep", *GRID, "-o", str(ref)]) == 0
    fresh = pd.read_csv(ref)
    assert len(resumed) == 32 and resumed["point"].is_unique
    cols = [c for c in fresh.columns if c != "error"]
    pd.testing.assert_frame_equal(resumed[cols].sort_values("point").reset_index(drop=True),
                                  fresh[cols].sort_values("point").reset_index(drop=True))
    assert not journal.exists()
