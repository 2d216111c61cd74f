"""One registry of controllers with the plants each drives."""

from __future__ import annotations

import pytest

from controllers.platform_control import platform_run
from controllers.registry import (
    CONTROLLERS,
    ControllerInfo,
    controller_info,
    controller_names,
    register,
)
from rbs_base.errors import ParameterError
from rbs_hsd.cli import main


def test_each_plant_has_its_controllers_in_one_registry():
    # the platform's set and order are those its comparison ran from its own list before
    assert controller_names(plant="platform") == (
        "passive", "mpc", "mpc-preview", "central-mpc", "central-mpc-preview", "optimal")
    assert controller_names(plant="leg") == (
        "none", "passive", "lqg", "preview", "mpc", "mpc-preview", "optimal")
    assert set(controller_names()) == set(controller_names(plant="leg")) | set(
        controller_names(plant="platform"))
    # "mpc" is one entry: the one-leg MPC on a leg, one per leg on the platform
    mpc = controller_info("mpc")
    assert mpc.plants == {"leg", "platform"} and mpc.platform_runner is not None
    with pytest.raises(ParameterError, match="plant 'ship'"):
        controller_names(plant="ship")


def test_an_entry_states_its_plants_consistently():
    with pytest.raises(ParameterError, match="needs a platform_runner"):
        ControllerInfo("x", "x", "x", lambda **_: None, plants=frozenset({"platform"}))
    with pytest.raises(ParameterError, match="must be some of leg, platform"):
        ControllerInfo("x", "x", "x", lambda **_: None, plants=frozenset({"boat"}))
    with pytest.raises(ParameterError, match="does not drive the platform"):
        controller_info("lqg").run_platform(None)


def test_a_registered_platform_controller_runs_through_platform_run(monkeypatch):
    seen = {}

    def runner(sc, **context):
        seen.update(context, scenario=sc)
        return "run", None

    monkeypatch.setitem(CONTROLLERS, "mine", CONTROLLERS.get("mine"))
    register(ControllerInfo("mine", "mine", "a user's platform controller",
                            lambda **_: None, plants=frozenset({"platform"}),
                            platform_runner=runner))
    try:
        assert platform_run("mine", "SC", platform="P", params="H", feet="F", seed=3,
                            u_best=2.0) == ("run", None)
        assert seen == dict(scenario="SC", platform="P", params="H", feet="F", seed=3,
                            u_best=2.0, starts=None, coupling=None)
        assert "mine" in controller_names(plant="platform")
        assert "mine" not in controller_names(plant="leg")
    finally:
        del CONTROLLERS["mine"]
    with pytest.raises(ParameterError, match="unknown platform controller 'lqg'"):
        platform_run("lqg", "SC", platform="P", params="H", feet="F")


def test_a_platform_only_controller_on_one_leg_is_a_clear_error(tmp_path, capsys):
    prof = tmp_path / "p.csv"
    assert main(["profile", "pulse", "-o", str(prof)]) == 0
    out = tmp_path / "r.csv"
    capsys.readouterr()
    assert main(["control", "simulate", "--controller", "central-mpc", "--profile", str(prof),
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'central-mpc' drives the platform only" in err[0], err
    assert not out.exists()
    assert main(["control", "compare", "--controllers", "none,central-mpc", "--forces", "1000",
                 "-o", str(out)]) == 2
    assert "unknown controller 'central-mpc'" in capsys.readouterr().err
    assert not out.exists()
