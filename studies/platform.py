"""The platform's studies: the coupled platform against four isolated legs under the
same split load, and the leg circuits (rod side locked or to tank, precharge as filed or
set from the static pressure) compared on one case.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from hydraulics.model import ModelOptions
from hydraulics.params import HSDParams
from hydraulics.platform_sim import (
    PlatformRun,
    commands_per_leg,
    each_leg_params,
    leg_params,
    quasi_static_stiffness,
    simulate_platform,
)
from machine.case import PlatformCase
from machine.platform import Platform

COMPARE_UNITS = {"scenario": "-", "leg": "-", "model": "-", "peak_foot_N": "N", "delta_p": "-",
                 "peak_dy_m": "m", "min_pB": "Pa gauge", "lift_off_s": "s",
                 "peak_tool_err_m": "m", "accumulator_margin_Pa": "Pa"}


def coupled_vs_isolated(*, name: str, platform: Platform, case: PlatformCase,
                        params: HSDParams | None = None, u=5.0, damper: str = "passive",
                        feet=None, rod_side: str = "locked", precharge=None,
                        run: PlatformRun | None = None, coupling: str | None = None,
                        gas_temperature: float | None = None, operating_point=None):
    """The coupled platform against each leg alone on the quasi-static split, one case.

    The isolated legs: the one-leg model (m = W/g, :meth:`HSDParams.for_leg`) on each
    leg's share of the same generalised force by the least-squares split
    (``machine.split``), with the same valve command, circuit and precharge. ``run``: the
    coupled run of these settings when it is already computed; ``coupling``: the robot's,
    ``gas_temperature`` (K) the accumulators' (:func:`hydraulics.platform_sim.simulate_platform`);
    ``operating_point`` (:class:`controllers.operating_point.OperatingPoint`, default the
    paper's assumed point): the coupled run starts from it, and each isolated leg carries
    its leveled load with its stroke and rod-side pressure (the split's change from the
    static load on top).

    Returns
    -------
    pandas.DataFrame
        One row per (leg, model): scenario, leg, model (``coupled`` | ``isolated``),
        peak_foot_N (N), delta_p (-), peak_dy_m (m), min_pB (Pa gauge), lift_off_s (s:
        time off the ground, coupled; time the split's leg force is not in compression,
        isolated), peak_tool_err_m (m, coupled only; NaN for isolated rows),
        accumulator_margin_Pa (the least p_A minus the precharge at the gas temperature,
        Pa; at or below zero the accumulator takes no oil; NaN without dampers).
    """
    from hydraulics.model import build_model
    from hydraulics.simulate import simulate
    from loads.profiles import LoadProfile
    from machine.split import split_matrix

    params = HSDParams() if params is None else params
    cmds = commands_per_leg(u, 1, platform.n_legs)[0]
    start = {} if operating_point is None else operating_point.run_arguments(
        platform=platform, Q_static=case.Q_static)
    if run is None:
        run = simulate_platform(platform=platform, case=case, params=params, damper=damper,
                                u=cmds, feet=feet, rod_side=rod_side, precharge=precharge,
                                coupling=coupling, gas_temperature=gas_temperature, **start)
    dt = float(run.t[1] - run.t[0])
    yv = np.asarray(run.plant.leg_motion.map(run.t.size)(run.x.T)).T
    n = platform.n_legs
    off = np.zeros(n)
    for lo in run.lift_offs:
        off[lo["leg"] - 1] += lo["t_end_s"] - lo["t_start_s"] + dt
    rows = []
    for i in range(n):
        pA, pB = run.state(f"leg{i + 1}.pA"), run.state(f"leg{i + 1}.pB")
        rows.append({"scenario": name, "leg": i + 1, "model": "coupled",
                     "peak_foot_N": float(run.foot[:, i].max()),
                     "delta_p": float((pA.max() - pA[0]) / pA[0]),
                     "peak_dy_m": float(np.abs(yv[:, i] - yv[0, i]).max()),
                     "min_pB": float(pB.min()), "lift_off_s": float(off[i]),
                     "peak_tool_err_m": float(run.tool_err.max()) if run.tool_err is not None
                     else float("nan"),
                     "accumulator_margin_Pa": float(pA.min() - run.plant.legs[i].params
                                                    .accumulator.p0)
                     if damper == "passive" else float("nan")})
    S = split_matrix(leg_xy=platform.leg_xy, inclination=platform.inclination_array,
                     weights=platform.weights_array)
    down = np.array([-1.0, 1.0, 1.0])
    axial = (case.Q * down) @ S.T
    ls = run.static.least_squares
    if operating_point is None:
        W = ls
        legs_params = leg_params(params, static_forces=W, rod_side=rod_side,
                                 precharge=precharge, gas_temperature=gas_temperature)
    else:
        W = np.asarray(run.static.forces, dtype=float)
        legs_params = each_leg_params(params, static_forces=W, rod_side=rod_side,
                                      precharge=precharge, gas_temperature=gas_temperature,
                                      leg_changes=start["leg_changes"])
    keep = case.t <= run.t[-1] + 1e-12  # the coupled run's horizon
    for i in range(n):
        p = legs_params[i].for_leg(W[i])
        prof = LoadProfile(t=case.t[keep], W=float(W[i]), F=axial[keep, i] - ls[i])
        model = build_model(p, ModelOptions(damper=damper, rod_side=rod_side))
        sim = simulate(model, profile=prof, u=float(cmds[i]) if damper == "passive" else 0.0)
        rows.append({"scenario": name, "leg": i + 1, "model": "isolated",
                     "peak_foot_N": float(axial[keep, i].max()),
                     "delta_p": sim.metrics.delta_p, "peak_dy_m": sim.metrics.peak_dy_m,
                     "min_pB": sim.metrics.min_pB,
                     "lift_off_s": float(np.sum(axial[keep, i] <= 0) * dt),
                     "peak_tool_err_m": float("nan"),
                     "accumulator_margin_Pa": float(sim.state("pA").min() - p.accumulator.p0)
                     if damper == "passive" else float("nan")})
    cols = ["scenario", "leg", "model", "peak_foot_N", "delta_p", "peak_dy_m", "min_pB",
            "lift_off_s", "peak_tool_err_m", "accumulator_margin_Pa"]
    return pd.DataFrame(rows, columns=cols).sort_values(["leg", "model"], kind="stable") \
        .reset_index(drop=True)





def coupling_study(*, name: str, platform: Platform, case: PlatformCase,
                   params: HSDParams | None = None, u=5.0, feet=None, rod_side: str = "locked",
                   precharge=None) -> pd.DataFrame:
    """The robot riding the platform (two-way) against its fixed-base reaction alone
    (one-way), one case: each leg's pressure rise, deflection and peak force, the tool's
    peak error and its error at each placement.

    Returns
    -------
    pandas.DataFrame
        One row per (coupling, leg): scenario, coupling, leg, delta_p (-), peak_dy_m (m),
        peak_foot_N (N), tool_err_peak_m (m), placement_err_max_m (m, NaN without
        placements), placement_err_m (list, m, per brick).
    """
    params = HSDParams() if params is None else params
    rows = []
    for coupling in ("one-way", "two-way"):
        run = simulate_platform(platform=platform, case=case, params=params, u=u, feet=feet,
                                rod_side=rod_side, precharge=precharge, coupling=coupling)
        yv = np.asarray(run.plant.leg_motion.map(run.t.size)(run.x.T)).T
        err = run.tool_err
        places = [p["tool_err_m"] for p in run.placements]
        for i in range(platform.n_legs):
            pA = run.state(f"leg{i + 1}.pA")
            rows.append({"scenario": name, "coupling": coupling, "leg": i + 1,
                         "delta_p": float((pA.max() - pA[0]) / pA[0]),
                         "peak_dy_m": float(np.abs(yv[:, i] - yv[0, i]).max()),
                         "peak_foot_N": float(run.foot[:, i].max()),
                         "tool_err_peak_m": float(err.max()) if err is not None else np.nan,
                         "placement_err_max_m": float(max(places)) if places else np.nan,
                         "placement_err_m": places})
    return pd.DataFrame(rows)


#: The leg circuits of :func:`circuit_study`: (rod side, precharge).
CIRCUITS = (("locked", None), ("locked", "auto"), ("tank", None), ("tank", "auto"))


def circuit_study(*, platform: Platform, case: PlatformCase, params: HSDParams | None = None,
                  u: float = 5.0, feet=None, circuits=CIRCUITS,
                  coupling: str | None = None):
    """The platform with each leg circuit: sag, tool error, pressure rise, cavitation margin.

    Parameters
    ----------
    platform, case, params, u, feet, coupling
        As :func:`simulate_platform`.
    circuits : sequence of (rod_side, precharge)
        Default :data:`CIRCUITS`: locked or to tank, the parameters' precharge or
        ``"auto"``.

    Returns
    -------
    pandas.DataFrame
        One row per circuit: rod_side, precharge, p0_MPa (the legs' range), sag_mm_per_kN
        (quasi-static, valve open, the softest leg), f_heave_hz (sqrt(sum k cos^2 / M) /
        2 pi, M the moving mass: with two-way coupling the platform's and the robot's at
        t = 0), accumulator_active (precharge below every leg's static p_A),
        delta_p_worst (-), peak_tool_err_mm, peak_dy_mm (worst leg), min_pB_MPa,
        cavitation_margin_MPa (least absolute chamber pressure above the vapour
        pressure), error (why a run failed, else empty).
    """
    from hydraulics.simulate import CavitationError

    params = HSDParams() if params is None else params
    rows = []
    for rod, pre in circuits:
        row = {"rod_side": rod, "precharge": "file" if pre is None else str(pre)}
        try:
            run = simulate_platform(platform=platform, case=case, params=params, u=u,
                                    feet=feet, rod_side=rod, precharge=pre, coupling=coupling)
        except CavitationError as exc:
            rows.append({**row, "error": str(exc)})
            continue
        plant = run.plant
        x0 = run.x[0]
        pA0 = [float(x0[sl][0]) for sl in plant.leg_slices]
        moving = run.coupling.get("supported_mass_kg", run.mass.mass)
        k = [quasi_static_stiffness(leg, pA=pa) for leg, pa in zip(plant.legs, pA0, strict=True)]
        ca = np.cos(platform.inclination_array)
        p0 = [leg.params.accumulator.p0 for leg in plant.legs]
        oil = plant.legs[0].params.oil
        pmin = min(float(run.x[:, i].min()) for i in plant.pressure_index)
        yv = np.asarray(plant.leg_motion.map(run.t.size)(run.x.T)).T[:, :len(plant.legs)]
        dps = [float((run.state(f"leg{i + 1}.pA").max() - pA0[i]) / pA0[i]) for i in range(len(plant.legs))]
        rows.append({**row, "p0_MPa": f"{min(p0) / 1e6:.3g}-{max(p0) / 1e6:.3g}",
                     "sag_mm_per_kN": 1e6 / min(k),
                     "f_heave_hz": float(np.sqrt(np.sum(np.array(k) * ca**2) / moving)
                                         / (2 * np.pi)),
                     "accumulator_active": bool(all(a < b for a, b in zip(p0, pA0, strict=True))),
                     "delta_p_worst": max(dps),
                     "peak_tool_err_mm": float(run.tool_err.max()) * 1e3
                     if run.tool_err is not None else float("nan"),
                     "peak_dy_mm": float(np.abs(yv - yv[0]).max()) * 1e3,
                     "min_pB_MPa": min(float(run.state(f"leg{i + 1}.pB").min())
                                       for i in range(len(plant.legs))) / 1e6,
                     "cavitation_margin_MPa": (pmin + oil.p_atm - oil.p_vapour_abs) / 1e6,
                     "error": ""})
    return pd.DataFrame(rows)


__all__ = ["CIRCUITS", "COMPARE_UNITS", "circuit_study", "coupled_vs_isolated",
           "coupling_study"]
