"""Benchmark of the hydraulic simulator (a script, not a test).

1. A 10 s shock scenario (1 kN pulses) at 1 kHz output: simulated seconds per wall
   second for the CasADi SDIRK3 integrator (compiled) and for scipy solve_ivp BDF on
   the same equations (scaled states, rtol = atol = 1e-6), at u = 5 V and 1 V, and the
   largest p_A difference between the two.
2. A 200-run sweep over shock force x valve command using both cores (multiprocessing).

Targets (issue 3): >= 20x faster than solve_ivp and >= 500x real time per run.
Run: .venv/bin/python benchmarks/bench_hydraulics.py
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time

import numpy as np

from hydraulics.model import build_model
from hydraulics.simulate import simulate, simulate_scipy
from loads import profiles

T_END = 10.0


def scenario(F: float = 1000.0):
    return profiles.pulse_train(amplitude=F, start=0.5, duration=0.2, period=2.0, count=5,
                                t_end=T_END)


def _one(args):
    F, u = args
    r = simulate(profile=scenario(F), u=u)
    return r.metrics.delta_p, r.solver_wall_s


def main() -> None:
    model = build_model()
    prof = scenario()
    print(f"{'u [V]':>6} {'ours sim-s/s':>14} {'BDF sim-s/s':>12} {'speed-up':>9} {'max|dpA| [Pa]':>14}")
    for u in (5.0, 1.0):
        simulate(model, profile=prof, u=u)  # build + compile once (cached)
        walls = [simulate(model, profile=prof, u=u).solver_wall_s for _ in range(5)]
        ours = min(walls)
        r = simulate(model, profile=prof, u=u)
        ref = simulate_scipy(model, profile=prof, u=u, method="BDF", rtol=1e-6, atol=1e-6)
        err = np.abs(r.x[:, 2] - ref["x"][:, 2]).max()
        print(f"{u:6.1f} {T_END / ours:14.0f} {T_END / ref['wall_s']:12.1f} "
              f"{ref['wall_s'] / ours:9.0f} {err:14.1f}")
    grid = [(F, u) for F in np.linspace(250.0, 5000.0, 20) for u in np.linspace(1.0, 10.0, 10)]
    workers = min(2, os.cpu_count() or 1)
    t0 = time.perf_counter()
    with mp.get_context("fork").Pool(workers) as pool:
        out = pool.map(_one, grid, chunksize=10)
    wall = time.perf_counter() - t0
    solver = sum(w for _, w in out)
    print(f"sweep: {len(grid)} runs x {T_END:g} s on {workers} processes in {wall:.1f} s wall "
          f"({len(grid) * T_END / wall:.0f} simulated s per wall s overall; "
          f"integration alone {len(grid) * T_END / solver:.0f}x real time per run)")
    print("targets: speed-up >= 20, ours >= 500 sim-s/s per run")


if __name__ == "__main__":
    main()
