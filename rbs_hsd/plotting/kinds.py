"""The kinds of file the project writes, and how to tell them apart.

A file ``X.csv`` is identified first by the ``kind`` entry of its JSON sidecar
``X.csv.json`` (see :func:`rbs_hsd.io.make_sidecar`), else by its columns. The column
sets are the CLI's file contracts (README); every column is in SI units.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from rbs_base.errors import InputFileError

_SIM_COLUMNS = ("t", "y", "v", "pA", "pB", "qc", "pacc", "pL", "F")


@dataclass(frozen=True)
class KindSpec:
    """The file format of one kind.

    Attributes
    ----------
    name : str
        The kind, as written in the sidecar's ``kind`` entry.
    required : tuple of str
        Columns a file of this kind must have (for ``trajectory``: ``t`` and ``q1``;
        further joints ``q2..qn`` are found by :func:`joint_count`).
    summary : str
        The columns as a user reads them in an error message.
    time_series : bool
        True when the file has a strictly increasing time column ``t`` in s and only
        numeric columns; False for tables (``compare``, ``sweep``).
    by_columns : bool
        False when the columns cannot identify the kind (``sweep``: any table).
    """

    name: str
    required: tuple[str, ...]
    summary: str
    time_series: bool = True
    by_columns: bool = True


KINDS: dict[str, KindSpec] = {
    s.name: s
    for s in (
        KindSpec("trajectory", ("t", "q1"),
                 "t, q1..qn [+ dq1..dqn, ddq1..ddqn, payload_kg]"),
        KindSpec("basewrench", ("t", "fx", "fy", "fz", "mx", "my", "mz"),
                 "t, fx, fy, fz, mx, my, mz"),
        KindSpec("legloads",
                 ("t", *(f"W{i}" for i in range(1, 5)), *(f"F{i}" for i in range(1, 5)),
                  *(f"leg{i}" for i in range(1, 5))),
                 "t, W1..W4, F1..F4, leg1..leg4"),
        KindSpec("profile", ("t", "W", "F"), "t, W, F"),
        KindSpec("frequency",
                 ("omega_rad_s", "ratio", "u_V", "pA_Pa", "Za_abs", "Za_arg_rad", "Zp_abs",
                  "D_dB"),
                 "omega_rad_s, ratio, u_V, pA_Pa, Za_abs, Za_arg_rad, Zp_abs, D_dB",
                 time_series=False),
        KindSpec("simulation", _SIM_COLUMNS, ", ".join(_SIM_COLUMNS)),
        KindSpec("leg_move", ("t", "ys", "vs", "pA", "pB", "pS", "udir", "q_PA", "q_BT"),
                 "t, ys, vs, pA, pB, pS, udir, q_PA, q_BT (rbs-hsd leg move)"),
        KindSpec("lqg_run", (*_SIM_COLUMNS, "u", "yhat", "pAhat"),
                 ", ".join(_SIM_COLUMNS) + ", u, yhat, pAhat"),
        KindSpec("controller_run", (*_SIM_COLUMNS, "u", "yhat", "pAhat"),
                 ", ".join(_SIM_COLUMNS) + ", u, yhat, pAhat (rbs-hsd control simulate; "
                 "the estimates empty for a controller without an estimator)",
                 by_columns=False),
        KindSpec("compare",
                 ("scenario", "controller", "u_V", "J_eval", "J_design", "delta_p", "peak_pA",
                  "peak_dy_m", "settling_s", "rms_y", "min_pB", "energy_J",
                  "valve_jumps_per_s"),
                 "scenario, controller, u_V, J_eval, J_design, delta_p, peak_pA, peak_dy_m, "
                 "settling_s, rms_y, min_pB, energy_J, valve_jumps_per_s, step_time_median_s, "
                 "step_time_p99_s", time_series=False),
        KindSpec("demo_summary",
                 ("case", "peak_pA_MPa", "delta_p", "peak_dy_mm", "min_pB_MPa",
                  "energy_J", "J_eval"),
                 "case, peak_pA_MPa, delta_p, [settling_shock_s, settling_cycle_s,] "
                 "peak_dy_mm, min_pB_MPa, energy_J, J_eval, J_design, "
                 "valve_jumps_per_s (rbs-hsd demo's summary.csv)",
                 time_series=False),
        KindSpec("sensitivity",
                 ("parameter", "unit", "low", "high", "metric", "metric_unit", "baseline",
                  "change_low", "change_high", "swing"),
                 "parameter, unit, low, high, metric, metric_unit, baseline, change_low, "
                 "change_high, swing (rbs-hsd sweep --sensitivity)", time_series=False),
        KindSpec("platform",
                 ("t", "z", "roll", "pitch", *(f"pA{i}" for i in range(1, 5)),
                  *(f"foot{i}" for i in range(1, 5)), "tool_dx", "tool_dy", "tool_dz",
                  "tool_err"),
                 "t, z, roll, pitch, y1..y4, pA1..pA4, pB1..pB4, qc1..qc4, pacc1..pacc4, "
                 "u1..u4, foot1..foot4, tool_dx, tool_dy, tool_dz, tool_err "
                 "(rbs-hsd platform simulate)"),
        KindSpec("platform_modes",
                 ("mode", "omega_rad_s", "frequency_hz", "zeta", "heave", "roll", "pitch"),
                 "mode, omega_rad_s, frequency_hz, zeta, heave, roll, pitch "
                 "(rbs-hsd platform modes)", time_series=False),
        KindSpec("platform_compare",
                 ("scenario", "leg", "model", "peak_foot_N", "delta_p", "peak_dy_m", "min_pB",
                  "lift_off_s", "peak_tool_err_m"),
                 "scenario, leg, model, peak_foot_N, delta_p, peak_dy_m, min_pB, lift_off_s, "
                 "peak_tool_err_m (rbs-hsd platform compare)", time_series=False),
        KindSpec("leveling",
                 ("t", "height", "roll", "pitch", *(f"ys{i}" for i in range(1, 5)),
                  *(f"foot{i}" for i in range(1, 5)), "track",
                  *(f"udir{i}" for i in range(1, 5)), "phase"),
                 "t, height, roll, pitch, ys1..ys4, pA1..pA4, pB1..pB4, foot1..foot4, track, "
                 "udir1..udir4, phase (rbs-hsd level)", time_series=False),
        KindSpec("machine",
                 ("t", "phase", "height", "roll", "pitch", *(f"ys{i}" for i in range(1, 5)),
                  *(f"pA{i}" for i in range(1, 5)), *(f"pB{i}" for i in range(1, 5)),
                  *(f"pacc{i}" for i in range(1, 5)), *(f"u{i}" for i in range(1, 5)),
                  *(f"udir{i}" for i in range(1, 5)), *(f"foot{i}" for i in range(1, 5)),
                  "track", "tool_dx", "tool_dy", "tool_dz", "tool_err"),
                 "t, phase, height, roll, pitch, ys1..ys4, pA1..pA4, pB1..pB4, pacc1..pacc4, "
                 "u1..u4, udir1..udir4, foot1..foot4, track, tool_dx..tool_err "
                 "(rbs-hsd machine run)", time_series=False),
        KindSpec("sweep", (), "any table, with sidecar kind 'sweep'", time_series=False,
                 by_columns=False),
    )
}

#: SI unit of every column the file formats define (the sidecar's ``units`` entry
#: overrides these for labels when present).
COLUMN_UNITS: dict[str, str] = {
    "t": "s", "fx": "N", "fy": "N", "fz": "N", "mx": "N m", "my": "N m", "mz": "N m",
    "W": "N", "F": "N", "y": "m", "v": "m/s", "pA": "Pa", "pB": "Pa", "qc": "m^3/s",
    "pacc": "Pa", "pL": "Pa", "u": "V", "yhat": "m", "pAhat": "Pa", "payload_kg": "kg",
    "omega_rad_s": "rad/s", "ratio": "1", "u_V": "V", "pA_Pa": "Pa", "Za_abs": "Pa s/m^3",
    "Za_arg_rad": "rad", "Zp_abs": "1", "D_dB": "dB", "J": "1", "delta_p": "1",
    "peak_pA": "Pa", "peak_dy_m": "m", "settling_s": "s", "rms_y": "m", "min_pB": "Pa",
    "energy_J": "J", "J_eval": "1", "J_design": "1", "valve_jumps_per_s": "1/s",
    "step_time_median_s": "s", "step_time_p99_s": "s", "ys": "m", "vs": "m/s", "pS": "Pa",
    "udir": "V", "q_PA": "m^3/s", "q_BT": "m^3/s",
}

_JOINT = re.compile(r"^(q|dq|ddq)(\d+)$")


@dataclass(frozen=True)
class Detection:
    """Which kind a file is, and how that was decided.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    source : str
        ``"sidecar"``, ``"columns"`` or ``"forced"`` (the caller named the kind).
    note : str or None
        Set when the sidecar named a kind that the columns do not fit, or one that is
        not known, and the kind was taken from the columns instead.
    """

    kind: str
    source: str
    note: str | None = None


def joint_count(columns: Iterable[str]) -> int:
    """Number of joints n of a trajectory table: the largest n with q1..qn all present.

    Parameters
    ----------
    columns : iterable of str
        Column names.

    Returns
    -------
    int
        n (0 when there is no ``q1``).
    """
    cols = set(columns)
    n = 0
    while f"q{n + 1}" in cols:
        n += 1
    return n


def missing_columns(kind: str, columns: Iterable[str]) -> list[str]:
    """Columns that ``kind`` requires and ``columns`` lacks (empty when it fits).

    For ``trajectory`` it also checks that joint columns ``q*``, ``dq*``, ``ddq*`` are
    numbered 1..n without gaps and that ``dq``/``ddq`` come complete or not at all.

    Parameters
    ----------
    kind : str
        File kind, a key of :data:`KINDS`.
    columns : iterable of str
        Column names of the table.

    Returns
    -------
    list of str
        Missing column names (for a trajectory, a gap is reported as e.g.
        ``"q3 (found q4)"``); empty when the table fits.

    Raises
    ------
    KeyError
        ``kind`` is not in :data:`KINDS`.
    """
    spec = KINDS[kind]
    cols = list(columns)
    missing = [c for c in spec.required if c not in cols]
    if kind != "trajectory" or missing:
        return missing
    n = joint_count(cols)
    for c in cols:
        m = _JOINT.match(c)
        if m and int(m.group(2)) > n:
            missing.append(f"q{n + 1} (found {c})")
            break
    for prefix in ("dq", "ddq"):
        have = [c for c in cols if _JOINT.match(c) and _JOINT.match(c).group(1) == prefix]
        if have:
            missing += [f"{prefix}{i}" for i in range(1, n + 1) if f"{prefix}{i}" not in cols]
    return missing


def kind_from_columns(columns: Iterable[str]) -> str | None:
    """The kind whose columns fit best, or None.

    When several kinds fit (``lqg_run`` files also have every ``simulation`` column),
    the one that requires the most columns wins.
    """
    cols = list(columns)
    fits = [s for s in KINDS.values() if s.by_columns and not missing_columns(s.name, cols)]
    if not fits:
        return None
    return max(fits, key=lambda s: len(s.required)).name


def _known_kinds_text() -> str:
    return "; ".join(f"{s.name} ({s.summary})" for s in KINDS.values())


def detect_kind(
    columns: Iterable[str], *, sidecar: Mapping | None = None, forced: str | None = None,
    source_name: str = "file",
) -> Detection:
    """Decide the kind of a table from a forced kind, its sidecar, or its columns.

    Parameters
    ----------
    columns : iterable of str
        The table's column names.
    sidecar : mapping, optional
        The parsed JSON sidecar; its top-level ``kind`` entry is tried first.
    forced : str, optional
        A kind the caller insists on (``rbs-hsd plot --kind``); its columns must fit.
    source_name : str
        File name used in error messages.

    Returns
    -------
    Detection

    Raises
    ------
    InputFileError
        When the forced kind is unknown or its columns are missing, or when neither the
        sidecar nor the columns identify a known kind. The message lists the known
        kinds with their columns and the columns found.
    """
    cols = list(columns)
    found = f"columns found: {', '.join(cols) if cols else '(none)'}"
    if forced is not None:
        if forced not in KINDS:
            raise InputFileError(
                f"{source_name}: unknown kind {forced!r}; known kinds: {', '.join(KINDS)}"
            )
        miss = missing_columns(forced, cols)
        if miss:
            raise InputFileError(
                f"{source_name}: kind {forced!r} needs column(s) {', '.join(miss)} "
                f"({KINDS[forced].summary}); {found}"
            )
        return Detection(forced, "forced")

    side_kind = sidecar.get("kind") if isinstance(sidecar, Mapping) else None
    note = None
    if side_kind is not None:
        if side_kind in KINDS:
            miss = missing_columns(side_kind, cols)
            if not miss:
                return Detection(side_kind, "sidecar")
            note = (f"sidecar says kind {side_kind!r} but column(s) {', '.join(miss)} "
                    f"are missing")
        else:
            note = f"sidecar kind {side_kind!r} is not one this tool draws"

    by_cols = kind_from_columns(cols)
    if by_cols is not None:
        if note is not None:
            note += f"; drawn as {by_cols!r}, which its columns fit"
        return Detection(by_cols, "columns", note)

    why = note or "no sidecar kind and no known set of columns"
    raise InputFileError(
        f"{source_name}: cannot tell what to draw ({why}); known kinds: "
        f"{_known_kinds_text()}; {found}"
    )
