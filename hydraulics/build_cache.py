"""The on-disk cache of built CasADi functions: shared objects compiled from CasADi's C
code, CasADi's serialisation of functions that take long to build in Python, and the
results of long optimisations over them (``.npz``, :func:`store_arrays`).

Folder: ``$XDG_CACHE_HOME/rbs-hsd/casadi`` (``~/.cache`` when unset). Every file is
named by a hash of what it was made from (the generated C and the flags; a plant's
equations, the settings and the builder's source), so a change of any of them is a new
file, never a stale one. Files are written under a temporary name and renamed into
place, and a process building a file holds a lock on it (:func:`building`), so a second
process building the same function waits and loads the first one's file: one build.
:func:`worth_compiling` tiers the compiles of short runs as a ski rental: a function
runs in CasADi's virtual machine until the time its runs have spent there (any process,
:func:`ran_in_vm`), with the time the coming run would spend, reaches the expected time
of its compile, and compiled from then on.

Size: at most ``$RBS_HSD_CACHE_MB`` MB (default :data:`DEFAULT_LIMIT_MB`); after each
new file the least recently used files beyond the limit are removed (a file's use is
its modification time, renewed on every load). A file removed by another process just
before it is loaded is built again.

Compile time: gcc's -O2 grows faster than linearly with the length of CasADi's
straight-line code (the platform's 2.4 MB MPC step: 99 s at -O2, 13 s at -O1, the same
speed when run), so sources above :data:`O2_MAX_BYTES` are compiled at -O1
(docs/performance.md). A build expected to take :data:`NOTICE_S` s or more says what it
builds and about how long on the ``rbs_hsd.build`` logger (stderr when nothing else is
configured; the CLI's ``-q`` silences it); the expectation is this machine's measured
rate, kept in the cache, or a default measured on a 2-core machine.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca

from rbs_base.errors import ParameterError

#: Size limit of the cache folder when ``$RBS_HSD_CACHE_MB`` is unset, MB.
DEFAULT_LIMIT_MB = 1024
LIMIT_ENV = "RBS_HSD_CACHE_MB"
#: A build expected to take this long or longer is announced, s.
NOTICE_S = 5.0
#: C sources up to this size are compiled at -O2, larger ones at -O1, bytes.
O2_MAX_BYTES = 200_000
#: Build rates before this machine has measured its own, on a 2-core x86_64 machine with
#: gcc 12: compiling C, s per MB of source at each level (-O2 over 0.05-0.45 MB sources:
#: 10-13; -O1 over 1.2-2.4 MB: 5-12); building a plant's SX functions in Python, s per
#: unit of :func:`hydraulics.integrator.build_units` (0.4-4 s for 22-35 states).
DEFAULT_RATES = {"-O2": 13.0, "-O1": 10.0, "sx": 0.065}
#: Temporary build folders older than this are a killed process's leftovers, s.
STALE_TMP_S = 3600.0
#: Marks of a function's time in the VM (:func:`worth_compiling`) are forgotten after this, s.
STALE_USED_S = 30 * 86400.0

#: What the project's compiled functions are, by the start of their CasADi name (notices).
WHAT = (("hsd_horizon", "the integrator's horizon piece"),
        ("hsd_interval", "the integrator's output interval"),
        ("hsd_step_sensitivity", "the MPC's prediction step with its sensitivities"),
        ("hsd_step", "the integrator's sample step"),
        ("plant_step", "the closed loop's plant step"),
        ("loop", "the closed loop with its controller"),
        ("optimal_step", "the bound's step with its adjoint"),
        ("optimal", "the bound's cost and gradient"),
        ("mpc_ekf", "the MPC's filter update"),
        ("mpc_qp", "the MPC's QP"),
        ("mpc_rti", "the MPC's sample"),
        ("map", "the outputs over a run"))

log = logging.getLogger("rbs_hsd.build")
_RATES_FILE = "compile_rates.json"


def cache_dir() -> Path:
    """Folder of the cache (``$XDG_CACHE_HOME/rbs-hsd/casadi``)."""
    base = os.environ.get("XDG_CACHE_HOME")
    return (Path(base) if base else Path.home() / ".cache") / "rbs-hsd" / "casadi"


def limit_bytes() -> int:
    """The cache's size limit from ``$RBS_HSD_CACHE_MB`` (MB; 0 keeps only the newest
    file), bytes; ParameterError naming the variable for a value that is not a number >= 0."""
    raw = os.environ.get(LIMIT_ENV)
    if raw is None or not raw.strip():
        return DEFAULT_LIMIT_MB * 1_000_000
    try:
        mb = float(raw)
    except ValueError:
        mb = float("nan")
    if not (mb >= 0 and mb < 1e9):
        raise ParameterError(f"environment variable {LIMIT_ENV} = {raw!r} must be a size in "
                             f"MB, 0 <= value < 1e9 (default {DEFAULT_LIMIT_MB})")
    return int(mb * 1_000_000)


def notice(message: str) -> None:
    """One line on the build logger: to its handlers where logging is configured, else on
    stderr unless the logger is set above INFO (``rbs-hsd -q``)."""
    if log.hasHandlers():
        log.info(message)
    elif log.level <= logging.INFO:
        print(f"rbs-hsd: {message}", file=sys.stderr, flush=True)


@contextlib.contextmanager
def building(path: Path):
    """Hold the build of ``path``: another process that builds the same file meanwhile
    waits here (an advisory lock, released by the OS if this process dies) and then
    finds it built, instead of building it a second time. No lock where ``fcntl`` is
    missing (Windows): both processes build, the rename keeps one file."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    locks = path.parent / "locks"
    try:
        locks.mkdir(parents=True, exist_ok=True)
        f = (locks / f"{path.name}.lock").open("w")
    except OSError:
        yield
        return
    with f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def touch(path: Path) -> None:
    """Mark ``path`` as used now (the least-recently-used order of :func:`prune`)."""
    with contextlib.suppress(OSError):
        os.utime(path)


