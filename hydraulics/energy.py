"""Energy balance and conserved quantities of the actuator + damper model (docs/model.md §4).

Power balance of the model (gauge pressures, so every "pressure energy" is counted
relative to the atmosphere, consistently with the model)::

    F_L v = d/dt [ 1/2 m v^2 + 1/2 L_h qc^2 + E_oil + E_oil_acc + E_gas ]
            + dp_v qc + R_h qc^2 + b v^2 + D_line

* constant volumes: E_oil = 1/2 C_A pA^2 + 1/2 C_B pB^2, E_oil_acc = 0, D_line = 0;
  the identity is exact for the model's equations.
* varying volumes (the mass-balance form of Eqs. 37-40, oil density
  rho = rho_ref exp(p/K)): E_oil = V_A phi(pA) + V_B phi(pB) and
  E_oil_acc = V_oil(pa) phi(pa), with phi(p) = K (exp(p/K) - 1) - p the barotropic
  compression energy per unit volume. Chamber A then emits exactly the enthalpy flux
  m_dot h(pA) of the oil it loses and the accumulator (oil + gas) takes in exactly
  m_dot h(pa); the volumetric line equation L_h dqc/dt = pA - pa - ... carries
  qc (pA - pa) instead of m_dot (h(pA) - h(pa)) = qc K expm1((pA - pa)/K). The
  difference, D_line = qc [K expm1(dp/K) - dp] with dp = pA - pa (about
  qc dp^2 / (2 K), i.e. dp/(2K) ~ 1e-4 of the valve loss), is the energy defect of
  the incompressible line model; it is reported as ``line_defect`` so that the
  balance closes to integration accuracy. (Leaving out E_oil_acc and D_line, the
  balance closes only to O(pA/K) ~ 0.6 %: the compression energy the oil carries
  through the port is then unaccounted.)

E_gas(pa) = int p dV_oil(p) along the accumulator's oil-volume law.

Conserved quantities: constant volumes: C_A pA - A_A y + V_oil(pa) (= C_A pA + C_a pa -
A_A y with the constant C_a) and C_B pB + A_B y; varying volumes: the oil mass (over
rho_ref) exp(pA/K) V_A(y) + exp(pa/K) V_oil(pa) and exp(pB/K) V_B(y).
"""

from __future__ import annotations

import numpy as np

from hydraulics.build_cache import compiled
from hydraulics.horizon import map_rows
from hydraulics.plant import Plant


