"""Load profiles of one lifting actuator: the static weight load W and the shock force F(t).

The hydraulic model (paper Eq. 47) is driven by F_L(t) = W + F(t) along the cylinder
axis, compression positive. A :class:`LoadProfile` holds one; it comes from a robot
trajectory (:meth:`loads.legloads.LegLoads.profile`) or from the synthetic shocks here.

Sampling: every synthetic profile is sampled on t_k = k / rate, k = 0..round(t_end rate).
Switching times are rounded to the nearest sample; a force is "on" for
start <= t_k < start + duration. An instantaneous change therefore sits between two
samples; a consumer that interpolates linearly sees a ramp one sample (1 ms at the
default 1 kHz) long.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from rbs_base.errors import ParameterError

DEFAULT_W = 7500.0
"""Static weight load per actuator, N: the hydraulics model's stand-alone default."""
DEFAULT_AMPLITUDE = 1000.0
"""Shock force, N: the F = 1000 N of paper Figures 11-13."""
DEFAULT_RATE = 1000.0
"""Sample rate, Hz."""
DEFAULT_T_END = 2.0
"""Profile length, s (assumption: long enough for the damped response to settle)."""
DEFAULT_START = 0.1
"""Time of the first shock, s (assumption: a short rest before it sets p_set)."""
DEFAULT_DURATION = 0.2
"""Duration of a pulse, s (assumption)."""
DEFAULT_SEED = 20240611
"""Seed of :func:`irregular`."""

UNITS = {"t": "s", "W": "N", "F": "N"}


#: A static load in tension: refused (a supporting leg carries compression).
_TENSION = ("static load W = {W:g} N is in tension: a supporting leg carries compression "
            "(W >= 0 N, compression positive)")


@dataclass(frozen=True)
class LoadProfile:
    """Load on one actuator, along its axis, compression positive.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time, s, strictly increasing.
    W : float
        Static weight load, N.
    F : ndarray, shape (N,)
        Shock force, N.
    meta : dict
        How it was made (kind and parameters), for sidecars.
    """

    t: np.ndarray
    W: float
    F: np.ndarray
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        F = np.asarray(self.F, dtype=float)
        if t.ndim != 1 or F.shape != t.shape or t.size == 0:
            raise ParameterError(f"t and F must be 1-D of equal non-zero length ({t.shape}, {F.shape})")
        if not (np.isfinite(t).all() and np.isfinite(F).all() and math.isfinite(self.W)):
            raise ParameterError("t, W and F must be finite")
        if t.size > 1 and (np.diff(t) <= 0).any():
            raise ParameterError("t must be strictly increasing")
        if self.W < 0:
            raise ParameterError(_TENSION.format(W=self.W))
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "F", F + 0.0)  # -0.0 (a negative amplitude times 0) -> 0.0
        object.__setattr__(self, "W", float(self.W))

    @property
    def F_L(self) -> np.ndarray:
        """Total load F_L = W + F (paper Eq. 47), N, shape (N,)."""
        return self.W + self.F

    def to_dataframe(self) -> pd.DataFrame:
        """Columns t (s), W (N, constant), F (N)."""
        return pd.DataFrame({"t": self.t, "W": np.full(self.t.shape, self.W), "F": self.F})

    @classmethod
    def from_dataframe(cls, df: pd.DataFrame, *, source: str = "table") -> LoadProfile:
        """A profile from columns t (s), W (N, the same on every row), F (N).

        Raises
        ------
        ParameterError
            A W that varies (named with ``source``), or bad t, F (see the class).
        """
        if len(df) < 2:
            raise ParameterError(f"{source}: a load profile needs at least two samples (rows "
                                 f"of t, W, F); it has {len(df)}")
        W = df["W"].to_numpy(dtype=float)
        if (W != W[0]).any():
            raise ParameterError(f"{source}: column W (static load, N) must be constant")
        if W[0] < 0:
            raise ParameterError(f"{source}: column W: " + _TENSION.format(W=float(W[0])))
        return cls(t=df["t"].to_numpy(dtype=float), W=float(W[0]),
                   F=df["F"].to_numpy(dtype=float), meta={"source": source})


# --- synthetic shocks -------------------------------------------------------------

