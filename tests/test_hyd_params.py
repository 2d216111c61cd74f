"""Tests of hydraulics.params: hand-worked derived values, units (pint), validation, TOML.

Reference values are worked out here from the paper's numbers (Sec. 2.3, 3.1, 3.3) and
docs/model.md §2-4, independently of the code under test.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np
import pytest

from hydraulics.params import (
    Accumulator,
    Actuator,
    DampingValve,
    HSDParams,
    MechLoad,
    Oil,
    Tube,
)
from rbs_base.errors import InputFileError, LimitError, ParameterError
from rbs_hsd.commands.params import add_params_argument, params_from_args
from rbs_hsd.files import dump_params, load_params

# Paper numbers, typed in by hand.
RHO, K, NU = 866.0, 1.8e9, 32e-6
R_T, L_T = 0.0025, 0.01
V0, P0, KAPPA = 1e-3, 10e6, 1.4
D_P, D_R, H, Y_S = 0.05, 0.028, 1.25, 0.6
Q_VN, DP_N, U_MAX = 38e-3 / 60.0, 1e6, 10.0


@pytest.fixture(scope="module")
def p() -> HSDParams:
    return HSDParams()


def test_hac_quantities_match_hand_values(p):
    a = math.sqrt(K / RHO)
    area = math.pi * R_T**2
    assert p.a == pytest.approx(a, rel=1e-12)
    assert p.a == pytest.approx(1441.7, rel=1e-4)
    assert p.R_h == pytest.approx(8 * L_T * NU * RHO / (math.pi * R_T**4), rel=1e-12)
    assert p.R_h == pytest.approx(1.807e7, rel=1e-3)
    assert p.C_a == pytest.approx(V0 / (KAPPA * P0), rel=1e-12)
    assert p.C_a == pytest.approx(7.143e-11, rel=1e-3)
    assert p.L_h == pytest.approx(RHO * L_T / area, rel=1e-12)
    assert p.L_h == pytest.approx(4.41e5, rel=1e-3)
    assert p.L_h_printed == pytest.approx(RHO * a / area, rel=1e-12)


def test_natural_frequency_and_damping_physical_inductance(p):
    assert p.tube.inductance == "physical"
    assert p.omega_n == pytest.approx(178.16, abs=0.01)
    assert p.zeta == pytest.approx(0.115, abs=5e-4)
    assert p.beta == pytest.approx(2 * p.zeta, rel=1e-15)
    # alpha of Eq. (12) equals sqrt(L_h / C_a): 1/(C_a omega_n) with omega_n = 1/sqrt(L C).
    L = RHO * L_T / (math.pi * R_T**2)
    assert p.alpha_hac == pytest.approx(math.sqrt(L / (V0 / (KAPPA * P0))), rel=1e-12)


def test_natural_frequency_and_damping_printed_inductance(p):
    q = p.replace(**{"tube.inductance": "printed"})
    assert q.L_h == pytest.approx(6.36e10, rel=1e-3)
    assert q.omega_n == pytest.approx(0.469, abs=5e-4)
    assert q.zeta == pytest.approx(3.0e-4, abs=5e-6)
    # the printed option changes nothing else
    assert q.R_h == p.R_h and q.C_a == p.C_a


def test_actuator_areas_and_three_alphas_are_distinct(p):
    A_A = math.pi * D_P**2 / 4
    A_B = math.pi * (D_P**2 - D_R**2) / 4
    assert p.A_A == pytest.approx(1.9635e-3, rel=1e-4)
    assert p.A_B == pytest.approx(1.3477e-3, rel=1e-4)
    assert p.area_ratio == pytest.approx(A_B / A_A, rel=1e-12)
    assert p.area_ratio == pytest.approx(0.686, abs=5e-4)
    assert p.load.inclination == 0.0
    assert p.alpha_hac != pytest.approx(p.area_ratio)


def test_valve_resistance_model_notes_values(p):
    K_q = Q_VN / (1.0 * math.sqrt(DP_N))
    K_z = 1.0 / U_MAX
    assert p.K_q == pytest.approx(K_q, rel=1e-12)
    assert p.K_z == pytest.approx(K_z, rel=1e-12)
    assert p.R(5.0) == pytest.approx(6.3e9, rel=0.01)
    assert p.R(10.0) == pytest.approx(3.2e9, rel=0.02)
    assert p.R(5.0) == pytest.approx(2 * math.sqrt(DP_N) / (K_q * K_z * 5.0), rel=1e-12)
    # vectorised, 1/u law, closed valve infinite
    r = p.R(np.array([0.0, 1.0, 2.0, 10.0]))
    assert np.isinf(r[0])
    assert r[1] / r[2] == pytest.approx(2.0, rel=1e-12)
    assert r[1] / r[3] == pytest.approx(10.0, rel=1e-12)


def test_valve_resistance_at_operating_drop(p):
    # R(u, dp0) = 2 sqrt(dp0)/(K_q K_z u): at dp0 = dp_n it is Eq. (25); scales as sqrt(dp0)
    assert p.R(5.0, dp0=DP_N) == pytest.approx(p.R(5.0), rel=1e-12)
    r = p.R(5.0, dp0=np.array([1e6, 4e6, 0.0]))
    assert r[1] / r[0] == pytest.approx(2.0, rel=1e-12)
    assert r[2] == 0.0
    grid = p.R(np.array([[1.0], [5.0]]), dp0=np.array([[1e6, 4e6, 9e6]]))
    assert grid.shape == (2, 3)
    assert grid[0, 2] == pytest.approx(2 * 3000.0 / (p.K_q * p.K_z * 1.0), rel=1e-12)


@pytest.mark.parametrize("u", [-0.1, 10.01, np.nan])
def test_valve_command_outside_range_is_an_error(p, u):
    with pytest.raises(LimitError, match="valve command u"):
        p.R(u)


def test_negative_operating_drop_is_an_error(p):
    with pytest.raises(ParameterError, match="dp0"):
        p.R(5.0, dp0=-1.0)


def test_chamber_volumes_follow_the_sign_convention(p):
    A_A = math.pi * D_P**2 / 4
    A_B = math.pi * (D_P**2 - D_R**2) / 4
    assert p.V_A(0.0) == pytest.approx(1e-4 + A_A * Y_S, rel=1e-12)
    assert p.V_B(0.0) == pytest.approx(1e-4 + A_B * (H - Y_S), rel=1e-12)
    # y > 0 pushes the piston in: A shrinks, B grows
    y = np.array([-0.01, 0.0, 0.02])
    assert np.allclose(p.V_A(y), 1e-4 + A_A * (Y_S - y), rtol=1e-12)
    assert np.allclose(p.V_B(y), 1e-4 + A_B * (H - Y_S + y), rtol=1e-12)
    assert p.C_A(0.01) == pytest.approx((1e-4 + A_A * (Y_S - 0.01)) / K, rel=1e-12)
    assert p.C_B(0.01) == pytest.approx((1e-4 + A_B * (H - Y_S + 0.01)) / K, rel=1e-12)


@pytest.mark.parametrize("y", [Y_S + 1e-3, Y_S - H - 1e-3])
def test_stroke_position_outside_stroke_is_an_error(p, y):
    with pytest.raises(LimitError, match="outside the stroke"):
        p.V_A(y)


def test_operating_point_and_springs_model_notes_values(p):
    A_A = math.pi * D_P**2 / 4
    A_B = math.pi * (D_P**2 - D_R**2) / 4
    assert p.p_A0 == pytest.approx((7500.0 + A_B * 9.5e6) / A_A, rel=1e-12)
    assert p.p_A0 == pytest.approx(10.3e6, rel=0.01)
    assert p.p_A0 == pytest.approx(1.1 * P0, rel=0.07)
    V_B = 1e-4 + A_B * (H - Y_S)
    assert p.k_B == pytest.approx(A_B**2 * K / V_B, rel=1e-12)
    assert p.k_B == pytest.approx(3.4e6, rel=0.02)
    assert p.k_acc == pytest.approx(A_A**2 * KAPPA * P0 / V0, rel=1e-12)
    assert p.k_acc == pytest.approx(5.4e4, rel=0.01)
    # docs/model.md §4: with p_B0 = 1 MPa p_A0 = 4.5 MPa
    assert p.replace(p_B0=1e6).p_A0 == pytest.approx(4.5e6, rel=0.01)


def test_precharge_warning(p):
    assert p.precharge_warning() is None
    msg = p.replace(p_B0=1e6).precharge_warning()
    assert msg is not None and "inactive" in msg and "10 MPa" in msg
    assert p.precharge_warning(p_work=1e6) is not None
    assert p.precharge_warning(p_work=12e6) is None


def test_polytropic_capacitance(p):
    p_atm = 101325.0
    p0_abs = P0 + p_atm
    # at the precharge: V0/(kappa p0_abs); above: the closed form of docs/model.md §2
    assert p.C_a_polytropic(P0) == pytest.approx(V0 / (KAPPA * p0_abs), rel=1e-12)
    pg = 14e6
    ref = V0 * p0_abs ** (1 / KAPPA) / (KAPPA * (pg + p_atm) ** (1 + 1 / KAPPA))
    assert p.C_a_polytropic(pg) == pytest.approx(ref, rel=1e-12)
    # it is -dV_gas/dp (central difference)
    dp = 1e3
    num = -(p.V_gas(pg + dp) - p.V_gas(pg - dp)) / (2 * dp)
    assert p.C_a_polytropic(pg) == pytest.approx(num, rel=1e-6)
    # below the precharge the diaphragm is seated: only the oil under it
    assert p.C_a_polytropic(5e6) == pytest.approx(p.accumulator.V_oil_seat / K, rel=1e-12)
    assert p.V_gas(5e6) == V0
    arr = p.C_a_polytropic(np.array([5e6, 12e6]))
    assert arr.shape == (2,) and arr[1] > 1e3 * arr[0]


def test_units_of_every_derived_quantity_with_pint():
    pint = pytest.importorskip("pint")
    ureg = pint.UnitRegistry()
    Q = ureg.Quantity
    rho, Kb, nu = Q(RHO, "kg/m^3"), Q(K, "Pa"), Q(NU, "m^2/s")
    r, l = Q(R_T, "m"), Q(L_T, "m")
    V0q, p0q = Q(V0, "m^3"), Q(P0, "Pa")
    area = np.pi * r**2
    a = (Kb / rho) ** 0.5
    L_phys = rho * l / area
    L_printed = rho * a / area
    R_h = 8 * l * nu * rho / (np.pi * r**4)
    C_a = V0q / (KAPPA * p0q)
    omega_n = 1 / (C_a * L_phys) ** 0.5
    zeta = 0.5 * C_a * R_h * omega_n
    alpha = 1 / (C_a * omega_n)
    K_q = Q(Q_VN, "m^3/s") / Q(DP_N, "Pa") ** 0.5
    K_z = 1.0 / Q(U_MAX, "V")
    R_v = 2 * Q(DP_N, "Pa") ** 0.5 / (K_q * K_z * Q(5.0, "V"))
    A_A = np.pi * Q(D_P, "m") ** 2 / 4
    C_B = Q(1e-4, "m^3") / Kb
    k_B = A_A**2 / C_B

    def dim(x, unit):
        return x.dimensionality == ureg.Quantity(1, unit).dimensionality

    assert dim(a, "m/s")
    assert dim(L_phys, "Pa s^2/m^3")
    # the printed Eq. (3) is a characteristic impedance, NOT an inductance
    assert dim(L_printed, "Pa s/m^3") and not dim(L_printed, "Pa s^2/m^3")
    assert dim(R_h, "Pa s/m^3")
    assert dim(C_a, "m^3/Pa")
    assert dim(omega_n, "1/s")
    assert dim(zeta, "")
    assert dim(alpha, "Pa s/m^3")
    assert dim(R_v, "Pa s/m^3")
    assert dim(k_B, "N/m")
    # and the magnitudes agree with the SI numbers of the code under test
    p = HSDParams()
    for q, val in [(a, p.a), (L_phys, p.L_h), (L_printed, p.L_h_printed), (R_h, p.R_h),
                   (C_a, p.C_a), (omega_n, p.omega_n), (alpha, p.alpha_hac), (R_v, p.R(5.0))]:
        assert q.to_base_units().magnitude == pytest.approx(val, rel=1e-9)
    assert zeta.to("").magnitude == pytest.approx(p.zeta, rel=1e-9)


BAD_VALUES = [
    (Oil, {"rho": 0.0}, "oil.rho"),
    (Oil, {"rho": -866.0}, "oil.rho"),
    (Oil, {"K": 0.0}, "oil.K"),
    (Oil, {"nu": -1e-6}, "oil.nu"),
    (Oil, {"p_vapour_abs": 2e5}, "oil.p_vapour_abs"),
    (Oil, {"rho": float("nan")}, "oil.rho"),
    (Tube, {"r": 0.0}, "tube.r"),
    (Tube, {"l": -0.01}, "tube.l"),
    (Tube, {"inductance": "magic"}, "tube.inductance"),
    (Tube, {"r": "x"}, "tube.r"),
    (Accumulator, {"V0": 0.0}, "accumulator.V0"),
    (Accumulator, {"p0": -1.0}, "accumulator.p0"),
    (Accumulator, {"kappa": 0.9}, "accumulator.kappa"),
    (Accumulator, {"V_oil_seat": 2e-3}, "accumulator.V_oil_seat"),
    (DampingValve, {"q_vn": 0.0}, "valve.q_vn"),
    (DampingValve, {"dp_n": -1.0}, "valve.dp_n"),
    (DampingValve, {"u_max": 0.0}, "valve.u_max"),
    (DampingValve, {"tau": -0.001}, "valve.tau"),
    (DampingValve, {"dp_laminar": 2e6}, "valve.dp_laminar"),
    (DampingValve, {"p_rating": 40e6}, "valve.p_rating"),
    (Actuator, {"D": 0.0}, "actuator.D"),
    (Actuator, {"d": 0.05}, "actuator.d"),
    (Actuator, {"d": 0.06}, "actuator.d"),
    (Actuator, {"y_s": 1.3}, "actuator.y_s"),
    (Actuator, {"y_s": -0.1}, "actuator.y_s"),
    (Actuator, {"V_A0": 0.0}, "actuator.V_A0"),
    (Actuator, {"V_B0": -1e-4}, "actuator.V_B0"),
    (Actuator, {"b": -1.0}, "actuator.b"),
    (MechLoad, {"m": 0.0}, "load.m"),
    (MechLoad, {"inclination": 2.0}, "load.inclination"),
    (MechLoad, {"W": True}, "load.W"),
]


@pytest.mark.parametrize("cls,kw,name", BAD_VALUES, ids=[f"{c.__name__}-{next(iter(k))}-{k[next(iter(k))]}" for c, k, _ in BAD_VALUES])
def test_non_physical_component_values_raise(cls, kw, name):
    with pytest.raises(ParameterError, match=name.replace(".", r"\.")):
        cls(**kw)


@pytest.mark.parametrize(
    "changes,match",
    [
        ({"p_B0": 30e6}, "p_B0"),                       # above the 25 MPa actuator rating
        ({"p_B0": -2e5}, "p_B0"),                       # below cavitation (absolute < 0)
        ({"load.W": 5e4}, "p_A0"),                      # p_A0 = 32 MPa > ratings
        ({"accumulator.p0": 33e6}, "accumulator.p0"),   # above the 31.5 MPa valve rating
        ({"p_B0": float("inf")}, "p_B0"),
    ],
)
def test_non_physical_system_values_raise(changes, match):
    with pytest.raises(ParameterError, match=match):
        HSDParams().replace(**changes)


def test_replace_returns_new_validated_params(p):
    q = p.replace(**{"valve.q_vn": 35e-3 / 60, "load.m": 500.0, "operating.p_B0": 9e6})
    assert q.valve.q_vn == 35e-3 / 60 and q.load.m == 500.0 and q.p_B0 == 9e6
    assert p.valve.q_vn == Q_VN and p.load.m == 750.0  # original untouched
    assert q.R(5.0) == pytest.approx(p.R(5.0) * 38 / 35, rel=1e-12)
    with pytest.raises(ParameterError, match="unknown parameter 'valve.qvn'"):
        p.replace(**{"valve.qvn": 1.0})
    with pytest.raises(ParameterError, match="unknown parameter 'pump.q'"):
        p.replace(**{"pump.q": 1.0})
    with pytest.raises(ParameterError, match="actuator.d"):
        p.replace(**{"actuator.d": 0.07})


def test_params_are_frozen(p):
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.p_B0 = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.oil.rho = 1.0


def test_derived_dict_uses_paper_symbols(p):
    d = p.derived()
    for key in ("omega_n", "zeta", "alpha", "beta", "L_h", "R_h", "C_a", "a", "K_q", "K_z",
                "area_ratio", "p_A0", "k_B", "k_acc"):
        assert isinstance(d[key], float)
    assert d["alpha"] == p.alpha_hac and d["area_ratio"] == p.area_ratio


def test_toml_round_trip_equals_defaults(tmp_path, p):
    path = dump_params(None, tmp_path / "P.toml")
    text = path.read_text()
    # every value carries a unit and a source comment
    for line in text.splitlines():
        if "=" in line and not line.startswith("#"):
            assert "# [" in line, line
    assert "paper Sec. 3.1" in text and "assumption" in text
    assert load_params(path) == p
    q = p.replace(**{"tube.inductance": "printed", "valve.q_vn": 1.234567890123e-4})
    dump_params(q, tmp_path / "Q.toml")
    assert load_params(tmp_path / "Q.toml") == q


def test_partial_toml_keeps_defaults(tmp_path):
    f = tmp_path / "part.toml"
    f.write_text("[load]\nm = 500\n[operating]\np_B0 = 9.0e6\n")
    q = load_params(f)
    assert q.load.m == 500.0 and q.p_B0 == 9e6 and q.oil == Oil()


@pytest.mark.parametrize(
    "text,match",
    [
        ("[valve]\nqvn = 1.0\n", "unknown key 'qvn' in \\[valve\\]"),
        ("[pump]\nq = 1.0\n", "unknown section \\[pump\\]"),
        ("[oil]\nrho = \"heavy\"\n", "rho"),
        ("[oil\nrho = 1\n", "not valid TOML"),
        ("p_B0 = 9e6\n", "top-level key 'p_B0'.*\\[operating\\]"),
        ("oil = 3\n", "'oil' must be a table"),
    ],
)
def test_bad_toml_files_raise_input_file_error_naming_the_file(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(InputFileError, match=match) as exc:
        load_params(f)
    assert "bad.toml" in str(exc.value)


def test_non_physical_value_in_file_names_file_and_field(tmp_path):
    f = tmp_path / "neg.toml"
    f.write_text("[accumulator]\nV0 = -1e-3\n")
    with pytest.raises(ParameterError, match=r"neg\.toml.*accumulator\.V0"):
        load_params(f)


def test_missing_file(tmp_path):
    with pytest.raises(InputFileError, match="not found"):
        load_params(tmp_path / "nope.toml")


def test_params_argument_helper(tmp_path):
    parser = argparse.ArgumentParser()
    add_params_argument(parser)
    assert params_from_args(parser.parse_args([])) == HSDParams()
    f = tmp_path / "m.toml"
    f.write_text("[load]\nm = 321.0\n")
    assert params_from_args(parser.parse_args(["--params", str(f)])).load.m == 321.0
