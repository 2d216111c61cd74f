"""Point-to-point joint-space time parametrisation between waypoints.

Each segment moves all joints from one waypoint to the next along the straight line in
joint space, ``q(t) = q_a + (q_b - q_a) s(t)``, with one normalised profile ``s`` shared by
every joint, so the joints start and stop together (synchronised motion, as an industrial
controller does for a joint move). Two profiles:

``"trapezoidal"``
    Trapezoidal velocity: constant acceleration for ``t_acc``, cruise, constant deceleration
    for ``t_acc``. Velocity is continuous, acceleration has steps (infinite jerk) at the four
    corners. Normalised peaks: ``s' = 1 / (T - t_acc)``, ``s'' = 1 / (t_acc (T - t_acc))``.
``"quintic"`` (alias ``"minimum_jerk"``)
    ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``, ``tau = t / T``: the minimum-jerk rest-to-rest
    motion (Flash & Hogan 1985); zero velocity and acceleration at both ends. Normalised
    peaks: ``s' = 15 / (8 T)`` at ``tau = 1/2``, ``s'' = 10 / (sqrt(3) T^2)`` (5.7735 / T^2)
    at ``tau = (3 - sqrt(3)) / 6``.

The duration of a segment is the least that keeps every joint within its speed and
acceleration limits (the slowest joint sets it). ``speed_fraction`` f is a time scaling
of the full-speed motion: velocity limits are multiplied by f and acceleration limits by
f^2, so every segment lasts exactly 1/f times its full-speed duration and the inertial
part of the joint torques and of the base wrench (accelerations and velocity products
alike) scales exactly with f^2.

Dwell segments hold a waypoint for a given time. Segment durations are rounded up to a
whole number of sample periods (``quantize=True``) so every segment boundary, and every
event placed on it, falls on a sample; rounding up only lowers speeds and accelerations.
q, dq and ddq are evaluated analytically at the samples; nothing is differentiated
numerically. Default sampling rate 1 kHz: well above the motion's bandwidth (a few Hz)
and the rate of the leg-load and hydraulic models downstream, and the rate at which an
ABB IRC5 controller's joint servo references are commonly quoted (assumption).

SI units throughout: s, rad, rad/s, rad/s^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rbs_base.errors import ParameterError

#: Profile names accepted by this module; "minimum_jerk" is the same polynomial as "quintic".
PROFILES = ("trapezoidal", "quintic", "minimum_jerk")

#: Peak of |s''| T^2 for the quintic rest-to-rest profile: 10 / sqrt(3).
QUINTIC_PEAK_ACC = 10.0 / math.sqrt(3.0)
#: Peak of |s'| T for the quintic rest-to-rest profile: 15 / 8.
QUINTIC_PEAK_VEL = 15.0 / 8.0

DEFAULT_RATE_HZ = 1000.0


def _canonical_profile(profile: str) -> str:
    if profile not in PROFILES:
        raise ParameterError(f"unknown time profile {profile!r}; expected one of {PROFILES}")
    return "quintic" if profile == "minimum_jerk" else profile


def _positive_vector(name: str, value, n: int) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ParameterError(f"{name} must be finite and > 0 for every joint, got {arr.tolist()}")
    return arr


def _check_fraction(name: str, value: float) -> float:
    value = float(value)
    if not (0.0 < value <= 1.0):
        raise ParameterError(f"{name} must be in (0, 1], got {value}")
    return value


def _check_rate(rate_hz: float) -> float:
    """Sampling rate as a float, Hz, checked finite and > 0."""
    rate_hz = float(rate_hz)
    if not (np.isfinite(rate_hz) and rate_hz > 0.0):
        raise ParameterError(f"rate_hz must be finite and > 0, got {rate_hz}")
    return rate_hz


@dataclass(frozen=True)
class SegmentTiming:
    """Least duration of one synchronised point-to-point move.

    Attributes
    ----------
    duration : float
        Segment duration T, s.
    accel_time : float
        Trapezoid: acceleration (= deceleration) time t_acc, s, with 0 < t_acc <= T/2;
        quintic: 0 (unused).
    limiting_joint : int
        Index of the joint whose limit sets T (-1 for a zero-length move).
    """

    duration: float
    accel_time: float
    limiting_joint: int


def segment_timing(*, q_start, q_end, v_max, a_max, profile: str = "quintic") -> SegmentTiming:
    """Least duration of a synchronised move from ``q_start`` to ``q_end``.

    Parameters
    ----------
    q_start, q_end : array_like, shape (n,)
        Joint positions at the ends, rad.
    v_max : array_like, shape (n,) or scalar
        Joint speed limits, rad/s (already multiplied by any speed fraction).
    a_max : array_like, shape (n,) or scalar
        Joint acceleration limits, rad/s^2 (already scaled).
    profile : {"trapezoidal", "quintic", "minimum_jerk"}
        Normalised profile shared by all joints.

    Returns
    -------
    SegmentTiming
        For the trapezoid the pair (T, t_acc) minimises T subject to
        ``|d_i| / (T - t_acc) <= v_i`` and ``|d_i| / (t_acc (T - t_acc)) <= a_i`` for all i:
        with ``T_v = max |d_i|/v_i`` and ``K = max |d_i|/a_i``, a triangle
        ``T = 2 sqrt(K)`` if ``T_v^2 <= K``, else ``T = T_v + K / T_v``, ``t_acc = K / T_v``.
        For the quintic, ``T = max_i max(15/8 |d_i|/v_i, sqrt(10/sqrt(3) |d_i|/a_i))``.
    """
    profile = _canonical_profile(profile)
    q0 = np.asarray(q_start, dtype=float).ravel()
    q1 = np.asarray(q_end, dtype=float).ravel()
    if q0.shape != q1.shape:
        raise ParameterError(f"q_start has {q0.size} joints but q_end has {q1.size}")
    if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(q1))):
        raise ParameterError("waypoints must be finite (NaN or inf found)")
    n = q0.size
    v = _positive_vector("v_max", v_max, n)
    a = _positive_vector("a_max", a_max, n)
    d = np.abs(q1 - q0)
    if not np.any(d > 0.0):
        return SegmentTiming(duration=0.0, accel_time=0.0, limiting_joint=-1)
    if profile == "quintic":
        per_joint = np.maximum(QUINTIC_PEAK_VEL * d / v, np.sqrt(QUINTIC_PEAK_ACC * d / a))
        j = int(np.argmax(per_joint))
        return SegmentTiming(duration=float(per_joint[j]), accel_time=0.0, limiting_joint=j)
    tv_i = d / v
    k_i = d / a
    t_v, k = float(tv_i.max()), float(k_i.max())
    if t_v * t_v <= k:
        ta = math.sqrt(k)
        return SegmentTiming(duration=2.0 * ta, accel_time=ta, limiting_joint=int(np.argmax(k_i)))
    # cruise phase: the joint with the largest d/v runs at its speed limit
    return SegmentTiming(duration=t_v + k / t_v, accel_time=k / t_v,
                         limiting_joint=int(np.argmax(tv_i)))


@dataclass(frozen=True)
class Segment:
    """One segment of a joint schedule (a move or a dwell).

    Attributes
    ----------
    t_start : float
        Start time, s.
    duration : float
        Duration T, s (> 0).
    q_start, q_end : ndarray, shape (n,)
        Joint positions at the ends, rad (equal for a dwell).
    profile : str
        "trapezoidal", "quintic" or "dwell".
    accel_time : float
        Trapezoid acceleration time t_acc, s (0 for the others).
    label : str
        What the segment does (e.g. "pick -> lift"), for metadata and plots.
    """

    t_start: float
    duration: float
    q_start: np.ndarray
    q_end: np.ndarray
    profile: str
    accel_time: float = 0.0
    label: str = ""

    @property
    def t_end(self) -> float:
        """End time, s."""
        return self.t_start + self.duration


@dataclass(frozen=True)
class SampledMotion:
    """Joint motion sampled at a fixed rate.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time, s, uniformly spaced from 0.
    q, dq, ddq : ndarray, shape (N, n)
        Joint positions (rad), velocities (rad/s), accelerations (rad/s^2), analytic.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray


