"""The operating point a platform run starts from: the paper's assumed one, or a leveled
machine's (the lock of an ``rbs-hsd level`` or ``rbs-hsd machine run`` file).

The paper's point (``None`` wherever an operating point is taken) is every leg at the
parameters' p_B0 with the least-squares split of the static load (or a given twist). A
leveled machine's is what its own process left: each leg's axial load, stroke and
rod-side pressure at the verified lock, and the static generalised force it was leveled
under. A run whose robot starts in another pose than the leveling's keeps the leveled
twist and re-splits the legs for its own static load (:meth:`OperatingPoint.start_for`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rbs_base.errors import ParameterError


@dataclass(frozen=True)
class OperatingPoint:
    """A leveled machine's state for the platform's runs.

    Attributes
    ----------
    static_loads : tuple of float
        Each leg's axial load at the lock, N, compression positive.
    leg_changes : tuple of dict
        Each leg's parameter changes (``HSDParams.replace`` keys: ``actuator.y_s`` m,
        ``p_B0`` Pa gauge; from a machine run also ``accumulator.p0`` Pa gauge and
        ``accumulator.T_charge`` K).
    Q_static : tuple of float
        The static generalised force it was leveled under (N, N m, N m).
    source : dict
        Where it came from (file, lock time, strokes, pressures: the sidecars' record).
    """

    static_loads: tuple
    leg_changes: tuple
    Q_static: tuple
    source: dict = field(default_factory=dict)

    def with_rod_pressure(self, p_B: float) -> OperatingPoint:
        """The same with every leg's rod side at p_B (Pa gauge; a rod-side preload)."""
        return OperatingPoint(static_loads=self.static_loads,
                              leg_changes=tuple({**c, "p_B0": float(p_B)}
                                                for c in self.leg_changes),
                              Q_static=self.Q_static, source=self.source)

    def model_params(self, params):
        """The mean leg at this point (``params`` with each leg change averaged over the
        legs: stroke, p_B, precharge): the one-leg model a decentralised controller
        predicts each leg with (the legs' own differences are its model error)."""
        keys = set().union(*self.leg_changes) if self.leg_changes else set()
        mean = {k: float(np.mean([c[k] for c in self.leg_changes])) for k in sorted(keys)
                if all(k in c for c in self.leg_changes)}
        return params.replace(**mean)

    def start_for(self, *, platform, Q_static) -> tuple:
        """(static_loads, twist, note) a run with static generalised force ``Q_static``
        starts with: the leveled loads when it is the leveling's (the robot in the same
        pose), else the leveled twist with the legs re-split for it (and a note saying by
        how much each leg's load moved).

        Raises
        ------
        ParameterError
            The leveled loads do not carry this platform under the leveling's load.
        """
        from hydraulics.platform import static_leg_forces

        Q_level = np.asarray(self.Q_static, dtype=float)
        st = static_leg_forces(platform=platform, Q0=Q_level,
                               static_loads=list(self.static_loads))
        if np.allclose(np.asarray(Q_static, dtype=float), Q_level, rtol=1e-9, atol=1e-6):
            return list(self.static_loads), None, None
        moved = static_leg_forces(platform=platform, Q0=Q_static, twist=st.twist).forces
        note = (f"the case starts with the robot in another pose than the leveling's: the "
                f"legs' static loads are re-split for it keeping the leveled twist "
                f"{st.twist:.4g} N (each leg within {np.max(np.abs(moved - st.forces)):.4g} N "
                "of the leveled load)")
        return None, st.twist, note

    def run_arguments(self, *, platform, Q_static) -> dict:
        """The keyword arguments of :func:`hydraulics.platform_sim.simulate_platform` /
        ``platform_setup`` that start a run here (``static_loads``, ``twist``,
        ``leg_changes``)."""
        loads, twist, _ = self.start_for(platform=platform, Q_static=Q_static)
        return {"static_loads": loads, "twist": twist, "leg_changes": list(self.leg_changes)}


def operating_point_from_lock(*, static_loads, strokes, pB, Q_static,
                              source: dict | None = None, precharge=None,
                              T_charge: float | None = None) -> OperatingPoint:
    """An :class:`OperatingPoint` from a lock's legs (N, m, Pa gauge; four each); with
    ``precharge`` (Pa gauge per leg, at the gas temperature ``T_charge``, K) the legs'
    own accumulators too (a machine run's: its precharges may not be the file's)."""
    loads = tuple(float(v) for v in static_loads)
    if len(loads) != len(strokes) or len(loads) != len(pB):
        raise ParameterError("an operating point needs one load, stroke and p_B per leg")
    changes = tuple({"actuator.y_s": float(y), "p_B0": float(p)}
                    for y, p in zip(strokes, pB, strict=True))
    if precharge is not None:
        if len(precharge) != len(loads) or T_charge is None:
            raise ParameterError("a precharge per leg and its gas temperature")
        changes = tuple({**c, "accumulator.p0": float(p0), "accumulator.T_charge": float(T_charge)}
                        for c, p0 in zip(changes, precharge, strict=True))
    return OperatingPoint(static_loads=loads, leg_changes=changes,
                          Q_static=tuple(float(v) for v in Q_static), source=source or {})


__all__ = ["OperatingPoint", "operating_point_from_lock"]
