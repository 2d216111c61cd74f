"""The robot riding the platform (two-way coupling) against Pinocchio itself.

Reference: one Pinocchio model of the platform on a base restricted to heave, roll and
pitch (a prismatic z joint and revolute x and y joints at the pivot-plane centre, the
platform's own inertia on the last) with the robot appended at its base position (its
payload at each sample as the load case holds it). At the platform's static pose and at
rest (q_b = 0, v_b = 0), driven by the cycle's joint motion (q, dq, ddq) and the plant's
leg forces as external forces along the leg axes at the pivots, the base's accelerations
follow from the partitioned equations of motion
M_bb a_b = J_b^T f_ext - b_b - M_br a_r. The project's plant must give the same from its
own right-hand side (the fixed-base reaction Q and the robot's generalised mass as load
channels), to 1e-6 relative at 20 samples of the cycle.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hydraulics.platform import build_platform_plant, robot_mass_entries, static_leg_forces
from loads.platform_case import platform_case
from machine.platform import default_platform
from robot.bricklaying import bricklaying_cycle
from robot.model import load_robot
from robot.payload import Payload, attach_payload


@pytest.fixture(scope="module")
def setting():
    robot, platform = load_robot("irb4600"), default_platform()
    cycle = bricklaying_cycle(robot, n_bricks=1)
    case = platform_case(robot=robot, trajectory=cycle, platform=platform)
    return robot, platform, cycle, case


def _reference_model(robot, platform, payload_kg: float):
    """Platform on (Pz, Rx, Ry) at the pivot-plane centre, the robot appended at its base."""
    mp = platform.mass_properties()
    c = np.asarray(mp.com)
    I_c = mp.inertia_origin - mp.mass * (c @ c * np.eye(3) - np.outer(c, c))
    base = pin.Model()
    j1 = base.addJoint(0, pin.JointModelPZ(), pin.SE3.Identity(), "heave")
    j2 = base.addJoint(j1, pin.JointModelRX(), pin.SE3.Identity(), "roll")
    j3 = base.addJoint(j2, pin.JointModelRY(), pin.SE3.Identity(), "pitch")
    base.appendBodyToJoint(j3, pin.Inertia(mp.mass, c, I_c), pin.SE3.Identity())
    mount = base.addFrame(pin.Frame("robot_mount", j3, 0, pin.SE3(
        np.eye(3), np.asarray(platform.base_position, dtype=float)), pin.FrameType.OP_FRAME))
    r = robot if payload_kg == 0 else attach_payload(robot, Payload.brick().with_mass(payload_kg))
    full = pin.appendModel(base, r.model, mount, pin.SE3.Identity())
    full.gravity = pin.Motion(np.array([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]))
    return full


def _pinocchio_base_acceleration(model, q_r, v_r, a_r, *, pivots, forces):
    data = model.createData()
    q = np.concatenate([np.zeros(3), q_r])
    v = np.concatenate([np.zeros(3), v_r])
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    b = pin.nonLinearEffects(model, data, q, v)
    # the external forces on the platform body (joint 3, at the origin, world-aligned at q_b = 0)
    f = sum((pin.Force(F, np.cross(p, F)) for p, F in zip(pivots, forces, strict=True)),
            pin.Force.Zero())
    tau_ext = np.zeros(model.nv)
    pin.computeJointJacobians(model, data, q)
    J3 = pin.getJointJacobian(model, data, 3, pin.ReferenceFrame.LOCAL)
    tau_ext += J3.T @ f.vector
    rhs = tau_ext[:3] - b[:3] - M[:3, 3:] @ a_r
    return np.linalg.solve(M[:3, :3], rhs), float(M[0, 0])


def test_two_way_plant_accelerations_equal_pinocchio(setting):
    robot, platform, cycle, case = setting
    assert robot.model.gravity.linear[2] == pytest.approx(-9.81)
    plant = build_platform_plant(platform=platform, coupling="two-way")
    static = static_leg_forces(platform=platform, Q0=case.Q_static)
    x = plant.rest_state(W=static.forces, u=5.0)
    # leg forces away from the static split: a different p_A in each leg
    for i, dp in enumerate((0.4e6, -0.3e6, 0.2e6, -0.5e6)):
        x[plant.index(f"leg{i + 1}.pA")] += dp
    F_leg = np.asarray(plant.leg_forces(x), dtype=float).ravel()
    pivots = [np.array([px, py, 0.0]) for px, py in platform.leg_xy]
    forces = [F * a for F, a in zip(F_leg, platform.axis_directions, strict=True)]
    E = robot_mass_entries(case.M_robot)
    ks = np.linspace(0, cycle.n_samples - 1, 20).astype(int)
    models: dict = {}
    brick = 0
    for k in ks:
        m_pay = 0.0 if cycle.payload_kg is None else float(cycle.payload_kg[k])
        brick += m_pay > 0
        model = models.setdefault(m_pay, _reference_model(robot, platform, m_pay))
        a_ref, m_total = _pinocchio_base_acceleration(
            model, cycle.q[k], cycle.dq[k], cycle.ddq[k], pivots=pivots, forces=forces)
        loads = np.concatenate([case.Q[k], E[k]])
        xdot = np.asarray(plant.f(x, np.full(4, 5.0), loads), dtype=float).ravel()
        a = xdot[3:6]
        assert m_total == pytest.approx(platform.mass + robot.total_mass + m_pay, rel=1e-12)
        np.testing.assert_allclose(a, a_ref, rtol=1e-6, atol=1e-6 * np.abs(a_ref).max())
    assert brick > 0                     # samples with the brick held are among them


def test_one_way_differs_from_the_reference_by_the_robot_inertia(setting):
    """The one-way plant (the robot's mass not in the body) misses the reference: the
    test above is not passed by either coupling."""
    _robot, platform, cycle, case = setting
    plant = build_platform_plant(platform=platform)
    two = build_platform_plant(platform=platform, coupling="two-way")
    static = static_leg_forces(platform=platform, Q0=case.Q_static)
    x = plant.rest_state(W=static.forces, u=5.0)
    x[plant.index("leg1.pA")] += 0.4e6
    k = cycle.n_samples // 2
    a1 = np.asarray(plant.f(x, np.full(4, 5.0), case.Q[k]), dtype=float).ravel()[3:6]
    E = robot_mass_entries(case.M_robot)
    a2 = np.asarray(two.f(x, np.full(4, 5.0), np.concatenate([case.Q[k], E[k]])),
                    dtype=float).ravel()[3:6]
    assert np.abs(a1 - a2).max() > 0.05 * np.abs(a2).max()


def test_at_rest_two_way_equals_one_way_and_carries_the_weight(setting):
    """Static limit: the rest state and the foot forces do not depend on the coupling; the
    legs carry platform and robot once: sum F_i cos(alpha_i) = (M_platform + m_robot) g."""
    from hydraulics.platform_sim import platform_metrics, simulate_platform
    from machine.case import PlatformCase

    robot, platform, _cycle, case = setting
    t = np.linspace(0.0, 0.2, 201)
    rest = PlatformCase(t=t, Q=np.tile(case.Q_static, (t.size, 1)), Q_static=case.Q_static,
                        Q_robot=np.zeros((t.size, 3)),
                        M_robot=np.repeat(case.M_robot[:1], t.size, axis=0))
    runs = {c: simulate_platform(platform=platform, case=rest, u=5.0, coupling=c)
            for c in ("one-way", "two-way")}
    # the same rest: the runs differ only by the rounding of the static balance (1e-21 m)
    scale = runs["one-way"].plant.state_scale
    assert (np.abs(runs["one-way"].x - runs["two-way"].x) <= 1e-9 * scale).all()
    cos = np.cos(platform.inclination_array)
    g = 9.81
    total = (runs["two-way"].foot[-1] * cos).sum()
    assert total == pytest.approx((platform.mass + robot.total_mass) * g, rel=1e-9)
    assert runs["two-way"].coupling["supported_mass_kg"] == pytest.approx(
        platform.mass + robot.total_mass, rel=1e-12)
    assert platform_metrics(runs["two-way"])["delta_p_worst"] == pytest.approx(0.0, abs=1e-12)


def test_two_way_modes_equal_the_spring_platform_with_the_robot(setting):
    """Sealed legs (b = 0) are axial springs: the two-way plant's frequencies at the
    cycle's first pose = sqrt(eig(M_total^-1 J^T k J)), M_total the Pinocchio model's
    base block (platform and robot at that pose), k and J the test's own."""
    import platform_refs as refs

    from hydraulics.model import ModelOptions
    from hydraulics.params import HSDParams
    from hydraulics.platform import platform_modes

    robot, platform, cycle, case = setting
    params = HSDParams().replace(**{"actuator.b": 0.0})
    plant = build_platform_plant(platform=platform, params=params, coupling="two-way",
                                 options=ModelOptions(damper="none"))
    st = static_leg_forces(platform=platform, Q0=case.Q_static)
    x0 = plant.rest_state(W=st.forces, u=0.0)
    modes = platform_modes(plant, x0, u=[0.0] * 4, Q0=case.Q_static,
                           robot_mass=case.M_robot[0],
                           lever=(platform.transverse_spacing / 2,
                                  platform.longitudinal_spacing / 2))
    model = _reference_model(robot, platform, float(cycle.payload_kg[0]))
    data = model.createData()
    M = pin.crba(model, data, np.concatenate([np.zeros(3), cycle.q[0]]))
    M_total = np.triu(M) + np.triu(M, 1).T
    J = refs.leg_jacobian(platform)
    K = J.T @ (refs.sealed_stiffness(params) * J)
    expected = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(M_total[:3, :3], K)).real))
    np.testing.assert_allclose(np.sort([m.omega for m in modes]), expected, rtol=1e-6)
    one = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(refs.mass_matrix(platform), K)).real))
    assert (expected < 0.97 * one).all()        # the robot lowers every mode
    with pytest.raises(Exception, match="robot_mass"):
        platform_modes(plant, x0, u=[0.0] * 4, Q0=case.Q_static, lever=(1.0, 1.0))


