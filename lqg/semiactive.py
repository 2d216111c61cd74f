"""Semi-active realisation: requested valve pressure drop -> valve command (0-10 V).

Clipped-optimal control (Dyke, Spencer, Sain, Carlson 1996, for MR dampers): the LQG
asks for a valve drop dp_req = R_nom q_c + w_v (the nominal valve plus the designed
excess, :mod:`lqg.design_model`). A throttle valve only dissipates, so it can realise a
drop only **in the direction of the flow** and only between the fully open valve
(``u_max``) and the most closed command allowed (``u_min``):

* dp_req q_c > 0 and |q_c| >= q_deadband: the command whose valve law gives exactly
  dp_req at the (estimated) flow q_c, clipped to [u_min, u_max] (the closed-form
  inverse of the regularised orifice law or of the linear law, :mod:`hydraulics.valve`);
* dp_req of the wrong sign (the controller asks the valve to push): the fall-back
  command, by default fully open (``fallback="open"``, the realisable drop nearest the
  request, as in Dyke et al.), or the nominal command (``fallback="nominal"``);
* |q_c| < q_deadband (no flow to act on; an estimated flow that small is noise, and
  switching on its sign would chatter): the nominal command u_nom.

Chatter at rest: with no flow dead band the sign decision switches the command between its
limits on sensor noise. The sampled controller (:mod:`controllers.lqg_loop`) has a rest band
with hysteresis (``rest_flow``, ``rest_release``) and a rate limit (``rate_limit``) against
it; their measured cost is in ``docs/control.md`` §4.

The spool's command lag (tau, docs/model.md §3) stays in the plant; :meth:`ClippedOptimal.
lag_step` propagates the spool position the controller expects, and with
``compensate_lag=True`` the command is pre-distorted so that the spool reaches the
target at the end of the sample, always clipped to 0..u_max.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydraulics.valve import ValveLaw
from rbs_base.errors import DesignError

#: Semi-active mapping of the studies' LQG: the nominal command on wrong-sign requests,
#: no flow dead band, and against the rest chatter (the valve switching 0 <-> 10 V on
#: sensor noise) a rest band of 0.3 L/min with release at 0.6 L/min and a rate limit of
#: 1 V per sample. Measured on the eight scenarios (docs/control.md): no command jump
#: > 1 V anywhere, J_eval -35 % (250 N) .. +0.2 % (5 kN) against the mapping without them.
SEMIACTIVE = {"fallback": "nominal", "q_deadband": 0.0, "rest_flow": 0.3e-3 / 60.0,
              "rest_release": 2.0, "rate_limit": 1.0}

#: Mode codes of :class:`ValveCommand`.
REALISED, OPEN_LIMIT, CLOSED_LIMIT, WRONG_SIGN, DEADBAND = 0, 1, 2, 3, 4


@dataclass(frozen=True)
class ValveCommand:
    """Result of the mapping (arrays broadcast over the inputs).

    Attributes
    ----------
    u : ndarray
        Command to send, V, in [0, u_max].
    u_target : ndarray
        Command whose steady spool position realises the request (before lag
        compensation), V.
    mode : ndarray of int
        REALISED (0), OPEN_LIMIT (1: request below the open valve's drop),
        CLOSED_LIMIT (2: above the u_min drop), WRONG_SIGN (3), DEADBAND (4).
    """

    u: np.ndarray
    u_target: np.ndarray
    mode: np.ndarray


@dataclass(frozen=True)
class ClippedOptimal:
    """Clipped-optimal mapping of a requested valve drop to a command.

    Attributes
    ----------
    law : str
        "orifice" (regularised, Eq. 21) or "linear" (Eqs. 24-25), as the plant model.
    K : float
        K_q K_z, m^3/(s V Pa^0.5).
    dp_n : float
        Nominal drop of the linear law, Pa.
    dp_laminar : float
        Laminar/turbulent transition of the orifice law, Pa.
    u_leak : float
        Leakage-equivalent command of the closed valve, V.
    u_min : float
        Most closed command used, V (default 0: any drop in the flow direction above
        the open valve's is realisable).
    u_max : float
        Fully open command, V (10 V).
    u_nom : float
        Nominal command (dead band, ``fallback="nominal"``), V.
    fallback : str
        "open" or "nominal" for wrong-sign requests.
    q_deadband : float
        |q_c| below which the nominal command is sent, m^3/s (assumption: 0.05 L/min,
        about the flow of a 25 um/s piston speed).
    tau : float
        Spool lag time constant, s (0: ideal valve).
    Tp : float
        Sampling time, s (for the lag).
    compensate_lag : bool
        Pre-distort the command for the lag (default False).
    rest_flow : float
        Rest band of the sampled controller, m^3/s (0: none): once the estimated |q_c|
        falls below it the nominal command is held until |q_c| exceeds
        ``rest_release`` times it (hysteresis, so that sensor noise at rest does not
        switch the valve between its limits).
    rest_release : float
        Release factor of the rest band (> 1).
    rate_limit : float
        Largest command change per sample of the sampled controller, V (0: none).
    """

    law: str
    K: float
    dp_n: float
    dp_laminar: float
    u_leak: float = 1e-3
    u_min: float = 0.0
    u_max: float = 10.0
    u_nom: float = 5.0
    fallback: str = "open"
    q_deadband: float = 0.05e-3 / 60.0
    tau: float = 0.0
    Tp: float = 1e-3
    compensate_lag: bool = False
    rest_flow: float = 0.0
    rest_release: float = 2.0
    rate_limit: float = 0.0

    def __post_init__(self) -> None:
        if self.law not in ("orifice", "linear"):
            raise DesignError(f"valve law {self.law!r} must be 'orifice' or 'linear'")
        for name in ("K", "dp_n", "dp_laminar", "u_leak", "u_max", "Tp"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise DesignError(f"ClippedOptimal.{name} = {v!r} must be finite and > 0")
        if not (0.0 <= self.u_min < self.u_max):
            raise DesignError(f"ClippedOptimal: need 0 <= u_min < u_max, got u_min = "
                              f"{self.u_min!r} V, u_max = {self.u_max!r} V")
        if not (self.u_min <= self.u_nom <= self.u_max):
            raise DesignError(f"nominal command u_nom = {self.u_nom!r} V must be in "
                              f"[{self.u_min}, {self.u_max}] V")
        if self.fallback not in ("open", "nominal"):
            raise DesignError(f"fallback = {self.fallback!r} must be 'open' or 'nominal'")
        if not (math.isfinite(self.q_deadband) and self.q_deadband >= 0):
            raise DesignError(f"q_deadband = {self.q_deadband!r} m^3/s must be >= 0")
        if not (math.isfinite(self.tau) and self.tau >= 0):
            raise DesignError(f"tau = {self.tau!r} s must be >= 0")
        for name in ("rest_flow", "rate_limit"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise DesignError(f"ClippedOptimal.{name} = {v!r} must be finite and >= 0")
        if not (math.isfinite(self.rest_release) and self.rest_release > 1):
            raise DesignError(f"rest_release = {self.rest_release!r} must be > 1")

    @classmethod
    def from_model(cls, model, **kw) -> ClippedOptimal:
        """Mapping matched to a :class:`hydraulics.model.HSDModel`'s valve law and lag.

        Keyword arguments override the fields (u_nom, fallback, q_deadband, Tp, ...).
        """
        law = model.valve_law
        v = model.params.valve
        base = dict(law=law.law, K=float(law.K), dp_n=float(law.dp_n),
                    dp_laminar=float(law.dp_laminar), u_leak=float(law.u_leak),
                    u_max=float(v.u_max), tau=float(v.tau))
        base.update(kw)
        return cls(**base)

    # -- the valve law (hydraulics.valve.ValveLaw, evaluated with NumPy) -----------
    @property
    def valve_law(self) -> ValveLaw:
        """The mapping's valve law (the one implementation, :class:`hydraulics.valve.ValveLaw`)."""
        return ValveLaw(law=self.law, K=self.K, dp_n=self.dp_n, dp_laminar=self.dp_laminar,
                        u_leak=self.u_leak)

    def dp_of(self, q, u) -> np.ndarray:
        """Valve drop of the forward valve law (orifice Eq. 21 or linear Eqs. 24-25).

        Parameters
        ----------
        q : array_like
            Flow through the valve, m^3/s.
        u : array_like
            Command (spool position), V (broadcast with ``q``; not range-checked).

        Returns
        -------
        ndarray
            Pressure drop, Pa, with the sign of ``q``.
        """
        return self.valve_law.dp(q, u)

    def command_for(self, dp, q) -> np.ndarray:
        """Unclipped command whose valve law gives drop dp at flow q (inverse of dp_of).

        :meth:`hydraulics.valve.ValveLaw.command_for`.

        Parameters
        ----------
        dp : array_like
            Valve drop, Pa (only |dp| is used).
        q : array_like
            Flow, m^3/s (only |q| is used; broadcast with ``dp``).

        Returns
        -------
        ndarray
            Command, V, >= 0 and not clipped to u_max; +inf where dp = 0.
        """
        return self.valve_law.command_for(dp, q)

    # -- the mapping ---------------------------------------------------------------
    def target(self, dp_request, q_c) -> ValveCommand:
        """Steady command realising the request, and the mode code (see module doc).

        Parameters
        ----------
        dp_request : array_like
            Requested drop across the valve in the direction of q_c, Pa.
        q_c : array_like
            Measured or estimated damper flow, m^3/s.

        Returns
        -------
        ValveCommand
            ``u`` = ``u_target``: the steady command, V, in [u_min, u_max] (or the
            fall-back / nominal command); ``mode`` the mode codes.

        Raises
        ------
        DesignError
            A non-finite request or flow.
        """
        dp = np.asarray(dp_request, dtype=float)
        q = np.asarray(q_c, dtype=float)
        if not (np.all(np.isfinite(dp)) and np.all(np.isfinite(q))):
            raise DesignError("ClippedOptimal: requested drop and flow must be finite")
        dp, q = np.broadcast_arrays(dp, q)
        u_raw = self.command_for(dp, q)
        u = np.clip(u_raw, self.u_min, self.u_max)
        mode = np.full(dp.shape, REALISED, dtype=int)
        mode = np.where(u_raw > self.u_max, OPEN_LIMIT, mode)
        mode = np.where(u_raw < self.u_min, CLOSED_LIMIT, mode)
        wrong = dp * q <= 0.0
        u_fb = self.u_max if self.fallback == "open" else self.u_nom
        u = np.where(wrong, u_fb, u)
        mode = np.where(wrong, WRONG_SIGN, mode)
        dead = np.abs(q) < self.q_deadband
        u = np.where(dead, self.u_nom, u)
        mode = np.where(dead, DEADBAND, mode)
        return ValveCommand(u=u, u_target=u, mode=mode)

    def lag_step(self, u_eff, u_cmd) -> np.ndarray:
        """Spool position after one sample of first-order lag with command u_cmd held.

        Parameters
        ----------
        u_eff : array_like
            Spool position at the start of the sample, V.
        u_cmd : array_like
            Command held over the sample, V (broadcast with ``u_eff``).

        Returns
        -------
        ndarray
            u_cmd + (u_eff - u_cmd) exp(-T_p / tau), V; u_cmd when tau = 0.
        """
        u_eff = np.asarray(u_eff, dtype=float)
        if self.tau == 0.0:
            return np.asarray(u_cmd, dtype=float) + 0.0 * u_eff
        a = math.exp(-self.Tp / self.tau)
        return u_cmd + (u_eff - u_cmd) * a

    def command(self, dp_request, q_c, *, u_eff=None) -> ValveCommand:
        """Map a requested drop to the command to send this sample.

        Parameters
        ----------
        dp_request : array_like
            Requested valve drop, Pa (sign: direction of q_c).
        q_c : array_like
            Damper flow (estimate), m^3/s.
        u_eff : array_like, optional
            Current spool position, V (needed with ``compensate_lag``).

        Returns
        -------
        ValveCommand
            ``u`` always within [0, u_max].
        """
        tg = self.target(dp_request, q_c)
        u_t, mode = tg.u_target, tg.mode
        u = u_t
        if self.compensate_lag and self.tau > 0.0:
            if u_eff is None:
                raise DesignError("ClippedOptimal.command: compensate_lag needs u_eff")
            a = math.exp(-self.Tp / self.tau)
            u = (u_t - a * np.asarray(u_eff, dtype=float)) / (1.0 - a)
        u = np.clip(u, 0.0, self.u_max)
        return ValveCommand(u=u, u_target=u_t, mode=mode)
