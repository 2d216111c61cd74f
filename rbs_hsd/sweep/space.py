"""Parameter spaces: the list of points a sweep runs.

A :class:`ParameterSpace` is an ordered, immutable list of points; each point maps
parameter names to scalar values and has a stable ``run_id`` (a hash of its inputs), so
a sweep can be resumed and a point recognised in any file. Spaces are built by

- :meth:`ParameterSpace.grid` - the Cartesian product of value lists (first name varies
  slowest, like ``itertools.product`` / ``numpy.meshgrid(indexing="ij")``);
- :meth:`ParameterSpace.random` - a seeded random sample; each parameter draws from its
  own stream seeded by ``(seed, crc32(name))``, so the sample does not depend on the
  order of the keyword arguments, on which other parameters are sampled, or on the
  executor that later runs it;
- :meth:`ParameterSpace.from_points` - an explicit list (used by the sensitivity study).

Values keep their units: the space does not know them (SI by project convention).
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import numbers
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from rbs_base.errors import ParameterError

#: Columns every sweep table has besides inputs and metrics.
POINT_COLUMN = "point"
RUN_ID_COLUMN = "run_id"
RESERVED = (POINT_COLUMN, RUN_ID_COLUMN)


@dataclass(frozen=True)
class Uniform:
    """Continuous uniform distribution on [low, high) for :meth:`ParameterSpace.random`.

    Parameters
    ----------
    low, high : float
        Bounds, in the parameter's own (SI) unit; finite, ``low < high``.
    """

    low: float
    high: float

    def __post_init__(self) -> None:
        lo, hi = self.low, self.high
        if not (_is_real(lo) and _is_real(hi) and math.isfinite(lo) and math.isfinite(hi)):
            raise ParameterError(f"range bounds must be finite numbers, got ({lo!r}, {hi!r})")
        if not lo < hi:
            raise ParameterError(f"range low must be below high, got low={lo!r}, high={hi!r}")


@dataclass(frozen=True)
class Choice:
    """Uniform choice among discrete values for :meth:`ParameterSpace.random`.

    Parameters
    ----------
    values : tuple
        The candidates (numbers, strings or bools); at least one.
    """

    values: tuple

    def __post_init__(self) -> None:
        if len(self.values) == 0:
            raise ParameterError("a choice needs at least one value")
        for v in self.values:
            _check_scalar("choice", v)


def _is_real(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _plain(v: Any) -> Any:
    """NumPy scalars -> Python scalars, so JSON, hashing and pickling agree everywhere."""
    if isinstance(v, np.generic):
        return v.item()
    return v


def _check_scalar(name: str, v: Any) -> Any:
    v = _plain(v)
    if isinstance(v, bool) or isinstance(v, str):
        return v
    if isinstance(v, numbers.Real):
        if not math.isfinite(v):
            raise ParameterError(f"parameter '{name}': value {v!r} is not finite")
        return v
    raise ParameterError(
        f"parameter '{name}': value {v!r} of type {type(v).__name__} is not a number, "
        "string or bool"
    )


def _check_name(name: str) -> None:
    if not isinstance(name, str) or not name:
        raise ParameterError(f"parameter names must be non-empty strings, got {name!r}")
    if name in RESERVED:
        raise ParameterError(f"'{name}' is a reserved column name of sweep tables ({RESERVED})")


def _canonical(v: Any) -> Any:
    # Real numbers hash by their float value, so 1 and 1.0 are the same point, and a
    # float read back from a round-trip-precision CSV gives the same id.
    if isinstance(v, bool) or isinstance(v, str):
        return v
    return repr(float(v))


def run_id(point: Mapping[str, Any]) -> str:
    """Stable identifier of a sweep point: hex SHA-1 (first 16 digits) of its inputs.

    Parameters
    ----------
    point : mapping
        Parameter name -> scalar value. Key order does not matter; ints and floats of
        equal value give the same id.

    Returns
    -------
    str
        16 hexadecimal characters, prefixed with ``"r"`` so no reader takes it for a number.
    """
    canon = {str(k): _canonical(_check_scalar(k, v)) for k, v in point.items()}
    text = json.dumps(canon, sort_keys=True, separators=(",", ":"))
    return "r" + hashlib.sha1(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class ParameterSpace:
    """An ordered list of sweep points over named parameters.

    Attributes
    ----------
    names : tuple of str
        Parameter names, in column order.
    rows : tuple of tuple
        One tuple of values per point, in ``names`` order; point ``i`` is ``rows[i]``.
    spec : dict
        How the space was made (``kind`` and its arguments), recorded in sidecars.
    """

    names: tuple[str, ...]
    rows: tuple[tuple, ...]
    spec: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if len(set(self.names)) != len(self.names):
            raise ParameterError(f"duplicate parameter names in {self.names}")
        for n in self.names:
            _check_name(n)
        for r in self.rows:
            if len(r) != len(self.names):
                raise ParameterError(f"point {r} does not have one value per name {self.names}")
        ids = self.run_ids
        if len(set(ids)) != len(ids):
            raise ParameterError("the space holds the same point more than once")

    # --- constructors -------------------------------------------------------------------
    @classmethod
    def grid(cls, **values: Sequence[Any]) -> ParameterSpace:
        """Cartesian product of value lists; the first name varies slowest.

        Parameters
        ----------
        **values : sequence
            ``name=[v1, v2, ...]``, values in the parameter's SI unit.

        Raises
        ------
        ParameterError
            No parameter, an empty or repeated value list, or a non-scalar value.
        """
        if not values:
            raise ParameterError("a grid needs at least one parameter")
        cols = {}
        for name, vals in values.items():
            _check_name(name)
            if isinstance(vals, (str, bytes)) or not isinstance(vals, Iterable):
                raise ParameterError(f"grid parameter '{name}': give a list of values, got {vals!r}")
            vals = tuple(_check_scalar(name, v) for v in vals)
            if not vals:
                raise ParameterError(f"grid parameter '{name}' has no values")
            if len({_canonical(v) for v in vals}) != len(vals):
                raise ParameterError(f"grid parameter '{name}' repeats a value: {vals}")
            cols[name] = vals
        rows = tuple(itertools.product(*cols.values()))
        spec = {"kind": "grid", "values": {k: list(v) for k, v in cols.items()}}
        return cls(names=tuple(cols), rows=rows, spec=spec)

    @classmethod
    def random(cls, n: int, seed: int, **dists: Any) -> ParameterSpace:
        """Seeded random sample of ``n`` points.

        Parameters
        ----------
        n : int
            Number of points, >= 1.
        seed : int
            Seed, >= 0. The same (n, seed, distributions) give the same points on any
            machine and executor (NumPy ``default_rng``, PCG64).
        **dists
            ``name=(low, high)`` (a 2-tuple or :class:`Uniform`: uniform in [low, high)),
            or ``name=[v1, v2, ...]`` (a list or :class:`Choice`: uniform choice).

        Raises
        ------
        ParameterError
            Bad n or seed, a bad range (low >= high, non-finite) or an empty choice.
        """
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise ParameterError(f"random sample size n must be an integer >= 1, got {n!r}")
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise ParameterError(f"seed must be an integer >= 0, got {seed!r}")
        if not dists:
            raise ParameterError("a random sample needs at least one parameter")
        cols: dict[str, list] = {}
        spec_d: dict[str, Any] = {}
        for name, d in dists.items():
            _check_name(name)
            d = _as_distribution(name, d)
            rng = np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(name.encode())]))
            if isinstance(d, Uniform):
                cols[name] = [float(x) for x in rng.uniform(float(d.low), float(d.high), int(n))]
                spec_d[name] = {"uniform": [d.low, d.high]}
            else:
                idx = rng.integers(0, len(d.values), int(n))
                cols[name] = [_plain(d.values[i]) for i in idx]
                spec_d[name] = {"choice": list(d.values)}
        rows_all = list(zip(*cols.values(), strict=True))
        # A discrete sample can repeat a point; keep the first occurrence only, so each
        # run_id is one row (the space stays a function of (n, seed, dists)).
        seen: set[str] = set()
        rows = []
        for r in rows_all:
            rid = run_id(dict(zip(cols, r, strict=True)))
            if rid not in seen:
                seen.add(rid)
                rows.append(tuple(r))
        spec = {"kind": "random", "n": int(n), "seed": int(seed), "distributions": spec_d}
        return cls(names=tuple(cols), rows=tuple(rows), spec=spec)

    @classmethod
    def from_points(cls, points: Sequence[Mapping[str, Any]], **spec: Any) -> ParameterSpace:
        """Space from an explicit list of points (all with the same names).

        Parameters
        ----------
        points : sequence of mapping
            Each ``{name: value}``; the first point fixes the column order.
        **spec
            Recorded as the space's description (``kind`` defaults to ``"points"``).
        """
        if not points:
            raise ParameterError("an explicit space needs at least one point")
        names = tuple(points[0])
        rows = []
        for i, p in enumerate(points):
            if set(p) != set(names):
                raise ParameterError(f"point {i} has names {sorted(p)}, expected {sorted(names)}")
            rows.append(tuple(_check_scalar(k, p[k]) for k in names))
        return cls(names=names, rows=tuple(rows), spec={"kind": "points", **spec})

    # --- access -------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.rows)

    def point(self, i: int) -> dict:
        """Point ``i`` as ``{name: value}``."""
        return dict(zip(self.names, self.rows[i], strict=True))

    def points(self) -> list[dict]:
        """All points, in order."""
        return [self.point(i) for i in range(len(self))]

    @functools.cached_property
    def run_ids(self) -> tuple[str, ...]:
        """The :func:`run_id` of each point, in order."""
        return tuple(run_id(dict(zip(self.names, r, strict=True))) for r in self.rows)

    def frame(self) -> pd.DataFrame:
        """The points as a DataFrame: ``point`` (index), ``run_id``, one column per name."""
        df = pd.DataFrame(list(self.rows), columns=list(self.names))
        df.insert(0, RUN_ID_COLUMN, list(self.run_ids))
        df.insert(0, POINT_COLUMN, np.arange(len(self), dtype=np.int64))
        return df


def _as_distribution(name: str, d: Any) -> Uniform | Choice:
    if isinstance(d, (Uniform, Choice)):
        return d
    if isinstance(d, tuple):
        if len(d) != 2:
            raise ParameterError(
                f"random parameter '{name}': a range is a (low, high) pair, got {d!r} "
                "(give a list for a choice)"
            )
        try:
            return Uniform(*d)
        except ParameterError as exc:
            raise ParameterError(f"random parameter '{name}': {exc}") from None
    if isinstance(d, (list, np.ndarray)):
        try:
            return Choice(tuple(_plain(v) for v in d))
        except ParameterError as exc:
            raise ParameterError(f"random parameter '{name}': {exc}") from None
    raise ParameterError(
        f"random parameter '{name}': give (low, high) for a range or a list for a choice, got {d!r}"
    )
