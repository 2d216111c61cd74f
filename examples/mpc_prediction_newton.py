"""Why the MPC's prediction uses the full Newton iteration (docs/control.md §6).

From the states of a 3 kN and a 5 kN pulse (valve at 2.5 V) at 0.105, 0.15, 0.305 and
0.33 s, hold the valve at 0, 0.1 or 0.3 V for 0.1 s and integrate with one SDIRK3 step
per h: the simplified Newton iteration (the simulator's: the Jacobian of the step's
start) against the full one (re-factored at every iterate). Printed: the largest error
of y over the 0.1 s in units of y_max = 0.88 mm against 0.025 ms steps ("nan": the
iteration diverged).

Run: .venv/bin/python examples/mpc_prediction_newton.py
"""

from __future__ import annotations

import warnings

import numpy as np

from hydraulics.integrator import interval_function
from hydraulics.model import ModelOptions, build_model
from hydraulics.params import HSDParams
from hydraulics.simulate import simulate
from loads import profiles

Y_MAX = 0.88e-3
CASES = ((2.5e-3, 2, False), (2.5e-3, 2, True), (5e-3, 2, True), (5e-3, 3, True))


def max_error(m, x0, u, F, h, newton, full):
    fine = interval_function(m, dt=2.5e-5, substeps=1, newton=4)
    f = interval_function(m, dt=h, substeps=1, newton=newton, full_newton=full)
    xr, x, err = x0.copy(), x0.copy(), 0.0
    per = int(round(h / 2.5e-5))
    for _ in range(int(round(0.1 / h))):
        for _ in range(per):
            xr = np.asarray(fine(xr, u, F, F)[0]).ravel()
        x = np.asarray(f(x, u, F, F)[0]).ravel()
        e = abs(x[0] - xr[0]) / Y_MAX
        if not np.isfinite(e):
            return float("nan")
        err = max(err, e)
    return err


def main() -> None:
    warnings.simplefilter("ignore")
    p = HSDParams()
    m = build_model(p, ModelOptions(valve_lag=True))
    W = p.load.W
    print("pulse  t0 [s]  u [V]  " + "  ".join(
        f"h {h * 1e3:g} ms x{n} {'full' if full else 'simpl.'}" for h, n, full in CASES))
    diverged = {c: 0 for c in CASES}
    for A in (3000.0, 5000.0):
        sim = simulate(m, profile=profiles.pulse(amplitude=A, t_end=0.6), u=2.5)
        for k0 in (105, 150, 305, 330):
            F = W + (A if k0 < 300 else 0.0)
            for u in (0.0, 0.1, 0.3):
                errs = [max_error(m, sim.x[k0], u, F, h, n, full) for h, n, full in CASES]
                for c, e in zip(CASES, errs, strict=True):
                    diverged[c] += int(not np.isfinite(e))
                print(f"{A:5.0f} {k0 * 1e-3:7.3f} {u:6.1f}  " + "  ".join(
                    f"{e:20.3g}" for e in errs))
    print("diverged (of 24): " + ", ".join(
        f"h {h * 1e3:g} ms x{n} {'full' if full else 'simplified'}: {diverged[(h, n, full)]}"
        for h, n, full in CASES))


if __name__ == "__main__":
    main()
