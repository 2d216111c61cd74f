"""Four-leg split: equilibrium, the paper's Eqs. (41)-(43), stiffness weights, inclination.

Reference values are hand-worked (rigid plate on springs) or come from the equilibrium
equations and an independent constrained minimisation (scipy SLSQP).
"""

import numpy as np
import pytest
from scipy.optimize import minimize

from machine.split import paper_moment, paper_split, rectangle_legs, split_loads, split_matrix
from rbs_base.errors import ParameterError

RNG = np.random.default_rng(7)


def _random_case(rng):
    d_t, d_l = rng.uniform(0.5, 4.0, 2)
    return rectangle_legs(transverse_spacing=d_t, longitudinal_spacing=d_l), d_t, d_l


def test_paper_split_reproduced_by_general_split_equal_stiffness():
    # Eqs. (41)-(42) fed the same M: F_z = W_R + W_L, M_x = -M sin(theta),
    # M_y = M cos(theta) - (W_R + W_L) a (robot a behind the centre).
    for _ in range(50):
        xy, d_t, d_l = _random_case(RNG)
        W_R, W_L = RNG.uniform(1e3, 6e3), RNG.uniform(0, 500)
        M, theta, a = RNG.uniform(-8e3, 8e3), RNG.uniform(-np.pi, np.pi), RNG.uniform(-1, 1)
        kw = dict(robot_weight=W_R, load_weight=W_L, moment=M, swing_angle=theta,
                  base_offset=a, transverse_spacing=d_t, longitudinal_spacing=d_l)
        Fz = W_R + W_L
        loads = [Fz, -M * np.sin(theta), M * np.cos(theta) - Fz * a]
        gen0 = split_loads(loads=loads, leg_xy=xy, inclination=0.0)
        np.testing.assert_allclose(paper_split(**kw, inclination=0.0), gen0.axial,
                                   rtol=1e-12, atol=1e-9)
        alpha = RNG.uniform(0, 1.2)
        gen = split_loads(loads=loads, leg_xy=xy, inclination=alpha)
        # Whole vertical force along the axis: identical to the general split.
        np.testing.assert_allclose(paper_split(**kw, inclination=alpha, reaction_on_axis=True),
                                   gen.axial, rtol=1e-12, atol=1e-9)
        # As printed: only the quarter load is divided by cos(alpha).
        printed = paper_split(**kw, inclination=alpha)
        np.testing.assert_allclose(printed, Fz / 4 / np.cos(alpha) + gen.vertical - Fz / 4,
                                   rtol=1e-12, atol=1e-9)


def test_paper_split_vectorised_over_time():
    theta = np.linspace(0, 2 * np.pi, 7)
    out = paper_split(robot_weight=4400.0, load_weight=400.0, moment=3000.0 * np.ones(7),
                      swing_angle=theta, base_offset=0.4, transverse_spacing=2.0,
                      longitudinal_spacing=3.0, inclination=0.1)
    assert out.shape == (7, 4)
    # Vertical equilibrium of Eq. (41): the W_ri cancel in the sum.
    np.testing.assert_allclose(out.sum(axis=1), 4800.0 / np.cos(0.1), rtol=1e-12)


def test_paper_moment_hand_cases():
    # Arm horizontal: levers are the full horizontal distances.
    M = paper_moment(link1_weight=1000.0, link2_weight=500.0, link1_length=1.2,
                     link1_com=0.5, link2_com=0.8, theta1=0.0, theta2=0.0)
    assert M == pytest.approx(1000 * 0.5 + 500 * (1.2 + 0.8), rel=1e-14)
    # First link vertical, second horizontal (theta1 - theta2 = 0): only link 2's lever.
    M = paper_moment(link1_weight=1000.0, link2_weight=500.0, link1_length=1.2,
                     link1_com=0.5, link2_com=0.8, theta1=np.pi / 2, theta2=np.pi / 2)
    assert M == pytest.approx(500 * 0.8, rel=1e-12)


def test_sums_and_moments_random():
    for _ in range(50):
        xy, _, _ = _random_case(RNG)
        xy = xy + RNG.normal(0, 0.2, (4, 2))  # not a rectangle: still must balance
        loads = RNG.normal(0, 5e3, (20, 3))
        split = split_loads(loads=loads, leg_xy=xy, inclination=RNG.uniform(0, 1.3, 4),
                            weights=RNG.uniform(0.2, 5.0, 4))
        R = split.vertical
        np.testing.assert_allclose(R.sum(axis=1), loads[:, 0], rtol=1e-10, atol=1e-6)
        np.testing.assert_allclose(R @ xy[:, 1], -loads[:, 1], rtol=1e-10, atol=1e-6)
        np.testing.assert_allclose(R @ xy[:, 0], loads[:, 2], rtol=1e-10, atol=1e-6)


def test_equal_stiffness_has_no_twist_and_load_at_a_leg():
    xy, _, _ = _random_case(RNG)
    R = split_loads(loads=RNG.normal(0, 1e3, (30, 3)), leg_xy=xy).vertical
    np.testing.assert_allclose(R @ np.array([1, -1, -1, 1]), 0.0, atol=1e-9)
    # A weight W standing on leg 1's pivot: rigid plate on equal springs gives
    # W/4 (1 + s_x + s_y) per leg: 3/4, 1/4, 1/4, -1/4.
    W = 1000.0
    x1, y1 = xy[0]
    R1 = split_loads(loads=[W, -W * y1, W * x1], leg_xy=xy).vertical
    np.testing.assert_allclose(R1, [750.0, 250.0, 250.0, -250.0], atol=1e-9)


