"""Bricklaying cycles (robot.bricklaying): wall geometry, poses reached, payload steps in
the base wrench, joint limits, ABB's endurance envelope, profile comparison, bad input."""

import math

import numpy as np
import pinocchio as pin
import pytest

from rbs_base.errors import ParameterError, RbsHsdError
from robot.bricklaying import (
    DEFAULT_SPEED_FRACTION,
    WallPlan,
    bricklaying_cycle,
    cycle_steps,
    tool_down_rotation,
)
from robot.foundation import EnduranceLimits, at_rest, cycle_endurance, endurance_check
from robot.ik import IKError
from robot.model import load_robot
from robot.timing import JointSchedule, Segment
from robot.trajectory import Trajectory
from robot.wrench import base_wrench

G = 9.81


@pytest.fixture(scope="module")
def robot():
    return load_robot("irb4600")


@pytest.fixture(scope="module")
def two_bricks(robot):
    return bricklaying_cycle(robot, n_bricks=2)


def test_wall_geometry_by_hand():
    plan = WallPlan(wall_origin=(1.5, -0.5, 0.1), wall_yaw=math.pi / 2, bricks_per_course=3,
                    courses=2, running_bond=True)
    p = plan.brick_positions()
    assert p.shape == (6, 3) and plan.n_bricks == 6
    # first brick: half a brick along the wall (+y), half its height up
    np.testing.assert_allclose(p[0], [1.5, -0.5 + 0.125, 0.1 + 0.0325], atol=1e-12)
    # next brick one pitch (250 + 10 mm) further
    np.testing.assert_allclose(p[1] - p[0], [0.0, 0.26, 0.0], atol=1e-12)
    # second course: one rise (65 + 10 mm) up, shifted half a pitch (running bond)
    np.testing.assert_allclose(p[3] - p[0], [0.0, 0.13, 0.075], atol=1e-12)


def test_tool_down_rotation():
    r = tool_down_rotation(0.3)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-15)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(r[:, 2], [0, 0, -1])
    np.testing.assert_allclose(r[:, 0], [math.cos(0.3), math.sin(0.3), 0])


def test_cycle_sequence():
    labels = [s.label for s in cycle_steps(WallPlan(), n_bricks=1)]
    assert labels == ["feeder_approach", "pick[0]", "lift[0]", "mortar[0]", "wall_approach[0]",
                      "place[0]", "retreat[0]", "feeder_approach[0]"]


def test_tool_reaches_every_pose_at_its_arrival_time(robot, two_bricks):
    traj = two_bricks
    steps = cycle_steps(WallPlan(), n_bricks=2)
    data = robot.model.createData()
    fid = robot.model.getFrameId("tool")
    for st, wp in zip(steps, traj.meta["waypoints"], strict=True):
        i = int(round(wp["t_arrive_s"] * traj.meta["rate_hz"]))
        pin.framesForwardKinematics(robot.model, data, traj.q[i])
        np.testing.assert_allclose(data.oMf[fid].translation, st.pose.translation, atol=1e-6)
        assert np.linalg.norm(pin.log3(data.oMf[fid].rotation.T @ st.pose.rotation)) < 1e-6
        np.testing.assert_allclose(traj.dq[i], 0.0, atol=1e-9)  # point-to-point: at rest


