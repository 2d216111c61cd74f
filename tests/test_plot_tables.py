"""rbs-hsd plot on the demo's summary table and on sensitivity tables; image file mode."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")

import pandas as pd
import pytest

from rbs_base.errors import InputFileError
from rbs_hsd.cli import main
from rbs_hsd.plotting import kind_from_columns, plot_file
from rbs_hsd.plotting.figures import demo_summary_figure, sensitivity_figure

PNG = b"\x89PNG\r\n\x1a\n"


def _summary() -> pd.DataFrame:
    return pd.DataFrame({
        "case": ["none", "passive", "lqg"], "u_V": [float("nan"), 0.5, float("nan")],
        "peak_leg_N": [1.04e4] * 3, "peak_pA_MPa": [11.6, 11.3, 11.3],
        "delta_p": [0.034, 0.0048, 0.0077], "settling_shock_s": [3.7, 0.17, 0.2],
        "settling_cycle_s": [80.3, 80.0, 80.2], "peak_dy_mm": [0.14, 0.34, 0.33],
        "min_pB_MPa": [9.2, 8.6, 8.7], "energy_J": [0.02, 0.56, 1.09],
        "J_eval": [1.37e4, 1819.0, 1814.0], "J_design": [1.4e4, 1900.0, 1800.0],
        "valve_jumps_per_s": [0.0, 0.0, 0.0]})


def _sensitivity() -> pd.DataFrame:
    rows = []
    for metric, unit in (("delta_p", "1"), ("J", "1")):
        for name, lo, hi, c_lo, c_hi in (("m", 300.0, 1500.0, 0.19, -0.15),
                                         ("W", 5000.0, 1e4, float("nan"), -0.11)):
            rows.append({"parameter": name, "unit": "kg" if name == "m" else "N", "low": lo,
                         "high": hi, "default": 750.0, "metric": metric, "metric_unit": unit,
                         "baseline": 0.0123, "value_low": 0.0146, "value_high": 0.0104,
                         "change_low": c_lo, "change_high": c_hi,
                         "swing": abs(c_hi - c_lo), "failed": ""})
    return pd.DataFrame(rows)


def test_tables_are_recognised_by_their_columns():
    assert kind_from_columns(_summary().columns) == "demo_summary"
    assert kind_from_columns(_sensitivity().columns) == "sensitivity"


def test_summary_figure_has_one_panel_per_metric_with_the_cases():
    fig = demo_summary_figure(_summary())
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == 7
    titles = [ax.get_title() for ax in shown]
    assert "delta_p on p_A [%]" in titles and "settling after the step [s]" in titles
    labels = [t.get_text() for t in shown[0].get_xticklabels()]
    assert labels == ["none", "passive\n(0.5 V)", "lqg"]
    # delta_p is drawn in percent
    heights = [p.get_height() for p in shown[0].patches]
    assert heights == pytest.approx([3.4, 0.48, 0.77])


def test_sensitivity_figure_labels_a_failed_end():
    fig = sensitivity_figure(_sensitivity())
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert "failed" in texts and "+19 %" in texts and "-15 %" in texts


def test_plot_writes_images_with_the_mode_of_a_plain_open(tmp_path):
    for name, frame in (("summary", _summary()), ("sens", _sensitivity())):
        csv = tmp_path / f"{name}.csv"
        frame.to_csv(csv, index=False)
        assert main(["plot", str(csv)]) == 0
        png = tmp_path / f"{name}.png"
        assert png.read_bytes()[:8] == PNG
        mask = os.umask(0)
        os.umask(mask)
        assert png.stat().st_mode & 0o777 == 0o666 & ~mask


def test_bad_table_values_are_refused(tmp_path):
    bad = _sensitivity()
    bad["low"] = "three hundred"
    csv = tmp_path / "bad.csv"
    bad.to_csv(csv, index=False)
    with pytest.raises(InputFileError, match="non-numeric values in column"):
        plot_file(csv, output=tmp_path / "bad.png")
    assert not (tmp_path / "bad.png").exists()
