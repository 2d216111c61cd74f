"""Frequency analysis of the hydraulic shock damper (paper Sec. 3).

The paper's linear analysis: the hydraulic accumulator circuit (HAC: tube inertance
L_h, tube resistance R_h, gas capacitance C_a of Eq. 6 at the precharge p0) has the
impedance Z_a(j omega) of Eqs. (11)-(17); the damping valve is a resistance R
(Eq. 29) or a first-order lag (Eqs. 27-28); the HSD's pressure ratio is
Z_p = p_A / p_c = 1 + Z_v / Z_a (Eqs. 31-33) and the damping index is
D(omega) = 20 log10 |Z_p| in dB (Eq. 34).

What D does and does not measure (docs/model.md §2)
--------------------------------------------------------
|Z_p| is the ratio of the actuator-side pressure p_A to the pressure p_c behind the
valve, i.e. how much of a pressure oscillation the valve keeps away from the
accumulator. It grows without bound as the valve closes (R -> inf, u -> 0: the
accumulator is cut off), so "higher D = better damping", as the paper reads Figs. 7-8,
is NOT what the time domain shows: a closed-down valve (1 V) gives larger actuator
pressure peaks than an open one (10 V). Judge damping in the time domain (pressure
peak delta_p, ringing, settling). At resonance D is independent of L_h:
D(omega_n) = 20 log10(1 + R/R_h); away from it the physical and the printed (Eq. 3)
inductance differ by tens of dB, so every result records which one it used.

All functions are vectorised with NumPy broadcasting over the angular frequency and
over grids of valve command u and upstream pressure p_A (no Python loops over points).
Units: omega in rad/s, impedances in Pa s/m^3, u in V, pressures in Pa (gauge).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hydraulics.params import HSDParams
from rbs_base.errors import ParameterError

#: Column units of :meth:`FrequencyResult.to_frame` (and of the CLI's CSV).
FREQUENCY_UNITS: dict[str, str] = {
    "omega_rad_s": "rad/s",
    "ratio": "-",
    "u_V": "V",
    "pA_Pa": "Pa",
    "Za_abs": "Pa s/m^3",
    "Za_arg_rad": "rad",
    "Zp_abs": "-",
    "D_dB": "dB",
}

LINEARISATIONS = ("pA", "nominal")
CAPACITANCES = ("eq6", "polytropic")


def _omega_checked(omega) -> np.ndarray:
    w = np.asarray(omega, dtype=float)
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ParameterError(
            "angular frequency omega must be finite and > 0 rad/s "
            "(the accumulator's impedance is infinite at omega = 0)"
        )
    return w


def Z_a(
    omega,
    params: HSDParams | None = None,
    *,
    alpha=None,
    beta=None,
    omega_n=None,
) -> np.ndarray:
    """Impedance of the hydraulic accumulator circuit, Eq. (15).

    Z_a(j omega) = alpha [beta + j (omega/omega_n - omega_n/omega)], which equals the
    series circuit R_h + j omega L_h + 1/(j omega C_a).

    Parameters
    ----------
    omega : array_like
        Angular frequency, rad/s (> 0).
    params : HSDParams, optional
        Source of alpha (Eq. 12, :attr:`HSDParams.alpha_hac`), beta (Eq. 13) and
        omega_n (Eq. 9), with the inductance of ``params.tube.inductance``.
    alpha, beta, omega_n : array_like, optional
        Given instead of ``params``: impedance scale (Pa s/m^3), 2 zeta (-), natural
        frequency (rad/s); broadcast with ``omega`` so grids of HAC parameters can be
        evaluated at once.

    Returns
    -------
    ndarray of complex
        Z_a in Pa s/m^3, broadcast shape of the inputs.
    """
    w = _omega_checked(omega)
    if params is not None:
        if alpha is not None or beta is not None or omega_n is not None:
            raise ParameterError("give either params or (alpha, beta, omega_n), not both")
        alpha, beta, omega_n = params.alpha_hac, params.beta, params.omega_n
    elif alpha is None or beta is None or omega_n is None:
        raise ParameterError("Z_a needs params or all of alpha, beta, omega_n")
    alpha = np.asarray(alpha, dtype=float)
    beta = np.asarray(beta, dtype=float)
    omega_n = np.asarray(omega_n, dtype=float)
    if np.any(alpha <= 0) or np.any(beta < 0) or np.any(omega_n <= 0):
        raise ParameterError("Z_a needs alpha > 0 Pa s/m^3, beta >= 0 and omega_n > 0 rad/s")
    x = w / omega_n - omega_n / w
    return alpha * (beta + 1j * x)


def Z_a_circuit(omega, *, R_h, L_h, C_a) -> np.ndarray:
    """HAC impedance as the series circuit R_h + j omega L_h + 1/(j omega C_a), Pa s/m^3.

    Equal to Eq. (15); this form broadcasts over grids of C_a (e.g. the polytropic
    capacitance at several gas pressures).

    Parameters
    ----------
    omega : array_like
        Angular frequency, rad/s (> 0).
    R_h : float or array_like
        Tube resistance, Pa s/m^3 (>= 0).
    L_h : float or array_like
        Line inductance (inertance), Pa s^2/m^3 (> 0).
    C_a : float or array_like
        Accumulator capacitance, m^3/Pa (> 0).

    Returns
    -------
    ndarray of complex
        Z_a, Pa s/m^3, broadcast shape of the inputs.

    Raises
    ------
    ParameterError
        omega not finite and > 0, C_a <= 0, L_h <= 0 or R_h < 0.
    """
    w = _omega_checked(omega)
    C = np.asarray(C_a, dtype=float)
    if np.any(C <= 0) or np.any(np.asarray(L_h) <= 0) or np.any(np.asarray(R_h) < 0):
        raise ParameterError("Z_a_circuit needs C_a > 0 m^3/Pa, L_h > 0 and R_h >= 0")
    return R_h + 1j * w * L_h + 1.0 / (1j * w * C)


def _hac_impedance(omega, params: HSDParams, pA, capacitance: str) -> np.ndarray:
    """Z_a with C_a from Eq. (6) ("eq6") or polytropic at the gas pressure p_A."""
    if capacitance not in CAPACITANCES:
        raise ParameterError(f"capacitance = {capacitance!r} must be one of {CAPACITANCES}")
    if capacitance == "eq6":
        return Z_a(omega, params)
    return Z_a_circuit(
        omega, R_h=params.R_h, L_h=params.L_h, C_a=params.C_a_polytropic(np.asarray(pA, dtype=float))
    )


def G_a(params: HSDParams):
    """HAC admittance q_c/p_c as a python-control transfer function, Eq. (8).

    G_a(s) = C_a s / (C_a L_h s^2 + C_a R_h s + 1), with the denominator as the
    left side of Eq. (8) gives it (the printed right side is misprinted; docs/model.md §2).
    Units: m^3/(s Pa); s in rad/s. Uses ``params.tube.inductance``.

    Returns
    -------
    control.TransferFunction
    """
    import control

    C, L, R = params.C_a, params.L_h, params.R_h
    return control.tf([C, 0.0], [C * L, C * R, 1.0])


def Z_v(omega, R, T=0.0) -> np.ndarray:
    """Impedance of the damping valve, Eqs. (27)-(29).

    Parameters
    ----------
    omega : array_like
        Angular frequency, rad/s (> 0).
    R : array_like
        Valve resistance, Pa s/m^3 (>= 0; ``inf`` for a closed valve).
    T : array_like, optional
        Time constant R C of the valve's PT1 model (Eq. 27), s; 0 (default) is the
        pure resistance of Eq. (29).

    Returns
    -------
    ndarray of complex
        R / (1 + j omega T) in Pa s/m^3, broadcast shape of the inputs.
    """
    w = _omega_checked(omega)
    R = np.asarray(R, dtype=float)
    T = np.asarray(T, dtype=float)
    if np.any(np.isnan(R)) or np.any(R < 0):
        raise ParameterError("valve resistance R must be >= 0 Pa s/m^3 (inf = closed)")
    if not np.all(np.isfinite(T)) or np.any(T < 0):
        raise ParameterError("valve time constant T must be finite and >= 0 s")
    with np.errstate(invalid="ignore"):
        # R = inf with T = 0 must stay inf + 0j, not inf * (1 - 0j) = inf + nan j.
        return np.where(
            np.isinf(R) & (T == 0), complex(np.inf, 0.0), R / (1.0 + 1j * w * T)
        )


def valve_resistance(params: HSDParams, u, pA, *, linearisation: str = "pA"):
    """Valve resistance used by the frequency analysis, Pa s/m^3.

    Parameters
    ----------
    params : HSDParams
    u : array_like
        Valve command, V (0..u_max; 0 gives inf).
    pA : array_like
        Upstream (actuator) pressure, Pa gauge (>= 0).
    linearisation : {"pA", "nominal"}
        ``"pA"`` (default): R = R(u, dp0 = p_A), as the paper's Figure 8 is
        reproduced (docs/model.md §3: at rest the drop across the valve is ~0, so this
        is the figure as printed, not a physical operating point); ``"nominal"``:
        Eq. (25) at dp_n, independent of p_A.
    """
    if linearisation not in LINEARISATIONS:
        raise ParameterError(
            f"linearisation = {linearisation!r} must be one of {LINEARISATIONS}"
        )
    pA = np.asarray(pA, dtype=float)
    if not np.all(np.isfinite(pA)) or np.any(pA < 0):
        raise ParameterError("upstream pressure pA must be finite and >= 0 Pa (gauge)")
    if linearisation == "nominal":
        return np.broadcast_to(np.asarray(params.R(u)), np.broadcast_shapes(np.shape(u), pA.shape))
    return np.asarray(params.R(u, dp0=pA))


def Z_p(
    omega, params: HSDParams, u, pA, *, T=0.0, linearisation: str = "pA",
    capacitance: str = "eq6",
) -> np.ndarray:
    """HSD impedance function p_A / p_c = 1 + Z_v / Z_a, Eqs. (31)-(32).

    Parameters
    ----------
    omega : array_like
        Angular frequency, rad/s (> 0).
    params : HSDParams
        HAC and valve parameters (inductance per ``params.tube.inductance``).
    u : array_like
        Valve command, V, 0..u_max (0: closed valve, Z_p = inf).
    pA : array_like
        Upstream pressure, Pa gauge; sets R = R(u, dp0 = pA) (see
        :func:`valve_resistance`; the paper's Figure 8 as printed).
    T : array_like, optional
        Valve PT1 time constant, s (0: pure resistance, Eq. 29, the paper's choice).
    linearisation : {"pA", "nominal"}
        Operating drop used for R, see :func:`valve_resistance`.
    capacitance : {"eq6", "polytropic"}
        ``"eq6"`` (default, the paper): C_a = V0/(kappa p0) whatever p_A;
        ``"polytropic"``: C_a at the gas pressure p_A at rest
        (:meth:`HSDParams.C_a_polytropic`; below the precharge the diaphragm is
        seated and the accumulator is practically cut off).

    Returns
    -------
    ndarray of complex
        Broadcast of ``omega``, ``u``, ``pA`` and ``T`` (NumPy rules: pass e.g.
        ``omega[:, None, None]``, ``u[None, :, None]``, ``pA[None, None, :]`` for a grid).
    """
    R = valve_resistance(params, u, pA, linearisation=linearisation)
    za = _hac_impedance(omega, params, pA, capacitance)
    zv = Z_v(omega, R, T)
    with np.errstate(invalid="ignore"):
        return np.where(np.isinf(zv.real), complex(np.inf, 0.0), 1.0 + zv / za)


def damping_index(
    omega, params: HSDParams, u, pA, *, T=0.0, linearisation: str = "pA",
    capacitance: str = "eq6",
):
    """Damping efficiency index D(omega) = 20 log10 |Z_p(j omega)|, dB, Eq. (34).

    R = R(u, dp0 = p_A), as the paper's Figure 8 is reproduced (as printed;
    docs/model.md §3). D measures the pressure ratio |p_A / p_c| across the valve, which
    grows without bound as the valve closes; a higher D is NOT better damping in the
    time domain (docs/model.md §2). At omega = omega_n, D = 20 log10(1 + R/R_h) for a
    pure-resistance valve, whichever inductance is used.

    Parameters
    ----------
    omega : array_like
        Angular frequency, rad/s (> 0).
    params : HSDParams
        HAC and valve parameters (inductance per ``params.tube.inductance``).
    u : array_like
        Valve command, V, 0..u_max (0: closed valve, D = inf).
    pA : array_like
        Upstream pressure, Pa gauge (>= 0); sets R = R(u, dp0 = pA) with the default
        linearisation (pA = 0 then gives R = 0 and D = 0 dB).
    T : array_like, optional
        Valve PT1 time constant, s (>= 0; 0: pure resistance, Eq. 29).
    linearisation : {"pA", "nominal"}
        Operating drop used for R, see :func:`valve_resistance`.
    capacitance : {"eq6", "polytropic"}
        Accumulator capacitance, see :func:`Z_p`.

    Returns
    -------
    ndarray of float
        D in dB, broadcast of ``omega``, ``u``, ``pA`` and ``T`` as in :func:`Z_p`;
        ``inf`` where u = 0.

    Raises
    ------
    ParameterError
        omega not finite or <= 0, pA < 0, T not finite or < 0, or an unknown
        ``linearisation`` or ``capacitance``.
    LimitError
        u not finite or outside 0..u_max.
    """
    zp = Z_p(omega, params, u, pA, T=T, linearisation=linearisation, capacitance=capacitance)
    return 20.0 * np.log10(np.abs(zp))


def ratio_grid(ratio_min: float = 0.1, ratio_max: float = 10.0, points: int = 401) -> np.ndarray:
    """Log-spaced frequency ratios omega/omega_n that always contain exactly 1.0.

    The resonance row (ratio = 1.0) is inserted even when it falls outside
    [ratio_min, ratio_max], so D(omega_n) can always be read off.

    Parameters
    ----------
    ratio_min, ratio_max : float
        Range of omega / omega_n, - (0 < ratio_min < ratio_max).
    points : int
        Number of log-spaced points (>= 2), before 1.0 is inserted if missing.

    Returns
    -------
    ndarray
        Increasing ratios, -; ``points`` or ``points + 1`` entries.

    Raises
    ------
    ParameterError
        Range not finite or not 0 < ratio_min < ratio_max, or points not an integer >= 2.
    """
    if not (np.isfinite(ratio_min) and np.isfinite(ratio_max)) or ratio_min <= 0 or ratio_max <= ratio_min:
        raise ParameterError(
            f"frequency ratio range must satisfy 0 < ratio_min < ratio_max "
            f"(got {ratio_min!r}, {ratio_max!r})"
        )
    if int(points) != points or points < 2:
        raise ParameterError(f"points = {points!r} must be an integer >= 2")
    r = np.logspace(np.log10(ratio_min), np.log10(ratio_max), int(points))
    # logspace rarely hits 1 exactly; snap the nearest point or insert one.
    near = np.isclose(r, 1.0, rtol=1e-12, atol=0.0)
    if near.any():
        r[near] = 1.0
    else:
        r = np.sort(np.append(r, 1.0))
    return r


@dataclass(frozen=True)
class FrequencyResult:
    """Impedances and damping index on a grid (frequency) x (u) x (p_A).

    Attributes
    ----------
    ratio : ndarray (N,)
        omega / omega_n, -.
    omega : ndarray (N,)
        Angular frequency, rad/s.
    u : ndarray (U,)
        Valve commands, V.
    pA : ndarray (P,)
        Upstream pressures, Pa gauge.
    Za : ndarray (N, P) complex
        HAC impedance, Pa s/m^3 (depends on p_A only with the polytropic capacitance).
    R : ndarray (U, P)
        Valve resistance used, Pa s/m^3.
    Zp : ndarray (N, U, P) complex
        p_A / p_c, -.
    D_dB : ndarray (N, U, P)
        Damping index, dB.
    omega_n : float
        HAC natural frequency with C_a of Eq. (6), rad/s: the reference of ``ratio``.
    inductance : str
        Which L_h was used ("physical" or "printed").
    T : float
        Valve PT1 time constant, s (0 = pure resistance).
    linearisation : str
        Operating drop of R ("pA" as printed, or "nominal").
    capacitance : str
        "eq6" (the paper) or "polytropic" (C_a at p_A).
    params : HSDParams
    """

    ratio: np.ndarray
    omega: np.ndarray
    u: np.ndarray
    pA: np.ndarray
    Za: np.ndarray
    R: np.ndarray
    Zp: np.ndarray
    D_dB: np.ndarray
    omega_n: float
    inductance: str
    T: float
    linearisation: str
    capacitance: str
    params: HSDParams = field(repr=False)

    def to_frame(self) -> pd.DataFrame:
        """Tidy table, one row per (u, p_A, omega), columns of :data:`FREQUENCY_UNITS`."""
        n, nu, npa = self.D_dB.shape
        # Order rows by (u, pA) blocks, each a full frequency sweep: easy to plot.
        idx_u, idx_p, idx_w = np.meshgrid(np.arange(nu), np.arange(npa), np.arange(n), indexing="ij")
        iw, iu, ip = idx_w.ravel(), idx_u.ravel(), idx_p.ravel()
        return pd.DataFrame(
            {
                "omega_rad_s": self.omega[iw],
                "ratio": self.ratio[iw],
                "u_V": self.u[iu],
                "pA_Pa": self.pA[ip],
                "Za_abs": np.abs(self.Za)[iw, ip],
                "Za_arg_rad": np.angle(self.Za)[iw, ip],
                "Zp_abs": np.abs(self.Zp)[iw, iu, ip],
                "D_dB": self.D_dB[iw, iu, ip],
            }
        )


def frequency_response(
    params: HSDParams,
    *,
    u=(5.0,),
    pA=(1e6,),
    ratio=None,
    T: float = 0.0,
    linearisation: str = "pA",
    inductance: str | None = None,
    capacitance: str = "eq6",
) -> FrequencyResult:
    """Z_a, Z_p and D on the outer grid ratio x u x p_A.

    Parameters
    ----------
    params : HSDParams
    u : array_like
        Valve commands, V, 0..u_max (0: closed valve).
    pA : array_like
        Upstream pressures, Pa gauge (>= 0).
    ratio : array_like, optional
        omega / omega_n values; default :func:`ratio_grid` (0.1..10, with 1.0).
    T : float
        Valve PT1 time constant, s; 0 = pure resistance (Eq. 29, default).
    linearisation : {"pA", "nominal"}
        See :func:`valve_resistance`.
    inductance : {"physical", "printed"}, optional
        Overrides ``params.tube.inductance``.
    capacitance : {"eq6", "polytropic"}
        Accumulator capacitance, see :func:`Z_p`; ``ratio`` is always relative to
        the Eq. (6) omega_n.

    Returns
    -------
    FrequencyResult
        omega = ratio x omega_n (rad/s); Za (N, P) and R (U, P) in Pa s/m^3; Zp (-)
        and D_dB (dB) of shape (N, U, P) for N ratios, U commands, P pressures; a
        command of 0 V gives R = Zp = D_dB = inf.

    Raises
    ------
    ParameterError
        u or pA empty or not 1-D, pA < 0, ratio not finite or <= 0, T not finite or
        < 0, or an unknown ``linearisation``, ``inductance`` or ``capacitance``.
    LimitError
        A command outside 0..u_max.
    """
    if inductance is not None:
        params = params.replace(**{"tube.inductance": inductance})
    u = np.atleast_1d(np.asarray(u, dtype=float))
    pA = np.atleast_1d(np.asarray(pA, dtype=float))
    if u.ndim != 1 or pA.ndim != 1 or u.size == 0 or pA.size == 0:
        raise ParameterError("u and pA must be non-empty 1-D sequences")
    r = ratio_grid() if ratio is None else np.atleast_1d(np.asarray(ratio, dtype=float))
    w = r * params.omega_n
    R = valve_resistance(params, u[:, None], pA[None, :], linearisation=linearisation)
    Zp_grid = Z_p(w[:, None, None], params, u[None, :, None], pA[None, None, :],
                  T=T, linearisation=linearisation, capacitance=capacitance)
    Za = np.broadcast_to(_hac_impedance(w[:, None], params, pA[None, :], capacitance),
                         (w.size, pA.size))
    return FrequencyResult(
        ratio=r, omega=w, u=u, pA=pA, Za=np.array(Za), R=np.asarray(R, dtype=float),
        Zp=Zp_grid, D_dB=20.0 * np.log10(np.abs(Zp_grid)), omega_n=params.omega_n,
        inductance=params.tube.inductance, T=float(T), linearisation=linearisation,
        capacitance=capacitance, params=params,
    )


# --------------------------------------------------------------------------------------
# Data for the paper's figures
# --------------------------------------------------------------------------------------


def figure5_6_data(betas=(0.05, 0.1, 0.2, 0.5, 1.0, 2.0), ratio=None) -> pd.DataFrame:
    """Dimensionless HAC impedance amplitude and phase, paper Figs. 5 and 6.

    Eq. (18): |Z_a|/alpha = sqrt(beta^2 + (r - 1/r)^2), and Eq. (17):
    arg Z_a = arctan((r - 1/r)/beta), with r = omega/omega_n. Being dimensionless,
    these curves do not depend on which inductance is used (it enters only through
    omega_n and alpha, which are divided out); with the default parameters
    beta = 0.230 (physical L_h) or 6.1e-4 (printed Eq. 3).

    Parameters
    ----------
    betas : sequence of float
        Values of beta = 2 zeta, - (assumption: the paper's figure values are not
        printed; the default spans light to heavy damping).
    ratio : array_like, optional
        omega/omega_n values; default :func:`ratio_grid`.

    Returns
    -------
    DataFrame
        Columns ratio (-), beta (-), Za_over_alpha (-), log10_Za_over_alpha (-,
        the paper's Eq. 18 ordinate), Za_arg_rad (rad).
    """
    r = ratio_grid() if ratio is None else np.atleast_1d(np.asarray(ratio, dtype=float))
    b = np.atleast_1d(np.asarray(betas, dtype=float))
    if np.any(b < 0) or not np.all(np.isfinite(b)):
        raise ParameterError("betas must be finite and >= 0")
    z = Z_a(r[None, :], alpha=1.0, beta=b[:, None], omega_n=1.0)
    amp = np.abs(z)
    df = pd.DataFrame(
        {
            "ratio": np.tile(r, b.size),
            "beta": np.repeat(b, r.size),
            "Za_over_alpha": amp.ravel(),
            "log10_Za_over_alpha": np.log10(amp).ravel(),
            "Za_arg_rad": np.angle(z).ravel(),
        }
    )
    df.attrs["inductance"] = "any (dimensionless)"
    return df


def figure7_data(
    u=(1.0, 2.0, 5.0, 10.0), pA: float = 1e6, *, params: HSDParams | None = None,
    inductance: str | None = None, ratio=None,
) -> FrequencyResult:
    """Damping index D vs omega/omega_n for several valve commands, paper Fig. 7.

    p_A = 1 MPa, R = R(u, dp0 = p_A) (as printed, docs/model.md §3). Uses
    ``params.tube.inductance`` (default "physical"; the paper's printed Eq. 3 with
    ``inductance="printed"``); the result's ``inductance`` field records it. Note that
    D is highest for the most closed valve, which is not better damping in the time
    domain (docs/model.md §2).

    Parameters
    ----------
    u : array_like
        Valve commands, V (0 < u <= u_max; u = 0 gives D = inf).
    pA : float
        Upstream (actuator) pressure, Pa gauge (default 1 MPa, as in the figure).
    params : HSDParams, optional
        Default ``HSDParams()``.
    inductance : {"physical", "printed"}, optional
        Overrides ``params.tube.inductance``.
    ratio : array_like, optional
        omega / omega_n values, -; default :func:`ratio_grid` (0.1..10, with 1.0).

    Returns
    -------
    FrequencyResult
        D (dB), Z_a and Z_p (Pa s/m^3) on the grid ratio x u x p_A.

    Raises
    ------
    ParameterError
        Empty or non-1-D u or pA, p_A < 0, unknown inductance.
    LimitError
        A valve command outside 0..u_max.
    """
    return frequency_response(
        params or HSDParams(), u=u, pA=(pA,), ratio=ratio, inductance=inductance
    )


def figure8_data(
    pA=(1e6, 2e6, 5e6, 10e6), u: float = 5.0, *, params: HSDParams | None = None,
    inductance: str | None = None, ratio=None,
) -> FrequencyResult:
    """Damping index D vs omega/omega_n for several upstream pressures, paper Fig. 8.

    u = 5 V, R = R(u, dp0 = p_A) as the figure is printed (docs/model.md §3: at rest the
    drop across the valve is about zero, so the p_A dependence is the paper's, not a
    physical operating point). The p_A values of the figure are not printed
    (assumption: 1, 2, 5, 10 MPa). Uses ``params.tube.inductance`` (default
    "physical") unless ``inductance`` is given; recorded in the result. Higher D is
    not better damping in the time domain (docs/model.md §2).

    Parameters
    ----------
    pA : array_like
        Upstream (actuator) pressures, Pa gauge (default 1, 2, 5, 10 MPa).
    u : float
        Valve command, V (default 5 V, as in the figure).
    params : HSDParams, optional
        Default ``HSDParams()``.
    inductance : {"physical", "printed"}, optional
        Overrides ``params.tube.inductance``.
    ratio : array_like, optional
        omega / omega_n values, -; default :func:`ratio_grid` (0.1..10, with 1.0).

    Returns
    -------
    FrequencyResult
        D (dB), Z_a and Z_p (Pa s/m^3) on the grid ratio x u x p_A.

    Raises
    ------
    ParameterError
        Empty or non-1-D u or pA, p_A < 0, unknown inductance.
    LimitError
        A valve command outside 0..u_max.
    """
    return frequency_response(
        params or HSDParams(), u=(u,), pA=pA, ratio=ratio, inductance=inductance
    )


__all__ = [
    "CAPACITANCES",
    "FREQUENCY_UNITS",
    "LINEARISATIONS",
    "FrequencyResult",
    "G_a",
    "Z_a",
    "Z_a_circuit",
    "Z_p",
    "Z_v",
    "damping_index",
    "figure5_6_data",
    "figure7_data",
    "figure8_data",
    "frequency_response",
    "ratio_grid",
    "valve_resistance",
]
