"""``rbs-hsd basewrench``: output contract, sidecar, bad input -> exit 2 and no file."""

import numpy as np
import pandas as pd
import pytest

from rbs_hsd.cli import main
from rbs_hsd.files import trajectory_to_csv
from rbs_hsd.io import read_sidecar
from robot.fourier import fourier_for_limits
from robot.model import load_robot

G = 9.81


def _static_csv(tmp_path, n_joints=6, rows=5, payload=None, name="T.csv"):
    df = pd.DataFrame({"t": np.arange(rows) * 0.01})
    for j in range(1, n_joints + 1):
        df[f"q{j}"] = 0.1 * j
    for j in range(1, n_joints + 1):
        df[f"dq{j}"] = 0.0
        df[f"ddq{j}"] = 0.0
    if payload is not None:
        df["payload_kg"] = payload
    p = tmp_path / name
    df.to_csv(p, index=False)
    return p


def test_static_file(tmp_path, capsys):
    t = _static_csv(tmp_path, payload=[0, 0, 3.5, 3.5, 0])
    out = tmp_path / "W.csv"
    assert main(["basewrench", "--trajectory", str(t), "-o", str(out)]) == 0
    df = pd.read_csv(out)
    assert list(df.columns) == ["t", "fx", "fy", "fz", "mx", "my", "mz"]
    np.testing.assert_allclose(df["fz"], np.array([450, 450, 453.5, 453.5, 450]) * G,
                               rtol=1e-12)
    side = read_sidecar(out)
    assert side["kind"] == "basewrench"
    assert side["units"]["fz"] == "N" and side["units"]["mx"] == "N m"
    assert side["parameters"]["gravity_m_s2"] == 9.81
    assert side["parameters"]["payload"]["masses_kg"] == [0.0, 3.5]
    assert side["robot"]["source"] == "irb4600"
    assert "wrote" in capsys.readouterr().out


def test_payload_flag_and_methods_agree(tmp_path):
    robot = load_robot()
    tr = fourier_for_limits(robot, fraction=0.4, period=2.0, dt=0.01, seed=3)
    t = trajectory_to_csv(tr, tmp_path / "T.csv")
    outs = {}
    for method in ("fixed", "freeflyer"):
        out = tmp_path / f"W_{method}.csv"
        assert main(["basewrench", "--trajectory", str(t), "--payload-kg", "10",
                     "--method", method, "-o", str(out)]) == 0
        outs[method] = pd.read_csv(out).to_numpy()
    np.testing.assert_allclose(outs["fixed"], outs["freeflyer"], rtol=0,
                               atol=1e-9 * np.abs(outs["freeflyer"]).max())
    # mean vertical force over whole periods of a periodic motion = weight
    assert outs["fixed"][:-1, 3].mean() == pytest.approx(460 * G, rel=1e-6)
    side = read_sidecar(tmp_path / "W_fixed.csv")
    assert side["parameters"]["payload"]["source"] == "--payload-kg"


def test_other_robot(tmp_path):
    r = load_robot("ur10")
    t = _static_csv(tmp_path)
    out = tmp_path / "W.csv"
    assert main(["basewrench", "--trajectory", str(t), "--robot", "ur10", "-o", str(out)]) == 0
    assert pd.read_csv(out)["fz"].iloc[0] == pytest.approx(r.total_mass * G, rel=1e-12)


