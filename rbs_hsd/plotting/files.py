"""Read a file the project wrote, tell its kind, and draw it to an image file.

This is what ``rbs-hsd plot`` runs. Time series go through
:func:`rbs_hsd.io.read_csv_checked` (numeric, finite, strictly increasing ``t``);
tables (``frequency``, ``compare``, ``sweep``) get the checks that fit them. Sweep
tables may also be Parquet files (``X.parquet``, sidecar ``X.parquet.json``).
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from rbs_base.errors import InputFileError
from rbs_hsd.io import atomic_path, read_csv_checked, read_sidecar
from rbs_hsd.plotting.kinds import KINDS, Detection, detect_kind

#: dots per inch of the images ``rbs-hsd plot`` writes.
DEFAULT_DPI = 120
#: image formats accepted for the output (matplotlib's Agg and vector backends).
IMAGE_FORMATS = ("png", "pdf", "svg")


@dataclass(frozen=True)
class PlotInput:
    """A file read for plotting.

    Attributes
    ----------
    path : Path
        The data file.
    frame : DataFrame
        Its table, SI columns as written.
    sidecar : dict or None
        Its parsed JSON sidecar, if there is one.
    detection : Detection
        The kind and how it was decided.
    """

    path: Path
    frame: pd.DataFrame
    sidecar: dict | None
    detection: Detection

    @property
    def kind(self) -> str:
        """The file's kind (one of :data:`rbs_hsd.plotting.kinds.KINDS`)."""
        return self.detection.kind


@dataclass(frozen=True)
class PlotResult:
    """What :func:`plot_file` wrote.

    Attributes
    ----------
    input : Path
        The data file drawn.
    output : Path
        The image written.
    detection : Detection
        The kind drawn and how it was decided.
    """

    input: Path
    output: Path
    detection: Detection


def _read_table(path: Path, *, nrows: int | None = None) -> pd.DataFrame:
    try:
        if path.suffix.lower() == ".parquet":
            try:
                frame = pd.read_parquet(path)
            except ImportError as exc:
                raise InputFileError(
                    f"{path}: reading Parquet needs pyarrow (extra [parquet])") from exc
            return frame if nrows is None else frame.head(nrows)
        return pd.read_csv(path, nrows=nrows)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError,
            ValueError) as exc:
        if isinstance(exc, InputFileError):
            raise
        raise InputFileError(f"{path}: not a readable table ({exc})") from exc


def _check_numeric(path: Path, frame: pd.DataFrame, columns: list[str],
                   *, allow_nan: tuple[str, ...] = ()) -> None:
    bad = [c for c in columns if not pd.api.types.is_numeric_dtype(frame[c])]
    if bad:
        raise InputFileError(f"{path}: non-numeric values in column(s) {', '.join(bad)}")
    strict = [c for c in columns if c not in allow_nan]
    values = frame[strict].to_numpy(dtype=float)
    if not np.isfinite(values).all():
        cols = [c for c in strict if not np.isfinite(frame[c].to_numpy(float)).all()]
        raise InputFileError(f"{path}: NaN, empty or infinite value in column(s) {cols}")


#: Text columns of the non-numeric tables other than ``compare``.
_TABLE_TEXT_COLUMNS = {"demo_summary": ("case",),
                       "sensitivity": ("parameter", "unit", "metric", "metric_unit"),
                       "platform_modes": ("mode",),
                       "platform_compare": ("scenario", "model"),
                       "leveling": ("phase",), "machine": ("phase",)}
#: Time-series columns that may be empty (NaN), as a pattern: a platform run without
#: dampers has no accumulator pressure on any of its legs.
_MAY_BE_EMPTY = {"platform": re.compile(r"^pacc\d+$"), "lqg_run": re.compile(r"^(yhat|pAhat)$"),
                 "controller_run": re.compile(r"^(yhat|pAhat)$"),
                 "machine": re.compile(r"^tool_(dx|dy|dz|err)$")}


def _may_be_empty(kind: str, columns) -> tuple[str, ...]:
    pattern = _MAY_BE_EMPTY.get(kind)
    return () if pattern is None else tuple(str(c) for c in columns if pattern.match(str(c)))


def _check_compare(path: Path, frame: pd.DataFrame) -> None:
    frame["u_V"] = pd.to_numeric(frame["u_V"], errors="coerce")
    metrics = [c for c in KINDS["compare"].required if c not in ("scenario", "controller")]
    # Metrics may be NaN for a run that never settles; u_V is empty except for passive.
    _check_numeric(path, frame, metrics, allow_nan=tuple(metrics))
    from controllers.registry import controller_names

    ctrl = frame["controller"].astype(str)
    known = controller_names()
    unknown = sorted(set(ctrl) - set(known))
    if unknown:
        raise InputFileError(f"{path}: unknown controller(s) {unknown}; expected one of "
                             f"{', '.join(known)}")
    no_u = frame.index[(ctrl == "passive") & frame["u_V"].isna()]
    if len(no_u):
        raise InputFileError(f"{path}: passive row(s) without a valve command u_V "
                             f"(first at data row {int(no_u[0]) + 1})")


