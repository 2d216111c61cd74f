"""Split the load on a rigid platform into the forces of its legs.

General split (:func:`split_loads`): a rigid platform on n >= 3 leg supports (the
machine's four, or any other number) of relative
vertical stiffness k_i at pivots (x_i, y_i). The applied load is reduced to the leg-pivot
plane centre as a downward vertical force F_z and the moments M_x, M_y (the x and y
components of the moment of the applied loads about that centre, platform frame, x
forward, y left, z up). The vertical leg reactions R_i (upward on the platform) satisfy

    sum R_i = F_z,   sum y_i R_i = -M_x,   sum x_i R_i = M_y,

three equations for n unknowns. A rigid platform on springs deflects by
delta_i = w + phi_x y_i - phi_y x_i, so R = K A^T (A K A^T)^-1 b with A = [1; y; x],
K = diag(k), b = (F_z, -M_x, M_y): the weighted minimum-norm (pseudo-inverse)
solution, which minimises sum R_i^2 / k_i. The n - 3 other modes (on four legs the
twisting mode + - - +) are statically indeterminate; for equal stiffness on a rectangle
the twist is zero.

Each cylinder carries its leg's vertical reaction along its axis (stated assumption:
the legs take only the vertical components; horizontal forces and the yaw moment go to
the anchoring), so the axial force is N_i = R_i / cos(alpha_i), compression positive.

Paper split (:func:`paper_split`, :func:`paper_moment`): Eqs. (41)-(43) as printed, with
the corrections of docs/model.md §7 (cos of the cylinder inclination alpha, not of
the swing angle theta).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rbs_base.errors import ParameterError


@dataclass(frozen=True)
class LegSplit:
    """Leg forces from :func:`split_loads`.

    Attributes
    ----------
    vertical : ndarray, shape (N, 4) or (4,)
        Vertical reaction of each leg on the platform, N, upward positive.
    axial : ndarray, shape (N, 4) or (4,)
        Force along each cylinder axis, N, compression positive (vertical / cos alpha).
    """

    vertical: np.ndarray
    axial: np.ndarray


def rectangle_legs(*, transverse_spacing: float, longitudinal_spacing: float) -> np.ndarray:
    """Leg pivots at the corners of a rectangle centred on the origin.

    Parameters
    ----------
    transverse_spacing : float
        d_t, left-right distance, m (> 0).
    longitudinal_spacing : float
        d_l, front-rear distance, m (> 0).

    Returns
    -------
    ndarray, shape (4, 2)
        (x, y) of legs 1 left front, 2 right front, 3 left rear, 4 right rear, m.
    """
    if not (transverse_spacing > 0 and longitudinal_spacing > 0):
        raise ParameterError(
            f"leg spacings must be > 0 m (d_t = {transverse_spacing!r}, d_l = {longitudinal_spacing!r})"
        )
    hx, hy = longitudinal_spacing / 2.0, transverse_spacing / 2.0
    return np.array([[hx, hy], [hx, -hy], [-hx, hy], [-hx, -hy]])


def _per_leg(name: str, value, default: float, n: int) -> np.ndarray:
    a = np.asarray(default if value is None else value, dtype=float)
    if a.ndim > 1 or a.size not in (1, n):
        raise ParameterError(f"{name} must be one number or {n} (one per leg), got {a.tolist()}")
    arr = np.broadcast_to(a, (n,))
    if not np.isfinite(arr).all():
        raise ParameterError(f"{name} must be finite, got {arr.tolist()}")
    return np.array(arr)


def split_matrix(*, leg_xy, inclination=0.0, weights=None) -> np.ndarray:
    """Linear map from (F_z, M_x, M_y) to the n axial leg forces.

    Parameters
    ----------
    leg_xy : array_like, shape (n, 2)
        Leg pivot positions (x, y) relative to the reduction point, m (n >= 3).
    inclination : float or array_like, shape (n,)
        Cylinder inclination from vertical, rad, in [0, pi/2).
    weights : array_like, shape (n,), optional
        Relative vertical stiffness of each leg (> 0); default equal.

    Returns
    -------
    ndarray, shape (n, 3)
        S such that axial = S @ (F_z [N], M_x [N m], M_y [N m]), N.
        ``S * cos(alpha)[:, None]`` is the map to the vertical reactions.

    Raises
    ------
    ParameterError
        Wrong shapes, inclination outside [0, 90 deg), weights <= 0, or collinear legs.
    """
    xy = np.asarray(leg_xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] < 3 or not np.isfinite(xy).all():
        raise ParameterError(f"leg_xy must be a finite (n, 2) array of m with n >= 3 legs, got "
                             f"shape {xy.shape}")
    n = xy.shape[0]
    alpha = _per_leg("inclination", inclination, 0.0, n)
    if ((alpha < 0) | (alpha >= np.pi / 2)).any():
        raise ParameterError(
            f"inclination must be in [0, 90) deg from vertical, got {np.degrees(alpha).tolist()} deg"
        )
    k = _per_leg("weights", weights, 1.0, n)
    if (k <= 0).any():
        raise ParameterError(f"stiffness weights must be > 0, got {k.tolist()}")
    A = np.vstack([np.ones(n), xy[:, 1], xy[:, 0]])
    AKAt = (A * k) @ A.T
    # Collinear pivots leave one moment without support: A K A^T is singular.
    if np.linalg.cond(AKAt) > 1e12:
        raise ParameterError(f"leg pivots {xy.tolist()} are collinear: the platform can tip")
    vertical = (k[:, None] * A.T) @ np.linalg.inv(AKAt) @ np.diag([1.0, -1.0, 1.0])
    return vertical / np.cos(alpha)[:, None]


def split_loads(*, loads, leg_xy, inclination=0.0, weights=None) -> LegSplit:
    """The leg forces from the platform load, for one sample or a time series.

    Parameters
    ----------
    loads : array_like, shape (N, 3) or (3,)
        Columns F_z (downward vertical load, N), M_x, M_y (moments of the applied loads
        about the leg-pivot-plane centre, N m, platform frame).
    leg_xy : array_like, shape (n, 2)
        Leg pivot (x, y) relative to that centre, m (n >= 3 legs).
    inclination : float or array_like, shape (n,)
        alpha_i, rad.
    weights : array_like, shape (n,), optional
        Relative vertical stiffness weights; default equal.

    Returns
    -------
    LegSplit
        ``vertical`` and ``axial`` with shape (N, n) (or (n,) for one sample), N.
    """
    b = np.asarray(loads, dtype=float)
    if b.shape[-1:] != (3,) or b.ndim > 2:
        raise ParameterError(f"loads must have shape (N, 3) or (3,) (F_z, M_x, M_y), got {b.shape}")
    S = split_matrix(leg_xy=leg_xy, inclination=inclination, weights=weights)
    axial = b @ S.T
    cos_a = np.cos(_per_leg("inclination", inclination, 0.0, S.shape[0]))
    return LegSplit(vertical=axial * cos_a, axial=axial)


def paper_moment(*, link1_weight, link2_weight, link1_length, link1_com, link2_com,
                 theta1, theta2):
    """Tilting moment of a two-link arm, paper Eq. (43), as printed.

    M = W_R1 L_1c cos(theta_1) + W_R2 (L_1 cos(theta_1) + L_2c cos(theta_1 - theta_2)).

    Parameters
    ----------
    link1_weight, link2_weight : float or ndarray
        W_R1, W_R2, weights of the two links, N.
    link1_length : float
        L_1, length of the first link, m.
    link1_com, link2_com : float
        L_1c, L_2c, distances to the links' centres of gravity, m.
    theta1, theta2 : float or ndarray
        Vertical swing angles, rad: theta_1 of the first link from the horizontal,
        theta_1 - theta_2 the second link's angle from the horizontal.

    Returns
    -------
    float or ndarray
        M, N m. As docs/model.md §7 notes, the payload's own moment is not in it.
    """
    return (link1_weight * link1_com * np.cos(theta1)
            + link2_weight * (link1_length * np.cos(theta1)
                              + link2_com * np.cos(np.subtract(theta1, theta2))))


def paper_split(*, robot_weight, load_weight, moment, swing_angle, base_offset,
                transverse_spacing, longitudinal_spacing, inclination,
                reaction_on_axis: bool = False) -> np.ndarray:
    """Leg weight loads W_i of paper Eqs. (41)-(42), with docs/model.md §7 fixes.

    W_i = (W_R + W_L) / (4 cos alpha) + W_ri, with
    W_r1 = +1/2 (M sin(theta)/d_t + P),   W_r2 = -1/2 (M sin(theta)/d_t - P),
    W_r3 = +1/2 (M sin(theta)/d_t - P),   W_r4 = -1/2 (M sin(theta)/d_t + P),
    P = (M cos(theta) - (W_R + W_L) a) / d_l.

    The printed Eq. (41) divides by cos(theta), the swing angle; the inclination alpha
    is meant (docs/model.md §7). In the general split's terms (:func:`split_loads`) this is
    a downward load F_z = W_R + W_L at the centre with M_x = -M sin(theta),
    M_y = M cos(theta) - (W_R + W_L) a: theta is measured from +x (forward) towards +y
    (left), M tilts the platform towards the arm, and the robot stands a behind the
    centre (base x = -a).

    Parameters
    ----------
    robot_weight, load_weight : float or ndarray
        W_R, W_L, weights of robot arm and lifted load (gripper, brick), N.
    moment : float or ndarray
        M, tilting moment of the arm, N m (e.g. :func:`paper_moment`).
    swing_angle : float or ndarray
        theta, horizontal swing angle of the arm, rad.
    base_offset : float
        a, m.
    transverse_spacing, longitudinal_spacing : float
        d_t, d_l, m.
    inclination : float
        alpha, cylinder inclination from vertical, rad.
    reaction_on_axis : bool
        False (default): as printed, only the quarter load is divided by cos alpha.
        True: W_ri is divided by cos alpha as well, so the whole vertical force is
        resolved along the cylinder axis (what :func:`split_loads` does).

    Returns
    -------
    ndarray, shape (..., 4)
        W_1..W_4, N (1 left front, 2 right front, 3 left rear, 4 right rear).
    """
    if not (transverse_spacing > 0 and longitudinal_spacing > 0):
        raise ParameterError("d_t and d_l must be > 0 m")
    if not (0 <= inclination < np.pi / 2):
        raise ParameterError(f"inclination {inclination!r} rad must be in [0, pi/2)")
    total = np.add(robot_weight, load_weight)
    lat = np.multiply(moment, np.sin(swing_angle)) / transverse_spacing
    lon = (np.multiply(moment, np.cos(swing_angle)) - total * base_offset) / longitudinal_spacing
    wr = 0.5 * np.stack([lat + lon, -(lat - lon), lat - lon, -(lat + lon)], axis=-1)
    cos_a = np.cos(inclination)
    if reaction_on_axis:
        wr = wr / cos_a
    return (total / (4.0 * cos_a))[..., None] + wr
