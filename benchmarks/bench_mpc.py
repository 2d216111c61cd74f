"""Benchmark of the predictive controllers' compute time per step (a script, not a test).

``mpc-preview`` (and ``mpc``) on the one-leg plant with the spool lag, over a pulse
train of 12 s at T_p = 1 ms (12 000 steps, sensor noise on): the controller's own wall
time per step (EKF update, the Gauss-Newton QP's build, the QP solve, the filter's time
update, Python glue) from the driver's ``perf_counter`` around each call, median and
99th percentile, and the rate the 99th percentile allows. Then the parts alone on one
state (the QP build, qrqp, the EKF update; median of 2000 calls through CasADi's numeric
buffers, as the controller calls them), and the LQG and LQ-preview steps (compiled
CasADi functions, :func:`controllers.loop.controller_step_times`) for comparison.
One process: the figures are one core's.

Run: .venv/bin/python benchmarks/bench_mpc.py
"""

from __future__ import annotations

import os
import time

import numpy as np

from controllers.loop import controller_step_times, plant_for, run_closed_loop
from controllers.mpc import MPCController, MPCSettings
from hydraulics.params import HSDParams
from loads import profiles
from lqg.closed_loop import LQGController, simulate_lqg
from lqg.compare import SEMIACTIVE
from lqg.design import design_lqg

T_END = 12.0
TP = 1e-3


def stats(t) -> str:
    t = np.asarray(t, dtype=float)
    med, p99 = np.median(t), np.percentile(t, 99)
    return (f"median {med * 1e3:.3f} ms, p99 {p99 * 1e3:.3f} ms, max {t.max() * 1e3:.2f} ms "
            f"over {t.size} steps -> {1.0 / p99:.0f} Hz at the p99")


def parts(ctrl: MPCController) -> None:
    """Each part of one step alone, median of 2000 calls (us)."""
    def med(f, n=2000):
        f()
        ts = np.empty(n)
        for i in range(n):
            t0 = time.perf_counter()
            f()
            ts[i] = time.perf_counter() - t0
        return np.median(ts) * 1e6

    qp_call = ctrl._calls[0][1]
    ekf_call = ctrl._calls[1][1]
    H = ctrl._qr["H"] + ctrl.settings.levenberg * np.eye(len(ctrl.U))
    g = ctrl._qr["g"].copy()
    U = ctrl.U.copy()
    print(f"  QP build (EKF-state prediction + sensitivities, {len(ctrl.grid_s)} intervals): "
          f"{med(qp_call):.0f} us")
    print(f"  QP solve ({ctrl.settings.solver}, {len(U)} variables, box): "
          f"{med(lambda: ctrl.solver(h=H, g=g, lbx=-U, ubx=10.0 - U)):.0f} us")
    print(f"  EKF measurement update: {med(ekf_call):.0f} us")


def main() -> None:
    p = HSDParams()
    prof = profiles.pulse_train(amplitude=1000.0, start=0.1, duration=0.2, period=1.0,
                                count=int(T_END), t_end=T_END)
    print(f"load average at start {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
          f"{T_END:g} s at T_p = {TP * 1e3:g} ms")
    for preview in (True, False):
        st = MPCSettings(preview=preview)
        ctrl = MPCController(p, settings=st, u_start=1.5)
        plant = plant_for(ctrl, p)
        run_closed_loop(ctrl, plant=plant, profile=profiles.pulse(start=0.01, duration=0.01,
                                                                  t_end=0.05))  # compile
        run = run_closed_loop(ctrl, plant=plant, profile=prof, seed=0)
        print(f"{ctrl.name} (solver {st.solver}, {len(st.grid_ms)} intervals over "
              f"{st.horizon_s * 1e3:g} ms, steps <= 5 ms, full Newton x {st.newton}, "
              f"{st.iterations} iteration per step): {stats(run.step_time_s)}; "
              f"QP failures {ctrl.failures}")
        if preview:
            parts(ctrl)
    d = design_lqg(p, u0=1.5, semiactive=SEMIACTIVE)
    for n in (0, 200):
        sim = simulate_lqg(d, profile=prof, preview=n).sim
        times = controller_step_times(LQGController(d, preview=n), sim, max_steps=12000)
        print(f"{'preview (200 samples)' if n else 'lqg'} (compiled CasADi step): {stats(times)}")
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
