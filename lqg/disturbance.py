"""Disturbance observer: the shock force as a random-walk state of the Kalman filter.

The plain design's filter models the shock force F as white noise held over each
sample (Qn = sigma_F^2, :class:`hydraulics.sensors.SensorNoise`): it estimates the states the
force has moved, never the force. A pulse, a brick set down or a robot move is a
*persistent* force, the textbook case for an offset-free / disturbance-observer design
(e.g. Pannocchia and Rawlings 2003; Franklin, Powell, Workman, *Digital Control*, Sec.
8.5). The augmented model (design units, d in kN)::

    [z; d](k+1) = [[A, G], [0, 1]] [z; d](k) + [B; 0] w(k) + [[G, 0], [0, 1]] [psi; eta](k)
    y_m(k)      = [H, 0] [z; d](k) + theta(k)

with E[psi^2] = Qn (the plain design's white part, kept) and E[eta^2] = q_d, the
variance of the force's change per sample (:attr:`DisturbanceModel.step_std`).
The force mode (z = 1) is observable through y and pA (the quasi-static line
A_A dp_A + k_B dy = dF has a non-zero DC gain from F to both), so the steady Kalman
gain exists (checked by :func:`lqg.riccati.dlqe_checked`).

Control law. d is not controllable, so the augmented pair has no LQR solution; the
law is the plain LQR plus the optimal feed-forward of a *constant* known disturbance.
For ``x+ = A x + B w + G d`` with d constant and stage cost x'Qx + w'Rw, the Bellman
equation with V(x) = x'Px + 2 g'x + c gives w = -K x - M B'(P G d + g), M = (R + B'PB)^-1,
and the linear term solves g = A_cl'(P G d + g), A_cl = A - B K (the cross terms cancel
because K'(R + B'PB) = A'PB), so g = (I - A_cl')^-1 A_cl' P G d and::

    w = -K x - K_d d,   K_d = (R + B'PB)^-1 B' (I - A_cl')^-1 P G

(:func:`feedforward_gain`). The one-step "- (R + B'PB)^-1 B'P G d" is its first term
only (it ignores that d persists). Certainty equivalence: the law uses the filtered
estimate [z; d](k|k), so the controller's gain row is [K, K_d].

Separation. On the real plant (d is no state of it) the loop of plant (nz) and
augmented estimator (nz + 1) has the eigenvalues eig(A - B K) together with the
augmented filter's error eigenvalues eig((I - K_F H_a) A_a) (filter form) or
eig(A_a - L H_a) (predictor form): the error e = [z; 0] - x_hat obeys the augmented
error recursion because the true force deviation 0 is a constant, and the plant's
closed-loop block is A - B K since the d column of [K, K_d] acts only through
the estimate. :func:`assemble_loop_dob` builds that loop explicitly for the test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lqg.controller import ClosedLoop
from lqg.riccati import KalmanGains, dlqe_checked
from rbs_base.errors import DesignError


@dataclass(frozen=True)
class DisturbanceModel:
    """Random-walk model of the shock force in the Kalman filter.

    Attributes
    ----------
    step_std : float
        Standard deviation of the force's change over one sample, N (assumption:
        1 kN, the design shock of the paper's Figs. 11-16 and of ``SensorNoise``: a
        pulse of that size may start in any sample).
    keep_white : bool
        Keep the plain design's white force noise (Qn) as well (default True).
    """

    step_std: float = 1000.0
    keep_white: bool = True

    def __post_init__(self) -> None:
        v = self.step_std
        if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
            raise DesignError(f"DisturbanceModel.step_std = {v!r} N must be finite and > 0")


@dataclass(frozen=True)
class DisturbanceObserver:
    """The augmented estimator and the feed-forward gain (design units, d in kN).

    Attributes
    ----------
    A, B, G, H : ndarray
        Augmented model, shapes (n+1, n+1), (n+1, 1), (n+1, 2), (2, n+1).
    Qn : ndarray, shape (2, 2)
        Process-noise covariance of [psi, eta], kN^2.
    K_d : ndarray, shape (1, 1)
        Feed-forward gain of the force estimate, MPa of w per kN.
    K : ndarray, shape (1, n+1)
        Gain row of the law on the augmented estimate, [K_lqr, K_d].
    kalman : KalmanGains
        Steady gains of the augmented filter.
    model : DisturbanceModel
    """

    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    H: np.ndarray
    Qn: np.ndarray
    K_d: np.ndarray
    K: np.ndarray
    kalman: KalmanGains
    model: DisturbanceModel


def feedforward_gain(*, A, B, G, K, P, R) -> np.ndarray:
    """Optimal feed-forward of a constant known disturbance (module docstring).

    Parameters
    ----------
    A, B, G : array_like
        Discrete model, shapes (n, n), (n, m), (n, q).
    K : array_like, shape (m, n)
        LQR gain of (A, B, Q, R).
    P : array_like, shape (n, n)
        Stabilising DARE solution belonging to K.
    R : array_like, shape (m, m)
        Input weight.

    Returns
    -------
    ndarray, shape (m, q)
        K_d of w = -K x - K_d d.
    """
    A, B, G, K, P, R = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, G, K, P, R))
    Acl = A - B @ K
    if np.max(np.abs(np.linalg.eigvals(Acl))) >= 1.0:
        raise DesignError("feedforward_gain: A - B K is not stable")
    n = A.shape[0]
    h = np.linalg.solve(np.eye(n) - Acl.T, P @ G)
    return np.linalg.solve(R + B.T @ P @ B, B.T @ h)


@dataclass(frozen=True)
class AugmentedModel:
    """The plain discrete model with the force as a random-walk state (module docstring).

    Attributes
    ----------
    A : ndarray, shape (n+1, n+1)
        [[A, G], [0, 1]].
    B : ndarray, shape (n+1, m)
        [B; 0].
    G : ndarray, shape (n+1, 2)
        Process-noise matrix of [psi, eta]: [[G, 0], [0, 1]].
    H : ndarray, shape (p, n+1)
        [H, 0].
    """

    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    H: np.ndarray


def augment(*, A, B, G, H) -> AugmentedModel:
    """Augmented matrices of the module docstring.

    Parameters
    ----------
    A, B, G, H : array_like
        Plain discrete model, shapes (n, n), (n, m), (n, 1), (p, n), design units
        (G per design force unit).

    Returns
    -------
    AugmentedModel
        A (n+1, n+1), B (n+1, m), G (n+1, 2) (inputs psi, eta), H (p, n+1).

    Raises
    ------
    DesignError
        G has more than one column.
    """
    A, B, G, H = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, G, H))
    n, q = A.shape[0], G.shape[1]
    if q != 1:
        raise DesignError(f"one disturbance input expected, G has shape {G.shape}")
    Aa = np.block([[A, G], [np.zeros((1, n)), np.ones((1, 1))]])
    Ba = np.vstack([B, np.zeros((1, B.shape[1]))])
    Ga = np.block([[G, np.zeros((n, 1))], [np.zeros((1, 1)), np.ones((1, 1))]])
    Ha = np.hstack([H, np.zeros((H.shape[0], 1))])
    return AugmentedModel(A=Aa, B=Ba, G=Ga, H=Ha)


def design_observer(*, A, B, G, H, K, P, R, Qn, Rn, model: DisturbanceModel,
                    force_unit: float) -> DisturbanceObserver:
    """Augmented Kalman filter and feed-forward gain.

    Parameters
    ----------
    A, B, G, H : array_like
        Plain discrete design model (design units; G per design force unit).
    K, P, R : array_like
        Plain LQR gain, DARE solution and input weight.
    Qn : array_like, shape (1, 1)
        Plain white force covariance, design force units squared.
    Rn : array_like, shape (2, 2)
        Measurement covariance.
    model : DisturbanceModel
    force_unit : float
        SI value of one design force unit, N (1e3: kN).
    """
    aug = augment(A=A, B=B, G=G, H=H)
    Aa, Ba, Ga, Ha = aug.A, aug.B, aug.G, aug.H
    qw = float(np.asarray(Qn, dtype=float).reshape(-1)[0]) if model.keep_white else 0.0
    Qa = np.diag([qw, (model.step_std / force_unit) ** 2])
    kal = dlqe_checked(Aa, Ga, Ha, Qa, Rn)
    Kd = feedforward_gain(A=A, B=B, G=G, K=K, P=P, R=R)
    Ka = np.hstack([np.atleast_2d(K), Kd])
    return DisturbanceObserver(A=Aa, B=Ba, G=Ga, H=Ha, Qn=Qa, K_d=Kd, K=Ka, kalman=kal,
                               model=model)


def assemble_loop_dob(*, A, B, H, obs: DisturbanceObserver, form: str = "filter") -> ClosedLoop:
    """Real plant (A, B, H; no force state) + augmented estimator + law, stacked.

    Stacked state [z(k); x_e(k)], x_e the augmented prior x(k|k-1). Filter form:
    ``x_f = x_e + K_F (H z - H_a x_e)``, ``w = -[K, K_d] x_f``, ``x_e+ = A_a x_f + B_a w``.
    Predictor: ``w = -[K, K_d] x_e``, ``x_e+ = A_a x_e + B_a w + L (H z - H_a x_e)``.

    Parameters
    ----------
    A, B, H : array_like
        Plain discrete design model, shapes (n, n), (n, m), (p, n), design units.
    obs : DisturbanceObserver
        Augmented estimator and gain row (:func:`design_observer`).
    form : {"filter", "predictor"}
        Estimate the law uses.

    Returns
    -------
    ClosedLoop
        ``eig_regulator`` = eig(A - B K), ``eig_estimator`` the augmented error
        eigenvalues of the form (the separation claim, module docstring).

    Raises
    ------
    DesignError
        Unknown ``form``.
    """
    A, B, H = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, H))
    n = A.shape[0]
    Ka, Aa, Ba, Ha = obs.K, obs.A, obs.B, obs.H
    na = Aa.shape[0]
    Ia = np.eye(na)
    if form == "filter":
        KF = obs.kalman.K_F
        Fx, Fe = KF @ H, Ia - KF @ Ha
        Ux, Ue = -Ka @ Fx, -Ka @ Fe
        Axx, Axe = A + B @ Ux, B @ Ue
        Aex, Aee = Aa @ Fx + Ba @ Ux, Aa @ Fe + Ba @ Ue
        est = np.linalg.eigvals((Ia - KF @ Ha) @ Aa)
    elif form == "predictor":
        L = obs.kalman.L
        Axx, Axe = A, -B @ Ka
        Aex, Aee = L @ H, Aa - Ba @ Ka - L @ Ha
        est = np.linalg.eigvals(Aa - L @ Ha)
    else:
        raise DesignError(f"form must be 'predictor' or 'filter', got {form!r}")
    A_cl = np.block([[Axx, Axe], [Aex, Aee]])
    K = Ka[:, :n]
    return ClosedLoop(A_cl=A_cl, form=form, eigenvalues=np.linalg.eigvals(A_cl),
                      eig_regulator=np.linalg.eigvals(A - B @ K), eig_estimator=est)
