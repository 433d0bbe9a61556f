"""Parameter studies and Monte-Carlo sweeps: many closed-loop runs, chunked, on any executor,
results in one tidy Parquet table.

A :class:`Study` (a TOML spec file, :meth:`Study.from_toml`, or the same in Python) names a
robot, controllers, a scenario and the parameters to vary:

===================  ========================================================================
disturbance_scale    multiplies the scenario's disturbance torque (>= 0; the scenario needs one)
payload_scale        the plant's mass scale in the scenario's payload window (``payload``:
                     1.5 there by default); on a scenario without a mass schedule, a constant
                     plant mass scale for the whole run (> 0)
model_error          a constant plant mass scale against the controller's nominal model,
                     multiplying the above (> 0)
reference_amplitude  ``a`` scales the reference's excursion about its start:
                     ``q_d(0) + a (q_d(t) - q_d(0))``, velocity and acceleration times ``a``
                     (> 0; :class:`ScaledReference`)
reference_speed      ``s`` scales time: ``q_d(s t)``, velocity times ``s``, acceleration
                     times ``s^2``; the run's duration is unchanged (> 0)
gain_grid            per controller, values of its gains (a number per value: every joint)
===================  ========================================================================

each as grid values (every combination is run) and/or seeded uniform random samples
(``[random]``: ``samples`` draws of each, the same draws for every controller and grid point:
common random numbers, so controllers compare on the same plants). :meth:`Study.to_runs` is the
run table, in a fixed order with run ids ``0 .. N-1``: controller, then its unbatchable
gain-grid values, then the grid values of the reference parameters, then its batchable
gain-grid values, then the rest of the grid, then the sample.

Runs that share a controller, every gain that cannot be batched (gains other than the tuned
``kp, ki, kd``, which are per arm) and the reference parameters (a batched simulation follows
one reference) form groups; each group is cut into chunks of ``chunk_size`` runs (of one run
when a reference parameter is in ``[random]``: every run has its own reference, so its own
simulation, a batch of two identical arms: keep reference parameters in the grid for speed),
and each chunk is ONE batched :func:`~armfuzzy.sim.simulate.simulate` call (per-run plant masses
through a ``(B, n)`` mass scale, per-run disturbance through a ``(B, n)`` torque, per-run gains
as ``(B, n)``), with ``on_diverge="freeze"`` so that a run that diverges is flagged and its
chunk goes on. A chunk that raises is recorded as failed rows carrying the
error text. Chunks are a function of the study alone, so the table never depends on the
executor, the number of workers or the order in which chunks finish (another ``chunk_size``
can change the last bits: a chunk whose runs share their plant masses takes the faster
one-plant path).

Results: a row per run (run id, controller, sample, every varied parameter, every index,
``diverged``, ``status`` = ok / diverged / failed, ``error``). A diverged or failed run's indices
are NaN. Each chunk is written, as it finishes, to its own part file in ``OUT.parts/`` (atomic
rename); a study stopped part way (Ctrl-C, a crash) continues with ``resume=True``, skipping
the parts already there; at the end the parts are joined, in run-id order, into ``OUT`` and
the folder is removed. The final file is byte-for-byte the same whatever the executor.

Time series on request (``keep_series=True``, ``--keep-series``): one file per chunk,
``OUT.series/chunk-NNNNNN.npz`` (NumPy ``.npz``, written atomically when the chunk finishes,
before its part), holding ``run_id (B,)``, ``t (T,)`` s and ``q, v, tau, e`` as ``(T, B, n)``
float64 (rad, rad/s, N m, rad; a diverged run's frozen values; a failed chunk's file holds
its ``error`` and no samples); :func:`load_series` returns one run's arrays. The folder stays
after the study and the table is the same with or without it. On ``resume``, a finished chunk
whose series file is missing is run again (its part is rewritten, identical); an existing
``OUT.series`` is refused unless the study is resumed with ``keep_series`` (it would mix
series of different runs of the study).

Executors (:mod:`armfuzzy.studies.executors`): in-process by default; ``workers=N`` starts a Dask
``LocalCluster`` of N single-threaded worker processes; ``scheduler="tcp://HOST:PORT"`` uses a
running cluster (``dask scheduler`` on one machine, ``dask worker tcp://HOST:PORT`` on each
other, or dask-jobqueue on SLURM/PBS), whose workers must import the same armfuzzy and see the
same URDF path. dask, pyarrow and pandas are the ``dask`` extra:
``pip install "armfuzzy[dask]"``.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import os
import pickle
import shutil
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..control.trajectories import Reference
from ..core.errors import ArmfuzzyWarning, InputError
from ..core.files import atomic_output, check_input_file, check_output_file, write_text_atomic
from ..core.locks import lock_beside, output_lock
from ..core.validation import positive_float
from ..sim import waveforms as wf
from ..sim.engine import MAX_TICKS, MEMORY_BUDGET
from .executors import DASK_HINT, Executor, make_executor
from .scenarios import Scenario
from .variants import PREFIX

#: Parameters a study can vary (besides gains), in the order of the run table.
PARAMETERS = (
    "disturbance_scale",
    "payload_scale",
    "model_error",
    "reference_amplitude",
    "reference_speed",
)
#: The parameters that change the reference, which one batched simulation shares.
REFERENCE_PARAMETERS = ("reference_amplitude", "reference_speed")
#: Scenario names beginning with this are the robustness campaign's variants (an impulse, a
#: sinusoidal disturbance, a tool mass, an initial offset): see robustness.parse_variant.
VARIANT_PREFIX = PREFIX
#: Indices of :data:`armfuzzy.sim.metrics.INDICES`, plus the worst joint's limit fractions.
LIMIT_INDICES = ("saturation_fraction", "position_violation", "velocity_violation")
DEFAULT_INDICES = ("itae", "iae", "rmse", "peak_error", "settling_time", "chattering")

_TOP_KEYS = (
    "robot",
    "controllers",
    "scenario",
    "duration",
    "dt",
    "seed",
    "samples",
    "indices",
    "chunk_size",
    "grid",
    "random",
    "gains",
    "gain_grid",
)

EXAMPLE_SPEC = """\
# armfuzzy sweep study: run it with
#   armfuzzy sweep THIS.toml --out results.parquet [--workers N | --scheduler tcp://HOST:PORT]
# Every key is optional except controllers; unknown keys are refused.

robot = "thesis"          # a name (armfuzzy.robot.robots.names()) or a URDF path (relative to here)
controllers = ["smc", "fsmc", "afsmc"]
scenario = "disturbance-1"
duration = 2.0            # s; default: the scenario's own duration
dt = 0.001                # s, control period
seed = 0                  # of the random samples below
samples = 4               # draws of the [random] parameters (per controller and grid point)
chunk_size = 16           # runs per batched simulation (one task)
indices = ["itae", "rmse", "peak_error", "chattering", "saturation_fraction"]

[grid]                    # every combination of these values is run
disturbance_scale = [0.5, 1.0, 1.5, 2.0]   # x the scenario's disturbance torque
# payload_scale = [1.0, 1.5, 2.0]          # plant masses in the payload window (or always)
# reference_amplitude = [0.5, 1.0]        # x the reference's excursion about its start
# reference_speed = [1.0, 1.5]            # x time: q_d(s t) (the run's duration unchanged)

[random]                  # [low, high]: uniform, seeded; a parameter is in grid or random
model_error = [0.8, 1.2]  # plant masses x this, the controller's model nominal

# [gains.afsmc]           # fixed gains, replacing the defaults (numbers or one per joint)
# kf_max = 8000.0

