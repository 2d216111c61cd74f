"""Base reaction wrench: static equilibrium, momentum balance, method agreement, payloads.

Reference values come from an independent forward kinematics written here from the URDF
XML (rpy/xyz composition and Rodrigues rotations, no Pinocchio), and from Newton's law
for the whole robot (the platform's force = sum m_i (a_ci - g)).
"""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from rbs_base.errors import LimitError, ModelError, ParameterError
from robot.fourier import fourier_trajectory
from robot.model import load_robot
from robot.payload import Payload
from robot.trajectory import Trajectory
from robot.wrench import base_wrench, iter_base_wrench

G = 9.81


# ---------------------------------------------------------------- independent URDF FK
def _rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _rot(axis, angle):
    u = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _vec(s, default="0 0 0"):
    return np.array([float(x) for x in (s or default).split()])


class HandFK:
    """Link frames and COMs from the URDF XML alone."""

    def __init__(self, path):
        root = ET.parse(path).getroot()
        self.mass, self.com = {}, {}
        for link in root.findall("link"):
            inert = link.find("inertial")
            m, c = 0.0, np.zeros(3)
            if inert is not None:
                m = float(inert.find("mass").get("value"))
                o = inert.find("origin")
                c = _vec(o.get("xyz")) if o is not None else np.zeros(3)
            self.mass[link.get("name")] = m
            self.com[link.get("name")] = c
        self.joints = []
        for j in root.findall("joint"):
            o = j.find("origin")
            ax = j.find("axis")
            self.joints.append(dict(
                name=j.get("name"), type=j.get("type"), parent=j.find("parent").get("link"),
                child=j.find("child").get("link"),
                xyz=_vec(o.get("xyz")) if o is not None else np.zeros(3),
                rpy=_vec(o.get("rpy")) if o is not None else np.zeros(3),
                axis=_vec(ax.get("xyz")) if ax is not None else np.array([1.0, 0, 0])))
        children = {j["child"] for j in self.joints}
        self.root = next(n for n in self.mass if n not in children)
        self.moving = [j["name"] for j in self.joints if j["type"] != "fixed"]

    def frames(self, q):
        qd = dict(zip(self.moving, q, strict=True))
        pose = {self.root: (np.eye(3), np.zeros(3))}
        pending = list(self.joints)
        while pending:
            for j in list(pending):
                if j["parent"] in pose:
                    r, p = pose[j["parent"]]
                    rj = r @ _rpy(*j["rpy"])
                    pj = p + r @ j["xyz"]
                    if j["type"] in ("revolute", "continuous"):
                        rj = rj @ _rot(j["axis"], qd[j["name"]])
                    elif j["type"] == "prismatic":
                        pj = pj + rj @ (j["axis"] * qd[j["name"]])
                    pose[j["child"]] = (rj, pj)
                    pending.remove(j)
        return pose

    def coms(self, q):
        pose = self.frames(q)
        return {n: pose[n][1] + pose[n][0] @ self.com[n] for n in self.mass}

    def static_wrench(self, q, extra=()):
        """Wrench the support exerts at rest: F = M g z, moment = sum c_i x (m_i g z).
        ``extra``: (mass, link, point in link frame) point masses."""
        pose = self.frames(q)
        c = self.coms(q)
        items = [(self.mass[n], c[n]) for n in self.mass]
        items += [(m, pose[link][1] + pose[link][0] @ np.asarray(pt)) for m, link, pt in extra]
        f = np.zeros(3)
        mom = np.zeros(3)
        for m, ci in items:
            fi = np.array([0.0, 0.0, m * G])
            f += fi
            mom += np.cross(ci, fi)
        return np.concatenate([f, mom])


@pytest.fixture(scope="module")
def irb():
    return load_robot("irb4600")


@pytest.fixture(scope="module")
def ur10():
    return load_robot("ur10")


def _static(q):
    q = np.atleast_2d(q)
    z = np.zeros_like(q)
    return Trajectory(t=np.arange(q.shape[0], dtype=float), q=q, dq=z, ddq=z)


def _random(robot, n, seed):
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.limits.lower, -np.pi)
    hi = np.minimum(robot.limits.upper, np.pi)
    q = rng.uniform(lo, hi, (n, robot.n_joints))
    return Trajectory(t=np.arange(n) * 1e-3, q=q, dq=rng.uniform(-3, 3, q.shape),
                      ddq=rng.uniform(-20, 20, q.shape))


