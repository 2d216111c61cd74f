"""The machine to be leveled: the grounded platform on four legs with their circuits.

:func:`build_leveling_plant` assembles :class:`hydraulics.ground.GroundedPlatform` with
four :class:`hydraulics.leg.LegSubsystem` built with their directional valves
(``ModelOptions(directional=True)``) and one :class:`hydraulics.circuit.SupplyNode`. Each
leg's reference stroke (``actuator.y_s``) is :data:`S_REF`: the stroke is y_s - y. A
ground (:class:`Ground`) is only load channels (:func:`ground_loads`), so one plant
serves every ground. :func:`rest_state` solves the machine at rest on its tracks with its
feet hanging; :func:`target_strokes` the strokes that hold it level at a height
(``docs/leveling.md``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hydraulics.circuit import SupplyNode
from hydraulics.feet import FootParams
from hydraulics.ground import GroundedPlatform, TrackParams
from hydraulics.leg import LegSubsystem
from hydraulics.model import ModelOptions
from hydraulics.params import HSDParams
from hydraulics.plant import Plant, assemble_plant
from hydraulics.platform import platform_body, robot_mass_entries
from hydraulics.rest import solve_rest
from rbs_base.constants import GRAVITY
from rbs_base.errors import LimitError, ParameterError

#: The legs' stroke at the start of a leveling run, m (retracted, 20 mm off the stop).
S_REF = 0.02
#: Largest slope of the track plane the tracks stand on, rad (the platform's small-rotation
#: model and the tracks' grip: 10 deg; assumption).
MAX_SLOPE = math.radians(10.0)


@dataclass(frozen=True)
class Ground:
    """Where the machine stands.

    Attributes
    ----------
    offsets : tuple of 4 float
        Ground height under each foot relative to the track plane, m (positive = higher
        ground), legs 1 left front .. 4 right rear.
    roll, pitch : float
        Slope of the track plane, rad (roll about x, pitch about y; the platform's signs).
    """

    offsets: tuple = (0.0, 0.0, 0.0, 0.0)
    roll: float = 0.0
    pitch: float = 0.0

    def __post_init__(self) -> None:
        off = tuple(float(v) for v in self.offsets)
        if len(off) != 4 or not all(math.isfinite(v) for v in off):
            raise ParameterError(f"ground offsets {self.offsets!r} must be 4 finite numbers (m)")
        object.__setattr__(self, "offsets", off)
        for name in ("roll", "pitch"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise ParameterError(f"track slope {name} = {v!r} rad must be finite")
            if abs(v) > MAX_SLOPE:
                raise LimitError(f"track slope {name} = {math.degrees(v):.3g} deg is beyond the "
                                 f"{math.degrees(MAX_SLOPE):g} deg the tracks can stand on")

    def plane(self, xy) -> np.ndarray:
        """Height of the track plane at points (x, y), m."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return self.roll * xy[:, 1] - self.pitch * xy[:, 0]

    def to_dict(self) -> dict:
        """SI entries for sidecars."""
        return {"ground_offsets_m": list(self.offsets), "track_roll_rad": self.roll,
                "track_pitch_rad": self.pitch}


def foot_xy(platform, tracks: TrackParams) -> np.ndarray:
    """Horizontal position of each foot at the reference stroke, m (4, 2)."""
    axis = platform.axis_directions
    L = leg_length(platform, tracks) + S_REF
    return platform.leg_xy - L[:, None] * axis[:, :2]


def leg_length(platform, tracks: TrackParams) -> np.ndarray:
    """Pivot to foot sole along each axis at stroke 0, m: its drop is bottom - clearance."""
    return (tracks.bottom - tracks.foot_clearance) / np.cos(platform.inclination_array)


_PLANTS: dict = {}


def build_leveling_plant(*, platform, params: HSDParams | None = None,
                         options: ModelOptions | None = None, tracks: TrackParams | None = None,
                         feet: FootParams | None = None, coupling: str = "one-way",
                         leg_params=None) -> Plant:
    """The grounded platform on four legs with their circuits and the shared supply.

    States: z, roll, pitch and rates (absolute), foot<i>.w, foot<i>.wd, leg<i>.*, pS;
    inputs leg<i>.u (damping valve, V), leg<i>.udir (V); loads Q, d0_1..d0_4, ground_roll,
    ground_pitch (two-way ``coupling``: and the robot's generalised-mass entries,
    :data:`hydraulics.platform.ROBOT_MASS_NAMES`). ``leg_params``: each leg's own
    :class:`HSDParams` (4; e.g. a precharge per leg), default ``params`` for all four (the
    supply is always ``params``'). Cached per arguments (the plant carries its compiled
    functions).
    """
    params = HSDParams() if params is None else params
    options = ModelOptions() if options is None else options
    tracks = TrackParams() if tracks is None else tracks
    feet = FootParams() if feet is None else feet
    if platform.n_legs != 4:
        raise ParameterError(f"leveling needs the machine's four legs (its tracks, four feet "
                             f"and --ground H1 H2 H3 H4); this platform has {platform.n_legs}")
    each = (params,) * 4 if leg_params is None else tuple(leg_params)
    if len(each) != 4:
        raise ParameterError(f"leg_params: {len(each)} parameter sets for the four legs")
    key = (platform, params, options, tracks, feet, coupling, each)
    if key in _PLANTS:
        return _PLANTS[key]
    p = params.replace(**{"actuator.y_s": S_REF})
    opts = dataclasses.replace(options, directional=True)
    load = GroundedPlatform(body=platform_body(platform, coupling=coupling), feet=feet,
                            inclination=platform.inclination_array, tracks=tracks)
    legs = [LegSubsystem(q.replace(**{"actuator.y_s": S_REF}), opts) for q in each]
    plant = assemble_plant(load, legs, supply=SupplyNode(p, volumes=opts.volumes))
    _PLANTS[key] = plant
    return plant


def foot_gaps(*, platform, tracks: TrackParams, ground: Ground) -> np.ndarray:
    """d0_i: each foot's penetration of its ground at q_ref, stroke S_REF, m (< 0: a gap)."""
    c = np.cos(platform.inclination_array)
    sole = tracks.foot_clearance - c * S_REF
    return ground.plane(foot_xy(platform, tracks)) + np.asarray(ground.offsets) - sole


def ground_loads(plant: Plant, *, platform, ground: Ground, Q0, robot_mass=None) -> np.ndarray:
    """The plant's load row for a ground and the static generalised force Q0 (3,); on a
    plant that carries the robot, its generalised mass at rest (3, 3) last."""
    d0 = foot_gaps(platform=platform, tracks=plant.load.tracks, ground=ground)
    row = [np.asarray(Q0, dtype=float), d0, [ground.roll, ground.pitch]]
    if "M_zz" in plant.load_names:
        if robot_mass is None:
            raise ParameterError("the leveling plant carries the robot (two-way coupling): "
                                 "give its generalised mass at rest (robot_mass)")
        row.append(robot_mass_entries(robot_mass))
    return np.concatenate(row)


def rest_state(plant: Plant, *, loads) -> np.ndarray:
    """At rest on the tracks, legs at the reference stroke, feet hanging, valves centred.

    Solves the body's three equations (tracks, gravity, the hanging legs), each foot's
    (its leg holds it), each rod side's flow balance and the supply's, for (z, roll, pitch),
    p_A, p_B of each leg and p_S; the feet ride with the body (the strokes stay S_REF).
    """
    load = plant.load
    F = np.asarray(loads, dtype=float)
    names = plant.state_names
    x = np.asarray(plant.rest_state(W=-load.feet.unsprung_mass * GRAVITY
                                    * np.cos(load.inclination), u=0.0).tolist()
                   + [SupplyNode(plant.legs[0].params).rest_pressure()], dtype=float)
    n = load.n_legs
    iw = [names.index(f"foot{i + 1}.w") for i in range(n)]
    ia = [names.index(f"leg{i + 1}.pA") for i in range(n)]
    ib = [names.index(f"leg{i + 1}.pB") for i in range(n)]
    ipa = [names.index(f"leg{i + 1}.pa") for i in range(n)] if "leg1.pa" in names else []
    iS = names.index("pS")
    iwd = [names.index(f"foot{i + 1}.wd") for i in range(n)]
    unknown = [0, 1, 2, *ia, *ib, iS]
    rows = [3, 4, 5, *iwd, *ib, iS]
    scale = np.array([1e-3, 1e-3, 1e-3] + [1e6] * (2 * n) + [1e6])
    rscale = np.array([1.0, 1.0, 1.0] + [1.0] * n + [1e6] * n + [1e6])
    u = np.zeros(plant.nu)
    J = load.J

    def fill(z):
        xx = x.copy()
        xx[unknown] = z * scale
        xx[iw] = -(J @ (xx[:3] - load.q_ref))            # strokes at the reference
        for a, b in zip(ipa, ia, strict=True):
            xx[a] = xx[b]
        return xx

    # dx/dz: the unknowns, the feet riding with the body, the gas at p_A
    T = np.zeros((plant.nx, len(unknown)))
    for c, i in enumerate(unknown):
        T[i, c] = scale[c]
    T[iw, :3] = -J * scale[None, :3]
    for a, b in zip(ipa, ia, strict=True):
        T[a] = T[b]

    z = x[unknown] / scale
    # first guess: the tracks' linear springs carry the weight, all points in contact
    tr = load.tracks
    pts = tr.points
    G = np.column_stack([np.ones(len(pts)), pts[:, 1], -pts[:, 0]])
    sink = np.linalg.solve(tr.stiffness * G.T @ G, -F[:3])
    z[:3] = np.array([tr.bottom - tr.width / 2 - sink[0], F[-2] - sink[1],
                      F[-1] - sink[2]]) / 1e-3
    return solve_rest(plant=plant, fill=fill, T=T, rows=rows, row_scale=rscale, u=u,
                      loads=F, z0=z, what="the machine's rest state on its tracks")


def target_strokes(*, platform, tracks: TrackParams, ground: Ground, height: float) -> np.ndarray:
    """Strokes (m) that hold the pivot plane level at ``height`` with every foot on its ground.

    In the plant's kinematics: at q = (height, 0, 0) a foot just on its ground has
    w_i = d0_i / cos(alpha_i), so s_i = S_REF + cos(alpha_i) (height - bottom) - w_i. The
    legs' and the ground's compliance (tenths of a mm) is left out.
    """
    c = np.cos(platform.inclination_array)
    d0 = foot_gaps(platform=platform, tracks=tracks, ground=ground)
    return S_REF + c * (height - tracks.bottom) - d0 / c


__all__ = ["MAX_SLOPE", "S_REF", "Ground", "build_leveling_plant", "foot_gaps", "foot_xy",
           "ground_loads", "leg_length", "rest_state", "target_strokes"]
