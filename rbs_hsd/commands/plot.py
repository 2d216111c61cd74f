"""``rbs-hsd plot FILE.csv [-o FILE.png] [--kind KIND]``: draw any file the project writes."""

from __future__ import annotations

import argparse

from rbs_hsd.plotting.kinds import KINDS

_DESCRIPTION = """\
Draw a CSV file written by rbs-hsd. Its kind is read from the JSON sidecar
(FILE.csv.json, entry "kind"), else recognised from its columns:
{kinds}
Files hold SI units (s, m, rad, N, N m, Pa gauge, m^3/s, V); the figure shows
engineering units, named on each axis: mm, mm/s, deg, deg/s, kN, MPa, L/min, %.
Sweep tables (sidecar kind "sweep") may also be Parquet files.
"""


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``plot`` sub-command to the ``rbs-hsd`` parser."""
    kinds = "\n".join(f"  {s.name:<11} {s.summary}" for s in KINDS.values())
    p = subparsers.add_parser(
        "plot", help="plot any CSV file the project writes",
        description=_DESCRIPTION.format(kinds=kinds),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", metavar="FILE.csv", help="data file written by rbs-hsd")
    p.add_argument("-o", "--output", metavar="FILE.png|FILE.pdf|FILE.svg", default=None,
                   help="image to write (.png, .pdf or .svg; default: FILE.png beside the "
                        "input; PNG at 120 dpi)")
    p.add_argument("--kind", choices=list(KINDS), default=None,
                   help="draw as this kind instead of detecting it (its columns must be "
                        "present)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Draw ``args.file`` and print where the image went; returns the exit code."""
    import matplotlib

    matplotlib.use("Agg")
    from rbs_hsd.plotting.files import plot_file

    result = plot_file(args.file, output=args.output, kind=args.kind)
    how = {"sidecar": "from its sidecar", "columns": "from its columns",
           "forced": "as asked"}[result.detection.source]
    print(f"wrote {result.output} ({result.detection.kind}, kind {how})")
    if result.detection.note:
        print(f"note: {result.detection.note}")
    return 0
