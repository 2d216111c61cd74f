"""The platform that carries the robot: leg geometry, robot base position, own mass.

A :class:`Platform` is read from a TOML file (:func:`load_platform`); the default file
``machine/data/platform.toml`` ships with the package and documents each default as an
assumption (the paper gives no platform dimensions or masses).

Platform frame: x forward, y left, z up, origin at the centre of the rectangle of the
four leg pivots, in the plane of the pivots. Legs are numbered as in the paper:
1 left front, 2 right front, 3 left rear, 4 right rear.

The file's rectangular ``[legs]`` section (two spacings) is the shorthand for those four
legs; a platform on any number n >= 3 of legs lists them as ``[[leg]]`` items instead,
each with ``pivot_m = [x, y]`` (m, in the same frame), ``inclination_deg``,
``lean_azimuth_deg`` and an optional ``stiffness_weight`` (default 1).

Defaults (all assumptions, see the TOML file's comments): d_t = 2.2 m, d_l = 2.8 m, every
cylinder inclined 10 deg from vertical, leaning in the cross system (left cylinders
towards -y, right towards +y), equal stiffness; robot base at x = -0.4 m (a = 0.4 m behind
the centre, the sign Eq. 42 implies), y = 0, 0.4 m above the leg-pivot plane; own mass
3100 kg (undercarriage 1600, platform frame and HLL modules 600, brick warehouse 250,
bricks 400, mortar applicator 100, control cabinet 150 kg).
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from rbs_base.constants import MAX_MAGNITUDE
from rbs_base.errors import InputFileError, ParameterError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

LEG_NAMES = ("left front", "right front", "left rear", "right rear")

# Sign of (x, y) of each leg pivot relative to the centre, legs 1..4.
LEG_SIGNS = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, 1.0], [-1.0, -1.0]])


@dataclass(frozen=True)
class MassItem:
    """A named lumped mass of the platform.

    Attributes
    ----------
    name : str
        What it is (``"undercarriage"``, ``"brick_load"``, ...).
    mass : float
        Mass, kg (>= 0).
    com : tuple of 3 float
        Centre of mass in the platform frame, m.
    inertia : tuple of 3 tuples of 3 float, optional
        Inertia tensor about the item's own centre of mass in platform axes, kg m^2
        (from the file's ``box_m`` or ``inertia_kg_m2``); None when the file gives
        neither (only the platform dynamics need it).
    """

    name: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple | None = None


@dataclass(frozen=True)
class Platform:
    """Rigid robot platform on hydraulic legs: four at the corners of a rectangle (the
    two spacings), or any n >= 3 at ``pivots``.

    Attributes
    ----------
    transverse_spacing : float
        d_t, distance between left and right leg pivots, m (paper Eq. 42).
    longitudinal_spacing : float
        d_l, distance between front and rear leg pivots, m (paper Eq. 42).
    inclination : tuple of n_legs float
        alpha_i, inclination of each cylinder axis from vertical, rad, in [0, pi/2)
        (paper Eq. 44).
    lean_azimuth : tuple of n_legs float
        Azimuth (from +x towards +y) of the horizontal projection of each cylinder
        axis from its lower to its upper end, rad (the cross system of paper Fig. 3).
    stiffness_weights : tuple of n_legs float
        Relative vertical stiffness of each leg support (> 0), the weights of the
        least-squares split.
    base_position : tuple of 3 float
        Origin of the robot root frame in the platform frame, m: (x, y, height above
        the leg-pivot plane). The root frame is parallel to the platform frame.
    masses : tuple of MassItem
        The platform's own masses (robot and payload excluded).
    name : str
        Description.
    source : str
        File it was read from (or ``"<code>"``).
    pivots : tuple of (x, y), optional
        Each leg's pivot in the platform frame, m (``[[leg]]`` items; at least 3, not on
        one line); None for the rectangle of the spacings (four legs). With pivots the
        spacings are their extents along y and x.
    """

    transverse_spacing: float
    longitudinal_spacing: float
    inclination: tuple[float, ...]
    lean_azimuth: tuple[float, ...]
    stiffness_weights: tuple[float, ...]
    base_position: tuple[float, float, float]
    masses: tuple[MassItem, ...]
    name: str = ""
    source: str = "<code>"
    pivots: tuple | None = None

    def __post_init__(self) -> None:
        # Messages use the TOML key names so that load_platform can prefix the file.
        n = self.n_legs
        if self.pivots is not None:
            xy = np.asarray(self.pivots, dtype=float)
            if xy.ndim != 2 or xy.shape[1] != 2 or not np.isfinite(xy).all():
                raise ParameterError(f"leg.pivot_m: each leg needs 2 finite numbers [x, y] (m), "
                                     f"got {self.pivots!r}")
            if n < 3:
                raise ParameterError(f"leg: a platform needs at least 3 legs, got {n}")
            centred = xy - xy.mean(axis=0)
            if np.linalg.matrix_rank(np.column_stack([np.ones(n), centred]), tol=1e-6) < 3:
                raise ParameterError("leg.pivot_m: the pivots lie on one line: the legs cannot "
                                     "carry a roll and a pitch moment")
        _check_positive("legs.transverse_spacing_m", self.transverse_spacing, "m")
        _check_positive("legs.longitudinal_spacing_m", self.longitudinal_spacing, "m")
        _check_n("legs.inclination_deg", self.inclination, n)
        for i, a in enumerate(self.inclination):
            if not (0.0 <= a < math.pi / 2):
                raise ParameterError(
                    f"legs.inclination_deg: leg {i + 1} inclination {math.degrees(a):g} deg "
                    "must be >= 0 and < 90 deg from vertical"
                )
        _check_n("legs.lean_azimuth_deg", self.lean_azimuth, n)
        _check_n("legs.stiffness_weights", self.stiffness_weights, n)
        for i, w in enumerate(self.stiffness_weights):
            if not w > 0.0:
                raise ParameterError(
                    f"legs.stiffness_weights: leg {i + 1} weight {w:g} must be > 0"
                )
        if len(self.base_position) != 3 or not all(math.isfinite(v) for v in self.base_position):
            raise ParameterError(
                f"robot_base: position {self.base_position!r} must be 3 finite numbers (m)"
            )
        if not self.masses:
            raise ParameterError("mass: at least one [[mass]] item is required")
        names = [m.name for m in self.masses]
        if len(set(names)) != len(names):
            raise ParameterError(f"mass: duplicate names in {names}")
        for m in self.masses:
            if not (math.isfinite(m.mass) and m.mass >= 0.0):
                raise ParameterError(f"mass.{m.name}.mass_kg = {m.mass:g} must be >= 0 kg")
            if len(m.com) != 3 or not all(math.isfinite(v) for v in m.com):
                raise ParameterError(f"mass.{m.name}.com_m must be 3 finite numbers (m)")
            if m.inertia is not None:
                _check_inertia(m)

    @property
    def n_legs(self) -> int:
        """Number of legs (4 for the rectangular ``[legs]`` shorthand)."""
        return 4 if self.pivots is None else len(self.pivots)

    @property
    def leg_names(self) -> tuple[str, ...]:
        """What each leg is called in tables and figures."""
        if self.pivots is None:
            return LEG_NAMES
        return tuple(f"leg {i + 1}" for i in range(self.n_legs))

    @property
    def leg_xy(self) -> np.ndarray:
        """Leg pivot positions (x, y) in the platform frame, m, shape (n_legs, 2)."""
        if self.pivots is not None:
            return np.asarray(self.pivots, dtype=float)
        half = np.array([self.longitudinal_spacing, self.transverse_spacing]) / 2.0
        return LEG_SIGNS * half

    @property
    def inclination_array(self) -> np.ndarray:
        """alpha_i, rad, shape (n_legs,)."""
        return np.asarray(self.inclination, dtype=float)

    @property
    def weights_array(self) -> np.ndarray:
        """Stiffness weights, shape (n_legs,)."""
        return np.asarray(self.stiffness_weights, dtype=float)

    @property
    def axis_directions(self) -> np.ndarray:
        """Unit vector of each cylinder axis from lower to upper end, shape (n_legs, 3)."""
        a = self.inclination_array
        z = np.asarray(self.lean_azimuth, dtype=float)
        return np.column_stack([np.sin(a) * np.cos(z), np.sin(a) * np.sin(z), np.cos(a)])

    @property
    def mass(self) -> float:
        """Total own mass of the platform, kg."""
        return float(sum(m.mass for m in self.masses))

    @property
    def com(self) -> np.ndarray:
        """Centre of mass of the platform's own masses in the platform frame, m, (3,).

        The origin when the total mass is zero.
        """
        total = self.mass
        if total == 0.0:
            return np.zeros(3)
        return sum(m.mass * np.asarray(m.com, dtype=float) for m in self.masses) / total

    def mass_properties(self) -> MassProperties:
        """Mass, centre of mass and inertia of the platform's own masses (robot excluded).

        Raises
        ------
        ParameterError
            An item without an inertia (``box_m`` or ``inertia_kg_m2``), naming it.
        """
        missing = [m.name for m in self.masses if m.inertia is None]
        if missing:
            raise ParameterError(
                f"mass.{missing[0]}: no inertia (give box_m = [lx, ly, lz] or inertia_kg_m2); "
                "the platform dynamics need one for every [[mass]] item")
        return mass_properties(
            masses=[m.mass for m in self.masses], coms=[m.com for m in self.masses],
            inertias=[m.inertia for m in self.masses])

    def to_dict(self) -> dict:
        """Every field in file units and SI, for sidecars."""
        return {
            "name": self.name,
            "source": self.source,
            "transverse_spacing_m": self.transverse_spacing,
            "longitudinal_spacing_m": self.longitudinal_spacing,
            "inclination_deg": [math.degrees(a) for a in self.inclination],
            "lean_azimuth_deg": [math.degrees(a) for a in self.lean_azimuth],
            "stiffness_weights": list(self.stiffness_weights),
            "robot_base_m": list(self.base_position),
            "masses": [{"name": m.name, "mass_kg": m.mass, "com_m": list(m.com),
                        **({} if m.inertia is None else
                           {"inertia_kg_m2": [list(r) for r in m.inertia]})}
                       for m in self.masses],
            "total_mass_kg": self.mass,
            "com_m": self.com.tolist(),
            "leg_xy_m": self.leg_xy.tolist(),
            "n_legs": self.n_legs,
        }


@dataclass(frozen=True)
class MassProperties:
    """Rigid-body mass properties about the centre of the leg-pivot plane.

    Attributes
    ----------
    mass : float
        Total mass, kg.
    com : ndarray (3,)
        Centre of mass in the platform frame, m.
    inertia_origin : ndarray (3, 3)
        Inertia tensor about the origin (the pivot-plane centre), platform axes, kg m^2.
    generalized : ndarray (3, 3)
        Mass matrix on the small-motion coordinates (heave z m, roll rad, pitch rad):
        kinetic energy 1/2 qdot^T M qdot with qdot = (vz, w_roll, w_pitch) (kg, kg m,
        kg m^2 entries; ``docs/platform.md``).
    """

    mass: float
    com: np.ndarray
    inertia_origin: np.ndarray
    generalized: np.ndarray

    def to_dict(self) -> dict:
        """SI lists for sidecars."""
        return {"mass_kg": self.mass, "com_m": self.com.tolist(),
                "inertia_about_pivot_centre_kg_m2": self.inertia_origin.tolist(),
                "mass_matrix_z_roll_pitch": self.generalized.tolist()}


def box_inertia(*, mass: float, size) -> tuple:
    """Inertia of a uniform box about its centre, kg m^2, for edge lengths (lx, ly, lz) m."""
    lx, ly, lz = (float(v) for v in size)
    c = mass / 12.0
    return ((c * (ly**2 + lz**2), 0.0, 0.0), (0.0, c * (lx**2 + lz**2), 0.0),
            (0.0, 0.0, c * (lx**2 + ly**2)))


def mass_properties(*, masses, coms, inertias) -> MassProperties:
    """Combine point masses with their own inertias (parallel-axis theorem).

    Parameters
    ----------
    masses : sequence of float
        kg.
    coms : sequence of (3,)
        Each centre of mass in the platform frame, m.
    inertias : sequence of (3, 3)
        Each inertia about its own centre of mass, platform axes, kg m^2.

    Returns
    -------
    MassProperties
    """
    m = np.asarray(masses, dtype=float)
    c = np.asarray(coms, dtype=float).reshape(-1, 3)
    inertia = np.asarray(inertias, dtype=float).reshape(-1, 3, 3)
    total = float(m.sum())
    com = (m[:, None] * c).sum(axis=0) / total if total > 0 else np.zeros(3)
    I_o = np.zeros((3, 3))
    for mk, ck, Ik in zip(m, c, inertia, strict=True):
        I_o += Ik + mk * (ck @ ck * np.eye(3) - np.outer(ck, ck))
    # the pivot-plane centre moves by (vz + w_roll y - w_pitch x) e_z plus the rotation's
    # horizontal part: T = 1/2 m vz^2 + m vz (w x c)_z + 1/2 w^T I_o w, w = (w_roll, w_pitch, 0)
    first = total * com
    G = np.array([[total, first[1], -first[0]],
                  [first[1], I_o[0, 0], I_o[0, 1]],
                  [-first[0], I_o[1, 0], I_o[1, 1]]])
    return MassProperties(mass=total, com=com, inertia_origin=I_o, generalized=G)


def _check_inertia(item: MassItem) -> None:
    inertia = np.asarray(item.inertia, dtype=float)
    key = f"mass.{item.name}.inertia"
    if inertia.shape != (3, 3) or not np.isfinite(inertia).all():
        raise ParameterError(f"{key} must be a finite 3 x 3 tensor (kg m^2)")
    if not np.allclose(inertia, inertia.T, rtol=1e-12, atol=1e-12 * max(1.0, abs(inertia).max())):
        raise ParameterError(f"{key} = {inertia.tolist()} is not symmetric")
    if item.mass > 0:
        ev = np.linalg.eigvalsh(inertia)
        if ev.min() <= 0:
            raise ParameterError(
                f"{key} = {inertia.tolist()} kg m^2 is not positive definite "
                f"(smallest principal moment {ev.min():g} kg m^2)")
        # a rigid body's principal moments obey the triangle inequality
        if ev[0] + ev[1] < ev[2] * (1 - 1e-9):
            raise ParameterError(
                f"{key}: principal moments {ev.tolist()} kg m^2 break the triangle "
                "inequality I1 + I2 >= I3 of any rigid body")


def _check_positive(key: str, value: float, unit: str) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(f"{key} = {value:g} must be > 0 {unit}")


def _check_n(key: str, values: tuple, n: int) -> None:
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ParameterError(f"{key}: needs {n} finite numbers (one per leg), got {values!r}")


# --- TOML reading ---------------------------------------------------------------

_TOP_KEYS = {"name", "legs", "leg", "robot_base", "mass"}
_ONE_LEG_KEYS = {"pivot_m", "inclination_deg", "lean_azimuth_deg", "stiffness_weight"}
_LEG_KEYS = {"transverse_spacing_m", "longitudinal_spacing_m", "inclination_deg",
             "lean_azimuth_deg", "stiffness_weights"}
_BASE_KEYS = {"x_m", "y_m", "height_m"}
_MASS_KEYS = {"name", "mass_kg", "com_m", "box_m", "inertia_kg_m2"}


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _in_range(v: float, name: str) -> float:
    """v, refused beyond :data:`rbs_base.constants.MAX_MAGNITUDE` (SI) or non-finite."""
    if not math.isfinite(v) or abs(v) > MAX_MAGNITUDE:
        raise ParameterError(f"{name} = {v:g} is out of range: a finite number with |value| "
                             f"<= {MAX_MAGNITUDE:g} in SI units")
    return v


def _number(table: dict, key: str, where: str) -> float:
    if key not in table:
        raise ParameterError(f"missing key '{where}.{key}'")
    v = table[key]
    if not _is_number(v):
        raise ParameterError(f"{where}.{key} = {v!r} must be a number")
    return _in_range(float(v), f"{where}.{key}")


def _numbers(table: dict, key: str, where: str, n: int, *, scalar_ok: bool) -> tuple:
    if key not in table:
        raise ParameterError(f"missing key '{where}.{key}'")
    v = table[key]
    if scalar_ok and _is_number(v):
        return (_in_range(float(v), f"{where}.{key}"),) * n
    if not (isinstance(v, list) and len(v) == n and all(_is_number(x) for x in v)):
        what = f"a number or a list of {n} numbers" if scalar_ok else f"a list of {n} numbers"
        raise ParameterError(f"{where}.{key} = {v!r} must be {what}")
    return tuple(_in_range(float(x), f"{where}.{key}") for x in v)


def _unknown(table: dict, allowed: set, where: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        prefix = f"{where}." if where else ""
        raise ParameterError(
            f"unknown key '{prefix}{extra[0]}' (allowed: {', '.join(sorted(allowed))})"
        )


def _table(doc: dict, key: str) -> dict:
    if key not in doc:
        raise ParameterError(f"missing table [{key}]")
    if not isinstance(doc[key], dict):
        raise ParameterError(f"'{key}' must be a table [{key}]")
    return doc[key]


def platform_from_dict(doc: dict, *, source: str = "<dict>") -> Platform:
    """Build a :class:`Platform` from the parsed TOML document (file units: m, deg, kg).

    Angles are converted to rad; lengths (m) and masses (kg) are kept.

    Parameters
    ----------
    doc : dict
        Parsed TOML: ``[legs]`` (spacings m, inclination and lean azimuth deg,
        stiffness weights -), ``[robot_base]`` (x, y, height m), ``[[mass]]`` items
        (name, mass kg, com m), optional ``name``.
    source : str
        Where the document came from; stored in ``Platform.source``.

    Returns
    -------
    Platform

    Raises
    ------
    ParameterError
        Missing, unknown or non-physical entries; the message names the key.
    """
    _unknown(doc, _TOP_KEYS, "")
    if "leg" in doc and "legs" in doc:
        raise ParameterError("give the legs either as [[leg]] items or as the rectangular "
                             "[legs] section, not both")
    if "leg" in doc:
        legs = _explicit_legs(doc["leg"])
    else:
        legs = _table(doc, "legs")
        _unknown(legs, _LEG_KEYS, "legs")
    base = _table(doc, "robot_base")
    _unknown(base, _BASE_KEYS, "robot_base")
    if "mass" not in doc:
        raise ParameterError("missing [[mass]] items (the platform's own masses)")
    items = doc["mass"]
    if not isinstance(items, list) or not all(isinstance(m, dict) for m in items):
        raise ParameterError("'mass' must be an array of tables [[mass]]")
    masses = []
    for k, m in enumerate(items):
        where = f"mass[{k}]"
        _unknown(m, _MASS_KEYS, where)
        if not isinstance(m.get("name"), str) or not m["name"]:
            raise ParameterError(f"missing key '{where}.name' (a non-empty string)")
        where = f"mass.{m['name']}"
        mass = _number(m, "mass_kg", where)
        masses.append(MassItem(
            name=m["name"], mass=mass, com=_numbers(m, "com_m", where, 3, scalar_ok=False),
            inertia=_item_inertia(m, where, mass)))
    n = len(legs["pivots"]) if "pivots" in legs else 4
    stiff = legs.get("stiffness_weights", [1.0] * n)
    legs = {**legs, "stiffness_weights": stiff}
    name = doc.get("name", "")
    if not isinstance(name, str):
        raise ParameterError(f"name = {name!r} must be a string")
    return Platform(
        transverse_spacing=_number(legs, "transverse_spacing_m", "legs"),
        longitudinal_spacing=_number(legs, "longitudinal_spacing_m", "legs"),
        inclination=tuple(math.radians(a) for a in
                          _numbers(legs, "inclination_deg", "legs", n, scalar_ok=True)),
        lean_azimuth=tuple(math.radians(a) for a in
                           _numbers(legs, "lean_azimuth_deg", "legs", n, scalar_ok=True)),
        stiffness_weights=_numbers(legs, "stiffness_weights", "legs", n, scalar_ok=True),
        pivots=legs.get("pivots"),
        base_position=(_number(base, "x_m", "robot_base"), _number(base, "y_m", "robot_base"),
                       _number(base, "height_m", "robot_base")),
        masses=tuple(masses),
        name=name,
        source=source,
    )


def _explicit_legs(items) -> dict:
    """The ``[[leg]]`` items as the ``[legs]`` section's keys, with the pivots; the
    spacings are the pivots' extents along y and x (state scales only)."""
    if not isinstance(items, list) or not all(isinstance(m, dict) for m in items):
        raise ParameterError("'leg' must be an array of tables [[leg]]")
    if len(items) < 3:
        raise ParameterError(f"leg: a platform needs at least 3 [[leg]] items, got {len(items)}")
    pivots, incl, lean, stiff = [], [], [], []
    for k, m in enumerate(items):
        where = f"leg[{k}]"
        _unknown(m, _ONE_LEG_KEYS, where)
        pivots.append(_numbers(m, "pivot_m", where, 2, scalar_ok=False))
        incl.append(_number(m, "inclination_deg", where))
        lean.append(_number(m, "lean_azimuth_deg", where))
        stiff.append(_number(m, "stiffness_weight", where) if "stiffness_weight" in m else 1.0)
    xy = np.asarray(pivots)
    return {"pivots": tuple(pivots),
            "transverse_spacing_m": float(np.ptp(xy[:, 1])) or 1.0,
            "longitudinal_spacing_m": float(np.ptp(xy[:, 0])) or 1.0,
            "inclination_deg": incl, "lean_azimuth_deg": lean, "stiffness_weights": stiff}


