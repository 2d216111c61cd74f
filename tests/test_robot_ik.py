"""Inverse kinematics (robot.ik): targets from forward kinematics of known configurations,
branch preference, joint limits, unreachable targets, bad input."""

import numpy as np
import pinocchio as pin
import pytest

from rbs_base.errors import ModelError, ParameterError, RbsHsdError
from robot.ik import IKError, solve_ik, tool_pose
from robot.model import load_robot


@pytest.fixture(scope="module")
def robot():
    return load_robot("irb4600")


def _fk(model, q, frame="tool"):
    # forward kinematics straight from Pinocchio, independent of robot.ik
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return pin.SE3(data.oMf[model.getFrameId(frame)])


def _errors(a: pin.SE3, b: pin.SE3):
    return (np.linalg.norm(a.translation - b.translation),
            np.linalg.norm(pin.log3(a.rotation.T @ b.rotation)))


def _random_q(rng, n):
    # elbow-up working region of the IRB-4600, away from the q5 = 0 wrist singularity
    lo = np.array([-2.5, -0.3, -0.6, -2.0, 0.4, -2.0])
    hi = np.array([2.5, 1.0, 0.8, 2.0, 1.8, 2.0])
    return rng.uniform(lo, hi, size=(n, 6))


def test_reaches_targets_from_forward_kinematics(robot):
    rng = np.random.default_rng(1)
    for q_true in _random_q(rng, 12):
        target = _fk(robot.model, q_true)
        q_init = q_true + rng.normal(scale=0.15, size=6)
        res = solve_ik(robot, target=target, q_init=q_init)
        pos, rot = _errors(_fk(robot.model, res.q), target)
        assert res.converged
        assert pos < 1e-6 and rot < 1e-6
        assert res.position_error < 1e-6 and res.orientation_error < 1e-6
        assert np.all(res.q >= robot.limits.lower) and np.all(res.q <= robot.limits.upper)


def test_position_and_rotation_form_matches_se3_form(robot):
    q_true = np.array([0.4, 0.3, 0.2, 0.5, 1.0, -0.3])
    target = _fk(robot.model, q_true)
    a = solve_ik(robot, target=target, q_init=np.zeros(6) + 0.1)
    b = solve_ik(robot, position=target.translation, rotation=target.rotation,
                 q_init=np.zeros(6) + 0.1)
    np.testing.assert_allclose(a.q, b.q, atol=1e-9)


def test_prefers_the_branch_of_q_init(robot):
    # the same tool pose reached elbow-up (q3 ~ 0.4) and with the wrist flipped
    # (q4 + pi, -q5, q6 + pi): IK from a seed near each returns that one
    q_a = np.array([0.2, 0.4, 0.4, 0.3, 0.9, 0.1])
    q_b = q_a + np.array([0.0, 0.0, 0.0, np.pi, 0.0, np.pi])
    q_b[4] = -q_a[4]
    target = _fk(robot.model, q_a)
    pos, rot = _errors(_fk(robot.model, q_b), target)
    assert pos < 1e-12 and rot < 1e-9  # the two really are the same pose
    for q_ref in (q_a, q_b):
        res = solve_ik(robot, target=target, q_init=q_ref + 0.05)
        np.testing.assert_allclose(res.q, q_ref, atol=1e-6)


def test_tool_pose_is_forward_kinematics(robot):
    q = np.array([0.1, 0.2, -0.3, 0.4, 0.5, 0.6])
    pos, rot = _errors(tool_pose(robot, q), _fk(robot.model, q))
    assert pos < 1e-12 and rot < 1e-12
    # zero pose by hand (reference/irb4600.md section 1): flange at (1.580, 0, 1.765),
    # tool 0.16 m further along tool0 z = base x
    np.testing.assert_allclose(tool_pose(robot, np.zeros(6)).translation, [1.74, 0.0, 1.765],
                               atol=1e-12)