def test_payload_steps_at_grasp_and_release(robot, two_bricks):
    traj = two_bricks
    m = WallPlan().brick_mass
    pk = traj.payload_kg
    assert pk[0] == 0.0 and pk[-1] == 0.0
    jumps = np.flatnonzero(np.diff(pk)) + 1
    events = traj.meta["events"]
    assert [e["kind"] for e in events] == ["grasp", "release", "grasp", "release"]
    np.testing.assert_array_equal(jumps, [e["sample"] for e in events])
    np.testing.assert_allclose(np.diff(pk)[jumps - 1], [m, -m, m, -m])
    # both sides of each step are at rest, in the same pose; fz there is the total weight,
    # so it steps by exactly brick mass x g (and the other components do not move apart
    # from the brick's weight moment)
    idx = np.concatenate([jumps - 1, jumps])
    np.testing.assert_allclose(traj.dq[idx], 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.ddq[idx], 0.0, atol=1e-12)
    w = base_wrench(robot, traj).wrench
    dfz = w[jumps, 2] - w[jumps - 1, 2]
    np.testing.assert_allclose(dfz, [m * G, -m * G, m * G, -m * G], rtol=1e-9)
    total = robot.total_mass
    np.testing.assert_allclose(w[jumps[0] - 1, 2], total * G, rtol=1e-9)
    np.testing.assert_allclose(w[jumps[0], 2], (total + m) * G, rtol=1e-9)
    # the brick's weight adds m g x (tool position) to the tilting moment: mx = m g y, my = -m g x
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, traj.q[jumps[0]])
    x, y, _ = data.oMf[robot.model.getFrameId("tool")].translation
    dm = w[jumps[0], 3:5] - w[jumps[0] - 1, 3:5]
    np.testing.assert_allclose(dm, [m * G * y, -m * G * x], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("profile", ["quintic", "trapezoidal"])
def test_joint_limits_respected(robot, profile):
    f = DEFAULT_SPEED_FRACTION
    traj = bricklaying_cycle(robot, profile=profile, n_bricks=1)
    lim = robot.limits
    assert np.all(traj.q >= lim.lower) and np.all(traj.q <= lim.upper)
    assert np.all(np.abs(traj.dq) <= lim.velocity * f * (1 + 1e-9))
    assert np.all(np.abs(traj.ddq) <= lim.acceleration * f**2 * (1 + 1e-9))
    # time-optimal under the scaled limits: some joint uses its full scaled speed
    assert np.max(np.abs(traj.dq) / (lim.velocity * f)) == pytest.approx(1.0, abs=1e-3)


def test_accel_limits_option(robot):
    traj = bricklaying_cycle(robot, n_bricks=1, accel_limits=2.0, speed_fraction=1.0)
    assert np.abs(traj.ddq).max() <= 2.0 * (1 + 1e-9)
    assert traj.meta["acceleration_limits_rad_s2"] == [2.0] * 6


def test_trajectory_and_meta(two_bricks):
    traj = two_bricks
    assert isinstance(traj, Trajectory)
    assert traj.joint_names == tuple(f"joint_{i}" for i in range(1, 7))
    assert traj.q.shape == (traj.t.size, 6) and traj.payload_kg.shape == traj.t.shape
    np.testing.assert_allclose(np.diff(traj.t), 1e-3, rtol=1e-9)  # default 1 kHz
    meta = traj.meta
    assert meta["profile"] == "quintic" and meta["n_bricks"] == 2
    assert meta["plan"]["brick_mass"] == 3.5
    assert meta["cycle_time_s"] == pytest.approx(traj.t[-1])
    # the cycle ends where it starts, so cycles repeat
    np.testing.assert_allclose(traj.q[-1], traj.q[0], atol=1e-12)


@pytest.mark.parametrize("profile", ["quintic", "trapezoidal"])
def test_default_wall_inside_abb_endurance_envelope(robot, profile):
    # REQUIRED property: the whole default wall (12 bricks) at the default speed fraction
    traj = bricklaying_cycle(robot, profile=profile)
    rep = cycle_endurance(robot, traj)
    assert rep.ok, rep.as_table().to_string()
    assert rep.margin > 0.2  # margin for the uncertain link-mass split (see report)
    # the bending check includes the static tilting moment, which is substantial
    static = base_wrench(robot, at_rest(traj)).wrench
    assert rep.peak_torque_xy >= np.hypot(static[:, 3], static[:, 4]).max()


def test_full_speed_breaks_the_envelope(robot):
    # the check can fail: at 100 % speed the default cycle exceeds the torque-z limit
    traj = bricklaying_cycle(robot, n_bricks=1, speed_fraction=1.0)
    rep = cycle_endurance(robot, traj)
    assert not rep.ok and rep.utilisation["torque_z"] > 1.0


def test_endurance_check_by_hand():
    lim = EnduranceLimits()
    static = np.zeros((3, 6))
    static[:, 2] = 4500.0
    static[:, 3] = 1000.0
    w = static.copy()
    w[1, 0:2] = [3000.0, 3000.0]  # |F_xy| = 4243 N > 3940 N
    w[2, 2] += 1000.0
    w[2, 4] = 2000.0  # full |T_xy| = hypot(1000, 2000)
    w[0, 5] = -500.0
    rep = endurance_check(w, static, t=[0.0, 0.1, 0.2])
    assert rep.peak_force_xy == pytest.approx(math.hypot(3000, 3000))
    assert rep.peak_force_z == pytest.approx(1000.0)
    assert rep.peak_torque_xy == pytest.approx(math.hypot(1000, 2000))
    assert rep.peak_torque_z == pytest.approx(500.0)
    assert rep.t_peak == {"force_xy": 0.1, "force_z": 0.2, "torque_xy": 0.2, "torque_z": 0.0}
    assert not rep.ok
    assert rep.utilisation["force_xy"] == pytest.approx(math.hypot(3000, 3000) / lim.force_xy)
    assert rep.margin == pytest.approx(1 - math.hypot(3000, 3000) / 3940)
    assert list(rep.as_table()["limit"]) == [3940.0, 2460.0, 6850.0, 1610.0]
    # a static tilting moment alone above 6850 N m fails although nothing moves
    heavy = static.copy()
    heavy[:, 3] = 7000.0
    rep2 = endurance_check(heavy, heavy)
    assert rep2.peak_force_xy == 0.0 and not rep2.ok


def test_endurance_check_bad_input():
    with pytest.raises(ParameterError, match=r"\(N, 6\)"):
        endurance_check(np.zeros((3, 5)), np.zeros((3, 5)))
    with pytest.raises(ParameterError, match="differ in shape"):
        endurance_check(np.zeros((3, 6)), np.zeros((4, 6)))
    with pytest.raises(ParameterError, match="NaN"):
        endurance_check(np.full((3, 6), np.nan), np.zeros((3, 6)))
    with pytest.raises(ParameterError, match="t has"):
        endurance_check(np.zeros((3, 6)), np.zeros((3, 6)), t=[0.0, 1.0])


def test_profiles_differ_in_peak_base_reaction_by_the_analytic_factor(robot):
    # Axis 1 alone, 1.0 rad in T = 1.2 s, other joints fixed. With only q1 moving the
    # base torque about z is M11 ddq1 exactly (M does not depend on q1, so no velocity
    # term), so the ratio of peak |mz| is the ratio of peak accelerations for equal d, T:
    # quintic 10/sqrt(3) d/T^2 vs trapezoid (t_acc = T/3) 4.5 d/T^2, i.e. 1.2830.
    q0 = np.array([0.0, 0.5, 0.3, 0.0, 0.8, 0.0])
    q1 = q0 + np.array([1.0, 0, 0, 0, 0, 0])
    T = 1.2
    peaks = {}
    for profile, ta in (("quintic", 0.0), ("trapezoidal", T / 3)):
        seg = Segment(t_start=0.0, duration=T, q_start=q0, q_end=q1, profile=profile,
                      accel_time=ta)
        m = JointSchedule(segments=(seg,)).sample(rate_hz=1000.0)
        traj = Trajectory(t=m.t, q=m.q, dq=m.dq, ddq=m.ddq,
                          joint_names=tuple(robot.joint_names))
        peaks[profile] = np.abs(base_wrench(robot, traj).wrench[:, 5]).max()
    assert peaks["quintic"] / peaks["trapezoidal"] == pytest.approx(10 / math.sqrt(3) / 4.5,
                                                                    rel=1e-5)


@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        (dict(n_bricks=0), ParameterError, r"n_bricks must be an integer in \[1, 12\]"),
        (dict(n_bricks=13), ParameterError, r"n_bricks must be an integer in \[1, 12\]"),
        (dict(profile="sine"), ParameterError, "unknown time profile"),
        (dict(speed_fraction=0.0), ParameterError, "speed_fraction"),
        (dict(speed_fraction=1.2), ParameterError, "speed_fraction"),
        (dict(rate_hz=-1.0), ParameterError, "rate_hz"),
        (dict(accel_limits=[1.0, 1.0, 0.0, 1.0, 1.0, 1.0]), ParameterError, "accel_limits"),
        (dict(plan="wall"), ParameterError, "plan must be a WallPlan"),
        (dict(plan=WallPlan(wall_origin=(3.5, 0.0, 0.0))), IKError, "did not reach the target"),
        (dict(q_start=np.zeros(4)), ParameterError, "q_start"),
    ],
)
def test_bad_cycle_input(robot, kwargs, err, match):
    kwargs.setdefault("n_bricks", 1)
    with pytest.raises(err, match=match) as exc:
        bricklaying_cycle(robot, **kwargs)
    assert isinstance(exc.value, RbsHsdError)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(brick_mass=30.0), "exceeds the rated 40.0 kg payload"),
        (dict(brick_mass=-1.0), "brick_mass must be finite and > 0"),
        (dict(brick_length=0.0), "brick_length"),
        (dict(courses=0), "courses must be an integer >= 1"),
        (dict(bricks_per_course=2.5), "bricks_per_course must be an integer"),
        (dict(dwell_place=-0.1), "dwell_place must be finite and >= 0"),
        (dict(feeder_position=(0.3, 1.2)), "feeder_position must be 3 finite"),
        (dict(wall_yaw=float("nan")), "wall_yaw must be finite"),
    ],
)
def test_bad_wall_plan(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        WallPlan(**kwargs)
