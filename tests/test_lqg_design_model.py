"""Design model: linearisation of the CasADi plant, invariants, scaling, ZOH, T_p check."""

import control
import numpy as np
import pytest
import scipy.linalg as sla

from hydraulics.model import ModelOptions, build_model
from hydraulics.params import HSDParams
from lqg.design_model import (
    discretise,
    linearise,
    operating_point,
    reduce_invariants,
)
from lqg.riccati import dlqr_checked, pbh_margins
from rbs_base.errors import DesignError

CONST = ModelOptions(accumulator="constant", volumes="constant")


@pytest.fixture(scope="module")
def default():
    m = build_model()
    op = operating_point(m)
    lin = linearise(m, op)
    red = reduce_invariants(lin)
    return m, op, lin, red, discretise(red, lin, 1e-3)


@pytest.fixture(scope="module")
def const():
    m = build_model(options=CONST)
    op = operating_point(m)
    lin = linearise(m, op)
    return m, op, lin, reduce_invariants(lin)


def test_command_has_no_linear_authority_at_rest(default):
    _m, _op, lin, _red, _dm = default
    assert np.all(lin.B_u == 0.0)
    assert lin.sys.input_labels == ["w_v", "F"]
    assert lin.sys.output_labels == ["y_m", "p_m"]
    assert lin.sys.state_labels == ["y", "v", "pA", "pB", "qc", "pa"]


def test_eigenvalues_as_in_model_notes(default):
    """docs/model.md §4: about -14200, -193, -18.4 +/- 70.7j and two zeros at 5 V."""
    _m, _op, lin, red, _dm = default
    lam = np.linalg.eigvals(lin.A)
    assert np.sum(np.abs(lam) < 1e-6) == 2
    ref = np.array([-14200, -193, -18.4 + 70.7j, -18.4 - 70.7j])
    lam_r = np.linalg.eigvals(red.A)
    for r in ref:
        assert np.min(np.abs(lam_r - r)) / abs(r) < 0.03


def test_invariants_are_the_closed_chambers(const):
    """Left null space = span of C_A pA + C_a pa - A_A y and C_B pB + A_B y (SI)."""
    m, _op, _lin, red = const
    p = m.params
    K = p.oil.K
    CA, CB = float(p.V_A(0.0)) / K, float(p.V_B(0.0)) / K
    w1 = np.array([-p.A_A, 0, CA, 0, 0, p.C_a])
    w2 = np.array([p.A_B, 0, 0, CB, 0, 0])
    N = red.invariants
    assert N.shape[1] == 2
    Qb, _ = np.linalg.qr(N)
    for w in (w1, w2):
        resid = w - Qb @ (Qb.T @ w)
        assert np.linalg.norm(resid) < 1e-8 * np.linalg.norm(w)


def test_static_gain_by_hand(const):
    """DC compliance F -> y: 1 / (A_A^2 / (C_A + C_a) + A_B^2 / C_B) (no valve drop at rest)."""
    m, _op, _lin, red = const
    p = m.params
    K = p.oil.K
    CA, CB = float(p.V_A(0.0)) / K, float(p.V_B(0.0)) / K
    k_hand = p.A_A**2 / (CA + p.C_a) + p.A_B**2 / CB
    dc = control.dcgain(red.sys)  # design units: mm per kN
    y_per_N = dc[0, 1] * 1e-3 / 1e3
    assert y_per_N == pytest.approx(1.0 / k_hand, rel=1e-9)
    # and p_A rises by (A_A / (C_A + C_a)) dy
    p_per_N = dc[1, 1] * 1e6 / 1e3
    assert p_per_N == pytest.approx(p.A_A / (CA + p.C_a) / k_hand, rel=1e-9)


def test_reduced_model_has_the_same_transfer_functions(default):
    _m, _op, lin, red, _dm = default
    for w in (0.5, 10.0, 70.0, 300.0, 3000.0, 2e4):
        s = 1j * w
        G6 = lin.sys(s)  # SI: (m, Pa) per (Pa, N)
        Gz = red.sys(s)  # design units: (mm, MPa) per (MPa, kN)
        scale = np.outer(red.output_units, 1.0 / np.array([red.input_unit,
                                                             red.disturbance_unit]))
        np.testing.assert_allclose(Gz * scale, G6, rtol=1e-7, atol=0)