def _item_inertia(m: dict, where: str, mass: float) -> tuple | None:
    if "box_m" in m and "inertia_kg_m2" in m:
        raise ParameterError(f"{where}: give box_m or inertia_kg_m2, not both")
    if "box_m" in m:
        size = _numbers(m, "box_m", where, 3, scalar_ok=False)
        if not all(math.isfinite(v) and v > 0 for v in size):
            raise ParameterError(f"{where}.box_m = {list(size)} must be 3 lengths > 0 m")
        return box_inertia(mass=mass, size=size)
    if "inertia_kg_m2" in m:
        rows = m["inertia_kg_m2"]
        if not (isinstance(rows, list) and len(rows) == 3 and all(
                isinstance(r, list) and len(r) == 3 and all(_is_number(v) for v in r)
                for r in rows)):
            raise ParameterError(f"{where}.inertia_kg_m2 must be a 3 x 3 list of numbers (kg m^2)")
        return tuple(tuple(float(v) for v in r) for r in rows)
    return None


def load_platform(path: str | os.PathLike | None = None) -> Platform:
    """Read a platform description from a TOML file.

    Parameters
    ----------
    path : path-like, optional
        TOML file; None reads the default shipped as ``machine/data/platform.toml``
        (documented estimates for the paper's machine). ``legs.stiffness_weights`` is
        optional (default equal); every other key is required; unknown keys are errors.

    Returns
    -------
    Platform

    Raises
    ------
    InputFileError
        The file is missing or not TOML, or an entry is missing, unknown or
        non-physical (negative mass, zero spacing, inclination >= 90 deg, weight <= 0);
        the message names the file and the key.
    """
    if path is None:
        return default_platform()
    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"{p}: platform file not found")
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{p}: cannot read platform file ({exc})") from exc
    return _parse(text, str(p))


def _parse(text: str, source: str) -> Platform:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(f"{source}: not valid TOML ({exc})") from exc
    try:
        return platform_from_dict(doc, source=source)
    except ParameterError as exc:
        raise InputFileError(f"{source}: {exc}") from exc


@lru_cache(maxsize=1)
def default_platform() -> Platform:
    """The default platform, read from the package data ``machine/data/platform.toml``."""
    ref = resources.files("machine").joinpath("data/platform.toml")
    return _parse(ref.read_text(), "machine/data/platform.toml (package default)")