def test_stiffness_weights_hand_case_and_compatibility():
    xy = rectangle_legs(transverse_spacing=2.0, longitudinal_spacing=3.0)
    # Legs 1 and 4 three times stiffer, central load: by the half-turn symmetry the plate
    # sinks without tilting, so R_i = k_i w, sum = 8 w = F.
    R = split_loads(loads=[8000.0, 0.0, 0.0], leg_xy=xy, weights=[3, 1, 1, 3]).vertical
    np.testing.assert_allclose(R, [3000.0, 1000.0, 1000.0, 3000.0], rtol=1e-12)
    # Any weights: the spring deflections R_i/k_i of a rigid rectangle lie on a plane,
    # d1 - d2 - d3 + d4 = 0.
    for _ in range(20):
        k = RNG.uniform(0.1, 10.0, 4)
        R = split_loads(loads=RNG.normal(0, 1e3, 3), leg_xy=xy, weights=k).vertical
        d = R / k
        assert abs(d[0] - d[1] - d[2] + d[3]) < 1e-9 * np.abs(d).max()


def test_weighted_split_is_the_constrained_minimum_of_sum_r2_over_k():
    # Complementary energy of the springs, sum R_i^2 / (2 k_i), is least for the real
    # distribution; solve its Lagrange (KKT) system directly, independently of the
    # closed form K A^T (A K A^T)^-1 b used by split_matrix.
    xy = rectangle_legs(transverse_spacing=2.2, longitudinal_spacing=2.8)
    k = np.array([1.0, 2.5, 0.7, 1.9])
    b = np.array([9000.0, -1200.0, 2500.0])
    A = np.vstack([np.ones(4), xy[:, 1], xy[:, 0]])
    target = np.array([b[0], -b[1], b[2]])
    kkt = np.block([[np.diag(1.0 / k), A.T], [A, np.zeros((3, 3))]])
    r_kkt = np.linalg.solve(kkt, np.concatenate([np.zeros(4), target]))[:4]
    R = split_loads(loads=b, leg_xy=xy, weights=k).vertical
    np.testing.assert_allclose(R, r_kkt, rtol=1e-10)
    # And scipy's SLSQP (in kN, for conditioning) finds the same minimum.
    res = minimize(lambda r: np.sum(r**2 / k), np.full(4, b[0] / 4e3), method="SLSQP",
                   constraints={"type": "eq", "fun": lambda r: A @ r - target / 1e3},
                   options={"ftol": 1e-12, "maxiter": 500})
    assert res.success
    np.testing.assert_allclose(R / 1e3, res.x, rtol=1e-5)


def test_inclination_divides_by_cosine():
    xy = rectangle_legs(transverse_spacing=2.0, longitudinal_spacing=2.0)
    s = split_loads(loads=[4000.0, 0.0, 0.0], leg_xy=xy, inclination=[0.0, np.pi / 3, 0.2, 0.2])
    np.testing.assert_allclose(s.vertical, 1000.0, rtol=1e-12)
    np.testing.assert_allclose(s.axial, [1000.0, 2000.0, 1000 / np.cos(0.2), 1000 / np.cos(0.2)],
                               rtol=1e-12)


def test_split_matrix_is_what_split_loads_applies():
    xy = rectangle_legs(transverse_spacing=1.5, longitudinal_spacing=2.5)
    S = split_matrix(leg_xy=xy, inclination=0.1)
    b = RNG.normal(0, 1e3, (5, 3))
    np.testing.assert_allclose(split_loads(loads=b, leg_xy=xy, inclination=0.1).axial, b @ S.T)


@pytest.mark.parametrize("kw, match", [
    (dict(leg_xy=[[0, 0], [1, 0], [2, 0], [3, 0]]), "collinear"),
    (dict(leg_xy=np.zeros((2, 2))), r"n >= 3 legs"),
    (dict(leg_xy=np.zeros((3, 2))), "collinear"),
    (dict(leg_xy=np.zeros((4, 3))), r"\(n, 2\)"),
    (dict(inclination=np.pi / 2), r"\[0, 90\)"),
    (dict(inclination=-0.1), r"\[0, 90\)"),
    (dict(weights=[1, 1, 0, 1]), "> 0"),
    (dict(weights=[1, 1, -2, 1]), "> 0"),
])
def test_bad_split_input(kw, match):
    args = dict(leg_xy=rectangle_legs(transverse_spacing=2, longitudinal_spacing=2))
    args.update(kw)
    with pytest.raises(ParameterError, match=match):
        split_loads(loads=[1.0, 0.0, 0.0], **args)


def test_bad_loads_shape_and_spacing():
    xy = rectangle_legs(transverse_spacing=2, longitudinal_spacing=2)
    with pytest.raises(ParameterError, match="shape"):
        split_loads(loads=np.zeros((4, 4)), leg_xy=xy)
    with pytest.raises(ParameterError, match="> 0"):
        rectangle_legs(transverse_spacing=0.0, longitudinal_spacing=2.0)
    with pytest.raises(ParameterError, match="pi/2"):
        paper_split(robot_weight=1, load_weight=0, moment=0, swing_angle=0, base_offset=0,
                    transverse_spacing=1, longitudinal_spacing=1, inclination=np.pi / 2)
