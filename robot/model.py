"""Robot models: load a URDF into Pinocchio and keep what the load computations need.

:func:`load_robot` takes the embedded IRB-4600-like robot (``"irb4600"``, shipped as
package data in ``urdf/``), a path to any URDF, or the name of an example-robot-data robot
(``"ur10"``, ``"panda"``, ...) found in that distribution's installed files. Meshes are
never loaded: only kinematics and inertias matter here.

A fixed-base Pinocchio model puts the inertia of the URDF root link (and of everything
welded to it) in ``model.inertias[0]`` ("universe"), where RNEA never sees it and
``pin.computeTotalMass`` does not count it; :class:`RobotModel` keeps it as
``base_inertia`` and counts it in :attr:`RobotModel.total_mass`.
"""

from __future__ import annotations

import importlib.metadata
import importlib.resources
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from rbs_base.constants import GRAVITY
from rbs_base.errors import InputFileError, ModelError
from robot.limits import IRB4600_ACCELERATION, JointLimits, default_acceleration
from robot.urdf_check import check_urdf

if TYPE_CHECKING:  # pragma: no cover
    from robot.payload import Payload

#: Name of the embedded robot and its file in the ``urdf`` package.
EMBEDDED = {"irb4600": "irb4600.urdf"}
#: Default tool frame of the embedded IRB-4600: the TCP 0.16 m along tool0 z.
IRB4600_TOOL_FRAME = "tool"
#: Speed limits at or above this (rad/s) mean "none given" (Pinocchio fills the maximum
#: double when the URDF has no velocity).
_NO_LIMIT = 1e300


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A robot ready for dynamics.

    Attributes
    ----------
    model : pinocchio.Model
        Fixed-base model (the URDF root link welded to "universe").
    freeflyer_model : pinocchio.Model
        The same robot on a ``JointModelFreeFlyer`` root (its joint 1 is the root link).
    name : str
        Robot name (URDF ``<robot name>``).
    source : str
        Where it came from: ``"irb4600"`` (embedded), an example-robot-data name, or the
        URDF path.
    urdf_path : str
        The URDF file that was loaded.
    tool_frame : str
        Frame where payloads attach.
    base_link : str
        The URDF root link; base wrenches are expressed in its frame at its origin.
    base_inertia : pinocchio.Inertia
        Inertia of the root link and everything welded to it, in the root frame.
    limits : JointLimits
        Joint position, speed and acceleration limits.
    payload : Payload or None
        The payload attached with :func:`robot.payload.attach_payload`, if any.
    """

    model: pin.Model
    freeflyer_model: pin.Model
    name: str
    source: str
    urdf_path: str
    tool_frame: str
    base_link: str
    base_inertia: pin.Inertia
    limits: JointLimits
    payload: Payload | None = None

    @property
    def n_joints(self) -> int:
        """Number of joint coordinates (nq of the fixed-base model)."""
        return int(self.model.nq)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in coordinate order."""
        return tuple(self.model.names[1:])

    @property
    def tool_frame_id(self) -> int:
        """Pinocchio frame index of :attr:`tool_frame` in :attr:`model`."""
        return int(self.model.getFrameId(self.tool_frame))

    @property
    def moving_mass(self) -> float:
        """Mass moved by the joints (everything but the base), kg, payload included."""
        return float(pin.computeTotalMass(self.model))

    @property
    def total_mass(self) -> float:
        """Mass of the whole robot including the base link and any attached payload, kg."""
        return self.moving_mass + float(self.base_inertia.mass)

    @property
    def payload_mass(self) -> float:
        """Mass of the attached payload, kg (0 when none)."""
        return 0.0 if self.payload is None else float(self.payload.mass)

    def create_data(self) -> pin.Data:
        """A fresh ``pinocchio.Data`` for :attr:`model` (Pinocchio's model/data idiom)."""
        return self.model.createData()

    def describe(self) -> dict:
        """Plain-dict description for JSON sidecars."""
        return {
            "name": self.name,
            "source": self.source,
            "urdf": self.urdf_path,
            "tool_frame": self.tool_frame,
            "base_link": self.base_link,
            "total_mass_kg": self.total_mass,
            "payload_kg": self.payload_mass,
            "n_joints": self.n_joints,
            "joint_names": list(self.joint_names),
        }


