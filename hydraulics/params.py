"""Parameters of the servo-hydraulic actuator (SHA) with its hydraulic shock damper (HSD).

Frozen dataclasses, SI units inside (m, kg, s, N, Pa gauge unless a name says ``_abs``,
m^3, m^3/s, V). Every field carries its unit and its source in the dataclass field
metadata (``unit``, ``source``); :func:`dump_params` writes them as TOML comments.

Derived quantities (line inertance, resistance, accumulator capacitance, natural
frequency, valve gains, chamber volumes ...) are computed by :class:`HSDParams`, never
stored twice. The paper's three meanings of "alpha" get three names here:

* :attr:`HSDParams.area_ratio` - A_B / A_A, the paper's Sec. 2.3 alpha (0.686);
* :attr:`HSDParams.alpha_hac` - 1 / (C_a omega_n), the impedance scale of Eq. (12);
* :attr:`MechLoad.inclination` - the cylinder's inclination from vertical, Eq. (44).

Sign convention (docs/model.md §4): ``y`` is the shock displacement, positive when
the load pushes the piston in; ``y_s`` is the lift (extension) position, so
V_A = V_A0 + A_A (y_s - y) and V_B = V_B0 + A_B (h - y_s + y).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rbs_base.constants import GRAVITY, MAX_MAGNITUDE
from rbs_base.errors import LimitError, ParameterError

#: Upper end of the pressure transducer's range, Pa (paper Sec. 6: 0-350 bar).
P_TRANSDUCER_MAX = 35e6

INDUCTANCE_CHOICES = ("physical", "printed")


def _p(default: Any, unit: str, source: str) -> Any:
    """A dataclass field with its unit and source recorded as metadata."""
    return field(default=default, metadata={"unit": unit, "source": source})


def _check_finite(obj: Any, section: str) -> None:
    """Every numeric field of ``obj`` is a finite real number (not a bool) of magnitude at
    most :data:`rbs_base.constants.MAX_MAGNITUDE`."""
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if f.type in ("str", str):
            if not isinstance(v, str):
                raise ParameterError(f"{section}.{f.name} = {v!r} must be a string")
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise ParameterError(
                f"{section}.{f.name} = {v!r} must be a real number ({f.metadata.get('unit', '')})"
            )
        if not math.isfinite(float(v)):
            raise ParameterError(f"{section}.{f.name} = {v!r} must be finite")
        if abs(float(v)) > MAX_MAGNITUDE:
            raise ParameterError(f"{section}.{f.name} = {float(v):g} "
                                 f"{f.metadata.get('unit', '')} is out of range: |value| <= "
                                 f"{MAX_MAGNITUDE:g} in SI units")


def _require(cond: bool, msg: str) -> None:
    if not cond:
        raise ParameterError(msg)


def _scalar_or_array(x: np.ndarray) -> float | np.ndarray:
    """Plain float for 0-d results, the array otherwise."""
    return float(x) if np.ndim(x) == 0 else x


# --------------------------------------------------------------------------------------
# Components
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Oil:
    """Hydraulic oil (ISO VG 32 mineral oil).

    Attributes
    ----------
    rho : float
        Density, kg/m^3 (paper Sec. 3.1, at 16 degC).
    K : float
        Bulk modulus, Pa (paper Sec. 3.1).
    nu : float
        Kinematic viscosity, m^2/s (paper Sec. 3.1, at 40 degC).
    p_atm : float
        Atmospheric pressure, Pa absolute; converts gauge to absolute pressure
        (assumption: standard atmosphere).
    p_vapour_abs : float
        Pressure below which the oil cavitates, Pa absolute (assumption: 2 kPa, the
        order of the vapour pressure of mineral oil plus margin; dissolved air is
        released earlier, at about 10-30 kPa absolute).
    """

    rho: float = _p(866.0, "kg/m^3", "paper Sec. 3.1 (ISO 32 at 16 degC)")
    K: float = _p(1.8e9, "Pa", "paper Sec. 3.1")
    nu: float = _p(32e-6, "m^2/s", "paper Sec. 3.1 (ISO 32 at 40 degC)")
    p_atm: float = _p(101325.0, "Pa absolute", "assumption: standard atmosphere")
    p_vapour_abs: float = _p(
        2000.0, "Pa absolute", "assumption: vapour pressure of mineral oil plus margin"
    )

    def __post_init__(self) -> None:
        _check_finite(self, "oil")
        _require(self.rho > 0, f"oil.rho = {self.rho!r} kg/m^3 must be > 0")
        _require(self.K > 0, f"oil.K = {self.K!r} Pa must be > 0")
        _require(self.nu > 0, f"oil.nu = {self.nu!r} m^2/s must be > 0")
        _require(self.p_atm > 0, f"oil.p_atm = {self.p_atm!r} Pa must be > 0 (absolute)")
        _require(
            0 <= self.p_vapour_abs < self.p_atm,
            f"oil.p_vapour_abs = {self.p_vapour_abs!r} Pa must be in [0, p_atm = {self.p_atm!r}) (absolute)",
        )

    @property
    def a(self) -> float:
        """Speed of sound in the oil, m/s: sqrt(K / rho), paper Eq. (4)."""
        return math.sqrt(self.K / self.rho)

    @property
    def mu(self) -> float:
        """Dynamic viscosity, Pa s: nu rho."""
        return self.nu * self.rho


@dataclass(frozen=True)
class Tube:
    """Connecting tube between the damping valve and the accumulator.

    Attributes
    ----------
    r : float
        Inner radius, m (paper Sec. 3.1).
    l : float
        Length, m (paper Sec. 3.1).
    inductance : {"physical", "printed"}
        Which line inertance :attr:`HSDParams.L_h` uses: ``"physical"`` is
        rho l / (pi r^2) (Pa s^2/m^3); ``"printed"`` is the paper's Eq. (3),
        rho a / (pi r^2), which is dimensionally the line's characteristic impedance
        (Pa s/m^3), kept to reproduce the paper (docs/model.md §2).
    """

    r: float = _p(0.0025, "m", "paper Sec. 3.1")
    l: float = _p(0.01, "m", "paper Sec. 3.1")
    inductance: str = _p(
        "physical", "-",
        "docs/model.md §2: 'physical' = rho l/(pi r^2); 'printed' = paper Eq. (3) rho a/(pi r^2)",
    )

    def __post_init__(self) -> None:
        _check_finite(self, "tube")
        _require(self.r > 0, f"tube.r = {self.r!r} m must be > 0")
        _require(self.l > 0, f"tube.l = {self.l!r} m must be > 0")
        _require(
            self.inductance in INDUCTANCE_CHOICES,
            f"tube.inductance = {self.inductance!r} must be one of {INDUCTANCE_CHOICES}",
        )

    @property
    def area(self) -> float:
        """Flow cross-section pi r^2, m^2."""
        return math.pi * self.r**2


#: Gas temperatures the accumulator model takes, K (-30..80 degC: a machine outdoors in
#: winter to a hot hydraulic circuit).
GAS_T_RANGE = (243.15, 353.15)


@dataclass(frozen=True)
class Accumulator:
    """Hydro-pneumatic (diaphragm) accumulator, nitrogen filled.

    Attributes
    ----------
    V0 : float
        Gas volume at precharge, m^3 (paper Sec. 3.1).
    p0 : float
        Gas precharge pressure, Pa gauge (paper Sec. 3.1; Eq. 6 uses it as printed).
    kappa : float
        Polytropic (adiabatic) exponent of nitrogen, - (paper Sec. 3.1).
    V_oil_seat : float
        Oil volume left on the oil side when the diaphragm rests on its seat (gas
        pressure below p0), m^3; gives the residual capacitance V_oil_seat / K there
        (assumption: 10 mL).
    T_charge : float
        Gas temperature at which p0 was set, K (assumption: 20 °C, a workshop's);
        :meth:`HSDParams.at_gas_temperature` moves p0 to another temperature.
    """

    V0: float = _p(1e-3, "m^3", "paper Sec. 3.1")
    p0: float = _p(10e6, "Pa gauge", "paper Sec. 3.1 (precharge)")
    kappa: float = _p(1.4, "-", "paper Sec. 3.1 (adiabatic nitrogen)")
    V_oil_seat: float = _p(1e-5, "m^3", "assumption: oil left under the seated diaphragm")
    T_charge: float = _p(293.15, "K", "assumption: precharged at 20 degC")

    def __post_init__(self) -> None:
        _check_finite(self, "accumulator")
        _require(self.V0 > 0, f"accumulator.V0 = {self.V0!r} m^3 must be > 0")
        _require(self.p0 > 0, f"accumulator.p0 = {self.p0!r} Pa must be > 0 (gauge precharge)")
        _require(
            1.0 <= self.kappa <= 5.0 / 3.0,
            f"accumulator.kappa = {self.kappa!r} must be in [1 (isothermal), 5/3 (monatomic adiabatic)]",
        )
        _require(GAS_T_RANGE[0] - 1e-9 <= self.T_charge <= GAS_T_RANGE[1] + 1e-9,
                 f"accumulator.T_charge = {self.T_charge!r} K must be in "
                 f"{GAS_T_RANGE[0]:g}..{GAS_T_RANGE[1]:g} K (-30..80 degC)")
        _require(
            0 <= self.V_oil_seat < self.V0,
            f"accumulator.V_oil_seat = {self.V_oil_seat!r} m^3 must be in [0, V0 = {self.V0!r})",
        )


@dataclass(frozen=True)
class DampingValve:
    """Proportional throttle (damping) valve, Eqs. (21)-(29).

    The nominal spool shift z_n of Eq. (22) is taken equal to ``z_max``: the nominal
    flow ``q_vn`` flows at full command.

    Attributes
    ----------
    q_vn : float
        Nominal flow at ``dp_n`` and full opening, m^3/s (paper Sec. 2.3 gives the
        throttle valve's 38 L/min maximum flow; assumption: it is the nominal flow at
        dp_n; the 35 L/min at 1 MPa belongs to the 4WRE directional valve, docs/model.md §3).
    dp_n : float
        Pressure drop at which ``q_vn`` is rated, Pa (paper Sec. 3.3).
    u_max : float
        Command voltage at full opening, V (paper Sec. 3.3, 0-10 V).
    z_max : float
        Maximum spool stroke, normalised, - (assumption: z in 0..1).
    tau : float
        Time constant of the spool's first-order response to the command, s
        (assumption: a few ms for a valve of this size; 0 = ideal valve).
    dp_laminar : float
        Pressure drop below which the regularised orifice law is laminar (linear in
        dp), Pa (assumption: 0.2 bar, docs/model.md §3).
    p_rating : float
        Maximum operating pressure of the valve, Pa (paper Sec. 2.3: 31.5 MPa).
    """

    q_vn: float = _p(38.0 / 60000.0, "m^3/s", "paper Sec. 2.3 (throttle valve 38 L/min max); assumption: it is q_vn at dp_n (docs/model.md §3)")
    dp_n: float = _p(1e6, "Pa", "paper Sec. 3.3 (nominal drop 1 MPa)")
    u_max: float = _p(10.0, "V", "paper Sec. 3.3 (command 0-10 V)")
    z_max: float = _p(1.0, "-", "assumption: normalised spool stroke, z_n = z_max")
    tau: float = _p(0.005, "s", "assumption: spool command lag of a few ms; 0 = ideal")
    dp_laminar: float = _p(2e4, "Pa", "assumption: laminar/turbulent transition of the orifice law")
    p_rating: float = _p(31.5e6, "Pa", "paper Sec. 2.3 (valve max operating pressure 31.5 MPa)")

    def __post_init__(self) -> None:
        _check_finite(self, "valve")
        _require(self.q_vn > 0, f"valve.q_vn = {self.q_vn!r} m^3/s must be > 0")
        _require(self.dp_n > 0, f"valve.dp_n = {self.dp_n!r} Pa must be > 0")
        _require(self.u_max > 0, f"valve.u_max = {self.u_max!r} V must be > 0")
        _require(self.z_max > 0, f"valve.z_max = {self.z_max!r} must be > 0")
        _require(self.tau >= 0, f"valve.tau = {self.tau!r} s must be >= 0")
        _require(
            0 < self.dp_laminar < self.dp_n,
            f"valve.dp_laminar = {self.dp_laminar!r} Pa must be in (0, dp_n = {self.dp_n!r})",
        )
        _require(
            0 < self.p_rating <= P_TRANSDUCER_MAX,
            f"valve.p_rating = {self.p_rating!r} Pa must be in (0, {P_TRANSDUCER_MAX:g}] "
            "(transducer range)",
        )

    @property
    def K_q(self) -> float:
        """Flow gain q_vn / (z_n sqrt(dp_n)), m^3/(s Pa^0.5), Eq. (22), with z_n = z_max."""
        return self.q_vn / (self.z_max * math.sqrt(self.dp_n))

    @property
    def K_z(self) -> float:
        """Spool gain z_max / u_max, 1/V, Eq. (23)."""
        return self.z_max / self.u_max


@dataclass(frozen=True)
class Actuator:
    """Differential lifting cylinder of one leg (paper Sec. 4).

    Attributes
    ----------
    D : float
        Piston diameter, m (paper Sec. 2.3).
    d : float
        Rod diameter, m (paper Sec. 2.3).
    h : float
        Stroke, m (paper Sec. 2.3).
    y_s : float
        Lift (extension) position of the piston, m (paper Figs. 11-16).
    V_A0, V_B0 : float
        Dead volumes of the piston-side and rod-side chambers incl. hoses, m^3
        (assumption: 0.1 L each).
    b : float
        Viscous friction coefficient, N s/m (assumption).
    p_rating : float
        Working pressure of the cylinder, Pa (paper Sec. 2.3: 25 MPa).
    C_int : float
        Laminar leakage across the piston seal, A -> B, m^3/(s Pa) (assumption: 0.2
        cm^3/min at 25 MPa). Modelled with the directional valve only: it is what a
        locked leg drifts by, irrelevant over a shock window of seconds.
    k_stop, c_stop : float
        Stiffness (N/m) and damping (N s/m) of the end stops at stroke 0 and h,
        unilateral (assumption: 1e8 N/m, 1e5 N s/m); with the directional valve only.
    m_rod : float
        Piston, rod and foot, kg (assumption: 15 kg): the mass ``leg move`` adds to
        the load's W / g.
    """

    D: float = _p(0.05, "m", "paper Sec. 2.3")
    d: float = _p(0.028, "m", "paper Sec. 2.3")
    h: float = _p(1.25, "m", "paper Sec. 2.3")
    y_s: float = _p(0.6, "m", "paper Figs. 11-16")
    V_A0: float = _p(1e-4, "m^3", "assumption: piston-side dead volume 0.1 L")
    V_B0: float = _p(1e-4, "m^3", "assumption: rod-side dead volume 0.1 L")
    b: float = _p(2000.0, "N s/m", "assumption: viscous friction")
    p_rating: float = _p(25e6, "Pa", "paper Sec. 2.3 (working pressure)")
    C_int: float = _p(0.2e-6 / 60.0 / 25e6, "m^3/(s Pa)",
                      "assumption: piston-seal leakage A -> B, 0.2 cm^3/min at 25 MPa "
                      "(used with the directional valve)")
    k_stop: float = _p(1e8, "N/m", "assumption: end-stop stiffness, 1 mm per 100 kN "
                       "(used with the directional valve)")
    c_stop: float = _p(1e5, "N s/m", "assumption: end-stop damping while in contact "
                       "(used with the directional valve)")
    m_rod: float = _p(15.0, "kg", "assumption: piston, rod and foot, moved with the "
                      "load by 'leg move'")

    def __post_init__(self) -> None:
        _check_finite(self, "actuator")
        _require(self.D > 0, f"actuator.D = {self.D!r} m must be > 0")
        _require(self.d > 0, f"actuator.d = {self.d!r} m must be > 0")
        _require(
            self.d < self.D,
            f"actuator.d = {self.d!r} m (rod) must be smaller than actuator.D = {self.D!r} m (piston)",
        )
        _require(self.h > 0, f"actuator.h = {self.h!r} m must be > 0")
        _require(
            0 <= self.y_s <= self.h,
            f"actuator.y_s = {self.y_s!r} m must be within the stroke 0..h = {self.h!r} m",
        )
        _require(self.V_A0 > 0, f"actuator.V_A0 = {self.V_A0!r} m^3 must be > 0")
        _require(self.V_B0 > 0, f"actuator.V_B0 = {self.V_B0!r} m^3 must be > 0")
        _require(self.b >= 0, f"actuator.b = {self.b!r} N s/m must be >= 0")
        _require(self.C_int >= 0, f"actuator.C_int = {self.C_int!r} m^3/(s Pa) must be >= 0")
        _require(self.k_stop > 0, f"actuator.k_stop = {self.k_stop!r} N/m must be > 0")
        _require(self.c_stop >= 0, f"actuator.c_stop = {self.c_stop!r} N s/m must be >= 0")
        _require(self.m_rod > 0, f"actuator.m_rod = {self.m_rod!r} kg must be > 0")
        _require(
            0 < self.p_rating <= P_TRANSDUCER_MAX,
            f"actuator.p_rating = {self.p_rating!r} Pa must be in (0, {P_TRANSDUCER_MAX:g}]",
        )

    @property
    def A_A(self) -> float:
        """Piston-side area pi D^2 / 4, m^2."""
        return math.pi * self.D**2 / 4.0

    @property
    def A_B(self) -> float:
        """Rod-side (annulus) area pi (D^2 - d^2) / 4, m^2."""
        return math.pi * (self.D**2 - self.d**2) / 4.0


@dataclass(frozen=True)
class DirectionalValve:
    """The leg's 4/3 proportional directional valve (paper Sec. 2: 4WRE type, 35 L/min).

    Each land is an orifice q = K_v a dp / (dp^2 + dp_laminar^2)^(1/4) (turbulent
    K_v a sqrt(dp) above dp_laminar), a = |u| / u_max the land's opening; P -> A and
    B -> T open for u > 0 (extend), P -> B and A -> T for u < 0 (retract). Zero lap;
    the centre is closed (``rod_side = "locked"``) or holds B -> T open
    (``rod_side = "tank"``), with a laminar leakage on the B lands at any spool
    position. docs/circuit.md.

    Attributes
    ----------
    q_nom : float
        Nominal flow of one land at ``dp_nom`` and full opening, m^3/s (paper Sec. 2:
        35 L/min at 1 MPa; read as a datasheet gives it, 1 MPa across the valve, 0.5 MPa
        per land in series).
    dp_nom : float
        Pressure drop per land at which ``q_nom`` is rated, Pa (0.5 MPa, the datasheet
        reading above).
    u_max : float
        Command at full opening, V (paper Sec. 2: -10..+10 V).
    tau : float
        First-order spool lag, s (assumption: -3 dB at 10 Hz, a directly operated
        valve of this size at full signal; datasheet-like).
    dp_laminar : float
        Laminar/turbulent transition of the land law, Pa (assumption: 0.02 MPa; the law
        is 0.04 % below sqrt at dp_nom).
    q_leak : float
        Leakage of one B land at ``dp_leak``, m^3/s, laminar (assumption: 0.1 L/min at
        10 MPa; P -> B and B -> T; the A side is behind the leak-free check valve).
    dp_leak : float
        Pressure drop at which ``q_leak`` is given, Pa (10 MPa).
    ramp : float
        The valve amplifier's command ramp, s for a change of u_max (assumption: 0.5 s;
        0 = none). Without it a step to full command lets the supply line's stored oil
        surge into chamber A and the load's mass overshoot the pump's speed.
    """

    q_nom: float = _p(35.0 / 60000.0, "m^3/s", "paper Sec. 2 (4WRE, 35 L/min at 1 MPa)")
    dp_nom: float = _p(0.5e6, "Pa", "datasheet reading: 1 MPa across the valve = 0.5 MPa per land")
    u_max: float = _p(10.0, "V", "paper Sec. 2 (command -10..+10 V)")
    tau: float = _p(1.0 / (2.0 * math.pi * 10.0), "s",
                    "assumption: first-order spool lag, -3 dB at 10 Hz")
    dp_laminar: float = _p(2e4, "Pa", "assumption: laminar/turbulent transition of the land law")
    q_leak: float = _p(0.1 / 60000.0, "m^3/s", "assumption: leakage of one B land, 0.1 L/min at dp_leak")
    dp_leak: float = _p(10e6, "Pa", "assumption: pressure of the stated leakage")
    ramp: float = _p(0.5, "s", "assumption: amplifier ramp, time for a change of u_max")

    def __post_init__(self) -> None:
        _check_finite(self, "directional")
        for name, unit in (("q_nom", "m^3/s"), ("dp_nom", "Pa"), ("u_max", "V"),
                           ("dp_laminar", "Pa"), ("dp_leak", "Pa")):
            v = getattr(self, name)
            _require(v > 0, f"directional.{name} = {v!r} {unit} must be > 0")
        _require(self.tau >= 0, f"directional.tau = {self.tau!r} s must be >= 0")
        _require(self.q_leak >= 0, f"directional.q_leak = {self.q_leak!r} m^3/s must be >= 0")
        _require(self.ramp >= 0, f"directional.ramp = {self.ramp!r} s must be >= 0")

    @property
    def K_v(self) -> float:
        """Land flow coefficient q_nom / sqrt(dp_nom) at full opening, m^3/(s Pa^0.5)."""
        return self.q_nom / math.sqrt(self.dp_nom)

    @property
    def G_leak(self) -> float:
        """Laminar leakage conductance of one B land, q_leak / dp_leak, m^3/(s Pa)."""
        return self.q_leak / self.dp_leak


@dataclass(frozen=True)
class CheckValve:
    """The pilot-operated check valve on chamber A (load holding, as on outriggers).

    Free flow towards A above the cracking pressure; leak-free when closed; opened by
    its pilot, connected to the B line, when phi p_B exceeds p_A - p_T + dp_crack (phi
    the pilot ratio), fully over a further ``dp_open``: retracting, it meters the oil
    out of A so that p_B stays up and the rod side is not sucked empty by the load.
    Open, it is an orifice of ``q_nom`` at ``dp_nom`` in series with the directional
    valve's land.

    Attributes
    ----------
    dp_crack : float
        Cracking pressure in the free direction, Pa (assumption: 0.2 MPa).
    q_nom : float
        Flow fully open at ``dp_nom``, m^3/s (assumption: 60 L/min, a size above the
        directional valve).
    dp_nom : float
        Pa (assumption: 0.5 MPa).
    makeup_q_nom, makeup_dp_nom, makeup_crack : float
        The rod side's make-up (anti-cavitation) check valve from the tank into chamber
        B, as valve sections for cylinders have: 30 L/min at 0.1 MPa, cracking at 0.02 MPa
        (assumptions; makeup_q_nom = 0 leaves it out). A load that compresses a leg whose
        rod side is vented and shut refills B from the tank instead of pulling it below
        the vapour pressure.
    pilot_ratio : float
        Pilot piston area over seat area, - (assumption: 4, a common 1:4 valve).
    dp_open : float
        Pilot force excess, as seat pressure, from cracked to fully open, Pa
        (assumption: 2 MPa).
    """

    dp_crack: float = _p(0.2e6, "Pa", "assumption: cracking pressure of the free direction")
    q_nom: float = _p(60.0 / 60000.0, "m^3/s", "assumption: 60 L/min fully open at dp_nom")
    dp_nom: float = _p(0.5e6, "Pa", "assumption: rating pressure drop")
    makeup_q_nom: float = _p(30.0 / 60000.0, "m^3/s", "assumption: the rod side's make-up "
                             "(anti-cavitation) check valve T -> B, 30 L/min at makeup_dp_nom")
    makeup_dp_nom: float = _p(0.1e6, "Pa", "assumption: rating drop of the make-up valve")
    makeup_crack: float = _p(0.02e6, "Pa", "assumption: cracking pressure of the make-up valve")
    pilot_ratio: float = _p(4.0, "-", "assumption: pilot area / seat area 4")
    dp_open: float = _p(2e6, "Pa", "assumption: pilot excess from cracked to fully open")

    def __post_init__(self) -> None:
        _check_finite(self, "check")
        _require(self.dp_crack >= 0, f"check.dp_crack = {self.dp_crack!r} Pa must be >= 0")
        _require(self.q_nom > 0, f"check.q_nom = {self.q_nom!r} m^3/s must be > 0")
        _require(self.dp_nom > 0, f"check.dp_nom = {self.dp_nom!r} Pa must be > 0")
        _require(self.pilot_ratio > 0, f"check.pilot_ratio = {self.pilot_ratio!r} must be > 0")
        _require(self.makeup_q_nom >= 0,
                 f"check.makeup_q_nom = {self.makeup_q_nom!r} m^3/s must be >= 0")
        _require(self.makeup_dp_nom > 0,
                 f"check.makeup_dp_nom = {self.makeup_dp_nom!r} Pa must be > 0")
        _require(self.makeup_crack >= 0,
                 f"check.makeup_crack = {self.makeup_crack!r} Pa must be >= 0")
        _require(self.dp_open > 0, f"check.dp_open = {self.dp_open!r} Pa must be > 0")

    @property
    def K(self) -> float:
        """Flow coefficient fully open, q_nom / sqrt(dp_nom), m^3/(s Pa^0.5)."""
        return self.q_nom / math.sqrt(self.dp_nom)

    @property
    def K_makeup(self) -> float:
        """The make-up valve's flow coefficient, m^3/(s Pa^0.5)."""
        return self.makeup_q_nom / math.sqrt(self.makeup_dp_nom)


