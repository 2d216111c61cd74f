"""Benchmark of the compile flags: gcc time and run time per call, -O2 against the flags
:func:`hydraulics.build_cache.cflags` picks (a script, not a test).

For each of the project's large compiled functions (the one-leg and the platform's
integrator interval, the footed platform's closed-loop step, the MPC's prediction step
on the 34-state platform, the bound's window) the generated C is compiled at -O2 and at the chosen level in
this run, into a temporary folder (the cache is not touched), and each shared object is
called REPEAT times on the plant's rest state. Printed: the source size, both compile
times and their ratio, both median call times and their ratio (chosen / -O2: above 1 is
slower). The chosen level is -O2 for sources up to ``O2_MAX_BYTES``, so the small
functions show the same flags twice (a check of the spread between two compiles).
Then the bound's window (cost and gradient, :mod:`controllers.optimal`) compiled whole,
as it was built before, against the symbolic window around the step compiled with its
adjoint, as it is built now: gcc times and the call-time ratio (now / whole).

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
from hydraulics.model import ModelOptions, build_model
from hydraulics.params import HSDParams
from hydraulics.platform import build_platform_plant
from machine.platform import default_platform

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


def _uncompiled_bound_cost(plant, *, n: int = int(round(5.0 / 1e-3))) -> ca.Function:
    """The bound's cost and gradient over one window on the symbolic step (no external):
    the function the bound compiled whole, one per window length, before its step was
    compiled alone with its adjoint."""
    import controllers.optimal as opt
    from controllers.evaluation import EvalWeights

    saved, opt.compiled = opt.compiled, (lambda f, reverse=False: f)
    try:
        plant.cache.pop(("optimal_step", 1e-3), None)
        if plant.nu == 1:
            return opt._cost_function(plant, n=n, dt=1e-3, weights=EvalWeights())
        return opt._platform_cost_function(plant, n=n, dt=1e-3)
    finally:
        opt.compiled = saved
        plant.cache.pop(("optimal_step", 1e-3), None)
        plant.cache.pop(("optimal_cost", n, 1e-3), None)
        plant.cache.pop(("optimal_platform_cost", n, 1e-3), None)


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


def compile_and_time(src: str, name: str, flags: tuple, folder: Path, args,
                     repeat: int = REPEAT) -> tuple[float, float]:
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
    for _ in range(repeat):
        t0 = time.perf_counter()
        trigger()
        ts.append(time.perf_counter() - t0)
    return t_cc, statistics.median(ts)


def bound_windows():
    """(label, plant, n): the bound's windows measured by :func:`bound_window_ratio`."""
    pf = default_platform()
    footed = build_platform_plant(platform=pf, feet=FootParams())
    yield "one-leg bound, 2 s window", build_model(HSDParams(), ModelOptions(valve_lag=True)), 2000
    yield "footed platform bound, 1.5 s", footed, 1500


def bound_window_ratio(folder: Path, repeat: int = 5) -> None:
    """The bound's cost and gradient per call: the whole window compiled (as before, one
    compile per window length) against the symbolic window around the step compiled with
    its adjoint (now, one compile per plant); gcc time of each (at the flags
    :func:`hydraulics.build_cache.cflags` picks for it) and the call-time ratio."""
    import controllers.optimal as opt
    from controllers.evaluation import EvalWeights

    print(f"\n{'bound window':30s} {'gcc whole s':>11s} {'gcc step s':>10s} "
          f"{'call whole ms':>13s} {'call now ms':>11s} {'now/whole':>9s}")
    os.environ["XDG_CACHE_HOME"] = str(folder)   # the step's shared object, not the cache's
    for label, plant, n in bound_windows():
        whole = _uncompiled_bound_cost(plant, n=n)
        cg = ca.CodeGenerator(whole.name() + ".c", {"with_header": False})
        cg.add(whole)
        args = _inputs(whole, plant)
        src = cg.dump()
        cc_whole, call_whole = compile_and_time(src, whole.name(), cflags(len(src)), folder,
                                                args, repeat)
        step = opt.interval_function(plant, dt=1e-3, substeps=2, newton=2)
        ins = [ca.MX.sym(step.name_in(i), step.sparsity_in(i)) for i in range(step.n_in())]
        wrapped = ca.Function("optimal_step", ins, step(*ins))
        cg = ca.CodeGenerator("optimal_step.c", {"with_header": False})
        cg.add(wrapped)
        cg.add(wrapped.reverse(1))
        src = cg.dump()
        cc_step, _ = compile_and_time(src, "optimal_step", cflags(len(src)), folder,
                                      [np.zeros(wrapped.size_in(i)) for i in range(4)], 1)
        now = (opt._cost_function(plant, n=n, dt=1e-3, weights=EvalWeights()) if plant.nu == 1
               else opt._platform_cost_function(plant, n=n, dt=1e-3))
        now(*args)
        ts = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            now(*args)
            ts.append(time.perf_counter() - t0)
        call_now = statistics.median(ts)
        print(f"{label:30s} {cc_whole:11.1f} {cc_step:10.1f} {call_whole * 1e3:13.1f} "
              f"{call_now * 1e3:11.1f} {call_now / call_whole:9.2f}")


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
        bound_window_ratio(folder)


if __name__ == "__main__":
    main()
