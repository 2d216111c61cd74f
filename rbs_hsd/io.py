"""CSV files with JSON sidecars.

Every file the project writes gets a sidecar ``<name>.json`` (so ``L.csv`` ->
``L.csv.json``) recording the units of each column, the package version, the git
commit when run from a checkout, and every parameter used, so a run can be repeated.
CSV floats are written in their shortest round-trip form (``0.511``, not
``0.51100000000000001``; Python's ``repr``), negative zero as ``0``.

Writes are atomic: the data go to a temporary file in the same folder that is renamed
into place only when complete, so a failing run leaves no partial output.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import glob
import json
import math
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rbs_base.errors import InputFileError
from rbs_hsd import __version__, interrupt

FLOAT_FORMAT = None
"""pandas ``float_format`` of every CSV: None is the shortest round-trip repr."""


def _plain_zero(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with -0.0 written as 0.0 (adding +0.0 turns -0.0 into +0.0, IEEE 754)."""
    floats = frame.select_dtypes(include="floating").columns
    if len(floats) == 0:
        return frame
    out = frame.copy()
    out[floats] = out[floats] + 0.0
    return out


def check_paths(*, output: str | os.PathLike | None, inputs: Mapping[str, Any],
                output_flag: str = "-o") -> None:
    """Refuse an output or input path a command cannot use, before any work.

    Parameters
    ----------
    output : path-like or None
        The file the command will write.
    inputs : mapping
        Flag -> path of each input file given (None values are skipped).
    output_flag : str
        How the output is named in messages.

    Raises
    ------
    InputFileError
        An input that is a folder; an output that is a folder or another non-regular file
        (a device, a pipe), that is one of the inputs or an input's sidecar (the same file
        by any path), whose own sidecar is an input, an input's sidecar or not a regular
        file, or whose folder cannot be written.
    """
    given = {flag: Path(p) for flag, p in inputs.items() if p is not None}
    for flag, p in given.items():
        if p.is_dir():
            raise InputFileError(f"{flag} {p}: is a folder, not a file")
    if output is None:
        return
    out = Path(output)
    if out.is_dir():
        raise InputFileError(f"{output_flag} {out}: is a folder; give a file name")
    if out.exists() and not out.is_file():
        raise InputFileError(f"{output_flag} {out}: exists and is not a regular file (a device "
                             "or a pipe); give a file name")
    side = sidecar_path(out)
    if side.is_dir() or (side.exists() and not side.is_file()):
        raise InputFileError(f"{output_flag} {out}: its sidecar {side} exists and is not a "
                             "regular file")

    def _same(a: Path, b: Path) -> bool:
        return (a.exists() and b.exists() and a.samefile(b)) or a.resolve() == b.resolve()

    for flag, p in given.items():
        if _same(out, p):
            raise InputFileError(f"{output_flag} {out}: is the input {flag} {p}; "
                                 "write the result to another file")
        for written in (out, side):
            if _same(written, sidecar_path(p)) or _same(side, p):
                raise InputFileError(f"{output_flag} {out}: it or its sidecar {side} is the "
                                     f"input {flag} {p} or its sidecar; write the result to "
                                     "another file")
    folder = out.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        raise InputFileError(f"{output_flag} {out}: cannot write in {folder}")


def sidecar_path(path: str | os.PathLike) -> Path:
    """Path of the JSON sidecar that belongs to ``path`` (``X.csv`` -> ``X.csv.json``)."""
    p = Path(path)
    return p.with_name(p.name + ".json")


def git_commit() -> str | None:
    """The git commit of the source tree this package runs from, or None."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    sha = out.stdout.strip()
    dirty = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=no"],
        cwd=here, capture_output=True, text=True, timeout=5,
    )
    return sha + ("-dirty" if dirty.returncode == 0 and dirty.stdout.strip() else "")


def to_jsonable(obj: Any) -> Any:
    """Convert dataclasses, NumPy values, paths and mappings to plain JSON types.

    JSON has no non-finite numbers: NaN (a value that does not apply or is undefined, e.g.
    the placement error of a case without placements) becomes null, an infinity the
    string "inf" or "-inf".
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None if math.isnan(f) else str(f)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, (str, int, bool)):
        return obj
    return repr(obj)


