"""Every run record answers the same questions (hydraulics.run.PlantRun): sample times,
states by plant name, plant inputs and loads shaped (time, channel), consistent with the
record's own fields and tables."""

from __future__ import annotations

import numpy as np
import pytest

from hydraulics.run import PlantRun


def _check_shared(run, *, nu: int, nF: int) -> None:
    N = run.n_samples
    assert isinstance(run, PlantRun)
    assert run.t.shape == (N,) and np.all(np.diff(run.t) > 0)
    assert run.x.shape == (N, len(run.names))
    assert run.inputs().shape == (N, nu) and run.load_history().shape == (N, nF)
    for i, name in enumerate(run.names):
        np.testing.assert_array_equal(run.state(name), run.x[:, i])
    with pytest.raises(KeyError, match="no state 'nonsense'"):
        PlantRun.state(run, "nonsense")


def test_one_leg_simulation():
    from hydraulics.simulate import simulate
    from loads import profiles

    prof = profiles.pulse(amplitude=1000.0, start=0.05, duration=0.1, t_end=0.4)
    sim = simulate(None, profile=prof, u=2.0)
    _check_shared(sim, nu=1, nF=1)
    F_L = prof.W + np.interp(sim.t, prof.t, prof.F)
    np.testing.assert_allclose(sim.load_history()[:, 0], F_L, rtol=1e-12)
    np.testing.assert_array_equal(sim.inputs()[:, 0], sim.u)


def test_platform_run():
    from hydraulics.platform_sim import simulate_platform
    from loads.platform_case import robot_scenario_case
    from machine.platform import default_platform
    from robot.model import load_robot

    platform = default_platform()
    sc = robot_scenario_case("impact", robot=load_robot("irb4600"), platform=platform)
    run = simulate_platform(platform=platform, case=sc.case, u=1.5)
    _check_shared(run, nu=4, nF=run.plant.nF)
    np.testing.assert_array_equal(run.state("leg2.pA"), run.x[:, run.plant.index("leg2.pA")])
    np.testing.assert_array_equal(run.load_history()[:, :3], run.Q)


def test_leg_move_and_its_table():
    from controllers.leg_move import move_leg

    res = move_leg(target_stroke=0.15, start_stroke=0.1, t_end=1.0)
    _check_shared(res, nu=res.plant.nu, nF=1)
    np.testing.assert_array_equal(res.inputs()[:, 1], res.table["udir"].to_numpy())
    assert (res.load_history() == res.settings["load_N"]).all()
    y_s = res.plant.legs[0].params.actuator.y_s
    np.testing.assert_allclose(y_s - res.state("y"), res.table["ys"].to_numpy(), rtol=0,
                               atol=1e-15)


def test_leveling_run_and_its_table():
    from controllers.leveling import level_machine
    from hydraulics.leveling_plant import Ground
    from hydraulics.params import HSDParams
    from loads.platform_case import platform_case
    from machine.platform import default_platform
    from robot.bricklaying import bricklaying_cycle
    from robot.model import load_robot

    robot, platform = load_robot("irb4600"), default_platform()
    case = platform_case(robot=robot, trajectory=bricklaying_cycle(robot, n_bricks=1),
                         platform=platform)
    run = level_machine(platform=platform, params=HSDParams(), Q0=case.Q_static,
                        ground=Ground(offsets=(0.0, 0.03, -0.02, 0.0)))
    _check_shared(run, nu=run.plant.nu, nF=run.plant.nF)
    for i in range(4):
        np.testing.assert_array_equal(run.inputs()[:, 2 * i + 1],
                                      run.table[f"udir{i + 1}"].to_numpy())
    np.testing.assert_array_equal(run.state("roll"), run.table["roll"].to_numpy())
