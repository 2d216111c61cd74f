"""The on-disk cache of built functions: the size limit and its least-recently-used pruning,
the compile flags by size, two processes building one function, the build notices."""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import subprocess
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from hydraulics import build_cache as bc
from rbs_base.errors import ParameterError
from rbs_hsd.cli import main


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv(bc.LIMIT_ENV, raising=False)
    d = bc.cache_dir()
    d.mkdir(parents=True)
    return d


def _file(d: Path, name: str, size: int, age_s: float) -> Path:
    p = d / name
    p.write_bytes(b"x" * size)
    t = time.time() - age_s
    os.utime(p, (t, t))
    return p


def _function(k: float = 2.0) -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function("bc_test", [x], [ca.sin(x) * k + x**2])


def test_limit_from_the_environment(cache, monkeypatch):
    assert bc.limit_bytes() == bc.DEFAULT_LIMIT_MB * 1_000_000
    monkeypatch.setenv(bc.LIMIT_ENV, "2.5")
    assert bc.limit_bytes() == 2_500_000
    monkeypatch.setenv(bc.LIMIT_ENV, "0")
    assert bc.limit_bytes() == 0
    for bad in ("abc", "-1", "nan", "inf", "1e300"):
        monkeypatch.setenv(bc.LIMIT_ENV, bad)
        with pytest.raises(ParameterError, match=f"{bc.LIMIT_ENV} = '{bad}' must be a size in MB"):
            bc.limit_bytes()


def test_prune_removes_the_least_recently_used_beyond_the_limit(cache):
    old = _file(cache, "a_old.so", 400, age_s=300)
    mid = _file(cache, "b_mid.casadi", 400, age_s=200)
    new = _file(cache, "c_new.so", 400, age_s=100)
    other = _file(cache, "compile_rates.json", 10_000, age_s=1000)   # not a built function
    assert bc.prune(limit=1000) == 400
    assert not old.exists() and mid.exists() and new.exists() and other.exists()
    # a file loaded again is recent again: the other one goes first
    bc.touch(mid)
    assert bc.prune(limit=500) == 400
    assert mid.exists() and not new.exists()
    # kept paths survive any limit
    assert bc.prune(limit=0, keep=(mid,)) == 0 and mid.exists()
    assert bc.prune(limit=0) == 400 and not mid.exists()


def test_prune_removes_a_killed_builds_leftovers_only_when_stale(cache):
    stale_dir = cache / "tmpabc"
    stale_dir.mkdir()
    (stale_dir / "f.c").write_text("int x;")
    fresh_dir = cache / "tmpdef"
    fresh_dir.mkdir()
    stale = _file(cache, "tmpxyz.tmp", 10, age_s=2 * bc.STALE_TMP_S)
    fresh = _file(cache, "tmpuvw.tmp", 10, age_s=1)
    t = time.time() - 2 * bc.STALE_TMP_S
    os.utime(stale_dir, (t, t))
    bc.prune(limit=10**9)
    assert not stale_dir.exists() and not stale.exists()
    assert fresh_dir.exists() and fresh.exists()   # another process may be building


def test_flags_by_size():
    assert bc.cflags(bc.O2_MAX_BYTES) == ("-O2",)
    assert bc.cflags(bc.O2_MAX_BYTES + 1) == ("-O1",)


@pytest.mark.skipif(bc.compiler() is None, reason="no C compiler")
def test_compiled_is_cached_touched_and_rebuilt_when_removed(cache):
    f = _function()
    x = np.array([0.1, -0.2, 0.3])
    g = bc.compiled(f)
    sos = list(cache.glob("bc_test_*.so"))
    assert len(sos) == 1 and bc.is_compiled(f)
    np.testing.assert_allclose(np.asarray(g(x)).ravel(), np.asarray(f(x)).ravel(), rtol=1e-15)
    t = time.time() - 1000
    os.utime(sos[0], (t, t))
    bc.compiled(f)                               # a load renews the file's use
    assert sos[0].stat().st_mtime > t + 900
    sos[0].unlink()                              # another process pruned it
    h = bc.compiled(f)
    assert sos[0].exists()
    np.testing.assert_allclose(np.asarray(h(x)).ravel(), np.asarray(f(x)).ravel(), rtol=1e-15)


@pytest.mark.skipif(bc.compiler() is None, reason="no C compiler")
def test_a_new_file_prunes_the_cache_to_its_limit(cache, monkeypatch):
    old = _file(cache, "old_0.so", 3_000_000, age_s=500)
    monkeypatch.setenv(bc.LIMIT_ENV, "1")
    bc.compiled(_function(3.0))
    assert not old.exists() and len(list(cache.glob("bc_test_*.so"))) == 1


