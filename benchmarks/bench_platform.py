"""Benchmark of the coupled platform against four one-leg runs (a script, not a test).

The default bricklaying cycle (about 80 s at 1 kHz): the rigid platform on four legs
(``hydraulics.platform_sim.simulate_platform``, 22 states, one-way: the robot through its
fixed-base reaction, as each one-leg run has it) against the four one-leg runs
of the same cycle (``hydraulics.simulate.simulate`` on each leg's load from
``loads.legloads``, each with m = W/g), passive dampers at 5 V. Compiled functions are
built and cached before the clock starts. Printed: the integration wall time of each
(median of REPEAT runs), the ratio coupled / sum of the four, and the real-time factor
of the coupled run (simulated s per wall s). Targets: ratio <= 1.5, real time >= 150x
on a 2-core machine. Then the robot riding the platform (two-way coupling, the default of
every platform run: its generalised mass as six more load channels, the 3 x 3 solve in
the right-hand side) against the one-way plant, interleaved in the same run: target two-way / one-way <= 1.3
and >= 150x real time.

Run: .venv/bin/python benchmarks/bench_platform.py
"""

from __future__ import annotations

import os
import statistics
import time

from hydraulics.params import HSDParams
from hydraulics.platform_sim import simulate_platform
from hydraulics.simulate import simulate
from loads.legloads import leg_loads_from_trajectory
from loads.platform_case import platform_case
from machine.platform import default_platform
from robot.bricklaying import bricklaying_cycle
from robot.model import load_robot

REPEAT = 5
U = 5.0


def interleaved(a, b) -> tuple[float, float]:
    """Median wall times (s) of two runs each returning its own, called in turn REPEAT
    times after one call each to compile and cache."""
    a()
    b()
    ta, tb = [], []
    for _ in range(REPEAT):
        ta.append(a())
        tb.append(b())
    return statistics.median(ta), statistics.median(tb)


def main() -> None:
    robot = load_robot("irb4600")
    traj = bricklaying_cycle(robot)
    platform = default_platform()
    case = platform_case(robot=robot, trajectory=traj, platform=platform)
    legs = leg_loads_from_trajectory(robot, traj, platform=platform)
    span = float(traj.t[-1] - traj.t[0])

    def coupled():
        return simulate_platform(platform=platform, case=case, u=U,
                                 coupling="one-way").solver_wall_s

    def four():
        return sum(simulate(HSDParams().for_leg(legs.W[i]), profile=legs.profile(i + 1),
                            u=U).solver_wall_s for i in range(4))

    c, f = interleaved(coupled, four)
    print(f"machine: {os.cpu_count()} cores; cycle {span:.1f} s at 1 kHz, passive {U:g} V")
    print(f"coupled platform (22 states): {c:.3f} s  ({span / c:.0f}x real time; target >= 150x)")
    print(f"four one-leg runs (4 x 6 states): {f:.3f} s  ({span / f:.0f}x real time)")
    print(f"ratio coupled / four one-leg: {c / f:.2f}  (target <= 1.5)")
    t0 = time.perf_counter()
    simulate_platform(platform=platform, case=case, u=U, coupling="one-way")
    print(f"whole platform call (case given; integration, foot forces, tool error, "
          f"coupling): {time.perf_counter() - t0:.2f} s")

    def two_way():
        return simulate_platform(platform=platform, case=case, u=U,
                                 coupling="two-way").solver_wall_s

    one, two = interleaved(coupled, two_way)
    print(f"robot riding (two-way, 22 states, 9 load channels): {two:.3f} s "
          f"({span / two:.0f}x real time; target >= 150x) against one-way {one:.3f} s: "
          f"ratio {two / one:.2f} (target <= 1.3)")


if __name__ == "__main__":
    main()