def prune(limit: int | None = None, *, keep: tuple = ()) -> int:
    """Remove the least recently used files until the cache is within ``limit`` bytes
    (default :func:`limit_bytes`); ``keep`` paths are never removed. Returns the bytes
    removed. Leftover temporary folders of killed builds go too."""
    limit = limit_bytes() if limit is None else int(limit)
    d = cache_dir()
    try:
        entries = list(d.iterdir())
    except OSError:
        return 0
    now = time.time()
    files = []
    for p in entries:
        try:
            st = p.stat()
        except OSError:
            continue
        if p.suffix == ".used":       # a function's time in the VM (no size to count)
            if now - st.st_mtime > STALE_USED_S:
                p.unlink(missing_ok=True)
            continue
        if p.name.startswith("tmp") or p.suffix == ".tmp":
            if now - st.st_mtime > STALE_TMP_S:
                if p.is_dir():
                    shutil.rmtree(p, ignore_errors=True)
                else:
                    p.unlink(missing_ok=True)
            continue
        if p.suffix in (".so", ".casadi", ".npz"):
            files.append((st.st_mtime, st.st_size, p))
    total = sum(size for _, size, _ in files)
    keep = {Path(k) for k in keep}
    removed = 0
    for _, size, p in sorted(files, key=lambda e: e[0]):
        if total <= limit:
            break
        if p in keep:
            continue
        with contextlib.suppress(OSError):
            p.unlink()
            total -= size
            removed += size
    return removed


# -- compiled C ------------------------------------------------------------------------


def compiler() -> str | None:
    """The C compiler: ``$CC``, else gcc, cc or clang on the PATH; None without one."""
    for name in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if name and shutil.which(name):
            return name
    return None


def cflags(n_bytes: int) -> tuple[str, ...]:
    """Optimisation flags for a C source of ``n_bytes`` (module docstring). IEEE
    arithmetic is kept (no -ffast-math)."""
    return ("-O2",) if n_bytes <= O2_MAX_BYTES else ("-O1",)


#: id(fun) -> (fun, shared-object name): what :func:`is_compiled` asks costs a code
#: generation (0.02-0.5 s), so it is asked once per function object (kept alive here).
_NAMES: dict[int, tuple[ca.Function, str, int, str]] = {}


def _source_and_path(fun: ca.Function, *, reverse: bool = False
                     ) -> tuple[str, tuple[str, ...], Path]:
    name = fun.name()
    cg = ca.CodeGenerator(name + ".c", {"with_header": False})
    cg.add(fun)
    if reverse:
        cg.add(fun.reverse(1))  # adj1_<name>: CasADi's external finds it by that name
    src = cg.dump()
    flags = cflags(len(src))
    digest = hashlib.sha1((src + ca.__version__ + " ".join(flags)).encode()).hexdigest()[:20]
    if not reverse:
        _NAMES[id(fun)] = (fun, f"{name}_{digest}.so", len(src), flags[0])
    return src, flags, cache_dir() / f"{name}_{digest}.so"


def _so_path(fun: ca.Function) -> Path:
    """Where ``fun``'s shared object is (or would be), generating its C once per object."""
    hit = _NAMES.get(id(fun))
    if hit is not None and hit[0] is fun:
        return cache_dir() / hit[1]
    return _source_and_path(fun)[2]


def _expected_compile_s(fun: ca.Function) -> float:
    """About how long gcc takes on ``fun``'s C here, s (after :func:`_so_path`)."""
    _, _, nbytes, flag = _NAMES[id(fun)]
    return expected_s(flag, nbytes / 1e6)