def test_design_model_controllable_observable_full_model_not(default):
    _m, _op, lin, red, dm = default
    assert red.A.shape == (4, 4)
    assert np.linalg.matrix_rank(control.ctrb(dm.A, dm.B), tol=1e-8) == 4
    assert np.linalg.matrix_rank(control.obsv(dm.A, dm.H), tol=1e-8) == 4
    assert pbh_margins(dm.A, dm.B).margins.min() > 1e-5
    assert pbh_margins(dm.A, dm.H, dual=True).margins.min() > 1e-5
    # the 6-state model (scaled the same way) has the two modes at z = 1 and is refused
    su = red.state_units
    A6 = np.diag(1 / su) @ lin.A @ np.diag(su)
    B6 = np.diag(1 / su) @ lin.B_dp * red.input_unit
    d6 = control.sample_system(control.ss(A6, B6, np.eye(6), 0), 1e-3, "zoh")
    with pytest.raises(DesignError, match="not stabilisable"):
        dlqr_checked(np.asarray(d6.A), np.asarray(d6.B), np.eye(6), [[1.0]])


def test_zoh_against_matrix_exponential(default):
    _m, _op, _lin, red, dm = default
    n = red.A.shape[0]
    M = np.zeros((n + 2, n + 2))
    M[:n, :n] = red.A
    M[:n, n:n + 1] = red.B
    M[:n, n + 1:] = red.G
    E = sla.expm(M * 1e-3)
    np.testing.assert_allclose(dm.A, E[:n, :n], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(dm.B, E[:n, n:n + 1], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(dm.G, E[:n, n + 1:], rtol=1e-8, atol=1e-12)


def test_modes_classified(default):
    *_, dm = default
    kinds = sorted(m.kind for m in dm.modes)
    assert kinds == ["accumulator", "actuator", "actuator", "line/valve"]
    assert [m.decays_within_sample for m in dm.modes if m.kind == "line/valve"] == [True]


def test_too_long_sampling_time(default):
    _m, _op, lin, red, _dm = default
    with pytest.raises(DesignError, match="accumulator mode"):
        discretise(red, lin, 5e-3)
    with pytest.raises(DesignError, match="must be finite and > 0"):
        discretise(red, lin, -1e-3)
    # 10 ms: |lambda| T_p = 1.9 (accumulator, -194 1/s) and 0.73 (actuator, 73 rad/s):
    # both modes the controller acts on are named, the fast line mode is not
    with pytest.raises(DesignError, match="accumulator mode.*actuator mode") as exc:
        discretise(red, lin, 1e-2)
    assert "line/valve" not in str(exc.value)
    # the longest admissible T_p is 0.5 / 194.5 1/s (docs/model.md §4: about -193)
    assert "T_p must be <= 0.00257 s" in str(exc.value)


def test_short_sampling_time_is_accepted(default):
    """At T_p = 0.1 ms the line/valve mode (-1.4e4 1/s) no longer decays within a
    sample, but it is stable, real and not acted on: a shorter T_p must not be refused
    where 1 ms is accepted."""
    _m, _op, lin, red, _dm = default
    dm = discretise(red, lin, 1e-4)
    line = [m for m in dm.modes if m.kind == "line/valve"]
    assert len(line) == 1 and not line[0].decays_within_sample
    assert np.abs(np.linalg.eigvals(dm.A)).max() < 1.0


def test_jacobian_valve_slope_gives_unsampleable_line_mode(default):
    """With the regularised law's slope at rest the line mode oscillates (~270 Hz)."""
    m, op, *_ = default
    lin = linearise(m, op, R_nominal="jacobian")
    red = reduce_invariants(lin)
    with pytest.raises(DesignError, match="too long"):
        discretise(red, lin, 1e-3)


@pytest.mark.parametrize("W, msg", [(-5e4, "above cavitation"), (1e5, "rating")])
def test_load_outside_the_admissible_pressure_range(default, W, msg):
    """p_A0 = (W + A_B p_B0) / A_A: -50 kN gives -18.9 MPa gauge (below vacuum), 100 kN
    gives 57 MPa (above the 25 MPa rating); neither is a rest state of the device."""
    m, *_ = default
    with pytest.raises(DesignError, match=f"static load W.*{msg}"):
        operating_point(m, W=W)


def test_non_equilibrium_operating_point(default):
    m, op, *_ = default
    x = op.x0.copy()
    x[2] += 1e5  # 0.1 MPa off in pA: the load is no longer balanced
    with pytest.raises(DesignError, match="not an equilibrium"):
        operating_point(m, x0=x)
    with pytest.raises(DesignError, match="entries"):
        operating_point(m, x0=x[:4])
    with pytest.raises(DesignError, match="u0"):
        operating_point(m, u0=0.0)


def test_no_damper_refused():
    m = build_model(HSDParams(), ModelOptions(damper="none"))
    with pytest.raises(DesignError, match="passive damper"):
        operating_point(m)
