"""Study helpers called by the notebooks in ``notebooks/``.

Model code lives in the packages (``robot``, ``loads``, ``hydraulics``, ``lqg``); this
module holds what a study needs on top of them and what no model package owns:

- the link-mass uncertainty of the IRB-4600-like robot (reference/irb4600.md, section 3:
  no physically valid per-link masses are published, so the leg loads are reported as a
  band for link_2..link_4 masses +/- 30 % at a fixed total mass):
  :func:`perturb_link_masses`, :func:`link_mass_corners`, :func:`leg_load_band`,
  :class:`LegLoadBand`;
- two figures the notebooks draw several times: :func:`band_figure` (the leg-load band)
  and :func:`runs_figure` (several hydraulic runs overlaid).

Units are SI (kg, m, s, N). The figures convert to kN, mm, mm/s and MPa for display only.
"""

from __future__ import annotations

import dataclasses
import itertools
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np
import pandas as pd
import pinocchio as pin

from rbs_hsd.errors import ModelError, ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from loads.legloads import LegLoads
    from loads.platform import Platform
    from robot.model import RobotModel
    from robot.payload import Payload
    from robot.trajectory import Trajectory

#: Links whose masses are uncertain (reference/irb4600.md, section 3, "Advice": +-30 %
#: on link_2..link_4 at a fixed total).
UNCERTAIN_LINKS = ("link_2", "link_3", "link_4")
#: Relative spread of the uncertain masses, - (reference/irb4600.md, section 3).
LINK_MASS_SPREAD = 0.30
#: [ASSUMPTION] Links that take up the mass the uncertain links gain or lose, so the
#: total stays at the data-sheet 435 kg: the base and link 1 hold the gearboxes, motors
#: and balancing unit, whose masses are the least known in absolute terms (about 56 % of
#: the robot in the estimate). They are rescaled by one common factor, i.e. in proportion
#: to their masses.
REBALANCE_LINKS = ("base_link", "link_1")


# --------------------------------------------------------------------------------------
# Perturbed robots
# --------------------------------------------------------------------------------------


def _rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    r, p, y = (float(v) for v in rpy)
    return pin.rpy.rpyToMatrix(r, p, y)