def _cumtrapz(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = np.zeros_like(y, dtype=float)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


def gas_energy(model: Plant, pa: np.ndarray, *, p_ref: float, nodes: int = 64,
               leg: int = 0) -> np.ndarray:
    """Gas energy int_{p_ref}^{pa} p dV_oil(p) of a leg's accumulator, J.

    :meth:`hydraulics.leg.LegSubsystem.gas_energy` of ``model.legs[leg]``.

    Parameters
    ----------
    model : Plant
        The plant (its leg's accumulator law).
    pa : array_like
        Accumulator gas pressures, Pa gauge (scalar or 1-D).
    p_ref : float
        Reference pressure at which the energy is zero, Pa gauge.
    nodes : int
        Number of Gauss-Legendre nodes per integral.
    leg : int
        Index of the leg (0 for the one-leg plant).

    Returns
    -------
    ndarray (N,)
        Energy taken in by the accumulator from p_ref to each pa, J (negative below
        p_ref).
    """
    return model.legs[leg].gas_energy(pa, p_ref=p_ref, nodes=nodes)


def dissipated_energy(model: Plant, *, t: np.ndarray, x: np.ndarray,
                      outputs: np.ndarray, compile: bool = False,
                      loads: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Cumulative dissipated energy, J, by the trapezoidal rule on the samples.

    Summed over the plant's legs: the tube and viscous terms from the plant's
    ``power`` function, the valve's from the run's ``P_valve`` outputs (they depend
    on the command the run used).

    Parameters
    ----------
    model : Plant
        The plant that produced the run (any plant; the one-leg ``HSDModel``).
    t : ndarray (N,)
        Sample times, s.
    x : ndarray (N, nx)
        States per sample, SI, ordered as ``model.state_names`` (m, m/s, Pa gauge,
        Pa gauge[, m^3/s, Pa gauge[, V]]).
    outputs : ndarray (N, 6)
        Model outputs (``model.output_names``); column 5, P_valve, W, is the valve power.
    compile : bool
        Evaluate the power terms through a map compiled to C (worth it for long runs).
    loads : ndarray (N, nF), optional
        The run's loads (needed by a load that dissipates itself: the feet's contact
        damping depends on their static force); default zeros.

    Returns
    -------
    dict
        ``valve`` (dp_v qc), ``tube`` (R_h qc^2), ``viscous`` (b v^2), ``contact``
        (the load's own damping, when it has any), ``total``; arrays (N,).
    """
    if loads is None:
        P = _mapped(model, "power_map", model.power, x, zeros_inputs=True, compile=compile)
    else:
        n = x.shape[0]
        P = map_rows(model.power, [x, np.zeros((n, model.nu)),
                                   np.asarray(loads, dtype=float).reshape(n, -1)],
                     cache=model.cache, key=("power_map_loads", bool(compile)),
                     compile=compiled if compile else None)
    names = model.power_names
    total = {}
    body = [i for i, n in enumerate(names) if n in getattr(model.load, "power_names", ())]
    for kind in ("tube", "viscous", "tank"):
        cols = [i for i, n in enumerate(names) if n.split(".")[-1] == kind]
        if cols or kind != "tank":
            total[kind] = _cumtrapz(t, P[:, cols].sum(axis=1))
    # the valve's power depends on the command: from the run's outputs (P_valve of each leg)
    vcols = [i for i, n in enumerate(model.output_names) if n.split(".")[-1] == "P_valve"]
    passive = "qc" in {n.split(".")[-1] for n in model.state_names}
    valve = _cumtrapz(t, outputs[:, vcols].sum(axis=1)) if passive else np.zeros(t.shape)
    out = {"valve": valve, "tube": total["tube"], "viscous": total["viscous"]}
    if "tank" in total:
        out["tank"] = total["tank"]
    if body:
        out["contact"] = _cumtrapz(t, P[:, body].sum(axis=1))
    out["total"] = sum(out.values())
    return out


def _mapped(model, key: str, fun, x: np.ndarray, *, zeros_inputs: bool = False,
            compile: bool = False) -> np.ndarray:
    """``fun`` at every row of x (N, nx), (N, n_out); zero inputs and loads if asked;
    the map compiled to C (once per plant) when ``compile``."""
    x = np.asarray(x, dtype=float)
    args = [x]
    if zeros_inputs:
        n = x.shape[0]
        args += [np.zeros((n, model.nu)), np.zeros((n, model.nF))]
    return map_rows(fun, args, cache=model.cache, key=(key, bool(compile)),
                    compile=compiled if compile else None)


def _leg_motion(model: Plant, x: np.ndarray) -> np.ndarray:
    """Each leg's axial (y_1..y_n, v_1..v_n) per sample, (N, 2 n)."""
    return _mapped(model, "leg_motion_map", model.leg_motion, x)


def stored_energy(model: Plant, x: np.ndarray, *, pa_ref: float | None = None,
                  loads: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Stored energies, J, per sample (module docstring), summed over the plant's legs.

    Parameters
    ----------
    model : Plant
        The plant that produced the run (any plant; the one-leg ``HSDModel``).
    x : ndarray (N, nx)
        States per sample, SI, ordered as ``model.state_names``.
    pa_ref : float, optional
        Gas pressure at which the gas energy is zero, Pa gauge (default each
        accumulator's first sample).
    loads : ndarray (N, nF), optional
        The run's loads, for a load with its own stored energy (the feet's contact
        springs, whose static compression is a load channel).

    Returns
    -------
    dict
        ``kinetic`` (the bodies'), ``line``, ``oil`` (chambers A + B), ``oil_acc`` (the
        oil on the accumulator's oil side; nonzero only with varying volumes, where the
        model treats that oil as compressible) and ``gas``; arrays (N,).
    """
    x = np.asarray(x, dtype=float)
    nb = len(model.load.state_names)
    out = {"kinetic": model.load.kinetic_energy(x[:, :nb])}
    if hasattr(model.load, "stored_energy"):
        out.update(model.load.stored_energy(x[:, :nb], loads))
    yv = _leg_motion(model, x)
    for i, (leg, sl) in enumerate(zip(model.legs, model.leg_slices, strict=True)):
        for k, arr in leg.stored_energy(yv[:, i], x[:, sl], pa_ref=pa_ref).items():
            out[k] = out.get(k, 0.0) + arr
    return out


def line_defect(model: Plant, *, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Cumulative energy defect of the volumetric line equation, J (module docstring).

    int q_c [K expm1((p_A - p_a)/K) - (p_A - p_a)] dt by the trapezoidal rule, summed over
    the legs; zero with constant volumes or without damper (where the balance is exact).

    Parameters
    ----------
    model : Plant
        The plant that produced the run.
    t : ndarray (N,)
        Sample times, s.
    x : ndarray (N, nx)
        States per sample, SI, ordered as ``model.state_names``.

    Returns
    -------
    ndarray (N,)
        Cumulative defect from t[0], J.
    """
    x = np.asarray(x, dtype=float)
    power = sum(leg.line_defect_power(x[:, sl])
                for leg, sl in zip(model.legs, model.leg_slices, strict=True))
    return _cumtrapz(t, power)


def energy_balance(model: Plant, *, t: np.ndarray, x: np.ndarray, outputs: np.ndarray,
                   F_L: np.ndarray) -> dict[str, float]:
    """Energy balance over a run, J: the loads' work = stored changes + dissipation.

    Parameters
    ----------
    model : Plant
        The plant that produced the run (any plant; the one-leg ``HSDModel``).
    t : ndarray (N,)
        Sample times, s.
    x : ndarray (N, nx)
        States per sample, SI, ordered as ``model.state_names`` (m, m/s, Pa gauge,
        Pa gauge[, m^3/s, Pa gauge[, V]]).
    outputs : ndarray (N, 6)
        Model outputs (``model.output_names``; P_valve, W, in column 5).
    F_L : ndarray (N,) or (N, nF)
        External loads (``model.load_names``), N.

    Returns
    -------
    dict
        ``work`` (the integral of the loads' input power; F_L v for the moving mass), the changes ``d_kinetic``, ``d_line``, ``d_oil``,
        ``d_gas``, ``d_oil_acc``, the dissipated ``valve``, ``tube``, ``viscous``, the
        ``line_defect`` of the volumetric line equation (module docstring), the
        ``residual`` = work - (changes + dissipated + line_defect) and ``relative`` =
        |residual| / (dissipated + sum of |changes|).
    """
    x = np.asarray(x, dtype=float)
    F = np.asarray(F_L, dtype=float).reshape(x.shape[0], -1)
    P_in = map_rows(model.power, [x, np.zeros((x.shape[0], model.nu)), F],
                    cache=model.cache, key=("power_in_map",))[:, 0]
    work = float(_cumtrapz(t, P_in)[-1])
    if hasattr(model.load, "extra_work"):
        # work the loads' power does not carry (the robot's changing inertia on the platform)
        work += model.load.extra_work(t, x[:, :len(model.load.state_names)], F)
    st = stored_energy(model, x, loads=F)
    diss = dissipated_energy(model, t=t, x=x, outputs=outputs, loads=F)
    out = {"work": work}
    for k, arr in st.items():
        out["d_" + k] = float(arr[-1] - arr[0])
    kinds = [k for k in diss if k != "total"]
    for k in kinds:
        out[k] = float(diss[k][-1])
    out["line_defect"] = float(line_defect(model, t=t, x=x)[-1])
    changes = sum(out["d_" + k] for k in st)
    dissipated = sum(out[k] for k in kinds)
    out["residual"] = work - changes - dissipated - out["line_defect"]
    scale = dissipated + sum(abs(out["d_" + k]) for k in st)
    out["relative"] = abs(out["residual"]) / scale if scale > 0 else 0.0
    return out


def invariants(model: Plant, x: np.ndarray) -> dict[str, np.ndarray]:
    """Conserved quantities per sample (m^3), see the module docstring.

    Evaluated from the plant's ``invariants`` function (two per leg with a locked rod
    side, named ``side_A``, ``side_B``, prefixed ``leg<i>.`` with several legs).

    Parameters
    ----------
    model : Plant
        The plant that produced the run (any plant; the one-leg ``HSDModel``).
    x : ndarray (N, nx)
        States per sample, SI, ordered as ``model.state_names`` (m, m/s, Pa gauge,
        Pa gauge[, m^3/s, Pa gauge[, V]]).

    Returns
    -------
    dict
        ``side_A`` (chamber A + tube + accumulator oil side; only with the damper:
        otherwise chamber A alone) and ``side_B``, arrays (N,).
    """
    c = _mapped(model, "invariants_map", model.invariants, np.asarray(x, dtype=float))
    return {name: c[:, i] for i, name in enumerate(model.invariant_names)}
