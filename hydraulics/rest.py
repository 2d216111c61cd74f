"""Rest states found numerically: Newton on the plant's own Jacobian.

A plant whose rest state has no closed form (a leg with its circuit, whose chamber and
supply pressures balance leakages; the machine standing on its tracks) solves
f(x(z)) = 0 for a few unknowns z of the state, the others following from them
(``x = fill(z)``, ``dx/dz = T``). One solver for every such plant: Newton steps
dz = -(J_f T)^+ r, the Jacobian the plant's own (``plant.jac_x``, exact, CasADi), least
squares so that a rank-deficient start does not stop it, and a halving line search on
max |r|. The residual rows and unknowns come scaled by the caller, so that one tolerance
fits them all.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rbs_base.errors import ParameterError


def solve_rest(*, plant, fill: Callable[[np.ndarray], np.ndarray], T: np.ndarray, rows,
               row_scale, u, loads, z0, tol: float = 1e-9, accept: float = 1e-6,
               max_iter: int = 60, what: str = "the rest state") -> np.ndarray:
    """The state x = fill(z) at which the plant's rows ``rows`` of f(x, u, loads) vanish.

    Parameters
    ----------
    plant : hydraulics.plant.Plant
    fill : callable
        z (scaled unknowns) -> the full state x (SI).
    T : ndarray (nx, nz)
        dx/dz (constant: the unknowns enter x linearly).
    rows : sequence of int
        The equations to solve (indices into f), as many as there are unknowns or more.
    row_scale : array_like (len(rows),)
        Each equation's scale: r = f[rows] / row_scale.
    u : array_like (nu,)
        Inputs, V.
    loads : array_like (nF,)
        Load channels.
    z0 : array_like (nz,)
        First guess (scaled).
    tol : float
        Stop when max |r| is below this.
    accept : float
        Refuse the result when max |r| is still above this after ``max_iter`` steps.
    max_iter : int
    what : str
        Named in the error.

    Returns
    -------
    ndarray (nx,)

    Raises
    ------
    ParameterError
        No rest state found (the residual left is named).
    """
    rows = list(rows)
    rscale = np.asarray(row_scale, dtype=float)
    u = np.asarray(u, dtype=float)
    F = np.asarray(loads, dtype=float)

    def residual(z):
        return np.asarray(plant.rhs(fill(z), u, F), dtype=float).ravel()[rows] / rscale

    z = np.asarray(z0, dtype=float).copy()
    r = residual(z)
    for _ in range(int(max_iter)):
        if np.abs(r).max() < tol:
            break
        Jz = np.asarray(plant.jac_x(fill(z), u, F), dtype=float)[rows] @ T / rscale[:, None]
        dz = np.linalg.lstsq(Jz, -r, rcond=None)[0]
        step = 1.0
        while True:
            r_new = residual(z + step * dz)
            if np.abs(r_new).max() < np.abs(r).max() or step < 1e-4:
                break
            step /= 2
        z, r = z + step * dz, r_new
    if not np.abs(r).max() < accept:
        raise ParameterError(f"{what} was not found (residual {np.abs(r).max():.3g})")
    return fill(z)


__all__ = ["solve_rest"]