# ---------------------------------------------------------------------------- static
@pytest.mark.parametrize("method", ["fixed", "freeflyer"])
def test_static_irb4600_matches_hand_statics(irb, method):
    fk = HandFK(irb.urdf_path)
    rng = np.random.default_rng(3)
    qs = np.vstack([np.zeros(6), rng.uniform(-1.5, 1.2, (4, 6))])
    w = base_wrench(irb, _static(qs), method=method).wrench
    assert sum(fk.mass.values()) == pytest.approx(450.0)
    for i, q in enumerate(qs):
        ref = fk.static_wrench(q)
        assert w[i, 2] == pytest.approx(450.0 * G, rel=1e-9)
        np.testing.assert_allclose(w[i, :2], 0.0, atol=1e-9)
        np.testing.assert_allclose(w[i, 3:], ref[3:], rtol=1e-9, atol=1e-9 * 450 * G)


def test_static_q0_by_hand(irb):
    # At q = 0 all link frames are parallel; lever arms along x, from the URDF numbers:
    # link origins x: base 0, l1 0, l2 .175, l3 .175, l4 .175, l5 1.445, l6 1.58; gripper COM
    # 0.08 m along tool0 z = link_6 +x.
    xs = {"base_link": -0.095, "link_1": 0.070, "link_2": 0.175 + 0.001,
          "link_3": 0.175 + 0.055, "link_4": 0.175 + 0.885, "link_5": 1.445,
          "link_6": 1.58 - 0.026, "gripper": 1.58 + 0.08}
    ms = {"base_link": 90, "link_1": 155, "link_2": 55, "link_3": 83, "link_4": 42,
          "link_5": 8, "link_6": 2, "gripper": 15}
    my_ref = -G * sum(ms[k] * xs[k] for k in ms)
    w = base_wrench(irb, _static(np.zeros(6))).wrench[0]
    assert w[4] == pytest.approx(my_ref, rel=1e-9)


@pytest.mark.parametrize("method", ["fixed", "freeflyer"])
def test_static_with_payload(irb, method):
    fk = HandFK(irb.urdf_path)
    # brick COM 5 cm along the tool z: the "tool" frame is 0.16 m along tool0 z
    p = Payload.brick(mass=3.5, com=(0.0, 0.0, 0.05))
    rng = np.random.default_rng(5)
    qs = rng.uniform(-1.5, 1.2, (3, 6))
    w = base_wrench(irb, _static(qs), payload=p, method=method).wrench
    for i, q in enumerate(qs):
        ref = fk.static_wrench(q, extra=[(3.5, "tool", (0, 0, 0.05))])
        assert w[i, 2] == pytest.approx(453.5 * G, rel=1e-9)
        np.testing.assert_allclose(w[i], ref, rtol=1e-9, atol=1e-9 * 453.5 * G)


def test_static_ur10(ur10):
    fk = HandFK(ur10.urdf_path)
    q = np.array([0.3, -1.0, 1.2, -0.4, 0.9, 0.1])
    w = base_wrench(ur10, _static(q)).wrench[0]
    ref = fk.static_wrench(q)
    assert w[2] == pytest.approx(sum(fk.mass.values()) * G, rel=1e-9)
    np.testing.assert_allclose(w, ref, rtol=1e-9, atol=1e-9 * ref[2])


def test_zero_gravity_at_rest_is_zero(irb):
    w = base_wrench(irb, _static(np.full(6, 0.3)), gravity=0.0).wrench
    np.testing.assert_allclose(w, 0.0, atol=1e-12)


