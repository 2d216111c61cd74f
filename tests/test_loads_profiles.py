"""Synthetic one-actuator load profiles: shapes, timing, seeds, CSV round trip."""

import json

import numpy as np
import pytest

from loads.profiles import irregular, pulse, pulse_train, risefall, step
from rbs_base.errors import InputFileError, ParameterError
from rbs_hsd.files import read_profile, write_profile


def test_defaults_match_the_paper_and_the_hydraulics_default():
    p = step()
    assert p.W == 7500.0
    assert p.F.max() == 1000.0
    assert np.diff(p.t) == pytest.approx(1e-3)  # 1 kHz


def test_step_timing_and_amplitude():
    p = step(amplitude=1500.0, start=0.25, W=6000.0, t_end=1.0, rate=200.0)
    assert p.t[0] == 0.0 and p.t[-1] == pytest.approx(1.0) and p.t.size == 201
    assert (p.F[p.t < 0.25 - 1e-9] == 0.0).all()
    assert (p.F[p.t >= 0.25 - 1e-9] == 1500.0).all()
    np.testing.assert_array_equal(p.F_L, 6000.0 + p.F)


def test_pulse_timing():
    p = pulse(amplitude=-800.0, start=0.1, duration=0.05, t_end=0.5, rate=1000.0)
    on = (p.t >= 0.1 - 1e-9) & (p.t < 0.15 - 1e-9)
    assert on.sum() == 50  # 50 ms at 1 kHz
    assert (p.F[on] == -800.0).all() and (p.F[~on] == 0.0).all()


def test_risefall_rises_then_falls():
    p = risefall(amplitude=1000.0, start=0.2, duration=0.1, t_end=1.0)
    assert (p.F[(p.t >= 0.2 - 1e-9) & (p.t < 0.3 - 1e-9)] == 1000.0).all()
    assert (p.F[(p.t >= 0.3 - 1e-9) & (p.t < 0.4 - 1e-9)] == -1000.0).all()
    assert (p.F[(p.t < 0.2 - 1e-9) | (p.t >= 0.4 - 1e-9)] == 0.0).all()
    # Net impulse zero for the default symmetric fall.
    assert p.F.sum() == 0.0
    q = risefall(amplitude=1000.0, fall_amplitude=0.0, start=0.2, duration=0.1, t_end=1.0)
    np.testing.assert_array_equal(q.F, pulse(amplitude=1000.0, start=0.2, duration=0.1,
                                             t_end=1.0).F)


def test_pulse_train_count_and_period():
    p = pulse_train(amplitude=500.0, start=0.1, duration=0.02, period=0.2, count=3, t_end=1.0)
    rises = p.t[1:][np.diff(p.F) > 0]
    np.testing.assert_allclose(rises, [0.1, 0.3, 0.5], atol=1e-9)
    assert (p.F == 500.0).sum() == 3 * 20


def test_irregular_is_seeded_and_within_ranges():
    a = irregular(seed=3)
    b = irregular(seed=3)
    c = irregular(seed=4)
    np.testing.assert_array_equal(a.F, b.F)
    assert not np.array_equal(a.F, c.F)
    assert a.meta["seed"] == 3 and len(a.meta["shocks"]) == 10
    for s in a.meta["shocks"]:
        assert -1000.0 <= s["amplitude"] <= 1000.0
        assert 0.01 <= s["duration"] <= 0.2
        assert 0.0 <= s["start"] and s["start"] + s["duration"] <= a.t[-1]
    # Superposition: the profile is the sum of its listed pulses.
    rebuilt = sum(pulse(amplitude=s["amplitude"], start=s["start"], duration=s["duration"],
                        t_end=5.0).F for s in a.meta["shocks"])
    np.testing.assert_allclose(a.F, rebuilt, atol=1e-9)


def test_csv_round_trip(tmp_path):
    p = irregular(seed=11, W=7123.456789012345, t_end=1.0, duration_range=(0.01, 0.1))
    path = write_profile(p, tmp_path / "x.csv")
    q = read_profile(path)
    assert q.W == p.W
    np.testing.assert_array_equal(q.t, p.t)
    np.testing.assert_array_equal(q.F, p.F)
    side = json.loads((tmp_path / "x.csv.json").read_text())
    assert side["kind"] == "profile" and side["units"] == {"t": "s", "W": "N", "F": "N"}
    assert side["parameters"]["seed"] == 11


def test_from_csv_rejects_varying_w_and_missing_column(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("t,W,F\n0,1,0\n0.1,2,0\n")
    with pytest.raises(InputFileError, match="W"):
        read_profile(f)
    f.write_text("t,F\n0,0\n")
    with pytest.raises(InputFileError, match="missing column"):
        read_profile(f)


@pytest.mark.parametrize("fn, kw, match", [
    (step, dict(rate=0.0), "rate"),
    (step, dict(t_end=-1.0), "t_end"),
    (step, dict(start=5.0, t_end=1.0), "start"),
    (pulse, dict(duration=0.0), "duration"),
    (pulse, dict(amplitude=float("nan")), "amplitude"),
    (risefall, dict(W=float("inf")), "W"),
    (pulse_train, dict(period=0.01, duration=0.02), "period"),
    (pulse_train, dict(count=0), "count"),
    (irregular, dict(duration_range=(0.0, 0.1)), "duration_range"),
    (irregular, dict(amplitude_range=(10.0, -10.0)), "amplitude_range"),
    (irregular, dict(duration_range=(0.1, 6.0)), "t_end"),
])
def test_bad_parameters(fn, kw, match):
    with pytest.raises(ParameterError, match=match):
        fn(**kw)
