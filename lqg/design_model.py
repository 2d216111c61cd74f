"""Design model: linearise the CasADi plant, remove its invariants, scale, discretise.

Project choices (docs/model.md §4-6):

**Virtual input.** The valve command u has no linear authority at rest (u enters only
through R(u) q_c and q_c = 0; :func:`linearise` returns B_u, which is exactly zero).
The design is therefore done on the valve's pressure drop (semi-active, clipped-optimal
control, Dyke et al. 1996), realised by :mod:`lqg.semiactive`. The plant is linearised
with the model's own Jacobians of ``f_dp`` (valve replaced by an ideal drop dp_v), and
the **nominal valve** at the operating command u0 is closed around it as a linear
resistance: ``dp_v = R_nom q_c + w_v``. The design input is ``w_v`` (Pa), the drop in
excess of the nominal valve's. ``R_nom`` defaults to the paper's Eq. (25),
R(u0) = 2 sqrt(dp_n)/(K_q K_z u0) (6.3e9 Pa s/m^3 at 5 V), the resistance of the valve
at flows of the order of its rating. Why not the model's own Jacobian of ``f`` in q_c:
at q_c = 0 it is the slope of the laminar regularisation of the orifice law
(sqrt(dp_laminar)/(K_q K_z u0), an assumed number, 14 x smaller), with which the
tube/chamber-A line mode is a lightly damped ~270 Hz oscillation that a 1 kHz
controller cannot act on (``R_nominal="jacobian"`` reproduces that and the T_p check
refuses it). With R_nom, the semi-active mapping makes the valve behave like the
linear design model wherever the request is realisable.

**Invariants.** During bricklaying chambers A and B are closed: w^T x is constant for
every left null vector w of [A, B_dp, G] (C_A pA + C_a pa - A_A y and C_B pB + A_B y;
plus the spool state if the model has one). They are found with an SVD of the
**scaled** matrices and removed by expressing the pressures pB and pa (and u_eff)
through the kept states: x = x0 + T z, z = (y, v, pA, qc) in engineering units
(mm, mm/s, MPa, L/min; :data:`lqg.weights.ENGINEERING_UNITS`). z is read back from a
physical state by selecting the kept states (``z = S (x - x0)``, ``S T = I``), so the
design states keep their physical meaning and H picks y and pA directly.

**Line/valve mode.** With R_nom the mode -(R_h + R_nom)/L_h (-1.4e4 1/s at 5 V) decays
within a sample (exp(-14) at T_p = 1 ms). It is **kept** in the design model (exact
ZOH, no feed-through from the input to p_A); it is not a mode the controller must act
on, so the T_p check exempts it at every T_p (ZOH is exact for a stable real mode;
at T_p = 0.1 ms it no longer decays within a sample, and is simply resolved). The
T_p check (:func:`check_sampling`) applies to the other modes, the actuator
oscillation (load mass on the oil springs, ~70 rad/s) and the accumulator mode
(~ -190 1/s): each must satisfy |lambda| T_p <= :data:`TP_RULE` (about 12 samples per
time constant or per radian of oscillation, the usual 10-20 x bandwidth rule);
a mode counts as "decays within a sample" when Re(lambda) T_p <= -:data:`TP_FAST`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from lqg.riccati import pbh_margins
from lqg.weights import ENGINEERING_UNITS, unit_of
from rbs_base.errors import DesignError, ParameterError

if TYPE_CHECKING:  # pragma: no cover
    import control  # imported where it is used (1-2 s with matplotlib): bad input first

#: |lambda| T_p must not exceed this for a mode the controller acts on.
TP_RULE = 0.5
#: A mode with Re(lambda) T_p <= -TP_FAST decays to exp(-5) < 1 % within one sample.
TP_FAST = 5.0
#: Equilibrium tolerance: |f(x0)| / state_scale (1/s) must be below this.
EQUILIBRIUM_TOL = 1e-6
#: Relative singular-value threshold for an invariant (left null vector) of [A, B, G].
INVARIANT_RTOL = 1e-10
#: States kept as design coordinates, in this order, when present.
KEPT_STATES = ("y", "v", "pA", "qc")
OUTPUT_NAMES = ("y_m", "p_m")


@dataclass(frozen=True)
class OperatingPoint:
    """The point the plant is linearised at.

    Attributes
    ----------
    W : float
        Static load along the cylinder axis, N.
    y_s : float
        Stroke (lift) position, m (``params.actuator.y_s``).
    u0 : float
        Nominal valve command, V.
    x0 : ndarray, shape (nx,)
        Rest state (SI, model state order).
    residual : float
        max |f_dp(x0, 0, W)| / state_scale, 1/s (the equilibrium check).
    """

    W: float
    y_s: float
    u0: float
    x0: np.ndarray
    residual: float


@dataclass(frozen=True)
class Linearisation:
    """Jacobian linearisation of the CasADi model at an operating point (SI).

    Attributes
    ----------
    op : OperatingPoint
    state_names : tuple of str
        Model states.
    A_dp : ndarray, shape (nx, nx)
        d f_dp / dx (valve replaced by an ideal drop).
    B_dp : ndarray, shape (nx, 1)
        d f_dp / d dp_v, per Pa.
    G : ndarray, shape (nx, 1)
        d f / d F_L, per N (shock force input).
    A_u : ndarray, shape (nx, nx)
        d f / dx at u0 (the model's own valve law).
    B_u : ndarray, shape (nx, 1)
        d f / du, per V: zero at rest (no linear authority of the command).
    C : ndarray, shape (2, nx)
        Measurement rows y_m = y, p_m = pA.
    R_nom : float
        Nominal valve resistance closed around A_dp, Pa s/m^3.
    R_h, L_h : float
        Tube resistance (Pa s/m^3) and inertance (kg/m^4) of the parameters.
    A : ndarray, shape (nx, nx)
        A_dp + B_dp R_nom e_qc^T: the plant with the nominal linear valve.
    sys : control.StateSpace
        (A, [B_dp, G], C, 0), inputs ``("w_v", "F")`` (excess valve drop Pa, shock
        force N), outputs ``("y_m", "p_m")`` (m, Pa), named states.
    sys_dp : control.StateSpace
        (A_dp, [B_dp, G], C, 0), inputs ``("dp_v", "F")``: the whole valve drop as input.
    sys_u : control.StateSpace
        (A_u, [B_u, G], C, 0), inputs ``("u", "F")``: the command as input.
    """

    op: OperatingPoint
    state_names: tuple[str, ...]
    A_dp: np.ndarray
    B_dp: np.ndarray
    G: np.ndarray
    A_u: np.ndarray
    B_u: np.ndarray
    C: np.ndarray
    R_nom: float
    R_h: float
    L_h: float
    A: np.ndarray
    sys: control.StateSpace
    sys_dp: control.StateSpace
    sys_u: control.StateSpace


@dataclass(frozen=True)
class ReducedModel:
    """Invariant-free, scaled continuous design model.

    Attributes
    ----------
    kept : tuple of str
        Design states (model state names), in engineering units.
    eliminated : tuple of str
        States expressed through the invariants.
    T : ndarray, shape (nx, nz)
        SI physical deviation per design unit: x = x0 + T z.
    S : ndarray, shape (nz, nx)
        Left inverse: z = S (x - x0) (selects and scales the kept states).
    Ts : ndarray, shape (nx, nz)
        T in engineering units of every state (T = diag(units) Ts).
    invariants : ndarray, shape (nx, k)
        Left null vectors of [A, B, G] in SI (w^T x constant), one per column.
    state_units : ndarray, shape (nx,)
        SI value of one engineering unit of each physical state.
    input_unit : float
        Pa per design unit of w_v (1 MPa).
    disturbance_unit : float
        N per design unit of F (1 kN).
    output_units : ndarray, shape (2,)
        SI per design unit of y_m (1 mm) and p_m (1 MPa).
    A, B, G, H : ndarray
        Design matrices (nz, nz), (nz, 1), (nz, 1), (2, nz), engineering units.
    sys : control.StateSpace
        Continuous (A, [B, G], H, 0), inputs ``("w_v", "F")``, outputs ``("y_m", "p_m")``.
    """

    kept: tuple[str, ...]
    eliminated: tuple[str, ...]
    T: np.ndarray
    S: np.ndarray
    Ts: np.ndarray
    invariants: np.ndarray
    state_units: np.ndarray
    input_unit: float
    disturbance_unit: float
    output_units: np.ndarray
    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    H: np.ndarray
    sys: control.StateSpace


@dataclass(frozen=True)
class Mode:
    """One continuous mode of the design model.

    Attributes
    ----------
    eigenvalue : complex
        1/s.
    kind : str
        "line/valve", "accumulator" or "actuator".
    decays_within_sample : bool
        Re(lambda) T_p <= -TP_FAST.
    """

    eigenvalue: complex
    kind: str
    decays_within_sample: bool


@dataclass(frozen=True)
class DiscreteModel:
    """ZOH discretisation (Eq. 51) of the reduced model at T_p.

    Attributes
    ----------
    Tp : float
        Sampling time, s.
    A, B, G, H : ndarray
        Discrete matrices in design units.
    sys : control.StateSpace
        Discrete (A, [B, G], H, 0) with dt = Tp.
    modes : tuple of Mode
        The continuous modes with their classification.
    """

    Tp: float
    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    H: np.ndarray
    sys: control.StateSpace
    modes: tuple[Mode, ...]


def operating_point(model, *, W: float | None = None, u0: float = 5.0,
                    x0=None) -> OperatingPoint:
    """The rest state to linearise at, checked to be an equilibrium.

    Parameters
    ----------
    model : hydraulics.model.HSDModel
        A model with the passive damper.
    W : float, optional
        Static load, N (default ``params.load.W``).
    u0 : float
        Nominal valve command, V, in (0, u_max].
    x0 : array_like, optional
        A stated rest state (SI, model order); default
        :func:`hydraulics.model.equilibrium`.

    Raises
    ------
    DesignError
        No damper; u0 outside (0, u_max]; a load W whose static p_A0 = (W + A_B p_B0)
        / A_A is outside the range the parameters admit (above cavitation, at most the
        actuator/valve rating and the transducer range); x0 of the wrong size or not an
        equilibrium (|f_dp(x0, 0, W)| / state_scale > EQUILIBRIUM_TOL, with the worst
        state named).
    """
    from hydraulics.model import equilibrium

    p = model.params
    if model.options.damper != "passive":
        raise DesignError("the LQG design needs the passive damper model (damper='passive'); "
                          "without the damper there is no valve to control")
    if not (np.isfinite(u0) and 0.0 < u0 <= p.valve.u_max):
        raise DesignError(f"nominal valve command u0 = {u0!r} V must be in (0, "
                          f"{p.valve.u_max:g}] V")
    W = p.load.W if W is None else float(W)
    if W != p.load.W:
        # The parameters validated p_A0 only for their own load.W; a load given here
        # must put the leg in the same admissible pressure range (above cavitation, at
        # most the ratings), else the "rest state" is a point the device cannot be at.
        try:
            p.replace(**{"load.W": W})
        except ParameterError as exc:
            raise DesignError(f"no admissible operating point for the static load W = "
                              f"{W:.6g} N: {exc}") from None
    if x0 is None:
        try:
            x0 = equilibrium(model, W=W, u=u0)
        except Exception as exc:
            raise DesignError(f"no rest state for W = {W} N: {exc}") from exc
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    if x0.size != model.nx:
        raise DesignError(f"operating state x0 has {x0.size} entries, the model has "
                          f"{model.nx} states {model.state_names}")
    res = np.asarray(model.f_dp(x0, 0.0, W), dtype=float).ravel() / model.state_scale
    worst = int(np.argmax(np.abs(res)))
    r = float(np.abs(res[worst]))
    if not np.isfinite(r) or r > EQUILIBRIUM_TOL:
        raise DesignError(
            f"operating point is not an equilibrium: |f(x0)| / scale = {r:.3g} 1/s in state "
            f"{model.state_names[worst]!r} (tolerance {EQUILIBRIUM_TOL:g}); use "
            "hydraulics.model.equilibrium(model, W=...)")
    return OperatingPoint(W=W, y_s=float(p.actuator.y_s), u0=float(u0), x0=x0, residual=r)


def nominal_resistance(model, op: OperatingPoint,
                       R_nominal: float | Literal["eq25", "jacobian"] = "eq25") -> float:
    """The nominal valve resistance closed around the ideal-drop plant, Pa s/m^3.

    Parameters
    ----------
    model : hydraulics.model.HSDModel
    op : OperatingPoint
    R_nominal : float or {"eq25", "jacobian"}
        "eq25": the paper's R(u0) at dp_n (default, see module docstring);
        "jacobian": the model's own d(dp_valve)/dq_c at the operating point (the
        regularised law's laminar slope); a float: that value (>= 0; 0 = the whole
        valve drop is the input).
    """
    if isinstance(R_nominal, str):
        if R_nominal == "eq25":
            return float(model.params.R(op.u0))
        if R_nominal == "jacobian":
            iq = model.index("qc")
            Au = np.asarray(model.jac_x(op.x0, op.u0, op.W), dtype=float)
            Adp = np.asarray(model.dp_jac_x(op.x0, 0.0, op.W), dtype=float)
            # qcdot = (... - R_h qc - dp(qc))/L_h: the extra slope is -(d dp/dqc)/L_h
            return float(-(Au[iq, iq] - Adp[iq, iq]) * model.params.L_h)
        raise DesignError(f"R_nominal must be 'eq25', 'jacobian' or a number, got {R_nominal!r}")
    R = float(R_nominal)
    if not (np.isfinite(R) and R >= 0.0):
        raise DesignError(f"R_nominal = {R_nominal!r} Pa s/m^3 must be finite and >= 0")
    return R


def linearise(model, op: OperatingPoint, *,
              R_nominal: float | Literal["eq25", "jacobian"] = "eq25") -> Linearisation:
    """Linearise the CasADi model with its own Jacobians at ``op``.

    Parameters
    ----------
    model : hydraulics.model.HSDModel
        Passive-damper model.
    op : OperatingPoint
        From :func:`operating_point`.
    R_nominal : float or {"eq25", "jacobian"}
        Nominal valve resistance, see :func:`nominal_resistance`.

    Returns
    -------
    Linearisation
        SI matrices and python-control StateSpace objects with named signals.
    """
    import control
    x0, W, u0 = op.x0, op.W, op.u0
    names = tuple(model.state_names)
    A_dp = np.asarray(model.dp_jac_x(x0, 0.0, W), dtype=float)
    B_dp = np.asarray(model.jac_dp(x0, 0.0, W), dtype=float).reshape(-1, 1)
    G = np.asarray(model.dp_jac_F(x0, 0.0, W), dtype=float).reshape(-1, 1)
    A_u = np.asarray(model.jac_x(x0, u0, W), dtype=float)
    B_u = np.asarray(model.jac_u(x0, u0, W), dtype=float).reshape(-1, 1)
    C = np.zeros((2, len(names)))
    C[0, model.index("y")] = 1.0
    C[1, model.index("pA")] = 1.0
    R_nom = nominal_resistance(model, op, R_nominal)
    e_q = np.zeros((1, len(names)))
    e_q[0, model.index("qc")] = 1.0
    A = A_dp + R_nom * (B_dp @ e_q)
    D = np.zeros((2, 2))
    kw = dict(states=list(names), outputs=list(OUTPUT_NAMES))
    sys = control.ss(A, np.hstack([B_dp, G]), C, D, inputs=["w_v", "F"], **kw)
    sys_dp = control.ss(A_dp, np.hstack([B_dp, G]), C, D, inputs=["dp_v", "F"], **kw)
    sys_u = control.ss(A_u, np.hstack([B_u, G]), C, D, inputs=["u", "F"], **kw)
    return Linearisation(op=op, state_names=names, A_dp=A_dp, B_dp=B_dp, G=G, A_u=A_u,
                         B_u=B_u, C=C, R_nom=R_nom,
                         R_h=float(model.params.R_h), L_h=float(model.params.L_h), A=A, sys=sys, sys_dp=sys_dp, sys_u=sys_u)


def state_units(state_names) -> np.ndarray:
    """SI value of one engineering unit per state (mm, mm/s, MPa, L/min, V)."""
    return np.array([unit_of(n) for n in state_names])


def reduce_invariants(lin: Linearisation) -> ReducedModel:
    """Remove the closed-chamber invariants and scale to engineering units.

    The left null space of the scaled [A, B, G] is computed by SVD; its dimension is the
    number of invariants (2 for the 6-state model, 3 with a spool state, whose rate is
    zero in the ideal-drop plant). The eliminated states are solved from w^T dx = 0.

    Raises
    ------
    DesignError
        If a kept state is missing or the invariants do not determine the eliminated
        states (singular block).
    """
    import control
    names = lin.state_names
    su = state_units(names)
    Sx = np.diag(su)
    Sxi = np.diag(1.0 / su)
    iu, idist = unit_of("dp_v"), unit_of("F")
    As = Sxi @ lin.A @ Sx
    Bs = Sxi @ lin.B_dp * iu
    Gs = Sxi @ lin.G * idist
    M = np.hstack([As, Bs, Gs])
    U, s, _ = np.linalg.svd(M)
    tol = INVARIANT_RTOL * s[0]
    sfull = np.concatenate([s, np.zeros(M.shape[0] - s.size)])
    null = U[:, sfull <= tol]  # scaled left null vectors
    k = null.shape[1]
    kept = tuple(n for n in KEPT_STATES if n in names)
    if len(kept) != len(KEPT_STATES):
        raise DesignError(f"design needs states {KEPT_STATES}; model has {names}")
    elim = tuple(n for n in names if n not in kept)
    if len(elim) != k:
        raise DesignError(
            f"found {k} invariant(s) of the linearised plant but {len(elim)} states "
            f"{elim} to eliminate; the design model would not be minimal")
    ik = [names.index(n) for n in kept]
    ie = [names.index(n) for n in elim]
    if k:
        We = null[ie, :]  # (k, k)
        if np.linalg.cond(We) > 1e10:
            raise DesignError(f"the invariants do not determine states {elim} "
                              f"(condition {np.linalg.cond(We):.3g})")
        # w^T dx_s = 0  ->  We^T dx_e + Wk^T dx_k = 0
        Xe = -np.linalg.solve(We.T, null[ik, :].T)  # (k, nz)
    Ts = np.zeros((len(names), len(kept)))
    Ts[ik, :] = np.eye(len(kept))
    if k:
        Ts[ie, :] = Xe
    T = Sx @ Ts
    S = np.zeros((len(kept), len(names)))
    S[np.arange(len(kept)), ik] = 1.0 / su[ik]
    # Exact reduction: range(A) lies in the invariant-free subspace, so the kept rows
    # of A Ts z describe the dynamics completely.
    Az = As[ik, :] @ Ts
    Bz = Bs[ik, :]
    Gz = Gs[ik, :]
    out_units = np.array([unit_of("y_m"), unit_of("p_m")])
    Hz = (lin.C @ T) / out_units[:, None]
    sysz = control.ss(Az, np.hstack([Bz, Gz]), Hz, np.zeros((2, 2)),
                      states=[f"{n}[{ENGINEERING_UNITS[n][0]}]" for n in kept],
                      inputs=["w_v", "F"], outputs=list(OUTPUT_NAMES))
    inv_si = Sxi @ null if k else np.zeros((len(names), 0))
    return ReducedModel(kept=kept, eliminated=elim, T=T, S=S, Ts=Ts, invariants=inv_si,
                        state_units=su, input_unit=iu, disturbance_unit=idist,
                        output_units=out_units, A=Az, B=Bz, G=Gz, H=Hz, sys=sysz)


#: Largest time constant of a mode exempt from the T_p check because it decays within a
#: sample, s: faster than the default real-time sample (1 ms), such a mode (e.g. the stiff
#: closed-chamber actuator mode, -7200 +/- 12900j 1/s, when the accumulator sits on its
#: seat) settles by itself before any sampled controller could act on it.
FAST_MODE_TAU = 1e-3

def classify_modes(red: ReducedModel, lin: Linearisation, Tp: float) -> tuple[Mode, ...]:
    """Label the continuous modes of the design model (for the T_p check and reports).

    Complex pairs are the actuator oscillation; the real mode nearest
    -(R_h + R_nom)/L_h (within a factor 3) is the line/valve mode; other real modes
    are accumulator modes.

    Parameters
    ----------
    red : ReducedModel
        Continuous design model; its eigenvalues eig(red.A) are the modes, 1/s.
    lin : Linearisation
        Supplies R_h, R_nom (Pa s/m^3) and L_h (kg/m^4) of the line/valve estimate.
    Tp : float
        Sampling time, s; only sets ``Mode.decays_within_sample``
        (Re(lambda) T_p <= -:data:`TP_FAST`).

    Returns
    -------
    tuple of Mode
        One per eigenvalue, in ``numpy.linalg.eigvals`` order; at most one is
        "line/valve".
    """
    lam = np.linalg.eigvals(red.A)
    line = -(lin.R_h + lin.R_nom) / lin.L_h
    real_idx = [i for i, li in enumerate(lam) if abs(li.imag) <= 1e-9 * max(1.0, abs(li))]
    line_i = None
    if real_idx:
        j = min(real_idx, key=lambda i: abs(np.log(abs(lam[i].real) / abs(line)))
                if lam[i].real < 0 else np.inf)
        if lam[j].real < 0 and 1 / 3 <= lam[j].real / line <= 3:
            line_i = j
    modes = []
    for i, li in enumerate(lam):
        if i == line_i:
            kind = "line/valve"
        elif i in real_idx:
            kind = "accumulator"
        else:
            kind = "actuator"
        modes.append(Mode(eigenvalue=complex(li), kind=kind,
                          decays_within_sample=bool(li.real * Tp <= -TP_FAST)))
    return tuple(modes)


def check_sampling(modes: tuple[Mode, ...], Tp: float) -> None:
    """Refuse a sampling time too long for the modes the controller acts on.

    Parameters
    ----------
    modes : tuple of Mode
        From :func:`classify_modes` (eigenvalues in 1/s); the "line/valve" mode is
        exempt, and so is a mode that decays within a sample with a time constant of
        at most :data:`FAST_MODE_TAU`.
    Tp : float
        Sampling time, s.

    Returns
    -------
    None

    Raises
    ------
    DesignError
        T_p not positive/finite, or a non-exempt actuator or accumulator mode has
        |lambda| T_p > TP_RULE (the message names every such
        mode and the longest admissible T_p).
    """
    if not (np.isfinite(Tp) and Tp > 0):
        raise DesignError(f"sampling time T_p = {Tp!r} s must be finite and > 0")
    # The line/valve mode is exempt at every T_p, not only when it decays within a
    # sample: it is a stable real mode the controller does not act on, and ZOH is exact
    # for it; refusing it would refuse T_p = 0.1 ms while accepting 1 ms.
    # A mode that decays within a sample is exempt only if it is also fast in absolute
    # terms (time constant <= FAST_MODE_TAU): otherwise a long T_p would make the modes
    # the controller must act on "decay within a sample" (at T_p = 1 s the actuator mode,
    # -8 +/- 107j 1/s, turns 17 times per sample) and pass the check that T_p = 0.1 s
    # fails. With the bound the check is monotone in T_p.
    bad = [m for m in modes if m.kind != "line/valve"
           and not (m.decays_within_sample and -m.eigenvalue.real * FAST_MODE_TAU >= 1.0)
           and abs(m.eigenvalue) * Tp > TP_RULE]
    if bad:
        bad = sorted(bad, key=lambda m: -abs(m.eigenvalue))
        # a complex pair is one oscillation: name it once, as +/- its imaginary part
        named, seen = [], set()
        for m in bad:
            key = (m.kind, round(m.eigenvalue.real, 6), round(abs(m.eigenvalue.imag), 6))
            if key in seen:
                continue
            seen.add(key)
            lam = m.eigenvalue
            txt = (f"{lam.real:.4g} +/- {abs(lam.imag):.4g}j" if lam.imag != 0
                   else f"{lam.real:.4g}")
            named.append(f"the {m.kind} mode lambda = {txt} 1/s (|lambda| T_p = "
                         f"{abs(lam) * Tp:.3g})")
        worst = bad[0]
        raise DesignError(
            f"sampling time T_p = {Tp:g} s is too long for " + "; ".join(named)
            + f" (each must be <= {TP_RULE}); the controller acts on these modes, so "
            f"T_p must be <= {TP_RULE / abs(worst.eigenvalue):.3g} s")


def discretise(red: ReducedModel, lin: Linearisation, Tp: float = 1e-3) -> DiscreteModel:
    """ZOH discretisation at T_p (Eq. 51) after the sampling check.

    Parameters
    ----------
    red : ReducedModel
    lin : Linearisation
        Used to label the modes.
    Tp : float
        Sampling time, s (default 1 ms, a real-time target PC).
    """
    import control
    modes = classify_modes(red, lin, Tp if (np.isfinite(Tp) and Tp > 0) else 1.0)
    check_sampling(modes, Tp)
    sysd = control.sample_system(red.sys, Tp, method="zoh")
    Bd = np.asarray(sysd.B, dtype=float)
    return DiscreteModel(Tp=float(Tp), A=np.asarray(sysd.A, dtype=float), B=Bd[:, :1],
                         G=Bd[:, 1:2], H=np.asarray(sysd.C, dtype=float), sys=sysd,
                         modes=modes)


def controllability_margin(dm: DiscreteModel) -> float:
    """Smallest PBH margin of (A, B) of the scaled discrete design model (0 = uncontrollable)."""
    return float(pbh_margins(dm.A, dm.B).margins.min())


def observability_margin(dm: DiscreteModel) -> float:
    """Smallest PBH margin of (H, A) of the scaled discrete design model (0 = unobservable)."""
    return float(pbh_margins(dm.A, dm.H, dual=True).margins.min())
