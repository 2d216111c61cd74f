"""Run functions for sweeps: one point (named parameters, SI) -> scalar metrics.

Every run is registered in :data:`RUNS` as a :class:`RunSpec`: the function, the
parameters it accepts (unit, default, admissible bounds and, for the assumed unknowns,
the plausible range used by the sensitivity study) and the units of its metrics.

Registered now:

- ``"passive"`` - :func:`passive_shock_run`: the nonlinear actuator with the passive
  damper at a fixed valve command, hit by a rectangular force pulse, or (with
  ``payload`` or ``profile``) by a window of the bricklaying cycle's most loaded leg
  (``hydraulics.simulate``); metrics from its ``SimResult``.
- ``"stiffness"`` - :func:`static_stiffness_run`: the quasi-static hydraulic stiffness of
  the leg (closed chambers, accumulator behind an open or closed valve), closed form;
  cheap, so it also serves to test the engine end to end.

An entry of :data:`RUNS` may be a string ``"module:attribute"`` naming a
:class:`RunSpec` that is imported only when asked for: ``"lqg"`` is
``rbs_hsd.sweep.lqg_run:RUN_SPEC`` (the LQG closed loop, with the same payload and
motion-profile parameters, which go through the robot pipeline).

Parameter names (all SI):

=============  ==================  ===========================================
name           HSDParams field     meaning
=============  ==================  ===========================================
u              (run input)         valve command, V, 0..u_max
F              (run input)         shock force amplitude, N
precharge      accumulator.p0      accumulator gas precharge, Pa gauge
V0             accumulator.V0      accumulator gas volume at precharge, m^3
tube_r         tube.r              connecting tube inner radius, m
y_s            actuator.y_s        lift (stroke) position, m
m              load.m              moving mass per actuator, kg (assumed)
b              actuator.b          viscous friction, N s/m (assumed)
V_A0, V_B0     actuator.V_A0/V_B0  dead volumes, m^3 (assumed)
p_B0           p_B0                static rod-side pressure, Pa gauge (assumed)
W              load.W              static weight load, N (assumed)
tau            valve.tau           valve spool lag, s (assumed)
payload        (run input)         brick mass carried by the robot, kg (robot window)
profile        (run input)         robot velocity profile: none (pulse), quintic,
                                   minimum_jerk, trapezoidal (robot window)
=============  ==================  ===========================================

Any ``section.field`` of :class:`hydraulics.params.HSDParams` (e.g. ``valve.q_vn``) is
accepted too and passed to :meth:`HSDParams.replace`.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from loads.scenarios import MOTIONS
from rbs_base.errors import ParameterError

# Plausible ranges of the assumed unknowns, for the sensitivity study. Sources: the paper
# gives none of these; the ranges bracket the assumed defaults of hydraulics.params by
# what a leg of this size can physically have.
#   m     300-1500 kg: a quarter of platform + robot + bricks (~1.2-6 t total)
#   b     500-5000 N s/m: seal friction of a 50 mm cylinder, linearised
#   V_A0, V_B0  0.05-0.5 L: hose and port volumes between cylinder and valves
#   p_B0  9.2-12 MPa: keeps p_A0 = (W + A_B p_B0)/A_A between ~10.2 and ~12.1 MPa at
#         W = 7.5 kN, i.e. above the 10 MPa precharge (damper working, docs/model.md §4)
#   W     5-10 kN: static load of the most loaded leg over a bricklaying cycle; below
#         ~6.6 kN at p_B0 = 9.5 MPa, p_A0 falls under the precharge and the
#         accumulator is seated - the study shows that cliff on purpose
#   tau   0-20 ms: ideal valve to a slow proportional throttle valve


@dataclass(frozen=True)
class ParamInfo:
    """One parameter a run accepts.

    Attributes
    ----------
    unit : str
        SI unit.
    description : str
        What it is.
    target : str or None
        :meth:`HSDParams.replace` key it sets, or None for a run input.
    bounds : (float, float)
        Admissible closed interval; points outside are refused before running.
    plausible : (float, float) or None
        Plausible range of an assumed (unknown) parameter, for the sensitivity study;
        None for parameters the paper gives.
    choices : tuple of str or None
        The values of a named (non-numeric) parameter; None for a number.
    """

    unit: str
    description: str
    target: str | None
    bounds: tuple[float, float] = (-math.inf, math.inf)
    plausible: tuple[float, float] | None = None
    choices: tuple[str, ...] | None = None


@dataclass(frozen=True)
class RunSpec:
    """A registered run function.

    Attributes
    ----------
    name : str
        Registry key.
    func : callable
        ``func(point: dict) -> dict``, top-level (picklable).
    parameters : mapping of str to ParamInfo
        Named parameters it accepts (plus dotted ``section.field`` names if
        ``dotted`` is True).
    metrics : mapping of str to str
        Metric name -> unit.
    defaults : callable
        ``defaults() -> dict``: value of every named parameter when not swept.
    sensitivity_metrics : tuple of str
        The metrics the sensitivity study reports, in order.
    dotted : bool
        Whether ``section.field`` names of HSDParams are accepted.
    description : str
        One line for ``--help``.
    """

    name: str
    func: Callable[[dict], dict]
    parameters: Mapping[str, ParamInfo]
    metrics: Mapping[str, str]
    defaults: Callable[[], dict]
    sensitivity_metrics: tuple[str, ...]
    dotted: bool = True
    description: str = ""

    @property
    def assumed(self) -> dict[str, tuple[float, float]]:
        """Assumed parameters and their plausible ranges, name -> (low, high)."""
        return {k: v.plausible for k, v in self.parameters.items() if v.plausible is not None}

    def units(self, names: tuple[str, ...] = ()) -> dict[str, str]:
        """Column -> unit for a sweep over ``names``, inputs and metrics."""
        out = {n: (self.parameters[n].unit if n in self.parameters else "SI") for n in names}
        out.update(self.metrics)
        return out

    def check_name(self, name: str) -> None:
        """Raise ParameterError unless ``name`` is a parameter of this run."""
        if name in self.parameters:
            return
        if self.dotted and "." in name:
            from hydraulics.params import HSDParams

            # replace() with the current value validates the key (it raises the precise
            # "unknown parameter" message) without changing anything.
            section, _, fld = name.partition(".")
            comp = getattr(HSDParams(), section, None)
            HSDParams().replace(**{name: getattr(comp, fld, 0.0) if comp is not None else 0.0})
            return
        raise ParameterError(
            f"unknown parameter {name!r} for run '{self.name}'; known: "
            f"{', '.join(self.parameters)}"
            + (" (or any HSDParams 'section.field', e.g. valve.q_vn)" if self.dotted else "")
        )

    def check_point(self, point: Mapping[str, Any]) -> None:
        """Raise ParameterError if a name is unknown or a value out of its bounds.

        Also builds the hydraulic parameters, so non-physical combinations (e.g. a p_B0
        that puts p_A0 above the cylinder rating) are refused before a sweep starts.
        """
        for name, v in point.items():
            self.check_name(name)
            info = self.parameters.get(name)
            if info is not None and info.choices is not None:
                if str(v) not in info.choices:
                    raise ParameterError(f"parameter {name} = {v!r} is not one of "
                                         f"{', '.join(info.choices)}")
            elif info is not None:
                try:
                    fv = float(v)
                except (TypeError, ValueError):
                    raise ParameterError(f"parameter {name} = {v!r} must be a number "
                                         f"({info.unit})") from None
                lo, hi = info.bounds
                if not (lo <= fv <= hi):
                    raise ParameterError(
                        f"parameter {name} = {v!r} {info.unit} is outside its admissible range "
                        f"[{lo:g}, {hi:g}] {info.unit}"
                    )
        if self.dotted:
            hsd_params(point, self.parameters)


def hsd_params(point: Mapping[str, Any], parameters: Mapping[str, ParamInfo]):
    """HSDParams with the point's hydraulic parameters applied (validated).

    Parameters
    ----------
    point : mapping
        Sweep point; names with a ``target`` (or dotted names) change the defaults,
        run inputs (``u``, ``F``) are ignored here.
    parameters : mapping of str to ParamInfo
        The run's parameter table.
    """
    from hydraulics.params import HSDParams

    changes = {}
    for name, v in point.items():
        info = parameters.get(name)
        if info is not None:
            if info.target is not None:
                changes[info.target] = float(v)
        elif "." in name:
            changes[name] = v
        else:
            raise ParameterError(f"unknown parameter {name!r}; known: {', '.join(parameters)}")
    return HSDParams().replace(**changes)


# ---------------------------------------------------------------------------------------
# Parameter tables
# ---------------------------------------------------------------------------------------

HYDRAULIC_PARAMETERS: dict[str, ParamInfo] = {
    "precharge": ParamInfo("Pa", "accumulator gas precharge (gauge)", "accumulator.p0",
                           (1e5, 31.5e6)),
    "V0": ParamInfo("m^3", "accumulator gas volume at precharge", "accumulator.V0",
                    (1e-5, 1e-1)),
    "tube_r": ParamInfo("m", "connecting tube inner radius", "tube.r", (5e-4, 2e-2)),
    "y_s": ParamInfo("m", "lift (stroke) position of the piston", "actuator.y_s", (0.0, 1.25)),
    "m": ParamInfo("kg", "moving mass per actuator (assumed)", "load.m", (1.0, 1e5),
                   (300.0, 1500.0)),
    "b": ParamInfo("N s/m", "viscous friction (assumed)", "actuator.b", (0.0, 1e6),
                   (500.0, 5000.0)),
    "V_A0": ParamInfo("m^3", "piston-side dead volume (assumed)", "actuator.V_A0",
                      (1e-6, 1e-2), (5e-5, 5e-4)),
    "V_B0": ParamInfo("m^3", "rod-side dead volume (assumed)", "actuator.V_B0",
                      (1e-6, 1e-2), (5e-5, 5e-4)),
    "p_B0": ParamInfo("Pa", "static rod-side pressure (gauge, assumed)", "p_B0",
                      (-1e5, 25e6), (9.2e6, 12e6)),
    "W": ParamInfo("N", "static weight load on the actuator (assumed)", "load.W",
                   (0.0, 5e5), (5000.0, 10000.0)),
}
_U = ParamInfo("V", "damping valve command (0 = closed)", None, (0.0, 10.0))


# ---------------------------------------------------------------------------------------
# Static stiffness (closed form)
# ---------------------------------------------------------------------------------------

STIFFNESS_PARAMETERS: dict[str, ParamInfo] = {"u": _U, **HYDRAULIC_PARAMETERS}
STIFFNESS_METRICS = {
    "p_A0": "Pa", "C_a": "m^3/Pa", "k_A": "N/m", "k_B": "N/m", "k_static": "N/m",
    "f_n": "Hz", "accumulator_active": "bool",
}
STIFFNESS_DEFAULT_U = 5.0  # V, paper Figs. 11-16 use 5 V among others


def static_stiffness_run(point: dict) -> dict:
    """Quasi-static hydraulic stiffness of one leg at its operating point.

    With the directional valve closed both chambers are closed volumes; for a slow
    compression dy chamber A and (through an open damping valve, u > 0) the accumulator
    share the volume A_A dy, chamber B expands by A_B dy:

    k_A = A_A^2 / (C_A + C_a),  k_B = A_B^2 / C_B,  k_static = k_A + k_B,

    with C_A = V_A / K, C_B = V_B / K at y = 0 and the polytropic accumulator
    capacitance C_a at the static pressure p_A0 = (W + A_B p_B0) / A_A (seated
    diaphragm, C_a = V_oil_seat / K, below the precharge). With u = 0 the valve cuts the
    accumulator off and C_a = 0. f_n = sqrt(k_static / m) / (2 pi).

    Parameters
    ----------
    point : dict
        Any of ``u`` (V; default 5) and the hydraulic names of the module table
        (precharge, V0, tube_r, y_s, m, b, V_A0, V_B0, p_B0, W) or ``section.field``.

    Returns
    -------
    dict
        p_A0 (Pa gauge), C_a (m^3/Pa), k_A, k_B, k_static (N/m), f_n (Hz),
        accumulator_active (bool: p_A0 at or above the precharge and valve open).
    """
    point = dict(point)
    u = float(point.pop("u", STIFFNESS_DEFAULT_U))
    if not 0.0 <= u <= 10.0:
        raise ParameterError(f"valve command u = {u!r} V must be in 0..10 V")
    p = hsd_params(point, STIFFNESS_PARAMETERS)
    p_A0 = p.p_A0
    C_a = float(p.C_a_polytropic(p_A0)) if u > 0 else 0.0
    k_A = p.A_A**2 / (float(p.C_A(0.0)) + C_a)
    k_B = p.A_B**2 / float(p.C_B(0.0))
    k = k_A + k_B
    return {
        "p_A0": p_A0, "C_a": C_a, "k_A": k_A, "k_B": k_B, "k_static": k,
        "f_n": math.sqrt(k / p.load.m) / (2.0 * math.pi),
        "accumulator_active": bool(u > 0 and p_A0 >= p.accumulator.p0),
    }


def _stiffness_defaults() -> dict:
    from hydraulics.params import HSDParams

    d = hsd_defaults(HSDParams())
    return {"u": STIFFNESS_DEFAULT_U, **{k: v for k, v in d.items() if k in STIFFNESS_PARAMETERS}}


def hsd_defaults(p) -> dict:
    return {
        "precharge": p.accumulator.p0, "V0": p.accumulator.V0, "tube_r": p.tube.r,
        "y_s": p.actuator.y_s, "m": p.load.m, "b": p.actuator.b, "V_A0": p.actuator.V_A0,
        "V_B0": p.actuator.V_B0, "p_B0": p.p_B0, "W": p.load.W, "tau": p.valve.tau,
    }


STIFFNESS = RunSpec(
    name="stiffness", func=static_stiffness_run, parameters=STIFFNESS_PARAMETERS,
    metrics=STIFFNESS_METRICS, defaults=_stiffness_defaults,
    sensitivity_metrics=("k_static", "f_n", "p_A0"),
    description="quasi-static hydraulic stiffness of a leg (closed form, fast)",
)


# ---------------------------------------------------------------------------------------
# Passive damper, rectangular shock pulse (nonlinear time simulation)
# ---------------------------------------------------------------------------------------

PASSIVE_DEFAULTS = {"u": 5.0, "F": 1000.0, "t_end": 2.0, "pulse_s": 0.2}
"""Run inputs of :func:`passive_shock_run` when not swept: u = 5 V and F = 1000 N as in
paper Figs. 11-13; pulse 0.2 s from t = 0.1 s, horizon 2 s (``loads.profiles`` defaults)."""
PASSIVE_SHOCK_START = 0.1  # s, loads.profiles.DEFAULT_START: a rest before the shock sets p_set
# Integrator settings: 2 SDIRK substeps per 1 ms with 5 Newton iterations. The default
# (1 substep, 3 iterations) fails to converge at u <= 1 V with light masses (stiff line
# mode, docs/model.md §4); these settings converged over u 0.5-10 V, m 300-750 kg, and
# change delta_p by < 1e-4 relative where both converge.
PASSIVE_SUBSTEPS = 2
PASSIVE_NEWTON = 5

MOTION_PROFILES = ("none", *MOTIONS)
"""Values of ``profile``: "none" is the rectangular pulse, the others robot motions."""
ROBOT_DEFAULTS = {"payload": 3.5, "profile": "none"}
"""Robot inputs when not swept: the default wall plan's 3.5 kg brick, no robot (pulse)."""

