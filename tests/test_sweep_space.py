"""ParameterSpace: grid order, seeded random reproducibility, run_id stability, bad input."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rbs_base.errors import ParameterError
from rbs_hsd.sweep import Choice, ParameterSpace, Uniform, run_id


def test_grid_is_the_cartesian_product_first_name_slowest():
    sp = ParameterSpace.grid(a=[1, 2], b=[10.0, 20.0, 30.0])
    assert len(sp) == 6
    assert sp.names == ("a", "b")
    assert sp.points() == [
        {"a": 1, "b": 10.0}, {"a": 1, "b": 20.0}, {"a": 1, "b": 30.0},
        {"a": 2, "b": 10.0}, {"a": 2, "b": 20.0}, {"a": 2, "b": 30.0},
    ]
    df = sp.frame()
    assert list(df.columns) == ["point", "run_id", "a", "b"]
    assert df["point"].tolist() == list(range(6))


def test_random_is_reproducible_and_within_bounds():
    a = ParameterSpace.random(50, 7, m=(300.0, 1500.0), mode=["trap", "minjerk"])
    b = ParameterSpace.random(50, 7, m=(300.0, 1500.0), mode=["trap", "minjerk"])
    c = ParameterSpace.random(50, 8, m=(300.0, 1500.0), mode=["trap", "minjerk"])
    assert a.rows == b.rows and a.run_ids == b.run_ids
    assert a.rows != c.rows
    m = np.array([p["m"] for p in a.points()])
    assert (m >= 300).all() and (m < 1500).all()
    assert {p["mode"] for p in a.points()} == {"trap", "minjerk"}


def test_random_parameter_streams_do_not_depend_on_the_others():
    # each parameter has its own stream (seed, crc32(name)): adding or reordering
    # parameters leaves a parameter's draws unchanged
    one = ParameterSpace.random(20, 3, m=(300.0, 1500.0))
    two = ParameterSpace.random(20, 3, b=Uniform(500.0, 5000.0), m=Uniform(300.0, 1500.0))
    assert [p["m"] for p in one.points()] == [p["m"] for p in two.points()]
    # and the uniform draws are those of NumPy's documented generator for that seed
    rng = np.random.default_rng(np.random.SeedSequence([3, __import__("zlib").crc32(b"m")]))
    assert np.array_equal([p["m"] for p in one.points()], rng.uniform(300.0, 1500.0, 20))


def test_random_choice_drops_repeated_points():
    sp = ParameterSpace.random(30, 1, u=Choice((0.0, 5.0)))
    assert sorted(p["u"] for p in sp.points()) == [0.0, 5.0]


def test_run_id_is_stable_order_free_and_type_tolerant():
    rid = run_id({"a": 1, "b": 0.1})
    assert rid == run_id({"b": 0.1, "a": 1.0})  # key order, int vs float of equal value
    assert rid == run_id({"a": np.int64(1), "b": np.float64(0.1)})
    assert rid != run_id({"a": 1, "b": float(np.nextafter(0.1, 1.0))})  # one ulp apart
    assert rid.startswith("r") and len(rid) == 17
    # a float survives the project's CSV round-trip (%.17g) with the same id
    x = 0.1 + 0.2
    back = float(pd.Series([x]).to_csv(index=False, float_format="%.17g").split()[1])
    assert run_id({"x": back}) == run_id({"x": x})


@pytest.mark.parametrize("kwargs, match", [
    ({}, "at least one parameter"),
    ({"a": []}, "has no values"),
    ({"a": [1, 1.0]}, "repeats a value"),
    ({"a": 5}, "give a list"),
    ({"a": [float("nan")]}, "not finite"),
    ({"a": [[1, 2]]}, "not a number"),
    ({"run_id": [1]}, "reserved"),
])
def test_grid_bad_input(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        ParameterSpace.grid(**kwargs)


@pytest.mark.parametrize("n, seed, dists, match", [
    (0, 1, {"m": (1.0, 2.0)}, "n must be"),
    (5, -1, {"m": (1.0, 2.0)}, "seed must be"),
    (5, 1, {"m": (2.0, 1.0)}, "low must be below high"),
    (5, 1, {"m": (1.0, float("inf"))}, "finite"),
    (5, 1, {"m": (1.0, 2.0, 3.0)}, "pair"),
    (5, 1, {"m": []}, "at least one value"),
    (5, 1, {"m": "abc"}, "give \\(low, high\\)"),
    (5, 1, {}, "at least one parameter"),
])
def test_random_bad_input(n, seed, dists, match):
    with pytest.raises(ParameterError, match=match):
        ParameterSpace.random(n, seed, **dists)


def test_from_points_checks_names_and_duplicates():
    with pytest.raises(ParameterError, match="expected"):
        ParameterSpace.from_points([{"a": 1}, {"b": 2}])
    with pytest.raises(ParameterError, match="more than once"):
        ParameterSpace.from_points([{"a": 1}, {"a": 1.0}])
