"""A controller written in user code, run through the public closed-loop driver.

The controller holds a fixed valve command (``--u V``); it is a
:class:`controllers.base.PythonController`, so the driver calls its ``step`` once per
sample from Python between compiled plant steps. It runs on the one-leg plant (the
default model options, as ``rbs-hsd simulate``) with the spool at ``u`` from t = 0,
over the load of ``rbs-hsd profile pulse`` at its defaults (or ``--profile X.csv``),
on the simulate command's output grid and integrator settings (1 ms, 2 substeps,
2 Newton iterations). The last line printed is ``delta_p=<fraction>``, the same
number ``rbs-hsd simulate --profile X.csv --damper passive --u V`` writes into its
sidecar.

    python examples/custom_controller.py --u 2
    python examples/custom_controller.py --u 2 --profile pulse.csv
"""

from __future__ import annotations

import argparse
import sys
from typing import ClassVar

import numpy as np

from controllers.base import PythonController
from controllers.loop import run_closed_loop
from hydraulics.model import build_model
from loads.profiles import pulse
from rbs_base.errors import RbsHsdError
from rbs_hsd.files import read_profile


class HoldCommand(PythonController):
    """Hold one valve command, V; reads no sensor."""

    name = "hold"
    measurements = ()
    preview = 0
    plant_options: ClassVar[dict] = {}

    def __init__(self, u: float, Tp: float = 1e-3) -> None:
        self.u = float(u)
        self.Tp = float(Tp)

    def step(self, k, t, y_m, preview):
        return self.u


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--u", type=float, default=5.0, metavar="V",
                    help="valve command, V, 0..10 (default 5)")
    ap.add_argument("--profile", metavar="X.csv",
                    help="load profile CSV (t, W, F); default: rbs-hsd profile pulse's")
    args = ap.parse_args(argv)
    try:
        profile = read_profile(args.profile) if args.profile else pulse()
        plant = build_model()
        plant.params.check_u(args.u)
        run = run_closed_loop(HoldCommand(args.u), plant=plant, profile=profile,
                              substeps=2, newton=2, noise=False, u0=args.u)
    except RbsHsdError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    m = run.sim.metrics
    per_step = np.median(run.step_time_s) * 1e6
    print(f"{run.sim.t.size} samples, peak p_A {m.peak_pA / 1e6:.4f} MPa, "
          f"peak deflection {m.peak_dy_m * 1e3:.4f} mm, controller call {per_step:.1f} us")
    print(f"delta_p={m.delta_p:.9g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
