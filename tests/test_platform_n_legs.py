"""A platform on any number of legs: six, from a file's [[leg]] items, against statics and
the rigid-body modes computed here."""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pandas as pd
import platform_refs as refs
import pytest

from hydraulics.model import ModelOptions
from hydraulics.params import HSDParams
from hydraulics.platform import build_platform_plant, platform_modes, static_leg_forces
from machine.platform import load_platform, platform_from_dict
from rbs_base.constants import GRAVITY
from rbs_base.errors import ParameterError
from rbs_hsd.cli import main

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

#: The default machine's four corners plus one leg at the middle of each long side.
PIVOTS = [(1.4, 1.1), (1.4, -1.1), (-1.4, 1.1), (-1.4, -1.1), (0.0, 1.1), (0.0, -1.1)]


def _doc(pivots=PIVOTS, **leg):
    base = tomllib.loads(resources.files("machine").joinpath("data", "platform.toml").read_text())
    del base["legs"]
    base["leg"] = [{"pivot_m": list(p), "inclination_deg": 10.0,
                    "lean_azimuth_deg": -90.0 if p[1] > 0 else 90.0, **leg} for p in pivots]
    return base


def _toml(doc) -> str:
    lines = [f'name = "{doc.get("name", "")}"']
    for leg in doc["leg"]:
        lines += ["[[leg]]"] + [f"{k} = {v!r}" for k, v in leg.items()]
    lines += ["[robot_base]"] + [f"{k} = {v!r}" for k, v in doc["robot_base"].items()]
    for m in doc["mass"]:
        lines += ["[[mass]]"] + [f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"'
                                 for k, v in m.items()]
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def six():
    return platform_from_dict(_doc(), source="six legs")


def _hand_split(pf, Q0):
    """Weighted minimum-norm vertical reactions R = K A^T (A K A^T)^-1 b, here by hand."""
    xy = pf.leg_xy
    A = np.vstack([np.ones(len(xy)), xy[:, 1], xy[:, 0]])
    k = pf.weights_array
    b = np.array([-Q0[0], -Q0[1], Q0[2]])   # F_z down, -M_x, M_y from Q = (-F_z, M_x, M_y)
    R = (k[:, None] * A.T) @ np.linalg.solve((A * k) @ A.T, b)
    return R / np.cos(pf.inclination_array)


def test_six_legs_at_rest_carry_the_weight_on_the_minimum_norm_split(six):
    mp = six.mass_properties()
    Q0 = np.array([-mp.mass * GRAVITY, -mp.mass * GRAVITY * mp.com[1],
                   mp.mass * GRAVITY * mp.com[0]])
    st = static_leg_forces(platform=six, Q0=Q0)
    ca = np.cos(six.inclination_array)
    assert six.n_legs == 6 and st.forces.shape == (6,)
    assert float(np.sum(st.forces * ca)) == pytest.approx(mp.mass * GRAVITY, rel=1e-9)
    np.testing.assert_allclose(st.forces, _hand_split(six, Q0), rtol=1e-9)
    # the plant at rest: the three rigid-body equations hold (accelerations zero)
    plant = build_platform_plant(platform=six, params=HSDParams())
    x0 = plant.rest_state(W=st.forces, u=[5.0] * 6)
    dx = np.asarray(plant.rhs(x0, np.full(6, 5.0), Q0), dtype=float).ravel()
    scale = mp.mass * GRAVITY / np.linalg.eigvalsh(mp.generalized).max()
    assert np.abs(dx[3:6]).max() < 1e-9 * scale
    # the moments: sum of each leg's axial force times its lever
    J = refs.leg_jacobian(six)
    np.testing.assert_allclose(-J.T @ st.forces, -Q0, rtol=0, atol=1e-9 * mp.mass * GRAVITY)


def test_six_sealed_legs_have_the_spring_platform_modes(six):
    """Sealed legs without friction are axial springs: sqrt(eig(M^-1 J^T k J))."""
    params = HSDParams().replace(**{"actuator.b": 0.0})
    mp = six.mass_properties()
    Q0 = np.array([-mp.mass * GRAVITY, -mp.mass * GRAVITY * mp.com[1],
                   mp.mass * GRAVITY * mp.com[0]])
    plant = build_platform_plant(platform=six, params=params, options=ModelOptions(damper="none"))
    st = static_leg_forces(platform=six, Q0=Q0)
    x0 = plant.rest_state(W=st.forces, u=0.0)
    modes = platform_modes(plant, x0, u=[0.0] * 6, Q0=Q0,
                           lever=(six.transverse_spacing / 2, six.longitudinal_spacing / 2))
    Mm = refs.mass_matrix(six)
    k = refs.sealed_stiffness(params)
    ca = np.cos(six.inclination_array)
    J = refs.leg_jacobian(six)
    expected = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(Mm, J.T @ (k * J))).real))
    got = np.sort([m.omega for m in modes])
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    assert {m.name for m in modes} == {"heave", "roll", "pitch"}
    # six legs are stiffer in heave than the four corners alone: 6 k cos^2 / M > 4 k cos^2 / M
    assert expected[0] < math.sqrt(6 * k * ca[0] ** 2 / mp.mass) < expected[-1]


