"""Clipped-optimal valve mapping: inverse of the plant's valve law, limits, sign rule."""

import math

import numpy as np
import pytest

from hydraulics.model import ModelOptions, build_model
from lqg.semiactive import (
    CLOSED_LIMIT,
    DEADBAND,
    OPEN_LIMIT,
    REALISED,
    WRONG_SIGN,
    ClippedOptimal,
)
from rbs_base.errors import DesignError


@pytest.fixture(scope="module", params=["orifice", "linear"])
def model(request):
    return build_model(options=ModelOptions(valve=request.param))


def test_command_realises_requested_drop_with_the_plant_law(model):
    sa = ClippedOptimal.from_model(model)
    rng = np.random.default_rng(3)
    q = rng.uniform(2e-6, 4e-4, 200) * rng.choice([-1, 1], 200)
    u_true = rng.uniform(0.3, 9.7, 200)
    # requests that the valve can give: the drop of the plant law at a command in range
    dp = np.array([float(model.valve_dp(qi, ui)) for qi, ui in zip(q, u_true, strict=True)])
    cmd = sa.command(dp, q)
    assert np.all(cmd.mode == REALISED)
    np.testing.assert_allclose(cmd.u, u_true, rtol=1e-7)
    dp_back = np.array([float(model.valve_dp(qi, ui)) for qi, ui in zip(q, cmd.u, strict=True)])
    np.testing.assert_allclose(dp_back, dp, rtol=1e-7)


def test_sign_rule_and_fallbacks(model):
    sa = ClippedOptimal.from_model(model, u_nom=4.0)
    cmd = sa.command([-2e5, 2e5, 0.0], [1e-4, -1e-4, 1e-4])
    assert np.all(cmd.mode == WRONG_SIGN)
    assert np.all(cmd.u == 10.0)  # fully open: the realisable drop nearest a push
    sa_n = ClippedOptimal.from_model(model, u_nom=4.0, fallback="nominal")
    assert np.all(sa_n.command([-2e5], [1e-4]).u == 4.0)
    dead = sa.command([1e5], [1e-9])
    assert dead.mode[0] == DEADBAND and dead.u[0] == 4.0


def test_limits_respected(model):
    sa = ClippedOptimal.from_model(model, u_min=0.5)
    # a tiny drop at a large flow needs more than fully open; a huge drop needs < u_min
    cmd = sa.command([1.0, 3e7], [3e-4, 1e-6])
    assert cmd.mode[0] == OPEN_LIMIT and cmd.u[0] == 10.0
    assert cmd.mode[1] == CLOSED_LIMIT and cmd.u[1] == 0.5
    rng = np.random.default_rng(7)
    dp = rng.normal(scale=1e7, size=2000)
    q = rng.normal(scale=1e-3, size=2000)
    for sa_i in (sa, ClippedOptimal.from_model(model, tau=0.005, compensate_lag=True)):
        c = sa_i.command(dp, q, u_eff=rng.uniform(0, 10, 2000))
        assert np.all((c.u >= 0.0) & (c.u <= 10.0))


def test_lag_step_and_compensation(model):
    sa = ClippedOptimal.from_model(model, tau=0.005, Tp=1e-3, compensate_lag=True)
    a = math.exp(-1e-3 / 0.005)
    assert sa.lag_step(2.0, 6.0) == pytest.approx(6.0 + (2.0 - 6.0) * a, rel=1e-12)
    # a reachable target is reached exactly at the end of the sample
    q = 1e-4
    dp = float(model.valve_dp(q, 5.2))
    c = sa.command([dp], [q], u_eff=[5.0])
    assert float(sa.lag_step(5.0, c.u[0])) == pytest.approx(5.2, rel=1e-9)
    # an unreachable one is clipped to the 0-10 V range
    c = sa.command([dp], [q], u_eff=[0.0])
    assert c.u[0] == 10.0
    with pytest.raises(DesignError, match="needs u_eff"):
        sa.command([dp], [q])


@pytest.mark.parametrize("kw,msg", [
    ({"u_min": 10.0}, "u_min < u_max"),
    ({"u_nom": 11.0}, "u_nom"),
    ({"fallback": "closed"}, "fallback"),
    ({"tau": -1.0}, "tau"),
    ({"Tp": 0.0}, "Tp"),
    ({"q_deadband": float("nan")}, "q_deadband"),
])
def test_bad_settings(model, kw, msg):
    with pytest.raises(DesignError, match=msg):
        ClippedOptimal.from_model(model, **kw)


def test_non_finite_request(model):
    with pytest.raises(DesignError, match="finite"):
        ClippedOptimal.from_model(model).command([np.nan], [1e-4])
