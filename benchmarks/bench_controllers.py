"""Benchmark of the closed-loop driver's two controller paths (a script, not a test).

The same proportional valve law on the measured pressure, u = clip(3 V + k (p_A - p0)),
written once as a CasADi controller (run inside the compiled horizon) and once as a
Python controller (called once per sample between compiled plant steps), on the
one-leg plant with the spool lag over a 10 s pulse train at T_p = 1 ms, and a fixed
command through both paths next to ``simulate`` (the open loop). Printed: real-time
factors (simulated s per wall s, median of REPEAT runs) and the ratio of each path to
the CasADi path in the same run; the Python path's per-sample controller call time.

Run: .venv/bin/python benchmarks/bench_controllers.py
"""

from __future__ import annotations

import os
import time
from typing import ClassVar

import casadi as ca
import numpy as np

from controllers.base import CasadiController, ControllerStep, PythonController
from controllers.fixed import FixedCommand
from controllers.loop import plant_for, run_closed_loop
from hydraulics.model import equilibrium
from hydraulics.simulate import simulate
from loads import profiles

T_END = 10.0
REPEAT = 5


class PGainCasadi(CasadiController):
    name, Tp, measurements, preview = "pgain_ca", 1e-3, ("pA",), 0
    plant_options: ClassVar[dict] = {"valve_lag": True}

    def __init__(self, p0):
        self.p0 = p0

    def structure_key(self):
        return ("pgain",)

    def casadi_step(self, plant, x0):
        y, n, z, pv, P = (ca.SX.sym(s, k) for s, k in
                          (("y", 1), ("n", 1), ("z", 1), ("pv", 1), ("P", 1)))
        u = ca.fmin(ca.fmax(3.0 + 4e-6 * (y + n - P), 0.0), 10.0)
        f = ca.Function("pgain", [y, n, z, pv, P], [u, z, ca.SX(0, 1)])
        return ControllerStep(function=f, parameters=np.array([self.p0]), z0=np.zeros(1))


class PGainPython(PythonController):
    name, Tp, measurements, preview = "pgain_py", 1e-3, ("pA",), 0
    plant_options: ClassVar[dict] = {"valve_lag": True}

    def __init__(self, p0):
        self.p0 = p0

    def step(self, k, t, y_m, preview):
        return min(max(3.0 + 4e-6 * (y_m[0] - self.p0), 0.0), 10.0)


class HoldPython(PythonController):
    name, Tp, measurements, preview = "hold_py", 1e-3, (), 0
    plant_options: ClassVar[dict] = {}

    def __init__(self, u):
        self.u = u

    def step(self, k, t, y_m, preview):
        return self.u


def timed(fn):
    walls = []
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls)), out


def main() -> None:
    prof = profiles.pulse_train(amplitude=1000.0, start=0.1, duration=0.2, period=0.5,
                                count=int(T_END / 0.5) + 1, t_end=T_END)
    p0 = float(equilibrium(plant_for(PGainCasadi(0.0)), W=prof.W)[2])
    print(f"load average at start {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
          f"{T_END:g} s at T_p = 1 ms, median of {REPEAT}")
    cs, py = PGainCasadi(p0), PGainPython(p0)
    plant = plant_for(cs)
    run_closed_loop(cs, plant=plant, profile=prof, noise=False, u0=3.0, compile=True)  # compile, warm up
    run_closed_loop(py, plant=plant, profile=prof, noise=False, u0=3.0, compile=True)
    w_cs, a = timed(lambda: run_closed_loop(cs, plant=plant, profile=prof, noise=False, u0=3.0, compile=True))
    w_py, b = timed(lambda: run_closed_loop(py, plant=plant, profile=prof, noise=False, u0=3.0, compile=True))
    dev = float(np.abs(a.u - b.u).max())
    print("proportional law on p_A (valve-lag plant):")
    print(f"  CasADi path : {T_END / w_cs:7.0f}x real time ({w_cs * 1e3:.1f} ms)")
    print(f"  Python path : {T_END / w_py:7.0f}x real time ({w_py * 1e3:.1f} ms) -> "
          f"{w_py / w_cs:.1f}x the CasADi path's time; controller call "
          f"{np.median(b.step_time_s) * 1e6:.2f} us median; max |u_py - u_ca| = {dev:.1e} V")
    fixed, hold = FixedCommand(2.0), HoldPython(2.0)
    plain = plant_for(fixed)
    kw = dict(profile=prof, noise=False, u0=2.0, substeps=2, newton=2)
    run_closed_loop(fixed, plant=plain, compile=True, **kw)
    run_closed_loop(hold, plant=plain, compile=True, **kw)
    simulate(plain, profile=prof, u=2.0, compile=True)
    w_f, _ = timed(lambda: run_closed_loop(fixed, plant=plain, compile=True, **kw))
    w_h, _ = timed(lambda: run_closed_loop(hold, plant=plain, compile=True, **kw))
    w_s, _ = timed(lambda: simulate(plain, profile=prof, u=2.0, compile=True))
    print("fixed command 2 V (plant without lag, 2 substeps, 2 Newton iterations):")
    print(f"  simulate()  : {T_END / w_s:7.0f}x real time (open loop, the baseline)")
    print(f"  CasADi path : {T_END / w_f:7.0f}x real time -> {w_f / w_s:.2f}x simulate's time")
    print(f"  Python path : {T_END / w_h:7.0f}x real time -> {w_h / w_s:.2f}x simulate's time")
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
