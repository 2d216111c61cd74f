"""The leg loads' band over the robot's link-mass uncertainty (:mod:`robot.link_masses`).

Every leg force is affine in the mass factors, so its extremes over the box
1 +/- spread are at the box's corners: :func:`leg_load_band` evaluates the leg loads of a
trajectory at every corner. SI units (s, N, kg).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from robot.link_masses import (
    LINK_MASS_SPREAD,
    REBALANCE_LINKS,
    UNCERTAIN_LINKS,
    link_mass,
    link_mass_corners,
    perturb_link_masses,
)

if TYPE_CHECKING:  # pragma: no cover
    from loads.legloads import LegLoads
    from machine.platform import Platform
    from robot.model import RobotModel
    from robot.payload import Payload
    from robot.trajectory import Trajectory


@dataclass(frozen=True)
class LegLoadBand:
    """Leg loads of the nominal robot and their band over the link-mass cases.

    Because every leg force is affine in the mass factors (see
    :func:`perturb_link_masses`), its extremes over the box 1 +/- spread are at corners:
    the band over the corners is the band over the whole box.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time, s.
    nominal : loads.legloads.LegLoads
        Leg loads of the unperturbed robot.
    leg_min, leg_max : ndarray, shape (N, 4)
        Smallest and largest total leg force W_i + F_i over the cases, N (compression +).
    cases : DataFrame
        One row per case: ``case``, the factor of each uncertain link and of the rebalance
        links (``rebalance_factor``), ``total_mass_kg``, ``W1..W4`` (N, static),
        ``peak_leg1..4`` (N, max_t of W_i + F_i) and ``peak_abs_F1..4`` (N, max_t |F_i|).
    links : tuple of str
        Uncertain links.
    spread : float
        Relative spread, -.
    """

    t: np.ndarray
    nominal: LegLoads
    leg_min: np.ndarray
    leg_max: np.ndarray
    cases: pd.DataFrame
    links: tuple
    spread: float
    meta: dict = field(default_factory=dict, compare=False)

    @property
    def width(self) -> np.ndarray:
        """leg_max - leg_min, N, shape (N, 4)."""
        return self.leg_max - self.leg_min

    def summary(self) -> pd.DataFrame:
        """Per leg: nominal, smallest and largest peak force over the cases (N)."""
        rows = []
        for i in range(1, 5):
            peaks = self.cases[f"peak_leg{i}"]
            rows.append({"leg": i, "W_nominal_N": float(self.nominal.W[i - 1]),
                         "W_min_N": float(self.cases[f"W{i}"].min()),
                         "W_max_N": float(self.cases[f"W{i}"].max()),
                         "peak_nominal_N": float(self.nominal.leg[:, i - 1].max()),
                         "peak_min_N": float(peaks.min()), "peak_max_N": float(peaks.max())})
        return pd.DataFrame(rows)


def leg_load_band(robot: RobotModel, trajectory: Trajectory, *,
                  links: Sequence[str] = UNCERTAIN_LINKS, spread: float = LINK_MASS_SPREAD,
                  rebalance: Sequence[str] = REBALANCE_LINKS,
                  platform: Platform | None = None, payload: Payload | None = None
                  ) -> LegLoadBand:
    """Leg loads over a trajectory for every corner of the link-mass box.

    Parameters
    ----------
    robot : RobotModel
        Bare robot (no payload attached).
    trajectory : Trajectory
        Joint trajectory (rad, rad/s, rad/s^2), optional ``payload_kg`` (kg).
    links, spread, rebalance
        See :func:`link_mass_corners` and :func:`perturb_link_masses`.
    platform : Platform, optional
        Default ``machine.platform.default_platform()``.
    payload : Payload, optional
        As in ``loads.legloads.leg_loads_from_trajectory``.

    Returns
    -------
    LegLoadBand
    """
    from loads.legloads import leg_loads_from_trajectory

    corners = link_mass_corners(links=links, spread=spread)
    rows, lo, hi, nominal = [], None, None, None
    for _, case in corners.iterrows():
        factors = {k: float(case[k]) for k in links}
        r = perturb_link_masses(robot, factors=factors, rebalance=rebalance)
        legs = leg_loads_from_trajectory(r, trajectory, platform=platform, payload=payload)
        total = legs.leg
        lo = total.copy() if lo is None else np.minimum(lo, total)
        hi = total.copy() if hi is None else np.maximum(hi, total)
        if nominal is None:
            nominal = legs
        dm = sum((f - 1.0) * link_mass(robot, k) for k, f in factors.items())
        m_reb = sum(link_mass(robot, k) for k in rebalance)
        row = {"case": case["case"], **factors,
               "rebalance_factor": 1.0 - dm / m_reb if rebalance else 1.0,
               "total_mass_kg": r.total_mass}
        row.update({f"W{i + 1}": float(legs.W[i]) for i in range(4)})
        row.update({f"peak_leg{i + 1}": float(total[:, i].max()) for i in range(4)})
        row.update({f"peak_abs_F{i + 1}": float(np.abs(legs.F[:, i]).max()) for i in range(4)})
        rows.append(row)
    return LegLoadBand(t=np.asarray(trajectory.t, dtype=float), nominal=nominal, leg_min=lo,
                       leg_max=hi, cases=pd.DataFrame(rows), links=tuple(links),
                       spread=float(spread),
                       meta={"rebalance": list(rebalance), "robot": robot.describe()})


__all__ = ["LegLoadBand", "leg_load_band"]
