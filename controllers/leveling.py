"""Lifting the machine off its tracks and leveling it on its four legs.

Architecture (``docs/leveling.md``): leveling in platform coordinates. The controller
reads a two-axis inclinometer (roll, pitch), the four legs' position transducers and one
pressure transducer per leg (p_A), and commands the four directional valves:

    u_i = K_p (e_h + y_i e_roll - x_i e_pitch) / cos(alpha_i) - K_t p_i twist

e_h = h_ref - h_est the height error (h_est the on-track height plus the mean vertical
stroke since each foot's contact), e_roll, e_pitch the tilt errors (targets 0), p =
(1, -1, -1, 1) the twist pattern, twist = sum p_i A_A p_A,i the legs' load twist (the
least-squares split's value is 0; the rod sides' common pressure cancels in it). The
three rigid-body coordinates and the twist are decoupled in the legs' strokes (the twist
pattern is orthogonal to the rigid-body motions of a rectangular leg layout), so each
loop is a proportional loop on an integrator (the legs' speed follows their command).

Phases: ``feet_down`` (each leg extends at a fixed command until, after it has moved,
its p_A rises by ``contact_pressure`` above the lowest it read while moving freely: its
foot is on the ground; a grounded leg then holds that pressure while the others come
down), ``lift`` (h_ref ramps at ``lift_speed`` to the target height; the tilt and twist
loops act from here on, so that no diagonal pair takes the machine), ``level`` (until
tilt and height are within tolerance for ``hold_s``), ``equalise`` (until the twist is
within ``twist_tol`` of the weight as well), ``locked`` (valves centred, the pump
unloaded, the damping valves opened; after ``settle_s`` the lock is verified and the
machine leveled again if the tilt is out of tolerance). With a cycle: the robot's cycle
runs after the verified lock, and between bricks the controller re-levels (phase
``relevel``: damping valves shut, the loops on) when the measured tilt leaves the
tolerance, counting those events.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hydraulics.circuit import amplifier_ramp
from hydraulics.integrator import RefiningStep
from hydraulics.leveling_plant import (
    S_REF,
    Ground,
    build_leveling_plant,
    ground_loads,
    rest_state,
    target_strokes,
)
from hydraulics.platform import TWIST_PATTERN, static_leg_forces
from hydraulics.simulate import NEWTON_TOL, check_cavitation
from rbs_base.errors import LimitError, ParameterError, SolverError

#: Phases in order.
PHASES = ("feet_down", "lift", "level", "equalise", "locked", "cycle", "relevel")
ARCMIN = math.pi / (180.0 * 60.0)


@dataclass(frozen=True)
class Inclinometer:
    """A two-axis inclinometer (assumptions: a high-resolution MEMS/electrolytic sensor).

    Attributes
    ----------
    resolution : float
        Output resolution, rad (0.005 deg = 0.3 arcmin).
    noise_std : float
        Noise standard deviation, rad (0.002 deg).
    tau : float
        Output filter time constant, s (0.1 s).
    """

    resolution: float = math.radians(0.005)
    noise_std: float = math.radians(0.002)
    tau: float = 0.1

    def to_dict(self) -> dict:
        """SI entries for sidecars."""
        return {"inclinometer_resolution_rad": self.resolution,
                "inclinometer_noise_std_rad": self.noise_std, "inclinometer_tau_s": self.tau}


@dataclass(frozen=True)
class LevelingSettings:
    """The leveling controller's settings (module docstring).

    Attributes
    ----------
    height : float or None
        Target height of the pivot-plane centre above the track plane, m (None: the
        tracks' depth plus ``default_lift``).
    default_lift : float
        m (0.10).
    tol_arcmin : float
        Tilt tolerance, arcmin (1).
    height_tol : float
        m (2 mm).
    twist_tol : float
        Of the machine's weight, - (0.05).
    feet_down_command : float
        V (3).
    contact_pressure : float
        Rise of p_A above its free-extension minimum that says the foot is on the ground,
        Pa (1 MPa, about 2 kN).
    contact_travel : float
        Stroke a leg must have moved before a contact counts, m (5 mm).
    lift_speed : float
        Height ramp, m/s (0.025: below the pump's share of four legs, 0.042 m/s).
    gain : float
        V per m of a leg's vertical error (20).
    twist_gain : float
        V per N of twist (5e-7: the twist's stiffness, ~6e7 N/m of stroke pattern,
        times ~0.13 m/s per V makes a rate of ~3.6 /s).
    hold_gain : float
        V per Pa of a grounded leg's pressure error while the others come down (5e-8:
        1 V at 20 MPa; the loop's rate ~15 /s, below the spool's 63 /s).
    hold_s : float
        Time within tolerance before the next phase, s (0.5).
    dt : float
        Controller sample and output step, s (0.01).
    max_time : float
        Leveling time limit, s (90).
    damper_u : float
        Damping-valve command for the cycle, V (5).
    damper_ramp_s : float
        Time over which the damping valves open after the lock, s (0.5).
    settle_s : float
        Time after the damping valves open (or after a re-lock) before the lock is
        verified, s (4: the closed centre's leakage pressurises the rod sides with a time
        constant of ~1.7 s).
    max_relocks : int
        Times the controller levels again when the verified tilt is out of tolerance (3).
    """

    height: float | None = None
    default_lift: float = 0.10
    tol_arcmin: float = 1.0
    height_tol: float = 2e-3
    twist_tol: float = 0.05
    feet_down_command: float = 3.0
    contact_pressure: float = 1.0e6
    contact_travel: float = 5e-3
    lift_speed: float = 0.025
    gain: float = 20.0
    twist_gain: float = 2e-6
    hold_gain: float = 5e-8
    hold_s: float = 0.5
    dt: float = 0.01
    max_time: float = 90.0
    damper_u: float = 5.0
    damper_ramp_s: float = 0.5
    settle_s: float = 4.0
    max_relocks: int = 3


@dataclass(frozen=True)
class LevelingRun:
    """A leveling run: the table, the summary and what it ran on.

    Attributes
    ----------
    table : pandas.DataFrame
        :data:`LEVELING_COLUMNS`.
    summary : dict
        The sidecar's figures (:func:`level_machine`).
    plant, x, u, loads : the plant, its states (N, nx), inputs (N, nu), loads (N, nF)
    """

    table: pd.DataFrame
    summary: dict
    plant: object = None
    x: np.ndarray | None = None
    u: np.ndarray | None = None
    loads: np.ndarray | None = None
    settings: dict = field(default_factory=dict)


LEVELING_COLUMNS = ("t", "height", "roll", "pitch", "ys1", "ys2", "ys3", "ys4", "pA1", "pA2",
                    "pA3", "pA4", "pB1", "pB2", "pB3", "pB4", "foot1", "foot2", "foot3",
                    "foot4", "track", "udir1", "udir2", "udir3", "udir4", "phase")
LEVELING_UNITS = {"t": "s", "height": "m (pivot-plane centre above the track plane)",
                  "roll": "rad (true)", "pitch": "rad (true)",
                  **{f"ys{i}": "m (stroke from fully retracted)" for i in range(1, 5)},
                  **{f"pA{i}": "Pa gauge" for i in range(1, 5)},
                  **{f"pB{i}": "Pa gauge" for i in range(1, 5)},
                  **{f"foot{i}": "N (axial leg force, compression positive)" for i in range(1, 5)},
                  "track": "N (total track contact force)",
                  **{f"udir{i}": "V (directional command)" for i in range(1, 5)},
                  "phase": "name"}


@dataclass(frozen=True)
class LockedState:
    """The leveled machine at its verified lock: what a platform run starts from.

    Attributes
    ----------
    t_s : float
        Time of the lock's verification in the leveling run, s.
    static_loads : tuple of float
        Each leg's axial force there, N (compression positive).
    strokes : tuple of float
        Each leg's stroke, m (from fully retracted).
    pB : tuple of float
        Each leg's locked rod-side pressure, Pa gauge.
    """

    t_s: float
    static_loads: tuple
    strokes: tuple
    pB: tuple

    @property
    def leg_changes(self) -> list[dict]:
        """Each leg's parameter changes (``HSDParams.replace`` keys): its stroke
        ``actuator.y_s`` and rod-side pressure ``p_B0``."""
        return [{"actuator.y_s": y, "p_B0": p} for y, p in zip(self.strokes, self.pB,
                                                                strict=True)]

    def to_dict(self) -> dict:
        """SI lists for sidecars."""
        return {"t_s": self.t_s, "strokes_m": list(self.strokes), "pB_Pa": list(self.pB),
                "static_loads_N": list(self.static_loads)}


def locked_state(table: pd.DataFrame, *, t_verified: float | None) -> LockedState:
    """The machine's state at the verified lock of a leveling run's table
    (:data:`LEVELING_COLUMNS`; ``LevelingRun.table`` and ``summary["t_verified_s"]``).

    Raises
    ------
    ParameterError
        The leveling did not lock, or a leg is not carrying load there.
    """
    if t_verified is None:
        raise ParameterError("the leveling did not lock (no verified lock time)")
    k = int(np.argmin(np.abs(table["t"].to_numpy(float) - float(t_verified))))
    row = table.iloc[k]
    loads = tuple(float(row[f"foot{i}"]) for i in range(1, 5))
    if not np.isfinite(loads).all() or min(loads) <= 0:
        raise ParameterError(f"leg loads {list(loads)} N at t = {float(t_verified):g} s are not "
                             "all positive (the machine is not standing on its four legs)")
    return LockedState(t_s=float(row["t"]), static_loads=loads,
                       strokes=tuple(float(row[f"ys{i}"]) for i in range(1, 5)),
                       pB=tuple(float(row[f"pB{i}"]) for i in range(1, 5)))


def _leveling_feet():
    from hydraulics.feet import FootParams

    # a 0.25 m pad on compacted gravel (subgrade modulus ~300 MN/m^3: 2e7 N/m), not the
    # shock studies' concrete slab (1e9 N/m); smoothed over 0.1 mm
    return FootParams(stiffness=2e7, width=1e-4)


#: The feet's contact on the site's ground during leveling (assumption: compacted gravel).
LEVELING_FEET = _leveling_feet()


def check_leveling(*, platform, params, ground: Ground, settings: LevelingSettings,
                   tracks, Q0, inclinometer: Inclinometer) -> tuple[float, np.ndarray]:
    """Refuse a leveling that cannot work (one-line errors); the target height and strokes.

    Checks the tolerance against the inclinometer's resolution, each foot's reach, the
    target height against the stroke and the tracks' clearance, and (with Q0, the static
    generalised force) that the supply can lift the most loaded leg.
    """
    if platform.n_legs != 4:
        raise ParameterError(f"leveling needs the machine's four legs (its tracks, four feet "
                             f"and --ground H1 H2 H3 H4); this platform has {platform.n_legs}")
    h = params.actuator.h
    tol = settings.tol_arcmin * ARCMIN
    if not (math.isfinite(settings.tol_arcmin) and tol >= inclinometer.resolution):
        raise LimitError(f"tilt tolerance {settings.tol_arcmin!r} arcmin is below the "
                         f"inclinometer's resolution {inclinometer.resolution / ARCMIN:.3g} arcmin")
    height = tracks.bottom + settings.default_lift if settings.height is None else settings.height
    if not math.isfinite(height):
        raise LimitError(f"target height {height!r} m must be finite")
    s_t = target_strokes(platform=platform, tracks=tracks, ground=ground, height=height)
    # the ground first: a foot that cannot reach its ground at full stroke
    reach = target_strokes(platform=platform, tracks=tracks, ground=ground,
                           height=tracks.bottom)
    for i, s in enumerate(reach):
        if s < S_REF:
            raise LimitError(f"ground offset of leg {i + 1} ({ground.offsets[i]:+.4g} m) is "
                             f"above its retracted foot ({tracks.foot_clearance:g} m over the "
                             "track plane): the machine cannot stand there on its tracks")
        if s > h:
            raise LimitError(f"ground offset of leg {i + 1} ({ground.offsets[i]:+.4g} m) is "
                             f"beyond the stroke: the foot reaches it at {s:.4g} m > h = {h:g} m")
    # every track point must clear its ground at the target (the machine off its tracks)
    pts = tracks.points
    clear = height - tracks.bottom - ground.plane(pts)
    if height <= tracks.bottom or clear.min() <= 0:
        raise LimitError(f"target height {height:.4g} m does not lift the tracks off the ground "
                         f"(it needs > {tracks.bottom + max(ground.plane(pts).max(), 0):.4g} m)")
    for i, s in enumerate(s_t):
        if not (0.0 < s < h):
            raise LimitError(f"target height {height:.4g} m is outside the stroke: leg {i + 1} "
                             f"would need {s:.4g} m (0..{h:g} m)")
    if Q0 is None:
        return height, s_t
    forces = static_leg_forces(platform=platform, Q0=Q0).forces
    cap = params.supply.p_relief * params.A_A * np.cos(platform.inclination_array)
    worst = int(np.argmax(forces - cap))
    if forces[worst] >= cap[worst]:
        raise LimitError(f"the supply cannot lift leg {worst + 1}: p_relief A_A cos(alpha) = "
                         f"{cap[worst]:.6g} N is below its static load {forces[worst]:.6g} N")
    return height, s_t


def _measure(rng, x, plant, ins: Inclinometer, filt, dt):
    """Strokes, p_A and the filtered, quantised tilt the controller sees."""
    from hydraulics.sensors import SensorNoise

    noise = SensorNoise()
    n = 4
    ym = np.asarray(plant.leg_motion(x), dtype=float).ravel()[:n]
    strokes = plant.legs[0].params.actuator.y_s - ym + rng.normal(0, noise.position_std, n)
    pA = np.array([x[sl][0] for sl in plant.leg_slices]) + rng.normal(0, noise.pressure_std, n)
    tilt = x[1:3] + rng.normal(0, ins.noise_std, 2)
    a = dt / (ins.tau + dt)
    filt = filt + a * (tilt - filt)
    q = np.round(filt / ins.resolution) * ins.resolution
    return strokes, pA, q, filt


class LevelingController:
    """The phase machine and the loops of the module docstring, one sample at a time.

    Parameters
    ----------
    platform : Platform
        Leg positions and inclinations.
    settings : LevelingSettings
    height : float
        Target height, m.
    A_A : float
        Piston area, m^2 (the legs' force from p_A).
    bottom : float
        The machine's height on its tracks, m (the height estimate's origin).
    weight : float
        The machine's weight, N (the twist tolerance's reference).
    u_max, retract : float
        Largest extending and retracting command, V.
    checks : sequence of float
        Times after the cycle's start when the tilt is checked (between bricks), s.
    """

    def __init__(self, *, platform, settings: LevelingSettings, height: float, A_A: float,
                 bottom: float, weight: float, u_max: float, retract: float = 2.0,
                 checks=()) -> None:
        self.s, self.height, self.A_A, self.bottom = settings, height, A_A, bottom
        self.weight, self.u_max, self.retract = weight, u_max, retract
        self.xy = platform.leg_xy
        self.cos_a = np.cos(platform.inclination_array)
        self.tol = settings.tol_arcmin * ARCMIN
        self.phase = "feet_down"
        self.s_start = None
        self.s_contact = np.full(4, np.nan)
        self.pA_min = np.full(4, np.inf)
        self.p_hold = np.zeros(4)
        self.t_contact = self.t_locked = self.t_open = self.t_cycle0 = None
        self.t_check = self.t_verified = self.t_reopen = None
        self.verified = False
        self.relocks = 0
        self.h_ref = None
        self.held = 0.0
        self.events = 0
        self.checks = list(checks)
        self.u_damp = 0.0

    def height_estimate(self, strokes) -> float | None:
        """On-track height plus the mean vertical stroke since each foot's contact, m."""
        if not np.isfinite(self.s_contact).all():
            return None
        return self.bottom + float(np.mean(self.cos_a * (strokes - self.s_contact)))

    def _loops(self, e_h: float, tilt_m, twist: float) -> np.ndarray:
        """The height, tilt and twist loops (module docstring), clipped, V."""
        xy = self.xy
        cmd = self.s.gain * (e_h - xy[:, 1] * tilt_m[0] + xy[:, 0] * tilt_m[1]) / self.cos_a
        cmd = cmd - self.s.twist_gain * TWIST_PATTERN * twist
        return np.clip(cmd, -self.retract, self.u_max)

    def step(self, t: float, *, strokes, pA, tilt) -> np.ndarray:
        """Directional commands (V, 4) from the measurements at time t (s)."""
        s = self.s
        if self.s_start is None:
            self.s_start = np.array(strokes, dtype=float)
        h_est = self.height_estimate(strokes)
        twist = float(TWIST_PATTERN @ (self.A_A * np.asarray(pA)))
        tilt_ok = math.hypot(*tilt) <= self.tol
        cmd = np.zeros(4)
        if self.phase == "feet_down":
            for i in range(4):
                if np.isfinite(self.s_contact[i]):
                    # on the ground: hold the contact pressure while the others come down
                    # (a centred spool would lock a vented rod side that the rising load
                    # then sucks empty)
                    cmd[i] = s.hold_gain * (self.p_hold[i] - pA[i])
                    continue
                moved = strokes[i] - self.s_start[i] > s.contact_travel
                self.pA_min[i] = min(self.pA_min[i], pA[i])
                if moved and pA[i] - self.pA_min[i] > s.contact_pressure:
                    self.s_contact[i] = strokes[i]
                    self.p_hold[i] = pA[i]
                    self.t_contact = t if self.t_contact is None else self.t_contact
                else:
                    cmd[i] = s.feet_down_command
            cmd = np.clip(cmd, -self.retract, self.u_max)
            if np.isfinite(self.s_contact).all():
                self.phase, self.h_ref = "lift", self.bottom
            return cmd
        if self.phase == "lift":
            self.h_ref = min(self.height, self.h_ref + s.lift_speed * s.dt)
            if self.h_ref >= self.height:
                self.phase, self.held = "level", 0.0
            return self._loops(self.h_ref - h_est, tilt, twist)
        if self.phase in ("level", "equalise"):
            h_ok = abs(self.h_ref - h_est) <= s.height_tol
            tw_ok = abs(twist) <= s.twist_tol * self.weight
            equalise = self.phase == "equalise"
            done = tilt_ok and h_ok and (tw_ok or not equalise)
            self.held = self.held + s.dt if done else 0.0
            if self.held >= s.hold_s:
                self.held = 0.0
                if equalise:
                    self.phase, self.t_locked = "locked", t
                    if self.t_open is not None:
                        self.t_check = t + s.settle_s
                    return cmd
                self.phase = "equalise"
            return self._loops(self.h_ref - h_est, tilt, twist)
        if self.phase == "locked":
            if self.t_open is None and t >= self.t_locked + 0.2:
                self.t_open = t
                self.t_check = t + s.settle_s
            if self.t_open is not None:
                # the damping valves open over damper_ramp_s: a step lets the accumulators,
                # charged at the start's p_A, slam into chambers A
                self.u_damp = s.damper_u * min(1.0, (t - self.t_open) / s.damper_ramp_s)
            if not self.verified and self.t_check is not None and t >= self.t_check:
                # the lock settles (the closed centre's leakage pressurises the rod sides,
                # the damping valves open): verify, and level again when out of tolerance
                if tilt_ok or self.relocks >= s.max_relocks:
                    self.verified, self.t_verified = True, t
                else:
                    self.relocks += 1
                    self.phase, self.held = "level", 0.0
            return cmd
        if self.phase == "cycle":
            if self.t_reopen is not None:
                self.u_damp = s.damper_u * min(1.0, (t - self.t_reopen) / s.damper_ramp_s)
            if self.checks and t - self.t_cycle0 >= self.checks[0]:
                self.checks.pop(0)
                if not tilt_ok:
                    self.events += 1
                    self.phase, self.held, self.h_ref = "relevel", 0.0, h_est
            return cmd
        # relevel: the damping valves shut (an accumulator at its precharge would take the
        # oil meant to move the leg), the tilt loop with the height and twist held, until
        # the tilt is within tolerance; then the valves open again over damper_ramp_s
        self.u_damp = 0.0
        self.held = self.held + s.dt if tilt_ok else 0.0
        if self.held >= s.hold_s:
            self.phase, self.t_reopen = "cycle", t
            return cmd
        return self._loops(self.h_ref - h_est, tilt, twist)


