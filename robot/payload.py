"""Payloads held at the tool frame (a brick, or the rated load minus the gripper).

A payload is a rigid body: mass, centre of mass in the tool frame and rotational inertia
about that COM, axes of the tool frame. Attaching it adds its inertia to the joint that
carries the tool frame (Pinocchio's ``Model.appendBodyToJoint``) in a copy of the model.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from rbs_base.errors import LimitError, ModelError, ParameterError
from robot.model import RobotModel
from robot.urdf_check import check_inertia

#: [ASSUMPTION] Default brick: a solid clay brick 250 x 120 x 65 mm (the common European
#: format), 3.5 kg (density about 1800 kg/m^3), held with its COM at the TCP ("tool"
#: frame), long side along tool x, 65 mm side along tool z.
BRICK_SIZE = (0.250, 0.120, 0.065)
BRICK_MASS = 3.5
#: [ABB] Rated handling capacity of the IRB 4600-40/2.55 (gripper + load), kg.
IRB4600_RATED_CAPACITY = 40.0


@dataclass(frozen=True, eq=False)
class Payload:
    """A rigid payload in the tool frame.

    Attributes
    ----------
    mass : float
        kg, >= 0.
    com : ndarray, shape (3,)
        Centre of mass in the tool frame, m.
    inertia : ndarray, shape (3, 3)
        Rotational inertia about the COM, tool-frame axes, kg m^2.
    name : str
        What it is (for sidecars).
    """

    mass: float
    com: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((3, 3)))
    name: str = "payload"

    def __post_init__(self) -> None:
        com = np.array(self.com, dtype=float).reshape(-1)
        inertia = np.array(self.inertia, dtype=float)
        if com.shape != (3,):
            raise ParameterError(f"Payload '{self.name}': com must have 3 entries, got {com.shape}")
        if inertia.shape != (3, 3):
            raise ParameterError(
                f"Payload '{self.name}': inertia must be 3 x 3, got {inertia.shape}"
            )
        if not np.isfinite(com).all():
            raise ParameterError(f"Payload '{self.name}': com is not finite")
        try:
            check_inertia(mass=float(self.mass), inertia=inertia, where=f"Payload '{self.name}'")
        except ModelError as exc:
            raise ParameterError(str(exc)) from exc
        com.setflags(write=False)
        inertia.setflags(write=False)
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertia", inertia)

    @classmethod
    def box(cls, mass: float, size=BRICK_SIZE, com=(0.0, 0.0, 0.0), name: str = "box"
            ) -> Payload:
        """A solid homogeneous box.

        Parameters
        ----------
        mass : float
            kg.
        size : (lx, ly, lz)
            Edge lengths along the tool-frame axes, m.
        com : (3,)
            Box centre in the tool frame, m (default: at the TCP).
        name : str
            Payload name (used in messages and sidecars).

        Returns
        -------
        Payload
            Inertia about the box centre m/12 diag(ly^2 + lz^2, lx^2 + lz^2, lx^2 + ly^2),
            kg m^2.

        Raises
        ------
        ParameterError
            A negative edge length, or a mass/COM the Payload refuses.
        """
        lx, ly, lz = (float(v) for v in size)
        if min(lx, ly, lz) < 0:
            raise ParameterError(f"Payload.box: negative size {size}")
        inertia = mass / 12.0 * np.diag([ly**2 + lz**2, lx**2 + lz**2, lx**2 + ly**2])
        return cls(mass=mass, com=np.asarray(com, dtype=float), inertia=inertia, name=name)

    @classmethod
    def brick(cls, mass: float = BRICK_MASS, size=BRICK_SIZE, com=(0.0, 0.0, 0.0)
              ) -> Payload:
        """The default brick (:data:`BRICK_SIZE`, :data:`BRICK_MASS`; an assumption).

        Parameters
        ----------
        mass : float
            kg.
        size : (lx, ly, lz)
            Edge lengths along the tool-frame axes, m.
        com : (3,)
            Brick centre in the tool frame, m (default: at the TCP).

        Returns
        -------
        Payload
            A solid homogeneous box named ``"brick"``.
        """
        return cls.box(mass, size=size, com=com, name="brick")

    @classmethod
    def point(cls, mass: float, com=(0.0, 0.0, 0.0)) -> Payload:
        """A point mass (zero inertia about its centre).

        Parameters
        ----------
        mass : float
            kg.
        com : (3,)
            Position in the tool frame, m (default: at the TCP).

        Returns
        -------
        Payload
        """
        return cls(mass=mass, com=np.asarray(com, dtype=float), name="point mass")

    def with_mass(self, mass: float) -> Payload:
        """The same shape and COM with another mass (inertia scales with the mass, as for
        a change of density)."""
        if self.mass > 0:
            inertia = self.inertia * (mass / self.mass)
        else:
            inertia = np.zeros((3, 3))
        return Payload(mass=mass, com=self.com, inertia=inertia, name=self.name)

    def to_inertia(self) -> pin.Inertia:
        """As a ``pinocchio.Inertia`` in the tool frame."""
        return pin.Inertia(self.mass, self.com.copy(), self.inertia.copy())

    def describe(self) -> dict:
        """Plain-dict form for JSON sidecars."""
        return {"name": self.name, "mass_kg": self.mass, "com_m": self.com.tolist(),
                "inertia_kg_m2": self.inertia.tolist()}


def _gripper_mass(robot: RobotModel) -> float:
    # Mass welded beyond tool0 (the gripper) in the URDF, from the file itself.
    root = ET.parse(robot.urdf_path).getroot()
    children: dict[str, list[str]] = {}
    for j in root.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j.find("child").get("link"))
    mass = {}
    for link in root.findall("link"):
        m = link.find("inertial/mass")
        mass[link.get("name")] = float(m.get("value")) if m is not None else 0.0
    stack, total = list(children.get("tool0", [])), 0.0
    while stack:
        n = stack.pop()
        total += mass.get(n, 0.0)
        stack.extend(children.get(n, []))
    return total


def payload_capacity(robot: RobotModel) -> float:
    """Largest payload mass the robot may carry, kg.

    For the IRB-4600 (robot name starting with ``irb4600``): the rated 40 kg handling
    capacity [ABB] minus the gripper welded beyond ``tool0`` in the URDF (15 kg in the
    embedded file, so 25 kg). Other robots: unlimited (``inf``; no published data here).
    """
    if robot.name.lower().startswith("irb4600"):
        return IRB4600_RATED_CAPACITY - _gripper_mass(robot)
    return float("inf")


def _transform(model: pin.Model, frame: str, payload: Payload) -> tuple[int, pin.Inertia]:
    f = model.frames[model.getFrameId(frame)]
    return int(f.parentJoint), f.placement.act(payload.to_inertia())


def attach_payload(robot: RobotModel, payload: Payload, *, check_capacity: bool = True
                   ) -> RobotModel:
    """A new robot model holding ``payload`` at its tool frame.

    Parameters
    ----------
    robot : RobotModel
        Must not already hold a payload (detach it first).
    payload : Payload
        In the tool frame.
    check_capacity : bool
        Refuse payloads above :func:`payload_capacity`.

    Returns
    -------
    RobotModel
        Copies of the fixed-base and free-flyer models with the payload's inertia added
        to the joint that carries the tool frame; ``robot`` is unchanged.

    Raises
    ------
    LimitError
        If gripper + payload exceed the rated capacity.
    ModelError
        If the robot already holds a payload.
    """
    if robot.payload is not None:
        raise ModelError(
            f"robot '{robot.name}' already holds payload '{robot.payload.name}' "
            f"({robot.payload.mass} kg); detach it first"
        )
    cap = payload_capacity(robot)
    if check_capacity and payload.mass > cap + 1e-12:
        raise LimitError(
            f"payload {payload.mass:g} kg exceeds the capacity of robot '{robot.name}': "
            f"{cap:g} kg (rated {IRB4600_RATED_CAPACITY:g} kg minus the gripper)"
        )
    models = []
    for m in (robot.model, robot.freeflyer_model):
        m = pin.Model(m)
        jid, _ = _transform(m, robot.tool_frame, payload)
        frame = m.frames[m.getFrameId(robot.tool_frame)]
        m.appendBodyToJoint(jid, payload.to_inertia(), frame.placement)
        models.append(m)
    return dataclasses.replace(robot, model=models[0], freeflyer_model=models[1],
                               payload=payload)


def detach_payload(robot: RobotModel) -> RobotModel:
    """A new robot model without its payload (``robot`` itself is unchanged).

    The payload's inertia is removed through Pinocchio's dynamic parameters (mass, first
    and second moments), which add linearly, so detach(attach(r, p)) equals r to rounding.
    """
    if robot.payload is None:
        return robot
    models = []
    for m in (robot.model, robot.freeflyer_model):
        m = pin.Model(m)
        jid, y = _transform(m, robot.tool_frame, robot.payload)
        pi = m.inertias[jid].toDynamicParameters() - y.toDynamicParameters()
        m.inertias[jid] = pin.Inertia.FromDynamicParameters(pi)
        models.append(m)
    return dataclasses.replace(robot, model=models[0], freeflyer_model=models[1], payload=None)


#: Short alias: "attach and detach a load".
detach = detach_payload
