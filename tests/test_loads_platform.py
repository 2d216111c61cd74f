"""Platform TOML, reduction of the robot wrench to the leg plane, leg loads.

Reference values: hand statics (sum of forces and moments about the leg-plane centre).
"""

import math
from pathlib import Path

import numpy as np
import pytest

from loads.legloads import LEG_COLUMNS, leg_loads, platform_loads
from machine.platform import MassItem, Platform, default_platform, load_platform
from rbs_base.errors import InputFileError, ParameterError

G = 9.81
DEFAULT_TOML = Path(__file__).resolve().parents[1] / "machine" / "data" / "platform.toml"


def test_default_platform():
    p = default_platform()
    assert load_platform() is p
    assert p.mass == pytest.approx(sum(m.mass for m in p.masses))
    assert 2000.0 < p.mass < 6000.0  # "a tracked platform of a few tonnes"
    assert len(set(p.inclination)) == 1 and p.inclination[0] == pytest.approx(math.radians(10))
    d_t, d_l = p.transverse_spacing, p.longitudinal_spacing
    np.testing.assert_allclose(p.leg_xy, [[d_l / 2, d_t / 2], [d_l / 2, -d_t / 2],
                                          [-d_l / 2, d_t / 2], [-d_l / 2, -d_t / 2]])
    com = sum(m.mass * np.array(m.com) for m in p.masses) / p.mass
    np.testing.assert_allclose(p.com, com)
    np.testing.assert_allclose(np.linalg.norm(p.axis_directions, axis=1), 1.0)
    np.testing.assert_allclose(p.axis_directions[:, 2], math.cos(math.radians(10)))


def test_loading_the_shipped_file_by_path_gives_the_same_platform():
    p = load_platform(DEFAULT_TOML)
    q = default_platform()
    assert p.to_dict() | {"source": ""} == q.to_dict() | {"source": ""}


def _platform(**kw):
    args = dict(transverse_spacing=2.0, longitudinal_spacing=3.0, inclination=(0.0,) * 4,
                lean_azimuth=(0.0,) * 4, stiffness_weights=(1.0,) * 4,
                base_position=(0.0, 0.0, 0.0), masses=(MassItem("none", 0.0, (0.0, 0.0, 0.0)),))
    args.update(kw)
    return Platform(**args)


def test_static_robot_and_platform_weight_by_hand():
    # Robot of mass m at rest with its COM at r = (0.3, -0.2) from its base, base at p;
    # platform mass M at c. Legs must carry (m + M) g and balance both moments.
    m, M = 450.0, 2000.0
    r = np.array([0.3, -0.2])
    p = np.array([-0.4, 0.1, 0.5])
    c = np.array([0.2, 0.05, -0.3])
    plat = _platform(base_position=tuple(p), masses=(MassItem("body", M, tuple(c)),),
                     inclination=(0.2,) * 4)
    # Platform-on-robot wrench at the base origin holding the robot still.
    wrench = np.array([0.0, 0.0, m * G, r[1] * m * G, -r[0] * m * G, 0.0])
    ll = leg_loads(wrench=wrench[None], t=[0.0], platform=plat)
    R = ll.W * math.cos(0.2)
    assert R.sum() == pytest.approx((m + M) * G, rel=1e-12)
    xy = plat.leg_xy
    # Moment balance about the centre: sum x_i R_i = sum x_k W_k over the weights.
    assert R @ xy[:, 0] == pytest.approx(m * G * (p[0] + r[0]) + M * G * c[0], rel=1e-12)
    assert R @ xy[:, 1] == pytest.approx(m * G * (p[1] + r[1]) + M * G * c[1], rel=1e-12)
    np.testing.assert_array_equal(ll.F, 0.0)


def test_horizontal_force_at_base_height_tilts_the_platform():
    # The platform pushes the robot forward with fx (robot accelerating forward): the
    # robot pushes the platform backward at height h, tipping it backwards: the rear
    # legs gain fx h / d_l in total, the front legs lose it.
    h, fx = 0.5, 1000.0
    plat = _platform(base_position=(0.0, 0.0, h))
    rest = np.zeros(6)
    ll = leg_loads(wrench=np.array([rest, [fx, 0, 0, 0, 0, 0]]), t=[0.0, 1.0], platform=plat)
    np.testing.assert_allclose(ll.F[1], np.array([-1, -1, 1, 1]) * fx * h / 3.0 / 2)
    loads = platform_loads(wrench=[fx, 0, 0, 0, 0, 0], platform=plat)
    np.testing.assert_allclose(loads, [0.0, 0.0, -fx * h], atol=1e-12)
    # Yaw moment and lateral force at zero height go to the anchoring: no leg force.
    ll = leg_loads(wrench=np.array([rest, [0, 500, 0, 0, 0, 800.0]]), t=[0.0, 1.0],
                   platform=_platform())
    np.testing.assert_allclose(ll.F, 0.0, atol=1e-12)


