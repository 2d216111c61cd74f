"""Benchmark of the loads chain (a script, not a test).

    python benchmarks/bench_loads.py [--samples N] [--cli-samples N] [--skip-memory]

(a) trajectory -> leg loads through the public API (``loads.leg_loads_from_trajectory``,
    no file I/O), in samples/s, against a bare Python loop of fixed-base ``pin.rnea`` over
    the same samples in the same run. Target: time <= 1.5 x the bare loop.
(b) ``rbs-hsd basewrench`` run in-process through ``rbs_hsd.cli.main`` (imports done
    beforehand, so start-up is excluded) on a 200k-sample trajectory file, against a
    plain script that reads the file with pandas, loops free-flyer ``pin.rnea`` and writes
    the CSV with pandas. Target: <= 1.5 x.
(c) Peak memory of the leg loads of a one-hour cycle at 1 kHz (3.6 M samples; a Fourier
    excitation period repeated), measured in a subprocess: peak RSS (``ru_maxrss``,
    trajectory included) and the tracemalloc peak of the leg-load computation itself.
    Target: peak RSS < 1.5 GB.
(d) with ``--cli-memory``: peak RSS of ``rbs-hsd basewrench`` and ``rbs-hsd legloads``
    (separate processes) on a one-hour 1 kHz trajectory file (3.6 M rows, ~1.4 GB,
    written to a temporary folder and deleted afterwards). The commands read, compute
    and write in chunks. Target: < 1.5 GB each.

Timings are medians of ``--repeat`` interleaved runs, ratios the median of the
per-run ratios. Missed targets are printed as MISSED.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TARGET_RATIO = 1.5
TARGET_MEMORY_GB = 1.5


def _fourier(robot, n: int, *, seed: int = 1):
    """n samples at 1 kHz: one 10 s Fourier period, repeated (seamless: periodic)."""
    from robot.fourier import fourier_for_limits
    from robot.trajectory import Trajectory

    period = 10.0
    one = fourier_for_limits(robot, fraction=0.5, harmonics=3, period=period, duration=period,
                             dt=1e-3, seed=seed)
    m = int(round(period * 1000))  # samples per period, last (= first) sample dropped
    reps = -(-n // m)
    take = lambda a: np.tile(a[:m], (reps, 1))[:n]  # noqa: E731
    return Trajectory(t=np.arange(n) * 1e-3, q=take(one.q), dq=take(one.dq), ddq=take(one.ddq),
                      joint_names=one.joint_names, meta={"generator": "fourier, repeated"})


def _interleaved(fns: dict, repeat: int, *, baseline: str) -> dict:
    """Median time of each function and median of its per-repeat ratio to ``baseline``.

    The functions run in turn in every repeat, so that a change of the machine's load
    (other jobs) hits all of them alike; the ratio is taken within each repeat, and the
    median over repeats is reported (robust to one disturbed repeat).
    """
    times = {k: [] for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    base = np.array(times[baseline])
    return {k: (float(np.median(v)), float(np.median(np.array(v) / base)))
            for k, v in times.items()}


def bench_api(n: int, repeat: int) -> list[tuple]:
    import pinocchio as pin

    from loads import leg_loads_from_trajectory
    from robot.model import load_robot
    from robot.wrench import base_wrench

    robot = load_robot("irb4600")
    traj = _fourier(robot, n)
    model = robot.model
    data = model.createData()

    def bare():
        rnea = pin.rnea
        for q, v, a in zip(traj.q, traj.dq, traj.ddq, strict=True):
            rnea(model, data, q, v, a)

    fns = {
        "bare loop pin.rnea (fixed base)": bare,
        "leg_loads_from_trajectory (default method)":
            lambda: leg_loads_from_trajectory(robot, traj),
        "leg_loads_from_trajectory, method=fixed":
            lambda: leg_loads_from_trajectory(robot, traj, method="fixed"),
        "leg_loads_from_trajectory, method=freeflyer":
            lambda: leg_loads_from_trajectory(robot, traj, method="freeflyer"),
        "  of which robot.wrench.base_wrench, fixed":
            lambda: base_wrench(robot, traj, method="fixed"),
        "  of which robot.wrench.base_wrench, freeflyer":
            lambda: base_wrench(robot, traj, method="freeflyer"),
        "  robot.wrench.base_wrench, fixed-loop (reference)":
            lambda: base_wrench(robot, traj, method="fixed-loop"),
    }
    res = _interleaved(fns, repeat, baseline="bare loop pin.rnea (fixed base)")
    targets = {k: TARGET_RATIO for k in fns if k.startswith("leg_loads")}
    return [(k, n / t, t, ratio, targets.get(k)) for k, (t, ratio) in res.items()]


_PLAIN = """
import sys, numpy as np, pandas as pd, pinocchio as pin
def plain(model, src, dst):
    df = pd.read_csv(src)
    n = len(df)
    nj = model.nv - 6
    q = np.zeros((n, model.nq)); q[:, 6] = 1.0
    q[:, 7:] = df[[f"q{j}" for j in range(1, nj + 1)]].to_numpy()
    v = np.zeros((n, model.nv)); v[:, 6:] = df[[f"dq{j}" for j in range(1, nj + 1)]].to_numpy()
    a = np.zeros((n, model.nv)); a[:, 6:] = df[[f"ddq{j}" for j in range(1, nj + 1)]].to_numpy()
    data = model.createData()
    out = np.empty((n, 6))
    for i in range(n):
        out[i] = pin.rnea(model, data, q[i], v[i], a[i])[:6]
    res = pd.DataFrame(out, columns=["fx", "fy", "fz", "mx", "my", "mz"])
    res.insert(0, "t", df["t"].to_numpy())
    res.to_csv(dst, index=False)
