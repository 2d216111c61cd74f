"""Before/after check of a refactoring that must not change behaviour.

Runs the same set of commands (the demo, ``lqg compare`` in a fast setting, ``simulate``
on the default pulse, ``platform simulate`` on the e-stop with the rod side locked and to
tank, ``level`` on an uneven ground, ``leg move`` to a stroke with the rod side locked and
to tank, ``level --then-cycle``, ``leg move`` at a retracting command with the
damping valve open) and either records their tables into a folder or compares them
with a recorded folder:

    python benchmarks/before_after.py record DIR     # on the old code
    python benchmarks/before_after.py compare DIR    # on the new code

The comparison prints, per file and numeric column, the largest relative difference
(summary tables: |new - old| / |old| per entry; time series: |new - old| / max |old|
of the column) and, for time metrics (``settling*``), the largest absolute difference in output
samples (1 ms). Target: 1e-6 relative, time metrics within one sample. Wall-clock columns
(``step_time*``, ``wall*``: measured compute times) are not compared. It is a
check to run by hand around a change, not a test.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

EXE = str(Path(sys.executable).with_name("rbs-hsd"))
DT = 1e-3
#: Columns that are wall-clock measurements, not results: not compared.
WALL_CLOCK = ("step_time", "wall")

RUNS = {
    "demo": ["demo", "-q", "-o", "{out}/demo"],
    "pulse": ["profile", "pulse", "-o", "{out}/pulse.csv"],
    "simulate": ["simulate", "--profile", "{out}/pulse.csv", "-o", "{out}/sim.csv"],
    "simulate_u2": ["simulate", "--profile", "{out}/pulse.csv", "--u", "2", "-o",
                    "{out}/sim_u2.csv"],
    # --u0 pinned at 0.5 V, the default of lqg simulate before it became 1 V (one default
    # for design and simulate): the check is of the code, not of the defaults
    "lqg_simulate": ["lqg", "simulate", "--profile", "{out}/pulse.csv", "--u0", "0.5", "-o",
                     "{out}/lqg_sim.csv"],
    "compare": ["lqg", "compare", "--forces", "250", "1000", "5000", "--grid-step", "1",
                "--no-progress", "-o", "{out}/compare.csv"],
    "platform_estop": ["platform", "simulate", "--scenario", "estop", "-o",
                       "{out}/platform_estop.csv"],
    "platform_estop_tank": ["platform", "simulate", "--scenario", "estop", "--rod-side", "tank",
                            "-o", "{out}/platform_estop_tank.csv"],
    "level": ["level", "--ground", "0", "0.03", "-0.02", "0", "-o", "{out}/level.csv"],
    "leg_move": ["leg", "move", "--target-stroke", "0.3", "-o", "{out}/leg_move.csv"],
    "leg_move_tank": ["leg", "move", "--target-stroke", "0.3", "--rod-side", "tank", "-o",
                      "{out}/leg_move_tank.csv"],
    "level_cycle": ["level", "--ground", "0", "0.03", "-0.02", "0", "--then-cycle", "-o",
                    "{out}/level_cycle.csv"],
    "leg_move_command": ["leg", "move", "--command", "-1.5", "--start-stroke", "0.6",
                         "--damper-while-moving", "open", "--t-end", "3", "-o",
                         "{out}/leg_move_command.csv"],
}
TABLES = ["demo/summary.csv", "demo/compare.csv", "demo/sim_none.csv", "demo/sim_passive.csv",
          "demo/sim_lqg.csv", "sim.csv", "sim_u2.csv", "lqg_sim.csv", "compare.csv",
          "platform_estop.csv", "platform_estop_tank.csv", "level.csv", "leg_move.csv",
          "leg_move_tank.csv", "level_cycle.csv", "leg_move_command.csv"]
ELEMENTWISE = {"summary.csv", "compare.csv"}
SIDECARS = ["sim.csv.json", "sim_u2.csv.json", "lqg_sim.csv.json", "level.csv.json",
            "level_cycle.csv.json", "leg_move.csv.json", "leg_move_tank.csv.json",
            "leg_move_command.csv.json"]
#: Top-level sidecar keys of the runs that keep their scalars there (leveling, leg move).
TOP_LEVEL = ("leveling_time_s", "final_tilt_arcmin", "final_height_m", "twist_N",
             "min_foot_force_N", "max_tilt_deg", "relevel_events", "t_contact_s",
             "t_liftoff_s", "t_locked_s", "t_verified_s", "relocks", "damper_open_s",
             "end_tilt_arcmin", "t_lock_s", "damper_jump_m")


def run_all(out: Path) -> None:
    for name, argv in RUNS.items():
        cmd = [EXE] + [a.format(out=out) for a in argv]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"{name} failed ({r.returncode}): {r.stderr.strip()}")


def _metrics(sidecar: Path) -> dict:
    meta = json.loads(sidecar.read_text())
    found = dict(meta.get("metrics") or {})
    found.update({k: meta[k] for k in TOP_LEVEL if k in meta})
    return {k: v for k, v in found.items() if isinstance(v, (int, float))
            and not isinstance(v, bool)}


def compare(old: Path, new: Path) -> int:
    worst = 0.0
    worst_t = 0.0
    for rel in TABLES:
        a, b = pd.read_csv(old / rel), pd.read_csv(new / rel)
        if list(a.columns) != list(b.columns) or len(a) != len(b):
            print(f"{rel}: columns/rows differ: {list(a.columns)} x {len(a)} vs "
                  f"{list(b.columns)} x {len(b)}")
            worst = np.inf
            continue
        for c in a.columns:
            if not pd.api.types.is_numeric_dtype(a[c]):
                if not (a[c].astype(str) == b[c].astype(str)).all():
                    print(f"{rel}:{c}: text differs")
                    worst = np.inf
                continue
            x, y = a[c].to_numpy(float), b[c].to_numpy(float)
            both_nan = np.isnan(x) & np.isnan(y)
            if (np.isnan(x) != np.isnan(y)).any():
                print(f"{rel}:{c}: NaN pattern differs")
                worst = np.inf
                continue
            x, y = x[~both_nan], y[~both_nan]
            if x.size == 0:
                continue
            if c.startswith(WALL_CLOCK):
                continue   # measured compute times differ from run to run
            if c.startswith("settling"):
                d = float(np.max(np.abs(x - y)))
                worst_t = max(worst_t, d)
                print(f"{rel}:{c}: max |diff| {d:.3g} s ({d / DT:.2f} samples)")
                continue
            if Path(rel).name in ELEMENTWISE:
                # summary tables: every entry relative to itself
                floor = 1e-9 * max(float(np.max(np.abs(x))), 1e-300)
                d = float(np.max(np.abs(x - y) / np.maximum(np.abs(x), floor)))
            else:
                # time series: relative to the column's largest magnitude (a state that
                # crosses zero has no meaningful entry-wise relative difference)
                d = float(np.max(np.abs(x - y)) / max(float(np.max(np.abs(x))), 1e-300))
            worst = max(worst, d)
            if d > 1e-12:
                print(f"{rel}:{c}: max rel diff {d:.3g}")
    for rel in SIDECARS:
        ma, mb = _metrics(old / rel), _metrics(new / rel)
        for k in sorted(set(ma) | set(mb)):
            if k not in ma or k not in mb:
                print(f"{rel}: metric {k} only in {'old' if k in ma else 'new'}")
                continue
            if k.startswith("settling"):
                d = abs(ma[k] - mb[k])
                worst_t = max(worst_t, d)
                continue
            d = abs(ma[k] - mb[k]) / max(abs(ma[k]), 1e-300)
            worst = max(worst, d)
            if d > 1e-12:
                print(f"{rel}: metric {k} rel diff {d:.3g}")
    print(f"largest relative difference {worst:.3g} (target 1e-6); largest time-metric "
          f"difference {worst_t:.3g} s = {worst_t / DT:.2f} samples (target <= 1)")
    return 0 if (worst <= 1e-6 and worst_t <= DT * (1 + 1e-9)) else 1


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("record", "compare"):
        print(__doc__)
        return 2
    mode, folder = argv[0], Path(argv[1])
    if mode == "record":
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        run_all(folder)
        print(f"recorded into {folder}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        run_all(Path(tmp))
        return compare(folder, Path(tmp))


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
