"""Discrete Kalman filter, Eqs. (63)-(72): time-varying and steady-state, both forms.

Model (Eq. 63): ``x(k+1) = A x(k) + B u(k) + G psi(k)``, ``y_m(k) = H x(k) + theta(k)``,
``E[psi psi^T] = Qn``, ``E[theta theta^T] = Rn`` (Eq. 72).

One sample of the filter, in the order a real-time loop runs it
(:meth:`KalmanFilter.step`; the parts are :meth:`~KalmanFilter.correct` and
:meth:`~KalmanFilter.predict`):

1. **corrector** (measurement update, Eqs. 69-71) with the measurement y_m(k):
   ``x(k|k) = x(k|k-1) + K_F (y_m(k) - H x(k|k-1))``,
   ``K_F = P(k|k-1) H^T (H P(k|k-1) H^T + Rn)^-1``, ``P(k|k) = (I - K_F H) P(k|k-1)``;
2. the control law uses the **filtered** estimate x(k|k) (project choice: it contains
   the newest measurement; the computation delay is neglected, sampled-data practice
   at 1 kHz);
3. **predictor** (time update, Eqs. 67-68) with the applied input u(k):
   ``x(k+1|k) = A x(k|k) + B u(k)``, ``P(k+1|k) = A P(k|k) A^T + G Qn G^T``.

Eq. (68) prints ``+ Qn``; with a process-noise matrix G (Eq. 63) the covariance added
is ``G Qn G^T`` (Qn is the scalar variance of the shock force, Section 5).

With the steady-state gain (``control.dlqe``) the same recursion runs with constant
K_F; the equivalent one-line predictor form ``x(k+1|k) = A x(k|k-1) + B u(k) +
L (y_m(k) - H x(k|k-1))`` uses ``L = A K_F`` (see :mod:`lqg.riccati`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lqg.riccati import KalmanGains, check_symmetric_psd, dlqe_checked
from rbs_base.errors import DesignError


@dataclass(frozen=True)
class Estimate:
    """Filter state at one sample.

    Attributes
    ----------
    x : ndarray, shape (n,)
        State estimate (design units).
    P : ndarray, shape (n, n)
        Its error covariance (design units squared).
    """

    x: np.ndarray
    P: np.ndarray


@dataclass(frozen=True)
class Correction:
    """Result of the measurement update, Eqs. (69)-(71).

    Attributes
    ----------
    estimate : Estimate
        x(k|k) and P(k|k) (design units, squared).
    K_F : ndarray, shape (n, p)
        The gain K_F(k) of Eq. (70), state units per measurement unit.
    """

    estimate: Estimate
    K_F: np.ndarray


@dataclass(frozen=True)
class FilterStep:
    """One sample of the time-varying filter (:meth:`KalmanFilter.step`).

    Attributes
    ----------
    posterior : Estimate
        x(k|k), P(k|k): the estimate the control law uses.
    u : ndarray, shape (m,)
        Input applied during sample k (given, or the law's value at x(k|k)).
    prior : Estimate
        x(k+1|k), P(k+1|k): the prior of the next sample.
    K_F : ndarray, shape (n, p)
        The gain K_F(k) of Eq. (70).
    """

    posterior: Estimate
    u: np.ndarray
    prior: Estimate
    K_F: np.ndarray


@dataclass(frozen=True)
class KalmanFilter:
    """Discrete Kalman filter on a linear model (design coordinates).

    Attributes
    ----------
    A : ndarray, shape (n, n)
        Discrete state matrix.
    B : ndarray, shape (n, m)
        Discrete input matrix.
    G : ndarray, shape (n, q)
        Process-noise matrix.
    H : ndarray, shape (p, n)
        Measurement matrix.
    Qn : ndarray, shape (q, q)
        Process-noise covariance.
    Rn : ndarray, shape (p, p)
        Measurement-noise covariance.
    gains : KalmanGains
        Steady-state gains and covariances (both forms).
    """

    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    H: np.ndarray
    Qn: np.ndarray
    Rn: np.ndarray
    gains: KalmanGains

    @classmethod
    def design(cls, *, A, B, G, H, Qn, Rn) -> KalmanFilter:
        """Build the filter and its steady-state gains (``control.dlqe``).

        Parameters
        ----------
        A, B, G, H : array_like
            Discrete model matrices of Eq. (63), shapes (n, n), (n, m), (n, q), (p, n).
        Qn : array_like, shape (q, q)
            Process-noise covariance (>= 0).
        Rn : array_like, shape (p, p)
            Measurement-noise covariance (> 0).

        Raises
        ------
        DesignError
            See :func:`lqg.riccati.dlqe_checked`.
        """
        A = np.atleast_2d(np.asarray(A, dtype=float))
        B = np.atleast_2d(np.asarray(B, dtype=float))
        G = np.atleast_2d(np.asarray(G, dtype=float))
        H = np.atleast_2d(np.asarray(H, dtype=float))
        if B.shape[0] != A.shape[0]:
            raise DesignError(f"B must have {A.shape[0]} rows, has shape {B.shape}")
        gains = dlqe_checked(A, G, H, Qn, Rn)
        Qn = check_symmetric_psd("Qn", Qn, definite=False)
        Rn = check_symmetric_psd("Rn", Rn, definite=True)
        return cls(A=A, B=B, G=G, H=H, Qn=Qn, Rn=Rn, gains=gains)

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    # -- time-varying form (Eqs. 67-71) -------------------------------------------
    def correct(self, prior: Estimate, y_m) -> Correction:
        """Measurement update, Eqs. (69)-(71).

        Parameters
        ----------
        prior : Estimate
            x(k|k-1), P(k|k-1).
        y_m : array_like, shape (p,)
            Measurement y_m(k) (design units).

        Returns
        -------
        Correction
            ``estimate``: x(k|k), P(k|k) (Joseph form, which stays symmetric and
            positive); ``K_F``: the gain K_F(k) of Eq. (70), shape (n, p).
        """
        y = np.asarray(y_m, dtype=float).reshape(-1)
        H, P = self.H, prior.P
        S = H @ P @ H.T + self.Rn
        K_F = np.linalg.solve(S, H @ P).T
        x = prior.x + K_F @ (y - H @ prior.x)
        IKH = np.eye(self.n) - K_F @ H
        # Joseph form equals (I - K_F H) P (Eq. 71) for the optimal gain, but keeps
        # P symmetric positive in floating point over long runs.
        P_new = IKH @ P @ IKH.T + K_F @ self.Rn @ K_F.T
        return Correction(estimate=Estimate(x=x, P=0.5 * (P_new + P_new.T)), K_F=K_F)

    def predict(self, post: Estimate, u) -> Estimate:
        """Time update, Eqs. (67)-(68): x(k+1|k), P(k+1|k).

        Parameters
        ----------
        post : Estimate
            x(k|k), P(k|k).
        u : array_like, shape (m,)
            Input applied during sample k (design units).
        """
        u = np.asarray(u, dtype=float).reshape(-1)
        x = self.A @ post.x + self.B @ u
        P = self.A @ post.P @ self.A.T + self.G @ self.Qn @ self.G.T
        return Estimate(x=x, P=0.5 * (P + P.T))

    def step(self, prior: Estimate, *, y_m, u=None, law=None) -> FilterStep:
        """One sample of the time-varying filter, in the order a real-time loop runs it.

        Corrector (Eqs. 69-71) with y_m(k), then the input u(k) (given, or
        ``law(x(k|k))``: the law uses the filtered estimate), then the predictor
        (Eqs. 67-68).

        Parameters
        ----------
        prior : Estimate
            x(k|k-1), P(k|k-1) (design units).
        y_m : array_like, shape (p,)
            Measurement y_m(k), design units.
        u : array_like, shape (m,), optional
            Input applied during sample k, design units.
        law : callable, optional
            x(k|k) -> u(k) (e.g. ``lambda x: lqg.controller.state_feedback(K=K, x=x)``).
            Exactly one of ``u`` and ``law`` must be given.

        Returns
        -------
        FilterStep
            x(k|k), P(k|k); u(k); x(k+1|k), P(k+1|k); K_F(k).

        Raises
        ------
        DesignError
            Neither or both of ``u`` and ``law`` given.
        """
        if (u is None) == (law is None):
            raise DesignError("KalmanFilter.step needs exactly one of u (the applied "
                              "input) and law (x(k|k) -> u)")
        c = self.correct(prior, y_m)
        uk = np.asarray(law(c.estimate.x) if law is not None else u, dtype=float).reshape(-1)
        return FilterStep(posterior=c.estimate, u=uk, prior=self.predict(c.estimate, uk),
                          K_F=c.K_F)

    # -- steady-state forms -------------------------------------------------------
    def correct_steady(self, x_prior, y_m) -> np.ndarray:
        """Filter form with the constant gain: x(k|k) = x(k|k-1) + K_F (y - H x(k|k-1)).

        Parameters
        ----------
        x_prior : array_like, shape (n,)
            Prior estimate x(k|k-1), model units (design units in this project).
        y_m : array_like, shape (p,)
            Measurement y_m(k), model units.

        Returns
        -------
        ndarray, shape (n,)
            Filtered estimate x(k|k).
        """
        x_prior = np.asarray(x_prior, dtype=float)
        y = np.asarray(y_m, dtype=float).reshape(-1)
        return x_prior + self.gains.K_F @ (y - self.H @ x_prior)

    def predict_steady(self, x_post, u) -> np.ndarray:
        """Time update of the steady filter: x(k+1|k) = A x(k|k) + B u(k).

        Parameters
        ----------
        x_post : array_like, shape (n,)
            Filtered estimate x(k|k), model units (design units in this project).
        u : array_like, shape (m,)
            Input applied during sample k, model units.

        Returns
        -------
        ndarray, shape (n,)
            Predicted estimate x(k+1|k).
        """
        return self.A @ np.asarray(x_post, dtype=float) + self.B @ np.asarray(
            u, dtype=float).reshape(-1)

    def predictor_step(self, x_prior, u, y_m) -> np.ndarray:
        """One-line predictor form: x(k+1|k) = A x(k|k-1) + B u(k) + L (y(k) - H x(k|k-1)).

        Parameters
        ----------
        x_prior : array_like, shape (n,)
            Prior estimate x(k|k-1), model units (design units in this project).
        u : array_like, shape (m,)
            Input applied during sample k, model units.
        y_m : array_like, shape (p,)
            Measurement y_m(k), model units.

        Returns
        -------
        ndarray, shape (n,)
            Next prior estimate x(k+1|k), with L = A K_F.
        """
        x_prior = np.asarray(x_prior, dtype=float)
        y = np.asarray(y_m, dtype=float).reshape(-1)
        return (self.A @ x_prior + self.B @ np.asarray(u, dtype=float).reshape(-1)
                + self.gains.L @ (y - self.H @ x_prior))

    def initial(self, x0=None, P0=None) -> Estimate:
        """Initial prior x(0|-1), P(0|-1): defaults zero and the steady P_pred.

        Parameters
        ----------
        x0 : array_like, shape (n,), optional
            Initial estimate, model units (default zero: the operating point).
        P0 : array_like, shape (n, n), optional
            Its error covariance, model units squared (default a copy of the steady
            prior covariance ``gains.P_pred``; not checked).

        Returns
        -------
        Estimate
        """
        x = np.zeros(self.n) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
        P = self.gains.P_pred.copy() if P0 is None else np.asarray(P0, dtype=float)
        return Estimate(x=x, P=P)