@dataclass(frozen=True)
class JointSchedule:
    """A chain of point-to-point moves and dwells, contiguous in time from t = 0.

    Attributes
    ----------
    segments : tuple of Segment
        In time order; each starts where the previous one ends.
    arrival_times : tuple of float
        Time at which each waypoint is reached (before its dwell), s; empty when the
        schedule was not built from waypoints.
    """

    segments: tuple[Segment, ...]
    arrival_times: tuple[float, ...] = ()

    @property
    def duration(self) -> float:
        """Total duration, s."""
        return self.segments[-1].t_end if self.segments else 0.0

    def evaluate(self, t) -> SampledMotion:
        """Analytic q, dq, ddq at the times ``t``.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times, s, within [0, duration]. A time on a boundary belongs to the later
            segment (both give the same q and dq; a trapezoid's ddq is one-sided there).

        Returns
        -------
        SampledMotion
        """
        if not self.segments:
            raise ParameterError("cannot evaluate an empty joint schedule")
        t = np.asarray(t, dtype=float).ravel()
        total = self.duration
        if t.size and (t.min() < -1e-12 or t.max() > total + 1e-9):
            raise ParameterError(
                f"evaluation times must lie in [0, {total:.6g}] s, got [{t.min():.6g}, {t.max():.6g}]"
            )
        starts = np.array([s.t_start for s in self.segments])
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.segments) - 1)
        n = self.segments[0].q_start.size
        q = np.empty((t.size, n))
        dq = np.empty_like(q)
        ddq = np.empty_like(q)
        for k, seg in enumerate(self.segments):
            m = idx == k
            if not np.any(m):
                continue
            s, ds, dds = normalised_profile(
                profile=seg.profile, t=t[m] - seg.t_start, duration=seg.duration,
                accel_time=seg.accel_time,
            )
            dist = seg.q_end - seg.q_start
            q[m] = seg.q_start + np.outer(s, dist)
            dq[m] = np.outer(ds, dist)
            ddq[m] = np.outer(dds, dist)
        return SampledMotion(t=t, q=q, dq=dq, ddq=ddq)

    def sample(self, *, rate_hz: float = DEFAULT_RATE_HZ) -> SampledMotion:
        """Sample the schedule uniformly from 0 to its end (both included).

        Parameters
        ----------
        rate_hz : float
            Sampling rate, Hz (default 1000).
        """
        rate_hz = _check_rate(rate_hz)
        n_samples = int(math.floor(self.duration * rate_hz + 1e-6)) + 1
        t = np.arange(n_samples) / rate_hz
        return self.evaluate(np.minimum(t, self.duration))


