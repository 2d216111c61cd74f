"""Control laws (53), (60), (64), the reference gain (62) and the assembled LQG loop.

Laws, all in design coordinates:

* (53) ``u = -K x``;
* (60) ``u = -K x + K_r y_r`` with ``K_r = [C (I - A + B K)^-1 B]^-1`` (62), which makes the
  steady output equal y_r; it needs as many inputs as tracked outputs and a plant that
  can hold an output away from zero with a steady input. The semi-active valve cannot
  (a steady pressure drop needs a steady flow, docs/model.md §6), so K_r is
  exercised in the tests on a mass-spring plant with a real force input;
* (64) ``u = -K x_hat + K_m y_m``, K_m the measurement feed-through (default 0).

Separation (77)-(78), as docs/model.md §6 states it, is checked on the loop that
:func:`assemble_loop` builds explicitly from plant + estimator + law:

* predictor form (estimate x(k|k-1), gain L = A K_F): closed-loop eigenvalues are
  eig(A + B (K_m H - K)) and eig(A - L H);
* filter form (estimate x(k|k), gain K_F): eig(A + B (K_m H - K)) and eig((I - K_F H) A).

With K_m = 0 the regulator block is A - B K; a feed-through K_m changes only that block
to A + B (K_m H - K) (Eq. 77): the input cancels from the error recursion in both forms
(e(k+1) = (A - L H) e(k), resp. A (I - K_F H) e(k)), so the estimator eigenvalues stay.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from rbs_base.errors import DesignError

Form = Literal["predictor", "filter"]


def state_feedback(*, K, x) -> np.ndarray:
    """Eq. (53): u = -K x.

    Parameters
    ----------
    K : array_like, shape (m, n)
        LQR gain (input units per state unit).
    x : array_like, shape (n,)
        State (or its estimate), design units.
    """
    return -np.asarray(K, dtype=float) @ np.asarray(x, dtype=float)


def tracking_law(*, K, K_r, x, y_r) -> np.ndarray:
    """Eq. (60): u = -K x + K_r y_r.

    Parameters
    ----------
    K : array_like, shape (m, n)
        State-feedback gain, input units per state unit.
    K_r : array_like, shape (m, p)
        Reference gain, input units per output unit (:func:`reference_gain`).
    x : array_like, shape (n,)
        State (or its estimate), in the model's units (design units in this project).
    y_r : float or array_like, shape (p,)
        Reference of the tracked outputs, output units.

    Returns
    -------
    ndarray, shape (m,)
        Input u, input units.
    """
    return (-np.asarray(K, dtype=float) @ np.asarray(x, dtype=float)
            + np.asarray(K_r, dtype=float) @ np.atleast_1d(np.asarray(y_r, dtype=float)))


def lqg_law(*, K, x_hat, y_m=None, K_m=None) -> np.ndarray:
    """Eq. (64): u = -K x_hat + K_m y_m (K_m None or zero: pure estimate feedback).

    Parameters
    ----------
    K : array_like, shape (m, n)
        LQR gain.
    x_hat : array_like, shape (n,)
        State estimate used by the law (the filtered x(k|k) in this project).
    y_m : array_like, shape (p,), optional
        Measurement vector (design units); needed when K_m is given.
    K_m : array_like, shape (m, p), optional
        Measurement gain; default none.
    """
    u = -np.asarray(K, dtype=float) @ np.asarray(x_hat, dtype=float)
    if K_m is not None:
        if y_m is None:
            raise DesignError("lqg_law: K_m given but no measurement y_m")
        u = u + np.asarray(K_m, dtype=float) @ np.asarray(y_m, dtype=float)
    return u


def reference_gain(*, A, B, C, K) -> np.ndarray:
    """Eq. (62): K_r = [C (I - A + B K)^-1 B]^-1 (discrete time).

    Parameters
    ----------
    A : array_like, shape (n, n)
        Discrete state matrix.
    B : array_like, shape (n, m)
        Discrete input matrix.
    C : array_like, shape (m, n)
        Tracked outputs (as many as inputs).
    K : array_like, shape (m, n)
        State-feedback gain (A - B K must be stable).

    Returns
    -------
    ndarray, shape (m, m)
        K_r, input units per output unit.

    Raises
    ------
    DesignError
        Non-square tracking problem, 1 an eigenvalue of A - B K, or a singular DC gain
        (the input cannot hold the output: e.g. a semi-active valve at zero flow).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.atleast_2d(np.asarray(B, dtype=float))
    C = np.atleast_2d(np.asarray(C, dtype=float))
    K = np.atleast_2d(np.asarray(K, dtype=float))
    n, m = B.shape
    if C.shape != (m, n):
        raise DesignError(f"reference_gain needs as many tracked outputs as inputs: C has "
                          f"shape {C.shape}, expected ({m}, {n})")
    M = np.eye(n) - A + B @ K
    if np.linalg.cond(M) > 1e12:
        raise DesignError("reference_gain: A - B K has an eigenvalue at z = 1")
    dc = C @ np.linalg.solve(M, B)
    if np.linalg.cond(dc) > 1e12:
        raise DesignError(
            "reference_gain: the closed-loop DC gain C (I - A + B K)^-1 B is singular; "
            "the input cannot hold these outputs at a reference (steady tracking "
            "impossible)")
    return np.linalg.inv(dc)


