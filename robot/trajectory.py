"""Joint trajectories: the :class:`Trajectory` container shared by every generator
(Fourier excitation, bricklaying cycles, CSV files) and consumer (base wrench, leg loads).

Arrays are shaped (time, joint). SI units: t in s, q in rad, dq in rad/s, ddq in rad/s^2,
payload_kg in kg (mass held at the tool frame at each sample; None means no payload).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Trajectory:
    """A sampled joint-space trajectory.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time, s, strictly increasing.
    q, dq, ddq : ndarray, shape (N, n)
        Joint positions (rad), velocities (rad/s) and accelerations (rad/s^2).
    payload_kg : ndarray, shape (N,), optional
        Payload mass held at the tool frame, kg; None for no payload.
    joint_names : tuple of str
        Names of the n joints, in column order.
    meta : dict
        How the trajectory was made (generator and its parameters), for sidecars.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    payload_kg: np.ndarray | None = None
    joint_names: tuple[str, ...] = ()
    meta: dict = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_joints(self) -> int:
        return int(self.q.shape[1])