def normalised_profile(*, profile: str, t, duration: float, accel_time: float = 0.0):
    """Normalised path parameter s(t) in [0, 1] and its time derivatives.

    Parameters
    ----------
    profile : {"trapezoidal", "quintic", "minimum_jerk", "dwell"}
        Profile shape; "dwell" holds s = 0.
    t : array_like
        Time since the segment start, s, in [0, duration].
    duration : float
        Segment duration T, s (> 0).
    accel_time : float
        Trapezoid acceleration time t_acc, s, 0 < t_acc <= T/2.

    Returns
    -------
    s, ds, dds : ndarray
        s (1), ds/dt (1/s), d^2s/dt^2 (1/s^2).
    """
    t = np.asarray(t, dtype=float)
    T = float(duration)
    if not T > 0.0:
        raise ParameterError(f"segment duration must be > 0 s, got {T}")
    if profile == "dwell":
        z = np.zeros_like(t)
        return z, z.copy(), z.copy()
    profile = _canonical_profile(profile)
    if profile == "quintic":
        tau = np.clip(t / T, 0.0, 1.0)
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / T**2
        return s, ds, dds
    ta = float(accel_time)
    if not (0.0 < ta <= 0.5 * T * (1.0 + 1e-12)):
        raise ParameterError(f"trapezoid acceleration time must be in (0, T/2] = (0, {T / 2:.6g}] s, got {ta}")
    ta = min(ta, 0.5 * T)
    vp = 1.0 / (T - ta)
    acc = vp / ta
    tt = np.clip(t, 0.0, T)
    rise = tt < ta
    fall = tt > T - ta
    s = np.where(rise, 0.5 * acc * tt**2, 0.5 * acc * ta**2 + vp * (tt - ta))
    s = np.where(fall, 1.0 - 0.5 * acc * (T - tt) ** 2, s)
    ds = np.where(rise, acc * tt, np.where(fall, acc * (T - tt), vp))
    dds = np.where(rise, acc, np.where(fall, -acc, 0.0))
    return s, ds, dds


