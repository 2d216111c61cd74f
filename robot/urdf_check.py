"""Validation of a URDF before it becomes a Pinocchio model.

Pinocchio builds a model from nearly anything, including links with negative mass or
physically impossible inertia, and a moving link with no mass anywhere below it makes the
joint-space mass matrix singular. These checks catch such files with an error that names
the file and the link. Zero-mass links that hang on fixed joints (``tool0``, ``flange``,
``world``) are normal and accepted.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from rbs_base.errors import ModelError

#: Relative tolerance of the inertia checks: URDF inertias are often written with three
#: decimals, so exact eigenvalue and triangle tests would reject valid files.
INERTIA_RTOL = 1e-6


def check_inertia(*, mass: float, inertia: np.ndarray, where: str) -> None:
    """Check one link's mass and rotational inertia (at its COM).

    Parameters
    ----------
    mass : float
        Link mass, kg; must be >= 0.
    inertia : ndarray, shape (3, 3)
        Rotational inertia at the COM, kg m^2; must be symmetric positive semidefinite
        with principal moments obeying the triangle inequality I1 + I2 >= I3.
    where : str
        Names the file and link in the error message.

    Raises
    ------
    ModelError
        If any condition fails.
    """
    if not np.isfinite(mass):
        raise ModelError(f"{where}: mass is not finite ({mass})")
    if mass < 0:
        raise ModelError(f"{where}: negative mass {mass} kg")
    inertia = np.asarray(inertia, dtype=float)
    if not np.isfinite(inertia).all():
        raise ModelError(f"{where}: inertia is not finite")
    scale = max(float(np.abs(inertia).max()), 1e-300)
    if np.abs(inertia - inertia.T).max() > INERTIA_RTOL * scale:
        raise ModelError(f"{where}: inertia tensor is not symmetric")
    eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
    if eig[0] < -INERTIA_RTOL * scale:
        raise ModelError(
            f"{where}: inertia is not positive semidefinite (principal moments "
            f"{np.array2string(eig, precision=4)} kg m^2)"
        )
    if eig[0] + eig[1] < eig[2] - INERTIA_RTOL * scale:
        raise ModelError(
            f"{where}: inertia violates the triangle inequality I1 + I2 >= I3 (principal "
            f"moments {np.array2string(eig, precision=4)} kg m^2)"
        )
    if mass == 0 and scale > 1e-300 and np.abs(inertia).max() > 0:
        raise ModelError(f"{where}: zero mass but non-zero inertia")


def check_urdf(path: str | Path) -> None:
    """Validate a URDF file.

    Checks, in order: the XML parses; yourdfpy parses it as a URDF; every link has a
    non-negative mass and a valid inertia (:func:`check_inertia`); every link moved by a
    non-fixed joint carries mass somewhere in its subtree.

    Parameters
    ----------
    path : str or Path
        The URDF file.

    Raises
    ------
    InputFileError
        If the file does not exist.
    ModelError
        Naming the file and the offending link or joint.
    """
    import yourdfpy

    from rbs_base.errors import InputFileError

    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: URDF file not found")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{path}: URDF does not parse as XML ({exc})") from exc
    if root.tag != "robot":
        raise ModelError(f"{path}: not a URDF (root element <{root.tag}>, expected <robot>)")
    try:
        urdf = yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as exc:  # yourdfpy raises many types on malformed content
        raise ModelError(f"{path}: URDF does not parse ({type(exc).__name__}: {exc})") from exc
    robot = urdf.robot
    if not robot.links:
        raise ModelError(f"{path}: URDF has no links")

    mass: dict[str, float] = {}
    for link in robot.links:
        m = 0.0
        if link.inertial is not None:
            m = float(link.inertial.mass if link.inertial.mass is not None else 0.0)
            inertia = link.inertial.inertia
            if inertia is None:
                inertia = np.zeros((3, 3))
            check_inertia(mass=m, inertia=inertia, where=f"{path}: link '{link.name}'")
        mass[link.name] = m

    children: dict[str, list[str]] = {}
    for j in robot.joints:
        if j.parent not in mass or j.child not in mass:
            raise ModelError(
                f"{path}: joint '{j.name}' connects unknown link(s) '{j.parent}' -> '{j.child}'"
            )
        children.setdefault(j.parent, []).append(j.child)

    def subtree_mass(link: str, seen: set[str]) -> float:
        if link in seen:
            raise ModelError(f"{path}: kinematic loop at link '{link}'")
        seen.add(link)
        return mass[link] + sum(subtree_mass(c, seen) for c in children.get(link, []))

    for j in robot.joints:
        if j.type == "fixed":
            continue
        if subtree_mass(j.child, set()) <= 0:
            raise ModelError(
                f"{path}: link '{j.child}' is moved by {j.type} joint '{j.name}' but has no "
                "mass in its subtree (the joint's inertia would be zero)"
            )
