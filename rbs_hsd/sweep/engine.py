"""The sweep engine: run a function over a :class:`ParameterSpace`, one row per point.

:func:`run_sweep` runs ``run(point) -> metrics`` for every point on a chosen executor
(:mod:`rbs_hsd.sweep.executors`) and returns a DataFrame with the columns

``point`` (int, position in the space), ``run_id`` (str, hash of the inputs), the inputs
in space order, then the metrics in the order the run function returns them.

Rows are ordered by ``point`` whatever the executor, and serial, process and Dask runs of
the same space give identical rows (the run function only has to be deterministic).

Resume. With an output file, every finished row is appended at once to a journal beside
it, ``<out>.partial.jsonl`` (JSON keeps ints, floats bit-exact, strings). A restarted
sweep reads the journal and, if present, the finished output file, skips the run_ids
already there and runs the rest. When every point is done the output (CSV or Parquet, by
suffix) and its JSON sidecar are written atomically and the journal is removed. Files
made by another run function, or holding points that are not in the space, are refused
rather than mixed (use ``resume=False`` or another file).

Failed points. With ``on_error="record"`` (what ``rbs-hsd sweep`` does) a point whose
run raises one of the project's errors is kept as a row with empty (NaN) metrics and the
error's class and message in the column ``error`` (empty for the points that ran); the
journal keeps it too, so a resume does not run it again. One impossible corner of a
large space then costs one row, not the sweep.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import numbers
import os
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import pandas as pd
from tqdm import tqdm

from rbs_base.errors import InputFileError, ParameterError, SolverError
from rbs_hsd.io import (
    atomic_path,
    make_sidecar,
    read_sidecar,
    sidecar_path,
    write_csv,
    write_json,
)
from rbs_hsd.sweep.executors import ERROR_KEY, check_picklable, run_tasks, usable_cores
from rbs_hsd.sweep.space import POINT_COLUMN, RESERVED, RUN_ID_COLUMN, ParameterSpace

JOURNAL_SUFFIX = ".partial.jsonl"
JOURNAL_FORMAT = "rbs-hsd-sweep-journal-1"
OUTPUT_SUFFIXES = (".csv", ".parquet")


@dataclass(frozen=True)
class SweepFiles:
    """Where a sweep writes.

    Attributes
    ----------
    out : Path
        The final table (``.csv`` or ``.parquet``).
    journal : Path
        Rows appended as they finish, removed once ``out`` is complete.
    sidecar : Path
        JSON sidecar of ``out`` (``<out>.json``).
    """

    out: Path
    journal: Path
    sidecar: Path

    @classmethod
    def for_output(cls, out: str | os.PathLike) -> SweepFiles:
        """Files of a sweep written to ``out``; raises ParameterError for a bad suffix."""
        p = Path(out)
        if p.suffix.lower() not in OUTPUT_SUFFIXES:
            raise ParameterError(
                f"sweep output {p} must end in .csv or .parquet (got '{p.suffix or 'no suffix'}')"
            )
        return cls(out=p, journal=p.with_name(p.name + JOURNAL_SUFFIX), sidecar=sidecar_path(p))


def describe_run(run: Callable) -> str:
    """A stable text naming a run function (module.qualname, plus partial arguments).

    Used to refuse resuming a file that another run function made.
    """
    if isinstance(run, functools.partial):
        args = ", ".join([repr(a) for a in run.args]
                         + [f"{k}={v!r}" for k, v in sorted(run.keywords.items())])
        return f"partial({describe_run(run.func)}{', ' if args else ''}{args})"
    mod = getattr(run, "__module__", None) or type(run).__module__
    name = getattr(run, "__qualname__", None) or type(run).__qualname__
    return f"{mod}.{name}"


def _failed(metrics: Mapping) -> bool:
    """Whether a row's result is a recorded failure ``{ERROR_KEY: message}``."""
    return set(metrics) == {ERROR_KEY}