def test_tool_z_down_target_in_front(robot):
    # a typical brick-laying pose: tool z pointing down, 1.5 m in front, at base height
    rot = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    res = solve_ik(robot, position=[1.5, 0.2, 0.0], rotation=rot,
                   q_init=[0.1, 0.3, 0.3, 0.0, 1.0, 0.0])
    pose = _fk(robot.model, res.q)
    np.testing.assert_allclose(pose.translation, [1.5, 0.2, 0.0], atol=1e-6)
    np.testing.assert_allclose(pose.rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-6)


def test_unreachable_target_fails_clearly(robot):
    # 3.5 m from the shoulder: beyond the 2.55 m reach plus the 0.3 m tool
    with pytest.raises(IKError) as exc:
        solve_ik(robot, position=[3.5, 0.0, 0.5], q_init=np.zeros(6), n_restarts=3)
    msg = str(exc.value)
    assert "[3.5, 0.0, 0.5]" in msg and "residual" in msg and "'tool'" in msg
    assert isinstance(exc.value, RbsHsdError) and isinstance(exc.value, ValueError)
    res = solve_ik(robot, position=[3.5, 0.0, 0.5], q_init=np.zeros(6), n_restarts=2,
                   raise_on_failure=False)
    assert not res.converged and res.position_error > 0.5


def test_joint_limits_are_respected():
    # restrict axis 1 to +-0.5 rad; a target that needs q1 = 1.0 is then out of reach
    model = pin.buildModelFromUrdf(str(load_robot("irb4600").urdf_path))
    model.lowerPositionLimit[0], model.upperPositionLimit[0] = -0.5, 0.5
    q_true = np.array([1.0, 0.3, 0.3, 0.0, 1.0, 0.0])
    target = _fk(model, q_true)
    with pytest.raises(IKError, match="within the joint limits"):
        solve_ik(model, target=target, q_init=np.array([0.4, 0.3, 0.3, 0.0, 1.0, 0.0]),
                 n_restarts=4)
    # inside the limits the same model solves it
    q_ok = np.array([0.45, 0.3, 0.3, 0.0, 1.0, 0.0])
    res = solve_ik(model, target=_fk(model, q_ok), q_init=q_ok + 0.03)
    assert res.converged and abs(res.q[0]) <= 0.5


def test_other_robot_from_example_robot_data():
    ur10 = load_robot("ur10")
    q_true = np.array([0.3, -1.2, 1.4, -0.8, 1.2, 0.4])
    target = _fk(ur10.model, q_true, ur10.tool_frame)
    res = solve_ik(ur10, target=target, q_init=q_true + 0.1)
    pos, rot = _errors(_fk(ur10.model, res.q, ur10.tool_frame), target)
    assert pos < 1e-6 and rot < 1e-6


@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        (dict(q_init=np.zeros(5)), ParameterError, "q_init must be 6"),
        (dict(q_init=np.array([0, 0, 2.0, 0, 0, 0])), ParameterError, "outside the limits"),
        (dict(rotation=np.diag([1.0, 1.0, 2.0])), ParameterError, "not a proper rotation"),
        (dict(rotation=np.diag([1.0, 1.0, -1.0])), ParameterError, "not a proper rotation"),
        (dict(position=[1.0, 0.0]), ParameterError, "3 finite numbers"),
        (dict(target=pin.SE3.Identity()), ParameterError, "not both"),
        (dict(tool_frame="nope"), ModelError, "no frame named 'nope'"),
        (dict(damping=0.0), ParameterError, "damping"),
        (dict(max_iter=0), ParameterError, "max_iter must be an integer >= 1"),
        (dict(max_iter=2.5), ParameterError, "max_iter must be an integer"),
        (dict(n_restarts=-1), ParameterError, "n_restarts must be an integer >= 0"),
    ],
)
def test_bad_input(robot, kwargs, err, match):
    base = dict(position=[1.5, 0.0, 0.5], q_init=np.zeros(6))
    base.update(kwargs)
    with pytest.raises(err, match=match):
        solve_ik(robot, **base)


def test_bad_robot_object():
    with pytest.raises(ModelError, match="RobotModel or a pinocchio.Model"):
        solve_ik("irb4600", position=[1.0, 0.0, 1.0], q_init=np.zeros(6))
    with pytest.raises(ParameterError, match="no IK target"):
        solve_ik(load_robot("irb4600"), q_init=np.zeros(6))
