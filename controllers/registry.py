"""The controllers by name: one registry for the studies, the demo, the sweeps and the figures.

Each entry says how to build the controller (a factory, imported lazily so that this
module needs no controller package), how to evaluate it on a one-leg scenario, and how
tables and figures show it. ``none`` and ``passive`` are evaluated open-loop by
:func:`hydraulics.simulate.simulate` (for a fixed command the closed loop is the open
loop; the tests check the driver against it); ``lqg`` by :func:`controllers.lqg_loop.
simulate_lqg`. A new controller is one :func:`register` call (``docs/architecture.md``).
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from dataclasses import dataclass, field

from rbs_base.errors import ParameterError


@dataclass(frozen=True)
class ControllerInfo:
    """One registered controller.

    Attributes
    ----------
    name : str
        Registry key, the ``controller`` column of comparison tables.
    label : str
        Name in legends and printed tables.
    description : str
        One line for ``--help`` and the docs.
    factory : str or callable
        ``"module:attribute"`` or a callable returning the controller from keyword
        context (``u`` in V for ``passive``, ``design`` for ``lqg``, ``Tp`` in s).
    runner : str or callable, optional
        ``"module:attribute"`` or a callable ``(params, profile, **context) -> SimResult``
        that evaluates the controller on a one-leg scenario (default: the closed-loop
        driver on the plant the controller asks for). The fixed settings' runners take
        ``model`` (a built plant to reuse) and ``simulate_options`` (integrator settings
        of :func:`hydraulics.simulate.simulate`); the LQG's ``design`` and ``seed``.
    style : dict
        Matplotlib style of its point or line (color, marker, ms).
    fixed : bool
        A fixed valve setting (one row per command in comparison tables).
    plants : frozenset of str
        The plants it drives, of :data:`PLANTS`: ``"leg"`` (one leg with its mass, the
        default) and ``"platform"`` (the platform on four legs with feet).
    platform_runner : str or callable, optional
        ``"module:attribute"`` or a callable ``(scenario, *, platform, params, feet, seed,
        u_best, starts, coupling) -> (PlatformRun, step times s or None)`` that runs it on a
        platform scenario (:func:`controllers.platform_control.platform_run`); given
        exactly when ``"platform"`` is in ``plants``.
    platform_maker : str or callable, optional
        ``"module:attribute"`` or a callable ``(*, params, platform, Q_static, u_start) ->
        PythonController``: the causal platform controllers' constructor (the platform's
        MPCs), so that another driver than the platform's runs them (the machine run's work
        phase, :func:`controllers.machine.run_machine`); None for a fixed setting or the
        bound.
    """

    name: str
    label: str
    description: str
    factory: str | Callable
    runner: str | Callable | None = None
    style: dict = field(default_factory=dict)
    fixed: bool = False
    plants: frozenset = frozenset({"leg"})
    platform_runner: str | Callable | None = None
    platform_maker: str | Callable | None = None

    def __post_init__(self) -> None:
        unknown = set(self.plants) - set(PLANTS)
        if unknown or not self.plants:
            raise ParameterError(f"controller {self.name!r}: plants {sorted(self.plants)} must "
                                 f"be some of {', '.join(PLANTS)}")
        if ("platform" in self.plants) != (self.platform_runner is not None):
            raise ParameterError(f"controller {self.name!r}: a platform controller needs a "
                                 "platform_runner, and only a platform controller has one")

    def make(self, **context):
        """The controller, built from the keyword context."""
        return _resolve(self.factory)(**context)

    def run(self, params, profile, **context):
        """Evaluate on a one-leg scenario: the :class:`hydraulics.simulate.SimResult`."""
        if self.runner is not None:
            return _resolve(self.runner)(params, profile, **context)
        from controllers.loop import plant_for, run_closed_loop

        ctrl = self.make(**context)
        return run_closed_loop(ctrl, plant=plant_for(ctrl, params), profile=profile).sim

    def run_platform(self, scenario, **context):
        """Run on a platform scenario: (PlatformRun, step times s or None)."""
        if self.platform_runner is None:
            raise ParameterError(f"controller {self.name!r} does not drive the platform")
        return _resolve(self.platform_runner)(scenario, **context)

    def make_platform(self, **context):
        """The causal platform controller from ``params``, ``platform``, ``Q_static``
        (N, N m, N m) and ``u_start`` (V)."""
        if self.platform_maker is None:
            raise ParameterError(f"controller {self.name!r} is not a causal platform "
                                 "controller (a fixed setting, the bound, or one-leg only)")
        return _resolve(self.platform_maker)(**context)


def _resolve(ref):
    if callable(ref):
        return ref
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


def _run_fixed(params, profile, *, u: float = 0.0, model=None, simulate_options=None, **_):
    from hydraulics.simulate import simulate

    return simulate(params if model is None else model, profile=profile, u=float(u),
                    **(simulate_options or {}))


def _run_none(params, profile, *, simulate_options=None, **_):
    from hydraulics.model import ModelOptions
    from hydraulics.simulate import simulate

    return simulate(params, profile=profile, options=ModelOptions(damper="none"),
                    **(simulate_options or {}))


def _run_lqg(params, profile, *, design, seed: int = 0, **_):
    from controllers.lqg_loop import simulate_lqg

    return simulate_lqg(design, profile=profile, seed=seed).sim


def _make_none(*, Tp: float = 1e-3, **_):
    from controllers.fixed import NoDamper

    return NoDamper(Tp=Tp)


def _make_passive(*, u: float, Tp: float = 1e-3, **_):
    from controllers.fixed import FixedCommand

    return FixedCommand(u, Tp=Tp)


def _make_lqg(*, design, actuator: str = "valve", **_):
    from controllers.lqg_loop import LQGController

    return LQGController(design, actuator=actuator)


def _platform_fixed(sc, *, platform, params, feet, u_best: float = 1.5,
                    coupling: str | None = None, **_):
    from controllers.platform_control import run_fixed

    return run_fixed(sc, u_best, platform=platform, params=params, feet=feet,
                     coupling=coupling), None


def _platform_mpc_maker(preview: bool, central: bool):
    """The platform's MPC: one per leg (decentralised) or one for the four valves."""
    def make(*, params, platform, Q_static, u_start=1.5, **_):
        if central:
            from controllers.central_mpc import CentralMPC

            return CentralMPC(preview=preview, u_start=u_start)
        from controllers.platform_control import DecentralisedMPC

        return DecentralisedMPC(params=params, platform=platform, Q_static=Q_static,
                                preview=preview, u_start=u_start)

    return make


