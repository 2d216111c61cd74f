"""The rbs-hsd command line as a whole: every command is there, explains units, and
turns a user error into one line and exit code 2."""

from __future__ import annotations

import pytest

from rbs_hsd.cli import COMMANDS, main


def test_top_level_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_help_mentions_units(name, capsys):
    with pytest.raises(SystemExit) as exc:
        main([name, "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert any(unit in text for unit in (" s", " N", " Pa", " V", " m", "SI"))


def test_no_command_prints_help_and_exits_0(capsys):
    assert main([]) == 0
    assert "COMMAND" in capsys.readouterr().out


def test_user_error_is_one_line_and_exit_2(tmp_path, capsys):
    rc = main(["basewrench", "--trajectory", str(tmp_path / "missing.csv"),
               "-o", str(tmp_path / "w.csv")])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "missing.csv" in err
    assert not (tmp_path / "w.csv").exists()