def urdf_link_inertia(urdf_path: str, link: str) -> pin.Inertia:
    """The ``<inertial>`` of one URDF link as a ``pinocchio.Inertia`` in the link frame.

    Parameters
    ----------
    urdf_path : str
        URDF file.
    link : str
        Link name.

    Returns
    -------
    pinocchio.Inertia
        Mass (kg), COM (m) and rotational inertia about the COM (kg m^2), link-frame axes
        (the URDF tensor is rotated from its ``<origin rpy>`` frame). Zero inertia when
        the link has no ``<inertial>``.

    Raises
    ------
    ModelError
        If the URDF has no link of that name.
    """
    root = ET.parse(urdf_path).getroot()
    for elem in root.findall("link"):
        if elem.get("name") != link:
            continue
        inertial = elem.find("inertial")
        if inertial is None:
            return pin.Inertia.Zero()
        origin = inertial.find("origin")
        xyz = [float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None
                                  else "0 0 0").split()]
        rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None
                                  else "0 0 0").split()]
        mass = float(inertial.find("mass").get("value"))
        t = inertial.find("inertia")
        g = {k: float(t.get(k, 0.0)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
        # URDF off-diagonals are tensor entries (ixy = -integral x y dm), as pinocchio's.
        inertia = np.array([[g["ixx"], g["ixy"], g["ixz"]],
                            [g["ixy"], g["iyy"], g["iyz"]],
                            [g["ixz"], g["iyz"], g["izz"]]])
        rot = _rpy_matrix(rpy)
        return pin.Inertia(mass, np.array(xyz), rot @ inertia @ rot.T)
    raise ModelError(f"{urdf_path}: no link named '{link}'")


def _body_slot(model: pin.Model, link: str) -> tuple[int, pin.SE3]:
    """(joint index whose inertia holds ``link``, placement of the link in that joint)."""
    if not model.existBodyName(link):
        raise ModelError(f"the robot model has no link '{link}'")
    frame = model.frames[model.getBodyId(link)]
    return int(frame.parentJoint), frame.placement


def _link_mass(robot: "RobotModel", link: str) -> float:
    return float(urdf_link_inertia(robot.urdf_path, link).mass)


def perturb_link_masses(robot: "RobotModel", *, factors: Mapping[str, float],
                        rebalance: Sequence[str] = REBALANCE_LINKS) -> "RobotModel":
    """A copy of a robot with some link masses scaled and the total mass kept.

    Each link named in ``factors`` gets f times its URDF mass and f times its rotational
    inertia about its (unchanged) COM, as for a change of density: its dynamic
    parameters (mass, first and second moments) scale by f. The mass gained or lost,
    dm = sum (f_i - 1) m_i, is taken from the ``rebalance`` links, whose dynamic
    parameters all scale by g = 1 - dm / sum m_r, so the total stays as it was. The
    base wrench is linear in the dynamic parameters, hence affine in the factors.

    Parameters
    ----------
    robot : RobotModel
        Without payload (attach one to the perturbed robot afterwards).
    factors : mapping of str to float
        Link name -> mass factor f > 0 (1 = nominal).
    rebalance : sequence of str
        Links that compensate the mass change; must not appear in ``factors``. Empty:
        no compensation (the total changes by dm).

    Returns
    -------
    RobotModel
        New fixed-base and free-flyer models and base inertia (``robot`` is unchanged);
        same name, so capacity rules keyed on the name still apply.

    Raises
    ------
    ParameterError
        Non-finite or non-positive factor, a link both scaled and rebalancing, or a mass
        change larger than the rebalance links can give (their factor would be <= 0).
    ModelError
        A link the robot does not have, or a robot that holds a payload.
    """
    if robot.payload is not None:
        raise ModelError(
            f"robot '{robot.name}' holds payload '{robot.payload.name}'; perturb the bare "
            "robot and attach the payload afterwards"
        )
    factors = {str(k): float(v) for k, v in dict(factors).items()}
    for link, f in factors.items():
        if not np.isfinite(f) or f <= 0:
            raise ParameterError(f"mass factor of '{link}' must be finite and > 0, got {f}")
    rebalance = tuple(rebalance)
    both = sorted(set(rebalance) & set(factors))
    if both:
        raise ParameterError(f"link(s) {both} are both scaled and rebalancing")
    for link in (*factors, *rebalance):
        _body_slot(robot.model, link)  # ModelError for unknown links
    dm = sum((f - 1.0) * _link_mass(robot, link) for link, f in factors.items())
    m_reb = sum(_link_mass(robot, link) for link in rebalance)
    scale = dict(factors)
    if rebalance:
        g = 1.0 - dm / m_reb if m_reb > 0 else -np.inf
        if not g > 0:
            raise ParameterError(
                f"the scaled links gain {dm:.4g} kg but the rebalance links {list(rebalance)} "
                f"have only {m_reb:.4g} kg"
            )
        scale.update({link: g for link in rebalance})

    models = []
    base_inertia = pin.Inertia(robot.base_inertia)
    for which, src in (("fixed", robot.model), ("freeflyer", robot.freeflyer_model)):
        m = pin.Model(src)
        for link, f in scale.items():
            jid, placement = _body_slot(m, link)
            own = placement.act(urdf_link_inertia(robot.urdf_path, link))
            pi = m.inertias[jid].toDynamicParameters() + (f - 1.0) * own.toDynamicParameters()
            m.inertias[jid] = pin.Inertia.FromDynamicParameters(pi)
            if which == "fixed" and jid == 0:
                # the fixed-base wrench reads the root link from RobotModel.base_inertia
                bp = base_inertia.toDynamicParameters() + (f - 1.0) * own.toDynamicParameters()
                base_inertia = pin.Inertia.FromDynamicParameters(bp)
        models.append(m)
    return dataclasses.replace(robot, model=models[0], freeflyer_model=models[1],
                               base_inertia=base_inertia)


def link_mass_corners(*, links: Sequence[str] = UNCERTAIN_LINKS,
                      spread: float = LINK_MASS_SPREAD) -> pd.DataFrame:
    """The nominal case and every corner of the box of mass factors 1 +/- spread.

    Parameters
    ----------
    links : sequence of str
        Uncertain links.
    spread : float
        Relative spread, in [0, 1).

    Returns
    -------
    DataFrame
        Columns ``case`` (``"nominal"`` or e.g. ``"+--"``, one sign per link) and one
        factor column per link (-); 1 + 2^len(links) rows, nominal first.
    """
    if not 0 <= spread < 1:
        raise ParameterError(f"spread must be in [0, 1), got {spread}")
    links = tuple(links)
    if not links:
        raise ParameterError("links must name at least one link")
    rows = [{"case": "nominal", **{k: 1.0 for k in links}}]
    for signs in itertools.product((1, -1), repeat=len(links)):
        rows.append({"case": "".join("+" if s > 0 else "-" for s in signs),
                     **{k: 1.0 + s * spread for k, s in zip(links, signs, strict=True)}})
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class LegLoadBand:
    """Leg loads of the nominal robot and their band over the link-mass cases.

    Because every leg force is affine in the mass factors (see
    :func:`perturb_link_masses`), its extremes over the box 1 +/- spread are at corners:
    the band over the corners is the band over the whole box.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time, s.
    nominal : loads.legloads.LegLoads
        Leg loads of the unperturbed robot.
    leg_min, leg_max : ndarray, shape (N, 4)
        Smallest and largest total leg force W_i + F_i over the cases, N (compression +).
    cases : DataFrame
        One row per case: ``case``, the factor of each uncertain link and of the rebalance
        links (``rebalance_factor``), ``total_mass_kg``, ``W1..W4`` (N, static),
        ``peak_leg1..4`` (N, max_t of W_i + F_i) and ``peak_abs_F1..4`` (N, max_t |F_i|).
    links : tuple of str
        Uncertain links.
    spread : float
        Relative spread, -.
    """

    t: np.ndarray
    nominal: "LegLoads"
    leg_min: np.ndarray
    leg_max: np.ndarray
    cases: pd.DataFrame
    links: tuple
    spread: float
    meta: dict = field(default_factory=dict, compare=False)

    @property
    def width(self) -> np.ndarray:
        """leg_max - leg_min, N, shape (N, 4)."""
        return self.leg_max - self.leg_min

    def summary(self) -> pd.DataFrame:
        """Per leg: nominal, smallest and largest peak force over the cases (N)."""
        rows = []
        for i in range(1, 5):
            peaks = self.cases[f"peak_leg{i}"]
            rows.append({"leg": i, "W_nominal_N": float(self.nominal.W[i - 1]),
                         "W_min_N": float(self.cases[f"W{i}"].min()),
                         "W_max_N": float(self.cases[f"W{i}"].max()),
                         "peak_nominal_N": float(self.nominal.leg[:, i - 1].max()),
                         "peak_min_N": float(peaks.min()), "peak_max_N": float(peaks.max())})
        return pd.DataFrame(rows)


def leg_load_band(robot: "RobotModel", trajectory: "Trajectory", *,
                  links: Sequence[str] = UNCERTAIN_LINKS, spread: float = LINK_MASS_SPREAD,
                  rebalance: Sequence[str] = REBALANCE_LINKS,
                  platform: "Platform | None" = None, payload: "Payload | None" = None
                  ) -> LegLoadBand:
    """Leg loads over a trajectory for every corner of the link-mass box.

    Parameters
    ----------
    robot : RobotModel
        Bare robot (no payload attached).
    trajectory : Trajectory
        Joint trajectory (rad, rad/s, rad/s^2), optional ``payload_kg`` (kg).
    links, spread, rebalance
        See :func:`link_mass_corners` and :func:`perturb_link_masses`.
    platform : Platform, optional
        Default ``loads.platform.default_platform()``.
    payload : Payload, optional
        As in ``loads.legloads.leg_loads_from_trajectory``.

    Returns
    -------
    LegLoadBand
    """
    from loads.legloads import leg_loads_from_trajectory

    corners = link_mass_corners(links=links, spread=spread)
    rows, lo, hi, nominal = [], None, None, None
    for _, case in corners.iterrows():
        factors = {k: float(case[k]) for k in links}
        r = perturb_link_masses(robot, factors=factors, rebalance=rebalance)
        legs = leg_loads_from_trajectory(r, trajectory, platform=platform, payload=payload)
        total = legs.leg
        lo = total.copy() if lo is None else np.minimum(lo, total)
        hi = total.copy() if hi is None else np.maximum(hi, total)
        if nominal is None:
            nominal = legs
        dm = sum((f - 1.0) * _link_mass(robot, k) for k, f in factors.items())
        m_reb = sum(_link_mass(robot, k) for k in rebalance)
        row = {"case": case["case"], **factors,
               "rebalance_factor": 1.0 - dm / m_reb if rebalance else 1.0,
               "total_mass_kg": r.total_mass}
        row.update({f"W{i + 1}": float(legs.W[i]) for i in range(4)})
        row.update({f"peak_leg{i + 1}": float(total[:, i].max()) for i in range(4)})
        row.update({f"peak_abs_F{i + 1}": float(np.abs(legs.F[:, i]).max()) for i in range(4)})
        rows.append(row)
    return LegLoadBand(t=np.asarray(trajectory.t, dtype=float), nominal=nominal, leg_min=lo,
                       leg_max=hi, cases=pd.DataFrame(rows), links=tuple(links),
                       spread=float(spread),
                       meta={"rebalance": list(rebalance), "robot": robot.describe()})


# --------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------

_LEG_NAMES = {1: "left front", 2: "right front", 3: "left rear", 4: "right rear"}


def _thin(t: np.ndarray, *series: np.ndarray) -> np.ndarray:
    """Sample indices keeping the envelope of every series (long cycles plot fast)."""
    from rbs_hsd.plotting.figures import envelope_indices

    keep = np.unique(np.concatenate([envelope_indices(np.asarray(s)) for s in series]))
    return keep


def band_figure(band: LegLoadBand, *, title: str | None = None,
                figsize: tuple[float, float] = (10.0, 6.5)) -> "Figure":
    """The four leg forces of the nominal robot with the link-mass band.

    Parameters
    ----------
    band : LegLoadBand
    title : str, optional
    figsize : (float, float)
        Inches.

    Returns
    -------
    matplotlib.figure.Figure
        2 x 2 grid laid out as the legs stand (front row 1, 2; rear row 3, 4): nominal
        W_i + F_i (kN, line) and the band min..max over the cases (kN, shaded).
    """
    from rbs_hsd.plotting.figures import NotebookFigure

    fig = NotebookFigure(figsize=figsize, layout="constrained")
    axes = fig.subplots(2, 2, sharex=True, sharey=True, squeeze=False)
    t = band.t
    for i in range(1, 5):
        ax = axes[(i - 1) // 2, (i - 1) % 2]
        nom, lo, hi = (a[:, i - 1] for a in (band.nominal.leg, band.leg_min, band.leg_max))
        k = _thin(t, nom, lo, hi)
        ax.fill_between(t[k], lo[k] * 1e-3, hi[k] * 1e-3, color="tab:orange", alpha=0.35,
                        lw=0, label=f"band, {', '.join(band.links)} x (1 ± {band.spread:g})")
        ax.plot(t[k], nom[k] * 1e-3, lw=0.9, color="tab:blue", label="nominal masses")
        ax.set_title(f"leg {i} ({_LEG_NAMES[i]})", fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="best")
    for ax in axes[:, 0]:
        ax.set_ylabel("cylinder force [kN]\n(compression +)")
    for ax in axes[-1, :]:
        ax.set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    return fig


#: Quantities :func:`runs_figure` can draw: (label, SI -> display factor).
RUN_QUANTITIES = {
    "y": ("y − y(0) [mm]", 1e3),
    "v": ("dy/dt [mm/s]", 1e3),
    "pA": ("p_A [MPa]", 1e-6),
    "pB": ("p_B [MPa]", 1e-6),
    "pL": ("p_L = p_A − (A_B/A_A) p_B [MPa]", 1e-6),
    "F": ("shock force F [kN]", 1e-3),
}


def runs_figure(runs: Mapping[str, object], *, quantities: Sequence[str] = ("y", "v", "pL", "pA"),
                title: str | None = None, figsize: tuple[float, float] | None = None
                ) -> "Figure":
    """Several hydraulic runs overlaid, one axis per quantity.

    Parameters
    ----------
    runs : mapping of str to SimResult
        Label -> ``hydraulics.simulate.SimResult`` (or anything with ``to_dataframe()``
        giving the columns t, y, v, pA, pB, pL, F in SI).
    quantities : sequence of str
        Keys of :data:`RUN_QUANTITIES`; y is drawn relative to its first sample.
    title : str, optional
    figsize : (float, float), optional
        Inches (default 9 wide, 2.3 per axis).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from rbs_hsd.plotting.figures import NotebookFigure

    bad = [q for q in quantities if q not in RUN_QUANTITIES]
    if bad or not quantities:
        raise ParameterError(f"quantities {bad or '[]'}: choose from {list(RUN_QUANTITIES)}")
    if not runs:
        raise ParameterError("runs is empty")
    fig = NotebookFigure(figsize=figsize or (9.0, 2.3 * len(quantities) + 0.6),
                         layout="constrained")
    axes = fig.subplots(len(quantities), 1, sharex=True, squeeze=False)[:, 0]
    for label, run in runs.items():
        df = run.to_dataframe()
        t = df["t"].to_numpy(float)
        for ax, q in zip(axes, quantities, strict=True):
            v = df[q].to_numpy(float)
            if q == "y":
                v = v - v[0]
            k = _thin(t, v)
            ax.plot(t[k], v[k] * RUN_QUANTITIES[q][1], lw=1.0, label=label)
    for ax, q in zip(axes, quantities, strict=True):
        ax.set_ylabel(RUN_QUANTITIES[q][0], fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    return fig


def summary_for_display(summary: pd.DataFrame) -> pd.DataFrame:
    """A study summary (``hydraulics.studies`` columns, SI) in display units.

    Parameters
    ----------
    summary : DataFrame
        Columns run, p_set, peak_pA, min_pA, min_pB (Pa gauge), delta_p (-), settling_s (s),
        energy_J (J); other columns are kept as they are.

    Returns
    -------
    DataFrame
        The same rows with the pressures in MPa (``*_MPa``), delta_p in percent
        (``delta_p_%``), settling in s and energy in J; indexed by ``run``.
    """
    out = summary.copy()
    for col in ("p_set", "peak_pA", "min_pA", "min_pB"):
        if col in out:
            out[f"{col}_MPa"] = out.pop(col) * 1e-6
    if "delta_p" in out:
        out["delta_p_%"] = out.pop("delta_p") * 100.0
    order = [c for c in ("run", "p_set_MPa", "peak_pA_MPa", "delta_p_%", "settling_s", "min_pA_MPa",
                         "min_pB_MPa", "energy_J") if c in out]
    out = out[order + [c for c in out.columns if c not in order]]
    return out.set_index("run") if "run" in out else out


__all__ = [
    "UNCERTAIN_LINKS", "LINK_MASS_SPREAD", "REBALANCE_LINKS", "RUN_QUANTITIES",
    "urdf_link_inertia", "perturb_link_masses", "link_mass_corners", "LegLoadBand",
    "leg_load_band", "band_figure", "runs_figure", "summary_for_display",
]
