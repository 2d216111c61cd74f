"""Robot loading, URDF validation, limits and payload attachment."""

import numpy as np
import pinocchio as pin
import pytest

from rbs_base.errors import InputFileError, LimitError, ModelError, ParameterError
from robot.limits import JointLimits
from robot.model import load_robot
from robot.payload import Payload, attach_payload, detach_payload, payload_capacity
from robot.urdf_check import check_urdf

GOOD_LINK = """<link name="{name}"><inertial><origin xyz="0 0 0.1"/><mass value="{m}"/>
<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="0" iyz="0"/></inertial></link>"""


def _urdf(tmp_path, *, arm_mass=2.0, inertia=(0.1, 0.1, 0.1, 0.0), name="bad.urdf",
          extra_links="", extra_joints="", text=None):
    """Two-link arm: world (no mass) -> fixed -> base (5 kg) -> revolute -> arm -> fixed -> tool0."""
    ixx, iyy, izz, ixy = inertia
    body = text or f"""<?xml version="1.0"?>
<robot name="toy">
  <link name="world"/>
  {GOOD_LINK.format(name="base", m=5.0, ixx=0.1, iyy=0.1, izz=0.1, ixy=0)}
  {GOOD_LINK.format(name="arm", m=arm_mass, ixx=ixx, iyy=iyy, izz=izz, ixy=ixy)}
  <link name="tool0"/>
  {extra_links}
  <joint name="fix" type="fixed"><parent link="world"/><child link="base"/></joint>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="2"/></joint>
  <joint name="arm-tool0" type="fixed"><parent link="arm"/><child link="tool0"/>
    <origin xyz="0.5 0 0"/></joint>
  {extra_joints}
</robot>"""
    p = tmp_path / name
    p.write_text(body)
    return p


# ------------------------------------------------------------------------------ loading
def test_irb4600_embedded():
    r = load_robot()
    assert r.source == "irb4600" and r.name == "irb4600_40_255"
    assert r.n_joints == 6 and r.joint_names == tuple(f"joint_{i}" for i in range(1, 7))
    assert r.tool_frame == "tool" and r.base_link == "base_link"
    # 435 kg arm (90 kg of it the base link, in 'universe') + 15 kg gripper
    assert r.base_inertia.mass == pytest.approx(90.0)
    assert r.total_mass == pytest.approx(450.0, rel=1e-12)
    assert pin.computeTotalMass(r.model) == pytest.approx(360.0)
    # reference/irb4600.md section 2 (deg -> rad, deg/s -> rad/s)
    np.testing.assert_allclose(r.limits.velocity, np.deg2rad([175, 175, 175, 250, 250, 360]),
                               atol=1e-4)
    np.testing.assert_allclose(r.limits.lower, np.deg2rad([-180, -90, -180, -400, -125, -400]),
                               atol=1e-4)
    np.testing.assert_allclose(r.limits.upper, np.deg2rad([180, 150, 75, 400, 120, 400]),
                               atol=1e-4)
    np.testing.assert_array_equal(r.limits.acceleration, [10, 10, 10, 20, 20, 20])
    assert r.create_data().oMi is not None


def test_tool_frame_is_016_m_beyond_tool0():
    r = load_robot()
    d = r.create_data()
    pin.framesForwardKinematics(r.model, d, np.zeros(6))
    t0 = d.oMf[r.model.getFrameId("tool0")].translation
    tcp = d.oMf[r.tool_frame_id].translation
    # tool0 z = +x of link_6 at q = 0; the flange is at (1.580, 0, 1.765)
    np.testing.assert_allclose(t0, [1.580, 0, 1.765], atol=1e-12)
    np.testing.assert_allclose(tcp - t0, [0.16, 0, 0], atol=1e-12)


def test_acceleration_override():
    r = load_robot("irb4600", acceleration_limits=[12, 12, 12, 25, 25, 25])
    np.testing.assert_array_equal(r.limits.acceleration, [12, 12, 12, 25, 25, 25])
    assert load_robot(acceleration_limits=30.0).limits.acceleration.tolist() == [30.0] * 6


@pytest.mark.parametrize("name,n,tool", [("ur10", 6, "tool0"), ("panda", 9, "panda_hand_tcp")])
def test_example_robot_data(name, n, tool):
    r = load_robot(name)
    assert r.n_joints == n and r.tool_frame == tool and r.source == name
    assert "example-robot-data" in r.urdf_path
    # default accelerations: velocity / 0.3 s
    np.testing.assert_allclose(r.limits.acceleration, r.limits.velocity / 0.3)
    assert r.total_mass > 0


def test_load_by_path_and_tool_frame(tmp_path):
    p = _urdf(tmp_path, name="toy.urdf")
    r = load_robot(p)
    assert r.tool_frame == "tool0" and r.base_link == "world"
    assert r.total_mass == pytest.approx(7.0)
    assert load_robot(str(p), tool_frame="arm").tool_frame == "arm"


def test_unknown_sources():
    with pytest.raises(ModelError, match="not an example-robot-data robot"):
        load_robot("no_such_robot_xyz")
    with pytest.raises(InputFileError, match="not found"):
        load_robot("/nonexistent/robot.urdf")


# --------------------------------------------------------------------------- bad URDFs
def test_zero_mass_fixed_frames_accepted(tmp_path):
    check_urdf(_urdf(tmp_path))  # world and tool0 carry no mass


def test_malformed_urdf(tmp_path):
    p = _urdf(tmp_path, text="<robot name='x'><link name='a'></robot")
    with pytest.raises(ModelError, match="does not parse") as e:
        load_robot(p)
    assert str(p) in str(e.value)


