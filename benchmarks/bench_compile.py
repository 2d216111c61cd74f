"""Benchmark of the compile flags: gcc time and run time per call, -O2 against the flags
:func:`hydraulics.build_cache.cflags` picks (a script, not a test).

For each of the project's large compiled functions (the one-leg and the platform's
integrator interval, the footed platform's closed-loop step, the MPC's prediction step
on the 34-state platform) the generated C is compiled at -O2 and at the chosen level in
this run, into a temporary folder (the cache is not touched), and each shared object is
called REPEAT times on the plant's rest state. Printed: the source size, both compile
times and their ratio, both median call times and their ratio (chosen / -O2: above 1 is
slower). The chosen level is -O2 for sources up to ``O2_MAX_BYTES``, so the small
functions show the same flags twice (a check of the spread between two compiles).

Run: .venv/bin/python benchmarks/bench_compile.py
"""

from __future__ import annotations

import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from controllers.loop import retry_step
from hydraulics.build_cache import cflags, compiler
from hydraulics.feet import FootParams
from hydraulics.integrator import interval_function, step_sensitivity
from hydraulics.model import build_model
from hydraulics.params import HSDParams
from hydraulics.platform import build_platform_plant
from loads.platform import default_platform

REPEAT = 300


def functions():
    leg = build_model(HSDParams())
    pf = default_platform()
    plat = build_platform_plant(platform=pf)
    footed = build_platform_plant(platform=pf, feet=FootParams())
    yield "one-leg interval", interval_function(leg, dt=1e-3, substeps=2, newton=2,
                                                track_min=True), leg
    yield "platform interval", interval_function(plat, dt=1e-3, substeps=2, newton=2,
                                                 track_min=True), plat
    yield "footed closed-loop step", retry_step(footed, dt=1e-3, substeps=2, newton=2), footed
    yield "platform MPC step", step_sensitivity(footed, newton=2), footed
    yield "one-leg bound's window", _uncompiled_bound_cost(leg), leg


def _uncompiled_bound_cost(leg) -> ca.Function:
    """The bound's cost and gradient over one window, as built before its compile."""
    import controllers.optimal as opt
    from controllers.evaluation import EvalWeights

    saved, opt.compiled = opt.compiled, (lambda f: f)
    try:
        return opt._cost_function(leg, n=int(round(opt.WINDOW / 1e-3)), dt=1e-3,
                                  weights=EvalWeights())
    finally:
        opt.compiled = saved


def _inputs(fun: ca.Function, plant) -> list[np.ndarray]:
    """Each state at its scale (finite pressures, strokes, flows), 2 V, no load."""
    x = np.asarray(plant.state_scale, dtype=float)
    args = [np.full(fun.size_in(i), 2.0 if i == 1 else 0.0) for i in range(fun.n_in())]
    if fun.name().startswith("optimal"):   # (u, x0, F, scale)
        args = [np.full(fun.size_in(0), 2.0), x.reshape(-1, 1), np.full(fun.size_in(2), 8e3),
                np.ones(fun.size_in(3))]
        return args
    args[0] = x.reshape(-1, 1)
    if fun.n_in() == 5:
        args[4] = np.array([[1e-3]])
    return args


def compile_and_time(src: str, name: str, flags: tuple, folder: Path, args) -> tuple[float, float]:
    c = folder / f"{name}.c"
    c.write_text(src)
    so = folder / f"{name}{''.join(flags)}.so"
    t0 = time.perf_counter()
    subprocess.run([compiler(), *flags, "-fPIC", "-shared", str(c), "-o", str(so), "-lm"],
                   check=True, capture_output=True)
    t_cc = time.perf_counter() - t0
    f = ca.external(name, str(so))
    buf, trigger = f.buffer()
    arrs = [np.ascontiguousarray(a, dtype=float).ravel(order="F") for a in args]
    outs = [np.empty(f.nnz_out(i)) for i in range(f.n_out())]
    for i, a in enumerate(arrs):
        buf.set_arg(i, memoryview(a))
    for i, r in enumerate(outs):
        buf.set_res(i, memoryview(r))
    trigger()
    ts = []
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        trigger()
        ts.append(time.perf_counter() - t0)
    return t_cc, statistics.median(ts)


def main() -> None:
    if compiler() is None:
        print("no C compiler: nothing to measure")
        return
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    print(f"{'function':26s} {'C MB':>6s} {'flags':>5s} {'gcc -O2 s':>9s} {'gcc s':>7s} "
          f"{'ratio':>6s} {'call -O2 us':>11s} {'call us':>8s} {'ratio':>6s}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for label, fun, plant in functions():
            cg = ca.CodeGenerator(fun.name() + ".c", {"with_header": False})
            cg.add(fun)
            src = cg.dump()
            args = _inputs(fun, plant)
            chosen = cflags(len(src))
            cc2, call2 = compile_and_time(src, fun.name(), ("-O2",), folder, args)
            cc, call = compile_and_time(src, fun.name(), chosen, folder, args)
            print(f"{label:26s} {len(src) / 1e6:6.2f} {chosen[0]:>5s} {cc2:9.1f} {cc:7.1f} "
                  f"{cc / cc2:6.2f} {call2 * 1e6:11.1f} {call * 1e6:8.1f} {call / call2:6.2f}")


if __name__ == "__main__":
    main()
