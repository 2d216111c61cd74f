"""Fixed-base Newton-Euler over many samples at once (NumPy, no per-sample Python work).

:func:`root_wrench` returns, for every sample, the wrench the fixed base ("universe")
applies through the joints hanging on it (joint 1 of a serial arm) to hold the moving
links on their trajectory, under gravity: the quantity Pinocchio's fixed-base
``pin.rnea`` leaves in ``data.f[1]``, here moved to the root frame at its origin.

It is the forward (kinematic) pass of the recursive Newton-Euler algorithm evaluated
for all samples together, in fixed root coordinates (Featherstone, *Rigid Body Dynamics
Algorithms*, 2008, sections 2.x and 5.3, spatial vectors in base coordinates):

- body i hangs on parent p through a fixed placement and a 1-DoF joint with unit axis
  u (revolute or prismatic); in root coordinates its motion subspace is
  s = (o x u, u) for a revolute joint through the point o, s = (u, 0) for a prismatic one
  (Pinocchio's order: linear, angular);
- v_i = v_p + s dq_i; a_i = a_p + s ddq_i + v_p x (s dq_i) (spatial acceleration), with
  a_0 = -g for gravity, as Pinocchio does;
- each body's Newton-Euler wrench at its centre of mass c: f_i = m_i a_ci with the
  classical COM acceleration a_ci = a_i + alpha_i x c + omega_i x v_ci, and
  n_ci = I_ci alpha_i + omega_i x (I_ci omega_i); about the root origin n_i = c x f_i + n_ci.

The backward pass is not needed for the root: the wrench through the root joints is
the sum of all bodies' wrenches (each body's inertial wrench is passed down unchanged in
root coordinates). Only the model's joint placements, joint axes and body inertias are
read from Pinocchio, so the result is an independent check on ``pin.rnea`` as well as a
fast path (tests compare the two to 1e-9).

Arrays inside are laid out (component, sample), so every operation is a contiguous
vector operation over the samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from rbs_base.errors import ModelError

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


#: Samples per internal block: small enough that the work arrays of a block stay in the
#: CPU caches (measured: 4k-16k samples run fastest, see benchmarks/bench_loads.py).
BLOCK = 8192


@dataclass(frozen=True)
class _Joint:
    """One Pinocchio joint, re-expressed in a body frame B whose z axis is the joint axis.

    With a constant rotation P (P e_z = u, the joint axis in the joint frame J) the joint
    rotation is Rot(u, q) = P Rz(q) P^T, so B = J P moves by Rz(q) (or by q e_z when
    prismatic) relative to its placement. Everything is stored in B coordinates.
    """

    parent: int
    rot: np.ndarray        # (3, 3): B-frame of the parent -> this B-frame at q = 0
    trans: np.ndarray      # (3,): joint origin in the parent's B-frame, m
    revolute: bool
    idx_v: int
    mass: float            # kg
    com: np.ndarray        # (3,): centre of mass in B, m
    inertia: np.ndarray    # (3, 3): rotational inertia about the COM, B axes, kg m^2


def joint_axis(jmodel) -> tuple[np.ndarray, bool]:
    """Unit axis (in the joint frame) and revolute flag of a 1-DoF Pinocchio joint.

    Raises
    ------
    ModelError
        For joint types other than revolute or prismatic (aligned or unaligned).
    """
    name = jmodel.shortname()
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return np.array(_AXES[name[-1]]), True
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return np.array(_AXES[name[-1]]), False
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        u = np.array(jmodel.extract().axis, dtype=float)
        return u / np.linalg.norm(u), name.startswith("JointModelRevolute")
    raise ModelError(f"fixed-base wrench: joint type {name} is not supported (only 1-DoF "
                     "revolute and prismatic joints); use method='freeflyer'")


def _z_to(u: np.ndarray) -> np.ndarray:
    """A rotation P with P e_z = u (u a unit vector)."""
    if u[2] < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    # Rodrigues rotation taking e_z to u about e_z x u
    k = np.array([[0.0, 0.0, u[0]], [0.0, 0.0, u[1]], [-u[0], -u[1], 0.0]])
    return np.eye(3) + k + k @ k / (1.0 + u[2])


def _joints(model: pin.Model) -> list[_Joint]:
    out: list[_Joint] = []
    frames = [np.eye(3)]  # P of each joint (universe: identity)
    for j in range(1, model.njoints):
        if model.nvs[j] != 1:
            raise ModelError(f"fixed-base wrench: joint '{model.names[j]}' has "
                             f"{model.nvs[j]} DoF; only 1-DoF joints are supported")
        axis, revolute = joint_axis(model.joints[j])
        p = _z_to(axis)
        frames.append(p)
        parent = int(model.parents[j])
        pp = frames[parent]
        placement, inertia = model.jointPlacements[j], model.inertias[j]
        out.append(_Joint(
            parent=parent, rot=pp.T @ np.array(placement.rotation) @ p,
            trans=pp.T @ np.array(placement.translation), revolute=revolute,
            idx_v=int(model.idx_vs[j]), mass=float(inertia.mass),
            com=p.T @ np.array(inertia.lever), inertia=p.T @ np.array(inertia.inertia) @ p))
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of (3, N) (or (3, 1)) component arrays."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    np.subtract(a[1] * b[2], a[2] * b[1], out=out[0])
    np.subtract(a[2] * b[0], a[0] * b[2], out=out[1])
    np.subtract(a[0] * b[1], a[1] * b[0], out=out[2])
    return out


def _rot_vec(r: np.ndarray, x: np.ndarray) -> np.ndarray:
    """R x for R (3, 3, N) or (3, 3, 1) and x (3,) or (3, N)."""
    return r[:, 0] * x[0] + r[:, 1] * x[1] + r[:, 2] * x[2]


def _rot_t_vec(r: np.ndarray, x: np.ndarray) -> np.ndarray:
    """R^T x for R (3, 3, N) and x (3, N)."""
    return r[0] * x[0] + r[1] * x[1] + r[2] * x[2]


def _rot_const(r: np.ndarray, c: np.ndarray) -> np.ndarray:
    """R C for R (3, 3, N) and a constant C (3, 3)."""
    return np.einsum("ikn,kj->ijn", r, c, optimize=False)


def root_wrench(model: pin.Model, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, *,
                block: int = BLOCK) -> np.ndarray:
    """Wrench through the root joints of a fixed-base model, for many samples.

    Parameters
    ----------
    model : pinocchio.Model
        Fixed-base model with 1-DoF joints only (revolute or prismatic, aligned or
        unaligned axes); its ``gravity`` is used. Bodies welded to "universe"
        (``model.inertias[0]``) are not included: they do not move.
    q, dq, ddq : ndarray, shape (N, nv)
        Joint positions (rad or m), velocities (rad/s, m/s), accelerations (rad/s^2,
        m/s^2).
    block : int
        Samples evaluated together (a cache-size tuning knob; the result does not
        depend on it beyond rounding).

    Returns
    -------
    ndarray, shape (N, 6)
        fx, fy, fz (N), mx, my, mz (N m): the wrench the base applies to the moving links,
        root frame at its origin; equal to the sum over root joints j of
        ``model.jointPlacements[j].act(data.f[j])`` after ``pin.rnea``.
    """
    joints = _joints(model)
    q, dq, ddq = (np.asarray(x, dtype=float) for x in (q, dq, ddq))
    n = q.shape[0]
    out = np.empty((n, 6))
    g = np.array(model.gravity.vector)
    for lo in range(0, n, max(1, int(block))):
        hi = min(n, lo + max(1, int(block)))
        out[lo:hi] = _block(joints, g, q[lo:hi].T, dq[lo:hi].T, ddq[lo:hi].T).T
    return out


def _block(joints: list[_Joint], g: np.ndarray, q, dq, ddq) -> np.ndarray:
    n = q.shape[1]
    # universe: R = I, origin 0, at rest (None: zero velocity, skipped), spatial
    # acceleration -g (gravity as an upward acceleration of the base, as Pinocchio does)
    state = {0: (np.eye(3)[:, :, None], np.zeros((3, 1)), None, None,
                 -g[:3, None], -g[3:, None])}
    children = np.bincount([jt.parent for jt in joints], minlength=len(joints) + 1)
    f_tot = np.zeros((3, n))
    n_tot = np.zeros((3, n))
    for i, jt in enumerate(joints, start=1):
        r_p, o_p, v_p, w_p, a_p, al_p = state[jt.parent]
        children[jt.parent] -= 1
        if children[jt.parent] == 0 and jt.parent != 0:
            del state[jt.parent]
        rb = _rot_const(r_p, jt.rot)        # B-frame before the joint motion
        o = o_p + _rot_vec(r_p, jt.trans)   # joint origin
        u = rb[:, 2]                        # joint axis (z of B)
        qi, dqi, ddqi = q[jt.idx_v], dq[jt.idx_v], ddq[jt.idx_v]
        if jt.revolute:
            c, s = np.cos(qi), np.sin(qi)
            r = np.empty((3, 3, n))
            # R = Rb Rz(q): only the first two columns turn
            np.add(rb[:, 0] * c, rb[:, 1] * s, out=r[:, 0])
            np.subtract(rb[:, 1] * c, rb[:, 0] * s, out=r[:, 1])
            r[:, 2] = u
            s_lin, s_ang = _cross(o, u), u
        else:
            r = rb
            o = o + u * qi
            s_lin, s_ang = u, None
        # v = v_p + s dq ; a = a_p + s ddq + v_p x (s dq)   (spatial, root coordinates)
        x_lin = s_lin * dqi
        v = x_lin if v_p is None else v_p + x_lin
        a = a_p + s_lin * ddqi
        if s_ang is None:
            w, al = w_p, al_p
            if w_p is not None:
                a = a + _cross(w_p, x_lin)
        else:
            x_ang = s_ang * dqi
            w = x_ang if w_p is None else w_p + x_ang
            al = al_p + s_ang * ddqi
            if w_p is not None:
                a = a + _cross(w_p, x_lin) + _cross(v_p, x_ang)
                al = al + _cross(w_p, x_ang)
        if w is None:  # prismatic joints on the base: no rotation yet
            w = np.zeros((3, n))
            v = np.zeros((3, n)) if v is None else v
        if jt.mass > 0.0 or np.any(jt.inertia):
            com = o + _rot_vec(r, jt.com)
            v_c = v + _cross(w, com)                     # velocity of the COM
            a_c = a + _cross(al, com) + _cross(w, v_c)   # classical COM acceleration
            f = jt.mass * a_c
            w_b, al_b = _rot_t_vec(r, w), _rot_t_vec(r, al)
            n_b = jt.inertia @ al_b + _cross(w_b, jt.inertia @ w_b)
            f_tot += f
            n_tot += _cross(com, f) + _rot_vec(r, n_b)
        if children[i] > 0:
            state[i] = (r, o, v, w, a, al)
    return np.concatenate([f_tot, n_tot])
