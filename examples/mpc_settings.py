"""The MPC's settings measured on the 1 kN pulse (docs/control.md §6, "Measured choices").

Each row: ``mpc-preview`` with one setting changed, sensor noise on (seed 0) and off,
J_eval over the best fixed command's (grid 0.5-10 V), and valve jumps per second.

Run: .venv/bin/python examples/mpc_settings.py
"""

from __future__ import annotations

import warnings

import numpy as np

from controllers.evaluation import eval_horizon, evaluate
from controllers.loop import plant_for, run_closed_loop
from controllers.mpc import MPCController, MPCSettings
from hydraulics.simulate import simulate
from studies.lqg_compare import scenarios

ROWS = {
    "0.1 s horizon": dict(grid_ms=(1, 1.5, 2.5, 2.5, 2.5, 5, 5, 10, 10, 20, 20, 20)),
    "0.2 s (default)": {},
    "0.3 s": dict(grid_ms=(1, 1.5, 2.5, 2.5, 2.5, 5, 5, 10, 10, 20, 20, 20, 50, 50, 50, 50)),
    "0.4 s": dict(grid_ms=(1, 1.5, 2.5, 2.5, 2.5, 5, 5, 10, 10, 20, 20, 20, 50, 50, 100, 100)),
    "2 iterations": dict(iterations=2),
    "3 iterations": dict(iterations=3),
    "finer grid": dict(grid_ms=(1, 1.5) + (2.5,) * 19 + (10,) * 5 + (50,) * 2),
    "rho 0.01": dict(rho=0.01),
    "rho 0.003": dict(rho=0.003),
}


def main() -> None:
    warnings.simplefilter("ignore")
    sc = next(s for s in scenarios(include_irregular=False, include_robot=False)
              if s.name == "force_1000")
    hz = eval_horizon(sc.name, 2.0)
    J = {u: evaluate(simulate(sc.params, profile=sc.profile, u=float(u)), horizon=hz).J_eval
         for u in np.arange(0.5, 10.01, 0.5)}
    u_best = min(J, key=J.get)
    print(f"best fixed {u_best:g} V, J_eval {J[u_best]:.4g}")
    print(f"{'setting':18s} {'J/best (noise)':>15s} {'noise-free':>11s} {'jumps/s':>8s}")
    for name, kw in ROWS.items():
        out = []
        for noise in (True, False):
            ctrl = MPCController(sc.params, settings=MPCSettings(**kw), u_start=u_best)
            run = run_closed_loop(ctrl, plant=plant_for(ctrl, sc.params), profile=sc.profile,
                                  noise=noise, substeps=2)
            ev = evaluate(run.sim, horizon=hz)
            out.append((ev.J_eval / J[u_best], ev.valve_jumps_per_s))
        print(f"{name:18s} {out[0][0]:15.3f} {out[1][0]:11.3f} {out[0][1]:8.3g}")


if __name__ == "__main__":
    main()
