"""Joint limits of a robot: position range, speed and acceleration.

Ranges and speeds come from the URDF ``<limit>`` tags. Accelerations are not part of a
URDF and ABB publishes none for the IRB 4600, so they are assumptions (see
:data:`IRB4600_ACCELERATION` and :func:`default_acceleration`) that the caller may
override.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rbs_base.errors import ModelError

#: [ASSUMPTION] IRB-4600 joint acceleration limits, rad/s^2, axes 1-6. ABB publishes no
#: acceleration limits; the real robot reaches its top speeds (3.05 rad/s on axes 1-3,
#: 4.36-6.28 rad/s on axes 4-6) in about 0.3 s, which gives about 10 rad/s^2 on axes 1-3
#: and 15-21 rad/s^2 on axes 4-6. Required of these limits: no less than 10 rad/s^2 on
#: axes 1-3 and 20 rad/s^2 on axes 4-6.
IRB4600_ACCELERATION = (10.0, 10.0, 10.0, 20.0, 20.0, 20.0)

#: [ASSUMPTION] Time in which a robot without published acceleration limits reaches its
#: top joint speed, s; its default acceleration limit is velocity / this time.
TIME_TO_TOP_SPEED = 0.3


def default_acceleration(velocity: np.ndarray) -> np.ndarray:
    """Default acceleration limits for a robot that publishes none.

    Parameters
    ----------
    velocity : ndarray, shape (n,)
        Joint speed limits, rad/s (or m/s for prismatic joints).

    Returns
    -------
    ndarray, shape (n,)
        ``velocity / TIME_TO_TOP_SPEED`` in rad/s^2 (m/s^2): the joint reaches its top
        speed in 0.3 s, as the IRB 4600 does [ASSUMPTION]. Infinite speed limits give
        infinite acceleration limits (not checked).
    """
    return np.asarray(velocity, dtype=float) / TIME_TO_TOP_SPEED


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Per-joint limits, arrays shaped (n,), in joint order.

    Attributes
    ----------
    lower, upper : ndarray
        Position range, rad (m for prismatic joints). From the URDF.
    velocity : ndarray
        Speed limit (absolute value), rad/s. From the URDF; ``inf`` where the URDF gives
        none (0 or missing).
    acceleration : ndarray
        Acceleration limit (absolute value), rad/s^2. An assumption (see module doc).
    joint_names : tuple of str
        Joint names, in column order.
    source : str
        Where the numbers come from, for sidecars.
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    joint_names: tuple[str, ...] = ()
    source: str = ""

    def __post_init__(self) -> None:
        arrays = {}
        for name in ("lower", "upper", "velocity", "acceleration"):
            a = np.array(getattr(self, name), dtype=float).reshape(-1)
            a.setflags(write=False)
            arrays[name] = a
            object.__setattr__(self, name, a)
        n = arrays["lower"].size
        if any(a.size != n for a in arrays.values()):
            raise ModelError(
                "JointLimits: lower, upper, velocity and acceleration must have the same "
                f"length (got {[a.size for a in arrays.values()]})"
            )
        if self.joint_names and len(self.joint_names) != n:
            raise ModelError(
                f"JointLimits: {len(self.joint_names)} joint names for {n} joints"
            )
        if np.isnan(np.concatenate(list(arrays.values()))).any():
            raise ModelError("JointLimits: NaN limit")
        bad = np.flatnonzero(arrays["lower"] > arrays["upper"])
        if bad.size:
            i = int(bad[0])
            raise ModelError(
                f"JointLimits: joint {self._name(i)} has lower limit {arrays['lower'][i]} "
                f"above upper limit {arrays['upper'][i]}"
            )
        for name in ("velocity", "acceleration"):
            bad = np.flatnonzero(arrays[name] <= 0)
            if bad.size:
                i = int(bad[0])
                raise ModelError(
                    f"JointLimits: joint {self._name(i)} has non-positive {name} limit "
                    f"{arrays[name][i]}"
                )

    def _name(self, i: int) -> str:
        return self.joint_names[i] if self.joint_names else f"q{i + 1}"

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.lower.size)

    def joint_label(self, i: int) -> str:
        """Human-readable name of joint ``i`` (0-based): ``"q3 (joint_3)"``."""
        if self.joint_names:
            return f"q{i + 1} ({self.joint_names[i]})"
        return f"q{i + 1}"

    def with_acceleration(self, acceleration) -> JointLimits:
        """A copy with other acceleration limits (rad/s^2, shape (n,) or scalar)."""
        acc = np.broadcast_to(np.asarray(acceleration, dtype=float), self.lower.shape)
        return JointLimits(
            lower=self.lower, upper=self.upper, velocity=self.velocity,
            acceleration=acc.copy(), joint_names=self.joint_names,
            source=self.source + "; acceleration overridden",
        )

    def scaled(self, fraction: float) -> JointLimits:
        """Limits shrunk to ``fraction`` of the range (about its middle), speed and
        acceleration; useful to keep a generated trajectory well inside the robot's limits.
        """
        if not 0 < fraction <= 1:
            raise ModelError(f"JointLimits.scaled: fraction must be in (0, 1], got {fraction}")
        mid = 0.5 * (self.lower + self.upper)
        half = 0.5 * (self.upper - self.lower) * fraction
        return JointLimits(
            lower=mid - half, upper=mid + half, velocity=self.velocity * fraction,
            acceleration=self.acceleration * fraction, joint_names=self.joint_names,
            source=f"{self.source}; scaled by {fraction}",
        )

    def as_dict(self) -> dict:
        """Plain-dict form for JSON sidecars (units in the keys)."""
        return {
            "joint_names": list(self.joint_names),
            "lower_rad": self.lower.tolist(),
            "upper_rad": self.upper.tolist(),
            "velocity_rad_s": self.velocity.tolist(),
            "acceleration_rad_s2": self.acceleration.tolist(),
            "source": self.source,
        }
