"""``rbs-hsd sweep``: parameter sweeps (grid or seeded random) and sensitivity studies."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from rbs_base.errors import ParameterError
from rbs_hsd.commands.params import seed_value

DESCRIPTION = """\
Run a sweep over named parameters and write one row per run (point, run_id, inputs,
metrics) to CSV or Parquet, with a JSON sidecar (units, run, space, git commit).

Every value is in SI units: u in V, precharge and p_B0 in Pa (gauge), V0, V_A0, V_B0
in m^3, tube_r and y_s in m, F and W in N, m in kg, b in N s/m, tau in s, payload in
kg; profile is a name (none, quintic, minimum_jerk, trapezoidal). Any hydraulic
parameter 'section.field' (e.g. valve.q_vn in m^3/s) works too.

  rbs-hsd sweep --grid u=1,2.5,5,10 --grid F=500,1000,2000 -o S.csv
  rbs-hsd sweep --random 200 --seed 1 --range m=300:1500 --range b=500:5000 -o S.parquet
  rbs-hsd sweep --grid payload=3.5,25 --grid profile=quintic,trapezoidal -o R.csv
  rbs-hsd sweep --sensitivity -o T.csv          (T.csv table, T.png tornado, T.runs.csv)
  rbs-hsd sweep ... --executor dask --scheduler tcp://HOST:8786

