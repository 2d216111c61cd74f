"""Ctrl-C on the command line: always "interrupted", exit 130, the previous output kept.

Python turns SIGINT into a KeyboardInterrupt wherever the interpreter is, and a library
may swallow it: CasADi's C++ evaluation reports it as a RuntimeError (or a SystemError
"returned a result with an exception set"), which a solver's step-failure fallback then
takes for a failed step and the run goes on. The handler installed here also records
the interrupt, so that the command line answers it even when the exception was lost,
and :func:`check` stops a file from replacing its previous version after one.
"""

from __future__ import annotations

import signal
import threading

_STATE = {"interrupted": False}


def _handler(signum, frame):
    _STATE["interrupted"] = True
    raise KeyboardInterrupt


def install() -> None:
    """Record every SIGINT from now on (a no-op off the main thread, or when SIGINT is
    ignored, as in a background job); clears an earlier record."""
    _STATE["interrupted"] = False
    if threading.current_thread() is not threading.main_thread():
        return
    current = signal.getsignal(signal.SIGINT)
    if current is signal.default_int_handler or current is _handler:
        signal.signal(signal.SIGINT, _handler)


def interrupted() -> bool:
    """True when SIGINT arrived since :func:`install`."""
    return _STATE["interrupted"]


def check() -> None:
    """Raise KeyboardInterrupt if SIGINT arrived since :func:`install`, even if the
    exception it raised was swallowed on the way."""
    if _STATE["interrupted"]:
        raise KeyboardInterrupt


__all__ = ["check", "install", "interrupted"]