def test_two_way_energy_balance_closes(setting):
    """Loads' work + the robot's work through its changing inertia = stored changes
    (the robot's kinetic share included) + dissipation, as tight as the one-way plant's."""
    from hydraulics.energy import energy_balance
    from hydraulics.platform_sim import simulate_platform

    _robot, platform, _cycle, case = setting
    run = simulate_platform(platform=platform, case=case, u=2.0, t_end=case.t[0] + 3.0,
                            dt=2e-4, coupling="two-way")
    plant = run.plant
    outs = np.asarray(plant.outputs.map(run.t.size)(run.x.T, run.u.T, run.loads.T)).T
    eb = energy_balance(plant, t=run.t, x=run.x, outputs=outs, F_L=run.loads)
    assert eb["relative"] < 1e-4
    assert eb["d_robot_kinetic"] != 0 and eb["valve"] > 0
    robot_work = plant.load.extra_work(run.t, run.x[:, :6], run.loads)
    assert robot_work != 0.0


def test_robot_work_term_by_hand():
    """1/2 qdot^T dM/dt qdot integrated: qdot = (vz, 0, w) constant and M_zz, M_pp, M_zp
    ramping linearly over 1 s give 1/2 (vz^2 dM_zz + 2 vz w dM_zp + w^2 dM_pp), J."""
    from hydraulics.platform import platform_body

    body = platform_body(default_platform(), coupling="two-way")
    t = np.linspace(0.0, 1.0, 11)
    x = np.zeros((t.size, 6))
    x[:, 3], x[:, 5] = 0.02, -0.01
    E = np.zeros((t.size, 6))
    E[:, 0], E[:, 2], E[:, 5] = 100.0 * t, -30.0 * t, 50.0 * t      # M_zz, M_zpitch, M_pp
    loads = np.column_stack([np.zeros((t.size, 3)), E])
    expected = 0.5 * (0.02**2 * 100.0 + 2 * 0.02 * -0.01 * -30.0 + 0.01**2 * 50.0)
    assert body.extra_work(t, x, loads) == pytest.approx(expected, rel=1e-12)
    ke = body.stored_energy(x, loads)["robot_kinetic"]
    assert ke[-1] - ke[0] == pytest.approx(expected, rel=1e-12)   # at constant rates: all of it