def content_hash(obj: Any) -> str:
    """A short SHA-256 of ``obj``'s JSON form (keys sorted): what identifies a parameter set
    or a platform file in the sidecar of a result made from it."""
    import hashlib

    text = json.dumps(to_jsonable(obj), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def make_sidecar(
    *, kind: str, units: Mapping[str, str], parameters: Mapping[str, Any] | None = None,
    **extra: Any,
) -> dict:
    """Build the sidecar dictionary.

    Parameters
    ----------
    kind : str
        What the file holds (``"trajectory"``, ``"basewrench"``, ``"legloads"``,
        ``"profile"``, ``"frequency"``, ``"simulation"``, ``"lqg_run"``, ``"compare"`` ...);
        ``rbs-hsd plot`` uses it to pick a plot.
    units : mapping
        Column name -> unit string (SI).
    parameters : mapping, optional
        Every parameter used to make the file (dataclasses are expanded).
    **extra
        Further top-level entries (e.g. ``robot``, ``platform``, ``derived``).
    """
    side = {
        "kind": kind,
        "units": dict(units),
        "package": "rbs-hsd",
        "version": __version__,
        "git_commit": git_commit(),
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "parameters": to_jsonable(parameters or {}),
    }
    side.update({k: to_jsonable(v) for k, v in extra.items()})
    return side


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _remove_stale_temporaries(path: Path) -> None:
    """Remove the temporaries of ``path`` (``.NAME.PID.tmp.*``) that a process no longer
    running left behind (killed while writing); a running writer's are kept."""
    for old in path.parent.glob(f".{glob.escape(path.name)}.*.tmp.*"):
        pid = old.name[len(path.name) + 2:].split(".", 1)[0]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            old.unlink(missing_ok=True)
        except PermissionError:   # another user's live process
            continue


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str = ""):
    """A temporary path in ``path``'s folder that replaces ``path`` when the block completes.

    Missing folders are created. On success the file gets the mode a plain ``open()``
    would give and is renamed into place (atomic on one file system); on any exception
    (KeyboardInterrupt included) it is removed and ``path`` is left as it was.

    Parameters
    ----------
    path : path-like
        The file to write.
    suffix : str
        Suffix of the temporary name (writers that pick a format from it, e.g. ``.png``).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_temporaries(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.tmp.", suffix=suffix,
                                dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        interrupt.check()    # a Ctrl-C a library swallowed: keep the previous file
        # mkstemp creates the file 0600; give it the mode a plain open() would.
        tmp.chmod(0o666 & ~_umask())
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_text_file(path: str | os.PathLike):
    """A text handle whose contents replace ``path`` only when the block completes
    (:func:`atomic_path`)."""
    with atomic_path(path) as tmp, tmp.open("w", newline="") as fh:
        yield fh


@contextlib.contextmanager
def staging_folder(out: str | os.PathLike, *, prefix: str):
    """A fresh folder inside ``out`` for a run's files, removed when the block ends.

    ``out`` is created if needed (and removed again if the run leaves it empty). A run
    interrupted earlier (even by SIGKILL) left a
    staging folder and maybe a commit record (:func:`replace_files`): a recorded commit
    is completed first (its files moved into ``out``), then every leftover folder with
    ``prefix`` is removed.

    Parameters
    ----------
    out : path-like
        The output folder.
    prefix : str
        Name prefix of the staging folders of this kind of run (e.g. ``.rbs-hsd-demo-``).
    """
    out = Path(out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    for record in sorted(out.glob(prefix + "*.commit")):
        _finish_commit(out, record)
    for old in out.glob(prefix + "*"):
        if old.is_dir():
            shutil.rmtree(old, ignore_errors=True)
    stage = Path(tempfile.mkdtemp(prefix=prefix, dir=out))
    try:
        yield stage
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        if created and not any(out.iterdir()):   # a run that failed leaves no empty folder
            out.rmdir()


def _finish_commit(out: Path, record: Path) -> None:
    stage = out / json.loads(record.read_text())["stage"]
    if stage.is_dir():
        for f in stage.iterdir():
            f.replace(out / f.name)
    record.unlink(missing_ok=True)


def replace_files(stage: Path, out: Path, files) -> list[Path]:
    """Move every file of ``stage`` into ``out`` as one commit; the new paths of ``files``.

    A commit record is written (atomically) before the first move and removed after the
    last; a run killed in between leaves the record, and the next
    :func:`staging_folder` on ``out`` completes the moves before anything else. Renames
    within one file system: no file is ever half-written in ``out``.
    """
    stage, out = Path(stage), Path(out)
    record = out / f"{stage.name}.commit"
    _atomic_write_text(record, json.dumps({"stage": stage.name}))
    _finish_commit(out, record)
    return [out / Path(f).relative_to(stage) for f in files]


def _atomic_write_text(path: Path, text: str) -> None:
    with atomic_text_file(path) as fh:
        fh.write(text)


def write_csv(
    path: str | os.PathLike, frame: pd.DataFrame, *, sidecar: Mapping[str, Any],
    allow_empty: tuple[str, ...] | list[str] = (),
) -> Path:
    """Write ``frame`` to ``path`` in round-trip precision, plus its JSON sidecar.

    Both files are written atomically; the CSV first, then the sidecar.
    NaN in a numeric column is refused (a NaN in a result is a bug, not a value; text
    columns may hold empty values) except in the columns
    named in ``allow_empty``, where it means "not applicable" and is written as an
    empty field (e.g. ``u_V`` of a run without a fixed valve command).
    Values are written as given: the caller converts to the units the sidecar states.

    Parameters
    ----------
    path : str or os.PathLike
        Output CSV; missing parent directories are created. The sidecar goes to
        ``<path>.json``.
    frame : pandas.DataFrame
        The table, one column per quantity (SI unless the sidecar says otherwise);
        the index is not written.
    sidecar : Mapping
        Sidecar document, usually from :func:`make_sidecar` (kind, units per
        column, parameters); converted with :func:`to_jsonable`.
    allow_empty : sequence of str
        Numeric columns in which NaN is allowed and written as an empty field.

    Returns
    -------
    pathlib.Path
        The CSV path.

    Raises
    ------
    ValueError
        NaN in a numeric column not listed in ``allow_empty`` (nothing is written).
    OSError
        The file cannot be written.
    """
    path = Path(path)
    numeric = frame.select_dtypes(include="number")
    nan_cols = numeric.columns[numeric.isna().any()].tolist()
    bad = [c for c in nan_cols if c not in set(allow_empty)]
    if bad:
        raise ValueError(f"refusing to write NaN values to {path} (columns {bad})")
    text = _plain_zero(frame).to_csv(index=False, float_format=FLOAT_FORMAT,
                                     lineterminator="\n")
    _atomic_write_text(path, text)
    _atomic_write_text(sidecar_path(path), json.dumps(to_jsonable(sidecar), indent=2) + "\n")
    return path


def write_csv_chunks(
    path: str | os.PathLike, frames: Iterable[pd.DataFrame], *,
    sidecar: Mapping[str, Any] | Callable[[], Mapping[str, Any]],
) -> Path:
    """Write a CSV from an iterable of tables, chunk by chunk, plus its JSON sidecar.

    Same format as :func:`write_csv` (round-trip floats, header from the first table),
    but only one chunk is held in memory, so files of any length can be written. The
    data go to a temporary file in the target folder, renamed into place only after the
    last chunk: if the iterable raises, no output file (and no sidecar) is left.

    Parameters
    ----------
    path : path-like
        Output CSV.
    frames : iterable of DataFrame
        Consecutive chunks of rows, all with the same columns (at least one chunk).
    sidecar : mapping or callable
        The sidecar, or a function returning it called after the last chunk (so it can
        record what was learnt while writing, e.g. the number of rows).

    Returns
    -------
    Path
        The CSV path.
    """
    path = Path(path)
    with atomic_text_file(path) as fh:
        columns = None
        for frame in frames:
            if columns is None:
                columns = list(frame.columns)
            elif list(frame.columns) != columns:
                raise ValueError(f"{path}: chunk columns {list(frame.columns)} differ "
                                 f"from the first chunk's {columns}")
            if frame.select_dtypes(include="number").isna().any().any():
                bad = frame.columns[frame.isna().any()].tolist()
                raise ValueError(f"refusing to write NaN values to {path} (columns {bad})")
            _plain_zero(frame).to_csv(fh, index=False, header=fh.tell() == 0,
                                      float_format=FLOAT_FORMAT, lineterminator="\n")
        if columns is None:
            raise ValueError(f"{path}: no data to write (no chunks)")
        side = sidecar() if callable(sidecar) else sidecar
    _atomic_write_text(sidecar_path(path), json.dumps(to_jsonable(side), indent=2) + "\n")
    return path


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Write a JSON document atomically (indented, trailing newline).

    Parameters
    ----------
    path : str or os.PathLike
        Output file; missing parent directories are created.
    obj : Any
        Document; dataclasses, NumPy values, paths and mappings are converted with
        :func:`to_jsonable`.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    _atomic_write_text(path, json.dumps(to_jsonable(obj), indent=2) + "\n")
    return path


def read_sidecar(path: str | os.PathLike) -> dict | None:
    """The sidecar of ``path`` as a dict, or None when there is none."""
    sp = sidecar_path(path)
    if not sp.exists():
        return None
    try:
        return json.loads(sp.read_text())
    except json.JSONDecodeError as exc:
        raise InputFileError(f"{sp}: sidecar is not valid JSON ({exc})") from exc


def check_unique_columns(path: str | os.PathLike) -> None:
    """Refuse a CSV whose header names a column twice (pandas would read the second as
    ``F.1`` and every reader would take the first silently).

    Raises
    ------
    InputFileError
        Naming the file and the repeated column.
    """
    import csv
    from collections import Counter

    try:
        with Path(path).open(newline="", encoding="utf-8") as fh:
            header = next(csv.reader(fh), [])
    except (OSError, UnicodeDecodeError, csv.Error):
        return      # the reader that follows names what is wrong with the file
    counts = Counter(name.strip() for name in header)
    twice = [name for name, n in counts.items() if n > 1]
    if twice:
        raise InputFileError(f"{path}: column {twice[0]!r} appears {counts[twice[0]]} times "
                             "(each column name must be unique)")


def read_csv_checked(
    path: str | os.PathLike, *, required: list[str] | tuple[str, ...] = (),
    time_column: str | None = "t", allow_empty: tuple[str, ...] = (),
) -> pd.DataFrame:
    """Read a numeric CSV and check it: file exists, required columns, no NaN,
    strictly increasing time.

    Values are returned as stored, without unit conversion (the project's files are
    SI, time in s).

    Parameters
    ----------
    path : str or os.PathLike
        CSV file to read.
    required : sequence of str
        Columns that must be present.
    time_column : str or None
        Column that must be strictly increasing when present (default ``"t"``, s);
        None skips the check.
    allow_empty : tuple of str
        Columns that may hold empty (NaN) cells: "not applicable" (the accumulator
        pressure of a leg without damper, an estimate a controller does not make).

    Returns
    -------
    pandas.DataFrame
        The table, all columns numeric and finite, at least one row.

    Raises
    ------
    InputFileError
        Missing or unreadable file, a column named twice, missing required column, no
        data rows, a non-numeric, NaN/empty or infinite value, or a time column that is
        not strictly increasing (message names file, column and row).
    """
    path = Path(path)
    if not path.exists():
        raise InputFileError(f"{path}: file not found")
    check_unique_columns(path)
    try:
        df = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: not a readable CSV ({exc})") from exc
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise InputFileError(f"{path}: missing column(s) {', '.join(missing)}")
    if len(df) == 0:
        raise InputFileError(f"{path}: no data rows")
    nonnum = [c for c in df.columns if not pd.api.types.is_numeric_dtype(df[c])]
    if nonnum:
        raise InputFileError(f"{path}: non-numeric values in column(s) {', '.join(nonnum)}")
    strict = df[[c for c in df.columns if c not in allow_empty]]
    if strict.isna().any().any():
        cols = strict.columns[strict.isna().any()].tolist()
        row = int(np.argmax(strict.isna().any(axis=1).to_numpy()))
        raise InputFileError(f"{path}: NaN or empty value in column(s) {', '.join(map(str, cols))} "
                             f"(first at data row {row + 1})")
    if not np.isfinite(strict.to_numpy(dtype=float)).all():
        raise InputFileError(f"{path}: infinite value")
    if time_column is not None and time_column in df.columns and len(df) > 1:
        dt = np.diff(df[time_column].to_numpy(dtype=float))
        if (dt <= 0).any():
            i = int(np.argmax(dt <= 0))
            raise InputFileError(
                f"{path}: time column '{time_column}' is not strictly increasing "
                f"(row {i + 2}: {float(df[time_column].iloc[i + 1])!r} after {float(df[time_column].iloc[i])!r})"
            )
    return df
