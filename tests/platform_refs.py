"""The tests' own references for the rigid platform, written from first principles
(independent of the code under test): its generalised mass on (z, roll, pitch), the leg
Jacobian and a sealed leg's axial stiffness."""

from __future__ import annotations

import numpy as np


def mass_matrix(pf) -> np.ndarray:
    """M (3, 3) of the platform's own masses about the pivot-plane centre: each mass's
    vertical motion (r r^T, r = (1, y, -x)), its horizontal motion m z^2, its inertia."""
    M = np.zeros((3, 3))
    for m in pf.masses:
        c = np.array(m.com)
        r = np.array([1.0, c[1], -c[0]])
        M += m.mass * np.outer(r, r)
        M[1:, 1:] += m.mass * c[2] ** 2 * np.eye(2) + np.array(m.inertia)[:2, :2]
    return M


def leg_jacobian(pf) -> np.ndarray:
    """J (n, 3): each leg's axial compression per (z, roll, pitch)."""
    ca = np.cos(pf.inclination_array)
    xy = pf.leg_xy
    return -ca[:, None] * np.column_stack([np.ones(len(xy)), xy[:, 1], -xy[:, 0]])


def sealed_stiffness(params) -> float:
    """A sealed leg's axial stiffness at mid-stroke, K A_A^2 / V_A + K A_B^2 / V_B, N/m."""
    K = params.oil.K
    return K * params.A_A**2 / params.V_A(0.0) + K * params.A_B**2 / params.V_B(0.0)