def _platform_mpc(preview: bool, central: bool):
    """The platform runner of an MPC (:func:`_platform_mpc_maker`)."""
    maker = _platform_mpc_maker(preview, central)

    def run(sc, *, platform, params, feet, seed: int = 0, u_best: float = 1.5,
            coupling: str | None = None, **_):
        from controllers.platform_control import run_platform_controller

        # a decentralised MPC's one-leg model: the mean leg at the run's operating point
        model = params if sc.start is None else sc.start.model_params(params)
        ctrl = maker(params=model, platform=platform, Q_static=sc.case.Q_static,
                     u_start=u_best)
        return run_platform_controller(ctrl, sc, platform=platform, params=params, feet=feet,
                                       seed=seed, coupling=coupling)

    return run


def _platform_optimal(sc, *, platform, params, feet, u_best: float = 1.5, starts=None,
                      coupling: str | None = None, **_):
    from controllers.optimal import optimal_platform_schedule
    from controllers.platform_control import scenario_setup

    t, setup = scenario_setup(sc, platform=platform, params=params, feet=feet, u0=u_best,
                              coupling=coupling)
    opt = optimal_platform_schedule(setup, case=sc.case, t=t,
                                    starts=starts or {"passive": u_best})
    # what the bound was started from, and which starts it had to leave out
    opt.run.solver["bound"] = {"starts": opt.starts, "best_start": opt.best_start,
                               "failed_starts": opt.failed_starts,
                               "stored_starts": list(opt.stored_starts)}
    return opt.run, None


def _make_central(**_):
    raise ParameterError("central-mpc drives the platform only (one MPC for the four "
                         "valves): run it with --platform")


