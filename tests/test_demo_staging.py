"""The demo checks its arguments before any work and replaces its files as one set."""

from __future__ import annotations

import json
import time

import pytest

from rbs_base.errors import ParameterError
from rbs_hsd.cli import main
from rbs_hsd.io import replace_files, staging_folder


@pytest.mark.parametrize("argv, flag", [
    (["--t-end", "0"], "--t-end"), (["--t-end", "-1"], "--t-end"),
    (["--t-end", "nan"], "--t-end"), (["--n-bricks", "0"], "--n-bricks"),
    (["--n-bricks", "13"], "--n-bricks"), (["--seed", "-3"], "--seed"),
    (["--operating-point", "nope.csv"], "--operating-point nope.csv: no such file"),
])
def test_bad_demo_arguments_are_refused_before_any_work(tmp_path, capsys, argv, flag):
    out = tmp_path / "out"
    (out).mkdir()
    (out / "summary.csv").write_text("previous run\n")
    t0 = time.perf_counter()
    try:
        code = main(["demo", "-q", "-o", str(out), *argv])
    except SystemExit as exc:      # argparse's own usage errors (a flag's type)
        code = exc.code
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and flag in err[0], err
    assert elapsed < 2.0, f"refused only after {elapsed:.1f} s"
    assert sorted(p.name for p in out.iterdir()) == ["summary.csv"]
    assert (out / "summary.csv").read_text() == "previous run\n"


def test_demo_output_that_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["demo", "-q", "-o", str(f)]) == 2
    err = capsys.readouterr().err
    assert "not a folder" in err and "Traceback" not in err
    assert f.read_text() == "x"


def test_a_failed_run_leaves_the_previous_set(tmp_path, monkeypatch):
    from rbs_hsd import demo

    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.csv").write_text("previous\n")

    def boom(*a, **k):
        raise RuntimeError("simulated failure in the middle of the run")

    monkeypatch.setattr(demo, "_passive_stage", boom)
    with pytest.raises(RuntimeError):
        demo.run_demo(out_dir=out, n_bricks=1, t_end=1.0, log=None)
    # the cycle stage had written its CSVs, but only into the staging folder
    assert sorted(p.name for p in out.iterdir()) == ["summary.csv"]
    assert (out / "summary.csv").read_text() == "previous\n"


def test_a_commit_killed_halfway_is_completed_by_the_next_run(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.csv").write_text("old a\n")
    (out / "b.csv").write_text("old b\n")
    (out / "mine.txt").write_text("a user's file\n")
    # a run that was killed after recording its commit and moving one of two files
    stage = out / ".rbs-hsd-demo-killed"
    stage.mkdir()
    (stage / "b.csv").write_text("new b\n")
    (out / "a.csv").write_text("new a\n")
    (out / f"{stage.name}.commit").write_text(json.dumps({"stage": stage.name}))
    # a run that was killed before committing: its staging folder is just removed
    (out / ".rbs-hsd-demo-early").mkdir()
    (out / ".rbs-hsd-demo-early" / "a.csv").write_text("never committed\n")
    with staging_folder(out, prefix=".rbs-hsd-demo-") as new_stage:
        assert (out / "a.csv").read_text() == "new a\n"
        assert (out / "b.csv").read_text() == "new b\n"
        leftovers = [p.name for p in out.iterdir() if p.name.startswith(".rbs-hsd-demo-")]
        assert leftovers == [new_stage.name]
        (new_stage / "a.csv").write_text("newest a\n")
        paths = replace_files(new_stage, out, [new_stage / "a.csv"])
    assert paths == [out / "a.csv"] and paths[0].read_text() == "newest a\n"
    assert (out / "mine.txt").read_text() == "a user's file\n"
    assert sorted(p.name for p in out.iterdir()) == ["a.csv", "b.csv", "mine.txt"]


def test_check_demo_arguments_names_the_passive_grid():
    from rbs_hsd.demo import check_demo_arguments

    with pytest.raises(ParameterError, match="passive grid"):
        check_demo_arguments(out_dir=".", n_bricks=None, t_end=None, passive_grid=[0.0, 5.0],
                             seed=0)