def plan_schedule(
    *,
    waypoints,
    v_max,
    a_max,
    profile: str = "quintic",
    speed_fraction: float = 1.0,
    dwell_s=None,
    labels=None,
    rate_hz: float = DEFAULT_RATE_HZ,
    quantize: bool = True,
) -> JointSchedule:
    """Time-parametrise a chain of joint-space waypoints, each segment as fast as allowed.

    Parameters
    ----------
    waypoints : array_like, shape (K, n)
        Joint positions to pass through, rad, K >= 2; the motion stops at each one.
    v_max : array_like, shape (n,)
        Joint speed limits at 100 % speed, rad/s.
    a_max : array_like, shape (n,)
        Joint acceleration limits at 100 % speed, rad/s^2.
    profile : {"trapezoidal", "quintic", "minimum_jerk"}
        Velocity profile of every move.
    speed_fraction : float
        Time scaling f in (0, 1]: speed limits times f, acceleration limits times f^2.
    dwell_s : array_like, shape (K,), optional
        Time to hold each waypoint after arriving there (index 0: before the first move), s,
        >= 0. Default: no dwells.
    labels : sequence of str, shape (K,), optional
        Names of the waypoints, used in segment labels.
    rate_hz : float
        Sampling rate the durations are rounded to, Hz.
    quantize : bool
        Round every duration up to a whole number of sample periods (see module notes).

    Returns
    -------
    JointSchedule
        Moves of zero length are skipped (only their dwell is kept).
    """
    profile = _canonical_profile(profile)
    wp = _checked_waypoints(waypoints)
    k_pts, n = wp.shape
    f = _check_fraction("speed_fraction", speed_fraction)
    v = _positive_vector("v_max", v_max, n) * f
    a = _positive_vector("a_max", a_max, n) * f * f
    dwell = _checked_dwells(dwell_s, k_pts)
    names = [f"wp{i}" for i in range(k_pts)] if labels is None else [str(x) for x in labels]
    if len(names) != k_pts:
        raise ParameterError(f"labels must name the {k_pts} waypoints, got {len(names)}")
    chain = _SegmentChain(rate_hz=_check_rate(rate_hz), quantize=quantize)
    arrivals = [0.0]
    chain.add_dwell(wp[0], float(dwell[0]), names[0])
    for i in range(1, k_pts):
        timing = segment_timing(q_start=wp[i - 1], q_end=wp[i], v_max=v, a_max=a, profile=profile)
        if timing.duration > 0.0:
            chain.add_move(wp[i - 1], wp[i], timing, profile, f"{names[i - 1]} -> {names[i]}")
        arrivals.append(chain.t)
        chain.add_dwell(wp[i], float(dwell[i]), names[i])
    if not chain.segments:
        raise ParameterError("the waypoints are all equal and no dwell is given: nothing to time")
    return JointSchedule(segments=tuple(chain.segments), arrival_times=tuple(arrivals))


