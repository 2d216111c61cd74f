"""The shared orifice and contact laws against their limits worked by hand."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from hydraulics.laws import contact_force, contact_potential, contact_ramp, contact_spring, orifice


def _num(expr_fun, *args):
    syms = [ca.SX.sym(f"a{i}") for i in range(len(args))]
    return float(ca.Function("f", syms, [expr_fun(*syms)])(*args))


def test_orifice_is_turbulent_above_and_laminar_below_its_band():
    K, a, dl = 2e-8, 0.5, 2e4
    for dp in (1e7, -1e7):   # 500 dl: within 1e-5 of K a sqrt(|dp|) sign(dp)
        q = orifice(K, a, dp, dl)
        assert q == pytest.approx(np.sign(dp) * K * a * np.sqrt(abs(dp)), rel=1e-5)
    dp = 1.0                 # dl / 2e4: K a dp / sqrt(dl) to 1e-9
    assert orifice(K, a, dp, dl) == pytest.approx(K * a * dp / np.sqrt(dl), rel=1e-9)
    assert orifice(K, a, 0.0, dl) == 0.0
    # the same law in CasADi
    assert _num(lambda x: orifice(K, a, x, dl), 3e5) == pytest.approx(
        K * a * 3e5 / (3e5**2 + dl**2) ** 0.25, rel=1e-15)


def test_contact_spring_is_c1_and_its_potential_integrates_it():
    eps = 1e-3
    d = np.linspace(-2e-3, 4e-3, 601)
    h = np.array([_num(lambda x: contact_spring(x, eps), di) for di in d])
    hand = np.where(d <= 0, 0.0, np.where(d < eps, d * d / (2 * eps), d - eps / 2))
    np.testing.assert_allclose(h, hand, rtol=0, atol=1e-18)
    # C1 at both joints: the slopes from either side meet (0 at 0, 1 at eps)
    for x0, slope in ((0.0, 0.0), (eps, 1.0)):
        for side in (-1, 1):
            x1 = x0 + side * 1e-9
            s = (_num(lambda x: contact_spring(x, eps), x1)
                 - _num(lambda x: contact_spring(x, eps), x0)) / (x1 - x0)
            assert s == pytest.approx(slope, abs=1e-5)
    # H' = h: central differences of the potential
    dd = 1e-7
    dH = (contact_potential(d + dd, eps) - contact_potential(d - dd, eps)) / (2 * dd)
    np.testing.assert_allclose(dH, hand, atol=1e-9)   # h up to 3.5e-3 m


def test_contact_force_damps_only_in_contact_and_end_stops_never_pull():
    k, c, eps = 1e8, 1e5, 1e-4
    assert _num(lambda d: contact_ramp(d, eps), 5e-5) == pytest.approx(0.5)
    # off contact: nothing, whatever the rate
    assert _num(lambda d: contact_force(d, -1.0, k=k, c=c, eps=eps), -1e-3) == 0.0
    # deep in contact: k (d - eps/2) + c rate
    f = _num(lambda d: contact_force(d, 0.01, k=k, c=c, eps=eps), 2e-3)
    assert f == pytest.approx(k * (2e-3 - eps / 2) + c * 0.01, rel=1e-14)
    # separating fast: the plain law pulls, the end stop's does not
    pull = _num(lambda d: contact_force(d, -10.0, k=k, c=c, eps=eps), 2e-4)
    assert pull == pytest.approx(k * (2e-4 - eps / 2) - c * 10.0, rel=1e-14) and pull < 0
    assert _num(lambda d: contact_force(d, -10.0, k=k, c=c, eps=eps, never_pull=True),
                2e-4) == 0.0
