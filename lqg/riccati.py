"""Discrete LQR and steady-state Kalman gains with the checks a textbook solver skips.

Both gains come from python-control (``control.dlqr``, ``control.dlqe``, which call
SciPy's ``solve_discrete_are`` when slycot is absent). Before calling them this module
checks what the Riccati equation needs to have a stabilising solution:

* LQR: (A, B) stabilisable, and no mode of A on the unit circle unobservable through
  Q (Q = Q^T >= 0, R = R^T > 0);
* Kalman: (H, A) detectable, and no mode of A on the unit circle unreachable from the
  process noise G Qn^(1/2) (Qn >= 0, Rn > 0).

A failed check raises :class:`rbs_base.errors.DesignError` naming the mode; a solver
that returned a gain anyway would return a meaningless one (docs/model.md §4:
the closed hydraulic chambers give two uncontrollable modes at z = 1).

Conventions (python-control / MATLAB): ``x(k+1) = A x(k) + B u(k) + G w(k)``,
``y(k) = H x(k) + v(k)``, ``E[w w^T] = Qn``, ``E[v v^T] = Rn``.

Kalman gains, as verified in ``tests/test_lqg_riccati.py``:

* ``control.dlqe`` returns the **predictor** gain ``L`` of
  ``x(k+1|k) = A x(k|k-1) + B u(k) + L (y(k) - H x(k|k-1))`` and the **a-priori**
  covariance ``P = P(k|k-1)``;
* the paper's corrector gain (Eq. 70) is ``K_F = P H^T (H P H^T + Rn)^-1`` and
  ``L = A K_F``; the a-posteriori covariance (Eq. 71) is ``P(k|k) = (I - K_F H) P``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rbs_base.errors import DesignError

#: Relative tolerance of the PBH rank tests (smallest singular value of
#: [lambda I - A, B] relative to the norm of [A, B]). Matrices must be scaled first.
PBH_RTOL = 1e-9
#: A discrete mode with |z| >= 1 - UNIT_CIRCLE_TOL counts as "not asymptotically stable".
UNIT_CIRCLE_TOL = 1e-9


@dataclass(frozen=True)
class LQRResult:
    """Discrete LQR solution (Eqs. 55-56).

    Attributes
    ----------
    K : ndarray, shape (m, n)
        Feedback gain of u = -K x (input units per state unit).
    P : ndarray, shape (n, n)
        Stabilising solution of the DARE (cost units per state unit squared).
    eigenvalues : ndarray, shape (n,)
        Closed-loop eigenvalues eig(A - B K) (discrete, dimensionless).
    """

    K: np.ndarray
    P: np.ndarray
    eigenvalues: np.ndarray


@dataclass(frozen=True)
class KalmanGains:
    """Steady-state Kalman filter in both forms.

    Attributes
    ----------
    L : ndarray, shape (n, p)
        Predictor gain (what ``control.dlqe`` returns), ``L = A K_F``.
    K_F : ndarray, shape (n, p)
        Corrector (filter) gain of Eq. (70).
    P_pred : ndarray, shape (n, n)
        Steady a-priori error covariance P(k|k-1) (state units squared).
    P_filt : ndarray, shape (n, n)
        Steady a-posteriori error covariance P(k|k) = (I - K_F H) P_pred.
    eig_predictor : ndarray, shape (n,)
        Error eigenvalues of the predictor form, eig(A - L H).
    eig_filter : ndarray, shape (n,)
        Error eigenvalues of the filter form, eig((I - K_F H) A) (equal as a set to
        eig(A - L H); both are returned so each form can be checked on its own).
    """

    L: np.ndarray
    K_F: np.ndarray
    P_pred: np.ndarray
    P_filt: np.ndarray
    eig_predictor: np.ndarray
    eig_filter: np.ndarray


def _as2d(name: str, M, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    a = np.atleast_2d(np.asarray(M, dtype=float))
    if a.ndim != 2:
        raise DesignError(f"{name} must be a matrix, got an array of shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise DesignError(f"{name} has non-finite entries")
    if rows is not None and a.shape[0] != rows:
        raise DesignError(f"{name} must have {rows} rows, has shape {a.shape}")
    if cols is not None and a.shape[1] != cols:
        raise DesignError(f"{name} must have {cols} columns, has shape {a.shape}")
    return a


def check_symmetric_psd(name: str, M, *, definite: bool, rtol: float = 1e-10) -> np.ndarray:
    """Check that ``M`` is a symmetric positive (semi)definite matrix.

    Parameters
    ----------
    name : str
        Name used in the error message ("Q", "R", "Qn", "Rn").
    M : array_like, shape (k, k)
        The matrix (any consistent units).
    definite : bool
        True: require M > 0 (R, Rn). False: M >= 0 (Q, Qn).
    rtol : float
        Eigenvalues above ``-rtol * max|eig|`` count as non-negative; symmetry is
        checked to the same relative tolerance.

    Returns
    -------
    ndarray
        The symmetrised matrix (M + M^T) / 2.

    Raises
    ------
    DesignError
        Non-square, non-symmetric, indefinite (or singular when ``definite``).
    """
    a = _as2d(name, M)
    if a.shape[0] != a.shape[1]:
        raise DesignError(f"{name} must be square, has shape {a.shape}")
    scale = max(float(np.max(np.abs(a))), np.finfo(float).tiny)
    if np.max(np.abs(a - a.T)) > rtol * scale * 10:
        raise DesignError(f"{name} is not symmetric (max |{name} - {name}^T| = "
                          f"{np.max(np.abs(a - a.T)):.3g})")
    a = 0.5 * (a + a.T)
    ev = np.linalg.eigvalsh(a)
    if definite:
        if ev.min() <= rtol * scale:
            raise DesignError(f"{name} must be positive definite; smallest eigenvalue "
                              f"{ev.min():.3g} (largest {ev.max():.3g})")
    elif ev.min() < -rtol * scale:
        raise DesignError(f"{name} must be positive semidefinite; smallest eigenvalue "
                          f"{ev.min():.3g}")
    return a


@dataclass(frozen=True)
class PBHMargins:
    """Mode-by-mode Popov-Belevitch-Hautus test (:func:`pbh_margins`).

    Attributes
    ----------
    eigenvalues : ndarray, shape (n,)
        Eigenvalues of A.
    margins : ndarray, shape (n,)
        Smallest singular value of the PBH matrix divided by ||[A, B]||_2, per mode,
        dimensionless; below :data:`PBH_RTOL` the mode is uncontrollable (unobservable).
    """

    eigenvalues: np.ndarray
    margins: np.ndarray


def pbh_margins(A, B, *, dual: bool = False) -> PBHMargins:
    """Popov-Belevitch-Hautus test, mode by mode.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (scaled: entries of comparable size).
    B : array_like, shape (n, m) or, with ``dual``, (p, n)
        Input matrix, or output matrix for the observability test.
    dual : bool
        False: controllability of (A, B) from sigma_min([lambda I - A, B]).
        True: observability of (B, A) from sigma_min([lambda I - A; B]).

    Returns
    -------
    PBHMargins
        ``eigenvalues`` of A and ``margins``: the smallest singular value of the PBH
        matrix divided by ||[A, B]||_2, per mode; a value below :data:`PBH_RTOL`
        means the mode is uncontrollable (unobservable).
    """
    A = _as2d("A", A)
    B = _as2d("B" if not dual else "H", B)
    n = A.shape[0]
    lam = np.linalg.eigvals(A)
    M0 = np.vstack([A, B]) if dual else np.hstack([A, B])
    norm = max(np.linalg.norm(M0, 2), np.finfo(float).tiny)
    out = np.empty(n)
    for i, li in enumerate(lam):
        blk = li * np.eye(n) - A
        M = np.vstack([blk, B]) if dual else np.hstack([blk, B])
        out[i] = np.linalg.svd(M, compute_uv=False)[-1] / norm
    return PBHMargins(eigenvalues=lam, margins=out)


def _bad_modes(A, B, *, dual: bool, unstable_only: bool, on_circle_only: bool = False):
    pbh = pbh_margins(A, B, dual=dual)
    lam, marg = pbh.eigenvalues, pbh.margins
    bad = []
    for li, mi in zip(lam, marg, strict=True):
        r = abs(li)
        if on_circle_only and abs(r - 1.0) > 1e-6:
            continue
        if unstable_only and r < 1.0 - UNIT_CIRCLE_TOL:
            continue
        if mi < PBH_RTOL:
            bad.append(li)
    return bad


def _fmt_modes(modes) -> str:
    return ", ".join(f"z = {complex(m):.6g}" for m in modes)


def dlqr_checked(A, B, Q, R) -> LQRResult:
    """Discrete LQR gain (Eqs. 55-56) via ``control.dlqr`` after the existence checks.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Discrete state matrix (scaled coordinates).
    B : array_like, shape (n, m)
        Discrete input matrix.
    Q : array_like, shape (n, n)
        State weight, symmetric >= 0, in the same coordinates.
    R : array_like, shape (m, m)
        Input weight, symmetric > 0.

    Returns
    -------
    LQRResult

    Raises
    ------
    DesignError
        Bad weights, (A, B) not stabilisable, a unit-circle mode not seen by Q, or a
        solver failure.
    """
    import control
    A = _as2d("A", A)
    n = A.shape[0]
    if A.shape[1] != n:
        raise DesignError(f"A must be square, has shape {A.shape}")
    B = _as2d("B", B, rows=n)
    Q = check_symmetric_psd("Q", _as2d("Q", Q, rows=n, cols=n), definite=False)
    R = check_symmetric_psd("R", _as2d("R", R, rows=B.shape[1], cols=B.shape[1]),
                            definite=True)
    bad = _bad_modes(A, B, dual=False, unstable_only=True)
    if bad:
        raise DesignError(
            f"(A, B) is not stabilisable: mode(s) {_fmt_modes(bad)} on or outside the unit "
            "circle cannot be moved by the input (remove invariants / uncontrollable modes "
            "before the LQR design)")
    w, V = np.linalg.eigh(Q)
    Qh = (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T
    bad = _bad_modes(A, Qh, dual=True, unstable_only=True, on_circle_only=True)
    if bad:
        raise DesignError(
            f"mode(s) {_fmt_modes(bad)} on the unit circle are not weighted by Q: the "
            "Riccati equation has no stabilising solution; give them a positive weight")
    try:
        K, P, E = control.dlqr(A, B, Q, R)
    except Exception as exc:  # python-control / SciPy raise several types
        raise DesignError(f"discrete LQR Riccati solver failed: {exc}") from exc
    K = np.asarray(K, dtype=float)
    P = np.asarray(P, dtype=float)
    if not np.all(np.isfinite(K)) or np.max(np.abs(np.linalg.eigvals(A - B @ K))) >= 1.0:
        raise DesignError("discrete LQR solver returned a non-stabilising gain")
    return LQRResult(K=K, P=P, eigenvalues=np.asarray(E))


def dlqe_checked(A, G, H, Qn, Rn) -> KalmanGains:
    """Steady-state Kalman gains via ``control.dlqe``, with both forms related.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Discrete state matrix.
    G : array_like, shape (n, q)
        Process-noise input matrix.
    H : array_like, shape (p, n)
        Measurement matrix.
    Qn : array_like, shape (q, q)
        Process-noise covariance (>= 0), in the units of the noise input squared.
    Rn : array_like, shape (p, p)
        Measurement-noise covariance (> 0), in measurement units squared.

    Returns
    -------
    KalmanGains
        ``L = A K_F`` (predictor gain as returned by ``dlqe``), ``K_F`` (Eq. 70),
        ``P_pred`` (what ``dlqe`` returns) and ``P_filt`` (Eq. 71).

    Raises
    ------
    DesignError
        Bad covariances, (H, A) not detectable, a unit-circle mode not excited by the
        process noise, or a solver failure.
    """
    import control
    A = _as2d("A", A)
    n = A.shape[0]
    if A.shape[1] != n:
        raise DesignError(f"A must be square, has shape {A.shape}")
    G = _as2d("G", G, rows=n)
    H = _as2d("H", H, cols=n)
    Qn = check_symmetric_psd("Qn", _as2d("Qn", Qn, rows=G.shape[1], cols=G.shape[1]),
                             definite=False)
    Rn = check_symmetric_psd("Rn", _as2d("Rn", Rn, rows=H.shape[0], cols=H.shape[0]),
                             definite=True)
    bad = _bad_modes(A, H, dual=True, unstable_only=True)
    if bad:
        raise DesignError(
            f"(H, A) is not detectable: mode(s) {_fmt_modes(bad)} on or outside the unit "
            "circle are invisible in the measurements")
    w, V = np.linalg.eigh(Qn)
    Gh = G @ ((V * np.sqrt(np.clip(w, 0.0, None))) @ V.T)
    bad = _bad_modes(A, Gh, dual=False, unstable_only=True, on_circle_only=True)
    if bad:
        raise DesignError(
            f"mode(s) {_fmt_modes(bad)} on the unit circle are not excited by the process "
            "noise: the filter Riccati equation has no stabilising solution")
    try:
        L, P, _ = control.dlqe(A, G, H, Qn, Rn)
    except Exception as exc:
        raise DesignError(f"discrete Kalman Riccati solver failed: {exc}") from exc
    L = np.asarray(L, dtype=float)
    P = np.asarray(P, dtype=float)
    S = H @ P @ H.T + Rn
    K_F = np.linalg.solve(S, H @ P).T
    P_filt = (np.eye(n) - K_F @ H) @ P
    P_filt = 0.5 * (P_filt + P_filt.T)
    # dlqe's gain must be the predictor gain A K_F; if a python-control release ever
    # changed that convention the filter would silently be wrong, so fail loudly.
    if not np.allclose(L, A @ K_F, rtol=1e-6, atol=1e-9 * max(1.0, np.abs(L).max())):
        raise DesignError("control.dlqe returned a gain that is not A K_F; "
                          "python-control changed its convention")
    eig_p = np.linalg.eigvals(A - L @ H)
    eig_f = np.linalg.eigvals((np.eye(n) - K_F @ H) @ A)
    if max(np.abs(eig_p).max(), np.abs(eig_f).max()) >= 1.0:
        raise DesignError("Kalman solver returned a non-stabilising gain")
    return KalmanGains(L=L, K_F=K_F, P_pred=P, P_filt=P_filt, eig_predictor=eig_p,
                       eig_filter=eig_f)
