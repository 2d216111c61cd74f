"""The LQG design of the semi-active shock damper, assembled: :func:`design_lqg`.

Pipeline: operating point -> Jacobian linearisation (CasADi model) -> invariants
removed, engineering-unit scaling -> ZOH at T_p -> LQR (``dlqr``) with Q_z = T^T Q T ->
steady Kalman filter (``dlqe``) on y_m and p_m -> loop assembly and separation check ->
clipped-optimal valve mapping. :class:`LQGDesign` holds everything a sampled closed
loop on the nonlinear plant needs; units of every matrix are the design units
(z: mm, mm/s, MPa, L/min; w_v: MPa; F: kN; y_m: mm; p_m: MPa).

The loop a simulation runs each sample k (filter form, the default)::

    ym  = design.measurement(y_meas, pA_meas)        # deviations, mm and MPa
    xf  = xp + K_F (ym - H xp)                       # x(k|k), Eq. 69
    w   = -K xf (+ K_m ym)                           # Eq. 64, MPa
    dp  = design.dp_request(w, design.flow_of(xf))   # Pa, nominal valve + excess
    u   = design.semiactive.command(dp, qc_hat).u    # V, clipped-optimal
    xp  = A xf + B w_realised                        # Eq. 67 (w the drop realised)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from hydraulics.sensors import SensorNoise
from lqg.controller import ClosedLoop, assemble_loop, output_feedback_controller
from lqg.design_model import (
    DiscreteModel,
    Linearisation,
    OperatingPoint,
    ReducedModel,
    discretise,
    linearise,
    operating_point,
    reduce_invariants,
)
from lqg.disturbance import (
    DisturbanceModel,
    DisturbanceObserver,
    assemble_loop_dob,
    design_observer,
)
from lqg.riccati import KalmanGains, LQRResult, check_symmetric_psd, dlqe_checked, dlqr_checked
from lqg.semiactive import ClippedOptimal
from lqg.weights import Weights, bryson
from rbs_base.errors import DesignError

if TYPE_CHECKING:  # pragma: no cover
    import control

    from hydraulics.model import HSDModel


@dataclass(frozen=True)
class LQGDesign:
    """A complete LQG design (design units unless a name says SI).

    Attributes
    ----------
    model : hydraulics.model.HSDModel
        The nonlinear model linearised (valve_lag off; the lag is the plant's).
    op : OperatingPoint
    lin : Linearisation
        6-state SI linearisation.
    red : ReducedModel
        Continuous invariant-free scaled model (T, S, scales).
    dm : DiscreteModel
        ZOH model at Tp with the mode classification.
    Tp : float
        Sampling time, s.
    A, B, G, H : ndarray
        Discrete design matrices (nz, nz), (nz, 1), (nz, 1), (2, nz).
    T : ndarray, shape (nx, nz)
        x = x0 + T z (SI per design unit).
    S : ndarray, shape (nz, nx)
        z = S (x - x0).
    x0 : ndarray, shape (nx,)
        Operating state, SI.
    weights : Weights
        Q, R in SI on the physical states.
    Q, R : ndarray
        Q_z = T^T Q T and R_z = s_u^2 R (design units).
    Qn, Rn : ndarray
        Process noise (kN^2) and measurement noise (mm^2, MPa^2) covariances.
    noise : SensorNoise
    lqr : LQRResult
        K, DARE solution, eig(A - B K).
    kalman : KalmanGains
        L = A K_F, K_F, P(k|k-1), P(k|k), error eigenvalues.
    K_m : ndarray, shape (1, 2)
        Measurement feed-through of Eq. (64) (default zero).
    form : str
        Estimate the law uses: "filter" (x(k|k), default) or "predictor" (x(k|k-1)).
    loop : ClosedLoop
        Assembled linear loop (plant + estimator + law) and its eigenvalues.
    semiactive : ClippedOptimal
        Valve mapping.
    disturbance : DisturbanceObserver or None
        Shock-force state in the filter and its feed-forward (:mod:`lqg.disturbance`);
        None: the plain design. With it, the estimator runs on the augmented model
        (the ``est_*`` properties), while J, Q, T and S stay those of the plain
        design states.
    """

    model: HSDModel
    op: OperatingPoint
    lin: Linearisation
    red: ReducedModel
    dm: DiscreteModel
    Tp: float
    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    H: np.ndarray
    T: np.ndarray
    S: np.ndarray
    x0: np.ndarray
    weights: Weights
    Q: np.ndarray
    R: np.ndarray
    Qn: np.ndarray
    Rn: np.ndarray
    noise: SensorNoise
    lqr: LQRResult
    kalman: KalmanGains
    K_m: np.ndarray
    form: str
    loop: ClosedLoop
    semiactive: ClippedOptimal
    disturbance: DisturbanceObserver | None = None

    # -- convenience -----------------------------------------------------------------
    @property
    def K(self) -> np.ndarray:
        """LQR gain, MPa of w_v per design unit of z."""
        return self.lqr.K

    @property
    def estimator_gain(self) -> np.ndarray:
        """The gain of the form used: K_F (filter) or L (predictor)."""
        return self.kalman.K_F if self.form == "filter" else self.kalman.L

    @property
    def n_est(self) -> int:
        """Number of estimator states (nz, or nz + 1 with the force state)."""
        return self.A.shape[0] + (0 if self.disturbance is None else 1)

    def estimator_matrices(self) -> dict:
        """A, B, H, K (law row) and gain of the estimator the loop runs (design units)."""
        ob = self.disturbance
        if ob is None:
            return dict(A=self.A, B=self.B, H=self.H, K=self.K, gain=self.estimator_gain)
        return dict(A=ob.A, B=ob.B, H=ob.H, K=ob.K,
                    gain=ob.kalman.K_F if self.form == "filter" else ob.kalman.L)

    def estimator_state(self, x) -> np.ndarray:
        """Estimator state of physical x (SI): z = S (x - x0), and d = 0 if augmented."""
        z = self.design_state(x)
        if self.disturbance is None:
            return z
        return np.concatenate([z, np.zeros(z.shape[:-1] + (1,))], axis=-1)

    @property
    def R_nom(self) -> float:
        """Nominal valve resistance, Pa s/m^3."""
        return self.lin.R_nom

    def design_state(self, x) -> np.ndarray:
        """z = S (x - x0) for physical states x (SI, shape (..., nx))."""
        return (np.asarray(x, dtype=float) - self.x0) @ self.S.T

    def physical_state(self, z) -> np.ndarray:
        """x = x0 + T z (SI) for design states z (shape (..., nz))."""
        return self.x0 + np.asarray(z, dtype=float) @ self.T.T

    def measurement(self, y, pA) -> np.ndarray:
        """Design measurement: deviations of y and pA from the operating point.

        Parameters
        ----------
        y : array_like
            Measured position, m.
        pA : array_like, same shape as ``y``
            Measured chamber-A pressure, Pa gauge.

        Returns
        -------
        ndarray, shape (*y.shape, 2)
            [(y - y0) in mm, (pA - pA0) in MPa], y0 and pA0 from ``x0``.
        """
        iy, ip = self.model.index("y"), self.model.index("pA")
        return np.stack([(np.asarray(y, dtype=float) - self.x0[iy]) / self.red.output_units[0],
                         (np.asarray(pA, dtype=float) - self.x0[ip]) / self.red.output_units[1]],
                        axis=-1)

    def flow_of(self, z) -> np.ndarray:
        """Damper flow q_c (m^3/s) of design states z."""
        return self.physical_state(z)[..., self.model.index("qc")]

    def dp_request(self, w, q_c) -> np.ndarray:
        """Requested valve drop R_nom q_c + w, Pa.

        Parameters
        ----------
        w : array_like
            Design input (drop above the nominal valve's), MPa.
        q_c : array_like
            Damper flow, m^3/s (broadcast with ``w``).

        Returns
        -------
        ndarray
            Requested drop, Pa (sign: that of the flow for a realisable request).
        """
        return self.R_nom * np.asarray(q_c, dtype=float) + self.red.input_unit * np.asarray(
            w, dtype=float)

    def virtual_input(self, dp_valve, q_c) -> np.ndarray:
        """Design input w that a valve drop at flow q_c amounts to (inverse of dp_request).

        Parameters
        ----------
        dp_valve : array_like
            Valve pressure drop, Pa.
        q_c : array_like
            Damper flow, m^3/s (broadcast with ``dp_valve``).

        Returns
        -------
        ndarray
            w = (dp_valve - R_nom q_c) / 1 MPa, MPa.
        """
        return (np.asarray(dp_valve, dtype=float) - self.R_nom * np.asarray(q_c, dtype=float)
                ) / self.red.input_unit

    def stage_cost(self, x, dp_valve) -> np.ndarray:
        """Eq. (52) summand z^T Q_z z + w^T R_z w for physical x (SI) and drop dp_valve (Pa).

        Parameters
        ----------
        x : array_like, shape (N, nx)
            True states, SI.
        dp_valve : array_like, shape (N,)
            Valve pressure drop produced, Pa (for a passive run: what the fixed valve
            gave), turned into w with :meth:`virtual_input`.
        """
        z = self.design_state(x)
        w = self.virtual_input(dp_valve, np.asarray(x, dtype=float)[..., self.model.index("qc")])
        return np.einsum("...i,ij,...j->...", z, self.Q, z) + self.R[0, 0] * w * w

    def controller(self) -> control.StateSpace:
        """Discrete controller y_m -> w_v (design units), see
        :func:`lqg.controller.output_feedback_controller`."""
        return output_feedback_controller(**self.estimator_matrices(), form=self.form,
                                          K_m=self.K_m, dt=self.Tp)

    def margins(self) -> dict:
        """Stability margins with the loop broken at the plant input (w_v).

        Returns
        -------
        dict
            ``lqg``: loop -C(z) P(z) (output feedback); ``lqr``: K (zI - A)^-1 B (state
            feedback). Each: ``vector_margin`` min |1 + L| (distance of the Nyquist
            curve from -1, the margin that cannot be misread), ``gain_margin`` (the
            smallest factor > 1 that destabilises, inf if none) with ``gain_margin_dB``,
            ``phase_margin_deg`` (smallest angular distance from -180 deg at a gain
            crossover, inf if |L| never reaches 1) and ``crossover_rad_s``; evaluated
            on 20000 log-spaced frequencies up to the Nyquist frequency.
        """
        import control
        P = control.ss(self.A, self.B, self.H, np.zeros((2, 1)), self.Tp)
        Lq = -(self.controller() * P)
        Lr = control.ss(self.A, self.B, self.K, np.zeros((1, 1)), self.Tp)
        return {"lqg": loop_margins(Lq, self.Tp), "lqr": loop_margins(Lr, self.Tp)}

    def summary(self) -> dict:
        """JSON-able summary of the design (gains, eigenvalues, margins, choices)."""

        def cplx(v):
            return [[float(np.real(e)), float(np.imag(e))] for e in v]

        Tp = self.Tp
        return {
            "operating_point": {"W_N": self.op.W, "y_s_m": self.op.y_s, "u0_V": self.op.u0,
                                "x0_SI": dict(zip(self.lin.state_names, self.x0.tolist(),
                                                  strict=True))},
            "Tp_s": Tp,
            "R_nom_Pa_s_per_m3": self.R_nom,
            "design_states": [f"{n}" for n in self.red.sys.state_labels],
            "eliminated_states": list(self.red.eliminated),
            "units": {"w_v": "MPa", "F": "kN", "y_m": "mm", "p_m": "MPa"},
            "weights": self.weights.to_dict(),
            "K": self.K.tolist(),
            "K_F": self.kalman.K_F.tolist(),
            "L": self.kalman.L.tolist(),
            "estimator_form": self.form,
            "open_loop_modes": [{"lambda_1_per_s": [m.eigenvalue.real, m.eigenvalue.imag],
                                 "kind": m.kind,
                                 "decays_within_sample": m.decays_within_sample}
                                for m in self.dm.modes],
            "regulator_eigenvalues_z": cplx(self.lqr.eigenvalues),
            "regulator_eigenvalues_s": cplx(np.log(self.lqr.eigenvalues.astype(complex)) / Tp),
            "estimator_eigenvalues_z": cplx(self.loop.eig_estimator),
            "estimator_eigenvalues_s": cplx(np.log(self.loop.eig_estimator.astype(complex)) / Tp),
            "closed_loop_eigenvalues_z": cplx(self.loop.eigenvalues),
            "margins": self.margins(),
            "noise": {"sigma_y_m": self.noise.position_std, "sigma_p_Pa": self.noise.pressure_std,
                      "sigma_F_N": self.noise.shock_force_std},
        }


def loop_margins(L, Tp: float, n: int = 20000) -> dict:
    """Margins of a SISO discrete loop gain L (negative feedback), see LQGDesign.margins.

    Parameters
    ----------
    L : control.StateSpace
        Discrete loop gain (closed loop 1 / (1 + L)); only its first input and output
        are used.
    Tp : float
        Sampling time of L, s.
    n : int
        Number of log-spaced frequencies from 1e-3 rad/s to the Nyquist frequency
        pi / T_p (omega = 0 is added; the last point is exactly z = -1).

    Returns
    -------
    dict
        ``vector_margin`` min |1 + L| (-); ``gain_margin`` (-, inf if no phase
        crossover with -1 < Re L < 0) and ``gain_margin_dB`` (dB); ``phase_margin_deg``
        (deg, inf if |L| never crosses 1) and ``crossover_rad_s`` (rad/s, NaN then);
        phase margin and crossover are read at the grid point before the crossing.
    """
    # z = 1 (DC) and z = -1 (Nyquist) are included: L is real there, and a loop can
    # lose stability through them without a sign change of Im L inside the grid.
    w = np.concatenate([[0.0], np.logspace(-3, np.log10(np.pi / Tp), n)])
    z = np.exp(1j * w * Tp)
    z[-1] = -1.0
    A, B = np.asarray(L.A, dtype=float), np.asarray(L.B, dtype=float)
    C, D = np.asarray(L.C, dtype=float), np.asarray(L.D, dtype=float)
    M = z[:, None, None] * np.eye(A.shape[0]) - A
    Ls = (C @ np.linalg.solve(M, np.broadcast_to(B, (z.size, *B.shape))))[:, 0, 0] + D[0, 0]
    mag = np.abs(Ls)
    vm = float(np.min(np.abs(1.0 + Ls)))
    # gain crossovers: |L| passes 1
    idx = np.nonzero(np.diff(np.sign(mag - 1.0)))[0]
    pm, wc = float("inf"), float("nan")
    for i in idx:
        ph = np.angle(Ls[i])  # (-pi, pi]
        d = np.degrees(np.pi - abs(ph))  # angular distance from -180 deg
        if d < pm:
            pm, wc = float(d), float(w[i])
    # phase crossovers: L crosses the negative real axis
    im = Ls.imag
    jdx = set(np.nonzero(np.diff(np.sign(im)))[0].tolist()) | {0, len(w) - 1}
    gm = float("inf")
    for j in sorted(jdx):
        # interpolate the crossing of the real axis between samples j and j + 1
        if 0 < j < len(w) - 1 and im[j + 1] != im[j]:
            t = im[j] / (im[j] - im[j + 1])
            re = Ls[j].real + t * (Ls[j + 1].real - Ls[j].real)
        else:
            re = Ls[j].real
        if re < 0 and -1.0 / re > 1.0:
            gm = min(gm, -1.0 / re)
    return {"vector_margin": vm, "gain_margin": gm,
            "gain_margin_dB": float(20 * np.log10(gm)) if np.isfinite(gm) else float("inf"),
            "phase_margin_deg": pm, "crossover_rad_s": wc}


def _weights_to_design(weights: Weights, red: ReducedModel, state_names) -> tuple:
    if tuple(weights.state_names) != tuple(state_names):
        raise DesignError(f"weights are for states {weights.state_names}, the model has "
                          f"{tuple(state_names)}")
    Q = check_symmetric_psd("Q", weights.Q, definite=False)
    R = check_symmetric_psd("R", weights.R, definite=True)
    Qz = red.T.T @ Q @ red.T
    Rz = R * red.input_unit**2
    return 0.5 * (Qz + Qz.T), Rz


def _explain_seated_accumulator(err: DesignError, model, op) -> DesignError:
    """A sampling refusal on the accumulator mode, explained when the diaphragm is seated.

    Below its precharge p0 the accumulator takes no oil (the gas side is on its seat),
    so the "accumulator" branch is only the tube's oil and its mode is far faster than
    the working one (e.g. -4.3e3 1/s at W = 5 kN with the defaults, against -18 1/s);
    a controller designed there would act on a damper that does nothing. The message
    says so and how to make the accumulator work: p_A0 >= p0 by raising p_B0
    (p_A0 = (W + A_B p_B0) / A_A) or by lowering the precharge.
    """
    o = model.options
    if "accumulator mode" not in str(err) or o.damper != "passive" \
            or o.accumulator != "polytropic":
        return err
    p = model.params
    pA0 = float(op.x0[model.index("pA")])
    p0 = float(p.accumulator.p0)
    if pA0 >= p0:
        return err
    pB_need = (p0 * float(p.A_A) - op.W) / float(p.A_B)
    return DesignError(
        f"{err}. At this load the accumulator is inactive: the static piston-side "
        f"pressure p_A0 = {pA0 / 1e6:.4g} MPa (W = {op.W:.6g} N) is below the precharge "
        f"p0 = {p0 / 1e6:.4g} MPa, so the diaphragm sits on its seat, the accumulator "
        f"takes no oil and the fast mode is that of the oil alone. Make the accumulator "
        f"work at this load: raise p_B0 from {p.p_B0 / 1e6:.4g} MPa "
        f"to more than {pB_need / 1e6:.4g} MPa (p_A0 = (W + A_B p_B0) / A_A), or lower "
        f"accumulator.p0 below p_A0 (practice ~0.9 p_A0 = {0.9 * pA0 / 1e6:.4g} MPa); "
        f"or design at a shorter T_p as stated (a controller of a seated accumulator, "
        f"which does not damp)")


def design_lqg(params=None, *, options=None, W: float | None = None, u0: float = 5.0,
               x0=None, Tp: float = 1e-3, weights: Weights | None = None,
               noise: SensorNoise | None = None,
               R_nominal: float | Literal["eq25", "jacobian"] = "eq25", K_m=None,
               form: Literal["filter", "predictor"] = "filter",
               semiactive: dict | None = None,
               disturbance: DisturbanceModel | None = None) -> LQGDesign:
    """Design the LQG controller of the semi-active damper.

    Parameters
    ----------
    params : hydraulics.params.HSDParams, optional
        Default ``HSDParams()``.
    options : hydraulics.model.ModelOptions, optional
        Model options of the linearised plant (default: the most physical ones; the
        valve lag is switched off here, it belongs to the plant and the mapping).
    W : float, optional
        Static load, N (default ``params.load.W``).
    u0 : float
        Nominal valve command, V (default 5 V).
    x0 : array_like, optional
        Stated operating state (SI); checked to be an equilibrium.
    Tp : float
        Sampling time, s (default 1 ms).
    weights : Weights, optional
        Default Bryson's rule with :class:`lqg.weights.BrysonLimits` defaults.
    noise : SensorNoise, optional
        Default datasheet values (3 sigma) and a 1 kN shock-force deviation.
    R_nominal : float or {"eq25", "jacobian"}
        Nominal valve resistance, :func:`lqg.design_model.nominal_resistance`.
    K_m : array_like, shape (1, 2), optional
        Measurement gain of Eq. (64), MPa per (mm, MPa); default zero.
    form : {"filter", "predictor"}
        Estimate fed to the law.
    semiactive : dict, optional
        Overrides of :class:`lqg.semiactive.ClippedOptimal` fields.
    disturbance : lqg.disturbance.DisturbanceModel, optional
        Add the shock force as a random-walk state of the filter and feed its estimate
        forward (:mod:`lqg.disturbance`; K_m must then be zero). Default None.

    Raises
    ------
    DesignError
        Non-equilibrium point, too long T_p, bad weights or noise, not stabilisable or
        not detectable design model.
    """
    from dataclasses import replace as dc_replace

    from hydraulics.model import ModelOptions, build_model
    from hydraulics.params import HSDParams

    params = HSDParams() if params is None else params
    options = ModelOptions() if options is None else options
    if options.valve_lag:
        options = dc_replace(options, valve_lag=False)
    if form not in ("filter", "predictor"):
        raise DesignError(f"form must be 'filter' or 'predictor', got {form!r}")
    model = build_model(params, options)
    op = operating_point(model, W=W, u0=u0, x0=x0)
    lin = linearise(model, op, R_nominal=R_nominal)
    red = reduce_invariants(lin)
    try:
        dm = discretise(red, lin, Tp)
    except DesignError as e:
        raise _explain_seated_accumulator(e, model, op) from None
    weights = bryson(state_names=lin.state_names) if weights is None else weights
    Qz, Rz = _weights_to_design(weights, red, lin.state_names)
    lqr = dlqr_checked(dm.A, dm.B, Qz, Rz)
    noise = SensorNoise() if noise is None else noise
    Qn = noise.Qn_SI() / red.disturbance_unit**2
    Rn = noise.Rn_SI() / np.outer(red.output_units, red.output_units)
    kal = dlqe_checked(dm.A, dm.G, dm.H, Qn, Rn)
    Km = np.zeros((1, 2)) if K_m is None else np.atleast_2d(np.asarray(K_m, dtype=float))
    if Km.shape != (1, 2):
        raise DesignError(f"K_m must have shape (1, 2), has {Km.shape}")
    gain = kal.K_F if form == "filter" else kal.L
    obs = None
    if disturbance is None:
        loop = assemble_loop(A=dm.A, B=dm.B, H=dm.H, K=lqr.K, gain=gain, form=form, K_m=Km)
    else:
        if np.any(Km != 0):
            raise DesignError("K_m must be zero with the disturbance observer")
        obs = design_observer(A=dm.A, B=dm.B, G=dm.G, H=dm.H, K=lqr.K, P=lqr.P, R=Rz,
                              Qn=Qn, Rn=Rn, model=disturbance,
                              force_unit=red.disturbance_unit)
        loop = assemble_loop_dob(A=dm.A, B=dm.B, H=dm.H, obs=obs, form=form)
    if np.max(np.abs(loop.eigenvalues)) >= 1.0:
        raise DesignError("the assembled LQG loop is unstable (check K_m)")
    sa = ClippedOptimal.from_model(model, u_nom=u0, Tp=Tp, **(semiactive or {}))
    return LQGDesign(model=model, op=op, lin=lin, red=red, dm=dm, Tp=float(Tp), A=dm.A, B=dm.B,
                     G=dm.G, H=dm.H, T=red.T, S=red.S, x0=op.x0, weights=weights, Q=Qz, R=Rz,
                     Qn=Qn, Rn=Rn, noise=noise, lqr=lqr, kalman=kal, K_m=Km, form=form,
                     loop=loop, semiactive=sa, disturbance=obs)
