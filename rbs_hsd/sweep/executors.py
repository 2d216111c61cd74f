"""Executors: where the points of a sweep run.

All three share one contract, so the engine (and its rows) cannot tell them apart:
:func:`run_tasks` takes a run function and a list of *tasks* (a task is a chunk of
``(point_index, point)`` pairs) and yields, as each task finishes, the list of
``(point_index, metrics)`` it produced. Completion order is the executor's business;
the engine re-orders rows by point index.

- ``"serial"``: in this process, one point per task, in order.
- ``"processes"``: :class:`concurrent.futures.ProcessPoolExecutor` on this machine, all
  usable cores by default. Workers start with ``forkserver`` (``spawn`` where there is
  no forkserver), never ``fork``: forking a process that holds threads (tqdm, Dask,
  BLAS) can deadlock. The run function must therefore be picklable: a top-level
  function or a :func:`functools.partial` of one.
- ``"dask"``: Dask distributed. With ``scheduler`` (an address such as
  ``"tcp://10.0.0.5:8786"``, or a ``distributed.Client``) the sweep runs on that
  existing cluster, whose workers must be able to import the run function's module;
  without it, a private ``LocalCluster`` (one thread per worker process) is started and
  closed again. Needs the optional extra ``rbs-hsd[dask]``.

A point that raises stops the sweep (``on_error="raise"``): the exception propagates
(with a note naming the point), tasks not yet started are cancelled, and the rows
finished before stay in the engine's journal for a resume. With ``on_error="record"`` a
point whose run raises one of the project's errors (:class:`rbs_base.errors.RbsHsdError`:
a design that cannot be made, a solver failure, cavitation, a limit) yields
``{ERROR_KEY: "ErrorClass: message"}`` instead of metrics, in the worker, so every
executor records the same text; other exceptions (bugs) still propagate.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import pickle
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from rbs_base.errors import ParameterError, RbsHsdError

EXECUTORS = ("serial", "processes", "dask")
ON_ERROR = ("raise", "record")
ERROR_KEY = "error"
"""Key of a failed point's result, and the column holding the failure in the table."""

Task = Sequence[tuple[int, dict]]
TaskResult = list[tuple[int, dict]]


