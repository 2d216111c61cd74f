"""Valve control on the platform: the leg split, the leg measurement, the decentralised
and the central MPC's closed loops and the four-valve bound, on a short window of the
impact case (the controllers' quality on the full scenarios: control compare --platform).

References: the static equilibrium J^T S = I for the split (the split must carry any
change of the generalised force), the leg kinematics for the measurement matrix, and the
bound against every fixed command it is compared with.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from controllers.mpc import MPCSettings
from controllers.platform_control import (
    DecentralisedMPC,
    PlatformScenario,
    bound_notes,
    leg_split,
    platform_j_eval,
    platform_run,
    run_fixed,
    run_platform_controller,
)
from hydraulics.params import HSDParams
from hydraulics.platform import leg_jacobian
from loads.platform_case import robot_scenario_case
from machine.case import case_window
from machine.platform import load_platform
from robot.model import load_robot


@pytest.fixture(scope="module")
def setting():
    platform, robot = load_platform(), load_robot("irb4600")
    sc = robot_scenario_case("impact", robot=robot, platform=platform)
    # the press itself: a short window from just before the tool force
    dev = np.abs(sc.case.Q - sc.case.Q_static).max(axis=1)
    t_on = float(sc.case.t[np.argmax(dev > 0.2 * dev.max())])
    case = case_window(sc.case, t0=t_on - 0.05, t1=t_on + 0.35)
    # rigid feet: the control machinery is the same, the plant smaller (its compiles
    # take a fraction of the footed plant's; the comparison runs with feet)
    return platform, PlatformScenario("impact", case, {}), HSDParams(), None


def _fixed_grid(setting):
    """The window's span (s), J_eval of a few fixed commands (V -> J) and the best of them."""
    platform, sc, p, feet = setting
    span = float(sc.case.t[-1] - sc.case.t[0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        J = {u: platform_j_eval(run_fixed(sc, u, platform=platform, params=p, feet=feet),
                                horizon=span) for u in (0.5, 1.0, 2.0, 5.0)}
    return span, J, min(J, key=J.get)


def test_leg_split_carries_any_change_of_the_generalised_force(setting):
    platform, sc, _, _ = setting
    F0, S = leg_split(platform, sc.case.Q_static)
    J = leg_jacobian(leg_xy=platform.leg_xy, inclination=platform.inclination_array)
    # statics M qdd = Q - J^T F = 0: J^T F0 = Q_static, and J^T S = I for any change
    np.testing.assert_allclose(J.T @ F0, sc.case.Q_static, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(J.T @ S, np.eye(3), atol=1e-9)
    # zero twist: the split has no component along the twist pattern (+ - - +)
    np.testing.assert_allclose(np.array([1, -1, -1, 1]) @ S, 0.0, atol=1e-9)


def test_leg_measurement_is_the_leg_kinematics(setting):
    platform, sc, p, feet = setting
    run = run_fixed(sc, 2.0, platform=platform, params=p, feet=feet)
    ctrl = DecentralisedMPC(params=p, platform=platform, Q_static=sc.case.Q_static,
                            preview=True)
    C = ctrl.measurement_matrix(run.plant)
    yv = np.asarray(run.plant.leg_motion.map(run.t.size)(run.x.T)).T
    np.testing.assert_allclose(run.x @ C[:4].T, yv[:, :4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(run.x @ C[4:].T, np.column_stack(
        [run.state(f"leg{i}.pA") for i in range(1, 5)]), rtol=0, atol=1e-6)


def test_decentralised_mpc_and_the_bound_on_the_platform(setting):
    platform, sc, p, feet = setting
    span, J, u_best = _fixed_grid(setting)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # the platform's machinery with a short MPC grid (it compiles in seconds; the
        # default grid's quality is measured by control compare --platform)
        ctrl = DecentralisedMPC(params=p, platform=platform, Q_static=sc.case.Q_static,
                                preview=True, u_start=u_best,
                                settings=MPCSettings(grid_ms=(1, 2, 5, 10, 20)))
        run, st = run_platform_controller(ctrl, sc, platform=platform, params=p, feet=feet)
        J_mpc = platform_j_eval(run, horizon=span)
        opt, _ = platform_run("optimal", sc, platform=platform, params=p, feet=feet,
                              u_best=u_best, starts={"best fixed": u_best, "mpc": run.u})
    J_opt = platform_j_eval(opt, horizon=span)
    assert run.u.shape == (run.t.size, 4) and st.shape == run.t.shape
    assert np.all((run.u >= 0) & (run.u <= 10))
    assert run.solver["qp_failures"] == 0
    assert np.isfinite(J_mpc)
    # the bound is below every fixed command it was compared with and below its starts
    assert J_opt <= min(J.values()) * (1 + 1e-9)
    assert J_opt <= J_mpc * (1 + 1e-9)


def test_central_mpc_on_the_platform(setting):
    """The four-valve MPC: its cost is J_eval, its filter keeps the invariants, the loop holds."""
    from controllers.central_mpc import CentralMPC, invariant_projection, platform_cost_rows
    from controllers.evaluation import EvalWeights

    platform, sc, p, feet = setting
    span, J, u_best = _fixed_grid(setting)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fixed = run_fixed(sc, u_best, platform=platform, params=p, feet=feet)
        # a short grid in CasADi's virtual machine (no C compile in the tests)
        ctrl = CentralMPC(preview=True, u_start=u_best,
                          settings=MPCSettings(grid_ms=(1, 2, 5, 10, 20), compile=False))
        run, _ = run_platform_controller(ctrl, sc, platform=platform, params=p, feet=feet)
    plant = run.plant
    # the cost's rows and scales give J_eval of a run (here the fixed command's)
    C = platform_cost_rows(plant)
    w = EvalWeights()
    x = fixed.x
    scale = np.concatenate([w.scales(float(x[0, plant.index(f"leg{i}.pA")])) for i in range(1, 5)])
    k = np.rint((fixed.t - fixed.t[0]) / w.Tp).astype(int)
    keep = np.unique(k, return_index=True)[1]
    J_rows = float(np.sum((((x[keep] - x[0]) @ C.T) / scale) ** 2))
    assert J_rows == pytest.approx(J[u_best], rel=1e-9)
    # the filter never learns or loses oil: no covariance along the invariants
    s = ctrl.rti.ekf_scale[:plant.nx]
    Pi = invariant_projection(plant, run.x[0], s)
    P = ctrl.rti.P[:plant.nx, :plant.nx]
    assert np.linalg.norm(P - Pi @ P @ Pi.T) <= 1e-6 * np.linalg.norm(P)
    assert np.linalg.matrix_rank(np.eye(plant.nx) - Pi, tol=1e-9) == 2 * 4
    # the closed loop: commands in the box, no failed QP, the bound below it
    assert run.u.shape == (run.t.size, 4) and np.all((run.u >= 0) & (run.u <= 10))
    assert run.solver["qp_failures"] == 0
    J_c = platform_j_eval(run, horizon=span)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        opt, _ = platform_run("optimal", sc, platform=platform, params=p, feet=feet,
                              u_best=u_best, starts={"best fixed": u_best, "central": run.u})
    assert np.isfinite(J_c) and platform_j_eval(opt, horizon=span) <= J_c * (1 + 1e-9)


def test_bound_notes_name_left_out_starts_and_runs_below_the_bound():
    """By hand: one left-out start, one fixed command and one controller below the bound
    (named, the command with its volts), one above it (not named)."""
    nan = float("nan")
    rows = [{"controller": "passive", "u_V": 1.5, "J_eval": 10.0},
            {"controller": "passive", "u_V": 2.0, "J_eval": 12.5},
            {"controller": "central-mpc", "u_V": nan, "J_eval": 11.0},
            {"controller": "optimal", "u_V": nan, "J_eval": 12.0}]
    notes = bound_notes("estop", rows, {"mpc": "Newton did not converge"})
    assert notes == [
        "estop: the bound left out the start 'mpc': its optimised schedule did not "
        "re-simulate (Newton did not converge)",
        "estop: passive 1.5 V has a lower J_eval (10) than the bound (12): the bound is a "
        "local optimum here, not a bound",
        "estop: central-mpc has a lower J_eval (11) than the bound (12): the bound is a "
        "local optimum here, not a bound"]
    assert bound_notes("cycle", rows[1:2] + rows[3:], {}) == []
