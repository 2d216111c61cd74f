"""The rigid platform on four legs, against first principles and independent libraries."""

import math

import numpy as np
import pinocchio as pin
import platform_refs as refs
import pytest

from hydraulics.energy import energy_balance
from hydraulics.model import ModelOptions
from hydraulics.params import HSDParams
from hydraulics.platform import (
    TWIST_PATTERN,
    RigidPlatform,
    build_platform_plant,
    leg_jacobian,
    platform_modes,
    static_leg_forces,
)
from hydraulics.platform_sim import simulate_platform, tool_displacement
from hydraulics.simulate import CavitationError, integrate, simulate
from loads import profiles
from loads.legloads import leg_loads_from_trajectory, platform_loads
from loads.platform_case import platform_case
from machine.case import PlatformCase, generalized_force
from machine.platform import default_platform, platform_from_dict
from rbs_base.constants import GRAVITY
from rbs_base.errors import ParameterError
from robot.bricklaying import bricklaying_cycle
from robot.model import load_robot

PF = default_platform()


@pytest.fixture(scope="module")
def robot():
    return load_robot("irb4600")


@pytest.fixture(scope="module")
def short_cycle(robot):
    return bricklaying_cycle(robot, n_bricks=1)


@pytest.fixture(scope="module")
def case(robot, short_cycle):
    return platform_case(robot=robot, trajectory=short_cycle, platform=PF)


def test_mass_matrix_equals_pinocchio_spatial_inertia():
    """M on (z, roll, pitch) = rows/columns (vz, wx, wy) of the summed 6-D spatial inertia."""
    total = pin.Inertia.Zero()
    for m in PF.masses:
        total += pin.Inertia(m.mass, np.array(m.com), np.array(m.inertia))
    spatial = total.matrix()  # Pinocchio's order: linear, angular
    idx = [2, 3, 4]
    mp = PF.mass_properties()
    np.testing.assert_allclose(mp.generalized, spatial[np.ix_(idx, idx)], rtol=1e-12, atol=1e-9)
    assert mp.mass == pytest.approx(3100.0)


def test_static_forces_are_the_least_squares_split_and_carry_the_weight(robot, short_cycle, case):
    legs = leg_loads_from_trajectory(robot, short_cycle, platform=PF)
    plant = build_platform_plant(platform=PF)
    st = static_leg_forces(platform=PF, Q0=case.Q_static)
    x0 = plant.rest_state(W=st.forces, u=5.0)
    foot = np.asarray(plant.leg_forces(x0)).ravel()
    np.testing.assert_allclose(foot, legs.W, rtol=1e-9)
    vertical = foot @ np.cos(PF.inclination_array)
    assert vertical == pytest.approx((PF.mass + robot.total_mass) * GRAVITY, rel=1e-9)
    assert st.twist == pytest.approx(0.0, abs=1e-6)
    # at rest the plant does not move
    xdot = plant.rhs(x0, [5.0] * 4, case.Q_static)
    assert np.abs(xdot[3:6]).max() < 1e-9


@pytest.mark.parametrize("twist", [-800.0, 1500.0])
def test_a_twist_keeps_the_rigid_body_equations(case, twist):
    st = static_leg_forces(platform=PF, Q0=case.Q_static, twist=twist)
    J = leg_jacobian(leg_xy=PF.leg_xy, inclination=PF.inclination_array)
    np.testing.assert_allclose(J.T @ st.forces, case.Q_static, rtol=1e-12, atol=1e-8)
    assert st.forces @ TWIST_PATTERN == pytest.approx(twist, rel=1e-12)
    # given loads a few newtons off equilibrium are accepted and put in equilibrium
    given = st.forces + np.array([2.0, -1.0, 0.5, 1.0])
    st2 = static_leg_forces(platform=PF, Q0=case.Q_static, static_loads=given)
    np.testing.assert_allclose(J.T @ st2.forces, case.Q_static, rtol=1e-12, atol=1e-8)
    assert 0 < st2.correction < 3.0


def test_static_loads_that_do_not_carry_the_weight_are_refused(case):
    st = static_leg_forces(platform=PF, Q0=case.Q_static)
    with pytest.raises(ParameterError, match="do not carry the platform"):
        static_leg_forces(platform=PF, Q0=case.Q_static, static_loads=st.forces * 0.9)
    with pytest.raises(ParameterError, match="leg 1 is not in compression"):
        static_leg_forces(platform=PF, Q0=case.Q_static, twist=-4e4)