def _cli(capsys, *argv):
    from rbs_hsd.cli import main

    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:          # argparse's own usage errors
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_modes_and_simulate_with_the_robot_riding(tmp_path, capsys):
    import json

    import pandas as pd

    one, two = tmp_path / "M1.csv", tmp_path / "M2.csv"
    assert _cli(capsys, "platform", "modes", "--coupling", "one-way", "-o", one)[0] == 0
    assert _cli(capsys, "platform", "modes", "-o", two)[0] == 0      # two-way by default
    f1, f2 = (pd.read_csv(p).set_index("mode")["frequency_hz"] for p in (one, two))
    for m in ("heave", "roll", "pitch"):
        assert f2[m] < 0.97 * f1[m]
    side = json.loads(two.with_name(two.name + ".json").read_text())
    assert side["input"]["coupling"] == "two-way" and side["input"]["pose_time_s"] == 0.0
    M = np.array(side["mass_matrix"])
    assert M[0, 0] == pytest.approx(3550.0, rel=1e-9) and np.allclose(M, M.T)
    run = tmp_path / "P.csv"
    code, _so, se = _cli(capsys, "platform", "simulate", "--scenario", "impact", "--coupling",
                        "two-way", "-o", run)
    assert code == 0, se
    meta = json.loads(run.with_name(run.name + ".json").read_text())
    assert meta["coupling"]["mode"] == "two-way"
    assert meta["coupling"]["inertia_term"] == "included"
    assert meta["mass_properties"]["coupling"] == "two-way"
    # the impact presses the brick it holds: platform + robot + brick
    brick = Payload.brick().mass
    assert meta["coupling"]["supported_mass_kg"] == pytest.approx(3550.0 + brick, rel=1e-9)