@dataclass(frozen=True)
class Supply:
    """The supply shared by the legs: a fixed pump, a relief valve, the tank.

    Attributes
    ----------
    q_pump : float
        Pump flow, m^3/s (assumption: 20 L/min, below the directional valve's 35 L/min
        so that a leg at full command saturates it).
    p_relief : float
        Cracking pressure of the relief valve, Pa gauge (paper Sec. 2.3: 25 MPa working
        pressure).
    dp_override : float
        Pressure rise above ``p_relief`` at which the relief valve passes the whole pump
        flow, Pa (assumption: 1 MPa, a linear characteristic).
    p_unload : float
        Supply pressure with the pump unloaded, Pa gauge (assumption: 0.5 MPa): the
        supply's input ``unload`` (0..1) moves the relief valve's cracking pressure from
        p_relief down to p_unload, as an unloading valve does when every leg is locked.
    V_line : float
        Oil volume of the pump line and hoses up to the valves, m^3 (assumption: 1 L).
    p_tank : float
        Tank pressure, Pa gauge (0: a vented tank, the return line's back pressure
        neglected).
    """

    q_pump: float = _p(20.0 / 60000.0, "m^3/s", "assumption: pump flow 20 L/min")
    p_relief: float = _p(25e6, "Pa gauge", "paper Sec. 2.3 (working pressure 25 MPa)")
    dp_override: float = _p(1e6, "Pa", "assumption: relief pressure rise at full pump flow")
    p_unload: float = _p(0.5e6, "Pa gauge", "assumption: supply pressure with the pump "
                         "unloaded (an unloading valve's pass-through drop)")
    V_line: float = _p(1e-3, "m^3", "assumption: pump line and hoses, 1 L")
    p_tank: float = _p(0.0, "Pa gauge", "assumption: vented tank")

    def __post_init__(self) -> None:
        _check_finite(self, "supply")
        _require(self.q_pump > 0, f"supply.q_pump = {self.q_pump!r} m^3/s must be > 0")
        _require(
            0 < self.p_relief <= P_TRANSDUCER_MAX,
            f"supply.p_relief = {self.p_relief!r} Pa must be in (0, {P_TRANSDUCER_MAX:g}] "
            "(transducer range)",
        )
        _require(self.dp_override > 0,
                 f"supply.dp_override = {self.dp_override!r} Pa must be > 0")
        _require(self.V_line > 0, f"supply.V_line = {self.V_line!r} m^3 must be > 0")
        _require(0 <= self.p_unload < self.p_relief,
                 f"supply.p_unload = {self.p_unload!r} Pa must be in [0, p_relief)")
        _require(0 <= self.p_tank < self.p_relief,
                 f"supply.p_tank = {self.p_tank!r} Pa must be in [0, p_relief)")


