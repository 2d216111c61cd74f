"""Data of the paper's simulation studies, Figures 11-16 (plots are made elsewhere).

Each study returns a :class:`StudyResult`: the runs (``SimResult`` by label) and a
pandas summary with one row per run: peak p_A [Pa], delta_p [-] (Eq. 79 on p_A,
docs/model.md §5), settling time [s], min p_A and min p_B [Pa], dissipated energy [J].
Defaults: 3 s runs (the lightly damped rest mode, about -2.5 +/- 67j 1/s with the orifice at zero flow, needs ~1.6 s to settle to 2 %), y_s = 0.6 m (the parameters' default), W = 7.5 kN, F = 1000 N, u = 5 V, the
most physical model options. The shock shapes are assumptions (the paper gives only
the plots): a rectangular pulse for Figures 11-14, ``loads.profiles.irregular`` for
Figure 15 and ``loads.profiles.risefall`` for Figure 16.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import pandas as pd

from hydraulics.model import ModelOptions, build_model
from hydraulics.params import HSDParams
from hydraulics.simulate import SimResult, simulate
from loads import profiles

SUMMARY_COLUMNS = ("run", "peak_pA", "delta_p", "settling_s", "min_pA", "min_pB", "energy_J")


@dataclass(frozen=True)
class StudyResult:
    """Runs of one study.

    Attributes
    ----------
    name : str
        Figure(s) reproduced.
    runs : dict
        Label -> SimResult.
    summary : pandas.DataFrame
        Columns run, peak_pA (Pa), delta_p (-), settling_s (s), min_pA (Pa), min_pB (Pa),
        energy_J (J).
    """

    name: str
    runs: dict
    summary: pd.DataFrame


def _summary(runs: dict[str, SimResult]) -> pd.DataFrame:
    rows = []
    for label, r in runs.items():
        m = r.metrics
        rows.append({"run": label, "peak_pA": m.peak_pA, "delta_p": m.delta_p,
                     "settling_s": m.settling_s, "min_pA": m.min_pA, "min_pB": m.min_pB,
                     "energy_J": m.energy_J})
    return pd.DataFrame(rows, columns=list(SUMMARY_COLUMNS))


def _damped_and_undamped(params: HSDParams, prof, *, u: float,
                         options: ModelOptions | None, first: str) -> dict[str, SimResult]:
    """The same load run with the damper at command u (V) and without it (dict order:
    ``first`` first, as the study's summary lists them)."""
    runs = {
        "damped": simulate(build_model(params, _opts(options, "passive")), profile=prof, u=u),
        "undamped": simulate(build_model(params, _opts(options, "none")), profile=prof),
    }
    return runs if first == "damped" else {"undamped": runs["undamped"], "damped": runs["damped"]}


def _opts(options: ModelOptions | None, damper: str) -> ModelOptions:
    return replace(options or ModelOptions(), damper=damper)


def figures_11_13(params: HSDParams | None = None, *, F: float = 1000.0, u: float = 5.0,
                  t_end: float = 3.0, options: ModelOptions | None = None) -> StudyResult:
    """Undamped vs damped y, dy/dt and p_L for a pulse shock at y_s (Figs. 11-13).

    The shock is a rectangular pulse of height F from 0.1 s to 0.3 s (assumption).

    Parameters
    ----------
    params : HSDParams, optional
        Default ``HSDParams()``; its ``load.W`` (N) is the static load.
    F : float
        Pulse height, N.
    u : float
        Valve command of the damped run(s), V.
    t_end : float
        Run length, s.
    options : ModelOptions, optional
        Model options (default ``ModelOptions()``); ``damper`` is set per run.

    Returns
    -------
    StudyResult
        Runs "undamped" (no damper) and "damped" and their summary (SI).

    Raises
    ------
    ParameterError, LimitError, SolverError
        As :func:`hydraulics.simulate.simulate` (bad inputs, command outside
        0..u_max, non-converged or cavitating run).
    """
    params = params or HSDParams()
    prof = profiles.pulse(amplitude=F, start=0.1, duration=0.2, W=params.load.W, t_end=t_end)
    runs = _damped_and_undamped(params, prof, u=u, options=options, first="undamped")
    return StudyResult("Figures 11-13", runs, _summary(runs))


def figure_14(params: HSDParams | None = None, *, forces=(500.0, 1000.0, 2000.0, 4000.0),
              u: float = 5.0, t_end: float = 3.0,
              options: ModelOptions | None = None) -> StudyResult:
    """Damped p_L for several shock forces (Fig. 14).

    Each shock is a rectangular pulse from 0.1 s to 0.3 s (assumption).

    Parameters
    ----------
    params : HSDParams, optional
        Default ``HSDParams()``; its ``load.W`` (N) is the static load.
    forces : sequence of float
        Pulse heights, N.
    u : float
        Valve command of the damped run(s), V.
    t_end : float
        Run length, s.
    options : ModelOptions, optional
        Model options (default ``ModelOptions()``); ``damper`` is set per run.

    Returns
    -------
    StudyResult
        Runs labelled "F=<F>N" and their summary (SI).

    Raises
    ------
    ParameterError, LimitError, SolverError
        As :func:`hydraulics.simulate.simulate` (bad inputs, command outside
        0..u_max, non-converged or cavitating run).
    """
    params = params or HSDParams()
    model = build_model(params, _opts(options, "passive"))
    runs = {f"F={F:g}N": simulate(model, profile=profiles.pulse(
        amplitude=F, start=0.1, duration=0.2, W=params.load.W, t_end=t_end), u=u)
        for F in forces}
    return StudyResult("Figure 14", runs, _summary(runs))


def figure_15(params: HSDParams | None = None, *, seed: int = profiles.DEFAULT_SEED,
              u: float = 5.0, t_end: float = 5.0,
              options: ModelOptions | None = None) -> StudyResult:
    """Damped and undamped response to an irregular shock sequence (Fig. 15).

    The shocks are ``loads.profiles.irregular(seed=seed)`` (assumption: random
    rectangular pulses, -1..1 kN, 0.01-0.2 s).

    Parameters
    ----------
    params : HSDParams, optional
        Default ``HSDParams()``; its ``load.W`` (N) is the static load.
    seed : int
        Random seed of the shock sequence.
    u : float
        Valve command of the damped run(s), V.
    t_end : float
        Run length, s.
    options : ModelOptions, optional
        Model options (default ``ModelOptions()``); ``damper`` is set per run.

    Returns
    -------
    StudyResult
        Runs "damped" and "undamped" (no damper) and their summary (SI).

    Raises
    ------
    ParameterError, LimitError, SolverError
        As :func:`hydraulics.simulate.simulate` (bad inputs, command outside
        0..u_max, non-converged or cavitating run).
    """
    params = params or HSDParams()
    prof = profiles.irregular(seed=seed, W=params.load.W, t_end=t_end)
    runs = _damped_and_undamped(params, prof, u=u, options=options, first="damped")
    return StudyResult("Figure 15", runs, _summary(runs))


def figure_16(params: HSDParams | None = None, *, F: float = 1000.0, u: float = 5.0,
              t_end: float = 3.0, options: ModelOptions | None = None) -> StudyResult:
    """Instantaneous rise and fall of the shock force (Fig. 16).

    The shock is ``loads.profiles.risefall``: +F from 0.1 s, -F from 0.3 s, zero from
    0.5 s (assumption: the figure's curve is not in the text).

    Parameters
    ----------
    params : HSDParams, optional
        Default ``HSDParams()``; its ``load.W`` (N) is the static load.
    F : float
        Height of the rise (and depth of the fall), N.
    u : float
        Valve command of the damped run(s), V.
    t_end : float
        Run length, s.
    options : ModelOptions, optional
        Model options (default ``ModelOptions()``); ``damper`` is set per run.

    Returns
    -------
    StudyResult
        Runs "damped" and "undamped" (no damper) and their summary (SI).

    Raises
    ------
    ParameterError, LimitError, SolverError
        As :func:`hydraulics.simulate.simulate` (bad inputs, command outside
        0..u_max, non-converged or cavitating run).
    """
    params = params or HSDParams()
    prof = profiles.risefall(amplitude=F, start=0.1, duration=0.2, W=params.load.W, t_end=t_end)
    runs = _damped_and_undamped(params, prof, u=u, options=options, first="damped")
    return StudyResult("Figure 16", runs, _summary(runs))


def all_studies(params: HSDParams | None = None) -> dict[str, StudyResult]:
    """Every study with its defaults, by figure name."""
    return {s.name: s for s in (figures_11_13(params), figure_14(params), figure_15(params),
                                figure_16(params))}
