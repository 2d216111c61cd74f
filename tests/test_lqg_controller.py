"""Control laws, the reference gain, loop assembly and the separation property."""

import control
import numpy as np
import pytest

from lqg.controller import (
    assemble_loop,
    lqg_law,
    match_eigenvalues,
    output_feedback_controller,
    reference_gain,
    state_feedback,
    tracking_law,
)
from lqg.riccati import dlqe_checked, dlqr_checked
from rbs_base.errors import DesignError


@pytest.fixture(scope="module")
def plant():
    # a lightly damped two-mass chain, sampled: 4 states, 1 input, 2 measurements
    m1, m2, k1, k2, c = 1.0, 0.5, 40.0, 20.0, 0.2
    Ac = np.array([[0, 1, 0, 0],
                   [-(k1 + k2) / m1, -c / m1, k2 / m1, 0],
                   [0, 0, 0, 1],
                   [k2 / m2, 0, -k2 / m2, -c / m2]])
    Bc = np.array([[0], [1 / m1], [0], [0]])
    Gc = np.array([[0], [0], [0], [1 / m2]])
    H = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    sysd = control.sample_system(control.ss(Ac, np.hstack([Bc, Gc]), H, 0), 0.01, "zoh")
    A = np.asarray(sysd.A)
    B = np.asarray(sysd.B)[:, :1]
    G = np.asarray(sysd.B)[:, 1:]
    K = dlqr_checked(A, B, np.diag([10, 1, 10, 1]), [[0.1]]).K
    kal = dlqe_checked(A, G, H, [[1.0]], np.diag([1e-3, 1e-3]))
    return A, B, G, H, K, kal


@pytest.mark.parametrize("form", ["predictor", "filter"])
@pytest.mark.parametrize("with_Km", [False, True])
def test_separation(plant, form, with_Km):
    A, B, _G, H, K, kal = plant
    Km = np.array([[0.3, -0.2]]) if with_Km else None
    gain = kal.L if form == "predictor" else kal.K_F
    loop = assemble_loop(A=A, B=B, H=H, K=K, gain=gain, form=form, K_m=Km)
    Kmm = np.zeros((1, 2)) if Km is None else Km
    reg = np.linalg.eigvals(A + B @ (Kmm @ H - K))  # Xx of Eq. (77)
    est = np.linalg.eigvals(A - kal.L @ H) if form == "predictor" else \
        np.linalg.eigvals((np.eye(4) - kal.K_F @ H) @ A)
    assert match_eigenvalues(loop.eigenvalues, np.concatenate([reg, est])) < 1e-9
    # the error dynamics of the two forms are the same set
    assert match_eigenvalues(np.linalg.eigvals(A - kal.L @ H),
                             np.linalg.eigvals((np.eye(4) - kal.K_F @ H) @ A)) < 1e-9
    # independent interconnection: python-control's feedback of plant and controller
    P = control.ss(A, B, H, np.zeros((2, 1)), True)
    C = output_feedback_controller(A=A, B=B, H=H, K=K, gain=gain, form=form, K_m=Km)
    cl = control.feedback(P, C, sign=+1)
    assert match_eigenvalues(cl.poles(), loop.eigenvalues) < 1e-8


def test_printed_filter_error_matrix_is_not_the_filter_form(plant):
    """Eq. (75)'s A - K_F H is not the error matrix of the filter form (docs/model.md §6)."""
    A, B, _G, H, K, kal = plant
    loop = assemble_loop(A=A, B=B, H=H, K=K, gain=kal.K_F, form="filter")
    wrong = np.concatenate([np.linalg.eigvals(A - B @ K), np.linalg.eigvals(A - kal.K_F @ H)])
    assert match_eigenvalues(loop.eigenvalues, wrong) > 1e-3


def test_reference_gain_tracks_on_mass_spring():
    """K_r (Eq. 62) makes the steady position equal the reference (force-driven plant)."""
    m, k, c, T = 2.0, 50.0, 1.0, 0.01
    sysd = control.sample_system(control.ss([[0, 1], [-k / m, -c / m]], [[0], [1 / m]],
                                            [[1, 0]], 0), T, "zoh")
    A, B, C = np.asarray(sysd.A), np.asarray(sysd.B), np.asarray(sysd.C)
    K = dlqr_checked(A, B, np.diag([100.0, 1.0]), [[0.01]]).K
    Kr = reference_gain(A=A, B=B, C=C, K=K)
    x = np.zeros(2)
    yr = 0.03
    for _ in range(3000):
        x = A @ x + B @ tracking_law(K=K, K_r=Kr, x=x, y_r=yr)
    assert (C @ x)[0] == pytest.approx(yr, rel=1e-9)
    # hand check of the steady input: the spring holds the mass, u = k y_r
    assert tracking_law(K=K, K_r=Kr, x=x, y_r=yr)[0] == pytest.approx(k * yr, rel=1e-6)


def test_reference_gain_errors():
    A = np.eye(2) * 0.5
    B = np.array([[1.0], [0.0]])
    with pytest.raises(DesignError, match="as many tracked outputs"):
        reference_gain(A=A, B=B, C=np.eye(2), K=np.zeros((1, 2)))
    # the input cannot move the second state: its DC gain is zero
    with pytest.raises(DesignError, match="DC gain"):
        reference_gain(A=A, B=B, C=np.array([[0.0, 1.0]]), K=np.zeros((1, 2)))


def test_laws():
    K = np.array([[1.0, 2.0]])
    x = np.array([0.5, -1.0])
    assert state_feedback(K=K, x=x)[0] == pytest.approx(1.5)
    assert lqg_law(K=K, x_hat=x)[0] == pytest.approx(1.5)
    assert lqg_law(K=K, x_hat=x, y_m=[2.0, 1.0], K_m=[[0.5, 1.0]])[0] == pytest.approx(3.5)
    with pytest.raises(DesignError, match="no measurement"):
        lqg_law(K=K, x_hat=x, K_m=[[0.5, 1.0]])


def test_assemble_bad_input(plant):
    A, B, _G, H, K, kal = plant
    with pytest.raises(DesignError, match="form"):
        assemble_loop(A=A, B=B, H=H, K=K, gain=kal.L, form="current")
    with pytest.raises(DesignError, match="K_m must have shape"):
        assemble_loop(A=A, B=B, H=H, K=K, gain=kal.L, K_m=[[1.0]])
