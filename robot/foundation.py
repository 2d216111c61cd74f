"""ABB's foundation loads for the IRB 4600, and the check of a trajectory against them.

The endurance envelope (in operation) from ABB's product manual (docs/robot.md, S6):
:class:`EnduranceLimits`; :func:`endurance_check` compares a base wrench's amplitudes
about its static value with it, :func:`cycle_endurance` runs the check on a trajectory
(moving against at rest, same payload). SI units (N, N m).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from rbs_base.errors import ParameterError
from robot.trajectory import Trajectory


@dataclass(frozen=True)
class EnduranceLimits:
    """ABB's endurance loads on the foundation of a floor-mounted IRB 4600 (in operation).

    Source: ABB Product manual IRB 4600, 3HAC033453-001 Rev H, p. 59, "Loads on
    foundation, robot" (docs/robot.md, S6). Values are amplitudes.

    Attributes
    ----------
    force_xy : float
        Horizontal force, any direction, N (3940).
    force_z : float
        Vertical force about the static weight (4350 +- 2460 N), N (2460).
    torque_xy : float
        Bending (tilting) torque, including the static one, N m (6850).
    torque_z : float
        Torque about z, N m (1610).
    """

    force_xy: float = 3940.0
    force_z: float = 2460.0
    torque_xy: float = 6850.0
    torque_z: float = 1610.0
    source: str = "ABB Product manual IRB 4600 3HAC033453-001 Rev H p.59, endurance load (in operation)"


@dataclass(frozen=True)
class EnduranceReport:
    """Peaks of a base wrench against ABB's endurance envelope.

    Attributes
    ----------
    peak_force_xy : float
        max |(fx, fy) - static|, N.
    peak_force_z : float
        max |fz - fz_static|, N.
    peak_torque_xy : float
        max |(mx, my)| of the full wrench (static tilting moment included), N m.
    peak_torque_z : float
        max |mz - mz_static|, N m.
    t_peak : dict
        Time of each peak, s (sample index when no time vector was given).
    limits : EnduranceLimits
        The envelope.
    """

    peak_force_xy: float
    peak_force_z: float
    peak_torque_xy: float
    peak_torque_z: float
    t_peak: dict
    limits: EnduranceLimits

    @property
    def utilisation(self) -> dict:
        """Peak / limit for each quantity (1 = on the envelope)."""
        lim = self.limits
        return {
            "force_xy": self.peak_force_xy / lim.force_xy,
            "force_z": self.peak_force_z / lim.force_z,
            "torque_xy": self.peak_torque_xy / lim.torque_xy,
            "torque_z": self.peak_torque_z / lim.torque_z,
        }

    @property
    def margin(self) -> float:
        """1 - the largest utilisation (> 0: inside the envelope)."""
        return 1.0 - max(self.utilisation.values())

    @property
    def ok(self) -> bool:
        """True when every peak is within its limit."""
        return all(u <= 1.0 for u in self.utilisation.values())

    def as_table(self) -> pd.DataFrame:
        """One row per quantity: peak, limit (N or N m), utilisation, time of peak (s)."""
        lim, util = self.limits, self.utilisation
        rows = [
            ("force_xy (dynamic)", self.peak_force_xy, lim.force_xy, "N"),
            ("force_z (dynamic)", self.peak_force_z, lim.force_z, "N"),
            ("torque_xy (static + dynamic)", self.peak_torque_xy, lim.torque_xy, "N m"),
            ("torque_z (dynamic)", self.peak_torque_z, lim.torque_z, "N m"),
        ]
        keys = ("force_xy", "force_z", "torque_xy", "torque_z")
        return pd.DataFrame(
            [{"quantity": q, "peak": p, "limit": li, "unit": u, "utilisation": util[k],
              "t_peak": self.t_peak[k]} for (q, p, li, u), k in zip(rows, keys, strict=True)]
        )


def _wrench_array(name: str, w) -> np.ndarray:
    arr = np.asarray(getattr(w, "wrench", w), dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 6:
        raise ParameterError(f"{name} must be shaped (N, 6) (fx, fy, fz, mx, my, mz), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} contains NaN or inf")
    return arr


def endurance_check(wrench, static_wrench, *, t=None,
                    limits: EnduranceLimits | None = None) -> EnduranceReport:
    """Compare a base wrench with ABB's endurance envelope for the foundation.

    Parameters
    ----------
    wrench : array_like (N, 6) or BaseWrench
        Base wrench over the motion, columns fx, fy, fz (N), mx, my, mz (N m), in the base
        frame at its origin (a ``BaseWrench`` is read through its ``.wrench``).
    static_wrench : array_like (N, 6) or BaseWrench
        The wrench at rest in the same poses with the same payload (RNEA with v = a = 0).
    t : array_like (N,), optional
        Sample times, s, for the report's peak times.
    limits : EnduranceLimits, optional
        Default: ABB's IRB 4600 values.

    Returns
    -------
    EnduranceReport
        Forces and torque z from the dynamic part (wrench - static), the bending torque
        from the full wrench, as ABB's table defines them.
    """
    w = _wrench_array("wrench", wrench)
    ws = _wrench_array("static_wrench", static_wrench)
    if w.shape != ws.shape:
        raise ParameterError(f"wrench {w.shape} and static_wrench {ws.shape} differ in shape")
    if w.shape[0] == 0:
        raise ParameterError("wrench has no samples")
    lim = EnduranceLimits() if limits is None else limits
    d = w - ws
    series = {
        "force_xy": np.hypot(d[:, 0], d[:, 1]),
        "force_z": np.abs(d[:, 2]),
        "torque_xy": np.hypot(w[:, 3], w[:, 4]),
        "torque_z": np.abs(d[:, 5]),
    }
    if t is not None:
        t = np.asarray(t, dtype=float).ravel()
        if t.shape != (w.shape[0],):
            raise ParameterError(f"t has {t.size} samples, the wrench {w.shape[0]}")
    idx = {k: int(np.argmax(v)) for k, v in series.items()}
    t_peak = {k: (float(t[i]) if t is not None else i) for k, i in idx.items()}
    return EnduranceReport(
        peak_force_xy=float(series["force_xy"][idx["force_xy"]]),
        peak_force_z=float(series["force_z"][idx["force_z"]]),
        peak_torque_xy=float(series["torque_xy"][idx["torque_xy"]]),
        peak_torque_z=float(series["torque_z"][idx["torque_z"]]),
        t_peak=t_peak, limits=lim,
    )


def at_rest(trajectory: Trajectory) -> Trajectory:
    """The same poses and payload with zero velocity and acceleration (for static wrenches)."""
    zeros = np.zeros_like(trajectory.q)
    return replace(trajectory, dq=zeros, ddq=zeros.copy(),
                   meta={**trajectory.meta, "at_rest": True})


def cycle_endurance(robot, trajectory: Trajectory, *, payload=None,
                    method: str = "fixed") -> EnduranceReport:
    """Endurance check of a trajectory's base wrench (dynamic vs at rest, same payload).

    Parameters
    ----------
    robot : RobotModel
        The robot (as for ``robot.wrench.base_wrench``).
    trajectory : Trajectory
        Motion, with its ``payload_kg`` column.
    payload : Payload, optional
        Payload geometry passed on to ``base_wrench``.
    method : {"fixed", "freeflyer"}
        Base-wrench method of ``robot.wrench.base_wrench``.

    Returns
    -------
    EnduranceReport
    """
    from robot.wrench import base_wrench  # late: the wrench module builds on this package

    moving = base_wrench(robot, trajectory, payload=payload, method=method)
    static = base_wrench(robot, at_rest(trajectory), payload=payload, method=method)
    return endurance_check(moving, static, t=trajectory.t)
