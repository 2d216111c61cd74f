"""Fourier excitation (Eq. 46), trajectory CSV files and limit checks."""

import numpy as np
import pandas as pd
import pytest

from rbs_base.errors import InputFileError, LimitError, ParameterError
from rbs_hsd.files import trajectory_from_csv, trajectory_to_csv
from rbs_hsd.io import read_sidecar
from robot.fourier import fourier_for_limits, fourier_trajectory
from robot.limits import JointLimits
from robot.model import load_robot
from robot.trajectory import Trajectory, check_limits


@pytest.fixture(scope="module")
def irb():
    return load_robot()


# ----------------------------------------------------------------------------- Fourier
def test_fourier_single_harmonic_closed_form():
    t = np.linspace(0, 3, 31)
    tr = fourier_trajectory(q0=[0.2], a=[[0.5]], phi=[[0.3]], omega=2.0, t=t)
    np.testing.assert_allclose(tr.q[:, 0], 0.2 + 0.5 * np.sin(2 * t + 0.3), atol=1e-15)
    np.testing.assert_allclose(tr.dq[:, 0], 1.0 * np.cos(2 * t + 0.3), atol=1e-15)
    np.testing.assert_allclose(tr.ddq[:, 0], -2.0 * np.sin(2 * t + 0.3), atol=1e-15)


def test_fourier_derivatives_match_finite_differences():
    rng = np.random.default_rng(0)
    a, phi = rng.uniform(-0.5, 0.5, (6, 4)), rng.uniform(0, 6, (6, 4))
    t = np.linspace(0.0, 5.0, 5001)  # h = 1 ms
    h = t[1] - t[0]
    tr = fourier_trajectory(q0=np.zeros(6), a=a, phi=phi, omega=1.3, t=t)
    fd_v = (tr.q[2:] - tr.q[:-2]) / (2 * h)
    fd_a = (tr.dq[2:] - tr.dq[:-2]) / (2 * h)
    fd_a2 = (tr.q[2:] - 2 * tr.q[1:-1] + tr.q[:-2]) / h**2
    # central-difference truncation error <= h^2/6 max|f'''| (first differences) and
    # h^2/12 max|q''''| (second difference); max|d^m q| <= sum_k |a_k| (k omega)^m
    k = np.arange(1, 5) * 1.3

    def bound(m):
        return (np.abs(a) * k**m).sum(axis=1).max()

    np.testing.assert_allclose(tr.dq[1:-1], fd_v, rtol=0, atol=1.01 * h**2 / 6 * bound(3))
    np.testing.assert_allclose(tr.ddq[1:-1], fd_a, rtol=0, atol=1.01 * h**2 / 6 * bound(4))
    np.testing.assert_allclose(tr.ddq[1:-1], fd_a2, rtol=0,
                               atol=1.01 * h**2 / 12 * bound(4) + 1e-6)


def test_fourier_bad_coefficients():
    t = np.linspace(0, 1, 5)
    with pytest.raises(ParameterError, match="n_joints"):
        fourier_trajectory(q0=[0, 0], a=np.ones((3, 2)), phi=np.ones((3, 2)), omega=1, t=t)
    with pytest.raises(ParameterError, match="omega"):
        fourier_trajectory(q0=[0], a=[[1]], phi=[[0]], omega=0.0, t=t)
    with pytest.raises(ParameterError, match="increasing"):
        fourier_trajectory(q0=[0], a=[[1]], phi=[[0]], omega=1.0, t=t[::-1])


@pytest.mark.parametrize("fraction", [0.3, 0.8])
def test_fourier_for_limits_fills_fraction(irb, fraction):
    tr = fourier_for_limits(irb, fraction=fraction, harmonics=3, period=8.0, seed=4)
    use = check_limits(tr, irb.limits)
    binding = np.maximum.reduce([use.position, use.speed, use.acceleration])
    # every joint uses its binding limit to the requested fraction (sampling at 1 ms
    # may miss the exact peak by a hair)
    np.testing.assert_allclose(binding, fraction, rtol=1e-3)
    assert (binding <= fraction * (1 + 1e-9)).all()
    assert tr.meta["seed"] == 4 and np.asarray(tr.meta["a_rad"]).shape == (6, 3)
    assert tr.t[-1] == pytest.approx(8.0)
    # same seed, same trajectory; the meta coefficients reproduce it
    again = fourier_trajectory(q0=tr.meta["q0_rad"], a=tr.meta["a_rad"], phi=tr.meta["phi_rad"],
                               omega=tr.meta["omega_rad_s"], t=tr.t)
    np.testing.assert_array_equal(again.q, tr.q)


def test_fourier_for_limits_bad_arguments(irb):
    with pytest.raises(ParameterError, match="fraction"):
        fourier_for_limits(irb, fraction=1.5)
    with pytest.raises(ParameterError, match="harmonics"):
        fourier_for_limits(irb, harmonics=0)


