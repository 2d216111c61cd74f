"""Benchmark of the LQG closed loop on the nonlinear plant (a script, not a test).

Ours: :func:`controllers.lqg_loop.simulate_lqg` (plant SDIRK3 + 1 kHz estimator, law and
clipped-optimal mapping as one compiled CasADi mapaccum). Baseline: a plain Python loop
over the samples with the same design's NumPy controller (filter form, the same
mapping via ClippedOptimal.command, the same estimator time update) and
``scipy.integrate.solve_ivp`` (BDF, scaled states, rtol = atol = 1e-6, analytic
Jacobian) on the same plant equations between samples. Both run the same 1 kN pulse
train with noise, in this process, one after the other; the largest p_A difference of
the two runs is printed as a sanity check.

Targets: >= 200x real time for ours, >= 20x faster than the baseline.
The machine may be shared: ours is repeated (median and best of REPEATS reported) and
timed both by wall clock and by this process's CPU time (``time.process_time``), which
other processes on the machine do not inflate; the load average is printed.
Run: .venv/bin/python benchmarks/bench_lqg.py
"""

from __future__ import annotations

import os
import time

import numpy as np
from scipy.integrate import solve_ivp

from controllers.lqg_loop import ESTIMATOR_R_MAX, measurement_noise, plant_model, simulate_lqg
from loads import profiles
from lqg.design import design_lqg

T_OURS = 10.0
T_BASE = 1.0
REPEATS = 7


def scenario(t_end):
    return profiles.pulse_train(amplitude=1000.0, start=0.1, duration=0.2, period=0.5,
                                count=int(t_end / 0.5) + 1, t_end=t_end)


def baseline(design, prof, *, seed=0):
    """Plain loop: NumPy controller + solve_ivp between samples."""
    d, sa = design, design.semiactive
    plant = plant_model(d)
    m = d.model
    s = plant.state_scale
    iy, ip = m.index("y"), m.index("pA")
    t = np.arange(int(round(prof.t[-1] / d.Tp)) + 1) * d.Tp
    FL = np.interp(t, prof.t, prof.F_L)
    nse = measurement_noise(d, n=t.size, seed=seed)
    x = np.concatenate([d.x0, [sa.u_nom]])
    xp = np.zeros(d.A.shape[0])
    ue = sa.u_nom
    a = np.exp(-sa.Tp / sa.tau)
    xs = [x]
    t0 = time.perf_counter()
    for k in range(t.size - 1):
        ym = d.measurement(x[iy], x[ip]) + nse[k]
        xf = xp + d.kalman.K_F @ (ym - d.H @ xp)
        w = float(-(d.K @ xf)[0])
        q = float(d.flow_of(xf))
        dp = float(d.dp_request(w, q))
        u = float(sa.command(dp, q).u)
        um = u + (ue - u) * sa.tau / sa.Tp * (1 - a)
        ue = u + (ue - u) * a
        dpv = float(np.clip(sa.dp_of(q, um), -ESTIMATOR_R_MAX * d.R_nom * abs(q),
                            ESTIMATOR_R_MAX * d.R_nom * abs(q)))
        xp = d.A @ xf + d.B[:, 0] * float(d.virtual_input(dpv, q))
        F0, F1 = FL[k], FL[k + 1]

        def rhs(tt, z, u=u, F0=F0, F1=F1, tk=t[k]):
            F = F0 + (F1 - F0) * (tt - tk) / d.Tp
            return np.asarray(plant.f(z * s, u, F), dtype=float).ravel() / s

        def jac(tt, z, u=u, F0=F0, F1=F1, tk=t[k]):
            F = F0 + (F1 - F0) * (tt - tk) / d.Tp
            return np.asarray(plant.jac_x(z * s, u, F), dtype=float) / s[:, None] * s[None, :]

        r = solve_ivp(rhs, (t[k], t[k + 1]), x / s, method="BDF", rtol=1e-6, atol=1e-6,
                      jac=jac)
        x = r.y[:, -1] * s
        xs.append(x)
    return np.array(xs), time.perf_counter() - t0


def main() -> None:
    d = design_lqg(u0=0.5, semiactive={"fallback": "nominal", "q_deadband": 0.0})
    prof = scenario(T_OURS)
    simulate_lqg(d, profile=prof, compile=True)  # build + compile once (cached)
    walls, cpus, totals = [], [], []
    for _ in range(REPEATS):
        w0, c0 = time.perf_counter(), time.process_time()
        r = simulate_lqg(d, profile=prof, compile=True)
        totals.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
        walls.append(r.sim.solver_wall_s)
    retried = r.sim.solver["retried_samples"]
    prof_b = scenario(T_BASE)
    c0 = time.process_time()
    xb, wall_b = baseline(d, prof_b)
    cpu_b = time.process_time() - c0
    r = simulate_lqg(d, profile=prof_b, compile=True)
    err = np.abs(r.sim.x[:, 2] - xb[:, 2]).max()
    med = float(np.median(walls))
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"ours:     {T_OURS:g} s simulated; compiled horizon {med * 1e3:.1f} ms median, "
          f"{min(walls) * 1e3:.1f} ms best of {REPEATS} -> {T_OURS / med:.0f}x / "
          f"{T_OURS / min(walls):.0f}x real time (target >= 200x); {retried} of "
          f"{int(T_OURS / d.Tp)} samples retried in-loop")
    print(f"          whole simulate_lqg call: {T_OURS / np.median(totals):.0f}x real time by "
          f"wall clock, {T_OURS / np.median(cpus):.0f}x by CPU time (median)")
    print(f"baseline: {T_BASE:g} s simulated in {wall_b:.2f} s wall, {cpu_b:.2f} s CPU -> "
          f"{T_BASE / wall_b:.2f}x real time")
    print(f"speed-up: {(T_OURS / np.median(totals)) / (T_BASE / wall_b):.0f}x by wall clock, "
          f"{(T_OURS / np.median(cpus)) / (T_BASE / cpu_b):.0f}x by CPU time (target >= 20x); "
          f"max |p_A ours - baseline| = {err:.3g} Pa over {T_BASE:g} s")


if __name__ == "__main__":
    main()
