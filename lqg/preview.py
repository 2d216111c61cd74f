"""Discrete LQ preview control: the optimal feed-forward of a load known ahead.

For ``x(k+1) = A x(k) + B w(k) + G d(k)`` with the disturbance d known over the next
N_p samples (zero after them) and the stage cost x'Qx + w'Rw, the Bellman equation with
V_k(x) = x'Px + 2 x's_k + c_k (P the DARE solution) gives (Tomizuka 1975; the preview
form of the constant-disturbance case in :mod:`lqg.disturbance`)::

    w(k) = -K x(k) - sum_{i=0}^{N_p-1} K_d,i d(k+i),   K_d,i = (R + B'PB)^-1 B' (A_cl')^i P G

with A_cl = A - B K: s_k = A_cl'(P G d(k) + s_{k+1}) unrolled. The gains decay with the
closed loop's eigenvalues, so a preview of a few closed-loop time constants carries all
the information (:func:`preview_gains` reports the share the last gain has left).

Here d is the planned leg load above the design's static load (kN, the design's
disturbance unit), and the plan's d(k) is its value at t_{k+1} (the driver's window
starts there: half a sample early against the mean over the sample).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rbs_base.errors import DesignError


@dataclass(frozen=True)
class PreviewGains:
    """The preview gains of an LQR design (design units).

    Attributes
    ----------
    Kd : ndarray (N_p,)
        K_d,i, input units per disturbance unit (MPa per kN for the leg).
    tail : float
        |K_d,N_p-1| / max_i |K_d,i|: what the truncated preview leaves (small is good).
    """

    Kd: np.ndarray
    tail: float


def preview_gains(*, A, B, G, P, R, n: int) -> PreviewGains:
    """K_d,i for i = 0..n-1 (module docstring).

    Parameters
    ----------
    A, B, G : ndarray
        Discrete model (nx, nx), (nx, 1), (nx, 1).
    P : ndarray
        DARE solution (nx, nx).
    R : ndarray
        Input weight (1, 1).
    n : int
        Preview samples (>= 1).

    Returns
    -------
    PreviewGains
    """
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise DesignError(f"preview length n = {n!r} samples must be an integer >= 1")
    A, B, G, P, R = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (A, B, G, P, R))
    M = np.linalg.inv(R + B.T @ P @ B)
    K = M @ B.T @ P @ A
    Acl_T = (A - B @ K).T
    v = P @ G
    out = np.empty(int(n))
    for i in range(int(n)):
        out[i] = float((M @ B.T @ v).ravel()[0])
        v = Acl_T @ v
    peak = float(np.max(np.abs(out)))
    tail = abs(out[-1]) / peak if peak > 0 else 0.0
    return PreviewGains(Kd=out, tail=float(tail))


__all__ = ["PreviewGains", "preview_gains"]