# ---------------------------------------------------------------------------- CSV files
def _traj(n=50, payload=True):
    tr = fourier_trajectory(q0=np.zeros(6), a=np.full((6, 2), 0.1), phi=np.zeros((6, 2)),
                            omega=1.0, t=np.linspace(0, 1, n))
    pk = np.where(np.arange(n) > n // 2, 3.5, 0.0) if payload else None
    return Trajectory(t=tr.t, q=tr.q, dq=tr.dq, ddq=tr.ddq, payload_kg=pk, meta=tr.meta)


def test_csv_round_trip_exact(tmp_path):
    tr = _traj()
    p = trajectory_to_csv(tr, tmp_path / "T.csv", note="test")
    back = trajectory_from_csv(p, n_joints=6)
    for name in ("t", "q", "dq", "ddq", "payload_kg"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name))
    side = read_sidecar(p)
    assert side["kind"] == "trajectory" and side["note"] == "test"
    assert side["units"]["q1"] == "rad" and side["units"]["ddq6"] == "rad/s^2"
    assert side["units"]["payload_kg"] == "kg"


def test_missing_derivatives_from_spline_exact_for_cubic(tmp_path):
    # not-a-knot cubic splines reproduce a cubic exactly: dq = 3 t^2, ddq = 6 t
    t = np.linspace(0.0, 2.0, 17) ** 1.2
    df = pd.DataFrame({"t": t, "q1": t**3 - t, "q2": 0.5 * t**2})
    p = tmp_path / "T.csv"
    df.to_csv(p, index=False)
    tr = trajectory_from_csv(p)
    np.testing.assert_allclose(tr.dq[:, 0], 3 * t**2 - 1, atol=1e-9)
    np.testing.assert_allclose(tr.ddq[:, 0], 6 * t, atol=1e-9)
    np.testing.assert_allclose(tr.dq[:, 1], t, atol=1e-9)
    np.testing.assert_allclose(tr.ddq[:, 1], 1.0, atol=1e-9)
    assert tr.payload_kg is None and "CubicSpline" in tr.meta["derivatives"]


def _write(tmp_path, df, name="bad.csv"):
    p = tmp_path / name
    df.to_csv(p, index=False)
    return p


def _good_df(n=6):
    return _traj(n=n, payload=False).to_dataframe()


@pytest.mark.parametrize("mutate,match", [
    (lambda d: d.drop(columns=["t"]), "missing column"),
    (lambda d: d.drop(columns=["q3"]), "missing column.*q3"),
    (lambda d: d.drop(columns=["dq2"]), "dq columns must be all"),
    (lambda d: d.assign(extra=1.0), "unknown column.*extra"),
    (lambda d: d.assign(t=[0, 1, 2, 2, 4, 5.0]), "not strictly increasing"),
    (lambda d: d.assign(q2=[0, 1, np.nan, 2, 4, 5.0]), "NaN"),
    (lambda d: d.assign(payload_kg=[0, 1, -2, 0, 0, 0.0]), "payload_kg must be"),
])
def test_bad_trajectory_files(tmp_path, mutate, match):
    p = _write(tmp_path, mutate(_good_df()))
    with pytest.raises(InputFileError, match=match) as e:
        trajectory_from_csv(p, n_joints=6)
    assert str(p) in str(e.value)


def test_wrong_joint_count(tmp_path):
    p = _write(tmp_path, _good_df())
    with pytest.raises(InputFileError, match="wrong joint count.*6 joint columns.*robot has 7"):
        trajectory_from_csv(p, n_joints=7)


def test_missing_file(tmp_path):
    with pytest.raises(InputFileError, match="not found"):
        trajectory_from_csv(tmp_path / "nope.csv")


# -------------------------------------------------------------------------- limit check
def _limits():
    return JointLimits(lower=[-1.0, -2.0], upper=[1.0, 2.0], velocity=[1.0, 2.0],
                       acceleration=[5.0, 5.0], joint_names=("a", "b"))


def _tr2(q, dq, ddq):
    t = np.arange(len(q)) * 0.5
    return Trajectory(t=t, q=np.asarray(q, float), dq=np.asarray(dq, float),
                      ddq=np.asarray(ddq, float))


def test_within_limits_returns_usage():
    use = check_limits(_tr2([[0.5, 0]] * 3, [[0, 1.0]] * 3, [[2.5, 0]] * 3), _limits())
    np.testing.assert_allclose(use.position, [0.5, 0.0])
    np.testing.assert_allclose(use.speed, [0.0, 0.5])
    np.testing.assert_allclose(use.acceleration, [0.5, 0.0])


def test_position_violation_names_joint_time_limit():
    q = [[0, 0], [0, 0], [0, 2.5], [1.2, 0]]
    with pytest.raises(LimitError) as e:
        check_limits(_tr2(q, np.zeros((4, 2)), np.zeros((4, 2))), _limits())
    msg = str(e.value)
    assert "q2 (b)" in msg and "upper position limit 2 rad" in msg and "t = 1 s" in msg
    assert "2.5" in msg


def test_speed_and_acceleration_violations():
    z = np.zeros((3, 2))
    with pytest.raises(LimitError, match=r"q1 \(a\).*speed limit \+-1 rad/s at t = 0.5 s.*-1.5"):
        check_limits(_tr2(z, [[0, 0], [-1.5, 0], [0, 0]], z), _limits())
    with pytest.raises(LimitError, match=r"q2 \(b\).*acceleration limit \+-5 rad/s\^2 at t = 1 s"):
        check_limits(_tr2(z, z, [[0, 0], [0, 0], [0, 6]]), _limits())


def test_irb_limits_from_robot(irb):
    tr = fourier_for_limits(irb, fraction=0.5, period=5.0, seed=1)
    fast = Trajectory(t=tr.t, q=tr.q, dq=tr.dq * 3, ddq=tr.ddq)
    with pytest.raises(LimitError, match="speed limit"):
        check_limits(fast, irb)
