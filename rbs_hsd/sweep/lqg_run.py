"""The LQG closed loop as a sweep run: ``RUN_SPEC`` (``rbs-hsd sweep --run lqg``).

One point (named parameters, SI) -> design the LQG about the nominal valve command ``u``
(:func:`lqg.design.design_lqg`, clipped-optimal mapping of :data:`lqg.semiactive.SEMIACTIVE`,
weights from the requirement-derived Bryson limits of :mod:`lqg.weights`), run it on
the nonlinear plant (:func:`controllers.lqg_loop.simulate_lqg`, seeded sensor noise) and
return its metrics: delta_p, J, peak_dy_m, settling_s, rms_y, min_pB, energy_J.

Load case of a point:

* default (``profile`` = "none"): a rectangular shock pulse of ``F`` newton for
  ``pulse_s`` from t = 0.1 s, horizon ``t_end``, on the static load W (as the passive
  run :func:`rbs_hsd.sweep.runs.passive_shock_run`);
* ``profile`` = "quintic", "minimum_jerk" or "trapezoidal", or a ``payload`` given: the
  robot pipeline (bricklaying cycle with that brick mass and velocity profile ->
  base wrench -> leg loads, :func:`rbs_hsd.sweep.runs.robot_window`), a ``t_end`` window of
  the most loaded leg around its largest shock. The leg load at the window's start
  sets W and the moved mass W / g; ``F``, ``pulse_s``, ``W`` and ``m`` of the point are
  not used. The leg loads of a (payload, profile) pair are cached per process.

The hydraulic parameters are those of the passive run (same names, same bounds).
"""

from __future__ import annotations

from rbs_base.errors import ParameterError
from rbs_hsd.sweep.runs import (
    HYDRAULIC_PARAMETERS,
    MOTION_PROFILES,
    ParamInfo,
    RunSpec,
    hsd_defaults,
    hsd_params,
    robot_window,
)

#: Run inputs when not swept: nominal 5 V (design_lqg's default), 1 kN pulse of 0.2 s
#: over 1 s (the comparison study's force scenarios), no robot, noise seed 0.
LQG_DEFAULTS = {"u": 5.0, "F": 1000.0, "t_end": 1.0, "pulse_s": 0.2, "seed": 0,
                "payload": 3.5, "profile": "none"}
PULSE_START = 0.1  # s, a rest before the shock sets p_set

LQG_PARAMETERS: dict[str, ParamInfo] = {
    "u": ParamInfo("V", "nominal valve command of the LQG design (clipped-optimal about it)",
                   None, (0.1, 10.0)),
    "F": ParamInfo("N", "shock force amplitude (rectangular pulse; not with a robot profile)",
                   None, (-1e5, 1e5)),
    "t_end": ParamInfo("s", "simulated horizon (robot: window length)", None, (0.2, 60.0)),
    "pulse_s": ParamInfo("s", "duration of the shock pulse", None, (1e-3, 60.0)),
    "seed": ParamInfo("1", "seed of the sensor noise", None, (0, 2**31 - 1)),
    "payload": ParamInfo("kg", "brick mass carried by the robot (robot pipeline)", None,
                         (0.0, 25.0)),
    "profile": ParamInfo("-", "robot velocity profile: none (pulse), quintic, minimum_jerk, "
                              "trapezoidal", None, choices=MOTION_PROFILES),
    **HYDRAULIC_PARAMETERS,
    "tau": ParamInfo("s", "valve spool lag (assumed)", "valve.tau", (0.0, 0.1), (0.0, 0.02)),
}
LQG_METRICS = {"delta_p": "1", "J": "1", "J_eval": "1", "peak_dy_m": "m", "settling_s": "s", "rms_y": "m",
               "min_pB": "Pa", "energy_J": "J"}


def lqg_shock_run(point: dict) -> dict:
    """LQG closed loop on the nonlinear plant at one sweep point (module docstring).

    Parameters
    ----------
    point : dict
        Any of u (V), F (N), t_end (s), pulse_s (s), seed, payload (kg), profile
        (defaults :data:`LQG_DEFAULTS`), the hydraulic names of
        :mod:`rbs_hsd.sweep.runs` or ``section.field``.

    Returns
    -------
    dict
        delta_p (1, Eq. 79 on p_A), J (1, the LQR cost of Eq. 52 with the design's own
        weights), peak_dy_m (m), settling_s (s), rms_y (m), min_pB (Pa gauge),
        energy_J (J dissipated).

    Raises
    ------
    ParameterError
        Unknown profile or bad parameters; DesignError, SolverError from the design or
        the run.
    """
    import warnings

    from controllers.evaluation import sim_j_eval
    from controllers.registry import controller_info
    from loads.profiles import pulse
    from lqg.cost import lqr_cost, run_metrics
    from lqg.design import design_lqg
    from lqg.semiactive import SEMIACTIVE

    point = dict(point)
    robot = "payload" in point or str(point.get("profile", "none")) != "none"
    inputs = {k: point.pop(k, v) for k, v in LQG_DEFAULTS.items()}
    motion = str(inputs["profile"])
    if motion not in MOTION_PROFILES:
        raise ParameterError(f"profile {motion!r} is not one of {', '.join(MOTION_PROFILES)}")
    seed = float(inputs["seed"])
    if seed != int(seed):
        raise ParameterError(f"seed = {seed!r} must be an integer")
    params = hsd_params(point, LQG_PARAMETERS)
    if robot:
        prof = robot_window(float(inputs["payload"]),
                             "quintic" if motion == "none" else motion, float(inputs["t_end"]))
        params = params.for_leg(prof.W)
    else:
        prof = pulse(amplitude=float(inputs["F"]), start=PULSE_START,
                     duration=float(inputs["pulse_s"]), W=params.load.W,
                     t_end=float(inputs["t_end"]))
    with warnings.catch_warnings():
        # a seated accumulator is a valid point of a sweep (the cliff it shows)
        warnings.simplefilter("ignore")
        design = design_lqg(params, W=prof.W, u0=float(inputs["u"]), semiactive=SEMIACTIVE)
        sim = controller_info("lqg").run(params, prof, design=design, seed=int(seed))
    m = run_metrics(sim, J=lqr_cost(design, sim)).to_dict()
    span = float(prof.t[-1] - prof.t[0])
    m["J_eval"] = sim_j_eval(sim, horizon=span)
    return {k: float(m[k]) for k in LQG_METRICS}


def _lqg_defaults() -> dict:
    from hydraulics.params import HSDParams

    return {**LQG_DEFAULTS, **hsd_defaults(HSDParams())}


RUN_SPEC = RunSpec(
    name="lqg", func=lqg_shock_run, parameters=LQG_PARAMETERS, metrics=LQG_METRICS,
    defaults=_lqg_defaults, sensitivity_metrics=("delta_p", "J_eval", "peak_dy_m"),
    description="LQG closed loop (semi-active valve) on a shock pulse or a robot leg-load window",
)
