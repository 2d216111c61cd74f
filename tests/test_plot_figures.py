"""``rbs-hsd plot`` and the figure functions, on small synthesised files of every kind.

The data are analytic signals; the checks are on what a figure must show: the number
of axes and lines, and display values converted by hand (rad -> deg, m -> mm,
m^3/s -> L/min, N -> kN, Pa -> MPa) from the SI values written to the file.
"""

from __future__ import annotations

import math
import struct

import matplotlib

matplotlib.use("Agg")

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from rbs_base.errors import InputFileError
from rbs_hsd.cli import main
from rbs_hsd.io import make_sidecar, write_csv
from rbs_hsd.plotting import common as C
from rbs_hsd.plotting import figures as F
from rbs_hsd.plotting import read_plot_input
from rbs_hsd.plotting import sweep_figures as SF
from robot.trajectory import Trajectory

OMEGA = 2.0 * math.pi * 0.5  # rad/s, joint motion frequency of the synthetic trajectory


# ----------------------------------------------------------------- synthetic tables

def trajectory_frame(n=3, derivatives=True, samples=201):
    t = np.linspace(0.0, 2.0, samples)
    amp = 0.2 * np.arange(1, n + 1)  # rad
    cols = {"t": t}
    for j in range(n):
        cols[f"q{j + 1}"] = amp[j] * np.sin(OMEGA * t)
    if derivatives:
        for j in range(n):
            cols[f"dq{j + 1}"] = amp[j] * OMEGA * np.cos(OMEGA * t)
        for j in range(n):
            cols[f"ddq{j + 1}"] = -amp[j] * OMEGA**2 * np.sin(OMEGA * t)
        cols["payload_kg"] = np.where(t >= 1.0, 3.2, 0.0)
    return pd.DataFrame(cols)


def basewrench_frame():
    t = np.linspace(0.0, 1.0, 51)
    g = 9.81
    return pd.DataFrame({"t": t, "fx": 100 * np.sin(5 * t), "fy": 0 * t, "fz": 450 * g + 0 * t,
                         "mx": 0 * t, "my": 800 + 50 * np.cos(5 * t), "mz": 10 * t})


def legloads_frame():
    t = np.linspace(0.0, 1.0, 51)
    cols = {"t": t}
    for i in range(1, 5):
        cols[f"W{i}"] = 7000.0 + 500.0 * i + 0 * t
    for i in range(1, 5):
        cols[f"F{i}"] = 300.0 * i * np.sin(4 * t)
    for i in range(1, 5):
        cols[f"leg{i}"] = cols[f"W{i}"] + cols[f"F{i}"]
    return pd.DataFrame(cols)


def profile_frame():
    t = np.linspace(0.0, 1.0, 101)
    return pd.DataFrame({"t": t, "W": 7500.0 + 0 * t,
                         "F": np.where((t >= 0.2) & (t < 0.4), 1000.0, 0.0)})


def frequency_frame():
    ratio = np.concatenate([np.logspace(-1, 1, 20), [1.0]])
    ratio = np.unique(ratio)
    rows = []
    for u, pa, za_scale in ((1.0, 1e6, 1.0), (5.0, 1e6, 1.0), (5.0, 2e6, 2.0)):
        for r in ratio:
            za = za_scale * 1e7 * abs(1 - r**2 + 0.23j * r) / r
            rows.append(dict(omega_rad_s=178.16 * r, ratio=r, u_V=u, pA_Pa=pa, Za_abs=za,
                             Za_arg_rad=np.angle(1 - r**2 + 0.23j * r) - np.pi / 2,
                             Zp_abs=1 + 10 / u, D_dB=20 * np.log10(1 + 10 / u)))
    return pd.DataFrame(rows)


