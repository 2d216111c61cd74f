"""The smooth laws the plants share: the regularised orifice (and its small-signal
resistance) and the unilateral contact; the NumPy/CasADi dispatch of their operations.

**Orifice.** q = K a dp / (dp^2 + dp_l^2)^(1/4): turbulent K a sqrt(|dp|) sign(dp) above
the laminar band dp_l, linear (K a dp / sqrt(dp_l)) below, smooth through zero. Every
land of the directional valve, the load-holding valve, the make-up check and the rod
side's path to the tank are this law with their own K, opening a and band.

**Contact.** A unilateral spring-damper smoothed over a penetration width eps:
f = k h(d) + c s(d) d', with h(d) = 0 (d <= 0), d^2 / (2 eps) (0 < d < eps), d - eps/2
(d >= eps) (C1; its potential H exact), s(d) = clip(d / eps, 0, 1). The feet on the
ground and the tracks use it as is (the damper may pull a little while the contact
separates fast, and its power is then still c s d'^2 >= 0); a cylinder's end stops
never pull (``never_pull``: max(f, 0)).
"""

from __future__ import annotations

import casadi as ca
import numpy as np


class _NumPyOps:
    sqrt = staticmethod(np.sqrt)
    fabs = staticmethod(np.abs)
    fmax = staticmethod(np.maximum)
    fmin = staticmethod(np.minimum)
    where = staticmethod(np.where)


class _CasADiOps:
    sqrt = staticmethod(ca.sqrt)
    fabs = staticmethod(ca.fabs)
    fmax = staticmethod(ca.fmax)
    fmin = staticmethod(ca.fmin)
    where = staticmethod(ca.if_else)


def _ops(*values):
    """CasADi operations if any value is a CasADi matrix, NumPy's otherwise."""
    if any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in values):
        return _CasADiOps
    return _NumPyOps


def orifice_resistance(G, dp):
    """Small-signal resistance of an orifice of conductance G (m^3/(s Pa^0.5)) at the
    drop dp (Pa): d dp / d q = 2 sqrt(dp) / G, Pa s/m^3. The linear valve law is it at
    the nominal drop dp_n (the paper's Eqs. 24-25); the frequency analysis takes it at
    p_A (:meth:`hydraulics.params.HSDParams.R`)."""
    return 2.0 * _ops(G, dp).sqrt(dp) / G


def orifice(K, a, dp, dp_laminar):
    """Flow of an orifice of conductance K a at the drop dp (Pa), regularised, m^3/s."""
    ops = _ops(K, a, dp)
    return K * a * dp / ops.sqrt(ops.sqrt(dp * dp + dp_laminar * dp_laminar))


def contact_spring(d, eps):
    """h(d): the smoothed unilateral spring's deflection at penetration d (m), m (CasADi,
    or NumPy for an array or float: a run's contact forces after the fact)."""
    if isinstance(d, (np.ndarray, float, int)):
        d = np.asarray(d, dtype=float)
        return np.where(d <= 0, 0.0, np.where(d < eps, d * d / (2 * eps), d - eps / 2))
    return ca.if_else(d <= 0, 0.0, ca.if_else(d < eps, d * d / (2 * eps), d - eps / 2))


def contact_potential(d, eps):
    """H(d) = integral of h: the contact spring's energy over its stiffness, m^2 (NumPy)."""
    d = np.asarray(d, dtype=float)
    return np.where(d <= 0, 0.0, np.where(d < eps, d**3 / (6 * eps),
                                          d * d / 2 - eps * d / 2 + eps * eps / 6))


def contact_ramp(d, eps):
    """s(d) = clip(d / eps, 0, 1): how far the contact's damper is engaged (CasADi)."""
    return ca.fmin(ca.fmax(d / eps, 0.0), 1.0)


def contact_force(d, rate, *, k: float, c: float, eps: float, never_pull: bool = False,
                  ramp=None):
    """Contact force at penetration d (m) and its rate (m/s), N (module docstring).

    ``ramp`` is s(d) when the caller has it already; ``never_pull`` clips at zero.
    """
    s = contact_ramp(d, eps) if ramp is None else ramp
    f = k * contact_spring(d, eps) + c * s * rate
    return ca.fmax(f, 0.0) if never_pull else f


__all__ = ["contact_force", "contact_potential", "contact_ramp", "contact_spring", "orifice",
           "orifice_resistance"]
