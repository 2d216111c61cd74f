"""Laws of the damping (throttle) valve as CasADi expressions (paper Sec. 3.3).

Two laws, each with its inverse, written so that they work on CasADi ``SX``/``MX``
symbols and on plain floats:

* ``"orifice"``: the turbulent law of Eq. (21), q = G sqrt(|dp|) sign(dp), with the
  opening conductance G = K_q K_z u (m^3/s per Pa^0.5). It has zero small-signal
  resistance at q = 0 and is singular at u = 0, so it is regularised (docs/model.md §3)
  with a laminar region: dp = q sqrt(q^2 + q_l^2) / G^2, q_l = G sqrt(dp_laminar).
  Below dp_laminar the drop is linear in q (resistance sqrt(dp_laminar)/G), above it
  the law tends to the turbulent dp = q |q| / G^2; the joint is C-infinity smooth and
  the inverse is closed-form (a quadratic in q^2), so it never returns NaN.
* ``"linear"``: the linearised resistance of Eqs. (24)-(25), dp = R(u) q,
  R(u) = 2 sqrt(dp_n) / (K_q K_z u).

Closed valve: the command enters through u_c = sqrt(u^2 + u_leak^2), so u = 0 leaves
a stated leakage (default ``u_leak`` = 1e-3 V, i.e. 1e-4 of full opening: about
4 mL/min at 1 MPa with the default 38 L/min valve) instead of a division by zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydraulics.laws import _NumPyOps, _ops, orifice_resistance

VALVE_LAWS = ("orifice", "linear")

#: Smallest drop the inverse divides by, Pa (keeps 1/dp^2 finite at dp = 0).
DP_GUARD = 1e-3


@dataclass(frozen=True)
class ValveLaw:
    """Constants of one valve law; the one implementation of the law and its inverses.

    The methods take CasADi symbols (then they build expressions; the fields may be
    symbols too, as in the compiled closed loop's parameter vector) or floats and NumPy
    arrays (then they evaluate with NumPy, broadcasting).

    Attributes
    ----------
    law : str
        ``"orifice"`` (regularised Eq. 21) or ``"linear"`` (Eqs. 24-25).
    K : float
        K_q K_z, opening conductance per volt, m^3/(s V Pa^0.5) (Eqs. 22-23).
    dp_n : float
        Nominal drop of the linearisation, Pa (Eq. 25).
    dp_laminar : float
        Laminar/turbulent transition drop of the regularised orifice, Pa.
    u_leak : float
        Leakage-equivalent command, V (assumption, see module docstring).
    """

    law: str
    K: float
    dp_n: float
    dp_laminar: float
    u_leak: float = 1e-3

    def __post_init__(self) -> None:
        if self.law not in VALVE_LAWS:
            raise ValueError(f"valve law {self.law!r} is not one of {VALVE_LAWS}")

    def _args(self, *values):
        ops = _ops(*values, self.K, self.dp_n, self.dp_laminar, self.u_leak)
        if ops is _NumPyOps:
            values = tuple(np.asarray(v, dtype=float) for v in values)
        return ops, values

    def conductance(self, u):
        """Opening conductance G = K u_c, m^3/(s Pa^0.5), with the leakage floor."""
        ops, (u,) = self._args(u)
        return self.K * ops.sqrt(u * u + self.u_leak**2)

    def dp(self, q, u):
        """Pressure drop across the valve for a flow at a command.

        The drop has the sign of the flow (a passive valve only dissipates).

        Parameters
        ----------
        q : float, ndarray or casadi.SX/MX
            Flow through the valve, m^3/s.
        u : float, ndarray or casadi.SX/MX
            Valve command (spool position), V (0 leaves the leakage ``u_leak``).

        Returns
        -------
        float, ndarray or casadi.SX/MX
            Pressure drop in the direction of ``q``, Pa.
        """
        ops, (q, u) = self._args(q, u)
        G = self.K * ops.sqrt(u * u + self.u_leak**2)
        if self.law == "linear":
            return orifice_resistance(G, self.dp_n) * q
        q_l2 = G * G * self.dp_laminar
        return q * ops.sqrt(q * q + q_l2) / (G * G)

    def flow(self, dp, u):
        """Flow through the valve for a pressure drop at a command; inverse of :meth:`dp`.

        Parameters
        ----------
        dp : float, ndarray or casadi.SX/MX
            Pressure drop across the valve, Pa.
        u : float, ndarray or casadi.SX/MX
            Valve command, V (0 leaves the leakage ``u_leak``).

        Returns
        -------
        float, ndarray or casadi.SX/MX
            Flow in the direction of the drop, m^3/s.
        """
        ops, (dp, u) = self._args(dp, u)
        G = self.K * ops.sqrt(u * u + self.u_leak**2)
        if self.law == "linear":
            return dp / orifice_resistance(G, self.dp_n)
        G2 = G * G
        q_l2 = G2 * self.dp_laminar
        # q^2 (q^2 + q_l^2) = dp^2 G^4, solved for q^2 in the cancellation-free form.
        disc = ops.sqrt(q_l2 * q_l2 + 4.0 * dp * dp * G2 * G2)
        return dp * G2 * ops.sqrt(2.0 / (q_l2 + disc))

    def command_for(self, dp, q):
        """Unclipped command whose law gives the drop |dp| at the flow |q|, V.

        Orifice: G^2 = q^2 (dp_l + sqrt(dp_l^2 + 4 dp^2)) / (2 dp^2) solves
        dp G^2 = q sqrt(q^2 + G^2 dp_l); linear: G = 2 sqrt(dp_n) q / dp; then
        u = sqrt(max(G^2/K^2 - u_leak^2, 0)). The drop is floored at
        :data:`DP_GUARD` in the division, so that nothing is NaN.

        Parameters
        ----------
        dp : float, ndarray or casadi.SX/MX
            Valve drop, Pa (only |dp| is used).
        q : float, ndarray or casadi.SX/MX
            Flow, m^3/s (only |q| is used).

        Returns
        -------
        float, ndarray or casadi.SX/MX
            Command, V, >= 0 and not clipped to the valve's range; +inf where dp = 0
            (a zero drop asks for an infinitely open valve).
        """
        ops, (dp, q) = self._args(dp, q)
        dp, q = ops.fabs(dp), ops.fabs(q)
        dps = ops.fmax(dp, DP_GUARD)
        if self.law == "linear":
            G2 = (2.0 * ops.sqrt(self.dp_n) * q / dps) ** 2
        else:
            dl = self.dp_laminar
            G2 = q * q * (dl + ops.sqrt(dl * dl + 4.0 * dps * dps)) / (2.0 * dps * dps)
        u = ops.sqrt(ops.fmax(G2 / self.K**2 - self.u_leak**2, 0.0))
        return ops.where(dp > 0, u, np.inf)


def valve_law_from_params(params, law: str, *, u_leak: float = 1e-3) -> ValveLaw:
    """The :class:`ValveLaw` of ``params`` for ``law``.

    Parameters
    ----------
    params : HSDParams
        Supplies K = K_q K_z (m^3/(s V Pa^0.5)), ``valve.dp_n`` and
        ``valve.dp_laminar`` (Pa).
    law : {"orifice", "linear"}
        Regularised orifice (Eq. 21) or linear resistance (Eqs. 24-25).
    u_leak : float
        Leakage-equivalent command of the closed valve, V.

    Returns
    -------
    ValveLaw

    Raises
    ------
    ValueError
        ``law`` is not one of :data:`VALVE_LAWS`.
    """
    v = params.valve
    return ValveLaw(
        law=law, K=params.K_q * params.K_z, dp_n=v.dp_n, dp_laminar=v.dp_laminar, u_leak=u_leak,
    )
