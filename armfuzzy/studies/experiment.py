"""Running controllers on scenarios: one call per (controller, scenario) pair."""

from __future__ import annotations

from collections.abc import Mapping

from ..control.controllers import REGISTRY, make_controller
from ..core.errors import InputError
from ..core.validation import choice
from ..robot.model import RobotModel
from ..sim.result import SimulationResult
from ..sim.simulate import simulate
from .scenarios import Scenario, get_scenario


def run_scenario(
    controller: str,
    scenario: str | Scenario,
    robot: RobotModel | None = None,
    gains: Mapping[str, object] | None = None,
    *,
    dt: float = 1e-3,
    substeps: int = 1,
    plant: RobotModel | None = None,
    **simulate_kwargs,
) -> SimulationResult:
    """Simulate ``controller`` (one of :data:`~armfuzzy.control.controllers.CONTROLLERS`) on
    ``scenario``.

    ``robot`` is the controller's nominal model (default: the thesis arm); ``plant`` the true robot
    (default: the same model; the scenario's mass schedule, disturbance and realism act on it
    only; a ``realism=`` keyword replaces the scenario's, None for the ideal plant).
    ``gains`` update the controller's defaults. Extra keyword arguments go to :func:`simulate`.
    """
    owned = sorted(
        {"duration", "q0", "v0", "disturbance", "mass_scale", "payload", "meta"}
        & set(simulate_kwargs)
    )
    if owned:
        raise InputError(
            f"{', '.join(owned)} come from the scenario: change it with "
            f"scenario.with_({owned[0]}=...) (duration, disturbance, mass_scale, payload) or "
            "call simulate() yourself"
        )
    robot = robot if robot is not None else RobotModel()
    sc = get_scenario(scenario, robot) if isinstance(scenario, str) else scenario
    ctrl = make_controller(controller, robot, sc.reference, gains, dt=dt)
    q0, v0 = sc.initial_state(robot.n)
    return simulate(
        plant if plant is not None else robot,
        ctrl,
        sc.duration,
        q0,
        v0,
        dt=dt,
        substeps=substeps,
        disturbance=sc.disturbance,
        mass_scale=sc.mass_scale,
        payload=sc.payload,
        realism=simulate_kwargs.pop("realism", sc.realism),
        meta={"scenario": sc.name, "gains": dict(gains or {})},
        **simulate_kwargs,
    )


def compare(
    scenario: str | Scenario,
    controllers: tuple[str, ...] | None = None,
    robot: RobotModel | None = None,
    gains: Mapping[str, Mapping[str, object]] | None = None,
    **kwargs,
) -> dict[str, SimulationResult]:
    """Run several controllers on the same scenario; ``gains`` maps controller -> gains.

    Parameters
    ----------
    scenario : str or Scenario
        The scenario every controller runs.
    controllers : tuple of str, optional
        Names from :data:`~armfuzzy.control.controllers.REGISTRY`, each at most once (default: all).
    robot : RobotModel, optional
        The controllers' model and the plant (default: the thesis arm).
    gains : mapping of controller name to gains, optional
        Gains for some of ``controllers`` (a name not among them is refused, not ignored).
    **kwargs
        Passed to :func:`run_scenario` (``dt``, ``substeps``, simulator options).

    Returns
    -------
    dict of str to SimulationResult
        One result per controller, in the order given.
    """
    if controllers is None:
        controllers = tuple(REGISTRY)
    elif isinstance(controllers, str):
        controllers = (controllers,)
    for name in controllers:
        choice(name, tuple(REGISTRY), "controller")
    if len(set(controllers)) != len(controllers):
        raise InputError(f"controllers named twice: {list(controllers)}")
    stray = sorted(set(gains or {}) - set(controllers))
    if stray:
        raise InputError(
            f"gains given for {stray}, which are not among the controllers run "
            f"({', '.join(controllers)})"
        )
    robot = robot if robot is not None else RobotModel()
    return {
        name: run_scenario(name, scenario, robot, (gains or {}).get(name), **kwargs)
        for name in controllers
    }
