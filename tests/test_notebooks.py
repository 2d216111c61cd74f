"""The study notebooks and the helpers they call (robot.link_masses, loads.link_mass_band,
rbs_hsd.plotting.studies).

Notebooks: stored without outputs, and each runs top to bottom in a fresh kernel with
the fast setting (RBS_HSD_FAST=1) and no cell raising. The kernel is the interpreter
running the tests: the "python3" kernelspec when it resolves to this interpreter (as
ipykernel installs it into a venv), otherwise a temporary kernelspec written for
sys.executable, so a fresh ``pip install -e ".[dev]"`` venv works without a global
Jupyter set-up.

Helpers: the link-mass perturbation against hand-worked statics from the URDF numbers,
the linearity argument that makes the corner band exact, and the refusals.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = ("01_robot_loads", "02_hsd_frequency", "03_shock_response", "04_lqg", "05_platform",
             "06_control", "07_leveling")
#: Per-cell limit, s: generous against a loaded CI machine; the whole fast notebook is
#: meant to take well under 30 s (not asserted: no timing assertions in tests).
CELL_TIMEOUT_S = 300
G = 9.81


def _path(name: str) -> Path:
    return NOTEBOOK_DIR / f"{name}.ipynb"


def _existing(names=NOTEBOOKS):
    return [pytest.param(n, marks=pytest.mark.skipif(not _path(n).exists(),
                                                      reason=f"{n}.ipynb not written yet"))
            for n in names]


# --------------------------------------------------------------------------- storage


@pytest.mark.parametrize("name", _existing())
def test_stored_notebook_has_no_outputs(name):
    nbformat = pytest.importorskip("nbformat")
    nb = nbformat.read(_path(name), as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, f"{name}: no code cells"
    dirty = [i for i, c in enumerate(code) if c.outputs or c.execution_count is not None]
    assert not dirty, f"{name}: code cells {dirty} have outputs or execution counts; clear them"


@pytest.mark.parametrize("name", _existing())
def test_notebook_reads_the_fast_setting(name):
    nbformat = pytest.importorskip("nbformat")
    nb = nbformat.read(_path(name), as_version=4)
    first_code = next(c for c in nb.cells if c.cell_type == "code").source
    assert 'os.environ.get("RBS_HSD_FAST"' in first_code, (
        f"{name}: the first code cell must read RBS_HSD_FAST")


# --------------------------------------------------------------------------- execution


def _spec_is_this_python(argv0: str) -> bool:
    # jupyter_client replaces a bare "python"/"python3"/"pythonX.Y" with sys.executable
    bare = {"python", f"python{sys.version_info[0]}",
            f"python{sys.version_info[0]}.{sys.version_info[1]}"}
    if argv0 in bare:
        return True
    try:
        return Path(argv0).resolve() == Path(sys.executable).resolve()
    except OSError:
        return False


@pytest.fixture(scope="module")
def kernel_name(tmp_path_factory):
    """A kernel that runs this interpreter (see the module docstring)."""
    pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        spec = KernelSpecManager().get_kernel_spec("python3")
        if spec.argv and _spec_is_this_python(spec.argv[0]):
            yield "python3"
            return
    except NoSuchKernel:
        pass
    root = tmp_path_factory.mktemp("jupyter")
    kdir = root / "kernels" / "rbs-hsd-test"
    kdir.mkdir(parents=True)
    (kdir / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "rbs-hsd test kernel", "language": "python"}))
    old = os.environ.get("JUPYTER_PATH")
    # JUPYTER_PATH is searched before the user and system kernel folders
    os.environ["JUPYTER_PATH"] = os.pathsep.join([str(root)] + ([old] if old else []))
    try:
        yield "rbs-hsd-test"
    finally:
        if old is None:
            os.environ.pop("JUPYTER_PATH", None)
        else:
            os.environ["JUPYTER_PATH"] = old


@pytest.mark.parametrize("name", _existing())
def test_notebook_runs_in_fast_mode(name, kernel_name, monkeypatch, tmp_path):
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    # the kernel inherits this environment: fast setting, inline figures (never a window)
    monkeypatch.setenv("RBS_HSD_FAST", "1")
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    # run in a scratch copy of the folder: nothing a notebook writes lands in the repo
    work = tmp_path / "notebooks"
    shutil.copytree(NOTEBOOK_DIR, work, ignore=shutil.ignore_patterns(".ipynb_checkpoints"))
    nb = nbformat.read(work / f"{name}.ipynb", as_version=4)
    client = NotebookClient(nb, kernel_name=kernel_name, timeout=CELL_TIMEOUT_S,
                            resources={"metadata": {"path": str(work)}})
    try:
        client.execute()
    except CellExecutionError as exc:  # the message holds the cell and the traceback
        pytest.fail(f"{name}: a cell raised\n{exc}")
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error"]
    assert not errors
    images = sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code"
                 for o in c.outputs)
    assert images >= 1, f"{name}: no figure was displayed"


# ------------------------------------------------------------------- link masses, study figures


@pytest.fixture(scope="module")
def robot():
    from robot.model import load_robot

    return load_robot("irb4600")


def _rest(robot, q):
    from robot.trajectory import Trajectory

    q = np.atleast_2d(np.asarray(q, dtype=float))
    z = np.zeros_like(q)
    return Trajectory(t=np.arange(q.shape[0]) * 1e-3, q=q, dq=z, ddq=z.copy(), payload_kg=None,
                      joint_names=robot.joint_names, meta={})


@pytest.mark.parametrize("method", ["fixed", "freeflyer"])
def test_perturbed_robot_keeps_total_and_moves_the_static_moment_by_hand(robot, method):
    """link_2 x 1.3 at q = 0, mass taken from base_link (90 kg) and link_1 (155 kg).

    At q = 0 every link frame is parallel to the base; link_1 sits on the z axis, link_2
    at x = 0.175 m. The platform's moment on the robot holding weights m_i g at COMs c_i
    is g sum m_i (c_iy, -c_ix), so the change is g sum dm_i (c_iy, -c_ix) with the URDF
    COMs: link_2 (0.176, -0.175), base_link (-0.095, 0), link_1 (0.070, 0.039).
    """
    from robot.link_masses import perturb_link_masses
    from robot.wrench import base_wrench

    pert = perturb_link_masses(robot, factors={"link_2": 1.3})
    assert pert.total_mass == pytest.approx(robot.total_mass, abs=1e-9)
    dm2 = 0.3 * 55.0
    dm_base, dm_1 = -dm2 * 90.0 / 245.0, -dm2 * 155.0 / 245.0
    sx = dm2 * (0.175 + 0.001) + dm_base * (-0.095) + dm_1 * 0.070
    sy = dm2 * (-0.175) + dm_base * 0.0 + dm_1 * 0.039
    traj = _rest(robot, np.zeros(6))
    w0 = base_wrench(robot, traj, method=method).wrench[0]
    w1 = base_wrench(pert, traj, method=method).wrench[0]
    np.testing.assert_allclose(w1[:3] - w0[:3], 0.0, atol=1e-9)
    np.testing.assert_allclose(w1[3:], w0[3:] + [G * sy, -G * sx, 0.0], atol=1e-9)
    assert w1[2] == pytest.approx(450.0 * G, rel=1e-12)
    # the input robot is unchanged
    assert robot.model.inertias[2].mass == pytest.approx(55.0)


def test_unit_factors_give_the_same_robot(robot):
    from robot.bricklaying import bricklaying_cycle
    from robot.link_masses import perturb_link_masses
    from robot.wrench import base_wrench

    same = perturb_link_masses(robot, factors={"link_2": 1.0, "link_3": 1.0, "link_4": 1.0})
    traj = bricklaying_cycle(robot, n_bricks=1)
    np.testing.assert_allclose(base_wrench(same, traj).wrench, base_wrench(robot, traj).wrench,
                               atol=1e-9)


def test_band_holds_interior_points_and_its_corners_are_the_cases(robot):
    """Leg forces are affine in the mass factors: any interior point of the box lies in the
    band, and the midpoint of two opposite corners equals the nominal robot."""
    from loads.legloads import leg_loads_from_trajectory
    from loads.link_mass_band import leg_load_band
    from robot.bricklaying import bricklaying_cycle
    from robot.link_masses import perturb_link_masses

    traj = bricklaying_cycle(robot, n_bricks=1)
    band = leg_load_band(robot, traj)
    assert len(band.cases) == 9 and band.cases["case"].iloc[0] == "nominal"
    np.testing.assert_allclose(band.cases["total_mass_kg"], robot.total_mass, atol=1e-9)
    assert np.all(band.leg_min <= band.nominal.leg + 1e-9)
    assert np.all(band.nominal.leg <= band.leg_max + 1e-9)
    assert band.width.max() > 10.0  # the split matters by more than rounding
    rng = np.random.default_rng(1)
    for _ in range(2):
        f = dict(zip(("link_2", "link_3", "link_4"), 1.0 + rng.uniform(-0.3, 0.3, 3),
                     strict=True))
        legs = leg_loads_from_trajectory(perturb_link_masses(robot, factors=f), traj).leg
        assert np.all(legs >= band.leg_min - 1e-6) and np.all(legs <= band.leg_max + 1e-6)
    plus = perturb_link_masses(robot, factors={"link_2": 1.3, "link_3": 0.7, "link_4": 1.3})
    minus = perturb_link_masses(robot, factors={"link_2": 0.7, "link_3": 1.3, "link_4": 0.7})
    mid = 0.5 * (leg_loads_from_trajectory(plus, traj).leg
                 + leg_loads_from_trajectory(minus, traj).leg)
    np.testing.assert_allclose(mid, band.nominal.leg, atol=1e-6)


def test_corners_table():
    from robot.link_masses import link_mass_corners

    df = link_mass_corners(links=("a", "b"), spread=0.3)
    assert list(df["case"]) == ["nominal", "++", "+-", "-+", "--"]
    np.testing.assert_allclose(df.loc[df["case"] == "+-", ["a", "b"]].to_numpy(), [[1.3, 0.7]])


def test_urdf_link_inertia_reads_the_file(robot):
    from robot.link_masses import urdf_link_inertia

    link2 = urdf_link_inertia(robot.urdf_path, "link_2")
    assert link2.mass == 55.0
    np.testing.assert_allclose(link2.lever, [0.001, -0.175, 0.487])
    np.testing.assert_allclose(np.diag(link2.inertia), [6.422, 6.490, 0.376])
    assert link2.inertia[1, 2] == pytest.approx(0.224)


@pytest.mark.parametrize("kwargs, error, match", [
    ({"factors": {"link_2": 0.0}}, "ParameterError", "finite and > 0"),
    ({"factors": {"link_2": float("nan")}}, "ParameterError", "finite and > 0"),
    ({"factors": {"link_9": 1.1}}, "ModelError", "no link 'link_9'"),
    ({"factors": {"link_1": 1.1}}, "ParameterError", "both scaled and rebalancing"),
    ({"factors": {"link_2": 5.0, "link_3": 3.0}, "rebalance": ("link_5",)}, "ParameterError",
     "rebalance links"),
])
def test_perturb_refuses_bad_input(robot, kwargs, error, match):
    from rbs_base import errors
    from robot.link_masses import perturb_link_masses

    with pytest.raises(getattr(errors, error), match=match):
        perturb_link_masses(robot, **kwargs)


def test_perturb_refuses_a_robot_with_payload(robot):
    from rbs_base.errors import ModelError
    from robot.link_masses import perturb_link_masses
    from robot.payload import Payload, attach_payload

    with pytest.raises(ModelError, match="holds payload"):
        perturb_link_masses(attach_payload(robot, Payload.brick()), factors={"link_2": 1.1})


@pytest.mark.parametrize("spread, links", [(1.0, ("link_2",)), (-0.1, ("link_2",)), (0.3, ())])
def test_corners_refuse_bad_input(spread, links):
    from rbs_base.errors import ParameterError
    from robot.link_masses import link_mass_corners

    with pytest.raises(ParameterError):
        link_mass_corners(links=links, spread=spread)


def test_runs_figure_and_summary_units():
    import matplotlib

    matplotlib.use("Agg")
    import pandas as pd

    from rbs_base.errors import ParameterError
    from rbs_hsd.plotting.studies import runs_figure, summary_for_display

    t = np.linspace(0.0, 1.0, 11)
    frame = pd.DataFrame({"t": t, "y": 0.6 + 1e-3 * t, "v": np.full(11, 1e-3), "pA": 1e7 + t,
                          "pB": np.full(11, 9.5e6), "pL": np.full(11, 3.8e6), "F": 1e3 * t})

    class Run:
        def to_dataframe(self):
            return frame

    fig = runs_figure({"a": Run()}, quantities=("y", "pA"))
    line = fig.axes[0].lines[0]
    np.testing.assert_allclose(line.get_ydata(), 1e3 * 1e-3 * t)  # mm, relative to y(0)
    np.testing.assert_allclose(fig.axes[1].lines[0].get_ydata(), (1e7 + t) * 1e-6)
    with pytest.raises(ParameterError, match="choose from"):
        runs_figure({"a": Run()}, quantities=("nope",))
    with pytest.raises(ParameterError, match="empty"):
        runs_figure({}, quantities=("y",))
    shown = summary_for_display(pd.DataFrame([{"run": "r", "peak_pA": 2e6, "delta_p": 0.05,
                                               "settling_s": 1.0}]))
    assert shown.loc["r", "peak_pA_MPa"] == pytest.approx(2.0)
    assert shown.loc["r", "delta_p_%"] == pytest.approx(5.0)