@dataclass(frozen=True)
class ClosedLoop:
    """The assembled (noise-free) LQG loop.

    Attributes
    ----------
    A_cl : ndarray, shape (2n, 2n)
        Loop matrix on the stacked state [x(k); x_est(k)] where x_est is x(k|k-1)
        (both forms; the filter form computes x(k|k) from it inside the sample).
    form : str
        "predictor" or "filter".
    eigenvalues : ndarray, shape (2n,)
        eig(A_cl).
    eig_regulator : ndarray, shape (n,)
        eig(A + B (K_m H - K)), the block Xx of Eq. (77).
    eig_estimator : ndarray, shape (n,)
        Estimator error eigenvalues of the form used: eig(A - L H) or eig((I - K_F H) A).
    """

    A_cl: np.ndarray
    form: str
    eigenvalues: np.ndarray
    eig_regulator: np.ndarray
    eig_estimator: np.ndarray


def _loop_matrices(*, A, B, H, K, gain, K_m):
    """The loop's matrices as 2-D float arrays, K_m defaulting to zero; shapes checked."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.atleast_2d(np.asarray(B, dtype=float))
    H = np.atleast_2d(np.asarray(H, dtype=float))
    K = np.atleast_2d(np.asarray(K, dtype=float))
    Lg = np.atleast_2d(np.asarray(gain, dtype=float))
    n, m = B.shape
    p = H.shape[0]
    Km = np.zeros((m, p)) if K_m is None else np.atleast_2d(np.asarray(K_m, dtype=float))
    if Km.shape != (m, p):
        raise DesignError(f"K_m must have shape ({m}, {p}), has {Km.shape}")
    if Lg.shape != (n, p):
        raise DesignError(f"estimator gain must have shape ({n}, {p}), has {Lg.shape}")
    return A, B, H, K, Lg, Km


def assemble_loop(*, A, B, H, K, gain, form: Form = "filter", K_m=None) -> ClosedLoop:
    """Plant + estimator + law, stacked explicitly (no use of the separation result).

    Parameters
    ----------
    A, B, H : array_like
        Discrete plant, shapes (n, n), (n, m), (p, n).
    K : array_like, shape (m, n)
        LQR gain.
    gain : array_like, shape (n, p)
        The estimator gain of ``form``: L (predictor) or K_F (filter).
    form : {"predictor", "filter"}
        Predictor: ``xe(k+1) = A xe + B u + L (y - H xe)``, ``u = -K xe + K_m y``.
        Filter: ``xf = xe + K_F (y - H xe)``, ``u = -K xf + K_m y``,
        ``xe(k+1) = A xf + B u``.
    K_m : array_like, shape (m, p), optional
        Measurement feed-through of Eq. (64); default 0.

    Returns
    -------
    ClosedLoop
        With y = H x (noise-free).
    """
    A, B, H, K, Lg, Km = _loop_matrices(A=A, B=B, H=H, K=K, gain=gain, K_m=K_m)
    n = B.shape[0]
    I = np.eye(n)
    if form == "predictor":
        # u = -K xe + Km H x
        Ux, Ue = Km @ H, -K
        Axx = A + B @ Ux
        Axe = B @ Ue
        Aex = B @ Ux + Lg @ H
        Aee = A + B @ Ue - Lg @ H
        est = np.linalg.eigvals(A - Lg @ H)
    elif form == "filter":
        # xf = (I - KF H) xe + KF H x ; u = -K xf + Km H x
        Fx, Fe = Lg @ H, I - Lg @ H
        Ux, Ue = -K @ Fx + Km @ H, -K @ Fe
        Axx = A + B @ Ux
        Axe = B @ Ue
        Aex = A @ Fx + B @ Ux
        Aee = A @ Fe + B @ Ue
        est = np.linalg.eigvals((I - Lg @ H) @ A)
    else:
        raise DesignError(f"form must be 'predictor' or 'filter', got {form!r}")
    A_cl = np.block([[Axx, Axe], [Aex, Aee]])
    return ClosedLoop(A_cl=A_cl, form=form, eigenvalues=np.linalg.eigvals(A_cl),
                      eig_regulator=np.linalg.eigvals(A + B @ (Km @ H - K)),
                      eig_estimator=est)


def match_eigenvalues(a, b) -> float:
    """Largest distance between two eigenvalue sets after optimal pairing.

    Parameters
    ----------
    a, b : array_like of complex, same length
        The two spectra.

    Returns
    -------
    float
        max_i |a_i - b_pi(i)| for the pairing pi minimising the total distance.
    """
    from scipy.optimize import linear_sum_assignment

    a = np.asarray(a, dtype=complex).ravel()
    b = np.asarray(b, dtype=complex).ravel()
    if a.size != b.size:
        raise DesignError(f"eigenvalue sets differ in size ({a.size} vs {b.size})")
    D = np.abs(a[:, None] - b[None, :])
    r, c = linear_sum_assignment(D)
    return float(D[r, c].max()) if a.size else 0.0


def output_feedback_controller(*, A, B, H, K, gain, form: Form = "filter", K_m=None,
                               dt: float = True):
    """The LQG controller as a discrete system y_m -> u (python-control StateSpace).

    Controller state: the prior estimate x(k|k-1). Filter form:
    ``Ac = (A - B K)(I - K_F H)``, ``Bc = (A - B K) K_F + B K_m``,
    ``Cc = -K (I - K_F H)``, ``Dc = K_m - K K_F``. Predictor form:
    ``Ac = A - B K - L H``, ``Bc = L + B K_m``, ``Cc = -K``, ``Dc = K_m``. With the plant
    (A, B, H, 0) the positive-feedback interconnection is the loop of
    :func:`assemble_loop`.

    Parameters
    ----------
    A, B, H, K, gain, form, K_m
        As :func:`assemble_loop`.
    dt : float or True
        Sampling time of the returned system, s.
    """
    import control

    A, B, H, K, Lg, Km = _loop_matrices(A=A, B=B, H=H, K=K, gain=gain, K_m=K_m)
    n = B.shape[0]
    if form == "filter":
        F = np.eye(n) - Lg @ H
        Ac = (A - B @ K) @ F
        Bc = (A - B @ K) @ Lg + B @ Km
        Cc = -K @ F
        Dc = Km - K @ Lg
    elif form == "predictor":
        # xe+ = A xe + B u + L (y - H xe), u = -K xe + Km y
        Ac = A - B @ K - Lg @ H
        Bc = Lg + B @ Km
        Cc = -K
        Dc = Km
    else:
        raise DesignError(f"form must be 'predictor' or 'filter', got {form!r}")
    return control.ss(Ac, Bc, Cc, Dc, dt)