@dataclass(frozen=True)
class MechLoad:
    """Mechanical load carried by one actuator.

    Attributes
    ----------
    m : float
        Moving mass per actuator, kg (assumption; use the platform model's share).
    W : float
        Static weight load on the actuator, N, positive pushing the piston in
        (assumption when run on its own; from ``loads/`` otherwise).
    inclination : float
        Inclination of the cylinder from vertical, rad, the paper's Eq. (44) alpha
        (assumption: vertical).
    """

    m: float = _p(750.0, "kg", "assumption: moving mass per actuator")
    W: float = _p(7500.0, "N", "assumption: static load of the most loaded leg")
    inclination: float = _p(0.0, "rad", "assumption: vertical cylinder (paper Eq. 44 alpha)")

    def __post_init__(self) -> None:
        _check_finite(self, "load")
        _require(self.m > 0, f"load.m = {self.m!r} kg must be > 0")
        _require(
            0 <= self.inclination < math.pi / 2,
            f"load.inclination = {self.inclination!r} rad must be in [0, pi/2)",
        )


SECTIONS: dict[str, type] = {
    "oil": Oil,
    "tube": Tube,
    "accumulator": Accumulator,
    "valve": DampingValve,
    "actuator": Actuator,
    "load": MechLoad,
    "directional": DirectionalValve,
    "check": CheckValve,
    "supply": Supply,
}