def _clean_metrics(index: int, point: Mapping, metrics: Any, names: tuple[str, ...]) -> dict:
    """Validate one run's metrics; numbers become float (so dtypes do not depend on values)."""
    if isinstance(metrics, Mapping) and _failed(metrics) and isinstance(metrics[ERROR_KEY], str):
        return {ERROR_KEY: metrics[ERROR_KEY]}
    if not isinstance(metrics, Mapping):
        raise SolverError(f"sweep point {index} {dict(point)}: the run function returned "
                          f"{type(metrics).__name__}, expected a dict of metrics")
    out = {}
    for k, v in metrics.items():
        if not isinstance(k, str) or k in RESERVED or k in names or k == ERROR_KEY:
            raise SolverError(f"sweep point {index}: metric name {k!r} is not a string, or "
                              f"clashes with an input or with {(*RESERVED, ERROR_KEY)}")
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, (bool, str)):
            out[k] = v
        elif isinstance(v, numbers.Real):
            v = float(v)
            if math.isnan(v):
                raise SolverError(f"sweep point {index} {dict(point)}: metric '{k}' is NaN; "
                                  "the run function must return a number or raise")
            out[k] = v
        else:
            raise SolverError(f"sweep point {index}: metric '{k}' = {v!r} is not a scalar")
    return out


def _drop_torn_line(path: Path) -> None:
    """Cut a journal back to its last complete line (a run killed while writing a row).

    Appending after a torn fragment would glue the next row to it and lose both.
    """
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with path.open("r+b") as fh:
            fh.truncate(data.rfind(b"\n") + 1)


def _read_journal(path: Path, run_text: str) -> dict[str, dict]:
    """Finished rows in a journal: run_id -> metrics. A torn last line is ignored."""
    done: dict[str, dict] = {}
    lines = path.read_text().splitlines()
    if not lines:
        return done
    try:
        head = json.loads(lines[0])
    except json.JSONDecodeError:
        head = {}
    if head.get("format") != JOURNAL_FORMAT:
        raise InputFileError(f"{path}: not a sweep journal (first line is not its header)")
    if head.get("run") != run_text:
        raise ParameterError(
            f"{path} was made by run {head.get('run')!r}, this sweep runs {run_text!r}; "
            "resume with the same run, or start afresh (resume=False / --no-resume)"
        )
    for i, line in enumerate(lines[1:], start=2):
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            if i == len(lines):  # killed while writing the last row: that row is not done
                break
            raise InputFileError(f"{path}: line {i} is not valid JSON") from None
        done[rec[RUN_ID_COLUMN]] = rec["metrics"]
    return done


def _read_output(files: SweepFiles, run_text: str, names: tuple[str, ...]) -> dict[str, dict]:
    """Rows of a finished output file: run_id -> metrics."""
    side = read_sidecar(files.out) or {}
    if side.get("run") not in (None, run_text):
        raise ParameterError(
            f"{files.out} was made by run {side.get('run')!r}, this sweep runs {run_text!r}; "
            "use another output file or start afresh (resume=False / --no-resume)"
        )
    try:
        if files.out.suffix.lower() == ".parquet":
            df = pd.read_parquet(files.out)
        else:
            df = pd.read_csv(files.out, dtype={RUN_ID_COLUMN: str})
    except Exception as exc:
        raise InputFileError(f"{files.out}: cannot read the existing sweep table ({exc})") from exc
    if RUN_ID_COLUMN not in df.columns or side.get("kind", "sweep") != "sweep":
        raise ParameterError(
            f"{files.out} exists and is not a sweep table (no {RUN_ID_COLUMN!r} column); "
            "choose another output file (nothing was written)")
    inputs = tuple(side.get("inputs", names))
    if tuple(inputs) != names:
        raise ParameterError(
            f"{files.out} holds a sweep over {list(inputs)}, this one is over {list(names)}; "
            "use another output file or start afresh (resume=False / --no-resume)"
        )
    metric_cols = [c for c in df.columns if c not in RESERVED and c not in names
                   and c != ERROR_KEY]
    errors = (df[ERROR_KEY] if ERROR_KEY in df.columns else pd.Series([""] * len(df)))
    done = {}
    for rec, err in zip(df[[RUN_ID_COLUMN, *metric_cols]].to_dict(orient="records"), errors,
                        strict=True):
        rid = rec.pop(RUN_ID_COLUMN)
        if isinstance(err, str) and err:  # an empty field reads back as NaN
            done[rid] = {ERROR_KEY: err}
            continue
        done[rid] = {k: (float(v) if isinstance(v, (numbers.Real, np.number))
                         and not isinstance(v, (bool, np.bool_)) else v)
                     for k, v in rec.items()}
    return done


