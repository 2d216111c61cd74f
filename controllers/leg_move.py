"""Moving one leg with its directional valve: at a fixed command, or to a target stroke.

The plant is :func:`hydraulics.circuit_plant.build_circuit_plant` (the leg, its 4/3
valve, the load-holding check valve, the end stops and the supply, carrying the load's
mass). The run starts at rest (:func:`hydraulics.circuit_plant.circuit_rest_state`) and
runs in the one closed-loop driver (:func:`controllers.loop.drive`) with the valves'
controller :class:`StrokeLoop` acting on each sample (:data:`LEG_MOVE_STEP`: a step whose
Newton iteration does not converge is redone as 8, then 32 single steps).

Stroke controller (``target_stroke``): a proportional position loop, the command
udir = clip(gain (target - ys), -u_max, u_max), locked (udir = 0 from then on) when the
error is within the tolerance. The leg is an integrator (speed ~ command), so the
proportional loop has no steady error; the gain keeps the loop's crossover (gain x
speed per volt, ~6 rad/s) far below the oil-column resonance (~110 rad/s).

The damping valve while the leg moves is an option: ``"closed"`` (default: the
accumulator keeps the pressure it had) or ``"open"`` at ``u_open``. Closed, the valve is
opened ``open_delay`` after the lock; the accumulator then settles with chamber A and
the leg moves by :attr:`LegMoveResult.damper_jump_m` (reported, not hidden).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from controllers.base import PythonController
from controllers.loop import Scenario, StepStrategy, drive
from hydraulics.circuit import amplifier_ramp
from hydraulics.circuit_plant import build_circuit_plant, circuit_rest_state
from hydraulics.model import ModelOptions
from hydraulics.params import HSDParams
from hydraulics.run import PlantRun
from hydraulics.simulate import CavitationError, step_times
from rbs_base.constants import GRAVITY
from rbs_base.errors import LimitError, ParameterError

#: Columns of a leg-move table and their units.
MOVE_COLUMNS = ("t", "ys", "vs", "pA", "pB", "pS", "udir", "q_PA", "q_BT")
MOVE_UNITS = {"t": "s", "ys": "m (stroke from fully retracted)",
              "vs": "m/s (d ys/dt, positive extending)", "pA": "Pa gauge", "pB": "Pa gauge",
              "pS": "Pa gauge (supply)", "udir": "V (directional command)",
              "q_PA": "m^3/s (into chamber A; negative A -> T)",
              "q_BT": "m^3/s (out of chamber B; negative P -> B)"}
DAMPER_WHILE_MOVING = ("closed", "open")
#: A leg move's plant step: one interval of two SDIRK3 steps with full Newton; where it
#: does not converge, 8 then 32 single steps of dt / 8, dt / 32.
LEG_MOVE_STEP = StepStrategy(substeps=2, newton=3, pieces=1, full_newton=True,
                             refine=(1, 4, 16), extra_newton=0)


@dataclass(frozen=True)
class StrokeController:
    """Proportional stroke loop with a lock (module docstring).

    Attributes
    ----------
    gain : float
        V per m of stroke error (50: full command beyond 0.2 m).
    tolerance : float
        Error within which the leg is locked, m (0.5 mm).
    retract_limit : float
        Largest retracting command, V (2 V). Retracting, the load overruns: the
        A -> T land meters the oil out and the pump must fill chamber B; beyond what
        the pump fills, p_B falls and the pilot-operated check valve chatters (measured
        at 7.5 kN: -2 V runs pump-limited at 0.245 m/s; -4 V chatters at ~7 Hz and
        cavitates chamber A after 1.3 s; a counterbalance valve would meter it).
    """

    gain: float = 50.0
    tolerance: float = 0.5e-3
    retract_limit: float = 2.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gain) and self.gain > 0):
            raise ParameterError(f"stroke controller gain = {self.gain!r} V/m must be > 0")
        if not (math.isfinite(self.tolerance) and self.tolerance > 0):
            raise ParameterError(f"stroke tolerance = {self.tolerance!r} m must be > 0")
        if not (math.isfinite(self.retract_limit) and self.retract_limit > 0):
            raise ParameterError(f"retract limit = {self.retract_limit!r} V must be > 0")

    def command(self, *, ys: float, target: float, u_max: float) -> float:
        """Directional command, V, at the stroke ys (m) for the target (m)."""
        return float(np.clip(self.gain * (target - ys), -min(self.retract_limit, u_max),
                             u_max))


class StrokeLoop(PythonController):
    """One leg's valves during a move, a controller of the driver's protocol
    (:mod:`controllers.base`): the directional command (held, or the stroke loop of
    :class:`StrokeController` with its lock) after the amplifier's ramp, and the damping
    valve (closed or open while moving, opened ``open_delay`` after the lock).

    Parameters
    ----------
    y_s : float
        The plant's stroke origin (``actuator.y_s``), m: the stroke is y_s - y.
    dt : float
        Sample time, s.
    u_max, ramp : float
        The directional valve's largest command (V) and amplifier ramp time (s).
    command : float, optional
        Directional command held over the run, V.
    target_stroke : float, optional
        Stroke to reach, m.
    damper : {"closed", "open"}
    u_open : float
        Damping-valve command when open, V.
    open_delay : float
        Lock to opening a closed damping valve, s.
    loop : StrokeController
    """

    name = "stroke loop"
    measurements = ("y",)

    def __init__(self, *, y_s: float, dt: float, u_max: float, ramp: float,
                 command: float | None, target_stroke: float | None, damper: str,
                 u_open: float, open_delay: float, loop: StrokeController) -> None:
        self.y_s, self.Tp, self.u_max, self.ramp = y_s, float(dt), u_max, ramp
        self.command, self.target, self.damper = command, target_stroke, damper
        self.u_open, self.open_delay, self.loop = float(u_open), open_delay, loop

    def reset(self, plant, x0) -> None:
        self.t_lock = self.t_open = None
        self.u_damp = self.u_open if self.damper == "open" else 0.0
        self.udir = 0.0
        self.retracted = False
        self.nu = plant.nu

    def step(self, k, t, y_m, preview):
        """The plant's inputs: the damping-valve and the directional command (V), the
        others (the pump's unloading) 0."""
        ys = self.y_s - y_m[0]
        if self.target is None:
            udir = float(self.command)
        elif self.t_lock is None and abs(self.target - ys) <= self.loop.tolerance:
            self.t_lock, udir = float(t), 0.0
        else:
            udir = 0.0 if self.t_lock is not None else self.loop.command(
                ys=ys, target=self.target, u_max=self.u_max)
        if self.damper == "closed" and self.t_lock is not None and self.t_open is None \
                and t >= self.t_lock + self.open_delay - 1e-12:
            self.t_open, self.u_damp = float(t), self.u_open
        # the valve amplifier's ramp: the command moves at most u_max per ramp time
        # (a lock closes the valve at once: the amplifier's stop, not a ramped command)
        if self.t_lock is None:
            udir = amplifier_ramp(self.udir, udir, u_max=self.u_max, ramp=self.ramp,
                                  dt=self.Tp)
        self.udir = udir
        self.retracted = self.retracted or udir < 0
        u = np.zeros(self.nu)
        u[:2] = self.u_damp, udir
        return u


@dataclass(frozen=True)
class LegMoveResult(PlantRun):
    """A leg-move run.

    Attributes
    ----------
    table : pandas.DataFrame
        :data:`MOVE_COLUMNS` (units :data:`MOVE_UNITS`).
    t_lock_s : float or None
        When the stroke controller locked the leg, s (None: no target or not reached).
    damper_open_s : float or None
        When the damping valve was opened after the lock, s.
    damper_jump_m : float or None
        Stroke change from opening the damping valve to the end of the run, m.
    metrics : dict
        Scalars of the run (SI; :func:`move_leg`).
    settings : dict
        What was asked (command or target, start stroke, load, mass, damper option).
    plant : Plant
        The circuit plant that ran (``actuator.y_s`` = the start stroke).
    x, u, outputs : ndarray (N, nx), (N, nu), (N, n_out)
        Its states, inputs (damping valve, directional command; V) and outputs, SI.
    loads : ndarray (N, 1)
        The axial load on the piston, N.
    """

    table: pd.DataFrame
    t_lock_s: float | None
    damper_open_s: float | None
    damper_jump_m: float | None
    metrics: dict
    settings: dict = field(default_factory=dict)
    plant: object = None
    x: np.ndarray | None = None
    u: np.ndarray | None = None
    outputs: np.ndarray | None = None
    loads: np.ndarray | None = None

    @property
    def t(self) -> np.ndarray:
        """Sample times, s."""
        return self.table["t"].to_numpy()


def check_move(*, params: HSDParams, command: float | None, target_stroke: float | None,
               start_stroke: float, load: float, t_end: float, dt: float) -> None:
    """Raise a one-line error for a move that cannot be run (before any work).

    Checks: exactly one of command and target; the command within +-u_max; strokes
    within 0..h; the load finite and >= 0 and within what the relief valve can hold
    (p_relief A_A); t_end and dt positive.
    """
    dv, act, sup = params.directional, params.actuator, params.supply
    if (command is None) == (target_stroke is None):
        raise ParameterError("give either a directional command or a target stroke")
    if command is not None and not (math.isfinite(command) and abs(command) <= dv.u_max):
        raise LimitError(f"directional command {command!r} V is outside "
                         f"-{dv.u_max:g}..{dv.u_max:g} V")
    for label, s in (("start stroke", start_stroke), ("target stroke", target_stroke)):
        if s is not None and not (math.isfinite(s) and 0.0 <= s <= act.h):
            raise LimitError(f"{label} {s!r} m is outside the stroke 0..{act.h:g} m")
    if not (math.isfinite(load) and load >= 0):
        raise LimitError(f"load {load!r} N must be finite and >= 0 (axial compression)")
    hold = sup.p_relief * params.A_A
    if load >= hold:
        raise LimitError(f"relief pressure {sup.p_relief / 1e6:g} MPa cannot hold the load "
                         f"{load:g} N: p_relief A_A = {sup.p_relief / 1e6:g} MPa x "
                         f"{params.A_A:.6g} m^2 = {hold:.6g} N")
    if not (math.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end {t_end!r} s must be > 0")
    if not (math.isfinite(dt) and 0 < dt <= t_end):
        raise ParameterError(f"dt {dt!r} s must be in (0, t_end]")


def move_leg(*, params: HSDParams | None = None, options: ModelOptions | None = None,
             command: float | None = None, target_stroke: float | None = None,
             start_stroke: float = 0.0, load: float | None = None, t_end: float = 10.0,
             dt: float = 1e-3, damper: str = "closed", u_open: float = 5.0,
             open_delay: float = 0.2, controller: StrokeController | None = None,
             compile: bool = False) -> LegMoveResult:
    """Run one leg with its directional valve from rest.

    Parameters
    ----------
    params : HSDParams, optional
        Leg, circuit and supply parameters (defaults).
    options : ModelOptions, optional
        Model options; ``rod_side`` sets the valve's centre ("locked": closed,
        "tank": B -> T open).
    command : float, optional
        Directional command held over the run, V (-u_max..u_max; > 0 extends).
    target_stroke : float, optional
        Stroke to reach with :class:`StrokeController`, m (0..h).
    start_stroke : float
        Stroke at t = 0, m from fully retracted.
    load : float, optional
        Axial compression load on the piston, N (default ``params.load.W``); the moved
        mass is load / g + ``actuator.m_rod``.
    t_end, dt : float
        Duration and output step, s.
    damper : {"closed", "open"}
        Damping valve while the leg moves (module docstring).
    u_open : float
        Damping-valve command when open, V.
    open_delay : float
        Time from the lock to opening a closed damping valve, s.
    controller : StrokeController, optional
    compile : bool
        Compile the interval function to C (cached).

    Returns
    -------
    LegMoveResult
        ``metrics``: final_stroke_m, max_speed_m_s (extending), min_speed_m_s,
        peak_pA_Pa, peak_pB_Pa, peak_pS_Pa, min_pS_Pa, pump_saturated_s (time with the
        relief valve passing < 1 % of the pump flow), max_stop_force_N,
        max_newton_correction, refined_steps; with a target also stroke_error_m and
        target_reached (whether the stroke loop locked; :func:`target_notice`).

    Raises
    ------
    ParameterError, LimitError
        Bad input (:func:`check_move`, the damper option, u_open).
    SolverError
        A step that does not converge at the finest level of :data:`LEG_MOVE_STEP`.
    CavitationError
        A chamber below the oil's cavitation pressure.
    """
    params = HSDParams() if params is None else params
    options = ModelOptions() if options is None else options
    load = params.load.W if load is None else float(load)
    check_move(params=params, command=command, target_stroke=target_stroke,
               start_stroke=start_stroke, load=load, t_end=t_end, dt=dt)
    if damper not in DAMPER_WHILE_MOVING:
        raise ParameterError(f"damper while moving {damper!r} is not one of {DAMPER_WHILE_MOVING}")
    params.check_u(u_open)
    controller = StrokeController() if controller is None else controller
    p = params.replace(**{"actuator.y_s": float(start_stroke)})
    mass = load / GRAVITY + p.actuator.m_rod
    plant = build_circuit_plant(p, options, mass=mass)
    x = circuit_rest_state(plant, W=load)
    n = int(round(t_end / dt))
    t = step_times(t0=0.0, dt=dt, n=n)
    ctrl = StrokeLoop(y_s=p.actuator.y_s, dt=dt, u_max=p.directional.u_max,
                      ramp=p.directional.ramp, command=command, target_stroke=target_stroke,
                      damper=damper, u_open=u_open, open_delay=open_delay, loop=controller)
    try:
        tr = drive(ctrl, plant=plant, compile=bool(compile), strategy=LEG_MOVE_STEP,
                   scenario=Scenario(t=t, loads=np.full((n + 1, 1), load), x0=x))
    except CavitationError as exc:
        raise CavitationError(str(exc).split(" (the model")[0]
                              + _cavitation_hint(exc, retracted=ctrl.retracted)) from None
    table, metrics, out = _move_table(plant, tr, load=load, target_stroke=target_stroke)
    if target_stroke is not None:
        metrics["target_reached"] = ctrl.t_lock is not None
    jump = None
    if ctrl.t_open is not None:
        ys = table["ys"].to_numpy()
        jump = float(ys[-1] - ys[int(round(ctrl.t_open / dt))])
    settings = {"command_V": command, "target_stroke_m": target_stroke,
                "start_stroke_m": float(start_stroke), "load_N": load, "mass_kg": mass,
                "t_end_s": float(t_end), "dt_s": float(dt), "damper_while_moving": damper,
                "u_open_V": float(u_open), "open_delay_s": float(open_delay),
                "rod_side": options.rod_side, "controller_gain_V_m": controller.gain,
                "controller_tolerance_m": controller.tolerance}
    return LegMoveResult(table=table, t_lock_s=ctrl.t_lock, damper_open_s=ctrl.t_open,
                         damper_jump_m=jump, metrics=metrics, settings=settings, plant=plant,
                         x=tr.x, u=tr.u, outputs=out, loads=tr.loads)


def _move_table(plant, tr, *, load: float, target_stroke: float | None):
    """(table, metrics, outputs) of a leg move's driver trace (:data:`MOVE_COLUMNS`; the
    metrics of :func:`move_leg`)."""
    X, U, t = tr.x, tr.u, tr.t
    n = t.size - 1
    dt = float(t[1] - t[0])
    p = plant.legs[0].params
    out = np.asarray(plant.outputs.map(n + 1)(X.T, U.T, np.full((1, n + 1), load)),
                     dtype=float).T
    col = {name: out[:, i] for i, name in enumerate(plant.output_names)}
    ys = p.actuator.y_s - X[:, 0]
    table = pd.DataFrame({"t": t, "ys": ys, "vs": -X[:, 1], "pA": col["pA"], "pB": col["pB"],
                          "pS": col["pS"], "udir": U[:, 1], "q_PA": col["q_PA"],
                          "q_BT": col["q_BT"]})
    saturated = col["q_relief"] < 0.01 * p.supply.q_pump
    metrics = {
        "final_stroke_m": float(ys[-1]), "max_speed_m_s": float(table["vs"].max()),
        "min_speed_m_s": float(table["vs"].min()), "peak_pA_Pa": float(col["pA"].max()),
        "peak_pB_Pa": float(col["pB"].max()), "peak_pS_Pa": float(col["pS"].max()),
        "min_pS_Pa": float(col["pS"].min()), "pump_saturated_s": float(saturated[:-1].sum() * dt),
        "max_stop_force_N": float(np.abs(col["F_stop"]).max()),
        "max_newton_correction": float(tr.corr.max()) if tr.corr.size else 0.0,
        "refined_steps": int(tr.retried.sum()),
    }
    if target_stroke is not None:
        metrics["stroke_error_m"] = float(ys[-1] - target_stroke)
    return table, metrics, out


def target_notice(res: LegMoveResult) -> str | None:
    """The one-line notice of a move that did not lock at its target stroke, else None."""
    target = res.settings.get("target_stroke_m")
    if target is None or res.t_lock_s is not None:
        return None
    m = res.metrics
    return (f"the target stroke {target:g} m was not reached in {res.settings['t_end_s']:g} s "
            f"(final stroke {m['final_stroke_m']:.4f} m, {abs(m['stroke_error_m']):.4f} m "
            "short): give a longer --t-end")


def _cavitation_hint(exc, *, retracted: bool) -> str:
    """What a leg move's cavitation says about the move (``retracted``: a retracting
    command was given)."""
    if "chamber B" in str(exc) and retracted:
        return ("; retracting, the load overran what the pump fills (use a smaller "
                "retracting command)")
    return ("; the load ran ahead of its oil: stored pressure (a charged accumulator, "
            "a trapped chamber, a vented rod side) accelerated it beyond what the "
            "circuit feeds (docs/circuit.md §6)")


__all__ = ["DAMPER_WHILE_MOVING", "LEG_MOVE_STEP", "MOVE_COLUMNS", "MOVE_UNITS", "LegMoveResult",
           "StrokeController", "StrokeLoop", "check_move", "move_leg", "target_notice"]
