"""Chunked trajectory reading (robot.trajectory.iter_trajectory_csv) and chunked CSV
writing (rbs_hsd.io.write_csv_chunks): same data as the whole-file functions, atomic."""

import numpy as np
import pandas as pd
import pytest

from rbs_base.errors import InputFileError, ParameterError
from rbs_hsd.files import iter_trajectory_csv, trajectory_from_csv, trajectory_to_csv
from rbs_hsd.io import read_sidecar, write_csv, write_csv_chunks
from robot.fourier import fourier_trajectory


def _traj(n=50):
    a = np.array([[0.3, 0.1]] * 6)
    return fourier_trajectory(q0=np.zeros(6), a=a, phi=np.zeros_like(a), omega=2.0,
                              t=np.linspace(0.0, 1.0, n))


def test_chunks_concatenate_to_the_whole_file(tmp_path):
    p = trajectory_to_csv(_traj(), tmp_path / "T.csv")
    whole = trajectory_from_csv(p, n_joints=6)
    parts = list(iter_trajectory_csv(p, n_joints=6, chunk=8))
    assert [x.n_samples for x in parts] == [8] * 6 + [2]
    assert [x.meta["first_row"] for x in parts] == list(range(0, 50, 8))
    for name in ("t", "q", "dq", "ddq"):
        np.testing.assert_array_equal(np.concatenate([getattr(x, name) for x in parts]),
                                      getattr(whole, name))


def test_file_without_derivatives_is_read_whole(tmp_path):
    p = tmp_path / "T.csv"
    _traj().to_dataframe().filter(regex=r"^(t|q\d)$").to_csv(p, index=False)
    parts = list(iter_trajectory_csv(p, chunk=8))
    assert len(parts) == 1 and parts[0].n_samples == 50
    assert "CubicSpline" in parts[0].meta["derivatives"]


def test_bad_files(tmp_path):
    with pytest.raises(InputFileError, match="not found"):
        list(iter_trajectory_csv(tmp_path / "none.csv"))
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(InputFileError, match="empty.csv: not a readable CSV"):
        list(iter_trajectory_csv(tmp_path / "empty.csv"))
    p = tmp_path / "header.csv"
    _traj().to_dataframe().iloc[:0].to_csv(p, index=False)
    with pytest.raises(InputFileError, match="no data rows"):
        list(iter_trajectory_csv(p))
    df = _traj().to_dataframe()
    df["q2"] = df["q2"].astype(object)
    df.loc[20, "q2"] = "x"
    df.to_csv(tmp_path / "text.csv", index=False)
    with pytest.raises(InputFileError, match="non-numeric values in column"):
        list(iter_trajectory_csv(tmp_path / "text.csv", chunk=8))
    df = _traj().to_dataframe()
    df.loc[33, "ddq6"] = np.inf
    df.to_csv(tmp_path / "inf.csv", index=False)
    with pytest.raises(InputFileError, match="infinite"):
        list(iter_trajectory_csv(tmp_path / "inf.csv", chunk=8))
    with pytest.raises(InputFileError, match="wrong joint count"):
        list(iter_trajectory_csv(trajectory_to_csv(_traj(), tmp_path / "T.csv"), n_joints=7))
    with pytest.raises(ParameterError, match="chunk"):
        list(iter_trajectory_csv(tmp_path / "T.csv", chunk=0))


def _frames(n_chunks, *, fail_at=None, rename_at=None):
    for k in range(n_chunks):
        if k == fail_at:
            raise InputFileError("bad chunk")
        df = pd.DataFrame({"t": np.arange(3) + 3.0 * k, "x": np.array([0.1, 1 / 3, 2e-17])})
        yield df.rename(columns={"x": "y"}) if k == rename_at else df


def test_write_csv_chunks_matches_write_csv(tmp_path):
    whole = pd.concat(list(_frames(4)), ignore_index=True)
    write_csv(tmp_path / "a.csv", whole, sidecar={"kind": "x"})
    calls = []
    write_csv_chunks(tmp_path / "b.csv", _frames(4),
                     sidecar=lambda: calls.append(1) or {"kind": "x", "rows": 12})
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert calls == [1] and read_sidecar(tmp_path / "b.csv")["rows"] == 12
    back = pd.read_csv(tmp_path / "b.csv")
    np.testing.assert_array_equal(back.to_numpy(), whole.to_numpy())  # round trip


@pytest.mark.parametrize("kw, exc, match", [
    ({"fail_at": 2}, InputFileError, "bad chunk"),
    ({"rename_at": 1}, ValueError, "differ"),
])
def test_write_csv_chunks_leaves_nothing_on_failure(tmp_path, kw, exc, match):
    with pytest.raises(exc, match=match):
        write_csv_chunks(tmp_path / "c.csv", _frames(4, **kw), sidecar={"kind": "x"})
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="no data"):
        write_csv_chunks(tmp_path / "c.csv", iter(()), sidecar={"kind": "x"})
    assert list(tmp_path.iterdir()) == []


def test_trajectory_to_csv_chunking_gives_the_same_bytes(tmp_path):
    tr = _traj(23)
    tr = type(tr)(t=tr.t, q=tr.q, dq=tr.dq, ddq=tr.ddq, payload_kg=np.linspace(0, 3, 23))
    a = trajectory_to_csv(tr, tmp_path / "a.csv", chunk=5)
    b = trajectory_to_csv(tr, tmp_path / "b.csv")
    assert a.read_bytes() == b.read_bytes()
    back = trajectory_from_csv(a)
    np.testing.assert_array_equal(back.payload_kg, tr.payload_kg)
    with pytest.raises(ParameterError, match="chunk"):
        trajectory_to_csv(tr, tmp_path / "c.csv", chunk=0)
    assert not (tmp_path / "c.csv").exists()