def simulation_frame(lqg=False):
    t = np.linspace(0.0, 0.5, 251)
    rise = 1.0 - np.exp(-t / 0.05)
    cols = {"t": t, "y": 0.6 + 1e-4 * rise, "v": 2e-3 * np.exp(-t / 0.05),
            "pA": 10.3e6 + 0.5e6 * rise, "pB": 9.5e6 - 0.4e6 * rise,
            "qc": 1e-4 * np.exp(-t / 0.05), "pacc": 10.2e6 + 0.4e6 * rise,
            "pL": 3.8e6 + 0.5e6 * rise, "F": 1000.0 * (t > 0.0)}
    if lqg:
        cols["u"] = np.clip(5 + 5 * np.sin(20 * t), 0, 10)
        cols["yhat"] = cols["y"] + 2e-6 * np.sin(50 * t)
        cols["pAhat"] = cols["pA"] + 2e4 * np.cos(50 * t)
    return pd.DataFrame(cols)


COMPARE_U = (1.0, 5.0, 10.0)


def compare_frame():
    """Scenarios and numbers shaped like Figure 22: delta_p grows with force, the open
    valve gives the lowest delta_p and the largest deviation; least J_eval is at 5 V."""
    rows = []
    scen = [("force_250", 250.0), ("force_1000", 1000.0), ("force_5000", 5000.0),
            ("irregular", 1500.0), ("robot", 800.0)]
    for name, f in scen:
        base = dict(scenario=name, peak_pA=1e7, settling_s=0.3, rms_y=1e-5, min_pB=9e6,
                    energy_J=1.0, J_design=1.0, valve_jumps_per_s=0.0)
        rows.append(dict(base, controller="none", u_V=None, J_eval=3.0 * f, delta_p=4e-5 * f,
                         peak_dy_m=2e-8 * f))
        for u in COMPARE_U:
            rows.append(dict(base, controller="passive", u_V=u, J_eval=f * (1.0 + abs(u - 5.0)),
                             delta_p=3e-5 * f / u**0.3, peak_dy_m=3e-8 * f * u**0.2))
        rows.append(dict(base, controller="lqg", u_V=None, J_eval=0.9 * f, delta_p=1.5e-5 * f,
                         peak_dy_m=3.5e-8 * f))
    frame = pd.DataFrame(rows)
    frame["u_V"] = frame["u_V"].astype(object)  # empty for none/lqg, as the LQG CLI writes
    return frame


def sweep_frame():
    rng = np.random.default_rng(3)
    n = 24
    u = rng.uniform(0.5, 10.0, n)
    force = rng.choice([500.0, 1000.0, 2000.0], n)
    return pd.DataFrame({"run": np.arange(n), "seed": 7, "u_V": u, "shock_force_N": force,
                         "motion": rng.choice(["trapezoidal", "minimum_jerk"], n),
                         "delta_p": 1e-5 * force / u**0.3, "J": force * (1 + abs(u - 5)),
                         "peak_pA": 1e7 + 100 * force})


def leg_move_frame(n=200):
    """A leg extending 0.3 m at 0.15 m/s, then locked."""
    t = np.arange(n) * 0.01
    vs = np.where(t < 1.5, 0.15, 0.0)
    return pd.DataFrame({"t": t, "ys": 0.1 + np.cumsum(vs) * 0.01, "vs": vs,
                         "pA": 4e6 + 0 * t, "pB": 1e5 + 0 * t, "pS": np.where(t < 1.5, 5e6, 26e6),
                         "udir": np.where(t < 1.5, 10.0, 0.0), "q_PA": vs * 1.96e-3,
                         "q_BT": vs * 1.35e-3})


FRAMES = {
    "trajectory": trajectory_frame, "basewrench": basewrench_frame,
    "legloads": legloads_frame, "profile": profile_frame, "frequency": frequency_frame,
    "simulation": simulation_frame, "lqg_run": lambda: simulation_frame(lqg=True),
    "compare": compare_frame, "sweep": sweep_frame, "leg_move": leg_move_frame,
}

# Axes and lines each figure must have for the frames above, and the default size
# (inches) that fixes the PNG's pixel size at 120 dpi.
EXPECTED_AXES = {"trajectory": 4, "basewrench": 2, "legloads": 4, "profile": 2,
                 "frequency": 3, "simulation": 6, "lqg_run": 7,
                 "compare": 5,  # J_eval, force panel, bars, trade-off + colour bar
                 "sweep": 9,  # 3 metrics x 3 inputs
                 "leg_move": 5}
