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

from controllers.base import PythonController
from controllers.loop import LoadTrigger, Scenario, StepStrategy, drive
from hydraulics.circuit import amplifier_ramp
from hydraulics.laws import contact_spring
from hydraulics.leveling_plant import (
    S_REF,
    Ground,
    build_leveling_plant,
    ground_loads,
    rest_state,
    target_strokes,
)
from hydraulics.platform import TWIST_PATTERN, robot_mass_entries, static_leg_forces
from hydraulics.run import PlantRun
from hydraulics.simulate import step_times
from rbs_base.errors import LimitError, ParameterError, SolverError

#: The leveling's plant step: four pieces of T_p / 4 = 2.5 ms with full Newton (the
#: simplified iteration diverges where a spool opens on a 13 MPa rod side, measured at
#: 0.6 ms steps; at 2.5 ms the largest correction is 1e-4); a foot's landing and the
#: damping valves' opening take the finer levels (0.6 ms with 6 iterations: with 4 and 5
#: the opening did not converge at 0.16 ms).
LEVELING_STEP = StepStrategy(substeps=1, newton=3, pieces=4, full_newton=True,
                             refine=(1, 4, 16), extra_newton=3)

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


#: When the damping valves open in a leveling (:attr:`LevelingSettings.damper_open`).
DAMPER_OPENINGS = ("lock", "lift")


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
    damper_open : {"lock", "lift"}
        When the damping valves open: 0.2 s after the lock (the accumulators then take
        oil from the locked legs only) or at the lift's start (the pump charges them as
        the legs rise, and the loops level the machine with them open).
    preload_charge_s : float or None
        With B-line preload valves: None, they hold the rod sides for as long as the
        machine stands locked (regulated); a time, s: they charge the rod sides for that
        long from each lock, then switch out (charged), the rod locks, if fitted,
        closing then.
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
    preload_charge_s: float | None = None
    damper_open: str = "lock"

    def __post_init__(self) -> None:
        if self.damper_open not in DAMPER_OPENINGS:
            raise ParameterError(f"damper_open {self.damper_open!r}: one of "
                                 f"{', '.join(DAMPER_OPENINGS)}")


@dataclass(frozen=True)
class LevelingRun(PlantRun):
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

    @property
    def t(self) -> np.ndarray:
        """Sample times, s."""
        return self.table["t"].to_numpy()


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


#: The largest tilt tolerance a leveling accepts, arcmin: 1 deg (the machine off its
#: tracks must never tilt beyond 0.8 deg; a tolerance above that levels nothing).
MAX_TOL_ARCMIN = 60.0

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
    res = inclinometer.resolution / ARCMIN
    if not math.isfinite(settings.tol_arcmin):
        raise LimitError(f"tilt tolerance {settings.tol_arcmin!r} arcmin must be a finite number "
                         f"({res:.3g}..{MAX_TOL_ARCMIN:g} arcmin)")
    if settings.tol_arcmin < res * (1 - 1e-12):
        raise LimitError(f"tilt tolerance {settings.tol_arcmin!r} arcmin is below the "
                         f"inclinometer's resolution {res:.3g} arcmin")
    if settings.tol_arcmin > MAX_TOL_ARCMIN:
        raise LimitError(f"tilt tolerance {settings.tol_arcmin!r} arcmin is above "
                         f"{MAX_TOL_ARCMIN:g} arcmin (1 deg): that does not level the machine")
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
                         f"{cap[worst]:.6g} N is below its static load {forces[worst]:.6g} N "
                         "(the platform's and the robot's weight on it)")
    return height, s_t


