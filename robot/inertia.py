"""The whole robot's rigid-body inertia at each configuration of a trajectory.

For a base that moves (the platform under the robot), the wrench the robot needs from its
base is the fixed-base RNEA's plus the robot's composite inertia times the base's own
spatial acceleration (plus velocity-product terms of the base's rates). This module gives
that composite inertia: the base link, every moving link and the payload held at each
sample, as mass, centre of mass and rotational inertia about the centre of mass, in the
root frame at its origin (the platform's axes for the upright robot on it).

Vectorised over samples: one pass over the joints with (3, 3, N) rotations, as
:mod:`robot.batch_rnea` does for the wrench; ``tests/test_robot_inertia.py`` checks it
against Pinocchio's own ``oMi[j].act(inertias[j])`` sums.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot.batch_rnea import _joints, _rot_const, _rot_vec
from robot.model import RobotModel
from robot.payload import Payload, attach_payload


@dataclass(frozen=True, eq=False)
class RobotInertia:
    """The robot's composite rigid-body inertia per sample (root frame, SI).

    Attributes
    ----------
    mass : ndarray (N,)
        kg (the base link, the arm, the payload held).
    com : ndarray (N, 3)
        Centre of mass, m.
    inertia : ndarray (N, 3, 3)
        Rotational inertia about the centre of mass, root axes, kg m^2.
    """

    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray

    def spatial(self, k: int) -> np.ndarray:
        """Sample k's 6 x 6 spatial inertia about the root origin, [linear; angular]
        (Pinocchio's ``Inertia.matrix()`` layout), kg, kg m, kg m^2."""
        m, c, Ic = float(self.mass[k]), self.com[k], self.inertia[k]
        cx = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
        return np.block([[m * np.eye(3), -m * cx], [m * cx, Ic - m * cx @ cx]])


def _arm_sums(model, q: np.ndarray):
    """(mass, first moment (3, N), inertia about the root origin (3, 3, N)) of the moving
    links of a fixed-base model at the configurations q (nv, N)."""
    n = q.shape[1]
    state = {0: (np.eye(3)[:, :, None], np.zeros((3, 1)))}
    mass, first, I_o = 0.0, np.zeros((3, n)), np.zeros((3, 3, n))
    for i, jt in enumerate(_joints(model), start=1):
        r_p, o_p = state[jt.parent]
        rb = _rot_const(r_p, jt.rot)
        o = o_p + _rot_vec(r_p, jt.trans)
        qi = q[jt.idx_v]
        if jt.revolute:
            c, s = np.cos(qi), np.sin(qi)
            r = np.empty((3, 3, n))
            np.add(rb[:, 0] * c, rb[:, 1] * s, out=r[:, 0])
            np.subtract(rb[:, 1] * c, rb[:, 0] * s, out=r[:, 1])
            r[:, 2] = rb[:, 2]
        else:
            r = np.broadcast_to(rb, (3, 3, n)).copy()
            o = o + rb[:, 2] * qi
        state[i] = (r, o)
        if jt.mass > 0.0 or np.any(jt.inertia):
            com = o + _rot_vec(r, jt.com)
            rot_I = np.einsum("ikn,kl,jln->ijn", r, jt.inertia, r, optimize=True)
            cc = np.einsum("in,jn->ijn", com, com)
            I_o += rot_I + jt.mass * (np.einsum("in,in->n", com, com) * np.eye(3)[:, :, None]
                                      - cc)
            mass += jt.mass
            first += jt.mass * com
    return mass, first, I_o


def robot_inertia(robot: RobotModel, q, *, payload_kg=None,
                  payload: Payload | None = None) -> RobotInertia:
    """The robot's composite inertia at each configuration (module docstring).

    Parameters
    ----------
    robot : RobotModel
    q : array_like (N, n)
        Joint positions, rad.
    payload_kg : array_like (N,), optional
        Payload held at each sample, kg (the trajectory's; 0: none), with the shape of
        ``payload`` (default the brick), as :func:`robot.wrench.base_wrench` attaches it.
    payload : Payload, optional
        Held over the whole trajectory when ``payload_kg`` is None.

    Returns
    -------
    RobotInertia
    """
    from robot.kinematics import _joint_array

    q = _joint_array(robot, q)
    n = q.shape[0]
    shape = payload if payload is not None else Payload.brick()
    if payload_kg is None:
        groups = [(robot if payload is None else attach_payload(robot, payload),
                   np.arange(n))]
    else:
        pk = np.asarray(payload_kg, dtype=float)
        masses, inverse = np.unique(pk, return_inverse=True)
        groups = [(robot if m == 0 else attach_payload(robot, shape.with_mass(float(m))),
                   np.flatnonzero(inverse == k)) for k, m in enumerate(masses)]
    base = robot.base_inertia
    m_b, c_b = float(base.mass), np.asarray(base.lever, dtype=float)
    Ib_o = np.asarray(base.inertia, dtype=float) + m_b * (c_b @ c_b * np.eye(3)
                                                        - np.outer(c_b, c_b))
    mass, com, inertia = np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
    for r, idx in groups:
        m_a, h_a, I_a = _arm_sums(r.model, np.ascontiguousarray(q[idx].T))
        m = m_a + m_b
        h = h_a + (m_b * c_b)[:, None]
        c = (h / m).T                                          # (k, 3)
        I_o = np.moveaxis(I_a, -1, 0) + Ib_o                   # about the root origin
        mass[idx] = m
        com[idx] = c
        inertia[idx] = I_o - m * (np.einsum("ki,ki->k", c, c)[:, None, None] * np.eye(3)
                                  - np.einsum("ki,kj->kij", c, c))
    return RobotInertia(mass=mass, com=com, inertia=inertia)


__all__ = ["RobotInertia", "robot_inertia"]