def test_stored_arrays_round_trip_in_one_file_and_prune_the_cache(cache, monkeypatch):
    """store_arrays writes exactly the named .npz (no temporary left, no ".npz" added to
    the name), load_arrays gives the arrays back, a damaged file reads as None, and the
    new file prunes older ones beyond the limit."""
    old = _file(cache, "old_0.so", 3_000_000, age_s=500)
    monkeypatch.setenv(bc.LIMIT_ENV, "1")
    path = cache / "bound_test.npz"
    bc.store_arrays(path, u=np.array([[0.5, 1.5]]), iterations=np.array(7))
    assert sorted(p.name for p in cache.iterdir()) == ["bound_test.npz"] and not old.exists()
    got = bc.load_arrays(path)
    np.testing.assert_array_equal(got["u"], [[0.5, 1.5]])
    assert int(got["iterations"]) == 7
    path.write_bytes(b"not a zip")
    assert bc.load_arrays(path) is None and bc.load_arrays(cache / "absent.npz") is None


def _build_in_child(cache_home: str, k: float, queue) -> None:
    os.environ["XDG_CACHE_HOME"] = cache_home
    from hydraulics import build_cache

    g = build_cache.compiled(_function(k))
    queue.put(float(np.asarray(g(np.array([0.5, 1.0, 1.5])))[2, 0]))


@pytest.mark.skipif(bc.compiler() is None or sys.platform == "win32",
                    reason="no C compiler, or no shell script as the compiler")
def test_two_processes_building_the_same_function(cache, tmp_path, monkeypatch):
    """Both get the function; the compiler runs once (the second process waits for the
    first's build instead of compiling it again); one file, no leftovers."""
    calls = tmp_path / "calls.txt"
    cc = tmp_path / "cc.sh"
    cc.write_text(f"#!/bin/sh\necho run >> {calls}\nsleep 1\nexec {bc.compiler()} \"$@\"\n")
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    procs = [ctx.Process(target=_build_in_child, args=(str(cache.parent.parent), 4.0, q))
             for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0, 0]
    values = [q.get(timeout=5) for _ in procs]
    expected = 4.0 * np.sin(1.5) + 1.5**2
    assert values == pytest.approx([expected, expected], rel=1e-14)
    assert len(list(cache.glob("bc_test_*.so"))) == 1
    assert not [p for p in cache.iterdir() if p.name.startswith("tmp")]
    assert calls.read_text().split() == ["run"]


def test_long_builds_are_announced_in_one_line(cache, capsys, monkeypatch):
    log = logging.getLogger("rbs_hsd.build")
    monkeypatch.setattr(log, "propagate", False)   # no handler: the notice goes to stderr
    monkeypatch.setattr(log, "handlers", [])
    assert bc.announce("-O1", 0.1, "compiling a small thing") == pytest.approx(1.0)
    assert capsys.readouterr().err == ""           # expected 1 s: said nothing
    assert bc.announce("-O1", 2.4, "compiling the step") == pytest.approx(24.0)
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("rbs-hsd: compiling the step: about 24 s, once per cache")
    monkeypatch.setattr(log, "level", logging.WARNING)   # rbs-hsd -q
    bc.announce("-O1", 2.4, "compiling the step")
    assert capsys.readouterr().err == ""


def test_measured_rates_replace_the_defaults(cache):
    assert bc.expected_s("-O1", 1.0) == bc.DEFAULT_RATES["-O1"]
    bc.learn("-O1", 2.0, 8.0)                      # 4 s/MB measured here
    assert bc.expected_s("-O1", 1.0) == pytest.approx(0.5 * bc.DEFAULT_RATES["-O1"] + 2.0)
    (cache / "compile_rates.json").write_text("{not json")
    assert bc.expected_s("-O1", 1.0) == bc.DEFAULT_RATES["-O1"]


def test_cli_refuses_a_bad_cache_limit_before_any_work(tmp_path):
    out = tmp_path / "p.csv"
    env = {**os.environ, bc.LIMIT_ENV: "lots", "XDG_CACHE_HOME": str(tmp_path / "c")}
    r = subprocess.run([sys.executable, "-m", "rbs_hsd.cli", "profile", "pulse", "-o", str(out)],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"rbs-hsd profile: error: environment variable {bc.LIMIT_ENV} = 'lots' must be a size "
        f"in MB, 0 <= value < 1e9 (default {bc.DEFAULT_LIMIT_MB})"]
    assert not out.exists()


def test_cli_quiet_flag_silences_build_notices(monkeypatch):
    log = logging.getLogger("rbs_hsd.build")
    monkeypatch.setattr(log, "level", logging.NOTSET)
    assert main(["demo", "-q", "--n-bricks", "0"]) == 2  # refused, but -q was read first
    assert log.level == logging.WARNING


