"""The LQR cost J of Eq. (52) evaluated on any run, and the run metrics of the comparison.

J is the fair scalar on which a fixed valve command and the LQG compete (docs/model.md §5):
the design's own weights and scaling, evaluated on the **true** states of a run::

    J = sum_k  z_k^T Q_z z_k + R_z w_k^2,   z_k = S (x(t_k) - x0),
    w_k = (dp_valve(t_k) - R_nom q_c(t_k)) / 1 MPa

over the samples t_k = t_0 + k T_p of the run (a run stored at another step is
linearly interpolated to that grid). ``dp_valve`` is the drop the valve produced (the
model output ``dp_valve``: for a passive run that of its fixed command, for the LQG run
that of the spool position reached), so every run is charged for its valve drop in the
same virtual-input units as the design.

Runs without damper (4 states y, v, pA, pB): chamber A is closed, so the damper flow
is q_c = 0 and the valve drop is 0 (w = 0); the accumulator is cut off and stays at
its rest pressure, pa = pa0 of the design's operating point. (With the design
coordinates z = (y, v, pA, qc) only q_c = 0 matters; pB and pa are not design
coordinates.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydraulics.simulate import SimMetrics, reported_attribute
from rbs_base.errors import ParameterError

#: Relative tolerance for "the run is already on the T_p grid".
GRID_RTOL = 1e-9


@dataclass(frozen=True)
class CostSamples:
    """A run resampled at T_p in the design's physical states.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times, s.
    x : ndarray, shape (N, nx)
        States in ``design.lin.state_names`` order, SI.
    dp_valve : ndarray, shape (N,)
        Valve drop, Pa.
    """

    t: np.ndarray
    x: np.ndarray
    dp_valve: np.ndarray


def cost_samples(design, sim) -> CostSamples:
    """Map a :class:`hydraulics.simulate.SimResult` to the design's states on the T_p grid.

    The grid is t_k = t_0 + k T_p up to the run's end; a run already on it is
    sliced, any other is linearly interpolated. States the run lacks (no damper):
    q_c = 0 and pa = the design's rest pa0; no ``dp_valve`` output: a drop of 0.

    Parameters
    ----------
    design : lqg.design.LQGDesign
        Supplies T_p (s), the state names and x0 (SI).
    sim : hydraulics.simulate.SimResult
        The run (t in s, states SI, output ``dp_valve`` in Pa).

    Returns
    -------
    CostSamples
        t (s), x (SI, ``design.lin.state_names`` order), dp_valve (Pa).

    Raises
    ------
    ParameterError
        Run shorter than one sample, or a design state the run cannot supply.
    """
    t = np.asarray(sim.t, dtype=float)
    Tp = float(design.Tp)
    if t.size < 2 or t[-1] - t[0] < Tp * (1 - GRID_RTOL):
        raise ParameterError(f"the run ({t[0]:.6g}..{t[-1]:.6g} s) is shorter than one "
                             f"sample T_p = {Tp:g} s")
    n = int(np.floor((t[-1] - t[0]) / Tp + 1e-9))
    tk = t[0] + Tp * np.arange(n + 1)
    on_grid = tk.size <= t.size and np.allclose(t[:tk.size], tk, rtol=0,
                                                atol=GRID_RTOL * Tp)

    def res(a):
        return a[:tk.size] if on_grid else np.interp(tk, t, a)

    d = design
    cols = []
    for name in d.lin.state_names:
        if name in sim.state_names:
            cols.append(res(sim.state(name)))
        elif name == "qc":
            cols.append(np.zeros(tk.size))
        elif name == "pa":
            cols.append(np.full(tk.size, d.x0[d.lin.state_names.index("pa")]))
        else:
            raise ParameterError(f"the run has no state {name!r} (states {sim.state_names})")
    dp = res(sim.output("dp_valve")) if "dp_valve" in sim.output_names else np.zeros(tk.size)
    return CostSamples(t=tk, x=np.column_stack(cols), dp_valve=dp)


def lqr_cost(design, sim) -> float:
    """J of Eq. (52) on a run (module docstring), dimensionless.

    Parameters
    ----------
    design : lqg.design.LQGDesign
        Supplies Q_z, R_z, x0, S, R_nom and T_p.
    sim : hydraulics.simulate.SimResult
        Any run: no damper, passive at a fixed command, or the LQG run's ``.sim``.

    Returns
    -------
    float
        sum_k z_k^T Q_z z_k + R_z w_k^2.
    """
    cs = cost_samples(design, sim)
    return float(np.sum(design.stage_cost(cs.x, cs.dp_valve)))


@dataclass(frozen=True)
class RunMetrics:
    """The LQR cost of one run beside its physical metrics (the columns of
    :func:`studies.lqg_compare.compare`: ``J`` and
    :data:`hydraulics.simulate.REPORTED_METRICS`).

    Attributes
    ----------
    J : float
        LQR cost (:func:`lqr_cost`), - (NaN when not evaluated).
    metrics : hydraulics.simulate.SimMetrics
        The run's physical metrics; ``delta_p``, ``peak_pA``, ``peak_dy_m``,
        ``settling_s``, ``rms_y``, ``min_pB`` and ``energy_J`` read through.
    """

    J: float
    metrics: SimMetrics

    def __getattr__(self, name: str):
        return reported_attribute(self, name)

    def to_dict(self) -> dict[str, float]:
        """J and the reported metrics as a plain dict (SI)."""
        return {"J": float(self.J), **self.metrics.reported()}


def run_metrics(sim, *, J: float = float("nan")) -> RunMetrics:
    """:class:`RunMetrics` of a run, from its :class:`hydraulics.simulate.SimMetrics`.

    Parameters
    ----------
    sim : hydraulics.simulate.SimResult
    J : float
        The run's LQR cost, if computed.
    """
    return RunMetrics(J=float(J), metrics=sim.metrics)


@dataclass(frozen=True)
class QuasiStaticCost:
    """The part of J a valve cannot change except by closing: the quasi-static line.

    A slow load change dF = F_L - W moves the leg to the rest state of the new load.
    With the valve open (any u > 0, once the flow has died away) chamber A and the
    accumulator share the volume: k_A,open = A_A^2 / (C_A + C_a); with it closed the
    accumulator is cut off: k_A,closed = A_A^2 / C_A. The rod side is closed either way,
    k_B = A_B^2 / C_B. Then dy = dF / (k_A + k_B), dp_A = k_A dy / A_A, and
    A_A dp_A + k_B dy = dF (docs/model.md §4); v = q_c = 0.

    Attributes
    ----------
    J_open, J_closed : float
        sum_k z_k^T Q_z z_k over the run's T_p samples for the open / closed leg, -.
    dy_per_N_open, dy_per_N_closed : float
        Quasi-static compliance, m/N.
    dpA_per_N_open, dpA_per_N_closed : float
        Quasi-static pressure change, Pa/N.
    """

    J_open: float
    J_closed: float
    dy_per_N_open: float
    dy_per_N_closed: float
    dpA_per_N_open: float
    dpA_per_N_closed: float


def quasi_static_cost(design, sim) -> QuasiStaticCost:
    """J of a leg that follows its load quasi-statically (:class:`QuasiStaticCost`).

    The compliances come from the design's own linear model: the rest state of the
    continuous reduced model under a constant shock force, z = -A^-1 G dF (open valve:
    q_c = 0 at rest, so the nominal resistance drops out); the closed-valve line with
    k_B of that open line and k_A,closed = A_A^2 / C_A (C_A = V_A / K at y = 0).

    Parameters
    ----------
    design : lqg.design.LQGDesign
    sim : hydraulics.simulate.SimResult
        Any run; only its load F_L (N) is used, at the T_p samples.

    Returns
    -------
    QuasiStaticCost
    """
    d = design
    cs = cost_samples(d, sim)
    t = np.asarray(sim.t, dtype=float)
    FL = np.interp(cs.t, t, np.asarray(sim.F_L, dtype=float))
    dF = FL - d.op.W
    z1 = -np.linalg.solve(d.red.A, d.red.G[:, 0]) / d.red.disturbance_unit  # per N
    iy, ip = d.red.kept.index("y"), d.red.kept.index("pA")
    uy, up = d.red.state_units[d.lin.state_names.index("y")], \
        d.red.state_units[d.lin.state_names.index("pA")]
    dy_o, dp_o = z1[iy] * uy, z1[ip] * up
    p = d.model.params
    A_A = float(p.A_A)
    # the rod-side stiffness from the model's own open line A_A dp_A + k_B dy = dF
    k_B = float((1.0 - A_A * dp_o) / dy_o)
    k_Ac = A_A**2 / float(p.C_A(0.0))
    dy_c = 1.0 / (k_Ac + k_B)
    dp_c = k_Ac * dy_c / A_A
    zo = np.zeros((dF.size, z1.size))
    zo[:, iy], zo[:, ip] = dF * dy_o / uy, dF * dp_o / up
    zc = np.zeros_like(zo)
    zc[:, iy], zc[:, ip] = dF * dy_c / uy, dF * dp_c / up

    def J(z):
        return float(np.einsum("ki,ij,kj->", z, d.Q, z))

    return QuasiStaticCost(J_open=J(zo), J_closed=J(zc), dy_per_N_open=float(dy_o),
                           dy_per_N_closed=float(dy_c), dpA_per_N_open=float(dp_o),
                           dpA_per_N_closed=float(dp_c))