class LevelingController(PythonController):
    """The phase machine and the loops of the module docstring, a controller of the
    driver's protocol (:mod:`controllers.base`): every sample it reads the legs' strokes
    and p_A and the inclinometer, and returns the plant's nine inputs (each leg's damping
    valve and directional command after the amplifier's ramp, the pump's unloading).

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
    ramp : float
        The valve amplifier's ramp time (0 to u_max), s.
    inclinometer : Inclinometer, optional
    checks : sequence of float
        Times after the cycle's start when the tilt is checked (between bricks), s.
    cycle_s : float, optional
        Duration of the robot's cycle run after the verified lock, s (None: the run ends
        at the verified lock).
    """

    name = "leveling"
    measurements = (tuple(f"ys{i}" for i in range(1, 5)) + tuple(f"pA{i}" for i in range(1, 5))
                    + ("roll", "pitch"))

    def __init__(self, *, platform, settings: LevelingSettings, height: float, A_A: float,
                 bottom: float, weight: float, u_max: float, retract: float = 2.0,
                 ramp: float = 0.0, inclinometer: Inclinometer | None = None, checks=(),
                 cycle_s: float | None = None) -> None:
        from hydraulics.sensors import SensorNoise

        self.s, self.height, self.A_A, self.bottom = settings, height, A_A, bottom
        self.weight, self.u_max, self.retract, self.ramp = weight, u_max, retract, ramp
        self.Tp = settings.dt
        self.ins = Inclinometer() if inclinometer is None else inclinometer
        self.sensor_noise = SensorNoise()
        self.xy = platform.leg_xy
        self.cos_a = np.cos(platform.inclination_array)
        self.tol = settings.tol_arcmin * ARCMIN
        self.checks0, self.cycle_s = list(checks), cycle_s
        self._start()

    def _start(self) -> None:
        """The phase machine at its first sample."""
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
        self.events = {}
        self.relevel_events = 0
        self.checks = list(self.checks0)
        self.u_damp = 0.0
        self.t_still = None
        self.udir_prev = np.zeros(4)
        self.phases = []
        self.t_last = None

    def measurement_function(self, plant):
        """``x -> [ys1..ys4, pA1..pA4, roll, pitch]`` (m, Pa gauge, rad): the strokes from
        the legs' kinematics, the pressures and the true tilt."""
        y_s = plant.legs[0].params.actuator.y_s
        ia = [sl.start for sl in plant.leg_slices]

        def measure(x):
            ym = np.asarray(plant.leg_motion(x), dtype=float).ravel()[:4]
            return np.concatenate([y_s - ym, x[ia], x[1:3]])

        return measure

    def noise(self, n: int, seed: int) -> np.ndarray:
        """(n, 10): the position and pressure transducers' and the inclinometer's noise
        (m, Pa, rad), one row per sample in the order of ``measurements``."""
        sig = np.array([self.sensor_noise.position_std] * 4
                       + [self.sensor_noise.pressure_std] * 4 + [self.ins.noise_std] * 2)
        return np.random.default_rng(seed).standard_normal((int(n), 10)) * sig

    def reset(self, plant, x0) -> None:
        self._start()
        self.filt = np.asarray(x0, dtype=float)[1:3].copy()
        names = plant.input_names
        self.nu = len(names)
        self.i_damp = [names.index(f"leg{i}.u") for i in range(1, 5)]
        self.i_dir = [names.index(f"leg{i}.udir") for i in range(1, 5)]
        self.i_pre = [names.index(f"leg{i}.pre") for i in range(1, 5)
                      if f"leg{i}.pre" in names]
        self.i_hold = [names.index(f"leg{i}.hold") for i in range(1, 5)
                       if f"leg{i}.hold" in names]
        self.i_unload = names.index("unload")

    def sensor(self, y, n):
        """The transducers' readings (y + n) and the inclinometer's filtered, quantised
        tilt (its first-order output filter, time constant ``tau``, and resolution)."""
        m = np.asarray(y, dtype=float) + np.asarray(n, dtype=float)
        a = self.s.dt / (self.ins.tau + self.s.dt)
        self.filt = self.filt + a * (m[8:10] - self.filt)
        m[8:10] = np.round(self.filt / self.ins.resolution) * self.ins.resolution
        return m

    def step(self, k, t, y_m, preview):
        """The plant's inputs (V; the pump's unloading 0/1) for the measurements at t (s)."""
        s = self.s
        self.t_last = t
        if self.phase == "locked" and self.cycle_s is not None and self.verified:
            self.phase, self.t_cycle0 = "cycle", t
            self.events["cycle"] = t
        cmd = self.command(t, strokes=y_m[:4], pA=y_m[4:8], tilt=y_m[8:10])
        if self.t_locked is None and t > s.max_time:
            raise SolverError(f"leveling did not lock within {s.max_time:g} s "
                              f"(phase {self.phase})")
        udir = np.array([amplifier_ramp(self.udir_prev[i], cmd[i], u_max=self.u_max,
                                        ramp=self.ramp, dt=s.dt) for i in range(4)])
        if self.phase in ("locked", "cycle"):
            udir = np.zeros(4)                       # the lock: the amplifier's stop
        self.udir_prev = udir
        u = np.zeros(self.nu)
        u[self.i_damp], u[self.i_dir] = self.u_damp, udir
        # every leg locked: the pump is unloaded (else the closed centres' leakage lifts
        # each rod side to half the supply pressure and the level sinks); B-line preload
        # valves and rod locks, where fitted, are switched below
        locked = self.phase in ("locked", "cycle")
        if locked and self.t_still is None:
            self.t_still = t
        elif not locked:
            self.t_still = None
        u[self.i_unload] = 1.0 if locked else 0.0
        if self.i_pre:
            # in while the machine stands locked (charged: for preload_charge_s), and with
            # damper_open="lift" while the legs lift and level too (its relieving side
            # then meters the rod sides' outflow)
            charge = s.preload_charge_s
            moving = s.damper_open == "lift" and self.t_open is not None
            u[self.i_pre] = 1.0 if (locked and (charge is None or t - self.t_still < charge)) \
                or (moving and not locked) else 0.0
        if self.i_hold:
            # the rod locks close with the lock (after the preload's charge, if any)
            charge = s.preload_charge_s if self.i_pre else None
            u[self.i_hold] = 1.0 if locked and (charge is None or t - self.t_still >= charge) \
                else 0.0
        self.phases.append(self.phase)
        return u

    def done(self) -> bool:
        """The run ends at the verified lock, or with a cycle at the cycle's end."""
        if self.cycle_s is None:
            return self.verified
        return self.t_cycle0 is not None and self.t_last - self.t_cycle0 >= self.cycle_s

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

    def command(self, t: float, *, strokes, pA, tilt) -> np.ndarray:
        """Directional commands (V, 4) from the measurements at time t (s): the current
        phase's (module docstring)."""
        if self.s_start is None:
            self.s_start = np.array(strokes, dtype=float)
        h_est = self.height_estimate(strokes)
        twist = float(TWIST_PATTERN @ (self.A_A * np.asarray(pA)))
        tilt_ok = math.hypot(*tilt) <= self.tol
        phase = "level" if self.phase == "equalise" else self.phase
        return getattr(self, f"_{phase}")(t, strokes=strokes, pA=pA, tilt=tilt, h_est=h_est,
                                          twist=twist, tilt_ok=tilt_ok)

    def _feet_down(self, t, *, strokes, pA, tilt, h_est, twist, tilt_ok) -> np.ndarray:
        """Each leg extends until its foot is on the ground, then holds that pressure."""
        s = self.s
        cmd = np.zeros(4)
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

    def _lift(self, t, *, strokes, pA, tilt, h_est, twist, tilt_ok) -> np.ndarray:
        """The height reference ramps to the target; the tilt and twist loops act (with
        ``damper_open="lift"`` the damping valves open over damper_ramp_s from its start:
        the pump charges the accumulators as the legs rise)."""
        s = self.s
        if s.damper_open == "lift":
            self.t_open = t if self.t_open is None else self.t_open
            self.u_damp = s.damper_u * min(1.0, (t - self.t_open) / s.damper_ramp_s)
        self.h_ref = min(self.height, self.h_ref + s.lift_speed * s.dt)
        if self.h_ref >= self.height:
            self.phase, self.held = "level", 0.0
        return self._loops(self.h_ref - h_est, tilt, twist)

    def _level(self, t, *, strokes, pA, tilt, h_est, twist, tilt_ok) -> np.ndarray:
        """Level (then equalise the twist) until within tolerance for hold_s; then lock."""
        s = self.s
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
                return np.zeros(4)
            self.phase = "equalise"
        return self._loops(self.h_ref - h_est, tilt, twist)

    def _locked(self, t, *, strokes, pA, tilt, h_est, twist, tilt_ok) -> np.ndarray:
        """Valves centred; the damping valves open over damper_ramp_s; the lock verified
        after settle_s (leveled again while out of tolerance, at most max_relocks)."""
        s = self.s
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
        return np.zeros(4)

    def _cycle(self, t, *, strokes, pA, tilt, h_est, twist, tilt_ok) -> np.ndarray:
        """The robot's cycle: the tilt checked between bricks, a relevel when outside."""
        s = self.s
        if self.t_reopen is not None:
            self.u_damp = s.damper_u * min(1.0, (t - self.t_reopen) / s.damper_ramp_s)
        if self.checks and t - self.t_cycle0 >= self.checks[0]:
            self.checks.pop(0)
            if not tilt_ok:
                self.relevel_events += 1
                self.phase, self.held, self.h_ref = "relevel", 0.0, h_est
        return np.zeros(4)

    def _relevel(self, t, *, strokes, pA, tilt, h_est, twist, tilt_ok) -> np.ndarray:
        """The damping valves shut (an accumulator at its precharge would take the oil
        meant to move the leg), the tilt loop with the height and twist held, until the
        tilt is within tolerance; then the valves open again over damper_ramp_s."""
        s = self.s
        self.u_damp = 0.0
        self.held = self.held + s.dt if tilt_ok else 0.0
        if self.held >= s.hold_s:
            self.phase, self.t_reopen = "cycle", t
            return np.zeros(4)
        return self._loops(self.h_ref - h_est, tilt, twist)


