"""Kind detection for ``rbs-hsd plot``: sidecar first, else columns; clear errors."""

from __future__ import annotations

import pytest

from rbs_base.errors import InputFileError
from rbs_hsd.plotting.kinds import (
    KINDS,
    detect_kind,
    joint_count,
    kind_from_columns,
    missing_columns,
)

SIM = ["t", "y", "v", "pA", "pB", "qc", "pacc", "pL", "F"]
COLUMNS = {
    "trajectory": ["t", "q1", "q2", "q3", "dq1", "dq2", "dq3", "ddq1", "ddq2", "ddq3",
                   "payload_kg"],
    "basewrench": ["t", "fx", "fy", "fz", "mx", "my", "mz"],
    "legloads": ["t"] + [f"{p}{i}" for p in ("W", "F", "leg") for i in range(1, 5)],
    "profile": ["t", "W", "F"],
    "frequency": ["omega_rad_s", "ratio", "u_V", "pA_Pa", "Za_abs", "Za_arg_rad", "Zp_abs",
                  "D_dB"],
    "simulation": SIM,
    "lqg_run": SIM + ["u", "yhat", "pAhat"],
    "compare": ["scenario", "controller", "u_V", "J_eval", "J_design", "delta_p", "peak_pA",
                "peak_dy_m", "settling_s", "rms_y", "min_pB", "energy_J", "valve_jumps_per_s"],
}


@pytest.mark.parametrize("kind", sorted(COLUMNS))
def test_each_kind_is_found_from_its_columns_alone(kind):
    det = detect_kind(COLUMNS[kind])
    assert (det.kind, det.source, det.note) == (kind, "columns", None)


def test_column_order_does_not_matter():
    assert kind_from_columns(list(reversed(COLUMNS["legloads"]))) == "legloads"


def test_lqg_run_wins_over_simulation_whose_columns_it_contains():
    assert kind_from_columns(COLUMNS["lqg_run"]) == "lqg_run"
    assert kind_from_columns(COLUMNS["simulation"]) == "simulation"


def test_trajectory_without_derivatives_and_joint_count():
    cols = ["t", "q1", "q2", "q3", "q4", "q5", "q6"]
    assert kind_from_columns(cols) == "trajectory"
    assert joint_count(cols) == 6
    assert joint_count(["t", "q2"]) == 0


def test_trajectory_with_gap_or_partial_derivatives_does_not_fit():
    assert missing_columns("trajectory", ["t", "q1", "q3"]) == ["q2 (found q3)"]
    assert missing_columns("trajectory", ["t", "q1", "q2", "dq1"]) == ["dq2"]
    assert kind_from_columns(["t", "q1", "q2", "dq1"]) is None


def test_sidecar_kind_is_used_first():
    # A sweep table cannot be recognised by its columns, only by its sidecar.
    cols = ["u_V", "force_N", "delta_p", "J"]
    assert kind_from_columns(cols) is None
    det = detect_kind(cols, sidecar={"kind": "sweep"})
    assert (det.kind, det.source) == ("sweep", "sidecar")


def test_sidecar_kind_that_columns_do_not_fit_falls_back_to_columns_with_a_note():
    # e.g. `rbs-hsd profile bricklaying` writes leg loads; a sidecar calling it a profile
    # must not make the plot fail when the columns say what it is.
    det = detect_kind(COLUMNS["legloads"], sidecar={"kind": "profile"})
    assert (det.kind, det.source) == ("legloads", "columns")
    assert "'profile'" in det.note and "W" in det.note


def test_unknown_sidecar_kind_with_known_columns_is_drawn_by_columns():
    det = detect_kind(COLUMNS["basewrench"], sidecar={"kind": "wrench_v2"})
    assert det.kind == "basewrench" and "wrench_v2" in det.note


def test_unknown_kind_error_lists_known_kinds_and_found_columns():
    with pytest.raises(InputFileError) as exc:
        detect_kind(["a", "b"], source_name="X.csv")
    msg = str(exc.value)
    assert msg.startswith("X.csv:")
    for name in KINDS:
        assert name in msg
    assert "columns found: a, b" in msg


def test_unknown_sidecar_kind_and_unknown_columns_names_the_sidecar_kind():
    with pytest.raises(InputFileError, match="sidecar kind 'tornado'"):
        detect_kind(["a", "b"], sidecar={"kind": "tornado"})


def test_forced_kind_must_be_known_and_fit():
    assert detect_kind(COLUMNS["lqg_run"], forced="simulation").kind == "simulation"
    with pytest.raises(InputFileError, match="unknown kind 'bogus'"):
        detect_kind(COLUMNS["profile"], forced="bogus")
    with pytest.raises(InputFileError, match=r"needs column\(s\) u, yhat, pAhat"):
        detect_kind(COLUMNS["simulation"], forced="lqg_run")