def _checked_waypoints(waypoints) -> np.ndarray:
    """Waypoints as a float array shaped (K >= 2, n), rad, checked finite."""
    wp = np.asarray(waypoints, dtype=float)
    if wp.ndim != 2 or wp.shape[0] < 2:
        raise ParameterError(f"waypoints must be shaped (K >= 2, n_joints), got {wp.shape}")
    if not np.all(np.isfinite(wp)):
        raise ParameterError("waypoints must be finite (NaN or inf found)")
    return wp


def _checked_dwells(dwell_s, k_pts: int) -> np.ndarray:
    """Dwell time of each of the ``k_pts`` waypoints, s, checked finite and >= 0 (None: 0)."""
    dwell = np.zeros(k_pts) if dwell_s is None else np.asarray(dwell_s, dtype=float).ravel()
    if dwell.shape != (k_pts,) or not np.all(np.isfinite(dwell)) or np.any(dwell < 0.0):
        raise ParameterError(f"dwell_s must be {k_pts} finite values >= 0 s, got {dwell.tolist()}")
    return dwell


class _SegmentChain:
    """Segments of :func:`plan_schedule` laid end to end on a clock starting at 0 s.

    With ``quantize`` every duration is rounded up to whole sample periods and the clock
    is advanced in whole samples (``t = ticks / rate_hz``), so segment boundaries coincide
    exactly with the sample times i / rate_hz instead of drifting by summed rounding.

    Parameters
    ----------
    rate_hz : float
        Sampling rate, Hz (checked > 0).
    quantize : bool
        Round durations up to whole sample periods.

    Attributes
    ----------
    segments : list of Segment
        The chain so far, in time order.
    t : float
        End of the chain, s (start of the next segment).
    """

    def __init__(self, *, rate_hz: float, quantize: bool) -> None:
        self.rate_hz = rate_hz
        self.dt = 1.0 / rate_hz
        self.quantize = quantize
        self.segments: list[Segment] = []
        self.t = 0.0
        self.ticks = 0

    def round_up(self, duration: float) -> float:
        """``duration``, s, rounded up to whole sample periods when quantizing."""
        if not self.quantize:
            return duration
        # the tolerance keeps an exact multiple from being bumped up by rounding noise
        return math.ceil(duration / self.dt - 1e-9) * self.dt

    def _append(self, segment: Segment) -> None:
        """Add ``segment`` (starting at :attr:`t`) and move the clock to its end."""
        self.segments.append(segment)
        if self.quantize:
            self.ticks += int(round(segment.duration * self.rate_hz))
            self.t = self.ticks / self.rate_hz
        else:
            self.t += segment.duration

    def add_dwell(self, q: np.ndarray, duration: float, name: str) -> None:
        """Hold ``q`` (rad) for ``duration`` (s, rounded up); nothing for a zero dwell."""
        T = self.round_up(duration)
        if T > 0.0:
            self._append(Segment(t_start=self.t, duration=T, q_start=q.copy(), q_end=q.copy(),
                                 profile="dwell", label=f"dwell at {name}"))

    def add_move(self, q_a: np.ndarray, q_b: np.ndarray, timing: SegmentTiming, profile: str,
                 label: str) -> None:
        """Move from ``q_a`` to ``q_b`` (rad) in the least duration ``timing``, rounded up.

        Stretching the duration keeps the trapezoid's shape (t_acc / T), so speeds and
        accelerations only fall.
        """
        T = self.round_up(timing.duration)
        ta = timing.accel_time * T / timing.duration if profile == "trapezoidal" else 0.0
        self._append(Segment(t_start=self.t, duration=T, q_start=q_a.copy(), q_end=q_b.copy(),
                             profile=profile, accel_time=ta, label=label))