def level_machine(*, platform, params, options=None, ground: Ground | None = None,
                  settings: LevelingSettings | None = None, tracks=None, feet=None,
                  Q0=None, inclinometer: Inclinometer | None = None, cycle=None,
                  seed: int = 0, robot_mass=None, leg_params=None) -> LevelingRun:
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
    robot_mass : array_like (3, 3), optional
        The robot's generalised mass at rest in its pose (kg, kg m, kg m^2): given, the
        robot rides the platform (two-way coupling, docs/platform.md §3) and a cycle's
        ``M_robot`` follows it over the cycle; None: one-way.
    leg_params : sequence of 4 HSDParams, optional
        Each leg's own parameters (e.g. its precharge); default ``params`` for all.

    Returns
    -------
    LevelingRun
        ``summary``: leveling_time_s (first foot contact to locked), final_tilt_arcmin,
        final_height_m, target_height_m, final_leg_forces_N (axial), twist_N,
        min_foot_force_N and max_tilt_deg (from track lift-off on), relevel_events (with
        a cycle), t_contact_s, t_liftoff_s, t_locked_s, t_verified_s, t_cycle_start_s (the
        cycle's first sample, None without one), the damping valves' opening jump.
    """
    setup = leveling_setup(platform=platform, params=params, options=options, ground=ground,
                           settings=settings, tracks=tracks, feet=feet, Q0=Q0,
                           inclinometer=inclinometer, cycle=cycle, robot_mass=robot_mass,
                           leg_params=leg_params)
    ctrl = setup.controller
    tr = drive(ctrl, plant=setup.plant, seed=int(seed), compile=False, strategy=LEVELING_STEP,
               scenario=setup.scenario)
    return leveling_result(plant=setup.plant, trace=tr, ctrl=ctrl, cycle=cycle is not None,
                           ground=setup.ground, tracks=setup.tracks)


@dataclass(frozen=True, eq=False)
class LevelingSetup:
    """What a leveling run is driven with (:func:`leveling_setup`): the plant, the phase
    machine, the driver's scenario (the static loads on the leveling's grid, the cycle's
    loads triggered by the verified lock), and the ground, tracks and static load row."""

    plant: object
    controller: LevelingController
    scenario: Scenario
    ground: Ground
    tracks: object
    static_loads: np.ndarray
    robot_mass: object = None


def leveling_setup(*, platform, params, options=None, ground: Ground | None = None,
                   settings: LevelingSettings | None = None, tracks=None, feet=None,
                   Q0=None, inclinometer: Inclinometer | None = None, cycle=None,
                   robot_mass=None, leg_params=None) -> LevelingSetup:
    """The plant, controller and scenario of :func:`level_machine` (its parameters), its
    checks made before anything is built."""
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
    two_way = robot_mass is not None
    if two_way and cycle is not None and cycle.M_robot is None:
        raise ParameterError("two-way leveling with a cycle needs the cycle's robot inertia "
                             "(a case built from a robot trajectory)")
    plant = build_leveling_plant(platform=platform, params=params, options=options,
                                 tracks=tracks, feet=feet,
                                 coupling="two-way" if two_way else "one-way",
                                 leg_params=leg_params)
    dt = settings.dt
    F_static = ground_loads(plant, platform=platform, ground=ground, Q0=Q0,
                            robot_mass=robot_mass)
    x = rest_state(plant, loads=F_static)
    p = plant.legs[0].params
    weight = -Q0[0]
    ctrl = LevelingController(platform=platform, settings=settings, height=height, A_A=p.A_A,
                              bottom=tracks.bottom, weight=weight, u_max=p.directional.u_max,
                              ramp=p.directional.ramp, inclinometer=ins,
                              checks=[] if cycle is None else
                              [float(e["t_s"]) for e in cycle.placements],
                              cycle_s=None if cycle is None else float(cycle.t[-1]))
    n_cycle = 0 if cycle is None else int(math.ceil(cycle.t[-1] / dt))
    N = int(math.ceil(settings.max_time / dt)) + n_cycle + int(math.ceil(2.0 / dt))
    triggers = () if cycle is None else cycle_triggers(plant, cycle=cycle,
                                                         two_way=two_way)
    return LevelingSetup(plant=plant, controller=ctrl, ground=ground, tracks=tracks,
                         static_loads=F_static, robot_mass=robot_mass,
                         scenario=Scenario(t=step_times(t0=0.0, dt=dt, n=N),
                                           loads=np.tile(F_static, (N + 1, 1)), x0=x,
                                           triggers=triggers))


def cycle_triggers(plant, *, cycle, two_way: bool) -> tuple:
    """The robot's cycle on the leveling plant's load channels, started by the verified
    lock (event ``cycle``): its generalised force Q, and with the robot riding the
    platform its generalised mass (the plant's last channels)."""
    out = (LoadTrigger(event="cycle", channels=(0, 1, 2), t=np.asarray(cycle.t, dtype=float),
                       values=np.asarray(cycle.Q, dtype=float)[:, :3]),)
    if two_way:
        out += (LoadTrigger(event="cycle", channels=tuple(range(plant.nF - 6, plant.nF)),
                            t=np.asarray(cycle.t, dtype=float),
                            values=robot_mass_entries(cycle.M_robot)),)
    return out


def leveling_result(*, plant, trace, ctrl: LevelingController, cycle: bool, ground,
                    tracks, phases=None) -> LevelingRun:
    """The table and summary of a leveling run from the driver's trace and the phase
    machine's record (``phases``: one per sample of the trace, default the machine's);
    also for a run that continues the leveling in another segment (``machine run``)."""
    t, X, U, L = trace.t, trace.x, trace.u, trace.loads
    phases = ctrl.phases if phases is None else phases
    height, weight, settings, inclinometer = ctrl.height, ctrl.weight, ctrl.s, ctrl.ins
    t_contact, t_locked, t_open = ctrl.t_contact, ctrl.t_locked, ctrl.t_open
    t_verified, relocks = ctrl.t_verified, ctrl.relocks
    events = ctrl.relevel_events if cycle else None
    load = plant.load
    n = t.size
    ym = np.asarray(plant.leg_motion.map(n)(X.T), dtype=float).T[:, :4]
    strokes = plant.legs[0].params.actuator.y_s - ym
    forces = np.asarray(plant.leg_forces.map(n)(X.T), dtype=float).T
    pA = np.column_stack([X[:, sl][:, 0] for sl in plant.leg_slices])
    pB = np.column_stack([X[:, sl][:, 1] for sl in plant.leg_slices])
    tr = load.tracks
    pen = load.track_penetration(X, L)
    track = (tr.stiffness * contact_spring(pen, tr.width)).sum(axis=1)
    table = pd.DataFrame({"t": t, "height": X[:, 0], "roll": X[:, 1], "pitch": X[:, 2],
                          **{f"ys{i + 1}": strokes[:, i] for i in range(4)},
                          **{f"pA{i + 1}": pA[:, i] for i in range(4)},
                          **{f"pB{i + 1}": pB[:, i] for i in range(4)},
                          **{f"foot{i + 1}": forces[:, i] for i in range(4)},
                          "track": track,
                          **{f"udir{i}": U[:, plant.input_names.index(f"leg{i}.udir")]
                             for i in range(1, 5)},
                          "phase": phases})
    off = np.nonzero(track <= 0)[0]
    k_off = int(off[0]) if off.size else None
    tilt = np.hypot(X[:, 1], X[:, 2])
    def at(time):  # the sample nearest a time (the grid may change its rate at the work)
        return min(n - 1, int(np.argmin(np.abs(t - time))))

    k_lock = n - 1 if t_verified is None else at(t_verified)
    k_open = at(t_open) if t_open is not None else None
    jump = None
    if k_open is not None and settings.damper_open == "lock":
        k_end = at(t[k_open] + 1.5)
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
        "t_cycle_start_s": ctrl.t_cycle0,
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
    "LevelingSetup",
    "LockedState",
    "check_leveling",
    "cycle_triggers",
    "level_machine",
    "leveling_result",
    "leveling_setup",
    "locked_state",
]
