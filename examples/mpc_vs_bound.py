"""mpc-preview against the bound on the 250 N pulse: the commands and the deflection.

The bound (the J_eval-optimal schedule with hindsight, started from the best fixed command
and from the MPC's own u(t)) shuts the valve in short bursts in phase with the ringing;
the MPC's Gauss-Newton step stays near the smooth local optimum (docs/control.md §7).

Run: .venv/bin/python examples/mpc_vs_bound.py [OUT.png]   (about 1 min)
"""

from __future__ import annotations

import sys
import warnings

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from controllers.evaluation import evaluate
from controllers.optimal import optimal_schedule
from controllers.registry import controller_info
from studies.lqg_compare import scenarios

#: The 250 N pulse's best fixed command, V (docs/control.md §7).
U_BEST = 1.0


def main(out: str = "mpc_vs_bound.png") -> None:
    (sc,) = scenarios(forces=(250.0,), include_irregular=False, include_robot=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mpc = controller_info("mpc-preview").run(sc.params, sc.profile, u_best=U_BEST, seed=0)
        opt = optimal_schedule(sc.params, sc.profile, horizon=2.0,
                               starts={"best fixed": U_BEST, "mpc-preview": mpc.u})
    J = {n: evaluate(s, horizon=2.0).J_eval for n, s in (("mpc-preview", mpc), ("bound", opt.sim))}
    print(", ".join(f"{n}: J_eval {v:.4g}" for n, v in J.items()))
    fig, ax = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for name, s in (("mpc-preview", mpc), ("bound", opt.sim)):
        ax[0].plot(s.t, s.u.ravel(), lw=1, label=f"{name} (J_eval {J[name]:.3f})")
        ax[1].plot(s.t, 1e3 * s.x[:, 0], lw=1, label=name)
    ax[0].set_ylabel("valve command, V")
    ax[0].legend(loc="upper right")
    ax[1].set_ylabel("leg deflection y, mm")
    ax[1].set_xlabel("t, s (the 250 N pulse from 0.1 to 0.3 s)")
    ax[1].set_xlim(0.0, 1.0)
    ax[0].set_title("mpc-preview and the bound on the 250 N pulse")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    print(f"-> {out}")


if __name__ == "__main__":
    main(*sys.argv[1:2])