def level_machine(*, platform, params, options=None, ground: Ground | None = None,
                  settings: LevelingSettings | None = None, tracks=None, feet=None,
                  Q0=None, inclinometer: Inclinometer | None = None, cycle=None,
                  seed: int = 0) -> LevelingRun:
    """Lift the machine off its tracks, level it, lock it; optionally run a cycle.

    Parameters
    ----------
    platform : Platform
    params : HSDParams
    options : ModelOptions, optional
    ground : Ground, optional
        Default level ground.
    settings : LevelingSettings, optional
    tracks : TrackParams, optional
    feet : FootParams, optional
    Q0 : array_like (3,)
        Static generalised force (platform and robot at rest), N, N m, N m.
    inclinometer : Inclinometer, optional
    cycle : PlatformCase, optional
        The robot's cycle to run after the lock (its Q over time; its placements are the
        instants between bricks when the tilt is checked).
    seed : int
        Sensor noise.

    Returns
    -------
    LevelingRun
        ``summary``: leveling_time_s (first foot contact to locked), final_tilt_arcmin,
        final_height_m, target_height_m, final_leg_forces_N (axial), twist_N,
        min_foot_force_N and max_tilt_deg (from track lift-off on), relevel_events (with
        a cycle), t_contact_s, t_liftoff_s, t_locked_s, the damping valves' opening jump.
    """
    from hydraulics.ground import TrackParams

    settings = LevelingSettings() if settings is None else settings
    ground = Ground() if ground is None else ground
    tracks = TrackParams() if tracks is None else tracks
    feet = LEVELING_FEET if feet is None else feet
    ins = Inclinometer() if inclinometer is None else inclinometer
    if Q0 is None:
        raise ParameterError("level_machine needs the static generalised force Q0")
    Q0 = np.asarray(Q0, dtype=float)
    height, _ = check_leveling(platform=platform, params=params, ground=ground,
                               settings=settings, tracks=tracks, Q0=Q0, inclinometer=ins)
    plant = build_leveling_plant(platform=platform, params=params, options=options,
                                 tracks=tracks, feet=feet)
    dt = settings.dt
    F_static = ground_loads(plant, platform=platform, ground=ground, Q0=Q0)
    x = rest_state(plant, loads=F_static)
    # full Newton: the simplified iteration diverges where a spool opens on a 13 MPa rod
    # side (measured at 0.6 ms steps); steps of 2.5 ms: largest correction 1e-4. A foot's
    # landing and the damping valves' opening take the finer levels (0.6 ms, 6 Newton
    # iterations: with 4 and 5 the opening did not converge at 0.16 ms)
    step = RefiningStep(plant, dt=dt, pieces=4, substeps=1, newton=3, full_newton=True,
                        refine=(1, 4, 16), tol=NEWTON_TOL, extra_newton=3)
    p = plant.legs[0].params
    u_max = p.directional.u_max
    weight = -Q0[0]
    ctrl = LevelingController(platform=platform, settings=settings, height=height, A_A=p.A_A,
                              bottom=tracks.bottom, weight=weight, u_max=u_max,
                              checks=[] if cycle is None else
                              [float(e["t_s"]) for e in cycle.placements])
    rng = np.random.default_rng(seed)
    filt = x[1:3].copy()
    n_cycle = 0 if cycle is None else int(math.ceil(cycle.t[-1] / dt))
    N = int(math.ceil(settings.max_time / dt)) + n_cycle + int(math.ceil(2.0 / dt))
    X = np.empty((N + 1, plant.nx))
    U = np.zeros((N + 1, plant.nu))
    L = np.tile(F_static, (N + 1, 1))
    X[0] = x
    phases = []
    udir_prev = np.zeros(4)
    k = 0
    while k < N:
        t = k * dt
        strokes, pA_m, tilt_m, filt = _measure(rng, x, plant, ins, filt, dt)
        if ctrl.phase == "locked" and cycle is not None and ctrl.verified:
            ctrl.phase, ctrl.t_cycle0 = "cycle", t
        cmd = ctrl.step(t, strokes=strokes, pA=pA_m, tilt=tilt_m)
        if ctrl.t_locked is None and t > settings.max_time:
            raise SolverError(f"leveling did not lock within {settings.max_time:g} s "
                              f"(phase {ctrl.phase})")
        udir = np.array([amplifier_ramp(udir_prev[i], cmd[i], u_max=u_max,
                                        ramp=p.directional.ramp, dt=dt) for i in range(4)])
        if ctrl.phase in ("locked", "cycle"):
            udir = np.zeros(4)                       # the lock: the amplifier's stop
        udir_prev = udir
        if ctrl.t_cycle0 is not None:
            t_end = float(cycle.t[-1])
            for row, tc in ((k, t - ctrl.t_cycle0), (k + 1, t + dt - ctrl.t_cycle0)):
                tc = min(tc, t_end)
                L[row, :3] = [np.interp(tc, cycle.t, cycle.Q[:, j]) for j in range(3)]
        u = np.empty(plant.nu)
        u[0:8:2], u[1:8:2] = ctrl.u_damp, udir
        # every leg locked: the pump is unloaded (else the closed centres' leakage lifts
        # each rod side to half the supply pressure and the level sinks)
        u[8] = 1.0 if ctrl.phase in ("locked", "cycle") else 0.0
        U[k] = u
        res = step(x, u, L[k], L[k + 1])
        if res is None:
            raise SolverError(f"leveling: the step at t = {t:.3f} s did not converge "
                              "at 16 steps of dt/16")
        x = res[0]
        X[k + 1] = x
        phases.append(ctrl.phase)
        k += 1
        if cycle is not None and ctrl.t_cycle0 is not None and t - ctrl.t_cycle0 >= cycle.t[-1]:
            break
        if cycle is None and ctrl.verified:
            break
    n = k
    X, U, L = X[:n + 1], U[:n + 1], L[:n + 1]
    U[n] = U[n - 1]
    phases.append(phases[-1])
    t = np.arange(n + 1) * dt
    check_cavitation(plant, t, X)
    return _leveling_result(plant=plant, t=t, X=X, U=U, L=L, phases=phases,
                            height=height, events=ctrl.events if cycle is not None else None,
                            t_contact=ctrl.t_contact, t_locked=ctrl.t_locked,
                            t_open=ctrl.t_open, t_verified=ctrl.t_verified,
                            relocks=ctrl.relocks,
                            weight=weight, settings=settings, ground=ground, tracks=tracks,
                            inclinometer=ins)