def erd_robots_dir() -> Path | None:
    """The ``robots`` folder of the installed example-robot-data distribution, or None."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or ():
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and "robots" in parts and str(f).endswith(".urdf"):
            i = parts.index("robots")
            return Path(dist.locate_file(Path(*parts[: i + 1])))
    return None


def find_erd_urdf(name: str) -> Path:
    """URDF file of an example-robot-data robot.

    Parameters
    ----------
    name : str
        File stem, with or without the ``_robot`` suffix: ``"ur10"`` finds
        ``ur_description/urdf/ur10_robot.urdf``, ``"panda"`` finds
        ``panda_description/urdf/panda.urdf``.

    Raises
    ------
    ModelError
        If example-robot-data is not installed or has no such robot (the message lists
        the names it has).
    """
    robots = erd_robots_dir()
    if robots is None:
        raise ModelError(f"robot '{name}': example-robot-data is not installed")
    files = sorted(robots.glob("*/*/*.urdf"))
    for stem in (name, f"{name}_robot"):
        hits = [f for f in files if f.stem == stem]
        if hits:
            # Prefer the file in '<name>_description' when several packages have the stem.
            hits.sort(key=lambda f: not f.parts[-3].startswith(name.split("_")[0]))
            return hits[0]
    known = sorted({f.stem.removesuffix("_robot") for f in files})
    raise ModelError(
        f"robot '{name}': not 'irb4600', not an existing URDF path, and not an "
        f"example-robot-data robot (known: {', '.join(known)})"
    )


def _resolve(source: str | Path) -> tuple[Path, str]:
    """(URDF path, source label) for a ``load_robot`` source."""
    s = str(source)
    if s.lower() in EMBEDDED:
        res = importlib.resources.files("urdf") / EMBEDDED[s.lower()]
        with importlib.resources.as_file(res) as p:
            return Path(p), s.lower()
    p = Path(s).expanduser()
    if p.suffix.lower() == ".urdf" or p.exists() or "/" in s or "\\" in s:
        if not p.is_file():
            raise InputFileError(f"{p}: URDF file not found")
        return p.resolve(), str(p.resolve())
    return find_erd_urdf(s), s


def _root_link(path: Path) -> str:
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    links = [e.get("name") for e in root.findall("link")]
    children = {j.find("child").get("link") for j in root.findall("joint")
                if j.find("child") is not None}
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise ModelError(f"{path}: expected one root link, found {roots}")
    return roots[0]


def _default_tool_frame(model: pin.Model) -> str:
    # The last link frame Pinocchio lists: the end of the chain for a serial arm
    # (tool0 for ur10, panda_hand_tcp for panda).
    bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
    return bodies[-1]


def _is_irb4600(model: pin.Model, label: str) -> bool:
    # The embedded file, or a copy of it / a variant loaded by path.
    return label == "irb4600" or (model.name.lower().startswith("irb4600") and model.nq == 6)


def _limits(model: pin.Model, *, is_irb4600: bool, acceleration) -> JointLimits:
    vel = np.array(model.velocityLimit, dtype=float)
    vel = np.where((vel <= 0) | (vel >= _NO_LIMIT), np.inf, vel)
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    lower = np.where(lower <= -_NO_LIMIT, -np.inf, lower)
    upper = np.where(upper >= _NO_LIMIT, np.inf, upper)
    if acceleration is not None:
        acc = np.broadcast_to(np.asarray(acceleration, dtype=float), vel.shape).copy()
        acc_src = "acceleration given by the caller"
    elif is_irb4600:
        acc = np.array(IRB4600_ACCELERATION)
        acc_src = "acceleration: assumption 10 rad/s^2 axes 1-3, 20 rad/s^2 axes 4-6"
    else:
        acc = default_acceleration(vel)
        acc_src = "acceleration: assumption velocity / 0.3 s"
    return JointLimits(
        lower=lower, upper=upper, velocity=vel, acceleration=acc,
        joint_names=tuple(model.names[1:]),
        source=f"position and velocity from the URDF; {acc_src}",
    )


def load_robot(
    source: str | Path = "irb4600", *, tool_frame: str | None = None,
    acceleration_limits=None, gravity: float = GRAVITY,
) -> RobotModel:
    """Load a robot into Pinocchio.

    Parameters
    ----------
    source : str or Path
        ``"irb4600"`` (the embedded IRB-4600-40/2.55-like robot with its 15 kg gripper),
        a path to a URDF file, or an example-robot-data robot name (``"ur10"``,
        ``"panda"``, ...).
    tool_frame : str, optional
        Frame where payloads attach. Default: ``"tool"`` (TCP) for the IRB-4600 (the
        embedded file, or a URDF whose robot name starts with ``irb4600``); otherwise the
        last link frame of the chain as Pinocchio lists it.
    acceleration_limits : float or array_like, optional
        Joint acceleration limits, rad/s^2 (scalar or one per joint). Default: the
        assumptions in :mod:`robot.limits` (10/20 rad/s^2 for the IRB-4600, velocity /
        0.3 s for other robots).
    gravity : float
        Gravitational acceleration, m/s^2, along -z of the root link (Pinocchio's
        default 9.81).

    Returns
    -------
    RobotModel

    Raises
    ------
    InputFileError
        If a URDF path does not exist.
    ModelError
        If the URDF fails :func:`robot.urdf_check.check_urdf`, Pinocchio cannot build it,
        it has joints that are not 1-DoF (continuous, planar, floating), or the tool
        frame is missing.
    """
    path, label = _resolve(source)
    check_urdf(path)
    try:
        model = pin.buildModelFromUrdf(str(path))
        ff = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"{path}: Pinocchio cannot build the model ({exc})") from exc
    if model.njoints < 2:
        raise ModelError(f"{path}: the robot has no moving joints")
    for j in range(1, model.njoints):
        if model.nqs[j] != 1 or model.nvs[j] != 1:
            raise ModelError(
                f"{path}: joint '{model.names[j]}' has {model.nqs[j]} coordinates; only "
                "1-DoF joints (revolute with limits, prismatic) are supported"
            )
    for m in (model, ff):
        m.gravity = pin.Motion(np.array([0.0, 0.0, -gravity, 0.0, 0.0, 0.0]))
    if tool_frame is None:
        irb = _is_irb4600(model, label) and model.existFrame(IRB4600_TOOL_FRAME)
        tool_frame = IRB4600_TOOL_FRAME if irb else _default_tool_frame(model)
    if not model.existFrame(tool_frame):
        raise ModelError(
            f"{path}: tool frame '{tool_frame}' not found (frames: "
            f"{', '.join(f.name for f in model.frames)})"
        )
    return RobotModel(
        model=model, freeflyer_model=ff, name=model.name, source=label,
        urdf_path=str(path), tool_frame=tool_frame, base_link=_root_link(path),
        base_inertia=pin.Inertia(model.inertias[0]),
        limits=_limits(
            model, is_irb4600=_is_irb4600(model, label), acceleration=acceleration_limits
        ),
    )