# --------------------------------------------------------------------------- dynamics
@pytest.mark.parametrize("name", ["irb4600", "ur10"])
def test_fixed_and_freeflyer_agree_on_random_states(name, irb, ur10):
    robot = irb if name == "irb4600" else ur10
    tr = _random(robot, 300, seed=11)
    # three computations: batch NumPy Newton-Euler + base weight, Pinocchio's free-flyer
    # RNEA in C++, and per-sample fixed-base pin.rnea with data.f[1] moved by hand
    wf = base_wrench(robot, tr, method="fixed").wrench
    wff = base_wrench(robot, tr, method="freeflyer").wrench
    wloop = base_wrench(robot, tr, method="fixed-loop").wrench
    scale = np.abs(wff).max()
    np.testing.assert_allclose(wf, wff, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(wloop, wff, rtol=0, atol=1e-9 * scale)


def test_force_is_rate_of_linear_momentum(irb):
    # F_platform = sum_i m_i (a_ci + g z), with a_ci from central differences of the hand FK
    a = np.array([[0.4, 0.1], [0.3, -0.1], [0.25, 0.1], [0.5, 0.2], [0.4, 0.0], [0.6, 0.1]])
    phi = np.zeros_like(a) + 0.3
    t = np.linspace(0.0, 2.0, 21)
    omega = 2 * np.pi / 2.0
    q0 = np.array([0.0, 0.5, -0.8, 0.0, 0.4, 0.0])
    tr = fourier_trajectory(q0=q0, a=a, phi=phi, omega=omega, t=t)
    w = base_wrench(irb, tr).wrench
    fk = HandFK(irb.urdf_path)
    h = 1e-4
    for i in range(0, t.size, 5):
        trs = fourier_trajectory(q0=q0, a=a, phi=phi, omega=omega, t=t[i] + np.array([-h, 0, h]))
        cs = [fk.coms(q) for q in trs.q]
        acc = sum(fk.mass[n] * (cs[0][n] - 2 * cs[1][n] + cs[2][n]) / h**2 for n in fk.mass)
        ref = acc + np.array([0, 0, 450.0 * G])
        np.testing.assert_allclose(w[i, :3], ref, rtol=0, atol=2e-3 * 450 * G * 1e-2)


def test_chunked_equals_whole(irb):
    tr = _random(irb, 257, seed=2)
    whole = base_wrench(irb, tr, chunk=10_000).wrench
    parts = list(iter_base_wrench(irb, tr, chunk=50))
    assert [p.t.size for p in parts] == [50] * 5 + [7]
    np.testing.assert_array_equal(np.concatenate([p.wrench for p in parts]), whole)
    np.testing.assert_array_equal(np.concatenate([p.t for p in parts]), tr.t)


# --------------------------------------------------------------------------- payloads
@pytest.mark.parametrize("method", ["fixed", "freeflyer", "fixed-loop"])
def test_payload_step_appears_in_wrench(irb, method):
    fk = HandFK(irb.urdf_path)
    q = np.tile([0.2, 0.4, -0.3, 0.1, 0.5, 0.0], (6, 1))
    pk = np.array([0, 0, 0, 3.5, 3.5, 0])
    tr = Trajectory(t=np.arange(6.0), q=q, dq=np.zeros_like(q), ddq=np.zeros_like(q),
                    payload_kg=pk)
    w = base_wrench(irb, tr, method=method).wrench
    step = w[3] - w[2]
    # point-mass step at the tool frame (brick COM at the TCP): independent statics
    ref = fk.static_wrench(q[0], extra=[(3.5, "tool", (0, 0, 0))]) - fk.static_wrench(q[0])
    assert step[2] == pytest.approx(3.5 * G, rel=1e-9)
    np.testing.assert_allclose(step, ref, rtol=1e-9, atol=1e-9 * 450 * G)
    np.testing.assert_allclose(w[5], w[0], rtol=0, atol=1e-9 * 450 * G)


def test_payload_capacity_enforced(irb):
    tr = _static(np.zeros((2, 6)))
    base_wrench(irb, tr, payload=Payload.brick(mass=25.0))
    with pytest.raises(LimitError, match="25 kg"):
        base_wrench(irb, tr, payload=Payload.brick(mass=25.5))


# -------------------------------------------------------------------------- bad input
def test_bad_arguments(irb):
    tr = _static(np.zeros((2, 6)))
    with pytest.raises(ParameterError, match="method"):
        base_wrench(irb, tr, method="euler")
    with pytest.raises(ParameterError, match="gravity"):
        base_wrench(irb, tr, gravity=-1.0)
    with pytest.raises(ModelError, match="7 joints"):
        base_wrench(irb, _static(np.zeros((2, 7))))
    neg = Trajectory(t=tr.t, q=tr.q, dq=tr.dq, ddq=tr.ddq, payload_kg=np.array([0.0, -1.0]))
    with pytest.raises(ParameterError, match="negative"):
        base_wrench(irb, neg)


def test_to_dataframe_columns(irb):
    w = base_wrench(irb, _static(np.zeros((3, 6))))
    df = w.to_dataframe()
    assert list(df.columns) == ["t", "fx", "fy", "fz", "mx", "my", "mz"]
    np.testing.assert_array_equal(df["fz"].to_numpy(), w.wrench[:, 2])