OPERATING_META = {
    "p_B0": {
        "unit": "Pa gauge",
        "source": "assumption: rod-side static pressure chosen so p_A0 ~ 1.1 p0 (damper active)",
    }
}


# --------------------------------------------------------------------------------------
# The whole system
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HSDParams:
    """All parameters of one leg's actuator with its shock damper.

    Attributes
    ----------
    oil, tube, accumulator, valve, actuator, load
        The component parameter sets.
    directional, check, supply
        The leg circuit's directional valve, load-holding check valve and the shared
        supply (used by plants built with ``ModelOptions(directional=True)``).
    p_B0 : float
        Static rod-side pressure, Pa gauge (assumption: 9.5 MPa, chosen so that the
        static piston-side pressure p_A0 = (W + A_B p_B0) / A_A is about 10 % above the
        10 MPa precharge and the accumulator works; docs/model.md §4).

    Notes
    -----
    Construction validates everything (:meth:`validate`) and raises
    :class:`~rbs_base.errors.ParameterError` naming the field and its limits.
    """

    oil: Oil = field(default_factory=Oil)
    tube: Tube = field(default_factory=Tube)
    accumulator: Accumulator = field(default_factory=Accumulator)
    valve: DampingValve = field(default_factory=DampingValve)
    actuator: Actuator = field(default_factory=Actuator)
    load: MechLoad = field(default_factory=MechLoad)
    directional: DirectionalValve = field(default_factory=DirectionalValve)
    check: CheckValve = field(default_factory=CheckValve)
    supply: Supply = field(default_factory=Supply)
    p_B0: float = field(default=9.5e6, metadata=OPERATING_META["p_B0"])

    def __post_init__(self) -> None:
        self.validate()

    # ---- validation ----------------------------------------------------------------
    def validate(self) -> None:
        """Check cross-component consistency; raise ParameterError if non-physical.

        Checks: component types; p_B0 finite; the static pressures p_A0 and p_B0 above
        the oil's cavitation pressure and not above the actuator rating, the valve
        rating or the transducer range; the precharge p0 not above the valve rating or
        the transducer range.
        """
        for name, cls in SECTIONS.items():
            v = getattr(self, name)
            if not isinstance(v, cls):
                raise ParameterError(f"{name} must be a {cls.__name__}, got {type(v).__name__}")
        pb = self.p_B0
        if isinstance(pb, bool) or not isinstance(pb, (int, float, np.floating, np.integer)) \
                or not math.isfinite(float(pb)):
            raise ParameterError(f"operating.p_B0 = {pb!r} Pa must be a finite real number")
        p_max = min(self.actuator.p_rating, self.valve.p_rating, P_TRANSDUCER_MAX)
        p_min = self.oil.p_vapour_abs - self.oil.p_atm
        for label, p in (("operating.p_B0", self.p_B0), ("static p_A0 = (W + A_B p_B0)/A_A", self.p_A0)):
            _require(
                p_min < p <= p_max,
                f"{label} = {p:.6g} Pa gauge must be in ({p_min:.6g}, {p_max:.6g}] "
                "(above cavitation, at most the actuator/valve rating and transducer range)",
            )
        p0_max = min(self.valve.p_rating, P_TRANSDUCER_MAX)
        _require(
            self.accumulator.p0 <= p0_max,
            f"accumulator.p0 = {self.accumulator.p0:.6g} Pa must be <= {p0_max:.6g} Pa "
            "(valve rating / transducer range)",
        )

    def precharge_warning(self, p_work: float | None = None) -> str | None:
        """Warn when the accumulator precharge is above the working pressure.

        Parameters
        ----------
        p_work : float, optional
            Working (lowest operating) pressure at the damper, Pa gauge; default the
            static piston-side pressure :attr:`p_A0`.

        Returns
        -------
        str or None
            A message when p0 > p_work (the diaphragm stays on its seat, the
            accumulator takes no oil and the damper does nothing), else None.
        """
        pw = self.p_A0 if p_work is None else float(p_work)
        p0 = self.accumulator.p0
        if p0 > pw:
            return (
                f"accumulator precharge p0 = {p0 / 1e6:.4g} MPa is above the working pressure "
                f"{pw / 1e6:.4g} MPa: the accumulator takes no oil and the damper is inactive "
                f"(practice: p0 ~ 0.9 x the minimum working pressure = {0.9 * pw / 1e6:.3g} MPa)"
            )
        return None

    # ---- hydraulic accumulator circuit (Sec. 3.1) -----------------------------------
    @property
    def a(self) -> float:
        """Speed of sound in the oil, m/s, Eq. (4)."""
        return self.oil.a

    @property
    def L_h_physical(self) -> float:
        """Line inertance rho l / (pi r^2), Pa s^2/m^3 (= kg/m^4)."""
        return self.oil.rho * self.tube.l / self.tube.area

    @property
    def L_h_printed(self) -> float:
        """The paper's Eq. (3) rho a / (pi r^2), Pa s/m^3 - NOT an inertance (docs/model.md §2)."""
        return self.oil.rho * self.oil.a / self.tube.area

    @property
    def L_h(self) -> float:
        """Line "inductance" used by the model, per ``tube.inductance``, Pa s^2/m^3.

        ``"physical"``: rho l / (pi r^2) (default); ``"printed"``: Eq. (3), used
        numerically as if it were in Pa s^2/m^3 to reproduce the paper.
        """
        return self.L_h_physical if self.tube.inductance == "physical" else self.L_h_printed

    @property
    def R_h(self) -> float:
        """Laminar (Hagen-Poiseuille) tube resistance 8 l nu rho / (pi r^4), Pa s/m^3, Eq. (5)."""
        return 8.0 * self.tube.l * self.oil.nu * self.oil.rho / (math.pi * self.tube.r**4)

    @property
    def C_a(self) -> float:
        """Accumulator gas capacitance V0 / (kappa p0), m^3/Pa, Eq. (6) approximation.

        Uses the printed p0 (gauge) as the paper does; :meth:`C_a_polytropic` uses
        absolute pressures.
        """
        return self.accumulator.V0 / (self.accumulator.kappa * self.accumulator.p0)

    def V_gas(self, p_gauge: float | np.ndarray) -> float | np.ndarray:
        """Gas volume of the accumulator at gas pressure ``p_gauge`` (Pa gauge), m^3.

        Polytropic law p_abs V^kappa = const from the precharge state (p0, V0); below
        p0 the diaphragm rests on its seat and the gas volume stays V0.
        """
        acc = self.accumulator
        p_abs = np.asarray(p_gauge, dtype=float) + self.oil.p_atm
        p0_abs = acc.p0 + self.oil.p_atm
        ratio = np.maximum(p0_abs / np.maximum(p_abs, 1e-300), 0.0)
        return _scalar_or_array(np.where(p_abs >= p0_abs, acc.V0 * ratio ** (1.0 / acc.kappa), acc.V0))

    def C_a_polytropic(self, p_gauge: float | np.ndarray) -> float | np.ndarray:
        """Accumulator capacitance -dV_gas/dp at gas pressure ``p_gauge``, m^3/Pa.

        For p >= p0: V0 p0_abs^(1/kappa) / (kappa p_abs^(1 + 1/kappa)) (docs/model.md §2,
        absolute pressures). Below p0 the diaphragm is seated and only the oil left
        under it is compressible: V_oil_seat / K. Vectorised over ``p_gauge``.
        """
        acc = self.accumulator
        p_abs = np.asarray(p_gauge, dtype=float) + self.oil.p_atm
        p0_abs = acc.p0 + self.oil.p_atm
        safe = np.maximum(p_abs, p0_abs)
        c_gas = acc.V0 * p0_abs ** (1.0 / acc.kappa) / (acc.kappa * safe ** (1.0 + 1.0 / acc.kappa))
        return _scalar_or_array(np.where(p_abs >= p0_abs, c_gas, acc.V_oil_seat / self.oil.K))

    @property
    def omega_n(self) -> float:
        """HAC natural frequency 1 / sqrt(C_a L_h), rad/s, Eq. (9)."""
        return 1.0 / math.sqrt(self.C_a * self.L_h)

    @property
    def zeta(self) -> float:
        """HAC damping ratio C_a R_h omega_n / 2, -, Eq. (10)."""
        return 0.5 * self.C_a * self.R_h * self.omega_n

    @property
    def alpha_hac(self) -> float:
        """HAC impedance scale 1 / (C_a omega_n), Pa s/m^3, Eq. (12) (paper's alpha)."""
        return 1.0 / (self.C_a * self.omega_n)

    @property
    def beta(self) -> float:
        """2 zeta, -, Eq. (13)."""
        return 2.0 * self.zeta

    # ---- actuator -----------------------------------------------------------------
    @property
    def A_A(self) -> float:
        """Piston-side area, m^2."""
        return self.actuator.A_A

    @property
    def A_B(self) -> float:
        """Rod-side (annulus) area, m^2."""
        return self.actuator.A_B

    @property
    def area_ratio(self) -> float:
        """A_B / A_A, -, the paper's Sec. 2.3 alpha (0.686; printed 0.69)."""
        return self.A_B / self.A_A

    def _piston_position(self, y: float | np.ndarray) -> np.ndarray:
        """Piston position y_s - y (m), checked to lie within the stroke 0..h."""
        y = np.asarray(y, dtype=float)
        pos = self.actuator.y_s - y
        if not np.all(np.isfinite(pos)):
            raise LimitError("shock displacement y must be finite")
        h = self.actuator.h
        if np.any(pos < 0) or np.any(pos > h):
            bad = float(np.asarray(y).flat[int(np.argmax((pos < 0) | (pos > h)))])
            raise LimitError(
                f"shock displacement y = {bad:.6g} m puts the piston at y_s - y = "
                f"{self.actuator.y_s - bad:.6g} m, outside the stroke 0..h = {h:.6g} m"
            )
        return pos

    def V_A(self, y: float | np.ndarray = 0.0) -> float | np.ndarray:
        """Piston-side volume V_A0 + A_A (y_s - y), m^3 (Eq. 39 with the shock displacement y, m)."""
        pos = self._piston_position(y)
        return _scalar_or_array(self.actuator.V_A0 + self.A_A * pos)

    def V_B(self, y: float | np.ndarray = 0.0) -> float | np.ndarray:
        """Rod-side volume V_B0 + A_B (h - y_s + y), m^3 (Eq. 40 with the shock displacement y, m)."""
        pos = self._piston_position(y)
        return _scalar_or_array(self.actuator.V_B0 + self.A_B * (self.actuator.h - pos))

    def C_A(self, y: float | np.ndarray = 0.0) -> float | np.ndarray:
        """Piston-side capacitance V_A(y) / K, m^3/Pa, Eq. (37)."""
        return _scalar_or_array(np.asarray(self.V_A(y)) / self.oil.K)

    def C_B(self, y: float | np.ndarray = 0.0) -> float | np.ndarray:
        """Rod-side capacitance V_B(y) / K, m^3/Pa, Eq. (38)."""
        return _scalar_or_array(np.asarray(self.V_B(y)) / self.oil.K)

    @property
    def p_A0(self) -> float:
        """Static piston-side pressure (W + A_B p_B0) / A_A, Pa gauge (force balance at rest)."""
        return (self.load.W + self.A_B * self.p_B0) / self.A_A

    @property
    def k_B(self) -> float:
        """Rod-side oil spring A_B^2 / C_B at y = 0, N/m (docs/model.md §4)."""
        return self.A_B**2 / self.C_B(0.0)

    @property
    def k_acc(self) -> float:
        """Accumulator spring A_A^2 / C_a seen at the piston, N/m (docs/model.md §4)."""
        return self.A_A**2 / self.C_a

    # ---- damping valve (Sec. 3.3) --------------------------------------------------
    @property
    def K_q(self) -> float:
        """Valve flow gain, m^3/(s Pa^0.5), Eq. (22)."""
        return self.valve.K_q

    @property
    def K_z(self) -> float:
        """Valve spool gain, 1/V, Eq. (23)."""
        return self.valve.K_z

    def check_u(self, u: float | np.ndarray) -> np.ndarray:
        """Return ``u`` (V) as an array; raise LimitError outside 0..u_max or non-finite."""
        u = np.asarray(u, dtype=float)
        umax = self.valve.u_max
        if not np.all(np.isfinite(u)):
            raise LimitError("valve command u must be finite (V)")
        if np.any(u < 0) or np.any(u > umax):
            bad = float(u.flat[int(np.argmax((u < 0) | (u > umax)))])
            raise LimitError(f"valve command u = {bad:.6g} V is outside 0..{umax:.6g} V")
        return u

    def R(self, u: float | np.ndarray, dp0: float | np.ndarray | None = None) -> float | np.ndarray:
        """Small-signal valve resistance, Pa s/m^3.

        Parameters
        ----------
        u : float or array
            Valve command, V, in 0..u_max; u = 0 (closed valve) gives ``inf``.
        dp0 : float or array, optional
            Operating pressure drop across the valve, Pa (>= 0). None: the paper's
            Eq. (25), linearised at dp_n: R = 2 sqrt(dp_n) / (K_q K_z u). Otherwise the
            general R = 2 sqrt(dp0) / (K_q K_z u) (docs/model.md §3); dp0 = 0 gives 0
            (the orifice law has no small-signal resistance at zero flow), except at
            u = 0 where the valve is closed (inf).

        Returns
        -------
        float or ndarray
            Broadcast of ``u`` and ``dp0``.
        """
        u = self.check_u(u)
        dp = np.asarray(self.valve.dp_n if dp0 is None else dp0, dtype=float)
        if not np.all(np.isfinite(dp)) or np.any(dp < 0):
            raise ParameterError("valve operating pressure drop dp0 must be finite and >= 0 Pa")
        u, dp = np.broadcast_arrays(u, dp)
        from hydraulics.laws import orifice_resistance

        gain = self.K_q * self.K_z * u
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(u > 0, orifice_resistance(np.where(u > 0, gain, 1.0), dp), np.inf)
        return _scalar_or_array(r)

    # ---- conversions ---------------------------------------------------------------
    def for_leg(self, W: float, *, g: float = GRAVITY) -> HSDParams:
        """These parameters carrying the static axial load W with the moved mass W / g.

        The one owner of a leg's static load and moved mass: a leg fed by ``loads/``
        (or a robot window) carries W, and the mass it moves is the share of the
        platform and robot that W weighs (an assumption, ``docs/model.md``).

        Parameters
        ----------
        W : float
            Static load along the cylinder axis, N (finite, > 0).
        g : float
            Gravitational acceleration, m/s^2 (default :data:`rbs_base.constants.GRAVITY`).

        Returns
        -------
        HSDParams
            ``load.W`` = W, ``load.m`` = W / g, everything else unchanged.

        Raises
        ------
        ParameterError
            W not finite and > 0 (or a parameter check of :meth:`replace`).
        """
        W = float(W)
        if not (math.isfinite(W) and W > 0):
            raise ParameterError(f"static leg load W = {W!r} N must be finite and > 0")
        return self.replace(**{"load.W": W, "load.m": W / float(g)})

    def at_gas_temperature(self, T: float) -> HSDParams:
        """These parameters with the gas at temperature ``T`` (K): the precharge set at
        ``accumulator.T_charge`` moves with it at constant volume (the diaphragm on its
        seat; ideal gas: p0_abs(T) = p0_abs T / T_charge), and the polytropic process
        runs from there; ``T_charge`` becomes ``T``.

        Raises
        ------
        ParameterError
            ``T`` outside :data:`GAS_T_RANGE`.
        """
        T = float(T)
        lo, hi = GAS_T_RANGE
        if not lo - 1e-9 <= T <= hi + 1e-9:      # -30 degC + 273.15 rounds below 243.15
            raise ParameterError(f"gas temperature {T - 273.15:.6g} degC must be in "
                                 f"{lo - 273.15:g}..{hi - 273.15:g} degC")
        acc, p_atm = self.accumulator, self.oil.p_atm
        p0 = (acc.p0 + p_atm) * T / acc.T_charge - p_atm
        return self.replace(**{"accumulator.p0": p0, "accumulator.T_charge": T})

    def replace(self, **changes: Any) -> HSDParams:
        """A new, validated HSDParams with dotted-key changes.

        Examples
        --------
        ``p.replace(**{"valve.q_vn": 35 / 60000, "load.m": 500.0, "p_B0": 9e6})``;
        ``"operating.p_B0"`` is accepted for ``p_B0``; a whole component may be given
        by its section name (``tube=Tube(...)``).
        """
        per_section: dict[str, dict[str, Any]] = {}
        top: dict[str, Any] = {}
        for key, value in changes.items():
            if key in ("p_B0", "operating.p_B0"):
                top["p_B0"] = value
                continue
            if key in SECTIONS:
                top[key] = value
                continue
            section, _, name = key.partition(".")
            if section not in SECTIONS or not name:
                raise ParameterError(
                    f"unknown parameter {key!r}; use 'section.field' with section in "
                    f"{sorted(SECTIONS)} or 'p_B0'"
                )
            names = {f.name for f in dataclasses.fields(SECTIONS[section])}
            if name not in names:
                raise ParameterError(
                    f"unknown parameter {key!r}; fields of [{section}]: {sorted(names)}"
                )
            per_section.setdefault(section, {})[name] = value
        for section, kw in per_section.items():
            base = top.get(section, getattr(self, section))
            top[section] = dataclasses.replace(base, **kw)
        return dataclasses.replace(self, **top)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Parameters as nested plain dicts in the TOML layout (sections + ``operating``)."""
        out = {name: dataclasses.asdict(getattr(self, name)) for name in SECTIONS}
        out["operating"] = {"p_B0": float(self.p_B0)}
        return out

    def derived(self) -> dict[str, float]:
        """Derived scalars under the paper's symbols (SI).

        Keys: a, L_h (per tube.inductance), L_h_physical, L_h_printed, R_h, C_a,
        omega_n, zeta, alpha (Eq. 12, = alpha_hac), beta, area_ratio (Sec. 2.3 alpha),
        A_A, A_B, K_q, K_z, R_n (Eq. 25 at u_max), V_A, V_B, C_A, C_B (at y = 0), p_A0,
        k_B, k_acc.
        """
        return {
            "a": self.a,
            "L_h": self.L_h,
            "L_h_physical": self.L_h_physical,
            "L_h_printed": self.L_h_printed,
            "R_h": self.R_h,
            "C_a": self.C_a,
            "omega_n": self.omega_n,
            "zeta": self.zeta,
            "alpha": self.alpha_hac,
            "beta": self.beta,
            "area_ratio": self.area_ratio,
            "A_A": self.A_A,
            "A_B": self.A_B,
            "K_q": self.K_q,
            "K_z": self.K_z,
            "R_n": float(self.R(self.valve.u_max)),
            "V_A": float(self.V_A(0.0)),
            "V_B": float(self.V_B(0.0)),
            "C_A": float(self.C_A(0.0)),
            "C_B": float(self.C_B(0.0)),
            "p_A0": self.p_A0,
            "k_B": self.k_B,
            "k_acc": self.k_acc,
        }


DERIVED_UNITS: dict[str, str] = {
    "a": "m/s", "L_h": "Pa s^2/m^3", "L_h_physical": "Pa s^2/m^3", "L_h_printed": "Pa s/m^3",
    "R_h": "Pa s/m^3", "C_a": "m^3/Pa", "omega_n": "rad/s", "zeta": "-", "alpha": "Pa s/m^3",
    "beta": "-", "area_ratio": "-", "A_A": "m^2", "A_B": "m^2", "K_q": "m^3/(s Pa^0.5)",
    "K_z": "1/V", "R_n": "Pa s/m^3", "V_A": "m^3", "V_B": "m^3", "C_A": "m^3/Pa",
    "C_B": "m^3/Pa", "p_A0": "Pa gauge", "k_B": "N/m", "k_acc": "N/m",
}


__all__ = [
    "DERIVED_UNITS",
    "GAS_T_RANGE",
    "INDUCTANCE_CHOICES",
    "OPERATING_META",
    "P_TRANSDUCER_MAX",
    "SECTIONS",
    "Accumulator",
    "Actuator",
    "CheckValve",
    "DampingValve",
    "DirectionalValve",
    "HSDParams",
    "MechLoad",
    "Oil",
    "Supply",
    "Tube",
]
