"""LQR weights: Bryson's rule (Eqs. 57-58) from engineering requirements, and Eq. (59).

Weights are held in SI on the **physical** states of the 6-state model
(y m, v m/s, pA Pa, pB Pa, qc m^3/s, pa Pa) and on the virtual input dp_v (Pa), so
they do not depend on how the design model is reduced or scaled. The design uses
``Q_z = T^T Q T`` and ``R_z = s_u^2 R`` (:mod:`lqg.design_model`), with x = x0 + T z and
dp_v = s_u w.

Why these limits (:class:`Requirements`, :func:`requirement_limits`)
--------------------------------------------------------------------
The mission of the damper is to take the pressure shock out of the leg while the
platform stays level enough for bricklaying. Bryson's rule needs, for every weighted
quantity, the largest deviation that is still acceptable; each comes from a stated
requirement, not from the outcome of a test:

* **y (leveling)**: the tool may move by at most ``tool_error`` = 1 mm (a brick joint
  tolerance; assumption) when one leg deviates by dy. One leg of a platform with
  ``leg_spacing`` = 2.2 m between legs tilts it by dy / 2.2 m; at ``reach`` = 2.5 m
  (the IRB 4600's horizontal reach, 2.55 m) the tool moves 2.5/2.2 dy. Hence
  y_max = 1 mm x 2.2 / 2.5 = **0.88 mm**.
* **pA (pressure shock)**: an acceptable overshoot of ``overshoot`` = 3 % of the set
  pressure p_set = p_A0 (10.34 MPa at the default leg, W = 7.5 kN, p_B0 = 9.5 MPa), i.e.
  pA_max = **0.31 MPa**. 3 % is half of what the undamped leg overshoots under the
  design shock (1 kN, the amplitude of the paper's Figs. 11-16): closed chambers give
  dp_A = dF k_A / (A_A (k_A + k_B)) = 0.31 MPa statically, twice that as the step
  overshoot, 6.0 % of p_set; the target is to halve it.
* **v (speed)**: a deviation y_max ringing at the leg's natural frequency,
  omega = sqrt((k_B + k_A,open) / m) = 67 rad/s (rod-side oil spring plus chamber A
  with the accumulator, m = 750 kg), has the speed omega y_max = 59 mm/s; so
  v_max = **60 mm/s**: speed is penalised as much as the deviation it belongs to,
  no more (it damps the ringing without making a slow leg "expensive").
* **qc (damper flow)**: the flow is harmless up to the valve's rating,
  q_vn = **38 L/min** (the throttle valve's maximum, docs/model.md §3); beyond it the
  valve is outside its data sheet.
* **dp_v (virtual input, valve drop above the nominal valve)**: the valve's nominal
  pressure drop dp_n = **1 MPa**, at which its rating is given.
* **pB, pa**: unweighted (inf); they follow from y, pA through the closed-chamber
  invariants and weighting them would count the same deviation twice.

Measured alternatives, the previous defaults and why the small-pulse target is missed:
``docs/design-notes/lqg.md``.

The paper's Eq. (59), Q = diag(1, 0.1, 0.01, 0.01, 1, 0.01), R = 1, gives no units; in
raw SI it is meaningless (a pressure in Pa would dominate by 1e12). This project reads
it in the engineering units of :data:`ENGINEERING_UNITS`: y in mm, v in mm/s, pA, pB
and pa in MPa, qc in L/min, and R per MPa^2 of the valve pressure drop dp_v. Read
that way it says: 1 mm of position is as bad as 3.2 mm/s of speed, 10 MPa of pressure
deviation, 1 L/min of damper flow and 1 MPa of valve pressure drop.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields

import numpy as np

from rbs_base.errors import DesignError

#: Engineering unit of each physical quantity: name -> (unit label, SI value of 1 unit).
ENGINEERING_UNITS: dict[str, tuple[str, float]] = {
    "y": ("mm", 1e-3),
    "v": ("mm/s", 1e-3),
    "pA": ("MPa", 1e6),
    "pB": ("MPa", 1e6),
    "qc": ("L/min", 1e-3 / 60.0),
    "pa": ("MPa", 1e6),
    "u_eff": ("V", 1.0),
    "dp_v": ("MPa", 1e6),
    "F": ("kN", 1e3),
    "y_m": ("mm", 1e-3),
    "p_m": ("MPa", 1e6),
}

#: The paper's Eq. (59), read in ENGINEERING_UNITS (see module docstring).
PAPER_Q_DIAG: dict[str, float] = {"y": 1.0, "v": 0.1, "pA": 0.01, "pB": 0.01,
                                  "qc": 1.0, "pa": 0.01}
PAPER_R: float = 1.0


def unit_of(name: str) -> float:
    """SI value of one engineering unit of quantity ``name`` (e.g. 1e-3 for y in mm)."""
    try:
        return ENGINEERING_UNITS[name][1]
    except KeyError:
        raise DesignError(f"no engineering unit known for {name!r}; known: "
                          f"{', '.join(ENGINEERING_UNITS)}") from None


@dataclass(frozen=True)
class Weights:
    """LQR weights in SI on the physical states and the virtual input.

    Attributes
    ----------
    Q : ndarray, shape (nx, nx)
        State weight, 1/(SI unit of the states)^2, order ``state_names``.
    R : ndarray, shape (1, 1)
        Weight of dp_v, 1/Pa^2.
    state_names : tuple of str
        Physical states the rows of Q refer to.
    source : str
        How the weights were chosen (for reports and sidecars).
    """

    Q: np.ndarray
    R: np.ndarray
    state_names: tuple[str, ...]
    source: str

    def to_dict(self) -> dict:
        """JSON-able summary: diagonal of Q and R in SI and in engineering units."""
        return {
            "source": self.source,
            "Q_diag_SI": dict(zip(self.state_names, np.diag(self.Q).tolist(), strict=True)),
            "R_SI": float(self.R[0, 0]),
            "Q_diag_engineering": {
                n: float(q) * unit_of(n) ** 2 for n, q in zip(self.state_names, np.diag(self.Q), strict=True)
            },
            "R_per_MPa2": float(self.R[0, 0]) * unit_of("dp_v") ** 2,
        }


@dataclass(frozen=True)
class BrysonLimits:
    """Maximum acceptable deviations for Bryson's rule (Eqs. 57-58), SI.

    ``math.inf`` leaves a quantity unweighted. The defaults are
    :func:`requirement_limits` of the default :class:`Requirements` at the default leg
    (module docstring), rounded to two digits.

    Attributes
    ----------
    y : float
        Position deviation, m (default 0.88 mm: 1 mm at the tool, 2.5 m reach, 2.2 m
        leg spacing).
    v : float
        Speed, m/s (default 60 mm/s: y_max at the leg's natural frequency, 67 rad/s).
    pA : float
        Piston-side pressure deviation, Pa (default 0.31 MPa: 3 % of p_set = 10.34 MPa).
    pB : float
        Rod-side pressure deviation, Pa (default inf: set by pA and y through the
        closed chamber, not weighted twice).
    qc : float
        Damper flow, m^3/s (default 38 L/min, the valve's rated flow).
    pa : float
        Accumulator gas pressure deviation, Pa (default inf, as pB).
    dp_v : float
        Valve pressure drop (virtual input), Pa (default 1 MPa, the valve's nominal drop).
    """

    y: float = 0.88e-3
    v: float = 60e-3
    pA: float = 0.31e6
    pB: float = math.inf
    qc: float = 38e-3 / 60.0
    pa: float = math.inf
    dp_v: float = 1e6

    def __post_init__(self) -> None:
        for f in fields(self):
            val = getattr(self, f.name)
            if not isinstance(val, (int, float)) or math.isnan(val) or val <= 0:
                raise DesignError(f"Bryson limit {f.name} = {val!r} must be > 0 (SI) "
                                  "or inf (unweighted)")
        if math.isinf(self.dp_v):
            raise DesignError("Bryson limit dp_v must be finite: the input weight R must be > 0")

    @classmethod
    def from_engineering(cls, items: Iterable[str] | Mapping[str, float]) -> BrysonLimits:
        """Parse ``KEY=VALUE`` pairs in engineering units (CLI ``--bryson``).

        Keys: ``y_mm``, ``v_mm_s``, ``pA_MPa``, ``pB_MPa``, ``qc_L_min``, ``pa_MPa``,
        ``dp_MPa`` (``inf`` leaves a state unweighted). Unnamed keys keep their default.

        Raises
        ------
        DesignError
            Unknown key, non-numeric or non-positive value.
        """
        keys = {"y_mm": "y", "v_mm_s": "v", "pA_MPa": "pA", "pB_MPa": "pB",
                "qc_L_min": "qc", "pa_MPa": "pa", "dp_MPa": "dp_v"}
        if isinstance(items, Mapping):
            pairs = list(items.items())
        else:
            pairs = []
            for it in items:
                if "=" not in it:
                    raise DesignError(f"--bryson entry {it!r} must be KEY=VALUE, keys "
                                      f"{', '.join(keys)}")
                k, v = it.split("=", 1)
                pairs.append((k.strip(), v.strip()))
        kw: dict[str, float] = {}
        for k, v in pairs:
            if k not in keys:
                raise DesignError(f"unknown Bryson key {k!r}; known: {', '.join(keys)}")
            try:
                val = float(v)
            except (TypeError, ValueError):
                raise DesignError(f"Bryson value {k}={v!r} is not a number") from None
            if math.isnan(val) or val <= 0:
                raise DesignError(f"Bryson value {k}={v!r} must be > 0 (or inf)")
            name = keys[k]
            kw[name] = val * unit_of(name)
        return cls(**kw)


@dataclass(frozen=True)
class Requirements:
    """Engineering requirements the Bryson limits are derived from (module docstring).

    Attributes
    ----------
    tool_error : float
        Largest acceptable tool displacement caused by one leg's deviation, m
        (assumption: 1 mm, a brick joint tolerance).
    reach : float
        Horizontal distance of the tool from the tilt axis, m (2.5 m, the IRB 4600's
        2.55 m reach, reference/irb4600.md).
    leg_spacing : float
        Distance between the deviating leg and the opposite legs, m (2.2 m, the
        transverse spacing d_t of machine/data/platform.toml).
    overshoot : float
        Acceptable pressure overshoot as a fraction of the set pressure, - (3 %: half
        the undamped leg's 6 % under the 1 kN design shock).
    p_set : float or None
        Set pressure p_A0, Pa gauge (None: that of the parameters).
    omega : float or None
        Natural frequency of the leg for the speed limit, rad/s (None: sqrt((k_B +
        k_A,open) / m) of the parameters).
    """

    tool_error: float = 1e-3
    reach: float = 2.5
    leg_spacing: float = 2.2
    overshoot: float = 0.03
    p_set: float | None = None
    omega: float | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None and f.name in ("p_set", "omega"):
                continue
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise DesignError(f"Requirements.{f.name} = {v!r} must be finite and > 0")
        if self.overshoot >= 1.0:
            raise DesignError(f"Requirements.overshoot = {self.overshoot!r} is a fraction "
                              "of the set pressure and must be < 1")


def leg_natural_frequency(params) -> float:
    """sqrt((k_B + k_A,open) / m), rad/s: the leg on its oil springs, valve open.

    k_B = A_B^2 / C_B (closed rod side), k_A,open = A_A^2 / (C_A + C_a(p_A0)) (chamber A
    with the accumulator), C at y = 0; m = ``params.load.m``.
    """
    k_B = params.A_B**2 / float(params.C_B(0.0))
    k_A = params.A_A**2 / (float(params.C_A(0.0)) + float(params.C_a_polytropic(params.p_A0)))
    return math.sqrt((k_A + k_B) / params.load.m)


def requirement_limits(req: Requirements | None = None, *, params=None) -> BrysonLimits:
    """Bryson limits from engineering requirements (module docstring), SI.

    y_max = tool_error leg_spacing / reach; pA_max = overshoot p_set;
    v_max = omega y_max; qc_max = the valve's rated flow q_vn; dp_max = its nominal drop
    dp_n; pB, pa unweighted.

    Parameters
    ----------
    req : Requirements, optional
        Default :class:`Requirements`.
    params : hydraulics.params.HSDParams, optional
        Leg parameters (p_set, omega, valve rating); default ``HSDParams()``.

    Returns
    -------
    BrysonLimits
        Not rounded (the class defaults are these numbers rounded to two digits).
    """
    from hydraulics.params import HSDParams

    req = Requirements() if req is None else req
    p = HSDParams() if params is None else params
    y = req.tool_error * req.leg_spacing / req.reach
    p_set = p.p_A0 if req.p_set is None else req.p_set
    omega = leg_natural_frequency(p) if req.omega is None else req.omega
    return BrysonLimits(y=y, v=omega * y, pA=req.overshoot * p_set, qc=p.valve.q_vn,
                        dp_v=p.valve.dp_n)


def bryson(limits: BrysonLimits | None = None, *,
           state_names: tuple[str, ...] = ("y", "v", "pA", "pB", "qc", "pa")) -> Weights:
    """Bryson's rule: Q_ii = 1/x_i,max^2 (Eq. 57), R = 1/dp_v,max^2 (Eq. 58), in SI.

    Parameters
    ----------
    limits : BrysonLimits, optional
        Maximum acceptable deviations (SI); defaults of :class:`BrysonLimits`.
    state_names : tuple of str
        Physical states (rows of Q); each must be a field of :class:`BrysonLimits`.

    Returns
    -------
    Weights
    """
    lim = BrysonLimits() if limits is None else limits
    q = []
    for n in state_names:
        if not hasattr(lim, n):
            raise DesignError(f"Bryson's rule has no limit for state {n!r}")
        xm = getattr(lim, n)
        q.append(0.0 if math.isinf(xm) else 1.0 / xm**2)
    src = "Bryson's rule (Eqs. 57-58), max deviations " + ", ".join(
        f"{n}={getattr(lim, n) / unit_of(n):.4g} {ENGINEERING_UNITS[n][0]}"
        for n in (*state_names, "dp_v"))
    return Weights(Q=np.diag(q), R=np.array([[1.0 / lim.dp_v**2]]),
                   state_names=tuple(state_names), source=src)


def paper_weights(*, state_names: tuple[str, ...] = ("y", "v", "pA", "pB", "qc", "pa")
                  ) -> Weights:
    """The paper's Q and R (Eq. 59) read in :data:`ENGINEERING_UNITS`, converted to SI.

    Q_SI,ii = Q_eng,ii / unit_i^2 (e.g. y: 1 per mm^2 = 1e6 per m^2); R_SI = 1 / (1 MPa)^2.
    States not in Eq. (59) (a valve-lag state) get weight 0.
    """
    q = [PAPER_Q_DIAG.get(n, 0.0) / unit_of(n) ** 2 for n in state_names]
    return Weights(Q=np.diag(q), R=np.array([[PAPER_R / unit_of("dp_v") ** 2]]),
                   state_names=tuple(state_names),
                   source="paper Eq. (59), Q = diag(1, 0.1, 0.01, 0.01, 1, 0.01) read in "
                          "mm, mm/s, MPa, MPa, L/min, MPa; R = 1 per MPa^2 of dp_v")


def custom_weights(*, Q, R, state_names: tuple[str, ...], source: str = "user") -> Weights:
    """Weights given directly in SI (checked for symmetry and definiteness).

    Parameters
    ----------
    Q : array_like, shape (nx, nx)
        State weight, 1/(SI state unit)^2, symmetric >= 0.
    R : array_like, shape (1, 1) or scalar
        Input weight, 1/Pa^2, > 0.
    state_names : tuple of str
        Physical states of Q's rows.
    source : str
        Description.
    """
    from lqg.riccati import check_symmetric_psd

    Q = check_symmetric_psd("Q", Q, definite=False)
    R = check_symmetric_psd("R", np.atleast_2d(np.asarray(R, dtype=float)), definite=True)
    if Q.shape[0] != len(state_names):
        raise DesignError(f"Q is {Q.shape[0]}x{Q.shape[0]} but {len(state_names)} state names")
    return Weights(Q=Q, R=R, state_names=tuple(state_names), source=source)
