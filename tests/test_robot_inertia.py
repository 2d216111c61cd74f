"""The robot's composite inertia over a trajectory against Pinocchio's own sums of each
body's inertia placed by forward kinematics (oMi[j].act(inertias[j])), with and without
the payload the trajectory holds."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robot.bricklaying import bricklaying_cycle
from robot.inertia import robot_inertia
from robot.model import load_robot
from robot.payload import Payload, attach_payload


@pytest.fixture(scope="module")
def robot():
    return load_robot("irb4600")


def _pinocchio_sum(r, q):
    data = r.model.createData()
    pin.forwardKinematics(r.model, data, q)
    Y = pin.Inertia(r.model.inertias[0])
    for j in range(1, r.model.njoints):
        Y = Y + data.oMi[j].act(r.model.inertias[j])
    return Y


def test_composite_inertia_equals_pinocchio_over_the_cycle(robot):
    cyc = bricklaying_cycle(robot, n_bricks=1)
    ks = np.linspace(0, cyc.n_samples - 1, 20).astype(int)
    ri = robot_inertia(robot, cyc.q[ks], payload_kg=cyc.payload_kg[ks])
    seen = set()
    for i, k in enumerate(ks):
        m = float(cyc.payload_kg[k])
        r = robot if m == 0 else attach_payload(robot, Payload.brick().with_mass(m))
        Y = _pinocchio_sum(r, cyc.q[k])
        assert ri.mass[i] == pytest.approx(Y.mass, rel=1e-12)
        np.testing.assert_allclose(ri.com[i], Y.lever, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ri.inertia[i], Y.inertia, rtol=0, atol=1e-10)
        np.testing.assert_allclose(ri.spatial(i), Y.matrix(), rtol=0, atol=1e-9)
        seen.add(m > 0)
    assert seen == {True, False}        # samples with and without the brick
    assert ri.mass.min() == pytest.approx(robot.total_mass, rel=1e-12)
