"""Joint-space time parametrisation (robot.timing): hand-worked durations, boundary
conditions, derivative consistency, limits, profile shapes, bad input."""

import math

import numpy as np
import pytest

from rbs_base.errors import ParameterError, RbsHsdError
from robot.timing import (
    JointSchedule,
    Segment,
    normalised_profile,
    plan_schedule,
    segment_timing,
)

V = np.array([3.0, 3.0, 3.0, 4.0, 4.0, 6.0])
A = np.array([10.0, 10.0, 10.0, 20.0, 20.0, 20.0])


def test_trapezoid_duration_with_cruise_by_hand():
    # d = 1 rad, v = 1 rad/s, a = 2 rad/s^2: 0.5 s to top speed (0.25 rad), 0.5 rad cruise
    # in 0.5 s, 0.5 s to stop: T = 1.5 s, t_acc = 0.5 s
    tm = segment_timing(q_start=[0.0], q_end=[1.0], v_max=1.0, a_max=2.0, profile="trapezoidal")
    assert tm.duration == pytest.approx(1.5, rel=1e-12)
    assert tm.accel_time == pytest.approx(0.5, rel=1e-12)


def test_trapezoid_duration_triangle_by_hand():
    # d = 0.1 rad never reaches v = 1 rad/s at a = 2: d = a ta^2 -> ta = sqrt(0.05)
    tm = segment_timing(q_start=[0.0], q_end=[-0.1], v_max=1.0, a_max=2.0, profile="trapezoidal")
    assert tm.accel_time == pytest.approx(math.sqrt(0.05), rel=1e-12)
    assert tm.duration == pytest.approx(2.0 * math.sqrt(0.05), rel=1e-12)


def test_quintic_duration_by_hand():
    # speed-limited: T = 15/8 d / v; acceleration-limited: T = sqrt(10/sqrt(3) d / a)
    tv = segment_timing(q_start=[0.0], q_end=[2.0], v_max=1.0, a_max=1e6, profile="quintic")
    assert tv.duration == pytest.approx(15.0 / 8.0 * 2.0, rel=1e-12)
    ta = segment_timing(q_start=[0.0], q_end=[2.0], v_max=1e6, a_max=1.0, profile="minimum_jerk")
    assert ta.duration == pytest.approx(math.sqrt(10.0 / math.sqrt(3.0) * 2.0), rel=1e-12)


def test_slowest_joint_sets_duration():
    q0 = np.zeros(6)
    q1 = np.array([0.3, 0.1, 0.0, 2.0, 0.1, 0.1])  # joint 4: 2 rad at 4 rad/s is the slowest
    tm = segment_timing(q_start=q0, q_end=q1, v_max=V, a_max=A, profile="quintic")
    assert tm.limiting_joint == 3
    assert tm.duration == pytest.approx(max(15 / 8 * 2.0 / 4.0, math.sqrt(10 / math.sqrt(3) * 2 / 20)))


@pytest.mark.parametrize("profile", ["trapezoidal", "quintic"])
def test_boundary_conditions_and_synchronisation(profile):
    q0 = np.array([0.1, -0.2, 0.3, 0.0, 1.0, -1.0])
    q1 = np.array([1.2, 0.4, -0.5, 2.0, 0.2, 1.5])
    sched = plan_schedule(waypoints=[q0, q1], v_max=V, a_max=A, profile=profile, quantize=False)
    T = sched.duration
    m = sched.evaluate([0.0, T])
    np.testing.assert_allclose(m.q[0], q0, atol=1e-15)
    np.testing.assert_allclose(m.q[1], q1, atol=1e-12)
    np.testing.assert_allclose(m.dq, 0.0, atol=1e-12)  # every joint starts and stops together
    if profile == "quintic":
        np.testing.assert_allclose(m.ddq, 0.0, atol=1e-12)


@pytest.mark.parametrize("profile", ["trapezoidal", "quintic"])
def test_derivatives_match_finite_differences(profile):
    q0 = np.array([0.0, 0.5, -0.3, 1.0, 0.0, 0.0])
    q1 = np.array([1.5, -0.2, 0.4, -1.0, 1.0, 3.0])
    sched = plan_schedule(waypoints=[q0, q1, q0], v_max=V, a_max=A, profile=profile,
                          dwell_s=[0.0, 0.2, 0.0])
    h = 1e-6
    t = np.linspace(h, sched.duration - h, 3001)
    m, mp, mm = sched.evaluate(t), sched.evaluate(t + h), sched.evaluate(t - h)
    fd_v = (mp.q - mm.q) / (2 * h)
    np.testing.assert_allclose(m.dq, fd_v, atol=1e-6)
    fd_a = (mp.dq - mm.dq) / (2 * h)
    if profile == "trapezoidal":
        # ddq jumps at the trapezoid's corners: compare away from them
        corners = []
        for s in sched.segments:
            corners += [s.t_start, s.t_start + s.accel_time, s.t_end - s.accel_time, s.t_end]
        keep = np.min(np.abs(t[:, None] - np.array(corners)[None, :]), axis=1) > 2 * h
        np.testing.assert_allclose(m.ddq[keep], fd_a[keep], atol=1e-5)
    else:
        np.testing.assert_allclose(m.ddq, fd_a, atol=1e-5)