PASSIVE_PARAMETERS: dict[str, ParamInfo] = {
    "u": _U,
    # the wall plan needs a brick: 0 kg is refused there, so the bound starts above it
    "payload": ParamInfo("kg", "brick mass carried by the robot (robot window; > 0)", None,
                         (1e-3, 25.0)),
    "profile": ParamInfo("-", "robot velocity profile: none (rectangular pulse), quintic, "
                              "minimum_jerk, trapezoidal", None, choices=MOTION_PROFILES),
    "F": ParamInfo("N", "shock force amplitude (rectangular pulse)", None, (-1e5, 1e5)),
    "t_end": ParamInfo("s", "simulated horizon", None, (0.2, 60.0)),
    "pulse_s": ParamInfo("s", "duration of the shock pulse", None, (1e-3, 60.0)),
    **HYDRAULIC_PARAMETERS,
    "tau": ParamInfo("s", "valve spool lag (assumed; no effect at a fixed command)",
                     "valve.tau", (0.0, 0.1), (0.0, 0.02)),
}
PASSIVE_METRICS = {
    "delta_p": "1", "peak_pA": "Pa", "p_set": "Pa", "peak_dy_m": "m", "settling_s": "s",
    "min_pA": "Pa", "min_pB": "Pa", "energy_J": "J", "accumulator_active": "bool",
}


