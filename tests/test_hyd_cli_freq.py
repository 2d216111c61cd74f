"""CLI tests of ``rbs-hsd frequency`` and ``rbs-hsd params`` (in-process, via cli.main)."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from hydraulics.params import HSDParams
from rbs_hsd.cli import main
from rbs_hsd.files import load_params

RHO, NU, K = 866.0, 32e-6, 1.8e9
R_T, L_T = 0.0025, 0.01
C_A = 1e-3 / (1.4 * 10e6)
R_H = 8 * L_T * NU * RHO / (math.pi * R_T**4)
L_PHYS = RHO * L_T / (math.pi * R_T**2)
L_PRINTED = RHO * math.sqrt(K / RHO) / (math.pi * R_T**2)
K_QZ = (38e-3 / 60.0 / 1000.0) * 0.1

COLUMNS = ["omega_rad_s", "ratio", "u_V", "pA_Pa", "Za_abs", "Za_arg_rad", "Zp_abs", "D_dB"]


def test_frequency_writes_columns_ratio1_rows_and_sidecar(tmp_path, capsys):
    out = tmp_path / "D.csv"
    rc = main(["frequency", "--u", "5", "1", "--pA", "2e6", "1e6", "--points", "50", "-o", str(out)])
    assert rc == 0
    df = pd.read_csv(out)
    assert list(df.columns) == COLUMNS
    at1 = df[df.ratio == 1.0]
    assert sorted(zip(at1.u_V, at1.pA_Pa, strict=True)) == [(1.0, 1e6), (1.0, 2e6), (5.0, 1e6), (5.0, 2e6)]
    for _, row in at1.iterrows():
        R = 2 * math.sqrt(row.pA_Pa) / (K_QZ * row.u_V)
        assert row.D_dB == pytest.approx(20 * math.log10(1 + R / R_H), rel=1e-12)
    assert len(df) == 4 * 51  # 50 log points + the inserted ratio = 1
    side = json.loads((tmp_path / "D.csv.json").read_text())
    assert side["kind"] == "frequency"
    assert set(COLUMNS) <= set(side["units"])
    d = side["derived"]
    wn = 1 / math.sqrt(C_A * L_PHYS)
    assert d["omega_n"] == pytest.approx(wn, rel=1e-12)
    assert d["omega_n"] == pytest.approx(178.16, abs=0.01)
    assert d["zeta"] == pytest.approx(0.5 * C_A * R_H * wn, rel=1e-12)
    assert d["alpha"] == pytest.approx(1 / (C_A * wn), rel=1e-12)
    assert d["beta"] == pytest.approx(C_A * R_H * wn, rel=1e-12)
    assert d["L_h"] == pytest.approx(L_PHYS, rel=1e-12)
    assert d["R_h"] == pytest.approx(R_H, rel=1e-12)
    assert d["C_a"] == pytest.approx(C_A, rel=1e-12)
    # R at the FIRST --u and --pA: 5 V, 2 MPa
    assert d["R"] == pytest.approx(2 * math.sqrt(2e6) / (K_QZ * 5.0), rel=1e-12)
    for key in ("omega_n", "zeta", "alpha", "beta", "L_h", "R_h", "C_a", "R"):
        assert isinstance(d[key], float)
    # every parameter recorded, round-trippable
    assert side["parameters"] == HSDParams().to_dict()
    assert side["options"]["inductance"] == "physical"
    assert "omega_n" in capsys.readouterr().out


def test_frequency_printed_inductance_and_params_file(tmp_path):
    pfile = tmp_path / "P.toml"
    pfile.write_text("[tube]\nl = 0.04\n")
    out = tmp_path / "D.csv"
    assert main(["frequency", "--params", str(pfile), "--points", "5", "-o", str(out)]) == 0
    d = json.loads((tmp_path / "D.csv.json").read_text())["derived"]
    L = RHO * 0.04 / (math.pi * R_T**2)
    assert d["L_h"] == pytest.approx(L, rel=1e-12)
    assert d["omega_n"] == pytest.approx(1 / math.sqrt(C_A * L), rel=1e-12)

    out2 = tmp_path / "P.csv"
    assert main(["frequency", "--inductance", "printed", "--points", "5", "-o", str(out2)]) == 0
    side = json.loads((tmp_path / "P.csv.json").read_text())
    assert side["derived"]["omega_n"] == pytest.approx(0.469, abs=5e-4)
    assert side["derived"]["L_h"] == pytest.approx(L_PRINTED, rel=1e-12)
    assert side["options"]["inductance"] == "printed"
    df = pd.read_csv(out2)
    assert np.allclose(df.omega_rad_s, df.ratio * side["derived"]["omega_n"], rtol=1e-14)


@pytest.mark.parametrize(
    "args,match",
    [
        (["--u", "0"], "closes the valve"),
        (["--u", "12"], "outside 0..10"),
        (["--pA", "-1"], "pA"),
        (["--ratio-min", "0"], "ratio"),
        (["--valve-T", "-1"], "time constant"),
    ],
)
def test_frequency_bad_input_exits_2_without_output(tmp_path, capsys, args, match):
    out = tmp_path / "D.csv"
    assert main(["frequency", *args, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "error" in err and match in err
    assert not out.exists()


def test_frequency_unknown_key_in_params_file(tmp_path, capsys):
    pfile = tmp_path / "bad.toml"
    pfile.write_text("[valve]\nflow = 1\n")
    assert main(["frequency", "--params", str(pfile), "-o", str(tmp_path / "D.csv")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "flow" in err


def test_params_dump_and_check(tmp_path, capsys):
    pfile = tmp_path / "P.toml"
    assert main(["params", "--dump", "-o", str(pfile)]) == 0
    assert load_params(pfile) == HSDParams()
    assert "# [kg/m^3]" in pfile.read_text()
    capsys.readouterr()
    assert main(["params", "--check", str(pfile)]) == 0
    out = capsys.readouterr().out
    assert "valid" in out and "omega_n" in out and "rad/s" in out
    assert "warning" not in out


def test_params_dump_to_stdout_and_check_warns_on_precharge(tmp_path, capsys):
    assert main(["params", "--dump"]) == 0
    assert "[operating]" in capsys.readouterr().out
    pfile = tmp_path / "low.toml"
    pfile.write_text("[operating]\np_B0 = 1e6\n")
    assert main(["params", "--check", str(pfile)]) == 0
    assert "inactive" in capsys.readouterr().out


def test_params_check_bad_file_exits_2(tmp_path, capsys):
    pfile = tmp_path / "neg.toml"
    pfile.write_text("[actuator]\nd = 0.06\n")
    assert main(["params", "--check", str(pfile)]) == 2
    assert "actuator.d" in capsys.readouterr().err


@pytest.mark.parametrize("cmd,words", [("frequency", ["rad/s", "Pa", "dB", "V"]),
                                        ("params", ["SI", "Pa", "m^3"])])
def test_help_explains_units(capsys, cmd, words):
    with pytest.raises(SystemExit) as exc:
        main([cmd, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for w in words:
        assert w in text


def test_frequency_polytropic_option_recorded(tmp_path):
    out = tmp_path / "D.csv"
    assert main(["frequency", "--capacitance", "polytropic", "--u", "5", "--pA", "12e6",
                 "--points", "5", "-o", str(out)]) == 0
    side = json.loads((tmp_path / "D.csv.json").read_text())
    assert "polytropic" in side["options"]["accumulator_capacitance"]
    C = 1e-3 * (10e6 + 101325.0) ** (1 / 1.4) / (1.4 * (12e6 + 101325.0) ** (1 + 1 / 1.4))
    assert side["derived"]["C_a_at_pA"] == pytest.approx(C, rel=1e-12)
    assert side["derived"]["C_a"] == pytest.approx(C_A, rel=1e-12)  # Eq. 6 stays the reference
