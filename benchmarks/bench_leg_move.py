"""Benchmark of ``leg move``: the real-time factor of one leg with its circuit (a script, not a test).

A 6 s move to 0.6 m (default parameters, 7.5 kN, 1 ms steps, full Newton, 2 substeps)
with the interval function on the CasADi VM (the CLI's choice) and compiled to C (the
compile timed apart, once, with an empty cache folder), and the per-step time of each
alone on one state. One process: the figures are one core's.

Run: .venv/bin/python benchmarks/bench_leg_move.py
"""

from __future__ import annotations

import os
import tempfile
import time

import numpy as np

from controllers.leg_move import move_leg
from hydraulics.build_cache import compiled
from hydraulics.circuit_plant import build_circuit_plant, circuit_rest_state
from hydraulics.integrator import interval_function
from hydraulics.model import ModelOptions
from hydraulics.params import HSDParams

T_MOVE = 6.0


def per_step(f, x, n=2000) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        f(x, [0.0, 0.0, 0.0], 7500.0, 7500.0)
    return (time.perf_counter() - t0) / n


def main() -> None:
    for compile_ in (False, True):
        with tempfile.TemporaryDirectory() as cache:
            os.environ["XDG_CACHE_HOME"] = cache
            t0 = time.perf_counter()
            res = move_leg(target_stroke=0.6, t_end=T_MOVE, compile=compile_)
            wall = time.perf_counter() - t0
            t1 = time.perf_counter()
            move_leg(target_stroke=0.6, t_end=T_MOVE, compile=compile_)   # cache warm
            warm = time.perf_counter() - t1
        label = "compiled C" if compile_ else "CasADi VM "
        print(f"{label}: {T_MOVE:g} s move in {wall:.2f} s cold ({T_MOVE / wall:.2f} x real "
              f"time), {warm:.2f} s with the cache ({T_MOVE / warm:.2f} x); locked at "
              f"{res.t_lock_s:.3f} s")
    p = HSDParams().replace(**{"actuator.y_s": 0.3})
    plant = build_circuit_plant(p, ModelOptions(), mass=765.0)
    x = circuit_rest_state(plant, W=7500.0)
    f = interval_function(plant, dt=1e-3, substeps=2, newton=3, full_newton=True)
    with tempfile.TemporaryDirectory() as cache:
        os.environ["XDG_CACHE_HOME"] = cache
        t0 = time.perf_counter()
        g = compiled(f)
        build = time.perf_counter() - t0
    vm, cc = per_step(f, x), per_step(g, x)
    print(f"one 1 ms step: VM {vm * 1e3:.3f} ms, compiled {cc * 1e3:.3f} ms "
          f"(ratio {vm / cc:.2f}); compiling costs {build:.1f} s = {build / (vm - cc):.0f} steps "
          f"of the VM's extra time ({np.ceil(build / (vm - cc)) * 1e-3:.0f} s of simulated time)")


if __name__ == "__main__":
    main()
