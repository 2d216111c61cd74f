"""The LQG closed loop as a sweep run (rbs_hsd.sweep.lqg_run) through the sweep engine."""

import numpy as np
import pytest

from rbs_base.errors import ParameterError
from rbs_hsd.sweep.engine import run_sweep
from rbs_hsd.sweep.lqg_run import LQG_METRICS, RUN_SPEC, lqg_shock_run
from rbs_hsd.sweep.runs import get_run
from rbs_hsd.sweep.space import ParameterSpace


def test_registered_under_lqg():
    assert get_run("lqg") is RUN_SPEC
    assert set(RUN_SPEC.defaults()) >= {"u", "F", "payload", "profile", "W", "m"}


def test_sweep_over_shock_force(tmp_path):
    space = ParameterSpace.grid(F=[500.0, 2000.0], u=[1.0])
    df = run_sweep(run=RUN_SPEC.func, space=space, out=tmp_path / "s.csv", progress=False,
                   units=RUN_SPEC.units(space.names))
    assert list(df.columns) == ["point", "run_id", "F", "u", *LQG_METRICS]
    assert np.isfinite(df[list(LQG_METRICS)].to_numpy(dtype=float)).all()
    small, big = df.iloc[0], df.iloc[1]
    # a 4x larger shock: larger pressure peak, leveling error and dissipated energy
    assert big.delta_p > small.delta_p > 0
    assert big.peak_dy_m > 2.0 * small.peak_dy_m
    assert big.energy_J > small.energy_J > 0
    assert big.min_pB < small.min_pB
    assert (tmp_path / "s.csv.json").exists()
    # the same point again: deterministic (seeded noise)
    again = lqg_shock_run({"F": 500.0, "u": 1.0})
    assert again == pytest.approx({k: small[k] for k in LQG_METRICS}, rel=0, abs=0)


def test_robot_point_goes_through_the_robot_pipeline():
    m = lqg_shock_run({"profile": "trapezoidal", "payload": 5.0, "u": 1.0, "t_end": 0.6})
    assert set(m) == set(LQG_METRICS)
    assert all(np.isfinite(v) for v in m.values())
    # the shock force F is not used with a robot profile
    m2 = lqg_shock_run({"profile": "trapezoidal", "payload": 5.0, "u": 1.0, "t_end": 0.6,
                        "F": 4000.0})
    assert m2 == m


@pytest.mark.parametrize("point, msg", [
    ({"profile": "jerky"}, "profile 'jerky'"),
    ({"seed": 1.5}, "seed"),
    ({"nope": 1.0}, "unknown parameter"),
])
def test_bad_points(point, msg):
    with pytest.raises(ParameterError, match=msg):
        lqg_shock_run(point)


def test_check_point_bounds():
    with pytest.raises(ParameterError, match="outside its admissible range"):
        RUN_SPEC.check_point({"payload": 40.0})
    with pytest.raises(ParameterError, match="outside its admissible range"):
        RUN_SPEC.check_point({"u": 0.0})
