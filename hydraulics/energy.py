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

from hydraulics.horizon import map_rows
from hydraulics.integrator import compiled
from hydraulics.model import HSDModel
from hydraulics.plant import Plant


def _cumtrapz(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = np.zeros_like(y, dtype=float)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


def _volumes(model: HSDModel, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = model.params
    act = p.actuator
    if model.options.volumes == "varying":
        return (act.V_A0 + p.A_A * (act.y_s - y), act.V_B0 + p.A_B * (act.h - act.y_s + y))
    return (np.full(y.shape, float(p.V_A(0.0))), np.full(y.shape, float(p.V_B(0.0))))


def _V_oil(model: HSDModel, pa: np.ndarray) -> np.ndarray:
    return np.asarray(model.oil_volume_acc.map(pa.size)(pa.reshape(1, -1)), dtype=float).ravel()


def gas_energy(model: HSDModel, pa: np.ndarray, *, p_ref: float, nodes: int = 64) -> np.ndarray:
    """Gas energy int_{p_ref}^{pa} p dV_oil(p) for each entry of ``pa``, J.

    Integrated by parts, [p V_oil] - int V_oil dp, with Gauss-Legendre quadrature of
    the (smooth) oil-volume law ``model.oil_volume_acc``.

    Parameters
    ----------
    model : HSDModel
        The model that produced the run (its parameters and options select the
        volume, accumulator and damper laws).
    pa : array_like
        Accumulator gas pressures, Pa gauge (scalar or 1-D).
    p_ref : float
        Reference pressure at which the energy is zero, Pa gauge.
    nodes : int
        Number of Gauss-Legendre nodes per integral.

    Returns
    -------
    ndarray (N,)
        Energy taken in by the accumulator from p_ref to each pa, J (negative below
        p_ref).
    """
    pa = np.atleast_1d(np.asarray(pa, dtype=float))
    xg, wg = np.polynomial.legendre.leggauss(nodes)
    half = 0.5 * (pa - p_ref)
    mid = 0.5 * (pa + p_ref)
    pts = mid[:, None] + half[:, None] * xg[None, :]
    Vq = _V_oil(model, pts.ravel()).reshape(pts.shape)
    integral = half * (Vq @ wg)
    return pa * _V_oil(model, pa) - p_ref * _V_oil(model, np.array([p_ref]))[0] - integral


def dissipated_energy(model: Plant, *, t: np.ndarray, x: np.ndarray,
                      outputs: np.ndarray, compile: bool = False) -> dict[str, np.ndarray]:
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

    Returns
    -------
    dict
        ``valve`` (dp_v qc), ``tube`` (R_h qc^2), ``viscous`` (b v^2), ``total``;
        arrays (N,).
    """
    P = _mapped(model, "power_map", model.power, x, zeros_inputs=True, compile=compile)
    names = model.power_names
    total = {}
    for kind in ("tube", "viscous"):
        cols = [i for i, n in enumerate(names) if n.split(".")[-1] == kind]
        total[kind] = _cumtrapz(t, P[:, cols].sum(axis=1))
    # the valve's power depends on the command: from the run's outputs (P_valve of each leg)
    vcols = [i for i, n in enumerate(model.output_names) if n.split(".")[-1] == "P_valve"]
    passive = "qc" in {n.split(".")[-1] for n in model.state_names}
    valve = _cumtrapz(t, outputs[:, vcols].sum(axis=1)) if passive else np.zeros(t.shape)
    return {"valve": valve, "tube": total["tube"], "viscous": total["viscous"],
            "total": valve + total["tube"] + total["viscous"]}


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


def _phi(p: np.ndarray, K: float) -> np.ndarray:
    """Barotropic compression energy per unit volume K (exp(p/K) - 1) - p, J/m^3."""
    return K * np.expm1(p / K) - p


def stored_energy(model: HSDModel, x: np.ndarray, *, pa_ref: float | None = None) -> dict[str, np.ndarray]:
    """Stored energies, J, per sample (module docstring).

    Parameters
    ----------
    model : HSDModel
        The model that produced the run (its parameters and options select the
        volume, accumulator and damper laws).
    x : ndarray (N, nx)
        States per sample, SI, ordered as ``model.state_names`` (m, m/s, Pa gauge,
        Pa gauge[, m^3/s, Pa gauge[, V]]).
    pa_ref : float, optional
        Gas pressure at which the gas energy is zero, Pa gauge (default the first
        sample's pa).

    Returns
    -------
    dict
        ``kinetic``, ``line``, ``oil`` (chambers A + B), ``oil_acc`` (the oil on the
        accumulator's oil side; nonzero only with varying volumes, where the model
        treats that oil as compressible) and ``gas`` (counted from ``pa_ref``,
        default the first sample's pa); arrays (N,).
    """
    p = model.params
    K = p.oil.K
    y, v, pA, pB = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    V_A, V_B = _volumes(model, y)
    if model.options.volumes == "varying":
        oil = V_A * _phi(pA, K) + V_B * _phi(pB, K)
    else:
        oil = 0.5 * V_A / K * pA**2 + 0.5 * V_B / K * pB**2
    out = {"kinetic": 0.5 * p.load.m * v**2, "oil": oil}
    if model.options.damper == "passive":
        qc, pa = x[:, 4], x[:, 5]
        out["line"] = 0.5 * p.L_h * qc**2
        out["gas"] = gas_energy(model, pa, p_ref=float(pa[0]) if pa_ref is None else pa_ref)
        if model.options.volumes == "varying":
            out["oil_acc"] = _V_oil(model, pa) * _phi(pa, K)
        else:
            out["oil_acc"] = np.zeros_like(v)
    else:
        out["line"] = np.zeros_like(v)
        out["gas"] = np.zeros_like(v)
        out["oil_acc"] = np.zeros_like(v)
    return out


def line_defect(model: HSDModel, *, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Cumulative energy defect of the volumetric line equation, J (module docstring).

    int qc [K expm1((pA - pa)/K) - (pA - pa)] dt by the trapezoidal rule; zero with
    constant volumes or without damper (where the model's balance is exact).

    Parameters
    ----------
    model : HSDModel
        The model that produced the run (its parameters and options select the
        volume, accumulator and damper laws).
    t : ndarray (N,)
        Sample times, s.
    x : ndarray (N, nx)
        States per sample, SI, ordered as ``model.state_names`` (m, m/s, Pa gauge,
        Pa gauge[, m^3/s, Pa gauge[, V]]).

    Returns
    -------
    ndarray (N,)
        Cumulative defect from t[0], J.
    """
    if model.options.damper != "passive" or model.options.volumes != "varying":
        return np.zeros(t.shape)
    dp = x[:, 2] - x[:, 5]
    return _cumtrapz(t, x[:, 4] * _phi(dp, model.params.oil.K))


def energy_balance(model: HSDModel, *, t: np.ndarray, x: np.ndarray, outputs: np.ndarray,
                   F_L: np.ndarray) -> dict[str, float]:
    """Energy balance over a run, J.

    Parameters
    ----------
    model : HSDModel
        The model that produced the run (its parameters and options select the
        volume, accumulator and damper laws).
    t : ndarray (N,)
        Sample times, s.
    x : ndarray (N, nx)
        States per sample, SI, ordered as ``model.state_names`` (m, m/s, Pa gauge,
        Pa gauge[, m^3/s, Pa gauge[, V]]).
    outputs : ndarray (N, 6)
        Model outputs (``model.output_names``; P_valve, W, in column 5).
    F_L : ndarray (N,)
        Total load along the cylinder axis, N.

    Returns
    -------
    dict
        ``work`` (int F_L v dt), the changes ``d_kinetic``, ``d_line``, ``d_oil``,
        ``d_gas``, ``d_oil_acc``, the dissipated ``valve``, ``tube``, ``viscous``, the
        ``line_defect`` of the volumetric line equation (module docstring), the
        ``residual`` = work - (changes + dissipated + line_defect) and ``relative`` =
        |residual| / (dissipated + sum of |changes|).
    """
    work = float(_cumtrapz(t, F_L * x[:, 1])[-1])
    st = stored_energy(model, x)
    diss = dissipated_energy(model, t=t, x=x, outputs=outputs)
    out = {"work": work}
    for k, arr in st.items():
        out["d_" + k] = float(arr[-1] - arr[0])
    for k in ("valve", "tube", "viscous"):
        out[k] = float(diss[k][-1])
    out["line_defect"] = float(line_defect(model, t=t, x=x)[-1])
    changes = sum(out["d_" + k] for k in st)
    dissipated = out["valve"] + out["tube"] + out["viscous"]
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