def test_leg_loads_static_part_and_table():
    plat = default_platform()
    rest = np.array([0.0, 0.0, 4500.0, 100.0, -300.0, 0.0])
    w = np.tile(rest, (5, 1))
    w[2, 2] += 1000.0  # a vertical shock at the base
    ll = leg_loads(wrench=w, t=np.arange(5) * 0.1, platform=plat)
    np.testing.assert_array_equal(ll.F[[0, 1, 3, 4]], 0.0)
    np.testing.assert_allclose(ll.F[2].sum() * math.cos(plat.inclination[0]), 1000.0)
    np.testing.assert_allclose(ll.leg, ll.W + ll.F)
    df = ll.to_dataframe()
    assert list(df.columns) == LEG_COLUMNS
    assert ll.most_loaded_leg == int(np.argmax(ll.leg.max(axis=0))) + 1
    prof = ll.profile(ll.most_loaded_leg)
    assert prof.W == ll.W[ll.most_loaded_leg - 1]
    np.testing.assert_array_equal(prof.F, ll.F[:, ll.most_loaded_leg - 1])
    # An explicit static wrench defines W.
    ll2 = leg_loads(wrench=w, t=np.arange(5) * 0.1, platform=plat, static_wrench=w[2])
    np.testing.assert_allclose(ll2.W + ll2.F, ll.leg)
    with pytest.raises(ParameterError, match="leg"):
        ll.profile(5)
    with pytest.raises(ParameterError, match="samples"):
        leg_loads(wrench=w, t=[0.0], platform=plat)
    with pytest.raises(ParameterError, match=r"\(N, 6\)"):
        leg_loads(wrench=np.zeros((3, 5)), t=[0, 1, 2], platform=plat)


GOOD = DEFAULT_TOML.read_text()


@pytest.mark.parametrize("old, new, match", [
    ("transverse_spacing_m = 2.2", "", "legs.transverse_spacing_m"),
    ("transverse_spacing_m = 2.2", "transverse_spacing_m = 0.0", "legs.transverse_spacing_m"),
    ("longitudinal_spacing_m = 2.8", "longitudinal_spacing_m = -1.0", "legs.longitudinal_spacing_m"),
    ("inclination_deg = 10.0", "inclination_deg = 90.0", "legs.inclination_deg"),
    ("inclination_deg = 10.0", "inclination_deg = [10.0, 10.0, 10.0]", "legs.inclination_deg"),
    ("stiffness_weights = [1.0, 1.0, 1.0, 1.0]", "stiffness_weights = [1.0, 0.0, 1.0, 1.0]",
     "legs.stiffness_weights"),
    ("mass_kg = 1600.0", "mass_kg = -1600.0", "undercarriage"),
    ("mass_kg = 1600.0", 'mass_kg = "heavy"', "mass_kg"),
    ("com_m = [0.0, 0.0, -0.45]", "com_m = [0.0, 0.0]", "com_m"),
    ("height_m = 0.4", "", "robot_base.height_m"),
    ("height_m = 0.4", "height_m = 0.4\nheigth_m = 0.4", "robot_base.heigth_m"),
    ("[legs]", "colour = 'red'\n[legs]", "colour"),
    ("[legs]", "[legs\n", "not valid TOML"),
])
def test_bad_platform_file(tmp_path, old, new, match):
    assert old in GOOD
    f = tmp_path / "plat.toml"
    f.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(InputFileError, match=match) as info:
        load_platform(f)
    assert str(f) in str(info.value)


def test_missing_platform_file(tmp_path):
    with pytest.raises(InputFileError, match="not found"):
        load_platform(tmp_path / "nope.toml")


def test_stiffness_weights_optional_and_scalar_inclination_list(tmp_path):
    text = GOOD.replace("stiffness_weights = [1.0, 1.0, 1.0, 1.0]", "")
    text = text.replace("inclination_deg = 10.0", "inclination_deg = [5.0, 10.0, 15.0, 20.0]")
    f = tmp_path / "p.toml"
    f.write_text(text)
    p = load_platform(f)
    assert p.stiffness_weights == (1.0, 1.0, 1.0, 1.0)
    np.testing.assert_allclose(np.degrees(p.inclination), [5, 10, 15, 20])


def _rest(q, n=3, payload_kg=None):
    from robot.trajectory import Trajectory

    q = np.tile(np.asarray(q, dtype=float), (n, 1))
    z = np.zeros_like(q)
    pk = None if payload_kg is None else np.asarray(payload_kg, dtype=float)
    return Trajectory(t=np.arange(n) * 1e-3, q=q, dq=z, ddq=z.copy(), payload_kg=pk)


def _robot_com(robot, q):
    """Mass and COM of robot (+ attached payload) from the kinematics alone."""
    import pinocchio as pin

    data = robot.model.createData()
    com = pin.centerOfMass(robot.model, data, np.asarray(q, dtype=float))
    m_moving = pin.computeTotalMass(robot.model)
    mb = robot.base_inertia.mass
    return m_moving + mb, (m_moving * com + mb * robot.base_inertia.lever) / (m_moving + mb)