"""


def bench_cli(n: int, repeat: int) -> list[tuple]:
    import contextlib
    import io

    import pandas as pd

    import rbs_hsd.commands.basewrench  # noqa: F401  (start-up excluded)
    import robot.wrench
    from rbs_hsd.cli import main
    from rbs_hsd.files import trajectory_to_csv
    from robot.model import load_robot

    robot = load_robot("irb4600")
    ns: dict = {}
    exec(_PLAIN, ns)
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "T.csv"
        trajectory_to_csv(_fourier(robot, n), src)
        dst_plain, dst_cli = Path(tmp) / "plain.csv", Path(tmp) / "cli.csv"
        def plain():
            ns["plain"](robot.freeflyer_model, src, dst_plain)

        def cli():
            with contextlib.redirect_stdout(io.StringIO()):
                code = main(["basewrench", "--trajectory", str(src), "-o", str(dst_cli)])
            if code != 0:
                raise RuntimeError(f"rbs-hsd basewrench exited with {code}")

        res = _interleaved({"plain": plain, "cli": cli}, repeat, baseline="plain")
        (t_plain, _), (t_cli, r_cli) = res["plain"], res["cli"]
        # Same numbers from both (sanity, not timed).
        a = pd.read_csv(dst_plain).to_numpy()
        b = pd.read_csv(dst_cli).to_numpy()
        err = float(np.abs(a - b).max())
    return [
        ("plain script: pandas + free-flyer pin.rnea loop", n / t_plain, t_plain, 1.0, None),
        (f"rbs-hsd basewrench in-process (max |diff| {err:.1e})", n / t_cli, t_cli,
         r_cli, TARGET_RATIO),
    ]


_MEMORY = """
import resource, sys, time, tracemalloc
sys.path.insert(0, {here!r})
from bench_loads import _fourier
from robot.model import load_robot
from loads import leg_loads_from_trajectory
robot = load_robot("irb4600")
traj = _fourier(robot, {n})
rss_traj = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
tracemalloc.start()
t0 = time.perf_counter()
ll = leg_loads_from_trajectory(robot, traj)
dt = time.perf_counter() - t0
_, peak = tracemalloc.get_traced_memory()
tracemalloc.stop()
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(rss_traj, rss, peak, dt, ll.F.shape[0])
"""


def bench_memory(n: int) -> None:
    here = str(Path(__file__).resolve().parent)
    code = _MEMORY.format(here=here, n=n)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(out.stderr)
    rss_traj, rss, peak, dt, n_out = out.stdout.split()
    kib = 1024.0  # ru_maxrss is in KiB on Linux
    gb = float(rss) * kib / 1e9
    print(f"\n(c) peak memory, {int(n_out)} samples ({int(n_out) / 3.6e6:.2f} h at 1 kHz), "
          f"leg loads in {float(dt):.1f} s")
    print(f"  peak RSS with the trajectory built      {float(rss_traj) * kib / 1e9:8.3f} GB")
    print(f"  peak RSS after the leg loads            {gb:8.3f} GB   target < "
          f"{TARGET_MEMORY_GB} GB: {'ok' if gb < TARGET_MEMORY_GB else 'MISSED'}")
    print(f"  tracemalloc peak of the leg loads call  {float(peak) / 1e9:8.3f} GB")


_CHILD_RSS = """
import resource, subprocess, sys, time
t0 = time.perf_counter()
code = subprocess.run(sys.argv[1:], capture_output=True, text=True)
if code.returncode != 0:
    sys.exit(code.stderr)
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, time.perf_counter() - t0)
"""


def _write_long_file(path: Path, n: int) -> None:
    """n samples (1 kHz) of a repeated 10 s Fourier period, written 10 s at a time."""
    from robot.model import load_robot

    per = 10_000
    df = _fourier(load_robot("irb4600"), per).to_dataframe()
    with Path(path).open("w") as fh:
        for k in range(0, n, per):
            part = df.iloc[: min(per, n - k)].copy()
            part["t"] = (np.arange(len(part)) + k) * 1e-3
            part.to_csv(fh, index=False, header=k == 0, float_format="%.17g")


def bench_cli_memory(n: int) -> None:
    exe = Path(sys.executable).with_name("rbs-hsd")
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "T.csv"
        t0 = time.perf_counter()
        _write_long_file(src, n)
        print(f"\n(d) CLI peak memory on a {n}-row trajectory file "
              f"({src.stat().st_size / 1e9:.2f} GB, written in {time.perf_counter() - t0:.0f} s)")
        for cmd in ("basewrench", "legloads"):
            out = subprocess.run(
                [sys.executable, "-c", _CHILD_RSS, str(exe), cmd, "--trajectory", str(src),
                 "-o", str(Path(tmp) / f"{cmd}.csv")], capture_output=True, text=True)
            if out.returncode != 0:
                raise RuntimeError(out.stderr)
            rss_kib, wall = out.stdout.split()
            gb = float(rss_kib) * 1024.0 / 1e9
            print(f"  rbs-hsd {cmd:10s} peak RSS {gb:6.3f} GB  ({float(wall):5.1f} s)   "
                  f"target < {TARGET_MEMORY_GB} GB: "
                  f"{'ok' if gb < TARGET_MEMORY_GB else 'MISSED'}")
            (Path(tmp) / f"{cmd}.csv").unlink()


def _print(title: str, rows: list[tuple]) -> None:
    print(f"\n{title}")
    print(f"{'':56s} {'samples/s':>12s} {'median s':>9s} {'ratio':>7s}  target")
    for name, rate, t, ratio, target in rows:
        verdict = "" if target is None else (
            f"<= {target}x {'ok' if ratio <= target else 'MISSED'}")
        print(f"{name:56s} {rate:12.0f} {t:9.3f} {ratio:7.2f}  {verdict}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=200_000,
                    help="samples for (a) (default 200000)")
    ap.add_argument("--cli-samples", type=int, default=200_000,
                    help="samples of the trajectory file for (b) (default 200000)")
    ap.add_argument("--memory-samples", type=int, default=3_600_000,
                    help="samples for (c) (default 3600000: one hour at 1 kHz)")
    ap.add_argument("--repeat", type=int, default=5, help="timing repeats, median reported (default 5)")
    ap.add_argument("--skip-memory", action="store_true", help="skip (c)")
    ap.add_argument("--cli-memory", action="store_true",
                    help="also run (d): CLI peak memory on a one-hour file (~1.4 GB of "
                         "temporary disk, a few minutes)")
    args = ap.parse_args(argv)
    _print(f"(a) trajectory -> leg loads, public API, {args.samples} samples",
           bench_api(args.samples, args.repeat))
    _print(f"(b) base wrench CSV -> CSV, {args.cli_samples} samples",
           bench_cli(args.cli_samples, max(1, args.repeat - 1)))
    if not args.skip_memory:
        bench_memory(args.memory_samples)
    if args.cli_memory:
        bench_cli_memory(args.memory_samples)
    return 0


if __name__ == "__main__":
    sys.exit(main())
