"""One evaluation for every controller: J_eval and the physical metrics of a run.

``J_eval`` is the state part of the Bryson-weighted quadratic cost, the same for every
controller, fixed command and the offline optimum (``docs/control.md``)::

    J_eval = sum_k  sum_i ((x_i(t_k) - x_i(t_0)) / x_i,max)^2,   t_k = t_0 + k T_p, k = 0..N

over the samples at T_p = 1 ms of a fixed horizon per scenario (2 s for the ``force_*``
pulses, whose open-valve runs settle in 1.5-1.8 s; the scenario's length otherwise),
with x = (y, v, p_A, q_c) and x_max = (0.88 mm, 60 mm/s, 3 % of the scenario's p_set,
38 L/min); p_B and the gas are not weighted. A run without damper has q_c = 0. The
valve's command carries no cost: a semi-active valve's command costs nothing physical;
wear is a separate metric, :func:`valve_jumps_per_s`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from hydraulics.simulate import SimMetrics, reported_attribute
from loads.scenarios import FORCE_T_END
from rbs_base.errors import ParameterError

#: Horizon of the pulse scenarios, s (:data:`loads.scenarios.FORCE_T_END`).
PULSE_HORIZON = FORCE_T_END
#: A command change above this between two samples counts as a valve jump, V.
JUMP_V = 1.0
_PULSE = re.compile(r"^force_\d+(\.\d+)?$")


@dataclass(frozen=True)
class EvalWeights:
    """Maximum acceptable deviations of J_eval (Bryson's rule), SI.

    Attributes
    ----------
    y_max : float
        Leg deflection, m (0.88 mm: 1 mm at the tool at 2.5 m reach over the 2.2 m leg
        spacing, docs/model.md §6).
    v_max : float
        Piston speed, m/s (60 mm/s: y_max at the leg's 67 rad/s).
    pA_fraction : float
        p_A excursion as a fraction of the scenario's p_set (3 %).
    qc_max : float
        Damper flow, m^3/s (38 L/min, the valve's rating).
    Tp : float
        Sample time of the sum, s (1 ms).
    """

    y_max: float = 0.88e-3
    v_max: float = 0.06
    pA_fraction: float = 0.03
    qc_max: float = 38.0 / 6e4
    Tp: float = 1e-3

    def scales(self, p_set: float) -> np.ndarray:
        """x_max of (y, v, p_A, q_c) for a scenario with static p_A = p_set (Pa gauge)."""
        if not (math.isfinite(p_set) and p_set > 0):
            raise ParameterError(f"p_set = {p_set!r} Pa must be > 0")
        return np.array([self.y_max, self.v_max, self.pA_fraction * p_set, self.qc_max])


def eval_horizon(name: str, duration: float) -> float:
    """The J_eval horizon of a scenario, s: 2 s for ``force_*`` pulses, else its length."""
    return PULSE_HORIZON if _PULSE.match(str(name)) else float(duration)


def eval_samples(t, x: dict, *, horizon: float, Tp: float = 1e-3) -> tuple[np.ndarray, dict]:
    """The run's states on the grid t_0 + k T_p, k = 0..round(horizon / T_p).

    Parameters
    ----------
    t : ndarray (N,)
        Run times, s.
    x : dict
        State name -> (N,) or (N, legs) arrays, SI.
    horizon : float
        s; the run must cover it (to 1e-9 s).

    Returns
    -------
    tuple
        (tk, {name: resampled array}).
    """
    t = np.asarray(t, dtype=float)
    n = int(round(horizon / Tp))
    tk = t[0] + Tp * np.arange(n + 1)
    if t[-1] < tk[-1] - 1e-9:
        raise ParameterError(f"the run ends at {t[-1] - t[0]:.6g} s, before the J_eval "
                             f"horizon {horizon:g} s")
    on_grid = t.size >= tk.size and np.allclose(t[:tk.size], tk, rtol=0, atol=1e-9)
    out = {}
    for k, a in x.items():
        a = np.asarray(a, dtype=float)
        if on_grid:
            out[k] = a[:tk.size]
        elif a.ndim == 1:
            out[k] = np.interp(tk, t, a)
        else:
            out[k] = np.column_stack([np.interp(tk, t, a[:, j]) for j in range(a.shape[1])])
    return tk, out


def j_eval(*, t, y, v, pA, qc=None, p_set, horizon: float,
           weights: EvalWeights | None = None) -> float:
    """J_eval of a run (module docstring), dimensionless.

    Parameters
    ----------
    t : ndarray (N,)
        s.
    y, v, pA : ndarray (N,) or (N, legs)
        Leg deflection (m), velocity (m/s), piston-side pressure (Pa gauge); with
        several legs the legs' terms are summed.
    qc : ndarray, optional
        Damper flow, m^3/s (None: no damper, q_c = 0).
    p_set : float or ndarray (legs,)
        Static p_A of each leg, Pa gauge.
    horizon : float
        s.
    weights : EvalWeights, optional

    Returns
    -------
    float
    """
    w = EvalWeights() if weights is None else weights
    cols = {"y": y, "v": v, "pA": pA, "qc": np.zeros_like(np.asarray(y, float)) if qc is None else qc}
    _, s = eval_samples(t, cols, horizon=horizon, Tp=w.Tp)
    p_set = np.atleast_1d(np.asarray(p_set, dtype=float))
    total = 0.0
    for i, name in enumerate(("y", "v", "pA", "qc")):
        a = s[name]
        dev = a - a[0]
        if name == "pA":
            scale = np.array([w.scales(float(p))[2] for p in p_set])
        else:
            scale = w.scales(float(p_set[0]))[i]
        total += float(np.sum((dev / scale) ** 2))
    return total


def sim_j_eval(sim, *, horizon: float, weights: EvalWeights | None = None) -> float:
    """J_eval of a one-leg :class:`hydraulics.simulate.SimResult` (p_set = its first p_A)."""
    names = sim.state_names
    qc = sim.state("qc") if "qc" in names else None
    pA = sim.state("pA")
    return j_eval(t=sim.t, y=sim.state("y"), v=sim.state("v"), pA=pA, qc=qc,
                  p_set=float(pA[0]), horizon=horizon, weights=weights)


def valve_jumps_per_s(t, u, *, threshold: float = JUMP_V) -> float:
    """Samples with |u_k - u_{k-1}| > threshold (V), per second of run, 1/s.

    ``u`` (N,) or (N, valves): every valve's jumps are counted.
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    span = float(t[-1] - t[0])
    if span <= 0 or u.shape[0] < 2:
        return 0.0
    return float(np.sum(np.abs(np.diff(u, axis=0)) > threshold) / span)


def rest_jumps(t, u, F_L, *, settling_s: float, threshold: float = JUMP_V,
               lead_s: float = 0.0) -> int:
    """Command jumps > threshold (V) at rest: before the load first changes, after settling.

    A controller with preview sees the change ``lead_s`` ahead: it is not at rest from
    ``lead_s`` before the change on (shutting the valve before a planned shock is its
    point, not chatter).

    Parameters
    ----------
    t : ndarray (N,)
        s.
    u : ndarray (N,)
        Command, V.
    F_L : ndarray (N,)
        Load, N; its first change (relative 1e-9) starts the shock.
    settling_s : float
        Settling time after that change, s (:func:`hydraulics.simulate.settling_time`).
    lead_s : float
        The controller's preview, s (0 for a feedback law).
    """
    t, u, F = (np.asarray(a, dtype=float) for a in (t, u, F_L))
    moved = np.nonzero(np.abs(F - F[0]) > 1e-9 * max(abs(F[0]), 1.0))[0]
    t_on = t[moved[0]] if moved.size else t[-1]
    jump = np.abs(np.diff(u)) > threshold
    tj = t[1:]
    return int(np.sum(jump & ((tj < t_on - lead_s) | (tj > t_on + settling_s))))


@dataclass(frozen=True)
class EvalRow:
    """One controller on one scenario: the comparison table's metrics (SI).

    Attributes
    ----------
    J_eval : float
        The common cost (module docstring), -.
    J_design : float
        The controller's own design cost (the LQG's J), NaN where none.
    metrics : hydraulics.simulate.SimMetrics
        The run's physical metrics; ``delta_p``, ``peak_pA``, ``peak_dy_m``,
        ``settling_s``, ``rms_y``, ``min_pB`` and ``energy_J`` read through
        (-, Pa gauge, m, s, m, Pa gauge, J).
    valve_jumps_per_s : float
        :func:`valve_jumps_per_s`, 1/s.
    step_time_median_s, step_time_p99_s : float
        Wall time of one controller step, s, NaN without an online step.
    accumulator_margin_Pa : float
        The least p_A over the run minus the precharge at the gas temperature, Pa (at or
        below zero the accumulator takes no oil at some instant); NaN without the damper.
    """

    J_eval: float
    J_design: float
    metrics: SimMetrics
    valve_jumps_per_s: float
    step_time_median_s: float = float("nan")
    step_time_p99_s: float = float("nan")
    accumulator_margin_Pa: float = float("nan")

    def __getattr__(self, name: str):
        return reported_attribute(self, name)

    def to_dict(self) -> dict[str, float]:
        """Plain dict (SI): J_eval, J_design, the reported metrics, the valve jumps, the
        step times and the accumulator margin."""
        return {"J_eval": float(self.J_eval), "J_design": float(self.J_design),
                **self.metrics.reported(), "valve_jumps_per_s": float(self.valve_jumps_per_s),
                "step_time_median_s": float(self.step_time_median_s),
                "step_time_p99_s": float(self.step_time_p99_s),
                "accumulator_margin_Pa": float(self.accumulator_margin_Pa)}


def evaluate(sim, *, horizon: float, J_design: float = float("nan"), step_times=None,
             weights: EvalWeights | None = None) -> EvalRow:
    """The comparison metrics of a one-leg run.

    Parameters
    ----------
    sim : hydraulics.simulate.SimResult
        The run (its command in ``sim.u``, V).
    horizon : float
        J_eval horizon, s.
    J_design : float
        The controller's own cost, if any.
    step_times : ndarray, optional
        Wall time of each controller step, s.
    """
    st = None if step_times is None or len(step_times) == 0 else np.asarray(step_times, float)
    passive = "qc" in sim.state_names
    return EvalRow(
        J_eval=sim_j_eval(sim, horizon=horizon, weights=weights), J_design=float(J_design),
        metrics=sim.metrics,
        valve_jumps_per_s=valve_jumps_per_s(sim.t, sim.u) if passive else 0.0,
        step_time_median_s=float(np.median(st)) if st is not None else float("nan"),
        step_time_p99_s=float(np.percentile(st, 99)) if st is not None else float("nan"),
        accumulator_margin_Pa=float(sim.state("pA").min() - sim.params.accumulator.p0)
        if passive else float("nan"))


__all__ = [
    "JUMP_V",
    "PULSE_HORIZON",
    "EvalRow",
    "EvalWeights",
    "eval_horizon",
    "eval_samples",
    "evaluate",
    "j_eval",
    "rest_jumps",
    "sim_j_eval",
    "valve_jumps_per_s",
]
