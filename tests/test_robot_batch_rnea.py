"""Batch fixed-base Newton-Euler (robot.batch_rnea) against Pinocchio's own per-sample RNEA.

Reference: ``pin.rnea`` per sample, then ``data.liMi[j].act(data.f[j])`` summed over the
joints hanging on "universe" (Pinocchio's SE3 action, so neither the batch kinematics
nor the hand-written frame change of the "fixed-loop" method is involved).
"""

import numpy as np
import pinocchio as pin
import pytest

from rbs_base.errors import ModelError
from robot.batch_rnea import root_wrench
from robot.model import load_robot

# A tree with every supported joint type: two branches on the base, aligned and unaligned
# revolute axes (one along -z), aligned and unaligned prismatic axes, a massless link in
# the middle of a chain, and rotated placements.
_LINK = ('<link name="{n}"><inertial><origin xyz="{c}" rpy="0.1 -0.2 0.3"/>'
         '<mass value="{m}"/><inertia ixx="{i}" iyy="{i2}" izz="{i3}" ixy="0.01" ixz="-0.02" '
         'iyz="0.005"/></inertial></link>')
_JOINT = ('<joint name="{n}" type="{t}"><parent link="{p}"/><child link="{c}"/>'
          '<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{ax}"/>'
          '<limit lower="-3" upper="3" effort="1" velocity="5"/></joint>')
TREE_URDF = "<robot name='tree'>" + "".join([
    _LINK.format(n="base", c="0.1 0 0.05", m=20, i=1.0, i2=1.2, i3=1.4),
    _LINK.format(n="a1", c="0.05 0.02 0.3", m=5, i=0.3, i2=0.35, i3=0.2),
    '<link name="a2"/>',
    _LINK.format(n="a3", c="0.2 -0.05 0.01", m=3, i=0.1, i2=0.12, i3=0.15),
    _LINK.format(n="a4", c="0 0.1 0.1", m=2, i=0.05, i2=0.06, i3=0.07),
    _LINK.format(n="b1", c="-0.1 0.0 0.2", m=4, i=0.2, i2=0.25, i3=0.3),
    _LINK.format(n="b2", c="0.0 0.05 -0.1", m=1.5, i=0.04, i2=0.05, i3=0.06),
    _JOINT.format(n="ja1", t="revolute", p="base", c="a1", xyz="0 0 0.3", rpy="0 0 0",
                  ax="0 0 1"),
    _JOINT.format(n="ja2", t="revolute", p="a1", c="a2", xyz="0.1 0 0.5", rpy="0.3 0 0.2",
                  ax="0.6 0.8 0"),
    _JOINT.format(n="ja3", t="prismatic", p="a2", c="a3", xyz="0 0.2 0.1", rpy="0 0.5 0",
                  ax="0 1 0"),
    _JOINT.format(n="ja4", t="revolute", p="a3", c="a4", xyz="0.3 0 0", rpy="0 0 0",
                  ax="0 0 -1"),
    _JOINT.format(n="jb1", t="prismatic", p="base", c="b1", xyz="-0.4 0.1 0", rpy="0 0 0.7",
                  ax="0 0.6 0.8"),
    _JOINT.format(n="jb2", t="revolute", p="b1", c="b2", xyz="0 0 0.4", rpy="-0.4 0 0",
                  ax="1 0 0"),
]) + "</robot>"


def _reference(model, q, v, a):
    data = model.createData()
    roots = [j for j in range(1, model.njoints) if model.parents[j] == 0]
    out = np.empty((q.shape[0], 6))
    for i in range(q.shape[0]):
        pin.rnea(model, data, q[i], v[i], a[i])
        out[i] = sum(data.liMi[j].act(data.f[j]).vector for j in roots)
    return out


def _states(model, n, seed):
    rng = np.random.default_rng(seed)
    shape = (n, model.nv)
    return (rng.uniform(-2.5, 2.5, shape), rng.uniform(-3, 3, shape),
            rng.uniform(-20, 20, shape))


@pytest.mark.parametrize("name", ["irb4600", "ur10", "panda"])
def test_matches_pinocchio_rnea(name):
    model = load_robot(name).model
    q, v, a = _states(model, 200, seed=4)
    ref = _reference(model, q, v, a)
    got = root_wrench(model, q, v, a, block=64)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * np.abs(ref).max())


def test_tree_with_every_joint_type():
    model = pin.buildModelFromXML(TREE_URDF)
    kinds = {model.joints[j].shortname() for j in range(1, model.njoints)}
    # the URDF exercises all branches of the batch code
    assert {"JointModelRZ", "JointModelRX", "JointModelPY", "JointModelRevoluteUnaligned",
            "JointModelPrismaticUnaligned"} <= kinds
    q, v, a = _states(model, 150, seed=8)
    ref = _reference(model, q, v, a)
    np.testing.assert_allclose(root_wrench(model, q, v, a), ref, rtol=0,
                               atol=1e-9 * np.abs(ref).max())


def test_static_weight_and_zero_gravity():
    model = load_robot("irb4600").model
    q = np.random.default_rng(1).uniform(-1, 1, (5, 6))
    z = np.zeros_like(q)
    w = root_wrench(model, q, z, z)
    # at rest the base holds the moving links' weight: fz = (sum of moving masses) g
    assert np.allclose(w[:, 2], pin.computeTotalMass(model) * 9.81, rtol=1e-12)
    np.testing.assert_allclose(w[:, :2], 0.0, atol=1e-9)
    m0 = pin.Model(model)
    m0.gravity = pin.Motion.Zero()
    np.testing.assert_allclose(root_wrench(m0, q, z, z), 0.0, atol=1e-12)


def test_block_size_does_not_change_the_result():
    model = load_robot("ur10").model
    q, v, a = _states(model, 101, seed=2)
    one = root_wrench(model, q, v, a, block=1)
    np.testing.assert_allclose(root_wrench(model, q, v, a, block=40), one, rtol=1e-13,
                               atol=1e-10)
    np.testing.assert_allclose(root_wrench(model, q, v, a), one, rtol=1e-13, atol=1e-10)


def test_multi_dof_joint_is_refused():
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(j, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    q = np.zeros((2, model.nv))
    with pytest.raises(ModelError, match="ball"):
        root_wrench(model, q, q, q)