def digest(fun: ca.Function) -> str:
    """A name for what ``fun`` computes: the hash of its generated C, the CasADi version
    and the flags (the name its shared object has; generated once per function object)."""
    return _so_path(fun).stem


def store_arrays(path: Path, **arrays) -> None:
    """Save numeric results to ``path`` (``.npz``) atomically, as :func:`store`; a
    failure only costs the next computation."""
    import numpy as np

    def write(tmp: Path) -> None:
        with tmp.open("wb") as f:   # a file object: np.savez would add ".npz" to a name
            np.savez(f, **arrays)

    _write_atomically(path, write)


def load_arrays(path: Path) -> dict | None:
    """The arrays stored at ``path``, or None (absent, removed meanwhile or damaged)."""
    import numpy as np

    try:
        with np.load(path) as z:
            out = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError):
        return None
    touch(path)
    return out


def is_compiled(fun: ca.Function) -> bool:
    """Whether :func:`compiled` would load ``fun`` from the cache (no compiler run)."""
    try:
        return compiler() is not None and _so_path(fun).exists()
    except (OSError, RuntimeError):
        return False


def worth_compiling(fun: ca.Function, steps: int = 0) -> bool:
    """Whether a run of ``steps`` steps that need not compile ``fun`` should: True when its
    compiled form is in the cache, or when the time its runs with this cache (any process)
    have spent in CasADi's virtual machine, plus what this run would spend there (its
    steps at their measured VM time per step), reaches the expected time of its compile;
    else False (the run goes through the VM: the same numbers, no compile to wait for; the
    caller reports its time with :func:`ran_in_vm`).

    A ski rental that looks one run ahead: rent (the VM's slower steps) until the rent
    paid and about to be paid reaches the price of buying (the compile), then buy. A first
    run always goes through the VM (nothing is known of its speed there); a function run
    briefly a few times, as the tests and a first look at a command do, is never
    compiled, and a long run of a function seen before compiles at its start.
    """
    if compiler() is None:
        return False
    try:
        so = _so_path(fun)
        if so.exists():
            return True
        spent = _vm_record(so.with_suffix(".used"))
        if spent is None:
            return False
        seconds, done = spent
        ahead = seconds / done * max(int(steps), 0) if done > 0 else 0.0
        return seconds + ahead >= _expected_compile_s(fun)
    except (OSError, RuntimeError):
        return False


def ran_in_vm(fun: ca.Function, seconds: float, steps: int = 0) -> None:
    """Add a run's ``seconds`` (s) and ``steps`` spent on ``fun`` in CasADi's virtual
    machine to its mark in the cache, for :func:`worth_compiling` (a lost update between
    two processes costs only a later compile)."""
    if compiler() is None or not (seconds >= 0):
        return
    try:
        mark = _so_path(fun).with_suffix(".used")
        old_s, old_n = _vm_record(mark) or (0.0, 0)
        total_s, total_n = old_s + float(seconds), old_n + max(int(steps), 0)
        # a mark counts for no size: nothing to prune after it
        _write_atomically(mark, lambda tmp: tmp.write_text(f"{total_s:.6g} {total_n:d}\n"),
                          prune_after=False)
    except (OSError, RuntimeError):
        pass


def _vm_record(mark: Path) -> tuple[float, int] | None:
    """(VM seconds, steps) in ``mark``; None without a mark. An older cache's mark (empty,
    or seconds alone) reads as what it holds, with 0 steps (no time per step known)."""
    try:
        text = mark.read_text().split()
    except OSError:
        return None
    try:
        seconds = float(text[0]) if text else 0.0
        steps = int(text[1]) if len(text) > 1 else 0
    except ValueError:
        return 0.0, 0
    return seconds, steps


def _rates() -> dict:
    try:
        saved = json.loads((cache_dir() / _RATES_FILE).read_text())
        saved = {k: float(v) for k, v in saved.items() if k in DEFAULT_RATES}
    except (OSError, ValueError, TypeError, AttributeError):
        saved = {}
    return {**DEFAULT_RATES, **saved}


def expected_s(kind: str, units: float) -> float:
    """About how long a build of ``units`` of ``kind`` takes on this machine, s
    (:data:`DEFAULT_RATES`' units)."""
    return _rates()[kind] * units


def learn(kind: str, units: float, seconds: float, what: str = "") -> None:
    """Keep this machine's rate of ``kind`` (a running mean of measured builds); the
    build and its time on the logger at DEBUG."""
    log.debug("%s (%s, %.3g units) took %.2f s", what or "a build", kind, units, seconds)
    if units <= 0 or seconds < 0.5:
        return  # fixed costs dominate short builds
    rates = _rates()
    rates[kind] = 0.5 * rates[kind] + 0.5 * seconds / units
    path = cache_dir() / _RATES_FILE
    tmp = None
    try:
        with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".tmp",
                                         delete=False) as f:
            tmp = Path(f.name)
            json.dump(rates, f)
        tmp.replace(path)
    except OSError:
        if tmp is not None:
            tmp.unlink(missing_ok=True)