@pytest.mark.parametrize("with_payload", [False, True])
def test_static_pose_of_the_irb4600_on_the_default_platform(with_payload):
    from loads.legloads import leg_loads_from_trajectory
    from robot.model import load_robot
    from robot.payload import Payload, attach_payload

    robot = load_robot("irb4600")
    plat = default_platform()
    q = [0.4, 0.3, -0.5, 0.7, 0.6, -0.2]
    payload = Payload.box(20.0, size=(0.3, 0.2, 0.1), com=(0.0, 0.0, 0.05)) if with_payload else None
    ll = leg_loads_from_trajectory(robot, _rest(q), platform=plat, payload=payload, chunk=2)
    ref = attach_payload(robot, payload) if with_payload else robot
    m_robot, c_robot = _robot_com(ref, q)
    assert m_robot == pytest.approx(450.0 + (20.0 if with_payload else 0.0), rel=1e-9)
    R = ll.W * np.cos(plat.inclination_array)
    assert R.sum() == pytest.approx((plat.mass + m_robot) * G, rel=1e-9)
    # Moments about the leg-plane centre: robot COM at base position + c_robot.
    p = np.array(plat.base_position)
    mx_ref = G * (plat.mass * plat.com[1] + m_robot * (p[1] + c_robot[1]))
    my_ref = G * (plat.mass * plat.com[0] + m_robot * (p[0] + c_robot[0]))
    assert R @ plat.leg_xy[:, 1] == pytest.approx(mx_ref, rel=1e-9)
    assert R @ plat.leg_xy[:, 0] == pytest.approx(my_ref, rel=1e-9)
    np.testing.assert_allclose(ll.F, 0.0, atol=1e-7)


def test_payload_step_appears_in_f_not_in_w():
    from loads.legloads import leg_loads_from_trajectory
    from robot.model import load_robot

    robot = load_robot("irb4600")
    plat = default_platform()
    tr = _rest([0.0, 0.3, -0.3, 0.0, 0.5, 0.0], n=4, payload_kg=[0.0, 0.0, 10.0, 10.0])
    ll = leg_loads_from_trajectory(robot, tr, platform=plat)
    np.testing.assert_allclose(ll.F[:2], 0.0, atol=1e-7)
    # The 10 kg grasped at sample 2 adds 10 g in total to the vertical leg reactions.
    assert (ll.F[2] * np.cos(plat.inclination_array)).sum() == pytest.approx(10 * G, rel=1e-9)
    assert ll.W.sum() * np.cos(plat.inclination[0]) == pytest.approx(
        (plat.mass + robot.total_mass) * G, rel=1e-9)


def test_moving_robot_leg_loads_match_the_wrench_statics():
    # A motion that starts at rest: leg_loads on the BaseWrench (W from its first sample)
    # equals leg_loads_from_trajectory (W from a separate rest evaluation), and the
    # vertical leg reactions balance fz and the moments of the wrench about the centre.
    from loads.legloads import leg_loads_from_trajectory
    from robot.model import load_robot
    from robot.trajectory import Trajectory
    from robot.wrench import base_wrench

    robot = load_robot("irb4600")
    plat = default_platform()
    t = np.linspace(0.0, 1.0, 201)
    s = (1 - np.cos(np.pi * t)) / 2  # rest at t = 0
    amp = np.array([0.8, 0.4, -0.5, 1.0, 0.7, 1.5])
    q = s[:, None] * amp
    dq = (np.pi / 2 * np.sin(np.pi * t))[:, None] * amp
    ddq = (np.pi**2 / 2 * np.cos(np.pi * t))[:, None] * amp
    ddq[0] = 0.0  # held at rest before the start
    tr = Trajectory(t=t, q=q, dq=dq, ddq=ddq)
    a = leg_loads_from_trajectory(robot, tr, platform=plat, chunk=50)
    bw = base_wrench(robot, tr, method="freeflyer")
    b = leg_loads(wrench=bw, platform=plat)
    np.testing.assert_allclose(a.W, b.W, rtol=1e-12)
    np.testing.assert_allclose(a.F, b.F, atol=1e-7)
    R = a.leg * np.cos(plat.inclination_array)
    f, m = bw.wrench[:, :3], bw.wrench[:, 3:]
    px, py, pz = plat.base_position
    M = plat.mass * G
    assert np.abs(bw.wrench[1:, :2]).max() > 50.0  # horizontal forces are present
    np.testing.assert_allclose(R.sum(axis=1), f[:, 2] + M, rtol=1e-10)
    # Equilibrium of the platform about the centre, legs at (x_i, y_i, 0) pushing up:
    # sum x_i R_i = -m_y - (p x f)_y + c_x M g, sum y_i R_i = m_x + (p x f)_x + c_y M g.
    np.testing.assert_allclose(R @ plat.leg_xy[:, 0],
                               -m[:, 1] - pz * f[:, 0] + px * f[:, 2] + M * plat.com[0],
                               rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(R @ plat.leg_xy[:, 1],
                               m[:, 0] - pz * f[:, 1] + py * f[:, 2] + M * plat.com[1],
                               rtol=1e-9, atol=1e-6)
