"""The machine's resources a command must fit in: available memory.

A request whose memory estimate exceeds what the machine has free is refused before any
work, with the estimate in the message, instead of growing until the kernel kills it.
"""

from __future__ import annotations

import os
from pathlib import Path

from rbs_base.errors import ParameterError


def available_memory() -> int | None:
    """Memory available to a new allocation, bytes (MemAvailable), or None if unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(estimate_bytes: float, *, what: str) -> None:
    """Refuse a request whose memory estimate exceeds the available memory.

    Parameters
    ----------
    estimate_bytes : float
        Estimated peak memory of the request, bytes.
    what : str
        The request, as the user wrote it (named in the message).

    Raises
    ------
    ParameterError
        The estimate is above the available memory.
    """
    free = available_memory()
    if free is not None and estimate_bytes > free:
        raise ParameterError(f"{what} needs about {estimate_bytes / 2**30:.3g} GiB, more than "
                             f"the {free / 2**30:.3g} GiB this machine has available")


__all__ = ["available_memory", "check_memory"]
