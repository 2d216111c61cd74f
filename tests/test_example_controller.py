"""examples/custom_controller.py: a user-code controller through the public driver gives
the delta_p that ``rbs-hsd simulate --damper passive`` writes into its sidecar."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXE = str(Path(sys.executable).with_name("rbs-hsd"))


@pytest.mark.parametrize("u", ["2", "0.5"])
def test_custom_controller_example_matches_simulate(tmp_path, u):
    prof = tmp_path / "pulse.csv"
    subprocess.run([EXE, "profile", "pulse", "-o", str(prof)], check=True, capture_output=True)
    sim = tmp_path / "sim.csv"
    subprocess.run([EXE, "simulate", "--profile", str(prof), "--damper", "passive", "--u", u,
                    "-o", str(sim)], check=True, capture_output=True)
    ref = json.loads((tmp_path / "sim.csv.json").read_text())["metrics"]["delta_p"]
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "custom_controller.py"),
                          "--u", u, "--profile", str(prof)], check=True, capture_output=True,
                         text=True).stdout.strip().splitlines()
    assert out[-1].startswith("delta_p=")
    got = float(out[-1].split("=", 1)[1])
    assert got == pytest.approx(ref, rel=1e-6)
    assert ref > 1e-3  # a real pressure rise, not a rest


def test_custom_controller_example_refuses_a_bad_command():
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "custom_controller.py"),
                        "--u", "12"], capture_output=True, text=True)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "12" in r.stderr
