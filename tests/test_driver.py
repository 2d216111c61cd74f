"""The one closed-loop driver: its step strategy's levels, the Python path's refinement
against the CasADi switch, loads started by a controller's event, and a controller that
ends the run."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.base import PythonController
from controllers.loop import LoadTrigger, Scenario, StepStrategy, drive, plant_step
from hydraulics.integrator import interval_function
from hydraulics.model import ModelOptions, build_model
from hydraulics.simulate import NEWTON_TOL
from rbs_base.errors import ParameterError

W = 7500.0


@pytest.fixture(scope="module")
def leg():
    return build_model(None, ModelOptions())


class Hold(PythonController):
    """A fixed command; fires ``"go"`` at ``t_go`` and ends the run at ``t_stop``."""

    measurements = ("pA",)

    def __init__(self, u=2.0, t_go=None, t_stop=None):
        self.u, self.t_go, self.t_stop, self.Tp = u, t_go, t_stop, 1e-3

    def reset(self, plant, x0):
        self.events, self.t = {}, None

    def step(self, k, t, y_m, preview):
        self.t = t
        if self.t_go is not None and t >= self.t_go - 1e-12 and "go" not in self.events:
            self.events["go"] = t
        return self.u

    def done(self):
        return self.t_stop is not None and self.t >= self.t_stop - 1e-12


@pytest.mark.parametrize("bad", [dict(substeps=0), dict(refine=(2, 4)), dict(pieces=1.5),
                                 dict(extra_newton=-1), dict(refine=(1, 0))])
def test_step_strategy_refuses_bad_levels(bad):
    with pytest.raises(ParameterError, match="step strategy"):
        StepStrategy(**bad)


def test_levels_are_the_pieces_and_single_steps_they_name(leg):
    """plant_step with three levels, on a sample that refines: level 0 kept where it
    converges; else each level equals its pieces x refine x substeps single SDIRK3 steps
    with newton + level x extra iterations, built here by hand from interval_function
    (the loads linear over the sample)."""
    st = StepStrategy(substeps=1, newton=1, pieces=2, refine=(1, 2, 8), extra_newton=2)
    step = plant_step(leg, dt=1e-3, strategy=st)
    x0 = leg.rest_state(W=W, u=0.0)

    def by_hand(level, x, u, F0, F1):
        n = 2 if level == 0 else 2 * st.refine[level]
        f = interval_function(leg, dt=1e-3 / n, substeps=1, newton=1 + level * 2)
        worst = 0.0
        for j in range(n):
            x, c = f(x, u, F0 + (F1 - F0) * (j / n), F0 + (F1 - F0) * ((j + 1) / n))
            worst = max(worst, float(c))
        return np.asarray(x, dtype=float).ravel(), worst

    seen = set()
    for u, F1 in ((0.0, W), (10.0, W + 40e3), (0.0, W + 400e3)):
        xn, corr, level = (np.asarray(a, dtype=float).ravel() for a in step(x0, u, W, F1))
        lv = int(level[0])
        ref = [by_hand(i, x0, u, W, F1) for i in range(3)]
        expect = next((i for i in range(3) if ref[i][1] <= NEWTON_TOL), 2)
        assert lv == expect
        np.testing.assert_allclose(xn, ref[lv][0], rtol=1e-12,
                                   atol=1e-12 * np.abs(ref[lv][0]).max())
        assert corr[0] == pytest.approx(ref[lv][1], rel=1e-9, abs=1e-15)
        seen.add(lv)
    assert {0, 1} <= seen


def test_python_path_refines_as_the_casadi_switch(leg):
    """A Python controller (refinement called level by level from Python) and the same
    strategy's compiled switch give the same run on a load step that refines samples."""
    st = StepStrategy(substeps=1, newton=1)
    t = np.arange(201) * 1e-3
    loads = np.where(t >= 0.05, W + 12e3, W).reshape(-1, 1)
    x0 = leg.rest_state(W=W, u=0.0)
    tr = drive(Hold(u=0.5), plant=leg, strategy=st, compile=False,
               scenario=Scenario(t=t, loads=loads, x0=x0))
    assert tr.retried.any()
    step = plant_step(leg, dt=1e-3, strategy=st)
    x = x0.copy()
    for k in range(t.size - 1):
        xn, c, lv = step(x, 0.5, loads[k], loads[k + 1])
        x = np.asarray(xn, dtype=float).ravel()
        assert bool(float(lv) > 0) == tr.retried[k]
        assert tr.corr[k] == pytest.approx(float(c), rel=1e-6, abs=1e-12)
        np.testing.assert_allclose(tr.x[k + 1], x, rtol=1e-12, atol=1e-9)


def test_event_starts_the_triggered_load_and_done_ends_the_run(leg):
    """The trigger's profile starts at the controller's event (its first value equal to
    the load before it, so the run equals one on the same loads given ahead), and the
    run ends one sample after ``done``."""
    t = np.arange(401) * 1e-3
    prof_t, prof_v = np.array([0.0, 0.01, 1.0]), np.array([[W], [W + 2e3], [W + 2e3]])
    x0 = leg.rest_state(W=W, u=2.0)
    ctrl = Hold(u=2.0, t_go=0.1, t_stop=0.3)
    tr = drive(ctrl, plant=leg, strategy=StepStrategy(), compile=False,
               scenario=Scenario(t=t, loads=np.full((t.size, 1), W), x0=x0,
                                 triggers=(LoadTrigger("go", (0,), prof_t, prof_v),)))
    assert tr.t.size == 302 and tr.t[-1] == pytest.approx(0.301)
    assert ctrl.events["go"] == pytest.approx(0.1)
    ahead = np.where(t >= 0.1 - 1e-12, np.interp(t - 0.1, prof_t, prof_v[:, 0]), W)
    np.testing.assert_allclose(tr.loads[:, 0], ahead[:302], rtol=1e-12)
    ref = drive(Hold(u=2.0), plant=leg, strategy=StepStrategy(), compile=False,
                scenario=Scenario(t=t[:302], loads=ahead[:302, None], x0=x0))
    scale = np.abs(ref.x).max(axis=0) + 1e-12
    assert (np.abs(tr.x - ref.x) <= 1e-9 * scale).all()
    # the 2 kN arrived (the accumulator takes it slowly at 2 V); at rest p_A stays put
    ipa = leg.index("pA")
    assert tr.x[-1, ipa] - tr.x[100, ipa] > 1e4
    assert abs(tr.x[100, ipa] - x0[ipa]) < 1.0


def test_triggers_need_a_python_controller(leg):
    from controllers.fixed import FixedCommand

    t = np.arange(11) * 1e-3
    sc = Scenario(t=t, loads=np.full((11, 1), W), x0=leg.rest_state(W=W, u=1.0),
                  triggers=(LoadTrigger("go", (0,), np.array([0.0, 1.0]),
                                        np.array([[W], [W]])),))
    with pytest.raises(ParameterError, match="Python controller"):
        drive(FixedCommand(1.0), plant=leg, scenario=sc)