FIGSIZE = {"trajectory": (9.0, 8.0), "basewrench": (9.0, 6.0), "legloads": (10.0, 6.5),
           "profile": (9.0, 5.5), "frequency": (9.0, 8.5), "simulation": (9.0, 11.5),
           "lqg_run": (9.0, 13.0), "compare": (9.0, 14.4), "sweep": (9.4, 7.6),
           "leg_move": (9.0, 10.0)}


def write(path, kind, frame, *, sidecar=True, **extra):
    if sidecar:
        write_csv(path, frame, sidecar=make_sidecar(kind=kind, units={}, **extra))
    else:
        frame.to_csv(path, index=False)
    return path


def png_size(path):
    """Width and height from the PNG header, after checking the signature."""
    raw = path.read_bytes()
    assert raw[:8] == b"\x89PNG\r\n\x1a\n"
    assert raw[12:16] == b"IHDR"
    return struct.unpack(">II", raw[16:24])


def ydata(ax, k=0):
    return np.asarray(ax.get_lines()[k].get_ydata(), dtype=float)


# ----------------------------------------------------------------- CLI, every kind

# A sweep is known only by its sidecar (without one: test_cli_sweep_needs_its_sidecar).
CASES = [(k, True) for k in sorted(FRAMES)] + [(k, False) for k in sorted(FRAMES)
                                               if k != "sweep"]


@pytest.mark.parametrize("kind, with_sidecar", CASES)
def test_cli_draws_every_kind_to_a_valid_png(tmp_path, capsys, kind, with_sidecar):
    csv = write(tmp_path / f"{kind}.csv", kind, FRAMES[kind](), sidecar=with_sidecar)
    assert main(["plot", str(csv)]) == 0
    png = tmp_path / f"{kind}.png"
    w, h = png_size(png)
    fw, fh = FIGSIZE[kind]
    assert (w, h) == (round(fw * 120), round(fh * 120))
    assert png.stat().st_size > 20_000
    img = mpimg.imread(png)
    assert (img[..., :3] < 0.5).mean() > 0.005  # there is ink on the page, not a blank
    out = capsys.readouterr().out
    assert f"({kind}, kind from its {'sidecar' if with_sidecar else 'columns'})" in out


def test_cli_output_option_kind_option_and_formats(tmp_path):
    csv = write(tmp_path / "run.csv", "lqg_run", simulation_frame(lqg=True))
    out = tmp_path / "figs" / "as_sim.svg"
    assert main(["plot", str(csv), "-o", str(out), "--kind", "simulation"]) == 0
    assert out.read_text().lstrip().startswith("<?xml")
    assert not (tmp_path / "run.png").exists()
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["as_sim.svg"]


def test_cli_trajectory_beside_profile_keeps_its_double_suffix(tmp_path):
    csv = write(tmp_path / "X.trajectory.csv", "trajectory", trajectory_frame())
    assert main(["plot", str(csv)]) == 0
    assert (tmp_path / "X.trajectory.png").exists()


# ----------------------------------------------------------------- CLI, bad input

def _no_images(folder):
    return [p.name for p in folder.iterdir() if p.suffix in (".png", ".svg", ".pdf")
            or p.name.startswith(".")]