def _grid(t_end: float, rate: float) -> np.ndarray:
    if not (math.isfinite(rate) and rate > 0):
        raise ParameterError(f"rate = {rate!r} Hz must be > 0")
    if not (math.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end = {t_end!r} s must be > 0")
    n = int(round(t_end * rate))
    if n < 1:
        raise ParameterError(f"t_end = {t_end} s is shorter than one sample at {rate} Hz")
    return np.arange(n + 1) / rate


def _check_common(W: float, amplitude: float) -> None:
    if not math.isfinite(W):
        raise ParameterError(f"W = {W!r} N must be finite")
    if not math.isfinite(amplitude):
        raise ParameterError(f"amplitude = {amplitude!r} N must be finite")


def _check_window(start: float, duration: float | None, t_end: float) -> None:
    if not (math.isfinite(start) and 0 <= start < t_end):
        raise ParameterError(f"start = {start!r} s must be in [0, t_end = {t_end}) s")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ParameterError(f"duration = {duration!r} s must be > 0")


def _box(t: np.ndarray, rate: float, start: float, duration: float | None) -> np.ndarray:
    """1.0 for start <= t < start + duration (edges rounded to samples), else 0.0."""
    k = np.arange(t.size)
    k0 = int(round(start * rate))
    on = k >= k0
    if duration is not None:
        # At least one sample, so a very short pulse does not vanish.
        k1 = max(k0 + 1, int(round((start + duration) * rate)))
        on &= k < k1
    return on.astype(float)


def step(*, amplitude: float = DEFAULT_AMPLITUDE, start: float = DEFAULT_START,
         W: float = DEFAULT_W, t_end: float = DEFAULT_T_END,
         rate: float = DEFAULT_RATE) -> LoadProfile:
    """Step shock: F = amplitude from ``start`` on.

    Parameters
    ----------
    amplitude : float
        Step height, N (default 1000 N, paper Figs. 11-13).
    start : float
        Step time, s.
    W : float
        Static load, N (default 7.5 kN).
    t_end : float
        Last sample time, s.
    rate : float
        Sample rate, Hz (default 1 kHz).
    """
    _check_common(W, amplitude)
    t = _grid(t_end, rate)
    _check_window(start, None, t_end)
    return LoadProfile(t=t, W=W, F=amplitude * _box(t, rate, start, None),
                       meta=dict(kind="step", amplitude=amplitude, start=start, W=W,
                                 t_end=t_end, rate=rate))


def pulse(*, amplitude: float = DEFAULT_AMPLITUDE, start: float = DEFAULT_START,
          duration: float = DEFAULT_DURATION, W: float = DEFAULT_W,
          t_end: float = DEFAULT_T_END, rate: float = DEFAULT_RATE) -> LoadProfile:
    """Rectangular pulse: F = amplitude for start <= t < start + duration.

    Parameters
    ----------
    amplitude : float
        Pulse height, N.
    start : float
        Rise time, s.
    duration : float
        Pulse length, s (> 0; at least one sample).
    W : float
        Static load, N.
    t_end : float
        Last sample time, s.
    rate : float
        Sample rate, Hz.
    """
    _check_common(W, amplitude)
    t = _grid(t_end, rate)
    _check_window(start, duration, t_end)
    return LoadProfile(t=t, W=W, F=amplitude * _box(t, rate, start, duration),
                       meta=dict(kind="pulse", amplitude=amplitude, start=start,
                                 duration=duration, W=W, t_end=t_end, rate=rate))


def risefall(*, amplitude: float = DEFAULT_AMPLITUDE, fall_amplitude: float | None = None,
             start: float = DEFAULT_START, duration: float = DEFAULT_DURATION,
             W: float = DEFAULT_W, t_end: float = DEFAULT_T_END,
             rate: float = DEFAULT_RATE) -> LoadProfile:
    """Instantaneous rise and fall (our reading of paper Figure 16).

    The force jumps to +amplitude at ``start``, holds for ``duration``, jumps to
    ``fall_amplitude`` (default -amplitude: the load drops below its static value, as
    when the arm decelerates or lets go of a brick), holds for ``duration`` and returns
    to zero. The figure's curve is not in the text, so this shape is an assumption;
    ``fall_amplitude=0`` gives a rectangular pulse.

    Parameters
    ----------
    amplitude : float
        Height of the rise, N.
    fall_amplitude : float, optional
        Level after the fall, N; default -amplitude.
    start : float
        Time of the rise, s.
    duration : float
        Length of each of the two levels, s.
    W : float
        Static load, N.
    t_end : float
        Last sample time, s.
    rate : float
        Sample rate, Hz.
    """
    fall = -amplitude if fall_amplitude is None else fall_amplitude
    _check_common(W, amplitude)
    _check_common(W, fall)
    t = _grid(t_end, rate)
    _check_window(start, duration, t_end)
    F = amplitude * _box(t, rate, start, duration) + fall * _box(t, rate, start + duration, duration)
    return LoadProfile(t=t, W=W, F=F,
                       meta=dict(kind="risefall", amplitude=amplitude, fall_amplitude=fall,
                                 start=start, duration=duration, W=W, t_end=t_end, rate=rate))


def pulse_train(*, amplitude: float = DEFAULT_AMPLITUDE, start: float = DEFAULT_START,
                duration: float = 0.05, period: float = 0.25, count: int = 4,
                W: float = DEFAULT_W, t_end: float = DEFAULT_T_END,
                rate: float = DEFAULT_RATE) -> LoadProfile:
    """Train of ``count`` equal rectangular pulses, one every ``period``.

    Parameters
    ----------
    amplitude : float
        Pulse height, N.
    start : float
        Rise of the first pulse, s.
    duration : float
        Length of each pulse, s (< period).
    period : float
        Time between rises, s.
    count : int
        Number of pulses (>= 1); pulses beyond t_end are cut off.
    W : float
        Static load, N.
    t_end : float
        Last sample time, s.
    rate : float
        Sample rate, Hz.
    """
    _check_common(W, amplitude)
    t = _grid(t_end, rate)
    _check_window(start, duration, t_end)
    if not (isinstance(count, (int, np.integer)) and count >= 1):
        raise ParameterError(f"count = {count!r} must be an integer >= 1")
    if not (math.isfinite(period) and period > duration):
        raise ParameterError(f"period = {period!r} s must be > duration = {duration} s")
    box = np.zeros_like(t)
    for j in range(int(count)):
        s = start + j * period
        if s >= t_end:
            break
        box += _box(t, rate, s, duration)
    return LoadProfile(t=t, W=W, F=amplitude * box,
                       meta=dict(kind="pulse_train", amplitude=amplitude, start=start,
                                 duration=duration, period=period, count=int(count), W=W,
                                 t_end=t_end, rate=rate))


def irregular(*, count: int = 10, amplitude_range: tuple[float, float] = (-1000.0, 1000.0),
              duration_range: tuple[float, float] = (0.01, 0.2), seed: int = DEFAULT_SEED,
              W: float = DEFAULT_W, t_end: float = 5.0,
              rate: float = DEFAULT_RATE) -> LoadProfile:
    """Irregular shocks (paper Figure 15): rectangular pulses at random times.

    With ``rng = numpy.random.default_rng(seed)``, in this order: ``count`` amplitudes
    uniform in ``amplitude_range``, ``count`` durations uniform in ``duration_range``,
    ``count`` start times uniform in [0, t_end - max(duration_range)). Overlapping pulses
    add. The same seed gives the same profile.

    Parameters
    ----------
    count : int
        Number of shocks (default 10).
    amplitude_range : (float, float)
        Amplitude bounds, N (default -1000 to +1000 N).
    duration_range : (float, float)
        Duration bounds, s (default 0.01 to 0.2 s).
    seed : int
        Random seed (default 20240611).
    W : float
        Static load, N.
    t_end : float
        Last sample time, s (default 5 s).
    rate : float
        Sample rate, Hz.
    """
    _check_common(W, 0.0)
    t = _grid(t_end, rate)
    if not (isinstance(count, (int, np.integer)) and count >= 1):
        raise ParameterError(f"count = {count!r} must be an integer >= 1")
    if count > t.size:
        raise ParameterError(f"count = {count} shocks is more than the {t.size} samples of "
                             f"t_end = {t_end:g} s at {rate:g} Hz")
    a_lo, a_hi = (float(v) for v in amplitude_range)
    d_lo, d_hi = (float(v) for v in duration_range)
    if not (math.isfinite(a_lo) and math.isfinite(a_hi) and a_lo <= a_hi):
        raise ParameterError(f"amplitude_range = {amplitude_range!r} N must be finite, low <= high")
    if not (0 < d_lo <= d_hi and math.isfinite(d_hi)):
        raise ParameterError(f"duration_range = {duration_range!r} s must satisfy 0 < low <= high")
    if d_hi >= t_end:
        raise ParameterError(f"longest duration {d_hi} s must be < t_end = {t_end} s")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed = {seed!r} must be an integer >= 0")
    rng = np.random.default_rng(seed)
    amps = rng.uniform(a_lo, a_hi, count)
    durs = rng.uniform(d_lo, d_hi, count)
    starts = rng.uniform(0.0, t_end - d_hi, count)
    F = np.zeros_like(t)
    for a, s, d in zip(amps, starts, durs, strict=True):
        F += a * _box(t, rate, s, d)
    return LoadProfile(t=t, W=W, F=F,
                       meta=dict(kind="irregular", count=int(count),
                                 amplitude_range=[a_lo, a_hi], duration_range=[d_lo, d_hi],
                                 seed=seed, W=W, t_end=t_end, rate=rate,
                                 shocks=[dict(start=float(s), duration=float(d), amplitude=float(a))
                                         for a, s, d in zip(amps, starts, durs, strict=True)]))