Interrupted sweeps resume: run the same command again; finished rows are kept and
skipped (--no-resume starts afresh). Rows are ordered by point whatever the executor.
"""


def register(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sweep", help="parameter sweeps and sensitivity", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--run", default="passive", metavar="NAME",
                   help="run function: 'passive' (passive damper, rectangular shock "
                        "pulse, or a robot leg-load window with payload [kg] / profile "
                        "[quintic|minimum_jerk|trapezoidal]; metrics delta_p [1], peak_pA "
                        "[Pa], peak_dy_m [m], settling_s [s], min_pB [Pa], energy_J [J]), "
                        "'stiffness' (static hydraulic stiffness [N/m], closed form) or 'lqg' "
                        "(LQG closed loop, same names, metrics with J; when installed); "
                        "default passive")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=v1,v2,...",
                   help="grid axis, values in SI units (repeat for more axes; the first "
                        "varies slowest)")
    p.add_argument("--random", type=int, default=None, metavar="N",
                   help="seeded random sample of N points (with --range/--choice)")
    p.add_argument("--seed", type=seed_value, default=0, metavar="K",
                   help="seed of --random (default 0); same seed, same points on any executor")
    p.add_argument("--range", action="append", default=[], metavar="NAME=LO:HI",
                   help="uniform range for --random, SI units, LO < HI (repeatable)")
    p.add_argument("--choice", action="append", default=[], metavar="NAME=v1,v2,...",
                   help="discrete values drawn uniformly for --random (repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="fix a parameter at VALUE (SI) for every point; it appears as a column")
    p.add_argument("--sensitivity", action="store_true",
                   help="one-at-a-time sensitivity of the run's assumed parameters over "
                        "their plausible ranges: table (-o), tornado PNG and the raw runs")
    p.add_argument("--only", default=None, metavar="NAME,...",
                   help="with --sensitivity: only these assumed parameters")
    p.add_argument("--executor", choices=("serial", "processes", "dask"), default="processes",
                   help="where runs execute: this process, local processes (default), or "
                        "Dask distributed (needs rbs-hsd[dask])")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="existing Dask scheduler, e.g. tcp://10.0.0.5:8786 (implies "
                        "--executor dask); without it a local Dask cluster is started")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes (default: all usable cores)")
    p.add_argument("--no-resume", action="store_true",
                   help="ignore rows of an earlier run into the same output and start afresh")
    p.add_argument("--on-error", choices=("record", "stop"), default="record",
                   help="a point whose run fails (design impossible, solver failure, "
                        "cavitation): 'record' keeps it as a row with empty metrics and the "
                        "message in column 'error' (default); 'stop' ends the sweep "
                        "(finished rows stay for a resume)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("-o", "--output", required=True, metavar="S.csv|S.parquet",
                   help="output table (.csv or .parquet) plus its .json sidecar")
    p.set_defaults(func=run)
    return p


def _value(text: str, flag: str):
    text = text.strip()
    if not text:
        raise ParameterError(f"{flag}: empty value")
    try:
        v = float(text)
    except ValueError:
        return text  # a named choice (e.g. a motion profile)
    if not math.isfinite(v):
        raise ParameterError(f"{flag}: value {text!r} is not finite")
    return v


def _split(item: str, flag: str, form: str) -> tuple[str, str]:
    name, eq, rest = item.partition("=")
    if not eq or not name.strip() or not rest.strip():
        raise ParameterError(f"{flag} expects {form}, got {item!r}")
    return name.strip(), rest


def _list(item: str, flag: str) -> tuple[str, list]:
    name, rest = _split(item, flag, "NAME=v1,v2,...")
    return name, [_value(v, f"{flag} {name}") for v in rest.split(",")]


def _range(item: str) -> tuple[str, tuple[float, float]]:
    name, rest = _split(item, "--range", "NAME=LO:HI")
    lo, colon, hi = rest.partition(":")
    if not colon:
        raise ParameterError(f"--range expects NAME=LO:HI, got {item!r}")
    try:
        lo_v, hi_v = float(lo), float(hi)
    except ValueError:
        raise ParameterError(f"--range {name}: LO and HI must be numbers, got {rest!r}") from None
    if not (math.isfinite(lo_v) and math.isfinite(hi_v) and lo_v < hi_v):
        raise ParameterError(f"--range {name}: need finite LO < HI, got {rest!r}")
    return name, (lo_v, hi_v)


def _no_duplicates(names: list[str]) -> None:
    seen = set()
    for n in names:
        if n in seen:
            raise ParameterError(f"parameter '{n}' is given more than once")
        seen.add(n)


def build_space(args: argparse.Namespace):
    """The ParameterSpace described by the command-line flags."""
    from rbs_hsd.sweep import ParameterSpace

    fixed = dict(_split(s, "--set", "NAME=VALUE") for s in args.set)
    fixed = {k: _value(v, f"--set {k}") for k, v in fixed.items()}
    if args.random is not None:
        if args.grid:
            raise ParameterError("give either --grid or --random, not both")
        if not args.range and not args.choice:
            raise ParameterError("--random needs at least one --range NAME=LO:HI or --choice")
        dists: dict = dict(_range(r) for r in args.range)
        dists.update(dict(_list(c, "--choice") for c in args.choice))
        names = [_range(r)[0] for r in args.range] + [_list(c, "--choice")[0] for c in args.choice]
        _no_duplicates(names + list(fixed))
        dists.update({k: [v] for k, v in fixed.items()})
        return ParameterSpace.random(args.random, args.seed, **dists)
    if args.range or args.choice:
        raise ParameterError("--range and --choice belong to --random N")
    if not args.grid and not fixed:
        raise ParameterError("nothing to sweep: give --grid NAME=v1,v2,..., --random N or "
                             "--sensitivity")
    axes = [_list(g, "--grid") for g in args.grid]
    _no_duplicates([n for n, _ in axes] + list(fixed))
    values = dict(axes)
    values.update({k: [v] for k, v in fixed.items()})
    return ParameterSpace.grid(**values)


def _check_output(path: Path) -> None:
    if path.suffix.lower() not in (".csv", ".parquet"):
        raise ParameterError(f"-o {path}: the output must end in .csv or .parquet")


def run(args: argparse.Namespace) -> int:
    from rbs_hsd.sweep import run_sweep
    from rbs_hsd.sweep.runs import get_run

    out = Path(args.output)
    _check_output(out)
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers must be >= 1, got {args.workers}")
    executor = "dask" if args.scheduler else args.executor
    spec = get_run(args.run)
    common = dict(executor=executor, scheduler=args.scheduler, n_workers=args.workers,
                  resume=not args.no_resume, progress=not args.no_progress,
                  on_error="record" if args.on_error == "record" else "raise")

    if args.sensitivity:
        return _run_sensitivity(args, spec, out, common)

    space = build_space(args)
    for item in args.range:  # the whole range must be admissible, not just the draws
        name, (lo, hi) = _range(item)
        for v in (lo, hi):
            try:
                spec.check_point({name: v})
            except ParameterError as exc:
                raise ParameterError(f"--range {item}: {exc}") from None
    for i in range(len(space)):
        try:
            spec.check_point(space.point(i))
        except ParameterError as exc:
            raise ParameterError(f"point {i} {space.point(i)}: {exc}") from None
    df = run_sweep(run=spec.func, space=space, out=out, units=spec.units(space.names),
                   parameters={"run": spec.name, "defaults": spec.defaults()}, **common)
    print(f"wrote {out} ({len(df)} rows: {', '.join(space.names)} -> "
          f"{', '.join(c for c in df.columns if c not in ('point', 'run_id', *space.names))})")
    _report_failures(df)
    return 0


def _report_failures(df) -> None:
    if "error" not in df.columns:
        return
    bad = df[df["error"].astype(str) != ""]
    if len(bad):
        first = bad.iloc[0]
        print(f"warning: {len(bad)} of {len(df)} points failed (empty metrics, message in "
              f"column 'error'); first, point {int(first['point'])}: {first['error']}")


def _run_sensitivity(args, spec, out: Path, common: dict) -> int:
    from rbs_hsd.io import make_sidecar
    from rbs_hsd.sweep.engine import write_table
    from rbs_hsd.sweep.sensitivity import (
        NAN_COLUMNS,
        TABLE_UNITS,
        sensitivity_for_run,
        tornado_png,
    )

    if args.grid or args.random is not None or args.range or args.choice or args.set:
        raise ParameterError("--sensitivity uses each assumed parameter's plausible range; "
                             "it does not take --grid/--random/--range/--choice/--set")
    names = None
    if args.only:
        names = [n.strip() for n in args.only.split(",") if n.strip()]
    runs_out = out.with_name(out.stem + ".runs" + out.suffix)
    res = sensitivity_for_run(spec, names=names, out=runs_out, **common)
    side = make_sidecar(kind="sensitivity", units=TABLE_UNITS,
                        parameters={"run": spec.name, "ranges": spec.assumed,
                                    "defaults": spec.defaults()},
                        baseline=res.baseline, runs=str(runs_out))
    write_table(out, res.table, sidecar=side, allow_empty=NAN_COLUMNS)
    png = tornado_png(res, out.with_suffix(".png"), title=f"sensitivity of run '{spec.name}'")
    print(f"wrote {out}, {png} and {runs_out}")
    ran = res.table[res.table["swing"].notna()]
    top = ran.loc[ran.groupby("metric", sort=False)["swing"].idxmax()] if len(ran) else ran
    for r in top.itertuples():
        print(f"  {r.metric}: most sensitive to {r.parameter} "
              f"({100 * r.change_low:+.3g} % at {r.low:.4g}, {100 * r.change_high:+.3g} % at "
              f"{r.high:.4g} {r.unit})")
    failed = res.table.drop_duplicates("parameter")
    for r in failed[failed["failed"] != ""].itertuples():
        print(f"  warning: {r.parameter}: {r.failed}")
    return 0