def _leveling_result(*, plant, t, X, U, L, phases, height, events, t_contact, t_locked,
                     t_open, t_verified, relocks, weight, settings, ground, tracks,
                     inclinometer) -> LevelingRun:
    load = plant.load
    n = t.size
    ym = np.asarray(plant.leg_motion.map(n)(X.T), dtype=float).T[:, :4]
    strokes = plant.legs[0].params.actuator.y_s - ym
    forces = np.asarray(plant.leg_forces.map(n)(X.T), dtype=float).T
    pA = np.column_stack([X[:, sl][:, 0] for sl in plant.leg_slices])
    pB = np.column_stack([X[:, sl][:, 1] for sl in plant.leg_slices])
    tr = load.tracks
    pen = load.track_penetration(X, L)
    track = (tr.stiffness * np.where(pen <= 0, 0.0, np.where(pen < tr.width, pen**2 / (2 * tr.width),
                                                              pen - tr.width / 2))).sum(axis=1)
    table = pd.DataFrame({"t": t, "height": X[:, 0], "roll": X[:, 1], "pitch": X[:, 2],
                          **{f"ys{i + 1}": strokes[:, i] for i in range(4)},
                          **{f"pA{i + 1}": pA[:, i] for i in range(4)},
                          **{f"pB{i + 1}": pB[:, i] for i in range(4)},
                          **{f"foot{i + 1}": forces[:, i] for i in range(4)},
                          "track": track,
                          **{f"udir{i + 1}": U[:, 2 * i + 1] for i in range(4)},
                          "phase": phases})
    off = np.nonzero(track <= 0)[0]
    k_off = int(off[0]) if off.size else None
    tilt = np.hypot(X[:, 1], X[:, 2])
    k_lock = n - 1 if t_verified is None else min(n - 1, int(round(t_verified / settings.dt)))
    k_open = int(round(t_open / settings.dt)) if t_open is not None else None
    jump = None
    if k_open is not None:
        k_end = min(n - 1, k_open + int(round(1.5 / settings.dt)))
        jump = {"height_m": float(X[k_end, 0] - X[k_open, 0]),
                "tilt_arcmin": float((tilt[k_end] - tilt[k_open]) / ARCMIN)}
    f_lock = forces[k_lock]
    summary = {
        "leveling_time_s": None if t_contact is None or t_locked is None
        else float(t_locked - t_contact),
        "final_tilt_arcmin": float(tilt[k_lock] / ARCMIN),
        "final_height_m": float(X[k_lock, 0]), "target_height_m": float(height),
        "final_leg_forces_N": f_lock.tolist(),
        "twist_N": float(TWIST_PATTERN @ f_lock),
        "min_foot_force_N": None if k_off is None else float(forces[k_off:].min()),
        "max_tilt_deg": None if k_off is None else float(np.degrees(tilt[k_off:].max())),
        "relevel_events": events,
        "t_contact_s": t_contact, "t_liftoff_s": None if k_off is None else float(t[k_off]),
        "t_locked_s": t_locked, "t_verified_s": t_verified, "relocks": int(relocks),
        "damper_open_s": None if k_open is None else float(t[k_open]),
        "damper_open_jump": jump, "weight_N": weight,
        "end_tilt_arcmin": float(tilt[-1] / ARCMIN),
    }
    return LevelingRun(table=table, summary=summary, plant=plant, x=X, u=U, loads=L,
                       settings={**settings.__dict__, **ground.to_dict(), **tracks.to_dict(),
                                 **inclinometer.to_dict()})


__all__ = [
    "ARCMIN",
    "LEVELING_COLUMNS",
    "LEVELING_FEET",
    "LEVELING_UNITS",
    "PHASES",
    "Inclinometer",
    "LevelingRun",
    "LevelingSettings",
    "LockedState",
    "check_leveling",
    "level_machine",
    "locked_state",
]