CONTROLLERS: dict[str, ControllerInfo] = {}
#: The plants a controller may drive (:attr:`ControllerInfo.plants`).
PLANTS = ("leg", "platform")
LEG_AND_PLATFORM = frozenset({"leg", "platform"})
_NAME = re.compile(r"^[a-z][a-z0-9_-]*$")
#: Samples of planned load the ``preview`` controller uses (0.2 s at 1 ms).
PREVIEW_SAMPLES = 200
#: Plant substeps per sample under the MPC (its bang-bang commands shut the valve on
#: fast flows, where one substep with the in-loop retry did not converge at 3-5 kN).
SUBSTEPS_MPC = 2


def register(info: ControllerInfo) -> ControllerInfo:
    """Add (or replace) a controller in the registry."""
    if not (isinstance(info.name, str) and _NAME.match(info.name)):
        raise ParameterError(f"controller name {info.name!r} must be lower-case letters, "
                             "digits, '_' or '-', starting with a letter")
    CONTROLLERS[info.name] = info
    return info


register(ControllerInfo(
    "none", "no damper", "the leg with chamber A sealed from the damper (valve closed, "
    "no leakage)", _make_none, _run_none, style=dict(color="0.3", marker="x", ms=7)))
register(ControllerInfo(
    "passive", "passive", "the damping valve held at one fixed command u (V)",
    _make_passive, _run_fixed, style=dict(color="tab:blue", marker="o", ms=5), fixed=True,
    plants=LEG_AND_PLATFORM, platform_runner=_platform_fixed))
def _make_optimal(**_):
    raise ParameterError("optimal is the offline bound, not a causal controller: it is "
                         "computed for a known load (controllers.optimal.optimal_schedule)")


def _run_optimal(params, profile, *, starts=None, horizon=None, **_):
    from controllers.optimal import optimal_schedule

    span = float(profile.t[-1] - profile.t[0])
    return optimal_schedule(params, profile, horizon=span if horizon is None else horizon,
                            starts=starts or {"passive 1 V": 1.0}).sim


register(ControllerInfo(
    "lqg", "LQG", "sampled LQG with Kalman filter and clipped-optimal semi-active valve "
    "mapping", _make_lqg, _run_lqg, style=dict(color="tab:red", marker="*", ms=11)))
def _run_preview(params, profile, *, design, seed: int = 0, plan=None,
                 preview: int = PREVIEW_SAMPLES, **_):
    from dataclasses import replace

    from controllers.loop import controller_step_times
    from controllers.lqg_loop import LQGController, simulate_lqg

    sim = simulate_lqg(design, profile=profile, seed=seed, preview=preview, plan=plan).sim
    times = controller_step_times(LQGController(design, preview=preview), sim)
    return replace(sim, extra=dict(sim.extra, step_time_s=times))


def _make_preview(*, design, preview: int = PREVIEW_SAMPLES, **_):
    from controllers.lqg_loop import LQGController

    return LQGController(design, preview=preview)


def _mpc_runner(preview: bool):
    def run(params, profile, *, u_best: float = 5.0, seed: int = 0, plan=None, settings=None,
            model_params=None, **_):
        from dataclasses import replace

        from controllers.loop import plant_for, run_closed_loop
        from controllers.mpc import MPCController, MPCSettings

        st = replace(settings or MPCSettings(), preview=preview)
        ctrl = MPCController(params if model_params is None else model_params, settings=st,
                             u_start=float(u_best))
        run = run_closed_loop(ctrl, plant=plant_for(ctrl, params), profile=profile,
                              seed=int(seed), plan=plan, substeps=SUBSTEPS_MPC)
        extra = dict(run.sim.extra, step_time_s=run.step_time_s,
                     qp_failures=ctrl.failures)
        return replace(run.sim, extra=extra)

    return run


def _mpc_maker(preview: bool):
    def make(*, params, u_best: float = 5.0, settings=None, **_):
        from dataclasses import replace

        from controllers.mpc import MPCController, MPCSettings

        return MPCController(params, settings=replace(settings or MPCSettings(),
                                                      preview=preview), u_start=float(u_best))

    return make


