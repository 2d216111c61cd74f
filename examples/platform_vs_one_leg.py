"""The coupled platform against four isolated one-leg runs on the default cycle.

Each leg alone: ``simulate`` on its quasi-static share of the load (``loads.legloads``)
with m = W/g. Coupled: ``simulate_platform`` (the rigid platform on four legs). Printed:
each leg's delta_p (peak p_A over the static p_A, %) both ways and the change, for the
passive damper at --u V and with the damping valve's chamber sealed (--damper none), the
robot riding the platform (two-way, the default) or through its fixed-base reaction alone.

Run: .venv/bin/python examples/platform_vs_one_leg.py [--u 5] [--coupling one-way|two-way]
"""

from __future__ import annotations

import argparse

import numpy as np

from hydraulics.model import ModelOptions
from hydraulics.params import HSDParams
from hydraulics.platform import COUPLINGS, DEFAULT_COUPLING
from hydraulics.platform_sim import simulate_platform
from hydraulics.simulate import simulate
from loads.legloads import leg_loads_from_trajectory
from loads.platform_case import platform_case
from machine.platform import default_platform
from robot.bricklaying import bricklaying_cycle
from robot.model import load_robot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--u", type=float, default=5.0, help="valve command, V (default 5)")
    ap.add_argument("--coupling", choices=COUPLINGS, default=DEFAULT_COUPLING,
                    help=f"the robot's coupling to the platform (default {DEFAULT_COUPLING})")
    args = ap.parse_args()
    robot = load_robot("irb4600")
    traj = bricklaying_cycle(robot)
    pf = default_platform()
    case = platform_case(robot=robot, trajectory=traj, platform=pf)
    legs = leg_loads_from_trajectory(robot, traj, platform=pf)
    for damper in ("passive", "none"):
        run = simulate_platform(platform=pf, case=case, damper=damper, u=args.u,
                                coupling=args.coupling)
        print(f"damper {damper}" + (f" at {args.u:g} V" if damper == "passive" else ""))
        print("leg  W [N]     one-leg dp [%]  coupled dp [%]  change [%]")
        for i in range(4):
            one = simulate(HSDParams().for_leg(legs.W[i]), profile=legs.profile(i + 1),
                           u=args.u, options=ModelOptions(damper=damper))
            pA = run.state(f"leg{i + 1}.pA")
            dp_c = (pA.max() - pA[0]) / pA[0]
            dp_1 = one.metrics.delta_p
            print(f"{i + 1}    {legs.W[i]:8.1f}  {dp_1 * 100:14.4f}  {dp_c * 100:14.4f}  "
                  f"{(dp_c / dp_1 - 1) * 100:+10.1f}")
        err = np.linalg.norm(run.tool_d, axis=1)
        print(f"peak tool error {err.max() * 1e3:.4f} mm; peak |roll| "
              f"{np.abs(run.state('roll')).max() * 1e3:.4f} mrad, |pitch| "
              f"{np.abs(run.state('pitch')).max() * 1e3:.4f} mrad\n")


if __name__ == "__main__":
    main()