# [gain_grid.smc]         # gain values to vary (one number each, on every joint)
# kp = [5.0, 10.0, 20.0]
"""


# ------------------------------------------------------------------------------ validation
def _fail(where: str, message: str) -> InputError:
    return InputError(f"{where}: {message}")


def _is_number(x: object) -> bool:
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(x, bool)


def _values(x: object, where: str, *, positive: bool) -> tuple[float, ...]:
    """A non-empty list of finite numbers (> 0 or >= 0)."""
    if not isinstance(x, list | tuple | np.ndarray):
        raise _fail(where, f"must be a list of numbers, got {type(x).__name__} {x!r}")
    if len(x) == 0:
        raise _fail(where, "the grid is empty; give at least one value")
    out = []
    for v in x:
        if not _is_number(v) or not math.isfinite(float(v)):
            raise _fail(where, f"must be finite numbers, got {v!r}")
        if (positive and v <= 0) or v < 0:
            raise _fail(where, f"values must be {'> 0' if positive else '>= 0'}, got {v!r}")
        if where.split(".")[-1] in _MASS_PARAMETERS and v > MAX_MASS_SCALE:
            raise _fail(
                where,
                f"{v:g} x the plant's masses is beyond {MAX_MASS_SCALE:g} (the mass range M(q) "
                "holds in double precision)",
            )
        out.append(float(v))
    return tuple(out)


#: Parameters that scale the plant's masses, and the largest scale they take.
_MASS_PARAMETERS = ("payload_scale", "model_error")
MAX_MASS_SCALE = 1e12


def _positive(name: str) -> bool:
    return name != "disturbance_scale"


def _as_mapping(x: object, where: str) -> Mapping[str, Any]:
    if not isinstance(x, Mapping):
        raise _fail(where, f"must be a table (mapping), got {type(x).__name__} {x!r}")
    return x


@dataclass(frozen=True)
class Study:
    """A parameter study: what to run and what to keep (see the module docstring).

    Parameters
    ----------
    controllers : sequence of str
        Controller names (:data:`~armfuzzy.control.controllers.REGISTRY`), each once.
    robot : str
        A robot name (:func:`armfuzzy.robot.robots.names`) or a URDF path (every worker must see
        it).
    scenario : str or Scenario
        A scenario name (:data:`~armfuzzy.studies.scenarios.SCENARIOS`), a campaign variant
        ``campaign/...`` (:func:`armfuzzy.studies.variants.parse_variant`), or a
        :class:`~armfuzzy.studies.scenarios.Scenario` value, which travels to the workers as
        it is (pickled; a TOML spec names one).
    grid : mapping of str to sequence of float
        Grid values of :data:`PARAMETERS`; every combination is run.
    random : mapping of str to (low, high)
        Parameters drawn uniformly in ``[low, high]`` (``samples`` draws, from ``seed``).
    samples : int
        Number of random draws (1 without ``random``).
    gains : mapping of str to mapping
        Fixed gains per controller, replacing its defaults.
    gain_grid : mapping of str to mapping of str to sequence of float
        Gain values to vary per controller (each value a number, applied to every joint).
    seed : int
        Seed of the random draws, in [0, 2**32).
    indices : sequence of str
        Indices to keep: names of :data:`armfuzzy.sim.metrics.INDICES` and :data:`LIMIT_INDICES`.
    duration : float s, optional
        Run length; default the scenario's.
    dt : float s
        Control period.
    chunk_size : int
        Runs per batched simulation (per task), >= 1.

    Raises
    ------
    InputError
        Naming the field and the value: an unknown parameter, controller, index or gain, a
        wrong type, an empty grid, a parameter both in ``grid`` and ``random``.
    """

    controllers: tuple[str, ...]
    robot: str = "thesis"
    scenario: str | Scenario = "disturbance-1"
    grid: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    random: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    samples: int = 1
    gains: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    gain_grid: Mapping[str, Mapping[str, tuple[float, ...]]] = field(default_factory=dict)
    seed: int = 0
    indices: tuple[str, ...] = DEFAULT_INDICES
    duration: float | None = None
    dt: float = 1e-3
    chunk_size: int = 64

    def __post_init__(self) -> None:
        from ..control.controllers import REGISTRY
        from ..sim.metrics import INDICES
        from .scenarios import SCENARIOS

        def put(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        if not isinstance(self.robot, str | os.PathLike) or not str(self.robot):
            raise _fail("robot", f"must be a robot name or a URDF path, got {self.robot!r}")
        put("robot", str(self.robot))
        controllers = self.controllers
        if isinstance(controllers, str) or not isinstance(controllers, Sequence):
            raise _fail("controllers", f"must be a list of names, got {controllers!r}")
        if not controllers:
            raise _fail("controllers", "is empty; name at least one controller")
        for name in controllers:
            if not isinstance(name, str) or name not in REGISTRY:
                raise _fail(
                    "controllers", f"unknown controller {name!r}; valid: {', '.join(REGISTRY)}"
                )
        if len(set(controllers)) != len(controllers):
            raise _fail("controllers", f"names a controller twice: {list(controllers)}")
        put("controllers", tuple(controllers))
        if isinstance(self.scenario, Scenario):
            try:  # a value travels to the workers
                pickle.dumps(self.scenario, protocol=4)
            except Exception as exc:  # noqa: BLE001 - whatever pickle refuses, name it
                raise _fail(
                    "scenario",
                    f"the Scenario value {self.scenario.name!r} cannot be pickled (it travels "
                    f"to the workers): {type(exc).__name__}: {exc}; use waveforms and "
                    "module-level functions instead of lambdas",
                ) from None
        elif isinstance(self.scenario, str) and self.scenario.startswith(VARIANT_PREFIX):
            from .variants import parse_variant

            try:
                parse_variant(self.scenario)
            except InputError as exc:
                raise _fail("scenario", str(exc)) from None
        elif not isinstance(self.scenario, str) or self.scenario not in SCENARIOS:
            raise _fail(
                "scenario", f"unknown scenario {self.scenario!r}; valid: {', '.join(SCENARIOS)}"
            )

        grid = _as_mapping(self.grid, "grid")
        for key in grid:
            if key not in PARAMETERS:
                raise _fail("grid", f"unknown parameter {key!r}; valid: {', '.join(PARAMETERS)}")
        put("grid", {k: _values(grid[k], f"grid.{k}", positive=_positive(k)) for k in grid})
        rand = _as_mapping(self.random, "random")
        checked: dict[str, tuple[float, float]] = {}
        for key, value in rand.items():
            if key not in PARAMETERS:
                raise _fail("random", f"unknown parameter {key!r}; valid: {', '.join(PARAMETERS)}")
            if key in grid:
                raise _fail(f"random.{key}", "is also in grid; vary it one way")
            pair = _values(value, f"random.{key}", positive=_positive(key))
            if len(pair) != 2 or pair[0] > pair[1]:
                raise _fail(f"random.{key}", f"must be [low, high] with low <= high, got {value}")
            checked[key] = (pair[0], pair[1])
        put("random", checked)
        if isinstance(self.samples, bool) or not _is_number(self.samples):
            raise _fail("samples", f"must be an integer >= 1, got {self.samples!r}")
        if not math.isfinite(self.samples) or int(self.samples) != self.samples:
            raise _fail("samples", f"must be an integer >= 1, got {self.samples!r}")
        if self.samples < 1:
            raise _fail("samples", f"must be an integer >= 1, got {self.samples!r}")
        if self.samples > 1 and not checked:
            raise _fail(
                "samples",
                f"is {self.samples} but [random] varies nothing: the draws would be identical",
            )
        put("samples", int(self.samples))

        for what, table in (("gains", self.gains), ("gain_grid", self.gain_grid)):
            table = _as_mapping(table, what)
            out: dict[str, dict[str, Any]] = {}
            for ctrl, values in table.items():
                if ctrl not in self.controllers:
                    raise _fail(
                        f"{what}.{ctrl}",
                        f"is not among the study's controllers ({', '.join(self.controllers)})",
                    )
                values = _as_mapping(values, f"{what}.{ctrl}")
                names = REGISTRY[ctrl].gain_names
                for gain in values:
                    if gain not in names:
                        raise _fail(
                            f"{what}.{ctrl}",
                            f"unknown gain {gain!r} for {ctrl}; valid: {', '.join(names)}",
                        )
                if what == "gain_grid":
                    out[ctrl] = {
                        g: _values(v, f"gain_grid.{ctrl}.{g}", positive=False)
                        for g, v in sorted(values.items())
                    }
                else:
                    out[ctrl] = {g: _plain(v) for g, v in sorted(values.items())}
            put(what, out)
        for ctrl in self.gain_grid:
            both = set(self.gain_grid[ctrl]) & set(self.gains.get(ctrl, {}))
            if both:
                raise _fail(f"gain_grid.{ctrl}", f"{sorted(both)} also fixed in gains.{ctrl}")

        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise _fail("seed", f"must be an integer in [0, 2**32), got {self.seed!r}")
        if not 0 <= self.seed < 2**32:
            raise _fail("seed", f"must be an integer in [0, 2**32), got {self.seed!r}")
        put("seed", int(self.seed))
        indices = self.indices
        if isinstance(indices, str) or not isinstance(indices, Sequence) or not indices:
            raise _fail("indices", f"must be a non-empty list of names, got {indices!r}")
        # NAME_m: the prismatic joints' total on an arm that has both kinds (metrics.index).
        prismatic = tuple(f"{name}_m" for name in INDICES if name != "energy")
        valid = (*INDICES, *prismatic, *LIMIT_INDICES)
        for name in indices:
            if name not in valid:
                raise _fail("indices", f"unknown index {name!r}; valid: {', '.join(valid)}")
        if len(set(indices)) != len(indices):
            raise _fail("indices", f"names an index twice: {list(indices)}")
        put("indices", tuple(indices))
        if self.duration is not None:
            if not _is_number(self.duration) or not 0 < self.duration < math.inf:
                raise _fail("duration", f"must be a number of seconds > 0, got {self.duration!r}")
            put("duration", float(self.duration))
        if not _is_number(self.dt) or not 0 < self.dt < math.inf:
            raise _fail("dt", f"must be a number of seconds > 0, got {self.dt!r}")
        put("dt", float(self.dt))
        if isinstance(self.chunk_size, bool) or not isinstance(self.chunk_size, int | np.integer):
            raise _fail("chunk_size", f"must be an integer >= 1, got {self.chunk_size!r}")
        if self.chunk_size < 1:
            raise _fail("chunk_size", f"must be an integer >= 1, got {self.chunk_size!r}")
        put("chunk_size", int(self.chunk_size))
        if self.n_runs > MAX_RUNS:
            raise _fail(
                "samples",
                f"the study has {self.n_runs:.3g} runs (grid x samples x controllers), beyond "
                f"{MAX_RUNS:.0e}: split it into studies",
            )

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> Study:
        """Read a study spec (TOML; see :data:`EXAMPLE_SPEC`).

        Parameters
        ----------
        path : str or path
            The spec file. A relative URDF path in ``robot`` is relative to its folder.

        Returns
        -------
        Study

        Raises
        ------
        InputError
            Naming the file and the key: unreadable file, TOML syntax, unknown key, bad value.
        """
        if sys.version_info >= (3, 11):
            import tomllib
        else:  # Python 3.10: the same parser as a package (in the dask extra)
            try:
                import tomli as tomllib
            except ImportError:
                raise InputError(
                    f"reading a TOML spec on Python 3.10 needs tomli; install it with: {DASK_HINT}"
                ) from None
        p = check_input_file(path, "study spec")
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise InputError(f"cannot read study spec {p}: {exc.strerror or exc}") from None
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"study spec {p} is not valid TOML: {exc}") from None
        return cls.from_dict(doc, source=str(p), base=p.parent)

    @classmethod
    def from_dict(
        cls, doc: Mapping[str, Any], source: str = "study", base: Path | None = None
    ) -> Study:
        """A study from the spec's data (the parsed TOML, or :meth:`to_dict`).

        Parameters
        ----------
        doc : mapping
            Keys as in the TOML spec.
        source : str
            What to name in error messages (the file).
        base : Path, optional
            Folder that a relative URDF path in ``robot`` is relative to.

        Returns
        -------
        Study
        """
        doc = dict(_as_mapping(doc, source))
        if doc.pop("scenario_value", False):
            raise InputError(
                f"{source}: the study ran a Scenario value named {doc.get('scenario')!r}, which "
                "plain data cannot hold (its reference, disturbance or payload would be lost): "
                "build the Study with that Scenario, or register it (register_scenario) and name "
                "it"
            )
        unknown = sorted(set(doc) - set(_TOP_KEYS))
        if unknown:
            raise InputError(
                f"{source}: unknown key {unknown[0]!r}; valid keys: {', '.join(_TOP_KEYS)}"
            )
        if "controllers" not in doc:
            raise InputError(f'{source}: controllers is missing (e.g. controllers = ["afsmc"])')
        robot = doc.get("robot", "thesis")
        if base is not None and isinstance(robot, str) and robot.lower().endswith(".urdf"):
            try:
                doc["robot"] = str((base / robot).resolve())
            except (OSError, RuntimeError):  # a loop of symbolic links: named by the URDF check
                doc["robot"] = str(base / robot)
        try:
            return cls(**doc)
        except InputError as exc:
            raise InputError(f"{source}: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        """The spec as plain data (what :meth:`from_dict` reads; JSON- and TOML-able). A
        :class:`Scenario` value is written as its name with ``scenario_value = true``, which
        :meth:`from_dict` refuses rather than read as the registered scenario of that name."""
        doc: dict[str, Any] = {
            "robot": self.robot,
            "controllers": list(self.controllers),
            "scenario": self.scenario_name,
            "dt": self.dt,
            "seed": self.seed,
            "samples": self.samples,
            "indices": list(self.indices),
            "chunk_size": self.chunk_size,
            "grid": {k: list(v) for k, v in self.grid.items()},
            "random": {k: list(v) for k, v in self.random.items()},
            "gains": {c: dict(g) for c, g in self.gains.items()},
            "gain_grid": {c: {g: list(v) for g, v in t.items()} for c, t in self.gain_grid.items()},
        }
        if self.duration is not None:
            doc["duration"] = self.duration
        if isinstance(self.scenario, Scenario):
            doc["scenario_value"] = True
        return doc

    @property
    def scenario_name(self) -> str:
        """The scenario's name (a :class:`Scenario` value's ``name``)."""
        return self.scenario.name if isinstance(self.scenario, Scenario) else self.scenario

    def fingerprint(self) -> str:
        """SHA-256 of the canonical spec (and of a :class:`Scenario` value's pickle): what a
        resumed study must match."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        digest = hashlib.sha256(text.encode())
        if isinstance(self.scenario, Scenario):
            digest.update(pickle.dumps(self.scenario, protocol=4))
        return digest.hexdigest()

    # ------------------------------------------------------------------ the run table
    @property
    def n_runs(self) -> int:
        """Number of runs of the study."""
        return sum(g.size for g in _groups(self))

    @property
    def gain_columns(self) -> tuple[str, ...]:
        """Names of the varied gains (``gain_NAME`` columns of the table)."""
        return tuple(sorted({g for t in self.gain_grid.values() for g in t}))

    def to_runs(self) -> dict[str, np.ndarray]:
        """The run table: a column per field, a row per run, in run-id order.

        Columns: ``run_id``, ``controller``, ``sample``, every one of :data:`PARAMETERS` (1.0
        where not varied) and ``gain_NAME`` for every varied gain (NaN for a controller that
        does not vary it). ``pandas.DataFrame(study.to_runs())`` makes it a frame.

        Returns
        -------
        dict of str to (N,) arrays
        """
        parts = [c.columns() for c in _chunks(self)]
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    def check(self):
        """Load the robot and scenario and check what needs them (a disturbance to scale, a
        payload window, the fixed gains): an :class:`InputError` before any run.

        Returns
        -------
        (RobotModel, Scenario)
        """
        robot = cached_robot(self.robot)
        sc = cached_scenario(self.robot, self.scenario, self.duration)
        duration = sc.duration if self.duration is None else self.duration
        ticks = duration / self.dt
        if not 1 <= ticks <= MAX_TICKS:
            raise _fail(
                "duration" if self.duration is not None else "dt",
                f"duration {duration:g} s at dt = {self.dt:g} s is {ticks:.3g} control periods: "
                f"give at least one and at most {MAX_TICKS:.0e}",
            )
        # A chunk records at least q, v, tau and e (the indices' inputs): refuse a study whose
        # chunks surely cannot fit the simulator's memory budget, before any run.
        chunk = min(self.chunk_size, self.n_runs)
        nbytes = 8 * 4 * (int(ticks) + 1) * chunk * robot.n
        if nbytes > MEMORY_BUDGET:
            raise _fail(
                "duration",
                f"a chunk of {chunk} runs of {duration:g} s at dt = {self.dt:g} s records at least "
                f"{nbytes / 1e9:.3g} GB, above the {MEMORY_BUDGET / 1e9:.3g} GB a simulation may "
                "take: lower chunk_size or duration, or raise dt",
            )
        for ctrl, table in self.gains.items():
            for g, value in table.items():
                if np.ndim(value) > 1:
                    raise _fail(
                        f"gains.{ctrl}.{g}",
                        "a spec's gain is one value or one per joint; values per run go in "
                        "[gain_grid]",
                    )
        varies = set(self.grid) | set(self.random)
        if "disturbance_scale" in varies and sc.disturbance is None:
            raise _fail(
                "disturbance_scale",
                f"scenario {self.scenario_name} has no disturbance to scale (use disturbance-1 or "
                "disturbance-2)",
            )
        if "payload_scale" in varies:
            _payload_window(sc)
        from ..control.controllers import make_controller

        for ctrl in self.controllers:
            gains = dict(self.gains.get(ctrl, {}))
            gains.update({g: v[0] for g, v in self.gain_grid.get(ctrl, {}).items()})
            try:
                make_controller(ctrl, robot, sc.reference, gains, dt=self.dt)
            except InputError as exc:
                raise _fail(f"gains.{ctrl}", str(exc)) from None
        return robot, sc


def _plain(value: object) -> object:
    """A gain value as JSON-able data."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    return value


#: The most runs one study may have (its run table lives in memory while it is planned).
MAX_RUNS = 10**8


# --------------------------------------------------------------------------------- chunks
def _batched_gains(controller: str) -> tuple[str, ...]:
    """Gains a batch can hold per arm (``(B, n)``): the controller's tuned ones."""
    from ..control.controllers import REGISTRY

    spec = REGISTRY[controller]
    per_joint = {g.name for g in spec.gains if g.per_joint}
    return tuple(g for g in spec.tuned if g in per_joint)


@dataclass(frozen=True)
class _Group:
    """Runs sharing a controller and its unbatchable gain values: a contiguous run-id range."""

    controller: str
    structural: dict[str, float]
    reference: dict[str, float]
    batched: dict[str, tuple[float, ...]]
    start: int
    size: int


def _inner_grid(study: Study) -> dict[str, tuple[float, ...]]:
    """The grid parameters varied inside a group: all but the reference ones."""
    return {k: v for k, v in study.grid.items() if k not in REFERENCE_PARAMETERS}


def _groups(study: Study) -> list[_Group]:
    per_point = math.prod(len(v) for v in _inner_grid(study).values()) * study.samples
    # One batched simulation follows one reference: grid values of the reference parameters
    # split the runs into groups, like unbatchable gains.
    ref_grid = {k: v for k, v in study.grid.items() if k in REFERENCE_PARAMETERS}
    groups = []
    start = 0
    for ctrl in study.controllers:
        grid = study.gain_grid.get(ctrl, {})
        batchable = _batched_gains(ctrl)
        batched = {g: v for g, v in grid.items() if g in batchable}
        structural = {g: v for g, v in grid.items() if g not in batchable}
        size = per_point * math.prod(len(v) for v in batched.values())
        for combo in itertools.product(*structural.values()):
            for ref in itertools.product(*ref_grid.values()):
                groups.append(
                    _Group(
                        ctrl,
                        dict(zip(structural, combo)),
                        dict(zip(ref_grid, ref)),
                        batched,
                        start,
                        size,
                    )
                )
                start += size
    return groups


def _chunk_step(study: Study) -> int:
    """Runs per chunk: ``chunk_size``, or 1 when a reference parameter is drawn at random
    (every run then has its own reference, so its own simulation)."""
    return 1 if set(study.random) & set(REFERENCE_PARAMETERS) else study.chunk_size


def _random_draws(study: Study) -> dict[str, np.ndarray]:
    """``samples`` draws of each random parameter, in :data:`PARAMETERS` order."""
    rng = np.random.default_rng(study.seed)
    names = [p for p in PARAMETERS if p in study.random]
    lo = np.array([study.random[p][0] for p in names])
    hi = np.array([study.random[p][1] for p in names])
    draws = rng.uniform(lo, hi, (study.samples, len(names)))
    return {p: draws[:, i] for i, p in enumerate(names)}


@dataclass(frozen=True)
class _Chunk:
    """One task: runs ``run_id`` of one group, evaluated as one batched simulation."""

    index: int
    robot: str
    scenario: str | Scenario
    duration: float | None
    dt: float
    controller: str
    gains: dict[str, Any]
    structural: tuple[str, ...]
    indices: tuple[str, ...]
    varied: tuple[str, ...]
    gain_columns: tuple[str, ...]
    run_id: np.ndarray
    sample: np.ndarray
    params: dict[str, np.ndarray]
    batched_gains: dict[str, np.ndarray]
    keep_series: bool = False

    @property
    def size(self) -> int:
        return int(self.run_id.size)

    def columns(self) -> dict[str, np.ndarray]:
        """The run-table columns of this chunk."""
        cols: dict[str, np.ndarray] = {
            "run_id": self.run_id,
            "controller": np.full(self.size, self.controller, dtype=object),
            "sample": self.sample,
        }
        cols.update(self.params)
        for g in self.gain_columns:
            if g in self.batched_gains:
                cols[f"gain_{g}"] = self.batched_gains[g]
            elif g in self.structural:
                cols[f"gain_{g}"] = np.full(self.size, float(self.gains[g]))
            else:
                cols[f"gain_{g}"] = np.full(self.size, np.nan)
        return cols


def _chunks(
    study: Study, only: set[int] | None = None, keep_series: bool = False
) -> Iterator[_Chunk]:
    """Every chunk of the study in order (or those of ``only``), built lazily: a study of 10^6
    runs never holds its run table."""
    draws = _random_draws(study)
    inner = _inner_grid(study)
    step = _chunk_step(study)
    index = 0
    from .scenarios import BUILTIN_SCENARIOS

    scenario = study.scenario
    if isinstance(scenario, str) and not scenario.startswith(VARIANT_PREFIX):
        if scenario not in BUILTIN_SCENARIOS:
            # Registered in this process only: the workers get the value, not the name.
            scenario = cached_scenario(study.robot, scenario, None)
    for group in _groups(study):
        dims_gain = [len(v) for v in group.batched.values()]
        dims_grid = [len(v) for v in inner.values()]
        shape = (*dims_gain, *dims_grid, study.samples)
        fixed = dict(study.gains.get(group.controller, {}))
        fixed.update(group.structural)
        for lo in range(0, group.size, step):
            if only is not None and index not in only:
                index += 1
                continue
            local = np.arange(lo, min(lo + step, group.size))
            pos = np.unravel_index(local, shape)
            gains = {g: np.asarray(v)[pos[i]] for i, (g, v) in enumerate(group.batched.items())}
            params: dict[str, np.ndarray] = {}
            for p in PARAMETERS:
                if p in group.reference:
                    params[p] = np.full(local.size, group.reference[p])
                elif p in inner:
                    k = list(inner).index(p)
                    params[p] = np.asarray(inner[p])[pos[len(dims_gain) + k]]
                elif p in draws:
                    params[p] = draws[p][pos[-1]]
                else:
                    params[p] = np.ones(local.size)
            yield _Chunk(
                index=index,
                robot=study.robot,
                scenario=scenario,
                duration=study.duration,
                dt=study.dt,
                controller=group.controller,
                gains=fixed,
                structural=tuple(group.structural),
                indices=study.indices,
                varied=tuple(sorted(set(study.grid) | set(study.random))),
                gain_columns=study.gain_columns,
                run_id=group.start + local,
                sample=pos[-1].astype(np.int64),
                params=params,
                batched_gains=gains,
                keep_series=keep_series,
            )
            index += 1


def _n_chunks(study: Study) -> int:
    step = _chunk_step(study)
    return sum(math.ceil(g.size / step) for g in _groups(study))


# ---------------------------------------------------------------------- chunk evaluation
_CACHE_LOCK = threading.Lock()


@functools.lru_cache(maxsize=4)
def cached_robot(spec: str):
    from ..robot.robots import load

    return load(spec)


def cached_scenario(robot: str, scenario: str | Scenario, duration: float | None) -> Scenario:
    """The scenario a study names (built once per process and cached) or carries (a value,
    returned as it is), for the robot ``robot`` and run length ``duration`` [s] (None: its own).

    Parameters
    ----------
    robot : str
        A robot name or URDF path (as :func:`cached_robot`).
    scenario : str or Scenario
        A scenario name, a campaign variant name or a value.
    duration : float s or None
    """
    if isinstance(scenario, Scenario):
        return scenario if duration is None else scenario.with_(duration=duration)
    from .scenarios import SCENARIO_REGISTRY

    # The registry entry is part of the key: a scenario registered again is built again.
    return _named_scenario(robot, scenario, duration, SCENARIO_REGISTRY.get(scenario))


@functools.lru_cache(maxsize=16)
def _named_scenario(robot: str, name: str, duration: float | None, spec: object) -> Scenario:
    # Built from the name alone, so a Dask worker rebuilds the same scenario.
    from .variants import named_scenario

    return named_scenario(name, cached_robot(robot), duration)


def _payload_window(sc) -> tuple[float, float]:
    """The window in which ``payload_scale`` applies: the scenario's mass schedule's, or the
    whole run for a scenario without one."""
    if sc.mass_scale is None:
        return (-math.inf, math.inf)
    bounds = sc.mass_scale.window_bounds() if isinstance(sc.mass_scale, wf.Waveform) else None
    if bounds is not None:
        return bounds
    raise _fail("payload_scale", f"scenario {sc.name}'s mass schedule has no payload window")


class ScaledReference(Reference):
    """A reference stretched in amplitude about its start and in time: ``reference_amplitude``
    ``a`` and ``reference_speed`` ``s`` of a study.

    ``q_d'(t) = q_d(0) + a (q_d(s t) - q_d(0))``, ``v_d'(t) = a s v_d(s t)``,
    ``a_d'(t) = a s^2 a_d(s t)``.

    Parameters
    ----------
    base : Reference
        The scenario's reference, ``t -> (q_d, v_d, a_d)``, each ``(n,)`` rad, rad/s, rad/s^2.
    amplitude : float
        ``a`` > 0 (1: unchanged).
    speed : float
        ``s`` > 0 (2: twice as fast; the run's duration is not changed).
    """

    def __init__(self, base: Reference, amplitude: float = 1.0, speed: float = 1.0):
        for name, value in (("reference_amplitude", amplitude), ("reference_speed", speed)):
            if not _is_number(value) or not 0 < float(value) < math.inf:
                raise _fail(name, f"must be a finite number > 0, got {value!r}")
        self.base = base
        self.amplitude = float(amplitude)
        self.speed = float(speed)
        self.n_joints = getattr(base, "n_joints", None)  # type: ignore[assignment]
        self._q0 = np.asarray(base(0.0)[0], dtype=float).copy()

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, v, acc = self.base(self.speed * t)
        a, s = self.amplitude, self.speed
        return (
            self._q0 + a * (np.asarray(q, dtype=float) - self._q0),
            (a * s) * np.asarray(v, dtype=float),
            (a * s * s) * np.asarray(acc, dtype=float),
        )


def _reference(sc, chunk: _Chunk) -> Reference:
    """The chunk's reference (one per chunk: its runs share the reference parameters)."""
    a = float(chunk.params["reference_amplitude"][0])
    s = float(chunk.params["reference_speed"][0])
    if a == 1.0 and s == 1.0:
        return sc.reference
    return ScaledReference(sc.reference, a, s)


def _mass_function(sc, chunk: _Chunk, n: int) -> Callable[[float], Any] | None:
    """Plant mass scale ``t -> scalar, (n,) or (B, n)``: model error x payload schedule."""
    me = chunk.params["model_error"]
    if "payload_scale" in chunk.varied:
        start, stop = _payload_window(sc)
        inside = me * chunk.params["payload_scale"]
        if np.all(inside == inside[0]) and np.all(me == me[0]):
            # One plant for every arm: keep the batched dynamics (no per-arm models).
            return wf.waveform(wf.window(float(inside[0]), float(me[0]), start, stop))
        inside_bn = np.repeat(inside[:, None], n, axis=1)
        outside_bn = np.repeat(me[:, None], n, axis=1)
        # Data, not a closure: the compiled loop runs it (a model per arm).
        return wf.PiecewiseConstant.window(inside_bn, outside_bn, start, stop)
    base = sc.mass_scale
    if "model_error" not in chunk.varied:
        return base
    if np.all(me == me[0]):
        k = float(me[0])
        if base is None:
            return wf.waveform(wf.constant(k))
        if isinstance(base, wf.Waveform) and base.member_scale is None:
            return base.per_member(k)
        return lambda t: k * np.asarray(base(t), float)
    me_b1 = me[:, None]
    ones = np.ones((1, n))
    if base is None:
        return wf.PiecewiseConstant([me_b1 * ones])
    return lambda t: me_b1 * (ones * np.asarray(base(t), dtype=float))


def _disturbance_function(sc, chunk: _Chunk, n: int) -> Callable[[float], Any] | None:
    base = sc.disturbance
    if base is None or "disturbance_scale" not in chunk.varied:
        return base
    ds = chunk.params["disturbance_scale"]
    if isinstance(base, wf.Waveform) and base.member_scale is None:
        # Data: the run keeps the compiled loop (the same products as the callables below).
        if np.all(ds == ds[0]):
            return base.per_member(float(ds[0]))
        return base.per_member(np.asarray(ds, dtype=float), n)
    if np.all(ds == ds[0]):
        k = float(ds[0])
        return lambda t: k * np.asarray(base(t), dtype=float)
    ds_b1 = ds[:, None]
    ones = np.ones((1, n))
    return lambda t: ds_b1 * (ones * np.asarray(base(t), dtype=float))


def _pad(chunk: _Chunk) -> _Chunk:
    """A chunk of one run as a batch of two identical ones: a batch of one takes the
    single-arm dynamics path, which rounds differently (~1e-15), so a run's values would
    depend on whether it is alone in its chunk."""
    twice = {k: np.repeat(v, 2) for k, v in chunk.params.items()}
    gains = {k: np.repeat(v, 2) for k, v in chunk.batched_gains.items()}
    return _Chunk(
        **{
            **chunk.__dict__,
            "run_id": np.repeat(chunk.run_id, 2),
            "sample": np.repeat(chunk.sample, 2),
            "params": twice,
            "batched_gains": gains,
        }
    )


def _index_values(res, names: Sequence[str]) -> dict[str, np.ndarray]:
    from ..sim.metrics import index, limit_report

    out = {}
    limits = limit_report(res) if set(names) & set(LIMIT_INDICES) else {}
    for name in names:
        if name in LIMIT_INDICES:
            out[name] = np.asarray(limits[name], dtype=float).max(axis=-1)
        else:
            out[name] = np.asarray(index(res, name), dtype=float)  # revolute joints if mixed
    return out


def evaluate_chunk(chunk: _Chunk) -> dict[str, np.ndarray]:
    """Simulate one chunk as one batch; its rows of the result table (run-id order).

    Runs on a worker: everything it needs is in ``chunk`` (the robot is loaded once per
    process). An exception becomes failed rows carrying its text; a diverged run is flagged.

    Parameters
    ----------
    chunk : _Chunk
        One chunk of :func:`_chunks`.

    Returns
    -------
    dict of str to (B,) arrays
        The run-table columns, every index, ``diverged``, ``status`` and ``error``.
    """
    try:
        return _simulate_chunk(chunk)
    except Exception as exc:
        return _failed_rows(chunk, f"{type(exc).__name__}: {' '.join(str(exc).split())}")


def _simulate_chunk(chunk: _Chunk) -> dict[str, np.ndarray]:
    from ..control.controllers import AFSMC, make_controller
    from ..sim.simulate import simulate

    sim = _pad(chunk) if chunk.size == 1 else chunk
    with _CACHE_LOCK:
        # A worker may run chunks in several threads: each gets its own copy of the cached
        # model (a Pinocchio Data is scratch space, not shareable); copying costs ~0.1 ms.
        robot = cached_robot(sim.robot).copy()
        sc = cached_scenario(sim.robot, sim.scenario, sim.duration)
    n, B = robot.n, sim.size
    gains = dict(sim.gains)
    gains.update({g: np.repeat(v[:, None], n, axis=1) for g, v in sim.batched_gains.items()})
    ctrl = make_controller(sim.controller, robot, _reference(sc, sim), gains, dt=sim.dt)
    q0, v0 = sc.initial_state(n)
    # AFSMC's series carry the K_f its supervisor set (from the errors it measured).
    series_kf = chunk.keep_series and isinstance(ctrl, AFSMC)
    with warnings.catch_warnings():
        # Limit warnings would repeat per chunk; the limit indices carry that information.
        warnings.simplefilter("ignore", ArmfuzzyWarning)
        res = simulate(
            robot,
            ctrl,
            sc.duration,
            np.tile(q0, (B, 1)),
            np.tile(v0, (B, 1)),
            dt=sim.dt,
            disturbance=_disturbance_function(sc, sim, n),
            mass_scale=_mass_function(sc, sim, n),
            payload=sc.payload,
            realism=sc.realism,
            record=("e", "K_f") if series_kf else ("e",),
            on_diverge="freeze",
        )
        values = _index_values(res, sim.indices)
    diverged = np.asarray(res.diverged, dtype=bool)[: chunk.size]
    cols = chunk.columns()
    for name in chunk.indices:
        cols[name] = np.where(diverged, np.nan, values[name][: chunk.size])
    cols["diverged"] = diverged
    cols["status"] = np.where(diverged, "diverged", "ok").astype(object)
    cols["error"] = np.full(chunk.size, "", dtype=object)
    if chunk.keep_series:
        # Returned with the rows, written by the driver: a worker need not see OUT's folder.
        cols[_SERIES + "t"] = np.asarray(res.t, dtype=float)
        for name in SERIES:
            value = res.e if name == "e" else getattr(res, name)
            cols[_SERIES + name] = np.ascontiguousarray(value[:, : chunk.size], dtype=float)
        if series_kf:
            kf = res.signals["K_f"][:, : chunk.size]
            cols[_SERIES + "K_f"] = np.ascontiguousarray(kf, dtype=float)
    return cols


def _failed_rows(chunk: _Chunk, error: str) -> dict[str, np.ndarray]:
    cols = chunk.columns()
    for name in chunk.indices:
        cols[name] = np.full(chunk.size, np.nan)
    cols["diverged"] = np.zeros(chunk.size, dtype=bool)
    cols["status"] = np.full(chunk.size, "failed", dtype=object)
    cols["error"] = np.full(chunk.size, error, dtype=object)
    return cols


# ---------------------------------------------------------------------------------- output
#: The per-run time series of ``keep_series`` (each ``(T, B, n)`` in a chunk's file).
SERIES = ("q", "v", "tau", "e")
_SERIES = "series:"  # key prefix of the series in a chunk's returned columns


def series_dir(out: str | os.PathLike) -> Path:
    """The folder of a study's time series (``keep_series``): ``OUT.series`` next to ``out``.

    Parameters
    ----------
    out : str or path
        The study's output file.
    """
    return _beside(out, ".series")


def _series_file(series: Path, index: int) -> Path:
    return series / f"chunk-{index:06d}.npz"


def _write_series(series: Path, chunk: _Chunk, cols: dict[str, np.ndarray]) -> None:
    """Pop the series out of ``cols`` and write them to the chunk's file (tmp + rename)."""
    arrays = {k[len(_SERIES) :]: cols.pop(k) for k in list(cols) if k.startswith(_SERIES)}
    arrays["run_id"] = np.asarray(chunk.run_id, dtype=np.int64)
    if "t" not in arrays:  # a failed chunk: its error instead of samples
        arrays["error"] = np.asarray(str(cols["error"][0]))
    with atomic_output(_series_file(series, chunk.index)) as tmp, open(tmp, "wb") as f:
        # A file object: np.savez would append .npz to a name.
        np.savez(f, **arrays)  # type: ignore[arg-type]  # numpy stubs: allow_pickle


def _check_series(series: Path, study: Study, keep: bool, resuming: bool) -> bool:
    """Whether ``series`` holds this study's series to continue (checked before any work)."""
    if not series.exists():
        return False
    if not (keep and resuming):
        raise InputError(
            f"{series} exists (time series of an earlier --keep-series run of this output): "
            + (
                "resume with --keep-series to continue them, or remove the folder"
                if resuming
                else "remove the folder (or move it) first"
            )
        )
    try:
        old = json.loads((series / "study.json").read_text())
    except (OSError, ValueError):
        raise InputError(f"{series} has no readable study.json: not a study's series") from None
    if old.get("fingerprint") != study.fingerprint():
        raise InputError(
            f"--resume: the series in {series} are of a different study; remove the folder"
        )
    return True


def load_series(out: str | os.PathLike, run_id: int) -> dict[str, np.ndarray]:
    """One run's time series of a study run with ``keep_series=True``.

    Parameters
    ----------
    out : str or path
        The study's output file (its series are in ``OUT.series/``).
    run_id : int
        The run, as in the table's ``run_id`` column.

    Returns
    -------
    dict of str to array
        ``t (T,)`` s and ``q, v, tau, e`` as ``(T, n)``: rad, rad/s, N m, rad; for AFSMC
        also ``K_f (T, n)`` N m, the gain its supervisor set (not in series written before
        armfuzzy recorded it, which a resumed study may mix with new ones).

    Raises
    ------
    InputError
        No series folder or file for the run, a run id outside the study, a failed run.
    """
    series = series_dir(out)
    try:
        stamp = json.loads((series / "study.json").read_text())
    except (OSError, ValueError):
        raise InputError(
            f"{series} has no readable study.json: was the study run with --keep-series?"
        ) from None
    # The chunk layout does not depend on the scenario, which a study may have carried as a
    # value (recorded by its name only): a built-in stands in for it here.
    layout = {**stamp["study"], "scenario": "high-speed"}
    layout.pop("scenario_value", None)
    study = Study.from_dict(layout, source=str(series / "study.json"))
    if isinstance(run_id, bool) or not isinstance(run_id, int | np.integer):
        raise InputError(f"run_id must be an integer, got {run_id!r}")
    if not 0 <= run_id < study.n_runs:
        raise InputError(f"run_id {run_id} is not in the study (0 .. {study.n_runs - 1})")
    chunk = next(c for c in _chunks(study) if c.run_id[0] <= run_id <= c.run_id[-1])
    path = _series_file(series, chunk.index)
    try:
        with np.load(path) as f:
            data = {k: f[k] for k in f.files}
    except OSError as exc:
        raise InputError(
            f"no time series of run {run_id}: cannot read {path} ({exc.strerror or exc}); "
            "is the study unfinished?"
        ) from None
    j = int(np.flatnonzero(data["run_id"] == run_id)[0])
    if "error" in data:
        raise InputError(f"run {run_id} failed ({data['error']}): it has no time series")
    names = [*SERIES, *(["K_f"] if "K_f" in data else [])]
    return {"t": data["t"], **{name: data[name][:, j] for name in names}}


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise InputError(
            f"a sweep writes Parquet with pyarrow, which is not installed ({exc}); install it "
            f"with: {DASK_HINT}"
        ) from None
    return pa, pq


def _schema(study: Study):
    pa, _ = _pyarrow()
    fields = [
        pa.field("run_id", pa.int64()),
        pa.field("controller", pa.string()),
        pa.field("sample", pa.int64()),
        *(pa.field(p, pa.float64()) for p in PARAMETERS),
        *(pa.field(f"gain_{g}", pa.float64()) for g in study.gain_columns),
        *(pa.field(i, pa.float64()) for i in study.indices),
        pa.field("diverged", pa.bool_()),
        pa.field("status", pa.string()),
        pa.field("error", pa.string()),
    ]
    meta = {
        "armfuzzy.study": json.dumps(study.to_dict(), sort_keys=True),
        "armfuzzy.fingerprint": study.fingerprint(),
    }
    return pa.schema(fields, metadata=meta)


def parts_dir(out: str | os.PathLike) -> Path:
    """The folder of a study's part files: ``OUT.parts`` next to ``out``.

    Parameters
    ----------
    out : str or path
        The study's output file.
    """
    return _beside(out, ".parts")


def _beside(out: str | os.PathLike, suffix: str) -> Path:
    p = Path(out)
    return p.with_name(p.name + suffix)


def _part(parts: Path, index: int) -> Path:
    return parts / f"chunk-{index:06d}.parquet"


def _write_part(parts: Path, index: int, cols: dict[str, np.ndarray], schema) -> None:
    pa, pq = _pyarrow()
    table = pa.Table.from_pydict({f.name: cols[f.name] for f in schema}, schema=schema)
    with atomic_output(_part(parts, index)) as tmp:
        # Page checksums: a part damaged on disk is found on resume, not joined as numbers.
        pq.write_table(table, tmp, write_page_checksum=True)


def _finished_parts(parts: Path, study: Study) -> set[int]:
    """Chunks whose part file is complete (the right number of rows) and intact (every page's
    checksum verified); a damaged part is named in a warning and its chunk run again."""
    _, pq = _pyarrow()
    sizes = {c.index: c.size for c in _chunks(study)}
    done = set()
    for path in sorted(parts.glob("chunk-*.parquet")):
        try:
            index = int(path.stem.split("-")[1])
        except (ValueError, IndexError):
            continue
        try:
            rows = pq.read_table(path, page_checksum_verification=True).num_rows
        except (OSError, ValueError) as exc:  # ValueError: pyarrow's ArrowInvalid
            warnings.warn(
                f"part file {path} is damaged ({' '.join(str(exc).split())[:200]}): "
                f"its chunk is run again",
                ArmfuzzyWarning,
                stacklevel=2,
            )
            continue
        if sizes.get(index) == rows:
            done.add(index)
    return done


def _check_parts(parts: Path, study: Study, resume: bool) -> set[int] | None:
    """The finished chunks of an earlier run to resume, or None for a fresh study (checked
    before any work; nothing is created)."""
    if not parts.exists():
        return None
    if not resume:
        raise InputError(
            f"{parts} exists (parts of an earlier, unfinished run of a study): pass --resume "
            "to continue it, or remove the folder"
        )
    if not parts.is_dir():
        raise InputError(f"{parts} exists and is not a folder")
    try:
        old = json.loads((parts / "study.json").read_text())
    except (OSError, ValueError):
        raise InputError(f"{parts} has no readable study.json: not a study's parts") from None
    if old.get("fingerprint") != study.fingerprint():
        raise InputError(
            f"--resume: the parts in {parts} are of a different study (the spec changed); "
            "remove the folder to start afresh"
        )
    return _finished_parts(parts, study)


def _create_parts(parts: Path, study: Study) -> None:
    parts.mkdir()
    stamp = {"fingerprint": study.fingerprint(), "study": study.to_dict()}
    write_text_atomic(parts / "study.json", json.dumps(stamp, indent=2, sort_keys=True) + "\n")


def _assemble(parts: Path, out: Path, study: Study, n_chunks: int) -> tuple[int, int]:
    """Join the parts in chunk (= run-id) order into ``out``, streaming; ``(diverged,
    failed)`` counts."""
    pa, pq = _pyarrow()
    schema = _schema(study)
    diverged = failed = 0
    with atomic_output(out) as tmp, pq.ParquetWriter(tmp, schema) as writer:
        for index in range(n_chunks):
            try:
                table = pq.read_table(
                    _part(parts, index), schema=schema, page_checksum_verification=True
                )
            except (OSError, ValueError) as exc:  # ValueError: pyarrow's ArrowInvalid
                raise InputError(
                    f"part file {_part(parts, index)} cannot be read ({' '.join(str(exc).split())}"
                    "): remove it and run with --resume again to recompute its chunk"
                ) from None
            diverged += int(pa.compute.sum(table["diverged"]).as_py() or 0)
            failed += int(pa.compute.sum(pa.compute.equal(table["status"], "failed")).as_py())
            writer.write_table(table)
    shutil.rmtree(parts)
    return diverged, failed


# ----------------------------------------------------------------------------------- driver
@dataclass(frozen=True)
class SweepSummary:
    """What :func:`run_study` did.

    Attributes
    ----------
    out : Path
    n_runs, n_diverged, n_failed : int
    chunks_run, chunks_skipped : int
        Chunks simulated now, and finished parts found by ``resume``.
    runs_run : int
        Runs simulated now (not resumed).
    wall_time : float s
    executor : str
    series : Path or None
        The folder of time series (``keep_series``).
    finished_before : bool
        ``resume`` found ``out`` already holding the whole study: nothing was run.
    """

    out: Path
    n_runs: int
    n_diverged: int
    n_failed: int
    chunks_run: int
    chunks_skipped: int
    runs_run: int
    wall_time: float
    executor: str
    series: Path | None = None
    finished_before: bool = False

    @property
    def runs_per_second(self) -> float:
        """Runs simulated now per second of wall time."""
        return self.runs_run / self.wall_time if self.wall_time > 0 else math.inf

    def line(self) -> str:
        """The one-line summary the CLI prints."""
        if self.finished_before:
            return (
                f"{self.out} already holds the finished study ({self.n_runs} runs, "
                f"{self.n_diverged} diverged, {self.n_failed} failed): nothing to resume"
            )
        resumed = f", {self.chunks_skipped} chunks resumed" if self.chunks_skipped else ""
        return (
            f"{self.n_runs} runs ({self.n_diverged} diverged, {self.n_failed} failed{resumed}) "
            f"in {self.wall_time:.1f} s, {self.runs_per_second:.1f} runs/s on {self.executor}; "
            f"wrote {self.out}" + (f" and {self.series}/" if self.series else "")
        )


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_study`: the finished chunks are saved; ``resume=True`` goes on.

    Attributes
    ----------
    parts : Path
        The folder of saved parts.
    done, total : int
        Chunks saved, and in the study.
    """

    def __init__(self, parts: Path, done: int, total: int):
        self.parts, self.done, self.total = parts, done, total
        super().__init__(
            f"study interrupted: {done} of {total} chunks saved in {parts}; rerun with --resume"
        )


def run_study(
    study: Study,
    out: str | os.PathLike,
    *,
    executor: Executor | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    keep_series: bool = False,
    progress: bool = False,
    callback: Callable[[int, int, int], None] | None = None,
    timeout: float = 10.0,
) -> SweepSummary:
    """Run every chunk of ``study`` and write the result table to ``out`` (Parquet).

    Every check (the output path, the parts folder, the spec against the robot and scenario,
    the scheduler) happens before the first simulation.

    Parameters
    ----------
    study : Study
    out : str or path
        The Parquet file to write (its folder must exist); parts go to ``OUT.parts/``.
    executor : executor, optional
        An executor of :mod:`armfuzzy.studies.executors` to use (not closed here); else one is made
        from ``workers`` / ``scheduler`` (in-process for neither) and closed at the end.
    workers : int, optional
        Start a Dask ``LocalCluster`` of this many worker processes.
    scheduler : str, optional
        Address ``tcp://HOST:PORT`` of a running Dask scheduler.
    resume : bool
        Continue a study whose parts folder exists, skipping its finished chunks.
    keep_series : bool
        Also write each chunk's time series to ``OUT.series/`` (see :func:`load_series`).
    progress : bool
        A tqdm bar on stderr (runs done, rate, ETA).
    callback : callable, optional
        ``(chunk_index, runs_done, runs_total)`` after each chunk's part is written.
    timeout : float s
        How long to try to reach ``scheduler``.

    Returns
    -------
    SweepSummary

    Raises
    ------
    InputError
        Before any simulation: an unwritable ``out``, leftover parts without ``resume``, parts
        of another study, an ``OUT.series`` folder not resumed with ``keep_series``, a spec
        the robot or scenario cannot run, an unreachable scheduler, missing dask or pyarrow,
        another process writing the same ``out`` (its lock ``.OUT.lock``, beside ``out``).
    SweepInterrupted
        On Ctrl-C; the parts written so far are kept.
    """
    if not isinstance(study, Study):
        raise InputError(f"run_study needs a Study, got {type(study).__name__}")
    if executor is not None and not callable(getattr(executor, "map_unordered", None)):
        raise InputError(
            f"executor must be one of armfuzzy.studies.executors (map_unordered), got "
            f"{type(executor).__name__}"
        )
    timeout = positive_float(timeout, "timeout", "s")
    out_path = check_output_file(out, "--out")  # type: ignore[arg-type]  # checked there
    _pyarrow()
    study.check()
    with output_lock(lock_beside(out_path), f"--out {out_path}"):
        return _run_locked(
            study,
            out_path,
            executor,
            workers,
            scheduler,
            resume,
            keep_series,
            progress,
            callback,
            timeout,
        )


def _finished_study(out: Path, study: Study, keep_series: bool) -> SweepSummary | None:
    """The summary of ``out`` when it already holds the whole of ``study`` (a resume of a
    finished study has nothing to do), else None."""
    _, pq = _pyarrow()
    if not out.is_file() or (keep_series and not series_dir(out).is_dir()):
        return None
    try:
        meta = pq.read_metadata(out)
        table = pq.read_table(out, columns=["diverged", "status"])
    except (OSError, ValueError):
        return None
    stamp = (meta.metadata or {}).get(b"armfuzzy.fingerprint", b"").decode()
    if stamp != study.fingerprint() or meta.num_rows != study.n_runs:
        return None
    diverged = sum(bool(x) for x in table["diverged"].to_pylist())
    failed = sum(x == "failed" for x in table["status"].to_pylist())
    n = _n_chunks(study)
    series = series_dir(out) if keep_series else None
    return SweepSummary(out, study.n_runs, diverged, failed, 0, n, 0, 0.0, "none", series, True)


def _run_locked(
    study: Study,
    out_path: Path,
    executor: Executor | None,
    workers: int | None,
    scheduler: str | None,
    resume: bool,
    keep_series: bool,
    progress: bool,
    callback: Callable[[int, int, int], None] | None,
    timeout: float,
) -> SweepSummary:
    parts = parts_dir(out_path)
    if resume and not parts.exists():
        finished = _finished_study(out_path, study, keep_series)
        if finished is not None:
            return finished
    earlier = _check_parts(parts, study, resume)
    done = set() if earlier is None else earlier
    series = series_dir(out_path)
    series_exist = _check_series(series, study, keep_series, earlier is not None)
    if keep_series:
        # A finished part without its series file is run again (series are written first,
        # so this is a study begun without keep_series, or a file removed since).
        done = {i for i in done if series_exist and _series_file(series, i).is_file()}
    start = time.perf_counter()
    n_chunks = _n_chunks(study)
    n_runs = study.n_runs
    todo = set(range(n_chunks)) - done
    own = executor is None
    ex = make_executor(workers, scheduler, timeout=timeout) if own else executor
    assert ex is not None
    try:
        if earlier is None:
            _create_parts(parts, study)
        if keep_series and not series_exist:
            _create_parts(series, study)
    except BaseException:
        if own:
            ex.close()
        raise
    schema = _schema(study)
    bar = None
    runs_done = n_runs - sum(c.size for c in _chunks(study, todo)) if done else 0
    runs_resumed = runs_done
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_runs, initial=runs_done, unit="run", desc=f"sweep {out_path.name}")
    chunks_run = 0
    in_flight: dict[int, _Chunk] = {}

    def tasks() -> Iterator[_Chunk]:
        for i, c in enumerate(_chunks(study, todo, keep_series)):
            in_flight[i] = c
            yield c

    try:
        for i, value in ex.map_unordered(evaluate_chunk, tasks()):
            chunk = in_flight.pop(i)
            if isinstance(value, BaseException):
                # The task itself failed (its worker died too often, or it could not be sent):
                # record the chunk as failed rather than lose it.
                text = " ".join(str(value).split())
                value = _failed_rows(chunk, f"{type(value).__name__}: {text}")
            if keep_series:
                _write_series(series, chunk, value)
            _write_part(parts, chunk.index, value, schema)
            done.add(chunk.index)
            chunks_run += 1
            runs_done += chunk.size
            if bar is not None:
                bar.update(chunk.size)
            if callback is not None:
                callback(chunk.index, runs_done, n_runs)
    except KeyboardInterrupt:
        raise SweepInterrupted(parts, len(done), n_chunks) from None
    finally:
        if bar is not None:
            bar.close()
        if own:
            ex.close()
    diverged, failed = _assemble(parts, out_path, study, n_chunks)
    return SweepSummary(
        out_path,
        n_runs,
        diverged,
        failed,
        chunks_run,
        n_chunks - len(todo),
        runs_done - runs_resumed,
        time.perf_counter() - start,
        ex.name,
        series if keep_series else None,
    )
