"""The embedded IRB-4600 URDF read by an independent library (yourdfpy): same joints,
limits, masses and frame placements as Pinocchio's model; yourdfpy rejects what only it
can see (content errors in well-formed XML)."""

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from rbs_base.errors import ModelError
from robot.model import load_robot
from robot.urdf_check import check_urdf


@pytest.fixture(scope="module")
def both():
    robot = load_robot("irb4600")
    urdf = yourdfpy.URDF.load(robot.urdf_path, build_scene_graph=True, load_meshes=False,
                              load_collision_meshes=False)
    return robot, urdf


def test_joints_limits_and_mass_agree(both):
    robot, urdf = both
    assert urdf.validate()
    assert tuple(urdf.actuated_joint_names) == robot.joint_names
    joints = {j.name: j for j in urdf.robot.joints}
    for k, name in enumerate(robot.joint_names):
        lim = joints[name].limit
        assert (lim.lower, lim.upper, lim.velocity) == pytest.approx(
            (robot.limits.lower[k], robot.limits.upper[k], robot.limits.velocity[k]),
            rel=1e-12)
    masses = {link.name: link.inertial.mass for link in urdf.robot.links if link.inertial}
    assert sum(masses.values()) == pytest.approx(450.0)  # 435 kg arm + 15 kg gripper
    assert masses["gripper"] == pytest.approx(15.0)
    assert {"flange", "tool0", "tool", "gripper", "base"} <= set(urdf.link_map)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_forward_kinematics_agrees_with_pinocchio(both, seed):
    robot, urdf = both
    q = np.random.default_rng(seed).uniform(-1.5, 1.2, 6)
    urdf.update_cfg(q)
    data = robot.create_data()
    pin.forwardKinematics(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    for frame in ("link_3", "link_6", "tool0", "tool"):
        ref = urdf.get_transform(frame, "base_link")
        got = data.oMf[robot.model.getFrameId(frame)].homogeneous
        np.testing.assert_allclose(got, ref, atol=1e-12)


@pytest.mark.parametrize("text, match", [
    ("<link name='a'><inertial><mass value='abc'/></inertial></link>", "abc"),
    ("<link name='a'/><link name='b'/><joint name='j' type='revolute'><parent link='a'/>"
     "<child link='b'/><origin xyz='0 0'/><axis xyz='0 0 1'/></joint>", "broadcast"),
])
def test_content_errors_are_reported_by_yourdfpy(tmp_path, text, match):
    p = tmp_path / "bad.urdf"
    p.write_text(f"<robot name='x'>{text}</robot>")  # well-formed XML
    with pytest.raises(ModelError, match=match) as e:
        check_urdf(p)
    assert "does not parse" in str(e.value) and str(p) in str(e.value)