@pytest.mark.parametrize("profile", ["trapezoidal", "quintic"])
@pytest.mark.parametrize("fraction", [1.0, 0.5])
def test_limits_respected_and_reached(profile, fraction):
    q0 = np.zeros(6)
    q1 = np.array([2.5, 0.05, -0.1, 0.3, 0.2, -0.1])  # long axis-1 move: speed-limited
    q2 = np.array([2.3, 0.05, -0.1, 0.3, 0.2, -0.1])  # short move: acceleration-limited
    sched = plan_schedule(waypoints=[q0, q1, q2], v_max=V, a_max=A, profile=profile,
                          speed_fraction=fraction, quantize=False)
    m = sched.evaluate(np.linspace(0.0, sched.duration, 200001))
    vmax, amax = V * fraction, A * fraction**2
    assert np.all(np.abs(m.dq) <= vmax * (1 + 1e-9))
    assert np.all(np.abs(m.ddq) <= amax * (1 + 1e-9))
    # time-optimal: the limiting joint touches its limit
    assert np.abs(m.dq[:, 0]).max() == pytest.approx(vmax[0], rel=1e-4)
    assert np.abs(m.ddq[:, 0]).max() == pytest.approx(amax[0], rel=1e-4)


def test_speed_fraction_is_a_time_scaling():
    wp = np.array([[0.0, 0.0], [1.0, 0.2], [0.3, -0.4]])
    for profile in ("trapezoidal", "quintic"):
        full = plan_schedule(waypoints=wp, v_max=[1.0, 1.0], a_max=[2.0, 2.0], profile=profile,
                             quantize=False)
        slow = plan_schedule(waypoints=wp, v_max=[1.0, 1.0], a_max=[2.0, 2.0], profile=profile,
                             quantize=False, speed_fraction=0.25)
        for a, b in zip(full.segments, slow.segments, strict=True):
            assert b.duration == pytest.approx(a.duration / 0.25, rel=1e-12)


def test_trapezoid_has_acceleration_steps_quintic_is_smooth():
    q0, q1 = np.zeros(1), np.ones(1)
    rate = 1000.0
    trap = plan_schedule(waypoints=[q0, q1], v_max=[1.0], a_max=[4.0], profile="trapezoidal",
                         rate_hz=rate).sample(rate_hz=rate)
    quin = plan_schedule(waypoints=[q0, q1], v_max=[1.0], a_max=[4.0], profile="quintic",
                         rate_hz=rate).sample(rate_hz=rate)
    # the trapezoid takes only the values +a, 0, -a (within the rounding stretch) ...
    levels = np.unique(np.round(trap.ddq[:, 0], 6))
    assert levels.size == 3 and levels[0] < 0 < levels[2] and levels[1] == 0.0
    # ... and jumps by the full acceleration between neighbouring samples
    assert np.abs(np.diff(trap.ddq[:, 0])).max() == pytest.approx(levels[2], rel=1e-9)
    # the quintic's jerk is bounded: 60 d / T^3 at the ends, so one sample changes
    # ddq by at most 60 d / T^3 * dt
    T = quin.t[-1]
    assert np.abs(np.diff(quin.ddq[:, 0])).max() <= 60.0 / T**3 / rate * (1 + 1e-6)


def test_equal_duration_peak_acceleration_ratio_by_hand():
    # Same distance d and duration T. Trapezoid with a third-third-third split
    # (t_acc = T/3): cruise speed v = d / (T - T/3) = 1.5 d/T, acceleration
    # v / t_acc = 4.5 d/T^2. Quintic: s'' = 60 tau (1 - tau)(1 - 2 tau) / T^2, extremal at
    # tau = (3 - sqrt 3)/6, value 10/sqrt(3) d/T^2 = 5.7735 d/T^2. Ratio 1.2830.
    T = 1.3
    t = np.linspace(0.0, T, 200001)
    _, ds_t, dds_t = normalised_profile(profile="trapezoidal", t=t, duration=T, accel_time=T / 3)
    _, ds_q, dds_q = normalised_profile(profile="quintic", t=t, duration=T)
    assert np.abs(dds_t).max() == pytest.approx(4.5 / T**2, rel=1e-12)
    assert np.abs(dds_q).max() == pytest.approx(10 / math.sqrt(3) / T**2, rel=1e-8)
    assert np.abs(dds_q).max() / np.abs(dds_t).max() == pytest.approx(10 / math.sqrt(3) / 4.5,
                                                                        rel=1e-8)
    # peak speeds: 1.5 d/T (trapezoid) vs 15/8 d/T (quintic)
    assert ds_t.max() == pytest.approx(1.5 / T, rel=1e-12)
    assert ds_q.max() == pytest.approx(15 / 8 / T, rel=1e-9)