def test_not_a_robot(tmp_path):
    with pytest.raises(ModelError, match="not a URDF"):
        load_robot(_urdf(tmp_path, text="<html></html>"))


def test_massless_moving_link(tmp_path):
    p = _urdf(tmp_path, arm_mass=0.0, inertia=(0, 0, 0, 0))
    with pytest.raises(ModelError, match="'arm'.*no mass") as e:
        load_robot(p)
    assert str(p) in str(e.value) and "j1" in str(e.value)


def test_negative_mass(tmp_path):
    with pytest.raises(ModelError, match=r"link 'arm': negative mass -2"):
        load_robot(_urdf(tmp_path, arm_mass=-2.0))


def test_inertia_not_positive_semidefinite(tmp_path):
    with pytest.raises(ModelError, match="'arm'.*not positive semidefinite"):
        load_robot(_urdf(tmp_path, inertia=(0.1, -0.1, 0.1, 0.0)))
    # positive diagonal but a large product of inertia: eigenvalue 0.1 - 0.3 < 0
    with pytest.raises(ModelError, match="'arm'.*not positive semidefinite"):
        load_robot(_urdf(tmp_path, inertia=(0.1, 0.1, 0.1, 0.3)))


def test_inertia_triangle_inequality(tmp_path):
    # 0.1 + 0.1 < 0.5: positive definite but no physical body has it
    with pytest.raises(ModelError, match="'arm'.*triangle inequality"):
        load_robot(_urdf(tmp_path, inertia=(0.1, 0.1, 0.5, 0.0)))


def test_missing_tool_frame(tmp_path):
    p = _urdf(tmp_path)
    with pytest.raises(ModelError, match="tool frame 'gripper_tcp' not found") as e:
        load_robot(p, tool_frame="gripper_tcp")
    assert str(p) in str(e.value)
    with pytest.raises(ModelError, match="tool frame 'tcp' not found"):
        load_robot("irb4600", tool_frame="tcp")


def test_joint_limits_validation():
    with pytest.raises(ModelError, match="lower limit"):
        JointLimits(lower=[1.0], upper=[0.0], velocity=[1.0], acceleration=[1.0])
    with pytest.raises(ModelError, match="non-positive velocity"):
        JointLimits(lower=[0.0], upper=[1.0], velocity=[0.0], acceleration=[1.0])
    with pytest.raises(ModelError, match="same length"):
        JointLimits(lower=[0.0, 0.0], upper=[1.0], velocity=[1.0], acceleration=[1.0])


# ---------------------------------------------------------------------------- payloads
def test_box_inertia_by_hand():
    p = Payload.box(12.0, size=(0.3, 0.2, 0.1))
    np.testing.assert_allclose(np.diag(p.inertia), [12 / 12 * (0.04 + 0.01),
                                                    12 / 12 * (0.09 + 0.01),
                                                    12 / 12 * (0.09 + 0.04)])
    b = Payload.brick()
    assert b.mass == 3.5 and b.name == "brick"
    np.testing.assert_allclose(b.with_mass(7.0).inertia, 2 * b.inertia)


def test_bad_payloads():
    with pytest.raises(ParameterError, match="negative mass"):
        Payload.box(-1.0)
    with pytest.raises(ParameterError, match="not positive semidefinite"):
        Payload(mass=1.0, inertia=np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(ParameterError, match="com"):
        Payload(mass=1.0, com=[0, 0])


def test_attach_detach_round_trip():
    r = load_robot()
    p = Payload.brick(mass=10.0, com=(0.01, -0.02, 0.05))
    ra = attach_payload(r, p)
    assert ra.total_mass == pytest.approx(460.0) and ra.payload_mass == 10.0
    assert r.total_mass == pytest.approx(450.0)  # original unchanged
    # payload COM in the world at q = 0, by hand: tool frame at (1.74, 0, 1.765) with
    # tool z = world x, tool x = world -z (rotation +pi/2 about y)
    j6 = r.model.frames[r.tool_frame_id].parentJoint
    d = ra.create_data()
    pin.forwardKinematics(ra.model, d, np.zeros(6))
    y_added = d.oMi[j6].act(ra.model.inertias[j6]).toDynamicParameters() - \
        d.oMi[j6].act(r.model.inertias[j6]).toDynamicParameters()
    com_world = y_added[1:4] / y_added[0]
    np.testing.assert_allclose(y_added[0], 10.0)
    np.testing.assert_allclose(com_world, [1.74 + 0.05, -0.02, 1.765 - 0.01], atol=1e-12)
    rd = detach_payload(ra)
    assert rd.payload is None
    for j in range(r.model.njoints):
        np.testing.assert_allclose(rd.model.inertias[j].toDynamicParameters(),
                                   r.model.inertias[j].toDynamicParameters(), atol=1e-12)
    with pytest.raises(ModelError, match="already holds"):
        attach_payload(ra, p)


def test_capacity_irb4600():
    r = load_robot()
    assert payload_capacity(r) == pytest.approx(25.0)  # 40 kg rated - 15 kg gripper
    attach_payload(r, Payload.point(25.0))
    with pytest.raises(LimitError, match="exceeds the capacity"):
        attach_payload(r, Payload.point(25.01))
    assert payload_capacity(load_robot("ur10")) == float("inf")


def test_continuous_joint_refused(tmp_path):
    p = _urdf(tmp_path)
    p.write_text(p.read_text().replace('type="revolute"', 'type="continuous"'))
    with pytest.raises(ModelError, match="joint 'j1' has 2 coordinates"):
        load_robot(p)