def test_worth_compiling_is_a_ski_rental(cache):
    """Compile once the runs' time in the VM reaches the compile's expected time."""
    f = _function(5.0)
    assert bc.worth_compiling(f) is False               # never run: no mark
    if bc.compiler() is None:
        return
    # the expected compile by hand: the C that compiled() would write, at this size's
    # flags (-O2 below O2_MAX_BYTES) and the default rate of a new cache
    cg = ca.CodeGenerator("bc_test.c", {"with_header": False})
    cg.add(f)
    n_bytes = len(cg.dump())
    assert n_bytes <= bc.O2_MAX_BYTES
    price = bc.DEFAULT_RATES["-O2"] * n_bytes / 1e6
    bc.ran_in_vm(f, 0.6 * price)
    assert list(cache.glob("bc_test_*.used"))
    assert bc.worth_compiling(f) is False               # 60 % of the price paid
    bc.ran_in_vm(f, 0.3 * price)
    assert bc.worth_compiling(f) is False               # 90 %
    bc.ran_in_vm(f, 0.1001 * price)
    assert bc.worth_compiling(f) is True                # the price paid: compile now
    for p in cache.glob("*.used"):
        p.unlink()
    bc.compiled(f)
    assert bc.worth_compiling(f) is True                # compiled already
    g = _function(6.0)
    mark = bc._so_path(g).with_suffix(".used")
    mark.write_text("")                                 # an older cache's mark: nothing paid
    assert bc.worth_compiling(g) is False
    # a run looks ahead at its own VM time: 10 % of the price paid over 100 steps
    bc.ran_in_vm(g, 0.1 * price, steps=100)
    assert bc.worth_compiling(g, steps=100) is False    # 10 % + 10 %
    assert bc.worth_compiling(g, steps=800) is False    # 10 % + 80 %
    assert bc.worth_compiling(g, steps=1000) is True    # 10 % + 100 %: compile at its start
    assert bc.worth_compiling(_function(7.0), steps=10**9) is False  # never run: the VM


@pytest.mark.skipif(bc.compiler() is None, reason="no C compiler")
def test_a_short_run_in_the_vm_gives_the_compiled_runs_numbers(cache, monkeypatch):
    """compile="auto": short runs in CasADi's VM until their time there reaches the
    compile's (made free here, so the second run compiles); both the same to the last
    bit (one-leg simulate and the LQG closed loop)."""
    from controllers.lqg_loop import simulate_lqg
    from hydraulics.params import HSDParams
    from hydraulics.simulate import simulate
    from loads import profiles
    from lqg.design import design_lqg
    from lqg.semiactive import SEMIACTIVE

    monkeypatch.setattr(bc, "_expected_compile_s", lambda fun: 0.0)
    p = HSDParams().replace(**{"load.m": 777.0})        # a plant no other test compiled
    prof = profiles.pulse(amplitude=1000.0, start=0.1, duration=0.2, t_end=1.0)
    first, second = (simulate(p, profile=prof, u=2.0) for _ in range(2))
    assert (first.solver["compiled"], second.solver["compiled"]) == (False, True)
    np.testing.assert_array_equal(first.x, second.x)
    d = design_lqg(p, u0=1.0, semiactive=SEMIACTIVE)
    a, b = (simulate_lqg(d, profile=prof, seed=3) for _ in range(2))
    assert (a.settings["compiled"], b.settings["compiled"]) == (False, True)
    np.testing.assert_array_equal(a.sim.x, b.sim.x)
    np.testing.assert_array_equal(a.u, b.u)


@pytest.mark.skipif(bc.compiler() is None, reason="no C compiler")
def test_short_runs_stay_in_the_vm_and_count_their_time(cache):
    from hydraulics.integrator import interval_function
    from hydraulics.model import build_model
    from hydraulics.params import HSDParams
    from hydraulics.simulate import simulate
    from loads import profiles

    m = build_model(HSDParams().replace(**{"load.m": 779.0}))
    prof = profiles.pulse(amplitude=1000.0, start=0.1, duration=0.2, t_end=0.5)
    runs = [simulate(m, profile=prof, u=2.0) for _ in range(3)]
    assert [r.solver["compiled"] for r in runs] == [False] * 3
    assert not list(cache.glob("*.so"))
    f = interval_function(m, dt=1e-3, substeps=2, newton=2, track_min=True)
    spent, steps = bc._so_path(f).with_suffix(".used").read_text().split()
    assert float(spent) == pytest.approx(sum(r.solver_wall_s for r in runs), rel=1e-4)
    assert int(steps) == sum(r.t.size - 1 for r in runs) == 1500
    assert float(spent) < bc._expected_compile_s(f)


def test_only_symbolic_builds_teach_the_build_rate(cache):
    """A composite build (a compiled or mapped function of an interval, which waits for
    gcc) must not teach the rate of the symbolic builds, or later notices overstate them."""
    from hydraulics import integrator
    from hydraulics.model import build_model
    from hydraulics.params import HSDParams

    m = build_model(HSDParams().replace(**{"load.m": 778.0}))

    def slow():
        time.sleep(0.6)
        return _function()

    integrator._cached(m, ("tracked", 1e-3, 2, 2, True), slow)
    assert bc.expected_s("sx", 1.0) == bc.DEFAULT_RATES["sx"]
    integrator._cached(m, ("interval", 1e-3, 2, 2), slow)
    # a symbolic build of >= 0.6 s for 0.1 units: the rate's mean moves to >= 2.8 s/unit
    units = integrator.build_units(m, ("interval", 1e-3, 2, 2))
    assert units == pytest.approx(4.04 * (6 / 22) ** 2.8)
    assert bc.expected_s("sx", 1.0) >= 0.5 * bc.DEFAULT_RATES["sx"] + 0.5 * 0.6 / units
