"""Independent jobs on the machine's cores, in order: :func:`map_jobs`.

The comparison studies (one scenario or case per job) run in forked worker processes
(``fork``: the compiled CasADi functions already loaded are shared) or, with one worker,
in this process; a tqdm bar counts finished jobs. A Ctrl-C stops the workers at once
(they ignore SIGINT themselves, so that none prints a traceback of its own, and are
terminated), instead of waiting for the jobs they are running.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed


def map_jobs(fn: Callable, jobs: Sequence, *, workers: int | None = None, desc: str = "jobs",
             unit: str = "job", progress: bool = True) -> list:
    """``[fn(j) for j in jobs]``, on up to ``workers`` processes (default min(2, cores)).

    Parameters
    ----------
    fn : callable
        A module-level function (picklable by name) of one job.
    jobs : sequence
    workers : int, optional
        Processes; 1 (or one job) runs here.
    desc, unit : str
        The progress bar's text.
    progress : bool
        Show the bar.

    Returns
    -------
    list
        The results in the order of ``jobs``.
    """
    from tqdm import tqdm

    n = min(len(jobs), workers if workers is not None else min(2, os.cpu_count() or 1))
    out: dict[int, object] = {}
    bar = tqdm(total=len(jobs), desc=desc, unit=unit, disable=not progress)
    try:
        if n <= 1:
            for i, j in enumerate(jobs):
                out[i] = fn(j)
                bar.update()
        else:
            with ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("fork"),
                                     initializer=_ignore_sigint) as ex:
                try:
                    futs = {ex.submit(fn, j): i for i, j in enumerate(jobs)}
                    for f in as_completed(futs):
                        out[futs[f]] = f.result()
                        bar.update()
                except BaseException:
                    _stop(ex)
                    raise
    finally:
        bar.close()
    return [out[i] for i in range(len(jobs))]


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop(ex: ProcessPoolExecutor) -> None:
    """Terminate the running jobs' processes and cancel the queued jobs (the processes
    first: shutdown forgets them)."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    for proc in procs:
        proc.terminate()
    ex.shutdown(wait=False, cancel_futures=True)


__all__ = ["map_jobs"]