def test_four_identical_legs_under_a_centred_load_are_the_one_leg_model():
    """m = M / (4 cos^2 a), W = M g / (4 cos a): the one-leg model, to 1e-9."""
    M, alpha = 3000.0, math.radians(10.0)
    body = RigidPlatform(mass_matrix=np.diag([M, 900.0, 1500.0]),
                         J=leg_jacobian(leg_xy=PF.leg_xy, inclination=alpha))
    plant = build_platform_plant(platform=PF, body=body)
    W = M * GRAVITY / (4 * math.cos(alpha))
    prof = profiles.risefall(amplitude=1200.0, start=0.02, duration=0.05, t_end=0.3)
    t = prof.t
    shock = prof.F * 4 * math.cos(alpha)  # a downward force on the platform
    Q = np.column_stack([-M * GRAVITY - shock, 0 * t, 0 * t])
    x0 = plant.rest_state(W=[W] * 4, u=3.0)
    x, _, _ = integrate(plant, t=t, x0=x0, u=np.full((t.size, 4), 3.0), loads=Q)
    params = HSDParams().replace(**{"load.W": W, "load.m": M / (4 * math.cos(alpha) ** 2)})
    one = simulate(params, profile=profiles.LoadProfile(t=t, W=W, F=prof.F), u=3.0)
    y_legs = np.asarray(plant.leg_motion.map(t.size)(x.T)).T[:, :4]
    for i in range(4):
        np.testing.assert_allclose(y_legs[:, i], one.state("y"), rtol=0,
                                   atol=1e-9 * np.abs(one.state("y")).max())
        np.testing.assert_allclose(x[:, plant.index(f"leg{i + 1}.pA")], one.state("pA"), rtol=1e-9)
    assert np.abs(x[:, 1:3]).max() < 1e-15  # no roll or pitch from a centred load (rounding)
    assert np.abs(one.state("y")).max() > 1e-5  # the shock did move it


def test_modes_equal_the_spring_platform_eigenvalues(case):
    """Sealed legs (b = 0) are axial springs: frequencies = sqrt(eig(M^-1 J^T k J))."""
    params = HSDParams().replace(**{"actuator.b": 0.0})
    plant = build_platform_plant(platform=PF, params=params, options=ModelOptions(damper="none"))
    st = static_leg_forces(platform=PF, Q0=case.Q_static)
    x0 = plant.rest_state(W=st.forces, u=0.0)
    modes = platform_modes(plant, x0, u=[0.0] * 4, Q0=case.Q_static,
                           lever=(PF.transverse_spacing / 2, PF.longitudinal_spacing / 2))
    # the test's own mass matrix and stiffness
    Mm = refs.mass_matrix(PF)
    k = refs.sealed_stiffness(params)
    ca = np.cos(PF.inclination_array)
    J = refs.leg_jacobian(PF)
    Kq = J.T @ (k * J)
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(Mm, Kq)).real)
    expected = np.sqrt(w2)
    got = np.sort([m.omega for m in modes])
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    assert all(m.zeta < 1e-9 for m in modes)
    assert {m.name for m in modes} == {"heave", "roll", "pitch"}
    rayleigh = math.sqrt(4 * k * ca[0] ** 2 / PF.mass)
    assert expected[0] < rayleigh < expected[-1]
    heave = next(m for m in modes if m.name == "heave")
    assert abs(heave.shape[0]) == 1.0


def test_energy_balance_of_the_coupled_plant_closes(case):
    run = simulate_platform(platform=PF, case=case, u=2.0, t_end=case.t[0] + 3.0, dt=2e-4,
                            coupling="one-way")     # two-way: tests/test_platform_two_way.py
    plant = run.plant
    outs = np.asarray(plant.outputs.map(run.t.size)(run.x.T, run.u.T, run.Q.T)).T
    eb = energy_balance(plant, t=run.t, x=run.x, outputs=outs, F_L=run.Q)
    # the requirement is 1e-3; measured 1.5e-6 (trapezoidal quadrature at 0.2 ms)
    assert eb["relative"] < 1e-4
    assert eb["valve"] > 0 and eb["viscous"] > 0 and abs(eb["d_kinetic"]) < eb["valve"] * 10