def test_the_four_leg_file_as_leg_items_is_the_shorthand(tmp_path):
    """The rectangle's four corners as [[leg]] items give the default platform's split."""
    default = load_platform()
    corners = [tuple(p) for p in default.leg_xy]
    items = platform_from_dict(_doc(corners))
    np.testing.assert_array_equal(items.leg_xy, default.leg_xy)
    assert items.transverse_spacing == default.transverse_spacing
    assert items.longitudinal_spacing == default.longitudinal_spacing
    Q0 = np.array([-3.0e4, 1.2e3, -2.5e3])
    np.testing.assert_allclose(static_leg_forces(platform=items, Q0=Q0).forces,
                               static_leg_forces(platform=default, Q0=Q0).forces, rtol=1e-12)


def test_platform_commands_run_on_six_legs_and_bad_leg_files_are_refused(tmp_path, capsys):
    f = tmp_path / "six.toml"
    f.write_text(_toml(_doc()))
    out = tmp_path / "m.csv"
    capsys.readouterr()
    assert main(["platform", "modes", "--platform", str(f), "-o", str(out)]) == 0
    assert {"heave", "roll", "pitch"} <= set(pd.read_csv(out)["mode"])
    # six legs share the weight: at the file's 10 MPa precharge most accumulators take no
    # oil at their static p_A, and the modes say so (as simulate does)
    err = capsys.readouterr().err
    line = [ln for ln in err.splitlines() if "accumulator precharge" in ln]
    assert len(line) == 1 and "5" in line[0].split("on legs ")[1].split(" (")[0] \
        and "dampers are inactive" in line[0], err
    run = tmp_path / "p.csv"
    assert main(["platform", "simulate", "--scenario", "impact", "--platform", str(f),
                 "--t-end", "0.3", "-o", str(run)]) == 0
    df = pd.read_csv(run)
    assert {f"foot{i}" for i in range(1, 7)} <= set(df.columns) and "foot7" not in df.columns
    assert main(["plot", str(run), "-o", str(tmp_path / "p.png")]) == 0
    # leg loads of the robot at rest: the minimum-norm split of the whole weight
    traj = tmp_path / "rest.csv"
    q0 = [0.0, 0.3, -0.4, 0.0, 0.6, 0.0]
    traj.write_text("t,q1,q2,q3,q4,q5,q6\n" + "".join(
        f"{k * 0.01:g}," + ",".join(map(str, q0)) + "\n" for k in range(11)))
    legs = tmp_path / "legs.csv"
    assert main(["legloads", "--trajectory", str(traj), "--platform", str(f), "-o",
                 str(legs)]) == 0
    L = pd.read_csv(legs)
    assert [c for c in L.columns if c.startswith("W")] == [f"W{i}" for i in range(1, 7)]
    six = platform_from_dict(_doc())
    W = L[[f"W{i}" for i in range(1, 7)]].iloc[0].to_numpy()
    np.testing.assert_allclose(L[[f"F{i}" for i in range(1, 7)]].to_numpy(), 0.0, atol=1e-6)
    ca = np.cos(six.inclination_array)
    robot_mass = 450.0   # arm 435 kg + gripper 15 kg, no payload
    assert float(W @ ca) == pytest.approx((six.mass + robot_mass) * GRAVITY, rel=1e-9)
    # and they are the minimum-norm split of the generalised force they carry
    J = refs.leg_jacobian(six)
    np.testing.assert_allclose(W, _hand_split(six, J.T @ W), rtol=1e-9)
    assert main(["simulate", "--loads", str(legs), "--leg", "6", "-o",
                 str(tmp_path / "s6.csv")]) == 0
    assert main(["plot", str(legs), "-o", str(tmp_path / "legs.png")]) == 0
    capsys.readouterr()
    assert main(["simulate", "--loads", str(legs), "--leg", "7", "-o",
                 str(tmp_path / "x.csv")]) == 2
    assert "--leg 7" in capsys.readouterr().err and not (tmp_path / "x.csv").exists()
    for argv, msg in (
            (["platform", "simulate", "--scenario", "impact", "--platform", str(f), "--u", "1",
              "2", "3", "4", "-o", str(tmp_path / "x.csv")], "one command or 6"),
            (["platform", "simulate", "--scenario", "impact", "--platform", str(f), "--twist",
              "100", "-o", str(tmp_path / "x.csv")], "need four legs"),
            (["level", "--platform", str(f), "-o", str(tmp_path / "x.csv")],
             "leveling needs the machine's four legs")):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and msg in err[0], err
        assert not (tmp_path / "x.csv").exists()
    for doc, msg in ((_doc(PIVOTS[:2]), "at least 3"),
                     (_doc([(0, 0), (1, 0), (2, 0)]), "on one line"),
                     ({**_doc(), "legs": {"transverse_spacing_m": 2.0}}, "not both"),
                     (_doc(stiffness_weight=0.0), "weight 0 must be > 0")):
        with pytest.raises(ParameterError, match=msg):
            platform_from_dict(doc)