def test_cli_unknown_kind_exits_2_lists_kinds_and_writes_nothing(tmp_path, capsys):
    csv = write(tmp_path / "odd.csv", "mystery", pd.DataFrame({"a": [1.0, 2.0], "b": [3, 4]}))
    assert main(["plot", str(csv)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "rbs-hsd plot: error:" in err
    assert "sidecar kind 'mystery'" in err and "columns found: a, b" in err
    for kind in FRAMES:
        assert kind in err
    assert _no_images(tmp_path) == []


def test_cli_sweep_needs_its_sidecar(tmp_path, capsys):
    csv = write(tmp_path / "S.csv", "sweep", sweep_frame(), sidecar=False)
    assert main(["plot", str(csv)]) == 2
    assert "no sidecar kind and no known set of columns" in capsys.readouterr().err
    assert _no_images(tmp_path) == []
    assert main(["plot", str(csv), "--kind", "sweep"]) == 0  # the user may say what it is
    png_size(tmp_path / "S.png")


@pytest.mark.parametrize("case, message", [
    ("missing", "file not found"),
    ("nan", "NaN"),
    ("time", "not strictly increasing"),
    ("format", "must end in .png or .pdf or .svg (got '.jpg')"),
    ("forced", r"kind 'lqg_run' needs column(s) u, yhat, pAhat"),
    ("passive_no_u", "passive row(s) without a valve command u_V"),
    ("controller", "unknown controller(s) ['skyhook']"),
    ("sidecar_json", "sidecar is not valid JSON"),
])
def test_cli_bad_input_exits_2_with_a_specific_message(tmp_path, capsys, case, message):
    csv = tmp_path / "bad.csv"
    args = ["plot", str(csv)]
    sim = simulation_frame()
    if case == "nan":
        sim.to_csv(csv, index=False)
        csv.write_text(csv.read_text().replace(str(sim["pA"].iloc[3]), "", 1))
    elif case == "time":
        sim.loc[5, "t"] = sim.loc[4, "t"]
        write(csv, "simulation", sim)
    elif case == "format":
        write(csv, "simulation", sim)
        args += ["-o", str(tmp_path / "bad.jpg")]
    elif case == "forced":
        write(csv, "simulation", sim)
        args += ["--kind", "lqg_run"]
    elif case in ("passive_no_u", "controller"):
        cmp = compare_frame()
        row = cmp.index[cmp["controller"] == "passive"][0]
        if case == "passive_no_u":
            cmp.loc[row, "u_V"] = None
        else:
            cmp.loc[row, "controller"] = "skyhook"
        write(csv, "compare", cmp)
    elif case == "sidecar_json":
        write(csv, "simulation", sim)
        (tmp_path / "bad.csv.json").write_text("{not json")
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err
    assert _no_images(tmp_path) == []


# ----------------------------------------------------------------- figure contents

@pytest.mark.parametrize("kind", sorted(FRAMES))
def test_figure_functions_return_figures_with_the_expected_axes(kind):
    fig = F.FIGURES[kind](FRAMES[kind]())
    assert len(fig.axes) == EXPECTED_AXES[kind]
    for ax in fig.axes:
        if ax.get_label() == "<colorbar>":
            continue
        # every data axis names its unit (or is a shared-axis neighbour of one that does)
        assert ax.get_ylabel() or ax.get_shared_y_axes().get_siblings(ax) != [ax]


def test_trajectory_figure_lines_and_degrees():
    frame = trajectory_frame(n=3)
    fig = F.trajectory_figure(frame)
    q_ax, dq_ax, _ddq_ax, payload_ax = fig.axes
    assert [len(a.get_lines()) for a in fig.axes] == [3, 3, 3, 1]
    np.testing.assert_allclose(ydata(q_ax, 2), frame["q3"] * 180 / math.pi, rtol=1e-12)
    np.testing.assert_allclose(ydata(dq_ax, 0), frame["dq1"] * 180 / math.pi, rtol=1e-12)
    np.testing.assert_allclose(ydata(payload_ax), frame["payload_kg"])
    assert "deg/s" in dq_ax.get_ylabel() and "kg" in payload_ax.get_ylabel()


def test_trajectory_figure_derivatives_by_spline_match_the_analytic_ones():
    frame = trajectory_frame(n=2, derivatives=False)
    fig = F.trajectory_figure(frame)
    assert len(fig.axes) == 3  # no payload column, no twin axis
    t = frame["t"].to_numpy()
    amp = 0.4  # joint 2
    inner = (t > 0.2) & (t < 1.8)  # spline end conditions aside
    dq = ydata(fig.axes[1], 1)[inner] * math.pi / 180
    ddq = ydata(fig.axes[2], 1)[inner] * math.pi / 180
    np.testing.assert_allclose(dq, amp * OMEGA * np.cos(OMEGA * t[inner]), atol=1e-5)
    np.testing.assert_allclose(ddq, -amp * OMEGA**2 * np.sin(OMEGA * t[inner]), atol=1e-3)
    assert "cubic spline" in fig.axes[1].get_title(loc="right")


def test_trajectory_figure_accepts_a_trajectory_object():
    fr = trajectory_frame(n=2)
    traj = Trajectory(t=fr["t"].to_numpy(), q=fr[["q1", "q2"]].to_numpy(),
                      dq=fr[["dq1", "dq2"]].to_numpy(), ddq=fr[["ddq1", "ddq2"]].to_numpy(),
                      payload_kg=fr["payload_kg"].to_numpy())
    fig = F.trajectory_figure(traj)
    assert [len(a.get_lines()) for a in fig.axes] == [2, 2, 2, 1]
    np.testing.assert_allclose(ydata(fig.axes[2], 1), fr["ddq2"] * 180 / math.pi)


def test_basewrench_figure_shows_forces_and_moments_in_si():
    frame = basewrench_frame()
    fig = F.basewrench_figure(frame)
    assert [len(a.get_lines()) for a in fig.axes] == [3, 3]
    np.testing.assert_allclose(ydata(fig.axes[0], 2), 450 * 9.81)
    assert "[N]" in fig.axes[0].get_ylabel() and "[N m]" in fig.axes[1].get_ylabel()


def test_legloads_figure_four_legs_in_kn_with_static_dashed():
    frame = legloads_frame()
    fig = F.legloads_figure(frame)
    assert [len(a.get_lines()) for a in fig.axes] == [2, 2, 2, 2]
    for i, ax in enumerate(fig.axes, start=1):
        np.testing.assert_allclose(ydata(ax, 0), (frame[f"W{i}"] + frame[f"F{i}"]) / 1000)
        np.testing.assert_allclose(ydata(ax, 1), frame[f"W{i}"] / 1000)
        assert ax.get_lines()[1].get_linestyle() == "--"
    assert "left front" in fig.axes[0].get_title() and "right rear" in fig.axes[3].get_title()


def test_profile_figure_total_load_is_w_plus_f():
    frame = profile_frame()
    fig = F.profile_figure(frame)
    assert [len(a.get_lines()) for a in fig.axes] == [1, 2]
    peak = ydata(fig.axes[1], 0).max()
    assert peak == pytest.approx((7500.0 + 1000.0) / 1000)


def test_frequency_figure_one_d_curve_per_setting_and_za_drawn_once_per_distinct_curve():
    fig = F.frequency_figure(frequency_frame(), sidecar={"kind": "frequency",
                                                         "parameters": {"inductance":
                                                                        "physical"}})
    d_ax, za_ax, ph_ax = fig.axes
    assert len(d_ax.get_lines()) == 3 + 1  # three (u, pA) settings + the ratio = 1 marker
    assert len(za_ax.get_lines()) == 2 + 1 and len(ph_ax.get_lines()) == 2 + 1
    assert d_ax.get_xscale() == "log" and za_ax.get_yscale() == "log"
    assert ydata(d_ax, 0)[0] == pytest.approx(20 * math.log10(11.0))  # u = 1 V
    assert "inductance: physical" in fig.get_suptitle()


def test_simulation_figure_units():
    frame = simulation_frame()
    fig = F.simulation_figure(frame)
    y_ax, v_ax, p_ax, pb_ax, q_ax, f_ax = fig.axes
    assert [len(a.get_lines()) for a in fig.axes] == [1, 1, 2, 2, 1, 1]
    np.testing.assert_allclose(ydata(y_ax), (frame["y"] - 0.6) * 1000, atol=1e-12)
    assert "y(0) = 600 mm" in y_ax.get_ylabel()
    assert ydata(v_ax)[0] == pytest.approx(2.0)  # 2e-3 m/s -> 2 mm/s
    assert ydata(p_ax, 0)[0] == pytest.approx(10.3)  # MPa
    assert ydata(pb_ax, 0)[0] == pytest.approx(9.5) and ydata(pb_ax, 1)[0] == pytest.approx(3.8)
    assert ydata(q_ax)[0] == pytest.approx(6.0)  # 1e-4 m^3/s = 6 L/min
    assert ydata(f_ax)[-1] == pytest.approx(1.0)  # kN


def test_lqg_run_figure_overlays_estimates_and_shows_the_command():
    frame = simulation_frame(lqg=True)
    fig = F.lqg_run_figure(frame)
    assert [len(a.get_lines()) for a in fig.axes] == [2, 1, 3, 2, 1, 1, 3]  # u and the 0 V, 10 V range lines
    np.testing.assert_allclose(ydata(fig.axes[0], 1), (frame["yhat"] - 0.6) * 1000, atol=1e-12)
    np.testing.assert_allclose(ydata(fig.axes[2], 1), frame["pAhat"] / 1e6)
    np.testing.assert_allclose(ydata(fig.axes[6]), frame["u"])
    assert "[V]" in fig.axes[6].get_ylabel()


def test_compare_figure_panels_and_least_j_passive_line():
    frame = compare_frame()
    fig = F.compare_figure(frame)
    j_ax, force_ax, bar_ax, trade_ax, cbar = fig.axes
    assert cbar.get_label() == "<colorbar>"
    # J_eval over the best fixed command's (f, at 5 V by construction): no damper 3, LQG 0.9
    pts = {ln.get_label(): ln.get_ydata() for ln in j_ax.get_lines()}
    np.testing.assert_allclose(pts["no damper"], [3.0] * 5)
    np.testing.assert_allclose(pts["LQG"], [0.9] * 5)
    assert [t.get_text() for t in j_ax.get_xticklabels()][:2] == ["force_250", "force_1000"]
    # one thin line per fixed command, least-J passive, no damper, LQG
    assert len(force_ax.get_lines()) == len(COMPARE_U) + 3
    best = force_ax.get_lines()[len(COMPARE_U)]
    assert best.get_label() == "passive, least J_eval"
    np.testing.assert_allclose(best.get_xdata(), [250.0, 1000.0, 5000.0])
    # J is least at 5 V by construction, so the line is the 5 V delta_p, in %
    np.testing.assert_allclose(best.get_ydata(),
                               [100 * 3e-5 * f / 5.0**0.3 for f in (250.0, 1000.0, 5000.0)])
    lqg = next(ln for ln in force_ax.get_lines() if ln.get_label() == "LQG")
    np.testing.assert_allclose(lqg.get_ydata(), [100 * 1.5e-5 * f for f in (250, 1000, 5000)])
    assert force_ax.get_xscale() == "log"
    # bars: irregular and robot x (none, passive least J, LQG)
    assert len(bar_ax.patches) == 2 * 3
    assert [t.get_text() for t in bar_ax.get_xticklabels()] == ["irregular", "robot"]
    # trade-off: per scenario a passive curve (one point per command), its envelope
    # (dashed), an LQG star and a cross
    assert len(trade_ax.get_lines()) == 5 * 4
    curve = trade_ax.get_lines()[0]
    np.testing.assert_allclose(curve.get_xdata(), [3e-8 * 250 * u**0.2 * 1e3 for u in COMPARE_U])
    assert "[mm]" in trade_ax.get_xlabel() and "[%]" in trade_ax.get_ylabel()


def test_compare_figure_without_other_scenarios_has_no_bar_panel():
    frame = compare_frame()
    frame = frame[frame["scenario"].str.startswith("force_")]
    fig = F.compare_figure(frame)
    assert len(fig.axes) == 4  # J_eval, force panel, trade-off, colour bar


def test_sweep_axes_from_metric_names_and_from_the_sidecar():
    frame = sweep_frame()
    ins, mets = SF.sweep_axes_names(frame)
    # run and seed are bookkeeping; seed is also constant
    assert ins == ["u_V", "shock_force_N", "motion"]
    assert mets == ["J", "delta_p", "peak_pA"]
    side = {"kind": "sweep", "inputs": {"u_V": [0.5, 10]}, "metrics": ["delta_p"]}
    fig = F.sweep_figure(frame, sidecar=side)
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    pts = ax.collections[0].get_offsets()
    np.testing.assert_allclose(pts[:, 0], frame["u_V"])
    np.testing.assert_allclose(pts[:, 1], frame["delta_p"] * 100)  # shown in %
    assert ax.get_ylabel() == "delta_p [%]"


def test_sweep_categorical_input_and_units_from_the_sidecar():
    frame = sweep_frame()
    fig = F.sweep_figure(frame, sidecar={"kind": "sweep", "units": {"peak_pA": "Pa"}},
                         inputs=["motion"], metrics=["peak_pA"])
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["minimum_jerk", "trapezoidal"] or \
        [t.get_text() for t in ax.get_xticklabels()] == ["trapezoidal", "minimum_jerk"]
    np.testing.assert_allclose(ax.collections[0].get_offsets()[:, 1], frame["peak_pA"] / 1e6)
    assert ax.get_ylabel() == "peak_pA [MPa]"
    fig = F.sweep_figure(frame, inputs=["shock_force_N"], metrics=["J"])
    assert fig.axes[0].get_xlabel() == "shock_force_N [N]"  # unit from the name's suffix


def test_sweep_errors_name_the_problem():
    frame = sweep_frame()
    with pytest.raises(InputFileError, match="input column.*nope"):
        F.sweep_figure(frame, inputs=["nope"])
    with pytest.raises(InputFileError, match="cannot tell varied inputs"):
        F.sweep_figure(frame[["run", "u_V", "shock_force_N"]])


def test_figure_functions_reject_missing_columns_and_empty_tables():
    with pytest.raises(InputFileError, match=r"needs column\(s\) pacc"):
        F.simulation_figure(simulation_frame().drop(columns="pacc"))
    with pytest.raises(InputFileError, match="no rows"):
        F.profile_figure(profile_frame().iloc[:0])
    with pytest.raises(TypeError, match="DataFrame"):
        F.profile_figure([1, 2, 3])
    with pytest.raises(InputFileError, match="unknown kind"):
        F.figure_for("tornado", profile_frame())


def test_read_plot_input_reads_a_parquet_sweep(tmp_path):
    pytest.importorskip("pyarrow")
    path = tmp_path / "S.parquet"
    sweep_frame().to_parquet(path)
    (tmp_path / "S.parquet.json").write_text('{"kind": "sweep"}')
    data = read_plot_input(path)
    assert data.kind == "sweep" and len(data.frame) == 24
    assert main(["plot", str(path)]) == 0
    png_size(tmp_path / "S.png")


# ----------------------------------------------------------------- long series

def test_envelope_keeps_every_sample_of_a_short_line():
    np.testing.assert_array_equal(C.envelope_indices(np.zeros(C.MAX_LINE_POINTS)),
                                  np.arange(C.MAX_LINE_POINTS))


def test_long_line_is_thinned_but_keeps_its_peaks_and_ends():
    n = 200_001
    t = np.linspace(0.0, 200.0, n)
    f = 50.0 * np.sin(2 * np.pi * 0.37 * t)
    f[123_457] = 4000.0  # a one-sample shock a plain stride would miss
    f[54_321] = -2500.0
    frame = pd.DataFrame({"t": t, "W": 7500.0, "F": f})
    line = F.profile_figure(frame).axes[0].get_lines()[0]
    x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    assert len(y) <= C.MAX_LINE_POINTS + 2
    assert y.max() == pytest.approx(4.0) and y.min() == pytest.approx(-2.5)  # kN
    assert x[0] == 0.0 and x[-1] == 200.0 and np.all(np.diff(x) > 0)
    # the envelope is kept everywhere: in every 10 s window (several periods, many
    # buckets) the thinned line reaches the highest and lowest sample of the data
    for k in range(20):
        win, full = ((a >= 10 * k) & (a < 10 * (k + 1)) for a in (x, t))
        assert y[win].max() == pytest.approx(f[full].max() / 1000, rel=1e-3)
        assert y[win].min() == pytest.approx(f[full].min() / 1000, rel=1e-3)


def test_figures_show_themselves_in_jupyter_without_pyplot():
    from matplotlib.figure import Figure

    fig = F.profile_figure(profile_frame())
    assert isinstance(fig, Figure)
    png = fig._repr_png_()  # what IPython calls when no pyplot display hook is installed
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", png[16:24])
    assert (w, h) == (round(9.0 * fig.dpi), round(5.5 * fig.dpi))


def test_compare_least_j_ignores_runs_without_a_cost(tmp_path):
    frame = compare_frame()
    five = (frame["controller"] == "passive") & (frame["u_V"] == 5.0)
    frame.loc[five & (frame["scenario"] == "force_1000"), "J_eval"] = np.nan
    csv = write(tmp_path / "C.csv", "compare", frame.assign(J_eval=frame["J_eval"].astype(object)))
    data = read_plot_input(csv)
    best = F.compare_figure(data.frame).axes[1].get_lines()[len(COMPARE_U)]
    # at 1000 N the 5 V run has no J; of 1 V (J = 5000) and 10 V (J = 6000), 1 V wins
    np.testing.assert_allclose(best.get_ydata()[1], 100 * 3e-5 * 1000.0 / 1.0**0.3)


def test_leg_move_figure_draws_the_stroke_and_marks_the_lock():
    frame = leg_move_frame()
    fig = F.leg_move_figure(frame, sidecar={"t_lock_s": 1.5, "damper_open_s": 1.7})
    stroke, speed, press, cmd, flow = fig.axes
    np.testing.assert_allclose(ydata(stroke), frame["ys"])
    np.testing.assert_allclose(ydata(speed), frame["vs"] * 1e3)      # mm/s
    np.testing.assert_allclose(ydata(flow), frame["q_PA"] * 6e4)     # L/min
    np.testing.assert_allclose(ydata(cmd), frame["udir"])
    assert len(press.get_lines()) == 3 + 2                          # p_A, p_B, p_S + marks
    # the lock (dashed) and the damping valve's opening (dotted) on every panel
    xs = sorted({float(line.get_xdata()[0]) for line in stroke.get_lines()[1:]})
    assert xs == [1.5, 1.7]


def _platform_frame(u):
    t = np.linspace(0.0, 1.0, 201)
    cols = {"t": t, "z": 1e-5 * np.sin(20 * t), "roll": 1e-5 * np.cos(20 * t),
            "pitch": 1e-5 * np.sin(30 * t)}
    for key, base in (("y", 0.3), ("pA", 1e7), ("pB", 9.5e6), ("qc", 0.0), ("pacc", 1e7),
                      ("foot", 9e3)):
        for i in range(1, 5):
            cols[f"{key}{i}"] = base * (1 + 1e-3 * np.sin(10 * t + i))
    for i in range(1, 5):
        cols[f"u{i}"] = u(t, i)
    for c in ("tool_dx", "tool_dy", "tool_dz"):
        cols[c] = 1e-5 * np.sin(15 * t)
    cols["tool_err"] = np.sqrt(3) * np.abs(cols["tool_dx"])
    return pd.DataFrame(cols)


def test_platform_figure_shows_the_commands_when_they_change():
    """A controlled run gets a fifth axes with u1..u4; a fixed one names its command
    instead; legends sit beside the axes (not on the traces); the modes' frequency axis
    is linear."""
    from rbs_hsd.plotting.figures import figure_for

    fixed = figure_for("platform", _platform_frame(lambda t, i: np.full(t.size, 1.5)))
    assert len(fixed.axes) == 4 and "fixed at 1.5 V" in fixed.axes[0].get_title(loc="left")
    moved = figure_for("platform", _platform_frame(lambda t, i: 1.5 + (t > 0.5) * i))
    assert len(moved.axes) == 5 and moved.axes[4].get_ylabel() == "valve command u [V]"
    assert len(moved.axes[4].get_lines()) == 4
    for ax in moved.axes:
        assert ax.get_legend().get_bbox_to_anchor().x0 > ax.get_window_extent().x1 - 1
    modes = pd.DataFrame({"mode": ["heave", "hydraulic_1"], "omega_rad_s": [60.7, 1797.0],
                          "frequency_hz": [9.66, 286.0], "zeta": [0.03, 0.29],
                          "heave": [1.0, 0.1], "roll": [0.0, 1.0], "pitch": [-0.1, 0.2]})
    assert figure_for("platform_modes", modes).axes[0].get_xscale() == "linear"
