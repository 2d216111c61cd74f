"""Benchmark of the hydraulic simulator (a script, not a test).

1. A 10 s shock scenario (five 1 kN pulses) at 1 kHz output, at u = 5 V and 1 V:
   simulated seconds per wall second of

   * ``simulate()`` with its defaults (SDIRK3, 2 substeps, compiled), for the
     integration alone (``solver_wall_s``) and for the whole call (profile, rest state,
     integration, outputs, metrics);
   * the previous driver in the same run, as a baseline (dense symbolic inverse in the
     Newton solve, one ``mapaccum`` built over the whole horizon on every run, DM
     conversions, ``outputs.map`` built per run);
   * scipy ``solve_ivp`` BDF on the same equations (scaled states, rtol = atol = 1e-6),
     with the largest p_A difference to ours.

   Each timing is the median of ``REPEAT`` runs. The machine may be shared: the load
   average is printed, and the whole call is also timed in process CPU time
   (``time.process_time``), which contention inflates far less than wall time.
2. A 200-run sweep over shock force x valve command on both cores (multiprocessing),
   against the same runs' serial cost measured in this process.

Targets: >= 20x faster than solve_ivp and >= 500x real time per run.
Run: .venv/bin/python benchmarks/bench_hydraulics.py
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time

import numpy as np

from hydraulics.build_cache import compiled
from hydraulics.integrator import interval_function
from hydraulics.model import build_model, equilibrium
from hydraulics.simulate import compute_metrics, simulate, simulate_scipy, time_grid
from loads import profiles

T_END = 10.0
REPEAT = 7


def scenario(F: float = 1000.0):
    return profiles.pulse_train(amplitude=F, start=0.5, duration=0.2, period=2.0, count=5,
                                t_end=T_END)


def previous_driver(model, prof, u: float) -> tuple[np.ndarray, float, float]:
    """The simulate() path before the speed-up: (x, integration wall s, total wall s)."""
    t_all = time.perf_counter()
    t = time_grid(prof.t, dt=1e-3, t_end=None)
    F_L = np.interp(t, prof.t, prof.F_L)
    uu = np.full(t.shape, u)
    x0 = equilibrium(model, W=float(F_L[0]), u=u)
    key = ("bench_previous", 1e-3)
    if key not in model.cache:
        model.cache[key] = compiled(interval_function(model, dt=1e-3, substeps=2, newton=2,
                                                      linsolve="inv"))
    sim = model.cache[key].mapaccum("hsd_horizon", t.size - 1)
    t_int = time.perf_counter()
    X, C = sim(x0, uu[:-1].reshape(1, -1), F_L[:-1].reshape(1, -1), F_L[1:].reshape(1, -1))
    wall = time.perf_counter() - t_int
    x = np.vstack([x0, np.asarray(X, dtype=float).T])
    np.asarray(C, dtype=float)
    outs = np.asarray(model.outputs.map(t.size)(x.T, uu.reshape(1, -1), F_L.reshape(1, -1)),
                      dtype=float).T
    compute_metrics(model, t, x, outs, F_L)
    return x, wall, time.perf_counter() - t_all


def _one(args):
    F, u = args
    r = simulate(profile=scenario(F), u=u, compile=True)
    return r.metrics.delta_p, r.solver_wall_s


def main() -> None:
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
          f"median of {REPEAT} runs")
    model = build_model()
    prof = scenario()
    print(f"{'u [V]':>5} {'ours: integr.':>14} {'ours: call':>11} {'call (CPU)':>11} "
          f"{'previous':>9} {'call gain':>9} {'BDF':>6} {'vs BDF':>7} {'max|dpA| [Pa]':>14}"
          "   (simulated s per wall s; CPU: per CPU s)")
    for u in (5.0, 1.0):
        r = simulate(model, profile=prof, u=u, compile=True)  # build + compile once (cached)
        previous_driver(model, prof, u)
        integ, call, cpu, prev = [], [], [], []
        for _ in range(REPEAT):
            c0, t0 = time.process_time(), time.perf_counter()
            r = simulate(model, profile=prof, u=u, compile=True)
            call.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            integ.append(r.solver_wall_s)
            x_prev, _, total_prev = previous_driver(model, prof, u)
            prev.append(total_prev)
        assert np.abs(x_prev - r.x).max(axis=0).max() <= 1e-6 * model.state_scale.max()
        ref = simulate_scipy(model, profile=prof, u=u, method="BDF", rtol=1e-6, atol=1e-6)
        err = np.abs(r.x[:, 2] - ref["x"][:, 2]).max()
        mi, mc, mcpu, mp_ = (float(np.median(a)) for a in (integ, call, cpu, prev))
        print(f"{u:5.1f} {T_END / mi:14.0f} {T_END / mc:11.0f} {T_END / mcpu:11.0f} "
              f"{T_END / mp_:9.0f} "
              f"{mp_ / mc:8.2f}x {T_END / ref['wall_s']:6.1f} {ref['wall_s'] / mc:6.0f}x "
              f"{err:14.1f}")
    grid = [(F, u) for F in np.linspace(250.0, 5000.0, 20) for u in np.linspace(1.0, 10.0, 10)]
    # serial cost per run on a subset that cycles through every command and force
    # (the large shocks at low commands need the fallback and cost several times more)
    subset = grid[::7]
    t0 = time.perf_counter()
    for args in subset:
        _one(args)
    per_run = (time.perf_counter() - t0) / len(subset)
    workers = min(2, os.cpu_count() or 1)
    t0 = time.perf_counter()
    with mp.get_context("fork").Pool(workers) as pool:
        out = pool.map(_one, grid, chunksize=10)
    wall = time.perf_counter() - t0
    solver = sum(w for _, w in out)
    print(f"sweep: {len(grid)} runs x {T_END:g} s on {workers} processes in {wall:.2f} s wall "
          f"({len(grid) * T_END / wall:.0f} simulated s per wall s overall; integration alone "
          f"{len(grid) * T_END / solver:.0f}x real time per run); serial cost "
          f"{per_run * 1e3:.1f} ms/run -> parallel speed-up {len(grid) * per_run / wall:.2f}x "
          f"on {workers} cores")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    print("targets: vs BDF >= 20x, ours >= 500 sim-s/s per run (integration and whole call)")


if __name__ == "__main__":
    main()
