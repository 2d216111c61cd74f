"""The platform commands' default operating point: the machine leveled by its own process
on the default ground, computed once per parameter set and platform and kept in the
cache.

The file is an ``rbs-hsd level`` file (table and sidecar, with the hashes of the
parameters and the platform) of ``rbs-hsd level`` with its defaults: level ground, the
tolerance 1 arcmin, the target height 0.85 m, seed 0, the robot riding the platform in the
bricklaying cycle's first pose. ``rbs-hsd level -o L.csv`` writes the same file (the test
suite holds the two to the file's precision); ``--operating-point L.csv`` then uses it in
place of the cached one. Folder: ``$XDG_CACHE_HOME/rbs-hsd/operating-points`` (``~/.cache``
when unset); a file is named by a hash of the parameters, the platform and the source of
the modules the leveling runs on, so a change to any of them levels again.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

#: Modules whose source decides the leveled state (their text is in the file's key).
SOURCES = ("controllers/leveling.py", "controllers/loop.py", "hydraulics/leveling_plant.py",
           "hydraulics/ground.py", "hydraulics/feet.py", "hydraulics/leg.py",
           "hydraulics/circuit.py", "hydraulics/laws.py", "hydraulics/plant.py",
           "hydraulics/platform.py", "hydraulics/integrator.py", "loads/platform_case.py",
           "robot/bricklaying.py")

#: What the default is called in sidecars and messages.
DEFAULT_NAME = "leveled"

#: The one-leg commands' operating point, as their sidecars record it.
PAPER_POINT = ("paper: the one-leg commands reproduce the paper at its assumed operating "
               "point (the parameters' p_B0, p_A at the static load; docs/model.md)")


def cache_folder() -> Path:
    """``$XDG_CACHE_HOME/rbs-hsd/operating-points``."""
    base = os.environ.get("XDG_CACHE_HOME")
    return (Path(base) if base else Path.home() / ".cache") / "rbs-hsd" / "operating-points"


def _key(params, platform) -> str:
    from rbs_hsd.io import content_hash

    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    h.update(content_hash(params.to_dict()).encode())
    h.update(content_hash(platform.to_dict()).encode())
    for rel in SOURCES:
        p = root / rel
        h.update(p.read_bytes() if p.exists() else rel.encode())
    return h.hexdigest()[:16]


def _default_case(platform):
    """(robot, the cycle's case): the robot at rest in the cycle's first pose."""
    from loads.platform_case import robot_scenario_case
    from robot.model import load_robot

    robot = load_robot("irb4600")
    return robot, robot_scenario_case("cycle", robot=robot, platform=platform, n_bricks=1).case


def level_default(*, params, platform, robot=None, case=None):
    """(LevelingRun, sidecar) of ``rbs-hsd level`` with its defaults (module docstring)."""
    from controllers.leveling import level_machine
    from hydraulics.leveling_plant import Ground
    from hydraulics.platform import DEFAULT_COUPLING
    from rbs_hsd.files import leveling_sidecar

    if case is None:
        robot, case = _default_case(platform)
    run = level_machine(platform=platform, params=params, ground=Ground(), Q0=case.Q_static,
                        robot_mass=case.M_robot[0] if DEFAULT_COUPLING == "two-way" else None)
    side = leveling_sidecar(run, params=params, platform=platform, robot=robot,
                            Q_static=case.Q_static, coupling=DEFAULT_COUPLING)
    return run, side


def default_operating_point_file(*, params, platform) -> Path:
    """The cached leveling file of the default ground for these parameters and this
    platform, leveled first when it is not there (a one-line notice on stderr: about 10 s).

    Raises
    ------
    LimitError, SolverError
        The machine cannot be leveled on the default ground with these parameters (checked
        before the leveling where it can be: the supply, the stroke), naming the flag.
    """
    from controllers.leveling import Inclinometer, LevelingSettings, check_leveling
    from hydraulics.build_cache import notice
    from hydraulics.ground import TrackParams
    from hydraulics.leveling_plant import Ground
    from rbs_base.errors import RbsHsdError, SolverError
    from rbs_hsd.io import write_csv

    path = cache_folder() / f"leveled-{_key(params, platform)}.csv"
    if path.exists() and path.with_name(path.name + ".json").exists():
        return path
    why = ("--operating-point leveled (the default: the machine leveled on the default "
           "ground)")
    try:
        robot, case = _default_case(platform)
        check_leveling(platform=platform, params=params, ground=Ground(),
                       settings=LevelingSettings(), tracks=TrackParams(), Q0=case.Q_static,
                       inclinometer=Inclinometer())
        notice(f"leveling the machine on the default ground for the platform's default "
               f"operating point: about 10 s, once per parameter set ({path.parent})")
        run, side = level_default(params=params, platform=platform, robot=robot, case=case)
    except RbsHsdError as exc:
        raise type(exc)(f"{why}: {exc}; give --operating-point paper or a leveled file") \
            from None
    if run.summary.get("t_verified_s") is None:
        raise SolverError(f"{why}: the machine did not lock; give --operating-point paper or "
                          "a leveled file")
    side["note"] = ("the platform commands' default operating point: 'rbs-hsd level' with its "
                    "defaults (rbs_hsd.operating_point)")
    write_csv(path, run.table, sidecar=side)
    return path


__all__ = ["DEFAULT_NAME", "PAPER_POINT", "SOURCES", "cache_folder", "default_operating_point_file",
           "level_default"]
