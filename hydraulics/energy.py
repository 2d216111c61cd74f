"""Energy balance and conserved quantities of the actuator + damper model (MODEL-NOTES 3).

Power balance of the model (gauge pressures, so every "pressure energy" is counted
relative to the atmosphere, consistently with the model)::

    F_L v = d/dt [ 1/2 m v^2 + 1/2 L_h qc^2 + E_oil + E_gas ]
            + dp_v qc + R_h qc^2 + b v^2

with E_oil = 1/2 C_A pA^2 + 1/2 C_B pB^2 for constant volumes (exact for the model)
and the barotropic E = V(y) K (exp(p/K) - 1 - p/K) for varying volumes (exact for the
closed chamber B; chamber A exchanges oil and the model's volumetric line equation
makes the balance hold only to O(p/K) ~ 0.5 % of the energy that crosses the port),
and E_gas(pa) = int p dV_oil(p) along the accumulator's oil-volume law.

Conserved quantities: constant volumes: C_A pA - A_A y + V_oil(pa) (= C_A pA + C_a pa -
A_A y with the constant C_a) and C_B pB + A_B y; varying volumes: the oil mass (over
rho_ref) exp(pA/K) V_A(y) + exp(pa/K) V_oil(pa) and exp(pB/K) V_B(y).
"""

from __future__ import annotations

import numpy as np

from hydraulics.model import HSDModel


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
    """int_{p_ref}^{pa} p dV_oil(p), J, for each entry of ``pa`` (Pa gauge).

    Integrated by parts, [p V_oil] - int V_oil dp, with Gauss-Legendre quadrature of
    the (smooth) oil-volume law.
    """
    pa = np.atleast_1d(np.asarray(pa, dtype=float))
    xg, wg = np.polynomial.legendre.leggauss(nodes)
    half = 0.5 * (pa - p_ref)
    mid = 0.5 * (pa + p_ref)
    pts = mid[:, None] + half[:, None] * xg[None, :]
    Vq = _V_oil(model, pts.ravel()).reshape(pts.shape)
    integral = half * (Vq @ wg)
    return pa * _V_oil(model, pa) - p_ref * _V_oil(model, np.array([p_ref]))[0] - integral


def dissipated_energy(model: HSDModel, *, t: np.ndarray, x: np.ndarray,
                      outputs: np.ndarray) -> dict[str, np.ndarray]:
    """Cumulative dissipated energy, J, by the trapezoidal rule on the samples.

    Returns
    -------
    dict
        ``valve`` (dp_v qc), ``tube`` (R_h qc^2), ``viscous`` (b v^2), ``total``;
        arrays (N,).
    """
    p = model.params
    v = x[:, 1]
    visc = _cumtrapz(t, p.actuator.b * v * v)
    if model.options.damper == "passive":
        qc = x[:, 4]
        valve = _cumtrapz(t, outputs[:, 5])
        tube = _cumtrapz(t, p.R_h * qc * qc)
    else:
        valve = tube = np.zeros_like(visc)
    return {"valve": valve, "tube": tube, "viscous": visc, "total": valve + tube + visc}


def stored_energy(model: HSDModel, x: np.ndarray, *, pa_ref: float | None = None) -> dict[str, np.ndarray]:
    """Stored energies, J, per sample: kinetic, line, oil (chambers A+B), gas.

    ``gas`` is counted from ``pa_ref`` (default the first sample's pa).
    """
    p = model.params
    K = p.oil.K
    y, v, pA, pB = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
    V_A, V_B = _volumes(model, y)
    if model.options.volumes == "varying":
        oil = V_A * K * np.expm1(pA / K) - V_A * pA + V_B * K * np.expm1(pB / K) - V_B * pB
    else:
        oil = 0.5 * V_A / K * pA**2 + 0.5 * V_B / K * pB**2
    out = {"kinetic": 0.5 * p.load.m * v**2, "oil": oil}
    if model.options.damper == "passive":
        qc, pa = x[:, 4], x[:, 5]
        out["line"] = 0.5 * p.L_h * qc**2
        out["gas"] = gas_energy(model, pa, p_ref=float(pa[0]) if pa_ref is None else pa_ref)
    else:
        out["line"] = np.zeros_like(v)
        out["gas"] = np.zeros_like(v)
    return out


def energy_balance(model: HSDModel, *, t: np.ndarray, x: np.ndarray, outputs: np.ndarray,
                   F_L: np.ndarray) -> dict[str, float]:
    """Energy balance over a run, J.

    Returns
    -------
    dict
        ``work`` (int F_L v dt), the changes ``d_kinetic``, ``d_line``, ``d_oil``,
        ``d_gas``, the dissipated ``valve``, ``tube``, ``viscous``, the ``residual`` =
        work - (changes + dissipated) and ``relative`` = |residual| / (dissipated +
        sum of |changes|).
    """
    work = float(_cumtrapz(t, F_L * x[:, 1])[-1])
    st = stored_energy(model, x)
    diss = dissipated_energy(model, t=t, x=x, outputs=outputs)
    out = {"work": work}
    for k, arr in st.items():
        out["d_" + k] = float(arr[-1] - arr[0])
    for k in ("valve", "tube", "viscous"):
        out[k] = float(diss[k][-1])
    changes = sum(out["d_" + k] for k in st)
    dissipated = out["valve"] + out["tube"] + out["viscous"]
    out["residual"] = work - changes - dissipated
    scale = dissipated + sum(abs(out["d_" + k]) for k in st)
    out["relative"] = abs(out["residual"]) / scale if scale > 0 else 0.0
    return out


def invariants(model: HSDModel, x: np.ndarray) -> dict[str, np.ndarray]:
    """Conserved quantities per sample (m^3), see the module docstring.

    Returns
    -------
    dict
        ``side_A`` (chamber A + tube + accumulator oil side; only with the damper:
        otherwise chamber A alone) and ``side_B``, arrays (N,).
    """
    p = model.params
    K = p.oil.K
    y, pA, pB = x[:, 0], x[:, 2], x[:, 3]
    V_A, V_B = _volumes(model, y)
    passive = model.options.damper == "passive"
    Voil = _V_oil(model, x[:, 5]) if passive else np.zeros_like(y)
    if model.options.volumes == "varying":
        side_A = np.exp(pA / K) * V_A + (np.exp(x[:, 5] / K) * Voil if passive else 0.0)
        side_B = np.exp(pB / K) * V_B
    else:
        side_A = V_A / K * pA - p.A_A * y + Voil
        side_B = V_B / K * pB + p.A_B * y
    return {"side_A": side_A, "side_B": side_B}
