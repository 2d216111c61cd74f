"""Benchmark: runs per second of a sweep, serial vs all cores (a benchmark, not a test).

A seeded random sweep of the passive-damper shock run (short horizon, ~10-20 ms a
run) over valve command, shock force and moving mass, run once serially and once on a
local process pool with one worker per usable core. Prints runs/s of both, their ratio
and the number of physical cores (target: >= 1.7x on 2 cores). The process pool's
start-up (forkserver, importing CasADi in each worker) is included, as a user pays it.
The two tables are also checked to be identical.

    .venv/bin/python benchmarks/bench_sweep.py            # 1000 runs
    .venv/bin/python benchmarks/bench_sweep.py --runs 200 # shorter
"""

from __future__ import annotations

import argparse
import functools
import time
from pathlib import Path

import pandas as pd

from rbs_hsd.sweep import ParameterSpace, physical_cores, run_sweep, usable_cores
from rbs_hsd.sweep.runs import passive_shock_run


def with_horizon(point: dict, *, t_end: float) -> dict:
    """passive_shock_run on a shortened horizon (top-level, so worker processes can load it)."""
    return passive_shock_run({**point, "t_end": t_end})


def load_average() -> str:
    """1-minute load average from /proc/loadavg ("n/a" elsewhere): other processes on the
    machine take cores from the parallel run, and the ratio means little when it is high."""
    try:
        return Path("/proc/loadavg").read_text().split()[0]
    except OSError:
        return "n/a"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000, help="number of sweep points (default 1000)")
    ap.add_argument("--t-end", type=float, default=0.5,
                    help="simulated horizon per run, s (default 0.5)")
    ap.add_argument("--workers", type=int, default=None,
                    help="worker processes (default: all usable cores)")
    args = ap.parse_args(argv)

    space = ParameterSpace.random(args.runs, 2024, u=(1.0, 10.0), F=(200.0, 2000.0),
                                  m=(300.0, 1500.0))
    run = functools.partial(with_horizon, t_end=args.t_end)
    workers = args.workers or usable_cores()

    load_before = load_average()
    t0 = time.perf_counter()
    serial = run_sweep(run=run, space=space, executor="serial", progress=False)
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    parallel = run_sweep(run=run, space=space, executor="processes", n_workers=workers,
                         progress=False)
    t_par = time.perf_counter() - t0
    pd.testing.assert_frame_equal(serial, parallel, check_exact=True)

    n = len(space)
    print(f"sweep of {n} passive shock runs (horizon {args.t_end} s), "
          f"{physical_cores()} physical cores, {usable_cores()} usable CPUs, {workers} workers")
    print(f"  serial     : {n / t_serial:8.1f} runs/s ({1e3 * t_serial / n:.1f} ms/run)")
    print(f"  processes  : {n / t_par:8.1f} runs/s")
    print(f"  speed-up   : {t_serial / t_par:.2f}x on {workers} workers "
          f"(target >= 1.7x on 2 cores); rows identical")
    print(f"  load average before/after: {load_before}/{load_average()} "
          f"(well above 1 means other processes shared the cores)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
