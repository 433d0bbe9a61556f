"""PSO gain tuning with pyswarms, the whole swarm simulated as one batch (thesis §4.5, App. A).

The thesis tunes 9 variables (never saying which) with a swarm of 10 for 10 iterations,
w = 0.9, c1 = c2 = 1.8, bounds lower [0 0.01 0 0 0.1 0 0 0.01 0], upper [2 1 3 2 1 3 2 1 3], and the
final ITAE of a simulation as fitness. armfuzzy maps them, per joint i = 1, 2, 3, to

    x = [K_p1, K_i1, K_d1,  K_p2, K_i2, K_d2,  K_p3, K_i3, K_d3]

(surface gains K_p [1/s], K_i [1/s²] and the equivalent-control scaling K_d), with K_d floored at
``KD_FLOOR`` = 0.01 because τ_eq divides by it. Every other gain keeps its default (or
``base_gains``). The objective receives the whole swarm, ``(n_particles, 9)``, and evaluates it as
one batched closed-loop simulation: each particle is one arm of the batch with its own gains.

Particles whose run diverges are frozen by the simulator and get the finite cost ``penalty``; they
are counted per iteration in :attr:`TuningResult.diverged_per_iteration`.

pyswarms draws its random numbers from numpy's global generator; :func:`tune` seeds it from
``seed`` for the run and restores the caller's global state afterwards.

Long runs can be kept: with ``checkpoint=PATH`` the best-so-far result is written (atomically) to
PATH after every iteration, and Ctrl-C (:class:`KeyboardInterrupt`) during the search raises
:class:`TuningInterrupted`, a ``KeyboardInterrupt`` that carries the best-so-far
:class:`TuningResult` (``interrupted=True``) and has saved it to PATH first. A best-so-far that
is a penalty (:attr:`TuningResult.failed`: every particle diverged) is never written, so an
existing gains file at PATH is not replaced by gains that do not work.

Tuning over conditions: give ``scenario`` as a sequence of scenarios (names or values). Every
iteration simulates the swarm once per condition (each particle a batch member) and a particle's
cost is the ``objective`` of its ITAEs over them: their ``"mean"``, the ``"worst"``, or a
quantile ``"qNN"`` (``"q90"``: the 90th percentile, numpy's linear interpolation). The defaults
and the search box are sized on the first condition's reference. After the search the tuned
gains and the controller's defaults are evaluated on the tuning conditions and on ``held_out``
ones (:attr:`TuningResult.evaluation`), so that over-fitting and the gain over the defaults show.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..control.controllers import REGISTRY, default_gains, make_controller
from ..control.gains import save_gains
from ..core.errors import InputError
from ..core.files import check_output_file
from ..core.locks import lock_beside, output_lock
from ..core.validation import choice, positive_int
from ..robot.model import RobotModel
from ..sim.metrics import index, joint_units
from ..sim.simulate import simulate
from .scenarios import Scenario

#: rad per m in the tuning cost of an arm with prismatic joints too: 1 mm of a slide's error
#: costs what 1 mrad of a revolute joint's does.
PRISMATIC_WEIGHT = 1.0

THESIS_LOWER = (0.0, 0.01, 0.0, 0.0, 0.1, 0.0, 0.0, 0.01, 0.0)
THESIS_UPPER = (2.0, 1.0, 3.0, 2.0, 1.0, 3.0, 2.0, 1.0, 3.0)
THESIS_OPTIONS = {"w": 0.9, "c1": 1.8, "c2": 1.8}
KD_FLOOR = 0.01
#: The largest swarm :func:`tune` takes (each particle is an arm of one batched simulation).
MAX_PARTICLES = 1_000_000
VARIABLES = ("kp", "ki", "kd")

#: Search boxes on the thesis arm. The sliding controllers use the thesis's; the baselines' gains
#: live on other scales (N m/rad for PID, 1/s^2 for CTC) and get boxes around their defaults.
DEFAULT_BOUNDS: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "smc": (THESIS_LOWER, THESIS_UPPER),
    "fsmc": (THESIS_LOWER, THESIS_UPPER),
    "afsmc": (THESIS_LOWER, THESIS_UPPER),
    "asmc": (THESIS_LOWER, THESIS_UPPER),
    "ctc": ((0.0, 0.0, 1.0) * 3, (2000.0, 4000.0, 100.0) * 3),
    "pid": ((0.0, 0.0, 1.0) * 3, (1.5e6, 6e6, 8e4) * 3),
}


def default_bounds(
    controller: str, robot: RobotModel, reference=None, dt: float = 1e-3
) -> tuple[np.ndarray, np.ndarray]:
    """The search box ``(lower, upper)``, each ``(3 n,)`` in the order of :func:`variable_names`.

    On the thesis arm: :data:`DEFAULT_BOUNDS` (the thesis's box for the sliding controllers).
    On any other arm, per joint around the robot-sized defaults: sliding controllers
    K_p in [0, 4 K_p], K_i in [0, 4 K_i], K_d in [0.25, 4]; PID and CTC each gain in
    [0, 4 x default] (K_d from 0.1 x default).
    """
    if robot.is_thesis_arm and controller in DEFAULT_BOUNDS:
        lo, hi = DEFAULT_BOUNDS[controller]
        return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    gains = default_gains(controller, robot, reference, dt=dt)
    tuned = tuned_variables(controller)
    per = {g: np.broadcast_to(np.asarray(gains[g], dtype=float), (robot.n,)) for g in tuned}
    if tuned != VARIABLES:  # a registered controller: every tuned gain in [0, 4 x default]
        lower = np.stack([0 * per[g] for g in tuned], axis=1)
        upper = np.stack([4 * per[g] for g in tuned], axis=1)
    elif controller in ("pid", "ctc"):
        lower = np.stack([0 * per["kp"], 0 * per["ki"], 0.1 * per["kd"]], axis=1)
        upper = np.stack([4 * per["kp"], 4 * per["ki"], 4 * per["kd"]], axis=1)
    else:
        lower = np.stack([0 * per["kp"], 0 * per["ki"], np.full(robot.n, 0.25)], axis=1)
        upper = np.stack([4 * per["kp"], 4 * per["ki"], np.full(robot.n, 4.0)], axis=1)
    upper = np.maximum(upper, lower + 1e-9)  # a zero default still gets a (tiny) box
    return lower.ravel(), upper.ravel()


def tuned_variables(controller: str) -> tuple[str, ...]:
    """The per-joint gains PSO tunes for ``controller`` (its ``ControllerSpec.tuned``)."""
    choice(controller, tuple(REGISTRY), "controller")
    return tuple(REGISTRY[controller].tuned)


def variable_names(n_joints: int, variables: Sequence[str] = VARIABLES) -> list[str]:
    """Names of the position vector's entries: ``kp1, ki1, kd1, kp2, ...``."""
    return [f"{g}{j + 1}" for j in range(n_joints) for g in variables]


def decode(
    position: np.ndarray, n_joints: int, variables: Sequence[str] = VARIABLES
) -> dict[str, np.ndarray]:
    """Swarm positions ``(P, k n)`` (or one ``(k n,)``) to the k tuned gains, each ``(P, n)``;
    ``kd`` is floored at :data:`KD_FLOOR` (the equivalent control divides by it)."""
    x = np.asarray(position, dtype=float)
    per_joint = x.reshape(*x.shape[:-1], n_joints, len(variables))
    out = {g: per_joint[..., k] for k, g in enumerate(variables)}
    if "kd" in out and tuple(variables) == VARIABLES:
        out["kd"] = np.maximum(out["kd"], KD_FLOOR)
    return out


@dataclass(frozen=True)
class TuningResult:
    """Outcome of :func:`tune`.

    Attributes
    ----------
    best_gains : dict of (n,) lists
        The tuned ``kp, ki, kd`` merged with the untuned defaults: a complete gain set.
    best_cost : float
        ITAE of the best particle [rad s²].
    best_position : (3 n,) the raw PSO variables
    cost_history : list of float
        Global best cost after each iteration (pyswarms' ``cost_history``).
    iteration_costs : list of (P,) lists
        Every particle's cost, per iteration (penalised where it diverged).
    diverged_per_iteration : list of int
    seed : int
        The seed of the run.
    settings : dict
        Swarm size, iterations, PSO options, bounds, K_d floor, penalty, dt.
    interrupted : bool
        True if the search was stopped (Ctrl-C) before its last iteration: the result is the best
        of the ``iterations_completed`` iterations evaluated.
    iterations_completed : int
        Swarm evaluations done (``settings["iters"]`` for a complete run).
    conditions : list of str
        The tuning conditions' names (one: the scenario).
    objective : str
        How a particle's ITAEs over the conditions became its cost.
    evaluation : dict
        The objective of the tuned gains and of the defaults on the tuning conditions and the
        held-out ones, with each condition's ITAE (empty for a single-scenario run).
    """

    controller: str
    scenario: str
    best_gains: dict[str, object]
    best_cost: float
    best_position: list[float]
    cost_history: list[float]
    iteration_costs: list[list[float]]
    diverged_per_iteration: list[int]
    seed: int
    settings: dict[str, Any] = field(default_factory=dict)
    interrupted: bool = False
    iterations_completed: int = 0
    conditions: list[str] = field(default_factory=list)
    objective: str = "mean"
    evaluation: dict[str, Any] = field(default_factory=dict)

    @property
    def failed(self) -> bool:
        """True when no particle beat the penalty: the best was a diverged run (or no better
        than one), so ``best_gains`` are not a tuning result to use."""
        penalty = self.settings.get("penalty")
        return penalty is not None and self.best_cost >= float(penalty)

    def save(self, path: str | Path) -> Path:
        """Write a gains file usable by ``armfuzzy simulate --gains``, with the history.

        Parameters
        ----------
        path : str or Path
            The file (strict JSON, written atomically); its folder must exist.

        Returns
        -------
        Path
            ``path``.
        """
        return save_gains(
            path,
            self.controller,
            self.best_gains,
            scenario=self.scenario,
            best_cost=self.best_cost,
            best_position=self.best_position,
            cost_history=self.cost_history,
            diverged_per_iteration=self.diverged_per_iteration,
            seed=self.seed,
            variables=self.settings.get("variables", variable_names(len(self.best_position) // 3)),
            settings=self.settings,
            interrupted=self.interrupted,
            iterations_completed=self.iterations_completed,
            failed=self.failed,
            conditions=list(self.conditions or [self.scenario]),
            objective=self.objective,
            evaluation=self.evaluation,
        )


class TuningInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`tune` after at least one iteration: still a ``KeyboardInterrupt`` (a
    script stops as usual), carrying the best-so-far result.

    Attributes
    ----------
    result : TuningResult
        Best of the iterations evaluated, ``interrupted=True``.
    checkpoint : Path or None
        Where that result was saved (the ``checkpoint`` of :func:`tune`), if anywhere.
    """

    def __init__(self, result: TuningResult, checkpoint: Path | None):
        self.result = result
        self.checkpoint = checkpoint
        where = f"; saved to {checkpoint}" if checkpoint is not None else ""
        super().__init__(
            f"PSO interrupted after {result.iterations_completed} of "
            f"{result.settings.get('iters')} iterations, best ITAE {result.best_cost:.6g}{where}"
        )


def evaluate_swarm(
    controller: str,
    scenario: Scenario,
    robot: RobotModel,
    positions: np.ndarray,
    *,
    base_gains: Mapping[str, object] | None = None,
    dt: float = 1e-3,
    penalty: float = 1e6,
) -> tuple[np.ndarray, np.ndarray]:
    """ITAE of every particle, from one batched simulation: ``(costs (P,), diverged (P,) bool)``.

    On an arm with revolute and prismatic joints the cost is the revolute joints' ITAE [rad s²]
    plus :data:`PRISMATIC_WEIGHT` times the prismatic ones' [m s²]: a stated exchange rate, not
    a sum of metres and radians."""
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    n_particles = positions.shape[0]
    gains = dict(base_gains or {})
    gains.update(decode(positions, robot.n, tuned_variables(controller)))
    ctrl = make_controller(controller, robot, scenario.reference, gains, dt=dt)
    q0, v0 = scenario.initial_state(robot.n)
    res = simulate(
        robot,
        ctrl,
        scenario.duration,
        np.tile(q0, (n_particles, 1)),
        np.tile(v0, (n_particles, 1)),
        dt=dt,
        disturbance=scenario.disturbance,
        mass_scale=scenario.mass_scale,
        payload=scenario.payload,
        realism=scenario.realism,
        record=("e",),
        on_diverge="freeze",
    )
    cost = index(res, "itae")
    if "m" in joint_units(res) and "rad" in joint_units(res):
        cost = cost + PRISMATIC_WEIGHT * index(res, "itae_m")
    diverged = np.asarray(res.diverged, dtype=bool)
    return np.where(diverged | ~np.isfinite(cost), penalty, cost), diverged


def _swarm_chunk(positions: np.ndarray, **kwargs: Any) -> tuple[np.ndarray, np.ndarray]:
    """:func:`evaluate_swarm` with the positions first: the task an executor maps. The robot
    is copied: a worker's threads share the scattered one, and its Pinocchio Data is scratch."""
    robot = kwargs.pop("robot").copy()
    return evaluate_swarm(
        kwargs.pop("controller"), kwargs.pop("scenario"), robot, positions, **kwargs
    )


def _evaluate_on(executor, positions: np.ndarray, **kwargs: Any) -> tuple[np.ndarray, np.ndarray]:
    """:func:`evaluate_swarm` split into one chunk per worker on ``executor``. Chunks hold at
    least 2 particles: a batch of one takes the single-arm dynamics path, which rounds
    differently (~1e-15), and the costs must equal the in-process batch's bit for bit."""
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    k = max(1, min(executor.n_workers, positions.shape[0] // 2))
    pieces = np.array_split(positions, k)
    done: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for i, value in executor.map_unordered(_swarm_chunk, pieces, kwargs):
        if isinstance(value, BaseException):
            raise value
        done[i] = value
    return (
        np.concatenate([done[i][0] for i in range(k)]),
        np.concatenate([done[i][1] for i in range(k)]),
    )


@contextmanager
def _quiet_pyswarms():
    """pyswarms' Reporter (built at import time and by every optimizer) calls
    ``logging.config.dictConfig`` with a file handler that writes ``report.log`` into the working
    directory and reconfigures the caller's logging. Keep that from happening while pyswarms is
    imported and an optimizer is built; its loggers then stay unconfigured (warnings still show)."""
    import logging.config

    original = logging.config.dictConfig
    logging.config.dictConfig = lambda config: None
    try:
        yield
    finally:
        logging.config.dictConfig = original


def _check_bounds(
    lower: Sequence[float] | np.ndarray,
    upper: Sequence[float] | np.ndarray,
    dims: int,
    variables: Sequence[str] = VARIABLES,
):
    lo = _bound_array(lower, "lower")
    hi = _bound_array(upper, "upper")
    if lo.shape != (dims,) or hi.shape != (dims,):
        raise InputError(
            f"bounds must have {dims} entries "
            f"({', '.join(variable_names(dims // len(variables), variables))}); "
            f"got lower {lo.shape[0] if lo.ndim == 1 else lo.shape}, "
            f"upper {hi.shape[0] if hi.ndim == 1 else hi.shape}"
        )
    names = variable_names(dims // len(variables), variables)
    for which, values in (("lower", lo), ("upper", hi)):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise InputError(
                f"{which} bounds must be finite numbers: "
                + ", ".join(f"{names[i]} = {values[i]}" for i in bad)
            )
    same = np.flatnonzero(lo == hi)
    if same.size:
        raise InputError(
            "lower bound == upper bound for "
            + ", ".join(f"{names[i]} ({lo[i]})" for i in same)
            + ": PSO searches a range; fix a gain with base_gains instead"
        )
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        raise InputError(
            "lower bound > upper bound for "
            + ", ".join(f"{names[i]} ({lo[i]} > {hi[i]})" for i in bad)
        )
    if np.any(lo < 0):
        raise InputError(f"gains are >= 0: lower bounds must be >= 0, got {lo.tolist()}")
    return lo, hi


def _bound_array(values: object, which: str) -> np.ndarray:
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{which} bounds must be a list of numbers, got {values!r}") from None


#: The options pyswarms' GlobalBestPSO takes: inertia w, cognitive c1, social c2.
PSO_OPTIONS = ("w", "c1", "c2")


def _check_options(options: object) -> dict[str, float]:
    """PSO options as floats; refuses unknown names and values the swarm cannot use."""
    if not isinstance(options, Mapping):
        raise InputError(f"PSO options must be a mapping of w, c1 and c2, got {options!r}")
    unknown = sorted(set(map(str, options)) - set(PSO_OPTIONS))
    if unknown:
        raise InputError(f"unknown PSO options {unknown}; GlobalBestPSO takes w, c1 and c2")
    missing = sorted(set(PSO_OPTIONS) - set(options))
    if missing:
        raise InputError(f"PSO options need w, c1 and c2; missing {missing}")
    opts = {}
    for key in PSO_OPTIONS:
        value = options[key]
        if not (_is_real(value) and np.isfinite(value)):
            raise InputError(f"PSO option {key} must be a finite number, got {value!r}")
        opts[key] = float(value)
    if not 0 <= opts["w"] < 1:
        raise InputError(
            f"PSO option w = {opts['w']:g} must be in [0, 1): the inertia multiplies each "
            "particle's velocity every iteration, so w >= 1 lets the velocities grow without bound"
        )
    for key in ("c1", "c2"):
        if opts[key] < 0:
            raise InputError(f"PSO option {key} = {opts[key]:g} must be >= 0 (an attraction)")
    if opts["c1"] + opts["c2"] == 0:
        raise InputError("PSO options c1 and c2 are both 0: no particle would ever move")
    return opts


def _is_real(x: object) -> bool:
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(x, bool)


def check_objective(objective: object) -> str:
    """``"mean"``, ``"worst"`` or ``"qNN"`` (a percentile 1..100), else an InputError."""
    if objective in ("mean", "worst"):
        return str(objective)
    if isinstance(objective, str) and objective.startswith("q") and objective[1:].isdigit():
        if 1 <= int(objective[1:]) <= 100:
            return objective
    raise InputError(
        f"objective must be 'mean', 'worst' or 'qNN' (a percentile 1..100, e.g. 'q90'), "
        f"got {objective!r}"
    )


def aggregate(costs: np.ndarray, objective: str) -> np.ndarray:
    """A particle's cost from its costs over the conditions: ``costs`` (C, P) -> (P,)."""
    costs = np.asarray(costs, dtype=float)
    objective = check_objective(objective)
    if objective == "mean":
        return costs.mean(axis=0)
    if objective == "worst":
        return costs.max(axis=0)
    return np.quantile(costs, int(objective[1:]) / 100.0, axis=0)


def _conditions(scenario, robot: RobotModel, what: str) -> list[Scenario]:
    """One scenario, or a non-empty sequence of them (names or values), as Scenarios."""
    if isinstance(scenario, str | Scenario):
        items = [scenario]
    elif isinstance(scenario, Sequence) and len(scenario) > 0:
        items = list(scenario)
    else:
        raise InputError(
            f"{what} must be a scenario (a name or a Scenario) or a non-empty list of them, "
            f"got {scenario!r}"
        )
    from .variants import named_scenario

    out = []
    for item in items:
        if isinstance(item, str):
            out.append(named_scenario(item, robot))
        elif isinstance(item, Scenario):
            out.append(item)
        else:
            raise InputError(f"{what}: {item!r} is not a scenario name or a Scenario")
    return out


def _tool_masses(robot: RobotModel, fractions: Sequence[float]) -> list[str]:
    from ..robot.envelope import rated_payload

    rating = rated_payload(robot)
    return [f"campaign/tool-mass/{round(f * rating, 2):g}" for f in fractions]


def _noisy(seeds: Sequence[int]) -> list[str]:
    from .variants import noisy_name

    return [noisy_name(1.0, seed, "disturbance-1") for seed in seeds]


#: Condition families for ``tune --conditions FAMILY``: ``family(robot) -> (tuning, held_out)``,
#: the held-out conditions drawn from the same family with other levels or seeds.
CONDITION_FAMILIES: dict[str, Callable[[RobotModel], tuple[list[str], list[str]]]] = {
    "disturbances": lambda robot: (
        ["disturbance-1", "disturbance-2", "campaign/impulse"],
        ["campaign/sine-disturbance"],
    ),
    "payloads": lambda robot: (_tool_masses(robot, (0.5, 1.0)), _tool_masses(robot, (0.75,))),
    "noise": lambda robot: (_noisy((0, 1)), _noisy((2, 3))),
    "mixed": lambda robot: (
        ["disturbance-1", "payload", *_tool_masses(robot, (1.0,)), *_noisy((0,))],
        ["disturbance-2", *_tool_masses(robot, (0.75,)), *_noisy((1,))],
    ),
}


def condition_set(spec: str, robot: RobotModel) -> tuple[list[str], list[str]]:
    """The tuning and held-out condition names of ``spec``: a family of
    :data:`CONDITION_FAMILIES`, or a JSON file ``{"conditions": [...], "held_out": [...]}``
    (``held_out`` optional; scenario names or ``campaign/...`` variant names)."""
    if spec in CONDITION_FAMILIES:
        return CONDITION_FAMILIES[spec](robot)
    path = Path(spec)
    if not path.is_file():
        raise InputError(
            f"--conditions {spec!r} is neither a family ({', '.join(CONDITION_FAMILIES)}) nor "
            "a file"
        )
    import json

    try:
        doc = json.loads(path.read_text())
    except ValueError as exc:
        raise InputError(f"{path}: not valid JSON: {exc}") from None
    if not isinstance(doc, Mapping):
        raise InputError(f'{path}: expected an object {{"conditions": [...]}}')
    unknown = sorted(set(doc) - {"conditions", "held_out"})
    if unknown:
        raise InputError(f"{path}: unknown key {unknown[0]!r}; keys: conditions, held_out")
    lists = []
    for key in ("conditions", "held_out"):
        value = doc.get(key, [] if key == "held_out" else None)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise InputError(f"{path}: {key} must be a list of scenario names, got {value!r}")
        lists.append(list(value))
    if not lists[0]:
        raise InputError(f"{path}: conditions is empty")
    return lists[0], lists[1]


def _check_seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= seed < 2**32:
        raise InputError(f"seed must be an integer in [0, 2**32), got {seed!r}")
    return int(seed)


def tune(
    controller: str = "afsmc",
    scenario: str | Scenario | Sequence[str | Scenario] = "disturbance-1",
    robot: RobotModel | None = None,
    *,
    n_particles: int = 10,
    iters: int = 10,
    options: Mapping[str, float] | None = None,
    lower: Sequence[float] | None = None,
    upper: Sequence[float] | None = None,
    seed: int = 0,
    base_gains: Mapping[str, object] | None = None,
    penalty: float = 1e6,
    dt: float = 1e-3,
    warm_start: bool = False,
    progress: bool | Callable[[int, float, int], None] | None = False,
    checkpoint: str | Path | None = None,
    executor=None,
    objective: str = "mean",
    held_out: Sequence[str | Scenario] | None = None,
) -> TuningResult:
    """Tune ``kp, ki, kd`` of ``controller`` on ``scenario`` by global-best PSO (pyswarms).

    Defaults are the thesis preset: 10 particles, 10 iterations, w = 0.9, c1 = c2 = 1.8, the
    thesis's 9 bounds (sliding controllers), fitness = ITAE.

    Parameters
    ----------
    controller : str
        One of :data:`~armfuzzy.control.controllers.CONTROLLERS`.
    scenario : str, Scenario or a sequence of them
        The objective scenario, or the tuning conditions (names, ``campaign/...`` variant
        names, or values).
    robot : RobotModel, optional
        Default: the thesis arm. Another arm needs explicit ``lower`` and ``upper``.
    n_particles, iters : int
        Swarm size and iterations, >= 1.
    options : mapping, optional
        pyswarms options ``w, c1, c2`` (default the thesis's).
    lower, upper : sequence of float, optional
        Bounds of the ``3 n`` variables ``kp1, ki1, kd1, kp2, ...`` (default
        :data:`DEFAULT_BOUNDS`).
    seed : int
        Seed of numpy's global generator for the run, in [0, 2**32); restored afterwards.
    base_gains : mapping, optional
        Values of the untuned gains (default: the controller's defaults).
    penalty : float
        Finite cost [rad s²] of a particle whose run diverges.
    dt : float
        Control period [s].
    warm_start : bool
        Put the current gains (defaults updated by ``base_gains``, clipped into the bounds) in
        the initial swarm, so the result is never worse than they are.
    progress : bool or callable
        True for a tqdm bar on stderr, or a callable ``(iteration, best_cost, n_diverged)``
        called after each iteration (after the checkpoint is written).
    checkpoint : str or Path, optional
        Gains file to (over)write atomically with the best-so-far result after every iteration
        (``"interrupted": false``, ``"iterations_completed": k``), with the final result at the
        end, and with the best-so-far result marked ``"interrupted": true`` on Ctrl-C; never with
        a failed one (the file is left as it was). Checked before the search starts.
    executor : executor, optional
        Evaluate each swarm split into one chunk per worker on this executor of
        :mod:`armfuzzy.studies.executors` (``make_executor(workers=N)`` or ``scheduler=ADDRESS``);
        the costs, hence the result for a seed, are the same as in-process.
    objective : {"mean", "worst", "qNN"}
        A particle's cost over the conditions (see the module docstring).
    held_out : sequence of str or Scenario, optional
        Conditions not tuned on, on which the result is evaluated too.

    Returns
    -------
    TuningResult

    Raises
    ------
    InputError
        On a bad argument or an unwritable ``checkpoint``, before any simulation.
    TuningInterrupted
        On Ctrl-C after at least one iteration (a plain ``KeyboardInterrupt`` before that).
    """
    with _quiet_pyswarms():
        import pyswarms as ps  # builds a Reporter at import

    choice(controller, tuple(REGISTRY), "controller")
    if executor is not None and not callable(getattr(executor, "map_unordered", None)):
        raise InputError(
            f"executor must be one of armfuzzy.studies.executors (map_unordered), got "
            f"{type(executor).__name__}"
        )
    ckpt = None if checkpoint is None else check_output_file(checkpoint, "checkpoint file")
    robot = robot if robot is not None else RobotModel()
    objective = check_objective(objective)
    conditions = _conditions(scenario, robot, "scenario")
    held = [] if held_out is None else _conditions(held_out, robot, "held_out")
    sc = conditions[0]
    n_particles = positive_int(n_particles, "n_particles")
    iters = positive_int(iters, "iters")
    if n_particles > MAX_PARTICLES:
        raise InputError(
            f"n_particles = {n_particles} is beyond {MAX_PARTICLES:,}: each particle is a batch "
            "member of every iteration's simulation"
        )
    seed = _check_seed(seed)
    if not (_is_real(penalty) and np.isfinite(penalty)):
        raise InputError(f"penalty must be a finite cost, got {penalty!r}")
    if penalty <= 0:
        raise InputError(
            f"penalty = {penalty!r} must be > 0: it is the cost of a diverged run, so it must "
            "be larger than any ITAE (>= 0) a particle that ran can have, or diverged particles win"
        )
    variables = tuned_variables(controller)
    dims = len(variables) * robot.n
    default_lo, default_hi = default_bounds(controller, robot, sc.reference, dt)
    lo, hi = _check_bounds(
        default_lo if lower is None else lower,
        default_hi if upper is None else upper,
        dims,
        variables,
    )
    opts = _check_options(THESIS_OPTIONS if options is None else options)
    base = dict(default_gains(controller, robot, sc.reference, dt=dt))
    base.update(base_gains or {})
    settings = {
        "n_particles": int(n_particles),
        "iters": int(iters),
        "options": opts,
        "lower": lo.tolist(),
        "upper": hi.tolist(),
        "kd_floor": KD_FLOOR,
        "variables": variable_names(robot.n, variables),
        "penalty": penalty,
        "dt": dt,
    }
    names = [c.name for c in conditions]

    positions_seen: list[np.ndarray] = []
    iteration_costs: list[list[float]] = []
    diverged_counts: list[int] = []

    def result(best_cost, best_pos, history, *, interrupted: bool, done: int) -> TuningResult:
        tuned = decode(best_pos, robot.n, variables)
        return TuningResult(
            controller=controller,
            scenario=sc.name,
            best_gains={**base, **{k: v.tolist() for k, v in tuned.items()}},
            best_cost=float(best_cost),
            best_position=np.asarray(best_pos, dtype=float).tolist(),
            cost_history=[float(c) for c in history],
            iteration_costs=iteration_costs[:done],
            diverged_per_iteration=diverged_counts[:done],
            seed=seed,
            settings=settings,
            interrupted=interrupted,
            iterations_completed=done,
            conditions=names,
            objective=objective,
        )

    def best_so_far(*, interrupted: bool) -> TuningResult:
        # From the evaluations themselves, not pyswarms' state: that lags one update behind an
        # interrupt. The global best of a star-topology PSO is the least cost evaluated so far.
        done = min(len(positions_seen), len(iteration_costs), len(diverged_counts))
        costs = np.concatenate([np.asarray(c) for c in iteration_costs[:done]])
        k = int(np.argmin(costs))
        best_pos = np.concatenate(positions_seen[:done])[k]
        history = np.minimum.accumulate([min(c) for c in iteration_costs[:done]])
        return result(costs[k], best_pos, history, interrupted=interrupted, done=done)

    bar = None
    if progress is True:
        from tqdm.auto import tqdm

        what = sc.name if len(conditions) == 1 else f"{len(conditions)} conditions ({objective})"
        bar = tqdm(total=iters, desc=f"PSO {controller} on {what}", unit="iter")

    def on_conditions(positions: np.ndarray, scenarios: list[Scenario]):
        """Each condition's costs (C, P) and whether each particle diverged on any (P,)."""
        costs, diverged = [], np.zeros(len(positions), dtype=bool)
        for condition in scenarios:
            if executor is None:
                cost, div = evaluate_swarm(
                    controller,
                    condition,
                    robot,
                    positions,
                    base_gains=base,
                    dt=dt,
                    penalty=penalty,
                )
            else:
                cost, div = _evaluate_on(
                    executor,
                    positions,
                    controller=controller,
                    scenario=condition,
                    robot=robot,
                    base_gains=base,
                    dt=dt,
                    penalty=penalty,
                )
            costs.append(cost)
            diverged |= div
        return np.array(costs), diverged

    def cost_of(positions: np.ndarray) -> np.ndarray:
        positions_seen.append(np.array(positions, dtype=float))
        per_condition, diverged = on_conditions(positions, conditions)
        cost = aggregate(per_condition, objective)
        iteration_costs.append(cost.tolist())
        diverged_counts.append(int(diverged.sum()))
        _keep(best_so_far(interrupted=False), ckpt)
        best = float(min(min(c) for c in iteration_costs))
        if bar is not None:
            bar.set_postfix(best_itae=f"{best:.5g}", diverged=int(diverged.sum()))
            bar.update(1)
        elif callable(progress):
            progress(len(iteration_costs), best, int(diverged.sum()))
        return cost

    init_pos = None
    if warm_start:
        rng = np.random.default_rng(seed)
        init_pos = rng.uniform(lo, hi, (int(n_particles), dims))
        init_pos[0] = np.clip(_encode(base, variables, robot.n), lo, hi)

    # One writer per gains file: a second tune (or a sweep) to the same file is refused.
    with ExitStack() as lock:
        if ckpt is not None:
            lock.enter_context(output_lock(lock_beside(ckpt), f"checkpoint file {ckpt}"))
        saved = np.random.get_state()  # noqa: NPY002 - pyswarms uses the legacy global generator
        try:
            np.random.seed(seed)  # noqa: NPY002
            with _quiet_pyswarms():
                optimizer = ps.single.GlobalBestPSO(
                    n_particles=int(n_particles),
                    dimensions=dims,
                    options=opts,
                    bounds=(lo, hi),
                    init_pos=init_pos,
                )
            best_cost, best_pos = optimizer.optimize(cost_of, iters=int(iters), verbose=False)
        except KeyboardInterrupt:
            if not iteration_costs:
                raise
            partial = best_so_far(interrupted=True)
            raise TuningInterrupted(partial, _keep(partial, ckpt)) from None
        finally:
            np.random.set_state(saved)  # noqa: NPY002
            if bar is not None:
                bar.close()

        final = result(
            best_cost,
            best_pos,
            optimizer.cost_history,
            interrupted=False,
            done=len(iteration_costs),
        )
        if len(conditions) > 1 or held:
            tuned_pos = np.asarray(best_pos, dtype=float)
            default_pos = _encode(base, variables, robot.n)
            evaluation = _evaluation(
                on_conditions, tuned_pos, default_pos, conditions, held, objective
            )
            final = replace(final, evaluation=evaluation)
        _keep(final, ckpt)
    return final


def _encode(gains: Mapping[str, object], variables: Sequence[str], n: int) -> np.ndarray:
    """The PSO position of ``gains`` (x = [v1 of joint 1, v2 of joint 1, ..., v1 of joint 2,
    ...]), as :func:`decode` reads it."""
    rows = [np.broadcast_to(np.asarray(gains[g], dtype=float), (n,)) for g in variables]
    return np.array(rows).T.ravel()


def _evaluation(on_conditions, tuned, defaults, conditions, held, objective) -> dict[str, Any]:
    """The objective of the tuned gains and of the defaults, on the tuning conditions and the
    held-out ones, with every condition's ITAE (one batch of the two per condition)."""
    out: dict[str, Any] = {"objective": objective}
    for key, scenarios in (("tuning", conditions), ("held_out", held)):
        if not scenarios:
            continue
        costs, _ = on_conditions(np.stack([tuned, defaults]), scenarios)
        out[key] = {
            "conditions": [c.name for c in scenarios],
            "tuned": float(aggregate(costs[:, :1], objective)[0]),
            "defaults": float(aggregate(costs[:, 1:], objective)[0]),
            "tuned_per_condition": costs[:, 0].tolist(),
            "defaults_per_condition": costs[:, 1].tolist(),
        }
    return out


def _keep(result: TuningResult, checkpoint: Path | None) -> Path | None:
    """Save ``result`` to ``checkpoint``, unless it failed (see the module docstring); where it
    was saved, or None."""
    if checkpoint is None or result.failed:
        return None
    return result.save(checkpoint)