def write_table(path: str | os.PathLike, df: pd.DataFrame, *, sidecar: Mapping[str, Any],
                allow_empty: tuple[str, ...] | list[str] = ()) -> Path:
    """Write ``df`` as CSV (round-trip precision) or Parquet, by suffix, plus its sidecar.

    Both files are replaced atomically; the sidecar is ``<path>.json`` in both cases.
    Values are written as given (SI, as the sidecar's units say).

    Parameters
    ----------
    path : str or os.PathLike
        Output file ending in ``.csv`` or ``.parquet`` (case-insensitive).
    df : pandas.DataFrame
        The table; its index is not written.
    sidecar : Mapping
        Sidecar document (units, parameters, sweep inputs and metrics).
    allow_empty : sequence of str
        Numeric columns where NaN is allowed (a CSV writes an empty field).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ParameterError
        ``path`` ends in neither .csv nor .parquet.
    ValueError
        NaN in a numeric column of a CSV table (:func:`rbs_hsd.io.write_csv`).
    """
    path = Path(path)
    if path.suffix.lower() == ".csv":
        return write_csv(path, df, sidecar=sidecar, allow_empty=tuple(allow_empty))
    if path.suffix.lower() != ".parquet":
        raise ParameterError(f"{path}: a table must end in .csv or .parquet")
    with atomic_path(path, suffix=".parquet") as tmp:
        df.to_parquet(tmp, index=False)
    write_json(sidecar_path(path), sidecar)
    return path