def usable_cores() -> int:
    """Number of CPUs this process may run on (affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return os.cpu_count() or 1


def physical_cores() -> int:
    """Number of physical cores, from /proc/cpuinfo (physical id, core id) pairs.

    Falls back to :func:`os.cpu_count` where /proc/cpuinfo is missing or has no core ids
    (psutil is not a dependency).
    """
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return os.cpu_count() or 1
    cores = set()
    phys = core = None
    for line in text.splitlines() + [""]:
        if not line.strip():
            if core is not None:
                cores.add((phys, core))
            phys = core = None
            continue
        key, _, val = line.partition(":")
        key = key.strip()
        if key == "physical id":
            phys = val.strip()
        elif key == "core id":
            core = val.strip()
    return len(cores) or (os.cpu_count() or 1)


def run_task(run: Callable[[dict], dict], task: Task, on_error: str = "raise") -> TaskResult:
    """Run every point of one task; top-level so process and Dask workers can unpickle it.

    Parameters
    ----------
    run : callable
        ``run(point) -> metrics``.
    task : sequence of (int, dict)
        ``(point_index, point)`` pairs.
    on_error : {"raise", "record"}
        What a point whose run raises an :class:`RbsHsdError` gives (module docstring).

    Returns
    -------
    list of (int, dict)
        ``(point_index, metrics)`` in task order; a recorded failure is
        ``{ERROR_KEY: "ErrorClass: message"}``.
    """
    out = []
    for index, point in task:
        try:
            metrics = run(dict(point))
        except RbsHsdError as exc:
            if on_error != "record":
                if hasattr(exc, "add_note"):
                    exc.add_note(f"raised by sweep point {index}: {point}")
                raise
            metrics = {ERROR_KEY: f"{type(exc).__name__}: {exc}"}
        except Exception as exc:
            if hasattr(exc, "add_note"):
                exc.add_note(f"raised by sweep point {index}: {point}")
            raise
        out.append((index, metrics))
    return out


def check_picklable(run: Callable) -> None:
    """Raise TypeError (with the fix) if ``run`` cannot be sent to worker processes."""
    try:
        pickle.dumps(run)
    except Exception as exc:
        raise TypeError(
            f"the run function {run!r} cannot be pickled ({exc}); process and Dask "
            "executors need a top-level function or a functools.partial of one "
            "(no lambdas, closures or local functions)"
        ) from exc


def _mp_context():
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def _serial(run: Callable, tasks: Sequence[Task], on_error: str) -> Iterator[TaskResult]:
    for task in tasks:
        yield run_task(run, task, on_error)


def _processes(run: Callable, tasks: Sequence[Task], n_workers: int, on_error: str
               ) -> Iterator[TaskResult]:
    check_picklable(run)
    pool = ProcessPoolExecutor(max_workers=n_workers, mp_context=_mp_context())
    try:
        pending = {pool.submit(run_task, run, t, on_error) for t in tasks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _import_distributed():
    try:
        import distributed
    except ImportError as exc:  # pragma: no cover - the dev environment has it
        raise ParameterError(
            "executor 'dask' needs Dask distributed: pip install 'rbs-hsd[dask]'"
        ) from exc
    return distributed


def _dask(run: Callable, tasks: Sequence[Task], scheduler: Any, n_workers: int | None,
          on_error: str) -> Iterator[TaskResult]:
    check_picklable(run)
    distributed = _import_distributed()
    cluster = None
    own_client = True
    if isinstance(scheduler, distributed.Client):
        client, own_client = scheduler, False
    elif scheduler is None:
        # The worker processes start with SIGINT ignored (an ignored signal stays ignored
        # across fork and exec, and Python then installs no KeyboardInterrupt handler):
        # Ctrl-C reaches the whole foreground process group, and only this process should
        # answer it (it cancels the futures and closes the cluster), not every worker
        # with a traceback of its own.
        # The private cluster logs errors only: a cancelled task (Ctrl-C, a failing row
        # with on_error="raise") is not news to the user, who sees the sweep's own message.
        with _sigint_ignored(), _env(DASK_LOGGING__DISTRIBUTED="error"):
            cluster = distributed.LocalCluster(
                n_workers=n_workers or usable_cores(), threads_per_worker=1, processes=True,
                dashboard_address=None,
            )
        client = distributed.Client(cluster)
    else:
        try:
            client = distributed.Client(str(scheduler), timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ParameterError(
                f"cannot reach the Dask scheduler at {scheduler!r} ({exc}); give its address "
                "as tcp://HOST:PORT"
            ) from exc
    try:
        # pure=False: a task is a side-effect-free computation, but two sweeps of the same
        # points must really run, not share a cached key on a long-lived cluster.
        futures = client.map(run_task, [run] * len(tasks), list(tasks),
                             [on_error] * len(tasks), pure=False)
        try:
            for fut in distributed.as_completed(futures):
                yield fut.result()
        finally:
            client.cancel(futures)
    except KeyboardInterrupt:
        # closing a cluster in the middle of tasks makes distributed log each worker's
        # shutdown; the user asked to stop, so the one line "interrupted" is the answer
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        raise
    finally:
        if own_client:
            client.close()
        if cluster is not None:
            cluster.close()


@contextlib.contextmanager
def _env(**values):
    """Environment variables set while the block runs (inherited by started processes)."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored in this process while the block runs (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def run_tasks(
    *, run: Callable[[dict], dict], tasks: Sequence[Task], executor: str = "serial",
    scheduler: Any = None, n_workers: int | None = None, on_error: str = "raise",
) -> Iterator[TaskResult]:
    """Run tasks on an executor; yield each task's results as it finishes.

    Parameters
    ----------
    run : callable
        ``run(point: dict) -> dict`` of metrics; picklable for "processes" and "dask".
    tasks : sequence of tasks
        Each a sequence of ``(point_index, point)``.
    executor : {"serial", "processes", "dask"}
        Where to run (module docstring).
    scheduler : str or distributed.Client, optional
        Dask scheduler address or client ("dask" only).
    n_workers : int, optional
        Worker processes ("processes", and a private Dask cluster); default: all usable
        cores.
    on_error : {"raise", "record"}
        A point whose run raises an :class:`RbsHsdError`: stop the sweep, or yield
        ``{ERROR_KEY: message}`` for it and go on (module docstring).

    Yields
    ------
    list of (int, dict)
        ``(point_index, metrics)`` of one task.
    """
    if executor not in EXECUTORS:
        raise ParameterError(f"unknown executor {executor!r}; choose one of {', '.join(EXECUTORS)}")
    if n_workers is not None and (isinstance(n_workers, bool) or int(n_workers) != n_workers
                                  or n_workers < 1):
        raise ParameterError(f"n_workers must be an integer >= 1, got {n_workers!r}")
    if scheduler is not None and executor != "dask":
        raise ParameterError(f"a scheduler address is only used by executor 'dask', not {executor!r}")
    if on_error not in ON_ERROR:
        raise ParameterError(f"on_error must be one of {', '.join(ON_ERROR)}, got {on_error!r}")
    if executor == "serial":
        return _serial(run, tasks, on_error)
    if executor == "processes":
        return _processes(run, tasks, int(n_workers or usable_cores()), on_error)
    return _dask(run, tasks, scheduler, n_workers, on_error)
