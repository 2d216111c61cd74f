"""Link-mass uncertainty of the IRB-4600-like robot: perturbed robots at a fixed total.

No physically valid per-link masses of the IRB 4600 are published (docs/robot.md), so
studies report the leg loads as a band over the masses of link_2..link_4 varied by
+/- 30 % with the total kept at the data-sheet mass: :func:`perturb_link_masses`,
:func:`link_mass_corners`. SI units (kg, m, kg m^2).
"""

from __future__ import annotations

import dataclasses
import itertools
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
import pinocchio as pin

from rbs_base.errors import ModelError, ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from robot.model import RobotModel

#: Links whose masses are uncertain (docs/robot.md: +-30 % on link_2..link_4 at a
#: fixed total).
UNCERTAIN_LINKS = ("link_2", "link_3", "link_4")
#: Relative spread of the uncertain masses, - (docs/robot.md).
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


def link_mass(robot: RobotModel, link: str) -> float:
    return float(urdf_link_inertia(robot.urdf_path, link).mass)


def perturb_link_masses(robot: RobotModel, *, factors: Mapping[str, float],
                        rebalance: Sequence[str] = REBALANCE_LINKS) -> RobotModel:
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
    dm = sum((f - 1.0) * link_mass(robot, link) for link, f in factors.items())
    m_reb = sum(link_mass(robot, link) for link in rebalance)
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


__all__ = [
    "LINK_MASS_SPREAD",
    "REBALANCE_LINKS",
    "UNCERTAIN_LINKS",
    "link_mass",
    "link_mass_corners",
    "perturb_link_masses",
    "urdf_link_inertia",
]