@pytest.mark.parametrize("argv, match", [
    (["--coupling", "two-way", "--pose-time", "1e6"], "beyond the cycle"),
    (["--coupling", "two-way", "--pose-time", "-1"], "--pose-time"),
    (["--coupling", "two-way", "--pose-time", "nan"], "--pose-time"),
    (["--coupling", "one-way", "--pose-time", "5"], "needs --coupling two-way"),
    (["--coupling", "twoway"], "--coupling"),
])
def test_cli_bad_coupling_and_pose_time(tmp_path, capsys, argv, match):
    out = tmp_path / "M.csv"
    code, _so, se = _cli(capsys, "platform", "modes", *argv, "-o", out)
    problem = [ln for ln in se.strip().splitlines()
               if ln.strip() and not ln.startswith("usage:") and not ln.startswith(" ")]
    assert code == 2 and len(problem) == 1 and match in problem[0], se
    assert not out.exists()


def test_control_simulate_on_the_platform_with_the_robot_riding(tmp_path, capsys):
    import json

    import pandas as pd

    runs = {}
    for c in ("one-way", "two-way"):
        out = tmp_path / f"C_{c}.csv"
        code, _so, se = _cli(capsys, "control", "simulate", "--platform", "--scenario",
                             "impact", "--controller", "passive", "--u", "1.5", "--coupling",
                             c, "-o", out)
        assert code == 0, se
        meta = json.loads(out.with_name(out.name + ".json").read_text())
        assert meta["coupling"]["mode"] == c and meta["input"]["coupling"] == c
        runs[c] = pd.read_csv(out)
    assert not np.allclose(runs["one-way"]["pA3"], runs["two-way"]["pA3"], rtol=1e-6, atol=0)
    code, _so, se = _cli(capsys, "control", "simulate", "--controller", "passive", "--profile",
                         tmp_path / "none.csv", "--coupling", "two-way", "-o", tmp_path / "x.csv")
    assert code == 2 and "--coupling applies with --platform" in se


def test_two_way_leveling_carries_the_robot_once(setting):
    """Leveling with the robot riding: at the verified lock the legs carry platform and
    robot once (sum of axial forces cos(alpha) = weight, the tracks off), the plant's mass
    channels hold the robot's generalised mass at rest, and the lock is within tolerance."""
    from controllers.leveling import level_machine
    from hydraulics.leveling_plant import Ground, build_leveling_plant, ground_loads
    from hydraulics.params import HSDParams

    robot, platform, _cycle, case = setting
    run = level_machine(platform=platform, params=HSDParams(), Q0=case.Q_static,
                        ground=Ground(offsets=(0.0, 0.03, -0.02, 0.0)),
                        robot_mass=case.M_robot[0])
    assert run.plant.load_names[-6:] == ("M_zz", "M_zroll", "M_zpitch", "M_rollroll",
                                         "M_rollpitch", "M_pitchpitch")
    np.testing.assert_array_equal(run.loads[-1, -6:], robot_mass_entries(case.M_robot[0]))
    s = run.summary
    assert s["final_tilt_arcmin"] <= 1.0
    cos = np.cos(platform.inclination_array)
    weight = (platform.mass + robot.total_mass) * 9.81
    assert float(np.dot(s["final_leg_forces_N"], cos)) == pytest.approx(weight, rel=2e-3)
    plant = build_leveling_plant(platform=platform, coupling="two-way")
    with pytest.raises(Exception, match="robot_mass"):
        ground_loads(plant, platform=platform, ground=Ground(), Q0=case.Q_static)