register(ControllerInfo(
    "preview", "LQ preview", "the LQG plus the optimal feed-forward of the planned load over "
    f"{PREVIEW_SAMPLES} ms (discrete LQ preview control)", _make_preview, _run_preview,
    style=dict(color="tab:orange", marker="^", ms=8)))
register(ControllerInfo(
    "mpc", "MPC", "nonlinear MPC (EKF, one real-time iteration per ms, the valve command "
    "boxed 0..10 V), the estimated load held constant (on the platform: one per leg)",
    _mpc_maker(False), _mpc_runner(False), style=dict(color="tab:green", marker="s", ms=6),
    plants=LEG_AND_PLATFORM, platform_runner=_platform_mpc(False, central=False),
    platform_maker=_platform_mpc_maker(False, central=False)))
register(ControllerInfo(
    "mpc-preview", "MPC + preview", "the nonlinear MPC with the planned load over its "
    "horizon (on the platform: one per leg)", _mpc_maker(True), _mpc_runner(True),
    style=dict(color="tab:purple", marker="P", ms=9),
    plants=LEG_AND_PLATFORM, platform_runner=_platform_mpc(True, central=False),
    platform_maker=_platform_mpc_maker(True, central=False)))
register(ControllerInfo(
    "central-mpc", "central MPC", "one nonlinear MPC for the platform's four valves on the "
    "coupled platform model, the estimated load held constant", _make_central,
    style=dict(color="tab:brown", marker="v", ms=8), plants=frozenset({"platform"}),
    platform_runner=_platform_mpc(False, central=True),
    platform_maker=_platform_mpc_maker(False, central=True)))
register(ControllerInfo(
    "central-mpc-preview", "central MPC + preview", "the central MPC with the planned load "
    "over its horizon", _make_central, style=dict(color="tab:pink", marker="X", ms=9),
    plants=frozenset({"platform"}), platform_runner=_platform_mpc(True, central=True),
    platform_maker=_platform_mpc_maker(True, central=True)))
register(ControllerInfo(
    "optimal", "bound (offline optimum)", "the valve schedule of least J_eval for the known "
    "load (not causal: the reference every controller is judged against)", _make_optimal,
    _run_optimal, style=dict(color="k", marker="D", ms=7), plants=LEG_AND_PLATFORM,
    platform_runner=_platform_optimal))


def controller_info(name: str) -> ControllerInfo:
    """The registry entry of ``name``; ParameterError naming the known ones otherwise."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ParameterError(f"unknown controller {name!r}; known: "
                             f"{', '.join(CONTROLLERS)}") from None


def controller_names(plant: str | None = None) -> tuple[str, ...]:
    """Names of the registered controllers, in registration order; with ``plant``
    (one of :data:`PLANTS`) only those that drive it."""
    if plant is not None and plant not in PLANTS:
        raise ParameterError(f"plant {plant!r} is not one of {', '.join(PLANTS)}")
    return tuple(n for n, info in CONTROLLERS.items() if plant is None or plant in info.plants)


def causal_platform_controllers() -> tuple[str, ...]:
    """Names of the platform controllers another driver can run (those with a
    ``platform_maker``: not the fixed settings, not the offline bound)."""
    return tuple(n for n, info in CONTROLLERS.items() if info.platform_maker is not None)


def make_controller(name: str, **context):
    """Build the controller ``name`` from keyword context (see :class:`ControllerInfo`)."""
    return controller_info(name).make(**context)


def style_of(name: str, index: int = 0) -> tuple[str, dict]:
    """(label, matplotlib style) of a controller; unregistered names get a cycle colour."""
    info = CONTROLLERS.get(name)
    if info is None:
        return name, dict(color=f"C{(index + 3) % 10}", marker="D", ms=6)
    return info.label, dict(info.style)


__all__ = [
    "CONTROLLERS",
    "PLANTS",
    "PREVIEW_SAMPLES",
    "ControllerInfo",
    "controller_info",
    "controller_names",
    "make_controller",
    "register",
    "style_of",
]