def test_tool_displacement_against_exact_rigid_rotation(robot, short_cycle):
    """The linear formula against Pinocchio forward kinematics and an exact rotation."""
    rng = np.random.default_rng(3)
    idx = rng.integers(0, short_cycle.n_samples, 5)
    base = np.array(PF.base_position)
    data = robot.model.createData()
    fid = robot.model.getFrameId(robot.tool_frame)
    case = platform_case(robot=robot, trajectory=short_cycle, platform=PF)
    for k in idx:
        pin.framesForwardKinematics(robot.model, data, short_cycle.q[k])
        p = data.oMf[fid].translation + base
        np.testing.assert_allclose(case.tool[k], p, atol=1e-12)
        z, roll, pitch = 2e-4, -1.5e-4, 1e-4
        exact = pin.rpy.rpyToMatrix(roll, pitch, 0.0) @ p + np.array([0, 0, z]) - p
        lin = tool_displacement(q=np.array([[z, roll, pitch]]), tool=p[None, :])[0]
        # the small-rotation error is O(angle^2 |p|) ~ 1e-8 m
        np.testing.assert_allclose(lin, exact, atol=5e-8)


def test_coupled_cycle_runs_and_reports_what_a_user_needs(case):
    run = simulate_platform(platform=PF, case=case, u=5.0)
    df = run.to_dataframe()
    assert list(df.columns)[:4] == ["t", "z", "roll", "pitch"]
    assert np.isfinite(df.to_numpy()).all()
    assert run.placements and all(p["tool_err_m"] >= 0 for p in run.placements)
    c = run.coupling
    assert 0 < c["force_ratio"] < 1 and 0 < c["moment_ratio"] < 1
    # the legs no longer share the load quasi-statically: delta_p differs leg by leg
    assert np.ptp(df[["foot1", "foot2", "foot3", "foot4"]].iloc[0]) > 100


def test_cavitation_names_the_leg():
    t = np.arange(0, 0.2, 1e-3)
    Q0 = generalized_force(platform_loads(wrench=np.array([0, 0, 450 * GRAVITY, 0, 0, 0]),
                                          platform=PF))
    Q = np.tile(Q0, (t.size, 1))
    # a huge positive pitching moment lowers the front (docs/platform.md signs): the
    # rear legs unload until their piston side cavitates
    Q[t > 0.05, 2] += 4e5
    bad = PlatformCase(t=t, Q=Q, Q_static=Q0, Q_robot=Q - Q[0])
    with pytest.raises(CavitationError, match="chamber leg [34] A"):
        simulate_platform(platform=PF, case=bad, damper="none")


def test_platform_file_needs_inertias_and_positive_definite_ones():
    doc = {"legs": {"transverse_spacing_m": 2.0, "longitudinal_spacing_m": 2.0,
                    "inclination_deg": 0.0, "lean_azimuth_deg": 0.0},
           "robot_base": {"x_m": 0.0, "y_m": 0.0, "height_m": 0.0},
           "mass": [{"name": "a", "mass_kg": 100.0, "com_m": [0, 0, 0]}]}
    with pytest.raises(ParameterError, match="mass.a: no inertia"):
        platform_from_dict(doc).mass_properties()
    doc["mass"][0]["inertia_kg_m2"] = [[1, 0, 0], [0, -1, 0], [0, 0, 1]]
    with pytest.raises(ParameterError, match="not positive definite"):
        platform_from_dict(doc)
    doc["mass"][0]["inertia_kg_m2"] = [[1, 0, 0], [0, 1, 0], [0, 0, 5]]
    with pytest.raises(ParameterError, match="triangle"):
        platform_from_dict(doc)
    doc["mass"][0]["inertia_kg_m2"] = None
    del doc["mass"][0]["inertia_kg_m2"]
    doc["mass"][0]["box_m"] = [1.0, 2.0, 3.0]
    I = np.array(platform_from_dict(doc).masses[0].inertia)
    np.testing.assert_allclose(np.diag(I), 100 / 12 * np.array([13.0, 10.0, 5.0]))
