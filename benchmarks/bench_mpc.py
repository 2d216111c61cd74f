"""Benchmark of the predictive controllers' compute time per step (a script, not a test).

``mpc-preview`` (and ``mpc``) on the one-leg plant with the spool lag, over a pulse
train of 12 s at T_p = 1 ms (12 000 steps, sensor noise on): the controller's own wall
time per step (the sample's one CasADi call: EKF update, the Gauss-Newton QP's build,
the QP solve, the filter's time update; and the Python around it) from the driver's
``perf_counter`` around each call, median and 99th percentile, and the rate the 99th
percentile allows. Then the parts alone on one state (:func:`parts`), and the LQG and
LQ-preview steps (compiled CasADi functions,
:func:`controllers.loop.controller_step_times`) for comparison.
One process: the figures are one core's.

Run: .venv/bin/python benchmarks/bench_mpc.py
"""

from __future__ import annotations

import os
import time

import numpy as np

from controllers.loop import controller_step_times, plant_for, run_closed_loop
from controllers.lqg_loop import LQGController, simulate_lqg
from controllers.mpc import MPCController, MPCSettings
from hydraulics.params import HSDParams
from loads import profiles
from lqg.design import design_lqg
from lqg.semiactive import SEMIACTIVE

T_END = 12.0
TP = 1e-3


def stats(t) -> str:
    t = np.asarray(t, dtype=float)
    med, p99 = np.median(t), np.percentile(t, 99)
    return (f"median {med * 1e3:.3f} ms, p99 {p99 * 1e3:.3f} ms, max {t.max() * 1e3:.2f} ms "
            f"over {t.size} steps -> {1.0 / p99:.0f} Hz at the p99")


def parts(ctrl: MPCController) -> None:
    """One sample's function and its parts alone, median of 2000 calls (us).

    The sample (:func:`controllers.mpc.rti_function`) through its numeric buffer as the
    controller calls it; the QP's build (the compiled prediction with its sensitivities)
    and the EKF's measurement update through buffers of their own; the rest of the sample
    (qrqp, the time update, CasADi's virtual machine) is the difference.
    """
    from controllers.mpc import _bound, ekf_correct, qp_function

    def med(f, n=2000):
        f()
        ts = np.empty(n)
        for i in range(n):
            t0 = time.perf_counter()
            f()
            ts[i] = time.perf_counter() - t0
        return np.median(ts) * 1e6

    rti, st = ctrl.rti, ctrl.settings
    a, m = rti._a, ctrl.model
    qp = qp_function(m, grid_s=ctrl.grid_s, weights=st.weights, newton=st.newton)
    qa = {"x0": rti.x_prior.copy(), "U": rti.U.copy(), "Fn": a["plan"].copy(order="F"),
          "xref": rti.x_ref, "u_prev": rti.u_prev.copy(), "scale": a["scale"], "rho": a["rho"]}
    qr = {name: np.zeros(qp.size_out(i), order="F") for i, name in enumerate(qp.name_out())}
    correct = ekf_correct(m)[0]
    ca_ = {"x": rti.x_prior.copy(), "d": rti.d_prior.copy(), "P": rti.P.copy(order="F"),
           "ym": a["ym"].copy(), "Rdiag": rti.R}
    cr = {name: np.zeros(correct.size_out(i), order="F")
          for i, name in enumerate(correct.name_out())}
    keep = (_bound(qp, qa, qr), _bound(correct, ca_, cr))
    t_all, t_qp, t_ekf = med(rti._call), med(keep[0][1]), med(keep[1][1])
    print(f"  one sample (filter, QP build, {st.solver}, time update; one buffer call): "
          f"{t_all:.0f} us")
    print(f"  QP build (prediction + sensitivities, {len(ctrl.grid_s)} intervals): {t_qp:.0f} us")
    print(f"  EKF measurement update: {t_ekf:.0f} us")
    print(f"  the rest ({st.solver} on {len(rti.U)} variables, time update, VM): "
          f"{t_all - t_qp - t_ekf:.0f} us")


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
        run = run_closed_loop(ctrl, plant=plant, profile=prof, seed=0, compile=True)
        print(f"{ctrl.name} (solver {st.solver}, {len(st.grid_ms)} intervals over "
              f"{st.horizon_s * 1e3:g} ms, steps <= 5 ms, full Newton x {st.newton}, "
              f"{st.iterations} iteration per step): {stats(run.step_time_s)}; "
              f"QP failures {ctrl.failures}")
        if preview:
            parts(ctrl)
    d = design_lqg(p, u0=1.5, semiactive=SEMIACTIVE)
    for n in (0, 200):
        sim = simulate_lqg(d, profile=prof, preview=n, compile=True).sim
        times = controller_step_times(LQGController(d, preview=n), sim, max_steps=12000)
        print(f"{'preview (200 samples)' if n else 'lqg'} (compiled CasADi step): {stats(times)}")
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