def _chunks(items: list, n_workers: int, executor: str) -> list[list]:
    if executor == "serial":
        return [[it] for it in items]
    # ~8 tasks per worker balance the load; capping the size keeps the journal (and the
    # progress bar) current when a single run takes long.
    size = max(1, min(16, len(items) // (8 * n_workers)))
    return [items[i:i + size] for i in range(0, len(items), size)]


def _checked_inputs(run: Callable, space: Any, executor: str,
                    out: str | os.PathLike | None) -> tuple[SweepFiles | None, str]:
    """Check a sweep's space, run and output before any work; name its files and run.

    Returns
    -------
    tuple
        The :class:`SweepFiles` of ``out`` (None without an output file) and
        :func:`describe_run` of ``run``.

    Raises
    ------
    ParameterError
        ``space`` is no ParameterSpace, or ``out`` has a bad suffix.
    TypeError
        ``run`` cannot be pickled for the "processes" or "dask" executor.
    """
    if not isinstance(space, ParameterSpace):
        raise ParameterError(f"space must be a ParameterSpace, got {type(space).__name__}")
    if executor != "serial":
        check_picklable(run)
    files = SweepFiles.for_output(out) if out is not None else None
    return files, describe_run(run)


def _resumed_rows(files: SweepFiles | None, run_text: str, space: ParameterSpace, *,
                  resume: bool) -> dict[str, dict]:
    """Rows an earlier run into ``files`` finished, run_id -> metrics (module docstring).

    Without ``resume`` the old journal is deleted and nothing is kept; without files
    there is nothing to resume.

    Raises
    ------
    ParameterError
        The output or journal comes from another run function or space, or holds rows
        that are not points of ``space``.
    """
    done: dict[str, dict] = {}
    if files is None:
        return done
    if not resume:
        files.journal.unlink(missing_ok=True)
        return done
    if files.out.exists():
        done.update(_read_output(files, run_text, space.names))
    if files.journal.exists():
        done.update(_read_journal(files.journal, run_text))
    known = set(space.run_ids)
    stray = [r for r in done if r not in known]
    if stray:
        raise ParameterError(
            f"{files.out} (or its journal) holds {len(stray)} row(s) that are not points "
            "of this sweep; use another output file or start afresh "
            "(resume=False / --no-resume)"
        )
    return done


def _metric_names(metrics_by_index: Mapping[int, Mapping]) -> tuple[str, ...] | None:
    """Metric names of the first resumed point that ran (None when none did).

    The points still to run must return the same names.
    """
    ran = [i for i in sorted(metrics_by_index) if not _failed(metrics_by_index[i])]
    return tuple(metrics_by_index[ran[0]]) if ran else None


def _open_journal(files: SweepFiles, run_text: str, names: tuple[str, ...]) -> TextIO:
    """The journal of ``files`` opened for appending rows; a new one gets its header line.

    An existing journal is first cut back to its last complete line
    (:func:`_drop_torn_line`).
    """
    fresh = not files.journal.exists()
    files.journal.parent.mkdir(parents=True, exist_ok=True)
    if not fresh:
        _drop_torn_line(files.journal)
    journal = Path(files.journal).open("a", encoding="utf-8")
    if fresh:
        journal.write(json.dumps({"format": JOURNAL_FORMAT, "run": run_text,
                                  "inputs": list(names)}) + "\n")
        journal.flush()
    return journal


@contextlib.contextmanager
def _recording(files: SweepFiles | None, run_text: str, space: ParameterSpace, *,
               n_todo: int, executor: str, progress: bool) -> Iterator[tuple[TextIO | None, Any]]:
    """Journal (None without files or work) and progress bar of a sweep, closed on exit.

    Parameters
    ----------
    files : SweepFiles or None
        Where the sweep writes.
    run_text : str
        :func:`describe_run` of the run, for a new journal's header.
    space : ParameterSpace
        The points (their count sizes the bar).
    n_todo : int
        Points still to run.
    executor : str
        Shown in the bar's label.
    progress : bool
        Show the bar.
    """
    journal = _open_journal(files, run_text, space.names) if files is not None and n_todo else None
    bar = tqdm(total=len(space), initial=len(space) - n_todo, unit="run",
               desc=f"sweep ({executor})", disable=not progress, leave=False)
    try:
        yield journal, bar
    finally:
        bar.close()
        if journal is not None:
            journal.close()


def _checked_metrics(index: int, metrics: Any, space: ParameterSpace,
                     expected: tuple[str, ...] | None) -> tuple[dict, tuple[str, ...] | None]:
    """One point's cleaned metrics (:func:`_clean_metrics`) and the names all must return.

    The first point that runs sets the names; a recorded failure leaves them as they are.

    Raises
    ------
    SolverError
        The point returned other metric names than the points before it.
    """
    m = _clean_metrics(index, space.point(index), metrics, space.names)
    if _failed(m):
        pass
    elif expected is None:
        expected = tuple(m)
    elif set(m) != set(expected):
        raise SolverError(
            f"sweep point {index} returned metrics {sorted(m)}, other points "
            f"returned {sorted(expected)}"
        )
    return m, expected


def _collect(results: Iterator, space: ParameterSpace, metrics_by_index: dict[int, dict],
             expected: tuple[str, ...] | None, *, journal: TextIO | None,
             bar: Any) -> tuple[str, ...] | None:
    """Take the executor's results into ``metrics_by_index`` as they arrive.

    Each row is checked, appended to the journal at once (so an interrupted sweep keeps
    it) and counted on the bar.

    Returns
    -------
    tuple of str or None
        The metric names of the points that ran (``expected`` if none ran here).
    """
    ids = space.run_ids
    # closing(): a failing row shuts the pool / cancels Dask futures at once
    with contextlib.closing(results):
        for result in results:
            for index, metrics in result:
                m, expected = _checked_metrics(index, metrics, space, expected)
                metrics_by_index[index] = m
                if journal is not None:
                    journal.write(json.dumps({POINT_COLUMN: index, RUN_ID_COLUMN: ids[index],
                                              "metrics": m}) + "\n")
                    journal.flush()
                bar.update(1)
    return expected


def _sweep_frame(space: ParameterSpace, metrics_by_index: Mapping[int, Mapping],
                 expected: tuple[str, ...] | None, *, on_error: str) -> tuple[pd.DataFrame, set]:
    """The sweep's table: the space's columns, the metrics, and the ``error`` column.

    A failed point has NaN metrics. The ``error`` column is there with
    ``on_error="record"`` or when a resumed row had failed.

    Returns
    -------
    tuple
        The DataFrame, ordered by point, and the set of failed point indices.
    """
    df = space.frame()
    failed = {i for i in range(len(space)) if _failed(metrics_by_index[i])}
    for name in expected or ():
        df[name] = [math.nan if i in failed else metrics_by_index[i][name]
                    for i in range(len(space))]
    # Earlier rows (read from CSV) and new ones must give one dtype per column.
    for name in expected or ():
        if all(isinstance(v, float) for v in df[name]):
            df[name] = df[name].astype(np.float64)
    if on_error == "record" or failed:
        df[ERROR_KEY] = [metrics_by_index[i][ERROR_KEY] if i in failed else ""
                         for i in range(len(space))]
    return df, failed


def _sweep_sidecar(df: pd.DataFrame, *, run_text: str, space: ParameterSpace,
                   metrics: tuple[str, ...], n_failed: int, executor: str,
                   units: Mapping[str, str] | None,
                   parameters: Mapping[str, Any] | None) -> dict:
    """Sidecar of a sweep table: units, parameters, run, inputs, metrics and space.

    Everything needed to repeat the sweep and to refuse resuming it with another run.
    """
    side_units = {POINT_COLUMN: "1", RUN_ID_COLUMN: "hash of the inputs"}
    side_units.update(units or {})
    if ERROR_KEY in df.columns:
        side_units[ERROR_KEY] = "text (empty: the run succeeded)"
    return make_sidecar(
        kind="sweep", units=side_units, parameters=parameters or {}, run=run_text,
        inputs=list(space.names), metrics=list(metrics), space=space.spec,
        executor=executor, n_points=len(space), n_failed=n_failed,
    )


def run_sweep(
    *, run: Callable[[dict], dict], space: ParameterSpace, executor: str = "serial",
    scheduler: Any = None, n_workers: int | None = None, out: str | os.PathLike | None = None,
    resume: bool = True, progress: bool = True, units: Mapping[str, str] | None = None,
    parameters: Mapping[str, Any] | None = None, on_error: str = "raise",
) -> pd.DataFrame:
    """Run ``run`` at every point of ``space``; one row per point.

    Parameters
    ----------
    run : callable
        ``run(point: dict) -> dict``: inputs (SI) -> scalar metrics (SI; numbers, strings
        or bools; numbers are stored as float64, NaN is refused). Must be deterministic
        for identical rows across executors, and picklable (top-level function or
        ``functools.partial``) for "processes" and "dask".
    space : ParameterSpace
        The points.
    executor : {"serial", "processes", "dask"}
        Where the points run; see :mod:`rbs_hsd.sweep.executors`.
    scheduler : str or distributed.Client, optional
        Existing Dask scheduler (address ``tcp://HOST:PORT`` or client); "dask" only.
    n_workers : int, optional
        Worker processes; default all usable cores.
    out : path, optional
        ``.csv`` or ``.parquet`` output; its sidecar ``<out>.json`` records the run, the
        space, units and ``parameters``. Without it nothing is written and nothing resumes.
    resume : bool
        Keep and skip the rows of an earlier, interrupted or finished, run into ``out``.
        False starts afresh (the old journal is deleted, ``out`` is overwritten at the end).
    progress : bool
        Show a tqdm progress bar (on stderr).
    units : mapping, optional
        Column -> unit for the sidecar.
    parameters : mapping, optional
        Everything else needed to repeat the sweep, for the sidecar.
    on_error : {"raise", "record"}
        A point whose run raises an :class:`rbs_base.errors.RbsHsdError`: stop the sweep
        (the exception propagates), or keep it as a row with NaN metrics and the message
        in an ``error`` column (module docstring).

    Returns
    -------
    pandas.DataFrame
        Columns ``point``, ``run_id``, inputs, metrics, and with ``on_error="record"``
        ``error`` (str, empty where the run succeeded); ordered by ``point``.

    Raises
    ------
    ParameterError
        Bad executor, output suffix, or an output/journal from another sweep.
    SolverError
        A run returned no dict, a non-scalar or NaN metric, or other metric names than the
        rest. Exceptions raised by ``run`` itself propagate unchanged; finished rows are
        kept in the journal.
    """
    files, run_text = _checked_inputs(run, space, executor, out)
    ids = space.run_ids
    done = _resumed_rows(files, run_text, space, resume=resume)
    todo = [(i, space.point(i)) for i, rid in enumerate(ids) if rid not in done]
    metrics_by_index: dict[int, dict] = {i: done[rid] for i, rid in enumerate(ids) if rid in done}
    expected = _metric_names(metrics_by_index)
    with _recording(files, run_text, space, n_todo=len(todo), executor=executor,
                    progress=progress) as (journal, bar):
        if todo:
            tasks = _chunks(todo, int(n_workers or usable_cores()), executor)
            results = run_tasks(run=run, tasks=tasks, executor=executor,
                                scheduler=scheduler, n_workers=n_workers, on_error=on_error)
            expected = _collect(results, space, metrics_by_index, expected, journal=journal,
                                bar=bar)
    df, failed = _sweep_frame(space, metrics_by_index, expected, on_error=on_error)
    if files is not None:
        sidecar = _sweep_sidecar(df, run_text=run_text, space=space, metrics=expected or (),
                                 n_failed=len(failed), executor=executor, units=units,
                                 parameters=parameters)
        write_table(files.out, df, sidecar=sidecar, allow_empty=tuple(expected or ()))
        files.journal.unlink(missing_ok=True)
    return df
