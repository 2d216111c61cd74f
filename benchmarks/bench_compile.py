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
Then the bound's window (cost and gradient, :mod:`controllers.optimal`) in its two forms:
compiled whole, and around the step compiled with its adjoint: build-and-compile times
and the call-time ratio (step / whole), the calls interleaved.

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
    yield "one-leg bound's window", _bound_cost(leg), leg


def _bound_cost(plant, *, n: int = int(round(5.0 / 1e-3)), whole: bool = True,
                compile_: bool = False) -> ca.Function:
    """The bound's cost and gradient over one window: ``whole`` on the symbolic step (the
    form small plants compile whole, one per window length), else around the step
    compiled with its adjoint (the form of large plants); ``compile_`` as the bound does."""
    import controllers.optimal as opt

    saved = opt.compiled, opt.WHOLE_WINDOW_MAX_STATES
    if not compile_:
        opt.compiled = lambda f, reverse=False: saved[0](f, reverse=True) if reverse else f
    opt.WHOLE_WINDOW_MAX_STATES = 10**9 if whole else -1
    keys = (("optimal_cost", n, 1e-3),)
    try:
        for k in keys:   # a cost built before in the other form is not this one
            plant.cache.pop(k, None)
        return opt._cost_function(plant, n=n, dt=1e-3)
    finally:
        opt.compiled, opt.WHOLE_WINDOW_MAX_STATES = saved
        for k in keys:
            plant.cache.pop(k, None)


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


def bound_window_ratio(folder: Path, repeat: int = 15) -> None:
    """The bound's cost and gradient per call, both forms (:mod:`controllers.optimal`,
    ``WHOLE_WINDOW_MAX_STATES``): the whole window compiled (one compile per window
    length) against the window around the step compiled with its adjoint (one compile
    per plant); gcc time of each (at the flags :func:`hydraulics.build_cache.cflags`
    picks) and the call-time ratio, the calls interleaved."""
    print(f"\n{'bound window':30s} {'build whole s':>13s} {'build step s':>12s} "
          f"{'call whole ms':>13s} {'call step ms':>12s} {'step/whole':>10s}")
    os.environ["XDG_CACHE_HOME"] = str(folder)   # the compiled functions, not the cache's
    for label, plant, n in bound_windows():
        plant.cache.pop(("optimal_step", 1e-3), None)
        t0 = time.perf_counter()
        whole = _bound_cost(plant, n=n, whole=True, compile_=True)
        cc_whole = time.perf_counter() - t0
        t0 = time.perf_counter()
        around = _bound_cost(plant, n=n, whole=False, compile_=True)
        cc_step = time.perf_counter() - t0
        args = _inputs(whole, plant)
        around(*args)
        whole(*args)
        t_step, t_whole = [], []
        for _ in range(repeat):   # interleaved: the machine's drift hits both alike
            for fun, ts in ((around, t_step), (whole, t_whole)):
                t0 = time.perf_counter()
                fun(*args)
                ts.append(time.perf_counter() - t0)
        call_step, call_whole = statistics.median(t_step), statistics.median(t_whole)
        print(f"{label:30s} {cc_whole:13.1f} {cc_step:12.1f} {call_whole * 1e3:13.1f} "
              f"{call_step * 1e3:12.1f} {call_step / call_whole:10.2f}")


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