def _bad(tmp_path, capsys, args):
    out = tmp_path / "W.csv"
    code = main(["basewrench", *args, "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert not out.exists() and not (tmp_path / "W.csv.json").exists()
    assert len(err.strip().splitlines()) == 1 and "error" in err
    return err


def test_bad_inputs(tmp_path, capsys):
    good = _static_csv(tmp_path)
    df = pd.read_csv(good)
    df.drop(columns=["q4"]).to_csv(tmp_path / "noq4.csv", index=False)
    assert "q4" in _bad(tmp_path, capsys, ["--trajectory", str(tmp_path / "noq4.csv")])
    df.assign(t=[0, 1, 1, 2, 3]).to_csv(tmp_path / "time.csv", index=False)
    assert "increasing" in _bad(tmp_path, capsys, ["--trajectory", str(tmp_path / "time.csv")])
    df.assign(q1=[0, np.nan, 0, 0, 0]).to_csv(tmp_path / "nan.csv", index=False)
    assert "NaN" in _bad(tmp_path, capsys, ["--trajectory", str(tmp_path / "nan.csv")])
    err = _bad(tmp_path, capsys, ["--trajectory", str(good), "--robot", "panda"])
    assert "wrong joint count" in err and str(good) in err
    err = _bad(tmp_path, capsys, ["--trajectory", str(good), "--payload-kg", "30"])
    assert "capacity" in err
    df.assign(dq2=[0, 0, 5.0, 0, 0]).to_csv(tmp_path / "lim.csv", index=False)
    err = _bad(tmp_path, capsys, ["--trajectory", str(tmp_path / "lim.csv")])
    assert "q2 (joint_2)" in err and "speed limit" in err and "t = 0.02 s" in err
    assert "not found" in _bad(tmp_path, capsys, ["--trajectory", str(tmp_path / "none.csv")])


def test_bad_urdf(tmp_path, capsys):
    urdf = tmp_path / "broken.urdf"
    urdf.write_text("<robot name='x'><link name='a'>")
    err = _bad(tmp_path, capsys, ["--trajectory", str(_static_csv(tmp_path)), "--urdf",
                                  str(urdf)])
    assert "broken.urdf" in err and "does not parse" in err


def test_help_explains_units(capsys):
    with pytest.raises(SystemExit):
        main(["basewrench", "--help"])
    out = capsys.readouterr().out
    assert "rad/s^2" in out and "N m" in out and "kg" in out


# ----------------------------------------------------------- chunked processing (long files)
def _fourier_file(tmp_path, payload_step=False):
    robot = load_robot()
    tr = fourier_for_limits(robot, fraction=0.4, period=1.0, dt=0.01, seed=5)
    if payload_step:
        pk = np.where(tr.t >= 0.33, 3.5, 0.0)
        tr = type(tr)(t=tr.t, q=tr.q, dq=tr.dq, ddq=tr.ddq, payload_kg=pk,
                      joint_names=tr.joint_names, meta=tr.meta)
    return robot, tr, trajectory_to_csv(tr, tmp_path / "T.csv")


@pytest.mark.parametrize("method", ["fixed", "freeflyer"])
def test_chunked_output_equals_in_memory_wrench(tmp_path, method):
    from robot.payload import Payload
    from robot.wrench import base_wrench

    robot, tr, t = _fourier_file(tmp_path, payload_step=True)
    ref = base_wrench(robot, tr, payload=Payload.brick(), method=method).to_dataframe()
    texts = []
    for chunk in ("7", "100000"):
        out = tmp_path / f"W{chunk}.csv"
        assert main(["basewrench", "--trajectory", str(t), "--method", method,
                     "--chunk", chunk, "-o", str(out)]) == 0
        texts.append(out.read_text())
        np.testing.assert_array_equal(pd.read_csv(out).to_numpy(), ref.to_numpy())
    assert texts[0] == texts[1]  # same bytes whatever the chunking (one header)
    side = read_sidecar(tmp_path / "W7.csv")
    assert side["n_samples"] == tr.t.size
    assert side["parameters"]["payload"]["masses_kg"] == [0.0, 3.5]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_chunked_bad_rows_late_in_the_file(tmp_path, capsys):
    _, _tr, t = _fourier_file(tmp_path)
    df = pd.read_csv(t)
    df.loc[23, "q3"] = np.nan
    df.to_csv(tmp_path / "nan.csv", index=False)
    err = _bad(tmp_path, capsys, ["--trajectory", str(tmp_path / "nan.csv"), "--chunk", "7"])
    assert "NaN" in err and "data row 24" in err
    # time going back exactly at a chunk boundary (rows 14 | 15)
    df = pd.read_csv(t)
    df.loc[14, "t"] = df.loc[13, "t"]
    df.to_csv(tmp_path / "time.csv", index=False)
    err = _bad(tmp_path, capsys, ["--trajectory", str(tmp_path / "time.csv"), "--chunk", "7"])
    assert "not strictly increasing (row 15" in err
    # a speed-limit violation in the fourth chunk names the file-wide sample and time
    df = pd.read_csv(t)
    df.loc[30, "dq2"] = 5.0
    df.to_csv(tmp_path / "lim.csv", index=False)
    err = _bad(tmp_path, capsys, ["--trajectory", str(tmp_path / "lim.csv"), "--chunk", "7"])
    assert "speed limit" in err and "(data row 31)" in err and "t = 0.3 s" in err
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    err = _bad(tmp_path, capsys, ["--trajectory", str(t), "--chunk", "0"])
    assert "--chunk" in err