def read_plot_input(path: str | os.PathLike, *, kind: str | None = None) -> PlotInput:
    """Read ``path`` and its sidecar and decide its kind.

    Parameters
    ----------
    path : path-like
        A CSV (or, for sweeps, Parquet) file written by the project.
    kind : str, optional
        Force the kind instead of detecting it.

    Returns
    -------
    PlotInput

    Raises
    ------
    InputFileError
        Missing or unreadable file, bad sidecar JSON, unknown kind (the message lists
        the known kinds and the columns found), missing columns, or bad values.
    """
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: file not found")
    sidecar = read_sidecar(path)
    header = _read_table(path, nrows=0)
    detection = detect_kind([str(c) for c in header.columns], sidecar=sidecar, forced=kind,
                            source_name=str(path))
    spec = KINDS[detection.kind]
    if spec.time_series and path.suffix.lower() != ".parquet":
        frame = read_csv_checked(path, required=list(spec.required),
                                 allow_empty=_may_be_empty(detection.kind, header.columns))
    else:
        frame = _read_table(path)
        if len(frame) == 0:
            raise InputFileError(f"{path}: no data rows")
        if detection.kind == "compare":
            _check_compare(path, frame)
        elif detection.kind in _TABLE_TEXT_COLUMNS:
            text = _TABLE_TEXT_COLUMNS[detection.kind]
            numeric = [c for c in spec.required if c not in text]
            # NaN stands for "not applicable" (no u_V without a fixed command) or a failed run
            _check_numeric(path, frame, numeric, allow_nan=tuple(numeric))
        elif spec.required:
            _check_numeric(path, frame, [str(c) for c in frame.columns],
                           allow_nan=_may_be_empty(detection.kind, frame.columns))
            if spec.time_series:
                dt = np.diff(frame["t"].to_numpy(float))
                if (dt <= 0).any():
                    raise InputFileError(f"{path}: time column 't' is not strictly increasing "
                                         f"(data row {int(np.argmax(dt <= 0)) + 2})")
    return PlotInput(path=path, frame=frame, sidecar=sidecar, detection=detection)


def default_output(path: str | os.PathLike) -> Path:
    """The image path beside ``path``: ``X.csv`` -> ``X.png``."""
    return Path(path).with_suffix(".png")


def run_title(path: Path, kind: str, sidecar: Mapping | None) -> str:
    """A figure title that says what the run was, from the file's sidecar.

    The file name, then what the sidecar records: the case or controller and the leg, the
    damper and the valve command, the scenarios of a comparison, the inputs of a sweep.

    Parameters
    ----------
    path : Path
        The plotted file.
    kind : str
        Its kind (:mod:`rbs_hsd.plotting.kinds`).
    sidecar : mapping or None
        Its sidecar.

    Returns
    -------
    str
    """
    side = sidecar if isinstance(sidecar, Mapping) else {}
    bits = []
    options = side.get("options") if isinstance(side.get("options"), Mapping) else {}
    inp = side.get("input") if isinstance(side.get("input"), Mapping) else {}
    if side.get("case"):
        bits.append(f"case {side['case']}")
    if side.get("leg") or inp.get("leg"):
        bits.append(f"leg {side.get('leg') or inp.get('leg')}")
    if kind in ("lqg_run", "controller_run"):
        ctrl = sidecar.get("controller") if isinstance(sidecar, Mapping) else None
        label = "LQG"
        if ctrl:
            from controllers.registry import CONTROLLERS

            label = CONTROLLERS[ctrl].label if ctrl in CONTROLLERS else str(ctrl)
        bits.append(f"{label} on the damping valve")
    elif kind == "simulation" and options.get("damper"):
        bits.append("no damper" if options["damper"] == "none" else
                    f"{options['damper']} damper, {options.get('valve', '')} valve".strip(", "))
    if inp.get("u_V") is not None and kind == "simulation":
        bits.append(f"u = {float(inp['u_V']):g} V")
    if kind in ("lqg_run", "controller_run") and isinstance(side.get("design"), Mapping):
        u0 = side["design"].get("u0_V")
        if u0 is not None:
            bits.append(f"LQG about u0 = {float(u0):g} V")
    if kind == "compare" and isinstance(side.get("scenarios"), Mapping):
        bits.append("scenarios " + ", ".join(side["scenarios"]))
    if kind == "sweep" and side.get("run"):
        bits.append(f"sweep of run {side['run']}")
    if inp.get("file"):
        bits.append(f"load {Path(str(inp['file'])).name}")
    return path.name + (": " + "; ".join(bits) if bits else "")


def plot_file(path: str | os.PathLike, *, output: str | os.PathLike | None = None,
              kind: str | None = None, dpi: int = DEFAULT_DPI) -> PlotResult:
    """Draw a project file to an image.

    Parameters
    ----------
    path : path-like
        The data file (CSV with optional ``.csv.json`` sidecar).
    output : path-like, optional
        Image to write (``.png``, ``.pdf`` or ``.svg``); default ``X.png`` beside
        ``X.csv``. Written atomically: nothing is left behind on an error.
    kind : str, optional
        Force the kind instead of detecting it.
    dpi : int
        Resolution of raster output, dots per inch.

    Returns
    -------
    PlotResult

    Raises
    ------
    InputFileError
        As :func:`read_plot_input`, or for an unsupported image format.
    """
    from rbs_hsd.plotting.figures import figure_for

    out = Path(output) if output is not None else default_output(path)
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in IMAGE_FORMATS:
        raise InputFileError(f"{out}: unsupported image format {out.suffix or '(none)'!r}; "
                             f"use one of {', '.join('.' + f for f in IMAGE_FORMATS)}")
    data = read_plot_input(path, kind=kind)
    fig = figure_for(data.kind, data.frame, sidecar=data.sidecar,
                     title=run_title(data.path, data.kind, data.sidecar))
    with atomic_path(out, suffix=out.suffix) as tmp:
        fig.savefig(tmp, dpi=dpi, format=fmt)
    return PlotResult(input=data.path, output=out, detection=data.detection)