def robot_window(payload: float, motion: str, window: float):
    """The most loaded leg's load, ``window`` s around the cycle's largest shock.

    :func:`loads.scenarios.robot_window` (bricklaying cycle with that brick mass and
    motion -> base wrench -> leg loads), cached per process: the pipeline takes seconds.

    Parameters
    ----------
    payload : float
        Brick mass, kg (> 0).
    motion : str
        "quintic", "minimum_jerk" or "trapezoidal".
    window : float
        Window length, s.

    Returns
    -------
    loads.profiles.LoadProfile
        t (s), W (N, the leg load at the window's start), F (N).
    """
    from loads.scenarios import cached_robot_window

    return cached_robot_window(float(payload), str(motion), float(window))


def passive_shock_run(point: dict) -> dict:
    """Passive damper at a fixed valve command, hit by a pulse or a robot leg-load window.

    Builds :class:`hydraulics.params.HSDParams` from the point (module table). Load case:
    with ``profile`` = "none" and no ``payload`` (default), ``loads.profiles.pulse(
    amplitude=F, start=0.1 s, duration=pulse_s, W=W, t_end=t_end)``; with a robot motion
    or a ``payload``, :func:`robot_window` of length ``t_end`` (quintic when only the
    payload is given), whose starting leg load sets W and the moved mass W / g (``F``,
    ``pulse_s``, ``W`` and ``m`` of the point are then not used). Runs
    :func:`hydraulics.simulate.simulate` (default model options:
    orifice valve, polytropic accumulator, varying volumes; :data:`PASSIVE_SUBSTEPS`,
    :data:`PASSIVE_NEWTON`; CasADi VM, since every point has other constants and
    compiling each to C would cost more than it saves).

    Parameters
    ----------
    point : dict
        Any of u (V), F (N), t_end (s), pulse_s (s) (defaults :data:`PASSIVE_DEFAULTS`),
        payload (kg), profile (defaults :data:`ROBOT_DEFAULTS`), the hydraulic names of
        the module table, or ``section.field``.

    Returns
    -------
    dict
        delta_p (1, Eq. 79 on p_A), peak_pA and p_set (Pa gauge), peak_dy_m (largest
        |y - y(0)|, m: the leveling error), settling_s (s), min_pA, min_pB (Pa gauge),
        energy_J (dissipated, J), accumulator_active (bool: precharge not above the
        static p_A).

    Raises
    ------
    ParameterError, LimitError
        Bad parameters; SolverError when the simulation fails (e.g. cavitation).
    """
    import warnings

    from controllers.registry import controller_info
    from hydraulics.model import AccumulatorInactiveWarning
    from loads.profiles import pulse

    point = dict(point)
    robot = "payload" in point or str(point.get("profile", "none")) != "none"
    payload = float(point.pop("payload", ROBOT_DEFAULTS["payload"]))
    motion = str(point.pop("profile", ROBOT_DEFAULTS["profile"]))
    if motion not in MOTION_PROFILES:
        raise ParameterError(f"profile {motion!r} is not one of {', '.join(MOTION_PROFILES)}")
    inputs = {k: float(point.pop(k, v)) for k, v in PASSIVE_DEFAULTS.items()}
    params = hsd_params(point, PASSIVE_PARAMETERS)
    if robot:
        profile = robot_window(payload, "quintic" if motion == "none" else motion,
                               inputs["t_end"])
        params = params.for_leg(profile.W)
    else:
        profile = pulse(amplitude=inputs["F"], start=PASSIVE_SHOCK_START,
                        duration=inputs["pulse_s"], W=params.load.W, t_end=inputs["t_end"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", AccumulatorInactiveWarning)
        res = controller_info("passive").run(
            params, profile, u=inputs["u"],
            simulate_options=dict(compile=False, substeps=PASSIVE_SUBSTEPS,
                                  newton=PASSIVE_NEWTON))
    inactive = any(issubclass(w.category, AccumulatorInactiveWarning) for w in caught)
    m = res.metrics
    return {
        "delta_p": m.delta_p, "peak_pA": m.peak_pA, "p_set": m.p_set,
        "peak_dy_m": m.peak_dy_m, "settling_s": m.settling_s,
        "min_pA": m.min_pA, "min_pB": m.min_pB, "energy_J": m.energy_J,
        "accumulator_active": not inactive,
    }


def _passive_defaults() -> dict:
    from hydraulics.params import HSDParams

    d = hsd_defaults(HSDParams())
    return {**PASSIVE_DEFAULTS, **ROBOT_DEFAULTS, **d}


PASSIVE = RunSpec(
    name="passive", func=passive_shock_run, parameters=PASSIVE_PARAMETERS,
    metrics=PASSIVE_METRICS, defaults=_passive_defaults,
    # J (the LQR cost) belongs to the LQG run; here the dissipated energy stands in.
    sensitivity_metrics=("delta_p", "energy_J", "peak_dy_m"),
    description="passive damper at a fixed command, rectangular shock pulse or robot leg-load "
                "window (simulation)",
)


# ---------------------------------------------------------------------------------------
# Registry
# ---------------------------------------------------------------------------------------

#: name -> RunSpec, or "module:attribute" of a RunSpec imported on first use.
RUNS: dict[str, RunSpec | str] = {
    "passive": PASSIVE,
    "stiffness": STIFFNESS,
    "lqg": "rbs_hsd.sweep.lqg_run:RUN_SPEC",
}


def get_run(name: str) -> RunSpec:
    """The registered run ``name``; lazily imports string entries.

    Raises
    ------
    ParameterError
        Unknown name, or a registered module that is not available (yet).
    """
    entry = RUNS.get(name)
    if entry is None:
        raise ParameterError(f"unknown run {name!r}; registered: {', '.join(RUNS)}")
    if isinstance(entry, RunSpec):
        return entry
    mod, _, attr = entry.partition(":")
    try:
        spec = getattr(importlib.import_module(mod), attr)
    except (ImportError, AttributeError) as exc:
        raise ParameterError(
            f"run {name!r} is not available in this installation ({entry} cannot be "
            f"imported: {exc})"
        ) from exc
    if not isinstance(spec, RunSpec):
        raise ParameterError(f"run {name!r}: {entry} is not a RunSpec")
    RUNS[name] = spec
    return spec
