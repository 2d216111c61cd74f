"""Bryson limits from engineering requirements (lqg.weights) and the quasi-static cost."""

import math

import numpy as np
import pytest

from hydraulics.params import HSDParams
from hydraulics.simulate import simulate
from loads import profiles
from lqg.cost import quasi_static_cost
from lqg.design import design_lqg
from lqg.weights import BrysonLimits, Requirements, bryson, requirement_limits
from rbs_base.errors import DesignError

K_OIL = 1800e6  # Pa, docs/model.md §2


def _hand_leg():
    """Areas and chamber capacitances C = V / K of the default leg from the raw numbers."""
    p = HSDParams()
    A_A = math.pi / 4 * 0.05**2
    A_B = A_A - math.pi / 4 * 0.028**2
    p_A0 = (p.load.W + A_B * p.p_B0) / A_A
    C_A = (p.actuator.V_A0 + A_A * p.actuator.y_s) / K_OIL
    C_B = (p.actuator.V_B0 + A_B * (1.25 - p.actuator.y_s)) / K_OIL
    return p, A_A, A_B, p_A0, C_A, C_B


def test_requirement_limits_by_hand():
    p, A_A, A_B, p_A0, C_A, C_B = _hand_leg()
    lim = requirement_limits()
    assert lim.y == pytest.approx(1e-3 * 2.2 / 2.5, rel=1e-12)  # 0.88 mm
    assert lim.pA == pytest.approx(0.03 * p_A0, rel=1e-9)  # 0.31 MPa
    assert lim.qc == pytest.approx(38e-3 / 60.0, rel=1e-12)
    assert lim.dp_v == pytest.approx(1e6, rel=1e-12)
    assert math.isinf(lim.pB) and math.isinf(lim.pa)
    # omega from the oil springs, the accumulator capacitance V0 p0^(1/k) / (k p^(1+1/k))
    kap, p0, V0 = 1.4, 10e6 + 101325.0, 1e-3
    pa_abs = p_A0 + 101325.0
    C_a = V0 * p0 ** (1 / kap) / (kap * pa_abs ** (1 + 1 / kap))
    omega = math.sqrt((A_A**2 / (C_A + C_a) + A_B**2 / C_B) / p.load.m)
    assert lim.v == pytest.approx(omega * lim.y, rel=2e-3)


def test_class_defaults_are_the_rounded_requirements():
    exact, dflt = requirement_limits(), BrysonLimits()
    for name in ("y", "v", "pA", "qc", "dp_v"):
        assert getattr(dflt, name) == pytest.approx(getattr(exact, name), rel=0.02), name
    # and the design's default weights are Bryson's rule on them: Q_ii = 1 / x_max^2
    d = design_lqg(u0=1.0)
    q = dict(zip(d.weights.state_names, np.diag(d.weights.Q), strict=True))
    assert q["y"] == pytest.approx(1 / dflt.y**2) and q["pA"] == pytest.approx(1 / dflt.pA**2)
    assert q["pB"] == 0.0 and q["pa"] == 0.0
    assert d.weights.R[0, 0] == pytest.approx(1 / dflt.dp_v**2)


def test_requirements_scale_the_limits():
    lim = requirement_limits(Requirements(tool_error=2e-3, overshoot=0.05, p_set=8e6, omega=50.0))
    assert lim.y == pytest.approx(2e-3 * 2.2 / 2.5)
    assert lim.pA == pytest.approx(0.05 * 8e6)
    assert lim.v == pytest.approx(50.0 * lim.y)
    assert bryson(lim).Q[0, 0] == pytest.approx(1 / lim.y**2)


@pytest.mark.parametrize("kw, msg", [
    (dict(tool_error=0.0), "tool_error"), (dict(reach=-1.0), "reach"),
    (dict(overshoot=1.5), "overshoot"), (dict(p_set=float("nan")), "p_set"),
    (dict(omega=0.0), "omega"),
])
def test_bad_requirements(kw, msg):
    with pytest.raises(DesignError, match=msg):
        Requirements(**kw)


def test_quasi_static_line_by_hand():
    """The design model's rest state under a constant force is the quasi-static line
    A_A dp_A + k_B dy = dF with k_A = A_A^2/(C_A + C_a) (open) or A_A^2/C_A (closed)."""
    _p, A_A, A_B, p_A0, C_A, C_B = _hand_leg()
    d = design_lqg(u0=1.0)
    kap, p0, V0 = 1.4, 10e6 + 101325.0, 1e-3
    C_a = V0 * p0 ** (1 / kap) / (kap * (p_A0 + 101325.0) ** (1 + 1 / kap))
    k_B, k_Ao, k_Ac = A_B**2 / C_B, A_A**2 / (C_A + C_a), A_A**2 / C_A
    prof = profiles.step(amplitude=1000.0, start=0.1, t_end=0.3)
    sim = simulate(d.model.params, profile=prof, u=1.0)
    qs = quasi_static_cost(d, sim)
    assert qs.dy_per_N_open == pytest.approx(1 / (k_Ao + k_B), rel=1e-3)
    # 1 %: the model counts the accumulator's oil by mass, and at p_A0 the oil density
    # differs from the reference one by p_A0 / K = 0.6 %; the hand C_a ignores that
    assert qs.dpA_per_N_open == pytest.approx(k_Ao / (A_A * (k_Ao + k_B)), rel=1e-2)
    assert qs.dy_per_N_closed == pytest.approx(1 / (k_Ac + k_B), rel=1e-3)
    assert qs.dpA_per_N_closed == pytest.approx(k_Ac / (A_A * (k_Ac + k_B)), rel=1e-3)
    # J by hand: 200 samples at dF = 1 kN after the step (the T_p grid from 0.1 s on)
    n = int(np.sum(np.interp(np.arange(301) * 1e-3, sim.t, sim.F_L) - d.op.W > 500))
    dy, dp = 1000 / (k_Ao + k_B), 1000 * k_Ao / (A_A * (k_Ao + k_B))
    lim = BrysonLimits()
    J_hand = n * ((dy / lim.y) ** 2 + (dp / lim.pA) ** 2)
    assert qs.J_open == pytest.approx(J_hand, rel=1e-2)
    # the passive run settles on the open line: its J exceeds the quasi-static floor
    from lqg.cost import lqr_cost
    assert lqr_cost(d, sim) > qs.J_open