def test_dwells_hold_and_durations_fall_on_samples():
    wp = np.array([[0.0, 0.0], [0.7, -0.3], [0.0, 0.1]])
    rate = 500.0
    sched = plan_schedule(waypoints=wp, v_max=[1.0, 1.0], a_max=[3.0, 3.0], profile="quintic",
                          dwell_s=[0.1, 0.2534, 0.0], rate_hz=rate)
    labels = [s.label for s in sched.segments]
    assert labels == ["dwell at wp0", "wp0 -> wp1", "dwell at wp1", "wp1 -> wp2"]
    for s in sched.segments:
        n = s.duration * rate
        assert abs(n - round(n)) < 1e-9  # whole samples
    # 0.2534 s rounds up to 0.254 s at 500 Hz
    assert sched.segments[2].duration == pytest.approx(0.254, abs=1e-12)
    m = sched.sample(rate_hz=rate)
    assert m.t[-1] == pytest.approx(sched.duration, abs=1e-12)
    np.testing.assert_allclose(np.diff(m.t), 1 / rate, rtol=1e-9)
    dw = sched.segments[2]
    hold = (m.t >= dw.t_start) & (m.t <= dw.t_end)
    np.testing.assert_allclose(m.q[hold], np.broadcast_to(wp[1], (hold.sum(), 2)), atol=1e-12)
    np.testing.assert_allclose(m.dq[hold], 0.0, atol=1e-12)
    assert sched.arrival_times[1] == pytest.approx(sched.segments[1].t_end, abs=1e-12)


def test_zero_length_moves_are_skipped():
    wp = np.array([[0.0], [0.0], [1.0]])
    sched = plan_schedule(waypoints=wp, v_max=[1.0], a_max=[1.0], dwell_s=[0.0, 0.5, 0.0])
    assert [s.profile for s in sched.segments] == ["dwell", "quintic"]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(profile="cubic"), "unknown time profile"),
        (dict(v_max=[1.0, -1.0]), "v_max must be finite and > 0"),
        (dict(a_max=[1.0, 0.0]), "a_max must be finite and > 0"),
        (dict(waypoints=[[0.0, 0.0]]), "K >= 2"),
        (dict(waypoints=[[0.0, np.nan], [1.0, 1.0]]), "NaN"),
        (dict(dwell_s=[0.0, -1.0]), "dwell_s"),
        (dict(speed_fraction=0.0), "speed_fraction must be in"),
        (dict(speed_fraction=1.5), "speed_fraction must be in"),
        (dict(rate_hz=0.0), "rate_hz"),
        (dict(labels=["a"]), "labels"),
        (dict(waypoints=[[0.0, 0.0], [0.0, 0.0]]), "nothing to time"),
    ],
)
def test_bad_input_raises(kwargs, match):
    base = dict(waypoints=[[0.0, 0.0], [1.0, 1.0]], v_max=[1.0, 1.0], a_max=[1.0, 1.0])
    base.update(kwargs)
    with pytest.raises(ParameterError, match=match) as exc:
        plan_schedule(**base)
    assert isinstance(exc.value, RbsHsdError) and isinstance(exc.value, ValueError)


def test_bad_profile_parameters_raise():
    with pytest.raises(ParameterError, match="acceleration time"):
        normalised_profile(profile="trapezoidal", t=[0.0], duration=1.0, accel_time=0.6)
    with pytest.raises(ParameterError, match="duration must be > 0"):
        normalised_profile(profile="quintic", t=[0.0], duration=0.0)
    with pytest.raises(ParameterError, match="q_end has"):
        segment_timing(q_start=[0.0, 0.0], q_end=[1.0], v_max=1.0, a_max=1.0)
    seg = Segment(t_start=0.0, duration=1.0, q_start=np.zeros(1), q_end=np.ones(1),
                  profile="quintic")
    with pytest.raises(ParameterError, match="evaluation times"):
        JointSchedule(segments=(seg,)).evaluate([1.5])
    with pytest.raises(ParameterError, match="empty"):
        JointSchedule(segments=()).evaluate([0.0])