def announce(kind: str, units: float, what: str) -> float:
    """Say ``what`` is being built and about how long it takes, if that is
    :data:`NOTICE_S` or more; returns the expected seconds."""
    expect = expected_s(kind, units)
    if expect >= NOTICE_S:
        notice(f"{what}: about {expect:.0f} s, once per cache ({cache_dir()})")
    return expect


def compiled(fun: ca.Function, *, reverse: bool = False) -> ca.Function:
    """``fun`` compiled to C and loaded as a CasADi external, or ``fun`` itself when
    there is no compiler or the compile fails (CasADi's virtual machine: the same
    results, slower).

    With ``reverse`` the shared object also holds ``fun``'s reverse derivative (one
    adjoint direction), so that symbolic functions built around the external (a
    ``mapaccum`` of any length and its gradient) evaluate in compiled code without a
    compile of their own.

    The shared object is kept in the cache under a hash of the generated C source and the
    flags, written atomically (parallel processes may compile the same function).
    """
    cc = compiler()
    if cc is None:
        return fun
    limit = limit_bytes()  # a bad size limit is refused before any work
    try:
        name = fun.name()
        src, flags, so = _source_and_path(fun, reverse=reverse)
        loaded = _load_external(name, so)
        if loaded is not None:
            return loaded
        d = so.parent
        d.mkdir(parents=True, exist_ok=True)
        with building(so):
            loaded = _load_external(name, so)   # built by another process meanwhile
            if loaded is not None:
                return loaded
            _compile(cc, src, flags, name, so)
        prune(limit, keep=(so,))
        return ca.external(name, str(so))
    except (OSError, subprocess.SubprocessError, RuntimeError):
        return fun


def _load_external(name: str, so: Path) -> ca.Function | None:
    if not so.exists():
        return None
    touch(so)
    try:
        return ca.external(name, str(so))
    except RuntimeError:
        return None  # removed or damaged meanwhile: compile it again


def _compile(cc: str, src: str, flags: tuple, name: str, so: Path) -> None:
    """gcc on ``src`` into ``so`` (written atomically), announced when it takes long."""
    what = next((w for prefix, w in WHAT if name.startswith(prefix)), "a function")
    what = f"compiling {what} ({name}, {len(src) / 1e6:.1f} MB of C at {flags[0]})"
    announce(flags[0], len(src) / 1e6, what)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=so.parent) as tmp:
        c_file = Path(tmp) / f"{name}.c"
        c_file.write_text(src)
        out = Path(tmp) / "f.so"
        subprocess.run([cc, *flags, "-fPIC", "-shared", str(c_file), "-o", str(out), "-lm"],
                       check=True, capture_output=True, timeout=900)
        out.replace(so)
    learn(flags[0], len(src) / 1e6, time.perf_counter() - t0, what)


# -- serialised functions --------------------------------------------------------------


def stored_path(text: str, *, prefix: str) -> Path:
    """Where the function made from ``text`` (everything it depends on) is kept."""
    return cache_dir() / f"{prefix}_{hashlib.sha1(text.encode()).hexdigest()[:20]}.casadi"


def load(path: Path) -> ca.Function | None:
    """The function stored at ``path``, or None (absent, removed meanwhile or damaged)."""
    if not path.exists():
        return None
    try:
        fun = ca.Function.load(str(path))
    except RuntimeError:
        return None
    touch(path)
    return fun


def store(fun: ca.Function, path: Path) -> None:
    """Save ``fun`` to ``path`` atomically; a failure only costs the next build."""
    _write_atomically(path, lambda tmp: fun.save(str(tmp)))


def _write_atomically(path: Path, write, *, prune_after: bool = True) -> None:
    """``write(tmp)`` into a temporary file beside ``path``, renamed into place, then (with
    ``prune_after``) the cache pruned to its limit (``path`` kept); a failure (OSError,
    CasADi's RuntimeError) leaves no file and only costs the next computation."""
    limit = limit_bytes() if prune_after else None
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as f:
            tmp = Path(f.name)
        write(tmp)
        tmp.replace(path)
    except (OSError, RuntimeError):
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        return
    if prune_after:
        prune(limit, keep=(path,))


__all__ = ["DEFAULT_LIMIT_MB", "DEFAULT_RATES", "LIMIT_ENV", "NOTICE_S", "O2_MAX_BYTES",
           "announce", "building", "cache_dir", "cflags", "compiled", "compiler", "digest",
           "expected_s", "is_compiled", "learn", "limit_bytes", "load", "load_arrays", "notice",
           "prune", "ran_in_vm", "store", "store_arrays", "stored_path", "touch",
           "worth_compiling"]
