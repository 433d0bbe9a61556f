"""The robustness campaign: every controller over families of references, disturbances,
payloads, model errors and initial offsets, as one tidy table.

:func:`run_campaign` runs each family as one :class:`~armfuzzy.studies.sweep.Study` of the sweep
engine
(its grid, chunking into batched simulations and executors, in-process or Dask), then joins the
studies into one table: a row per run, every varied parameter and every index.

=================== =========================================================================
family              what varies (on the robot's high-speed reference unless said)
=================== =========================================================================
disturbance-payload Disturbance I x ``disturbance_scale`` (0 ... 100) and a constant plant mass
                    scale ``payload_scale`` (1 ... 10) for the whole run: the heat maps
mass-change         plant masses x ``payload_scale`` for T/3 <= t < 2T/3 (the thesis's payload
                    scenario at x1.5 on the thesis arm), then nominal again: ``recovery_time``
model-error         Disturbance I with the plant's masses and inertias x ``model_error`` drawn
                    uniformly in [0.5, 1.5], one scale for every link (seeded; the controller's
                    model stays nominal)
sinusoid            the reference ``q_d(0) + a (q_d(s t) - q_d(0))``: on the high-speed
                    reference, a sinusoid of amplitude ``a`` rad and frequency ``s / 2`` Hz
rest-to-rest        the minimum-jerk rest-to-rest moves, excursion x ``reference_amplitude``
step                Disturbance II (a step on every joint, 2-4 s of 6 s on the thesis arm)
                    x ``disturbance_scale``
impulse             ``campaign/impulse``: 10x Disturbance I's peak for 10 ms at T/3
sine-disturbance    ``campaign/sine-disturbance``: Disturbance I's peak x sin(2 pi 2 Hz t)
tool-mass           ``campaign/tool-mass/KG``: a point mass at the tool frame for T/3 ... 2T/3
initial-offset      ``campaign/initial-offset/RAD``: q(0) = q_d(0) + RAD on every joint
=================== =========================================================================

Besides the sweep's parameters (1 where a family does not vary one), each row names its
``family``, ``scenario``, ``disturbance`` (the waveform ``disturbance_scale`` multiplies:
``disturbance-1``, ``step``, ``impulse``, ``sine``, or ``none`` with the scale 0), ``tool_mass``
[kg], ``initial_offset`` [rad] and ``sensor_noise``. ``payload_scale`` is a whole-run plant mass
scale in disturbance-payload and the in-window one in mass-change.

Indices: ITAE, RMSE, peak error, settling time, chattering (the sweep's), the saturation
fraction (samples with a commanded torque above the effort limit, worst joint), ``diverged``,
and, computed here from each chunk's time series, ``recovery_time`` (s after the payload left
until the error stays within its band, :func:`recovery_time`) and, for AFSMC, the supervisor's
gain ``K_f`` (``kf_min_seen``, ``kf_max_seen`` N m, ``kf_range_used``: the fraction of
``[kf_min, kf_max]`` it swept).

Sensor noise is an axis over families: every family runs noise-free (``sensor_noise`` 0, the
ideal runs above), and each of a budget's non-zero ``noise`` levels repeats its
``noise_families`` with measurement noise (:func:`noise_realism`): level L is Gaussian noise of L
times the ``realistic`` scenario's on the measured position (one encoder count, std) and L times
the velocity noise its estimator (backward difference + 200 Hz low-pass) makes of that one count
(0.043 rad/s on a 2^17-count encoder at dt = 1 ms), on a velocity measured directly (no filter,
delay, friction or actuator: only the noise changes). Such a run's scenario is
``campaign/noise/L/SEED/BASE`` (BASE any scenario of the table), so a Dask worker rebuilds it
from the name. SEED comes from the campaign seed and the family and BASE (:func:`noise_seed`):
reproducible, the same noise for every controller and condition of a study (paired
comparisons), and the same standard-normal draws scaled at every level. The K_f columns come
from the K_f the supervisor set, recorded with each AFSMC run's series: under noise, from the
measured errors it saw.
"""

from __future__ import annotations

import hashlib
import math
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..control.controllers import AFSMC

from ..core.errors import InputError
from ..core.files import atomic_output, check_output_dir, dumps, loads_strict, write_text_atomic
from ..core.locks import FOLDER_LOCK, output_lock
from ..sim import waveforms as wf
from .adaptation import THESIS_GAIN_RANGE
from .campaign_table import (
    CAMPAIGN_CONTROLLERS,
    COLUMNS,
    DISTURBANCES,
    FAMILIES,
    PARAMETER_COLUMNS,
    SERIES_INDICES,
    SWEEP_INDICES,
    paired_ratio,
)
from .variants import (
    PREFIX,
    noise_seed,
    noisy_name,
    parse_variant,
    variant_scenario,
)

MODEL_ERROR_RANGE = (0.5, 1.5)
#: Error band of :func:`recovery_time`: at least this [rad], else twice the error before the change.
RECOVERY_FLOOR = 1e-3
RECOVERY_FACTOR = 2.0


# ------------------------------------------------------------------------------------ budgets
@dataclass(frozen=True)
class Budget:
    """The values of every family's axes, and the adaptation study's.

    Parameters
    ----------
    name : str
    duration : float s, optional
        Run length of every scenario (None: each scenario's own).
    disturbance_scales, payload_scales : sequence of float
        The heat-map grid (x Disturbance I, x plant masses).
    mass_change_scales : sequence of float
        Plant masses in the payload window.
    model_error_samples : int
        Seeded draws of the model error in :data:`MODEL_ERROR_RANGE`.
    amplitudes, speeds : sequence of float
        Sinusoid reference amplitudes (x the high-speed swing) and speeds (x its frequency).
    rest_amplitudes : sequence of float
        Rest-to-rest excursions.
    shock_scales : sequence of float
        Scales of the step, impulse and sinusoidal disturbances.
    tool_masses : sequence of float kg
    offsets : sequence of float rad
    noise : sequence of float
        Sensor-noise levels (x the realistic scenario's, :func:`noise_realism`), each >= 0 and
        once; 0 (the ideal runs of every family) is always run.
    noise_families : sequence of str
        The families run again at each non-zero level.
    chunk_size : int
        Runs per batched simulation.
    adaptation : mapping
        Keyword arguments of :class:`armfuzzy.studies.adaptation.AdaptationBudget`.
    """

    name: str
    duration: float | None
    disturbance_scales: Sequence[float]
    payload_scales: Sequence[float]
    mass_change_scales: Sequence[float]
    model_error_samples: int
    amplitudes: Sequence[float]
    speeds: Sequence[float]
    rest_amplitudes: Sequence[float]
    shock_scales: Sequence[float]
    tool_masses: Sequence[float]
    offsets: Sequence[float]
    noise: Sequence[float] = (0.0,)
    noise_families: Sequence[str] = ()
    chunk_size: int = 64
    adaptation: Mapping[str, Any] = field(default_factory=dict)


BUDGETS: dict[str, Budget] = {
    "tiny": Budget(
        "tiny",
        duration=1.0,
        disturbance_scales=(0.0, 10.0),
        payload_scales=(1.0, 5.0),
        mass_change_scales=(5.0,),
        model_error_samples=2,
        amplitudes=(1.0,),
        speeds=(2.0,),
        rest_amplitudes=(1.0,),
        shock_scales=(10.0,),
        tool_masses=(10.0,),
        offsets=(0.2,),
        noise=(0.0, 10.0),
        noise_families=("sinusoid",),
        adaptation={
            "duration": 1.0,
            "factors": (1.0,),
            "presets": ("amer2011",),
            "gain_ranges": (THESIS_GAIN_RANGE,),
            "disturbance_scales": (1.0, 100.0),
            "mass_scales": (5.0,),
            "pso_particles": 3,
            "pso_iters": 2,
            "fixed_gains": 3,
        },
    ),
    "small": Budget(
        "small",
        duration=None,
        disturbance_scales=(0.0, 1.0, 3.0, 10.0, 30.0, 100.0),
        payload_scales=(1.0, 1.5, 2.0, 5.0, 10.0),
        mass_change_scales=(1.5, 3.0, 5.0, 10.0),
        model_error_samples=12,
        amplitudes=(0.5, 1.0),
        speeds=(0.5, 1.0, 2.0),
        rest_amplitudes=(1.0,),
        shock_scales=(1.0, 10.0, 100.0),
        tool_masses=(2.0, 10.0, 30.0),
        offsets=(0.1, 0.5, 1.0),
        noise=(0.0, 1.0, 10.0),
        noise_families=("sinusoid", "rest-to-rest", "step", "impulse"),
        adaptation={
            "factors": (0.5, 1.0, 3.0),
            "presets": ("amer2011", "symmetric"),
            "gain_ranges": (THESIS_GAIN_RANGE, (1000.0, 15000.0)),
            "disturbance_scales": (1.0, 10.0, 100.0),
            "mass_scales": (1.5, 5.0, 10.0),
            "pso_particles": 6,
            "pso_iters": 4,
        },
    ),
    "full": Budget(
        "full",
        duration=None,
        disturbance_scales=(0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0),
        payload_scales=(1.0, 1.5, 2.0, 3.0, 5.0, 7.5, 10.0),
        mass_change_scales=(1.25, 1.5, 2.0, 3.0, 5.0, 7.5, 10.0),
        model_error_samples=32,
        amplitudes=(0.25, 0.5, 1.0, 1.5),
        speeds=(0.25, 0.5, 1.0, 1.5, 2.0),
        rest_amplitudes=(0.5, 1.0),
        shock_scales=(0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0),
        tool_masses=(1.0, 2.0, 5.0, 10.0, 20.0, 50.0),
        offsets=(0.05, 0.1, 0.2, 0.5, 1.0, 1.5),
        noise=(0.0, 1.0, 3.0, 10.0),
        noise_families=FAMILIES,
        adaptation={
            "factors": (0.2, 0.5, 1.0, 2.0, 5.0),
            "presets": ("amer2011", "symmetric"),
            "gain_ranges": (THESIS_GAIN_RANGE, (2000.0, 10000.0), (1000.0, 15000.0)),
            "disturbance_scales": (0.0, 1.0, 10.0, 30.0, 100.0),
            "mass_scales": (1.5, 3.0, 5.0, 10.0),
            "pso_particles": 10,
            "pso_iters": 10,
        },
    ),
}


@dataclass(frozen=True)
class _Plan:
    """One study of the campaign and the condition columns its rows get."""

    family: str
    study: Any  # armfuzzy.studies.sweep.Study
    tool_mass: float = 0.0
    initial_offset: float = 0.0
    noise: float = 0.0


def _plans(
    robot: str, budget: Budget, seed: int, controllers: Sequence[str], families: Sequence[str]
) -> list[_Plan]:
    from .sweep import Study, cached_robot

    def study(scenario: str, **kw) -> Any:
        # A variant travels to the workers as a Scenario value, never as its name parsed back.
        value = (
            variant_scenario(scenario, cached_robot(robot), budget.duration)
            if scenario.startswith(PREFIX)
            else scenario
        )
        return Study(
            controllers=tuple(controllers),
            robot=robot,
            scenario=value,
            seed=seed,
            indices=SWEEP_INDICES,
            duration=budget.duration,
            chunk_size=budget.chunk_size,
            **kw,
        )

    plans: list[_Plan] = []
    # The noise level is the outer loop: the noise-free block of every family comes first, as
    # before the axis existed, then a block per level.
    for noise in _levels(budget):
        fams = [f for f in families if noise == 0 or f in budget.noise_families]
        for family in fams:

            def on(scenario: str, family: str = family, noise: float = noise) -> str:
                return noisy_name(noise, noise_seed(seed, family, scenario), scenario)

            if family == "disturbance-payload":
                grid = {
                    "disturbance_scale": list(budget.disturbance_scales),
                    "payload_scale": list(budget.payload_scales),
                }
                plans.append(_Plan(family, study(on("disturbance-1"), grid=grid), noise=noise))
            elif family == "mass-change":
                grid = {"payload_scale": list(budget.mass_change_scales)}
                s = study(on(PREFIX + "mass-change"), grid=grid)
                plans.append(_Plan(family, s, noise=noise))
            elif family == "model-error":
                s = study(
                    on("disturbance-1"),
                    random={"model_error": list(MODEL_ERROR_RANGE)},
                    samples=budget.model_error_samples,
                )
                plans.append(_Plan(family, s, noise=noise))
            elif family == "sinusoid":
                grid = {
                    "reference_amplitude": list(budget.amplitudes),
                    "reference_speed": list(budget.speeds),
                }
                plans.append(_Plan(family, study(on("high-speed"), grid=grid), noise=noise))
            elif family == "rest-to-rest":
                grid = {"reference_amplitude": list(budget.rest_amplitudes)}
                plans.append(_Plan(family, study(on("rest-to-rest"), grid=grid), noise=noise))
            elif family in ("step", "impulse", "sine-disturbance"):
                name = "disturbance-2" if family == "step" else PREFIX + family
                grid = {"disturbance_scale": list(budget.shock_scales)}
                plans.append(_Plan(family, study(on(name), grid=grid), noise=noise))
            elif family == "tool-mass":
                for kg in budget.tool_masses:
                    s = study(on(f"{PREFIX}tool-mass/{kg:g}"))
                    plans.append(_Plan(family, s, tool_mass=float(kg), noise=noise))
            elif family == "initial-offset":
                for rad in budget.offsets:
                    s = study(on(f"{PREFIX}initial-offset/{rad:g}"))
                    plans.append(_Plan(family, s, initial_offset=float(rad), noise=noise))
    return plans


def _levels(budget: Budget) -> tuple[float, ...]:
    """0 first, then the budget's other noise levels in its order."""
    return (0.0, *(float(x) for x in budget.noise if float(x) != 0))


def _check_noise(b: Budget) -> None:
    levels = b.noise
    if isinstance(levels, str) or not isinstance(levels, Sequence):
        raise InputError(f"budget {b.name}: noise must be a list of levels, got {levels!r}")
    for x in levels:
        ok = isinstance(x, int | float | np.integer | np.floating) and not isinstance(x, bool)
        if not ok or not math.isfinite(float(x)) or float(x) < 0:
            raise InputError(
                f"budget {b.name}: sensor noise level {x!r} must be a finite number >= 0 "
                "(x the realistic scenario's noise)"
            )
    if len({float(x) for x in levels}) != len(levels):
        raise InputError(f"budget {b.name}: sensor noise levels {list(levels)} repeat a level")
    fams = b.noise_families
    if isinstance(fams, str) or not isinstance(fams, Sequence):
        raise InputError(f"budget {b.name}: noise_families must be a list, got {fams!r}")
    for fam in fams:
        if fam not in FAMILIES:
            raise InputError(
                f"budget {b.name}: unknown noise family {fam!r}; valid: {', '.join(FAMILIES)}"
            )


_AXES = (
    "disturbance_scales",
    "payload_scales",
    "mass_change_scales",
    "amplitudes",
    "speeds",
    "rest_amplitudes",
    "shock_scales",
    "tool_masses",
    "offsets",
    "noise",
)


def _budget(budget: str | Budget) -> Budget:
    if isinstance(budget, Budget):
        empty = [axis for axis in _AXES if len(getattr(budget, axis)) == 0]
        if empty:
            raise InputError(f"Budget {budget.name!r}: empty axis {', '.join(empty)}")
        if budget.model_error_samples < 1:
            raise InputError(
                f"Budget {budget.name!r}: model_error_samples must be >= 1, "
                f"got {budget.model_error_samples}"
            )
        _check_noise(budget)
        return budget
    if not isinstance(budget, str) or budget not in BUDGETS:
        raise InputError(f"unknown budget {budget!r}; valid: {', '.join(BUDGETS)}")
    return BUDGETS[budget]


def n_runs(
    budget: str | Budget = "small",
    *,
    controllers: Sequence[str] = CAMPAIGN_CONTROLLERS,
    families: Sequence[str] = FAMILIES,
) -> int:
    """How many runs a campaign of ``budget`` has (without running it).

    Parameters
    ----------
    budget : {"tiny", "small", "full"} or Budget
    controllers : sequence of str
    families : sequence of str
        A subset of :data:`FAMILIES`.
    """
    # Counted from the campaign's own studies (the robot does not change the counts).
    plans = _plans("thesis", _budget(budget), 0, controllers, families)
    return sum(plan.study.n_runs for plan in plans)


# ----------------------------------------------------------------------- series indices
def recovery_time(t: np.ndarray, e: np.ndarray, start: float, stop: float) -> np.ndarray:
    """Seconds after a payload leaves (``stop``) until the error stays within its band.

    The band is ``max(RECOVERY_FLOOR, RECOVERY_FACTOR x peak |e|)`` over the second before the
    payload came (``start``): back to what the loop did before, or 1 mrad. 0 if the error never
    leaves the band after ``stop``; ``inf`` if it is still outside at the end.

    Parameters
    ----------
    t : (T,) s
    e : (T, B, n) rad
        Tracking errors; joints combined by their largest |e|.
    start, stop : float s
        The payload window.

    Returns
    -------
    (B,) s
    """
    err = np.abs(e).max(axis=-1)
    before = (t >= start - 1.0) & (t < start)
    if not before.any():
        before = t < start
    level = err[before].max(axis=0) if before.any() else np.zeros(err.shape[1])
    band = np.maximum(RECOVERY_FLOOR, RECOVERY_FACTOR * level)
    after = t >= stop
    if not after.any():
        return np.full(err.shape[1], np.nan)
    ta, outside = t[after], err[after] > band
    last = outside.shape[0] - 1 - np.argmax(outside[::-1], axis=0)
    out = np.where(outside.any(axis=0), ta[np.minimum(last + 1, ta.size - 1)] - stop, 0.0)
    return np.where(outside[-1], np.inf, out)


def _window(sc) -> tuple[float, float] | None:

    if sc.payload is not None:
        return sc.payload.start, sc.payload.stop
    if isinstance(sc.mass_scale, wf.Waveform):
        return sc.mass_scale.window_bounds()
    return None


def supervisor_gains(ctrl, e: np.ndarray, edot: np.ndarray) -> np.ndarray:
    """K_f [N m] of an AFSMC controller for errors ``e`` [rad] and ``edot`` [rad/s] ``(..., n)``:
    exactly what its switching law computes from them each tick.

    Parameters
    ----------
    ctrl : armfuzzy.control.controllers.AFSMC
    e, edot : (..., n)
    """
    n = e.shape[-1]
    kf = np.asarray(ctrl.supervisor(e.reshape(-1, n), edot.reshape(-1, n)), dtype=float)
    span = getattr(ctrl, "_kf_span", None)
    if span is not None:  # a per-joint range: the unit-range system mapped per joint
        kf = ctrl.kf_min + span * kf
    return kf.reshape(e.shape)


def _series_columns(plan: _Plan, table, series: Path, robot) -> dict[str, np.ndarray]:
    """``recovery_time`` and the K_f columns of one study's rows, from its chunk files."""
    from ..control.controllers import make_controller
    from .sweep import ScaledReference, cached_scenario

    study = plan.study
    n_rows = len(table)
    cols = {k: np.full(n_rows, np.nan) for k in SERIES_INDICES}
    sc = cached_scenario(study.robot, study.scenario, study.duration)
    window = _window(sc)
    row_of = {int(r): i for i, r in enumerate(table["run_id"].to_numpy())}
    for path in sorted(series.glob("chunk-*.npz")):
        with np.load(path) as f:
            if "t" not in f.files:
                continue  # a failed chunk: its rows carry the error
            ids = f["run_id"]
            t, e = f["t"], f["e"]
            # AFSMC's chunks record the K_f its supervisor set (the campaign's series are
            # always fresh: it never resumes a study).
            kf = f["K_f"] if "K_f" in f.files else None
        rows = np.array([row_of[int(r)] for r in ids])
        if window is not None:
            units = np.array(cached_robot_units(study.robot))
            if len(set(units)) > 1:  # the revolute joints' errors: no max across units
                e = e[..., units == "rad"]
            cols["recovery_time"][rows] = recovery_time(t, e, *window)
        if kf is None:
            continue
        # The range it swept is read against the controller's own (sized along the run's
        # reference on another arm).
        a = float(table["reference_amplitude"].to_numpy()[rows[0]])
        s = float(table["reference_speed"].to_numpy()[rows[0]])
        ref = sc.reference if (a, s) == (1.0, 1.0) else ScaledReference(sc.reference, a, s)
        ctrl = cast(
            "AFSMC", make_controller("afsmc", robot, ref, dict(study.gains.get("afsmc", {})))
        )
        lo, hi = ctrl.kf_min, ctrl.kf_max
        cols["kf_min_seen"][rows] = kf.min(axis=(0, 2))
        cols["kf_max_seen"][rows] = kf.max(axis=(0, 2))
        # Fraction of the range swept, on the joint that swept most of its own.
        cols["kf_range_used"][rows] = ((kf.max(axis=0) - kf.min(axis=0)) / (hi - lo)).max(axis=-1)
    bad = table["diverged"].to_numpy() | (table["status"].to_numpy() == "failed")
    for k in SERIES_INDICES:
        cols[k][bad] = np.nan
    return cols


# ----------------------------------------------------------------------------- the campaign
@dataclass
class Campaign:
    """A finished campaign (:func:`run_campaign`).

    Attributes
    ----------
    table : pandas.DataFrame
        A row per run, columns :data:`COLUMNS`.
    robot, budget : str
    seed : int
    wall_time : float s
        Of the campaign's runs (the adaptation study's are in ``adaptation.wall_time``).
    executor : str
    adaptation : armfuzzy.studies.adaptation.AdaptationStudy or None
    written : dict of str to Path, optional
        What :func:`run_campaign` wrote into its ``out`` folder, by name.
    """

    table: Any
    robot: str
    budget: str
    seed: int
    wall_time: float
    executor: str
    adaptation: Any = None
    written: dict[str, Path] | None = None

    def summary_markdown(self) -> str:
        """The Markdown summary; every number in it computed from :attr:`table` (and the
        adaptation study's tables)."""
        from .adaptation import summary_section

        return _summary(self) + ("\n" + summary_section(self) if self.adaptation else "")

    def write(self, out_dir: str | Path) -> dict[str, Path]:
        """Write ``campaign.parquet``, the heat maps (``heatmap_itae.png``,
        ``heatmap_peak_error.png``, AFSMC's ``heatmap_kf.png``) and ``summary.md`` (and the
        adaptation study's ``adaptation.parquet``, ``pso.parquet``) into ``out_dir`` (created).

        Parameters
        ----------
        out_dir : str or path

        Returns
        -------
        dict of str to Path
            What was written, by name.
        """
        out = check_output_dir(out_dir, "--out")
        out.mkdir(parents=True, exist_ok=True)
        written = {"campaign.parquet": out / "campaign.parquet"}
        with atomic_output(written["campaign.parquet"]) as tmp:
            self.table.to_parquet(tmp, index=False)
        written.update(heat_maps(self.table, out))
        written.update(kf_heat_map(self.table, out))
        if self.adaptation is not None:
            written.update(self.adaptation.write(out))
        written["summary.md"] = write_text_atomic(out / "summary.md", self.summary_markdown())
        return written


def run_campaign(
    robot: str = "thesis",
    budget: str | Budget = "small",
    seed: int = 0,
    *,
    executor=None,
    workers: int | None = None,
    progress: bool | Callable[[str], None] = False,
    controllers: Sequence[str] = CAMPAIGN_CONTROLLERS,
    families: Sequence[str] = FAMILIES,
    adaptation: bool = True,
    out: str | Path | None = None,
    resume: bool = False,
) -> Campaign:
    """Run the robustness campaign (see the module docstring) and its adaptation study.

    With ``out``, each finished study is written into ``OUT/studies/`` as it completes, Ctrl-C
    keeps them (:class:`CampaignInterrupted`), ``resume=True`` runs only the rest (the final
    tables equal an uninterrupted run's byte for byte), and the outputs of :meth:`Campaign.write`
    go into ``out``; one process at a time writes a folder (a lock, ``OUT/.armfuzzy.lock``).

    Parameters
    ----------
    robot : str
        A robot name (:func:`armfuzzy.robot.robots.names`) or a URDF path.
    budget : {"tiny", "small", "full"} or Budget
        ``tiny`` for tests (short runs, a value or two per axis), ``small`` a few minutes,
        ``full`` the study to cite (:func:`n_runs` counts each).
    seed : int
        Of the model-error draws (the same draws for every controller) and the PSO.
    executor : executor, optional
        An executor of :mod:`armfuzzy.studies.executors` (not closed here); else one from
        ``workers``.
    workers : int, optional
        A Dask ``LocalCluster`` of this many processes (default: in-process).
    progress : bool or callable
        True prints a line per study to stderr; a callable receives each line.
    controllers : sequence of str
        Controllers to compare (default :data:`CAMPAIGN_CONTROLLERS`).
    families : sequence of str
        Families to run (default every one of :data:`FAMILIES`).
    adaptation : bool
        Also run the adaptation study (:mod:`armfuzzy.studies.adaptation`; needs afsmc and fsmc).
    out : str or path, optional
        The output folder (created); without it the studies go to a temporary folder and
        nothing is written.
    resume : bool
        Finish the unfinished campaign in ``out`` (the same settings); a finished one is read
        back at once.

    Returns
    -------
    Campaign

    Raises
    ------
    InputError
        Before any run: an unknown budget, family, controller or robot, a bad seed, a
        sensor-noise level that is not a finite number >= 0 (or repeats), an unknown noise
        family; an ``out`` that holds an unfinished campaign without ``resume``, or one of other
        settings; another process writing ``out``.
    CampaignInterrupted
        On Ctrl-C with ``out``; the finished studies are kept.
    """
    try:
        import pandas  # noqa: F401  (the table's library: refuse before any run without it)
    except ImportError as exc:
        raise InputError(
            f"the robustness campaign writes its table with pandas, which is not installed "
            f'({exc}); install it with: pip install "armfuzzy[robustness]"'
        ) from None

    from .executors import make_executor
    from .sweep import cached_robot

    b = _budget(budget)
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool) or seed < 0:
        raise InputError(f"seed must be an int >= 0, got {seed!r}")
    if isinstance(families, str) or not families:
        raise InputError(f"families must be a non-empty list of {', '.join(FAMILIES)}")
    for fam in families:
        if fam not in FAMILIES:
            raise InputError(f"unknown family {fam!r}; valid: {', '.join(FAMILIES)}")
    from ..control.controllers import REGISTRY

    if isinstance(controllers, str) or not controllers:
        raise InputError(f"controllers must be a non-empty list of {', '.join(REGISTRY)}")
    for ctrl in controllers:
        if ctrl not in REGISTRY:
            raise InputError(f"unknown controller {ctrl!r}; valid: {', '.join(REGISTRY)}")
    if adaptation and not {"afsmc", "fsmc"} <= set(controllers):
        raise InputError("the adaptation study compares afsmc and fsmc: keep both controllers")
    plans = _plans(str(robot), b, seed, controllers, families)
    for plan in plans:
        plan.study.check()  # robot, scenario and gains: every error before the first run
    model = cached_robot(str(robot))
    say = _sayer(progress)
    header = (
        f"robustness campaign on {robot}, budget {b.name}: "
        f"{n_runs(b, controllers=controllers, families=families)} runs in {len(plans)} studies"
    )
    key = {
        "robot": str(robot),
        "budget": asdict(b),
        "seed": int(seed),
        "controllers": list(controllers),
        "families": list(families),
        "adaptation": bool(adaptation),
    }
    fingerprint = hashlib.sha256(dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    run = _CampaignRun(plans, fingerprint, str(robot), b, int(seed), adaptation, model, say, header)
    if out is None:
        own = executor is None
        ex = make_executor(workers) if own else executor
        try:
            with tempfile.TemporaryDirectory(prefix="armfuzzy-campaign-") as tmp:
                return run.in_folder(Path(tmp) / "studies", ex)
        finally:
            if own:
                ex.close()
    folder = check_output_dir(out, "--out")
    folder.mkdir(parents=True, exist_ok=True)
    with output_lock(folder / FOLDER_LOCK, f"--out {folder}"):
        return run.persistent(folder, resume, executor, workers)


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_campaign` with ``out``: the finished studies stay in
    ``OUT/studies/``; ``resume=True`` (``--resume``) runs the rest.

    Attributes
    ----------
    folder : Path
        ``OUT/studies``.
    done, total : int
        Studies saved, and in the campaign.
    """

    def __init__(self, folder: Path, done: int, total: int):
        self.folder, self.done, self.total = folder, done, total
        super().__init__(
            f"campaign interrupted: {done} of {total} studies saved in {folder}; "
            "rerun with --resume to finish it"
        )


#: Files of a finished campaign's ``out`` folder, besides the heat maps.
_STATE = "campaign.json"


@dataclass
class _CampaignRun:
    """One campaign's studies, run into a folder of finished studies (``study-NNN.parquet``,
    the adaptation study in ``adaptation/``) that a resume continues."""

    plans: list[_Plan]
    fingerprint: str
    robot: str
    budget: Budget
    seed: int
    adaptation: bool
    model: Any
    say: Callable[[str], None]
    header: str  # the first progress line, once the folder's state is checked

    def _manifest(self, studies: Path, state: str, walls: dict[str, float]) -> None:
        doc = {"fingerprint": self.fingerprint, "state": state, "studies": len(self.plans)}
        write_text_atomic(studies / _STATE, dumps({**doc, "walls": walls}) + "\n")

    def persistent(self, folder: Path, resume: bool, executor, workers) -> Campaign:
        from .executors import make_executor

        studies = folder / "studies"
        final = folder / _STATE
        if studies.exists():
            if not resume:
                raise InputError(
                    f"{folder} holds an unfinished campaign ({studies}): pass --resume to finish "
                    "it, or remove that folder to start afresh"
                )
            old = _read_state(studies / _STATE)
            if old.get("fingerprint") != self.fingerprint:
                raise InputError(
                    f"--resume: the campaign in {studies} was run with other settings (robot, "
                    "budget, seed, controllers or families); remove that folder to start afresh"
                )
        elif resume and final.is_file():
            state = _read_state(final)
            if state.get("fingerprint") == self.fingerprint and state.get("state") == "complete":
                self.say(f"the campaign in {folder} is finished: nothing to resume")
                return _load_campaign(folder, state)
        own = executor is None
        ex = make_executor(workers) if own else executor
        try:
            campaign = self.in_folder(studies, ex)
            campaign.written = campaign.write(folder)
            state = {
                "fingerprint": self.fingerprint,
                "state": "complete",
                "robot": campaign.robot,
                "budget": campaign.budget,
                "seed": campaign.seed,
                "wall_time": campaign.wall_time,
                "executor": campaign.executor,
                "adaptation": None if campaign.adaptation is None else campaign.adaptation.meta(),
            }
            write_text_atomic(final, dumps(state) + "\n")
            shutil.rmtree(studies)
        finally:
            if own:
                ex.close()
        return campaign

    def in_folder(self, studies: Path, ex) -> Campaign:
        """Run the studies not yet in ``studies`` (created), then join them all."""
        import pandas as pd

        from .sweep import run_study, series_dir

        self.say(self.header)
        studies.mkdir(exist_ok=True)
        state_file = studies / _STATE
        walls: dict[str, float] = (
            _read_state(state_file).get("walls", {}) if state_file.is_file() else {}
        )
        self._manifest(studies, "running", walls)
        n = len(self.plans)
        try:
            for i, plan in enumerate(self.plans):
                name = plan.study.scenario_name
                done = studies / f"study-{i:03d}.parquet"
                if done.is_file():
                    self.say(f"[{i + 1}/{n}] {plan.family} {name}: saved by an earlier run")
                    continue
                work = studies / f"work-{i:03d}.parquet"
                started = time.perf_counter()
                summary = run_study(plan.study, work, executor=ex, keep_series=True, resume=True)
                table = pd.read_parquet(work)
                extra = _series_columns(plan, table, series_dir(work), self.model)
                waveform = DISTURBANCES.get(plan.family, "none")
                if waveform == "none":  # the sweep writes 1 for a parameter it does not vary
                    table["disturbance_scale"] = 0.0
                table = table.assign(
                    family=plan.family,
                    scenario=name,
                    disturbance=waveform,
                    tool_mass=plan.tool_mass,
                    initial_offset=plan.initial_offset,
                    sensor_noise=plan.noise,
                    **extra,
                )
                with atomic_output(done) as tmp:
                    table.to_parquet(tmp, index=False)
                walls[str(i)] = time.perf_counter() - started
                self._manifest(studies, "running", walls)
                shutil.rmtree(series_dir(work))
                work.unlink()
                self.say(
                    f"[{i + 1}/{n}] {plan.family} {name}: {summary.n_runs} runs "
                    f"({summary.n_diverged} diverged, {summary.n_failed} failed) in "
                    f"{walls[str(i)]:.1f} s; saved {done.name}"
                )
        except KeyboardInterrupt:
            saved = sum((studies / f"study-{i:03d}.parquet").is_file() for i in range(n))
            self._manifest(studies, "interrupted", walls)
            raise CampaignInterrupted(studies, saved, n) from None
        # Every table is read back from its file, fresh or resumed: one path, the same bytes.
        frames = [pd.read_parquet(studies / f"study-{i:03d}.parquet") for i in range(n)]
        table = pd.concat(frames, ignore_index=True)
        table["run_id"] = np.arange(len(table), dtype=np.int64)
        table = table[list(COLUMNS)]
        wall = float(sum(walls.values()))
        campaign = Campaign(table, self.robot, self.budget.name, self.seed, wall, ex.name)
        if self.adaptation:
            from .adaptation import AdaptationBudget, AdaptationStudy, run_adaptation

            folder = studies / "adaptation"
            if not (folder / "adaptation.json").is_file():
                study = run_adaptation(
                    self.robot,
                    AdaptationBudget(**self.budget.adaptation),
                    self.seed,
                    executor=ex,
                    say=self.say,
                )
                folder.mkdir(exist_ok=True)
                study.save(folder)
            campaign.adaptation = AdaptationStudy.load(folder)
        return campaign


def _read_state(path: Path) -> dict[str, Any]:
    try:
        state = loads_strict(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(
            f"{path} cannot be read ({exc}): not a campaign's state; remove its folder"
        ) from None
    if not isinstance(state, dict):
        raise InputError(f"{path} is not a campaign's state; remove its folder")
    return state


def _load_campaign(folder: Path, state: dict[str, Any]) -> Campaign:
    """The finished campaign in ``folder``, from its files."""
    import pandas as pd

    table = pd.read_parquet(folder / "campaign.parquet")
    campaign = Campaign(
        table,
        state["robot"],
        state["budget"],
        int(state["seed"]),
        float(state["wall_time"]),
        state["executor"],
    )
    if state.get("adaptation") is not None:
        from .adaptation import AdaptationStudy

        campaign.adaptation = AdaptationStudy.from_files(folder, state["adaptation"])
    names: tuple[str, ...] = ("campaign.parquet", "summary.md", "adaptation.parquet", "pso.parquet")
    names += tuple(p.name for p in sorted(folder.glob("heatmap_*.png")))
    campaign.written = {n: folder / n for n in names if (folder / n).is_file()}
    return campaign


def _sayer(progress: bool | Callable[[str], None]) -> Callable[[str], None]:
    if callable(progress):
        return progress
    if progress:
        import sys

        return lambda line: print(line, file=sys.stderr, flush=True)
    return lambda line: None


# ------------------------------------------------------------------------------- outputs
def heat_maps(table, out: Path) -> dict[str, Path]:
    """ITAE and peak-error heat maps of the disturbance-payload family's noise-free runs: a
    panel per controller,
    disturbance scale across, plant mass scale up; a diverged run is a cross.

    Parameters
    ----------
    table : pandas.DataFrame
        :attr:`Campaign.table`.
    out : Path
        The folder to write ``heatmap_itae.png`` and ``heatmap_peak_error.png`` to.

    Returns
    -------
    dict of str to Path
        Nothing when the table has no disturbance-payload rows.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    rows = table[(table["family"] == "disturbance-payload") & (table["sensor_noise"] == 0)]
    if rows.empty:
        return {}
    controllers = list(dict.fromkeys(rows["controller"]))
    ds = np.sort(rows["disturbance_scale"].unique())
    ps = np.sort(rows["payload_scale"].unique())
    written = {}
    for index, unit in (("itae", "rad s^2"), ("peak_error", "rad")):
        cols = min(3, len(controllers))
        nrows = math.ceil(len(controllers) / cols)
        fig, axes = plt.subplots(
            nrows, cols, figsize=(4.2 * cols, 3.4 * nrows), squeeze=False, constrained_layout=True
        )
        values = rows[index].to_numpy(dtype=float)
        finite = values[np.isfinite(values) & (values > 0)]
        lo, hi = (np.log10(finite.min()), np.log10(finite.max())) if finite.size else (0, 1)
        image = None
        for k, ax in enumerate(axes.flat):
            if k >= len(controllers):
                ax.set_visible(False)
                continue
            name = controllers[k]
            sub = rows[rows["controller"] == name]
            grid = np.full((ps.size, ds.size), np.nan)
            div = np.zeros_like(grid, dtype=bool)
            for _, r in sub.iterrows():
                i = int(np.searchsorted(ps, r["payload_scale"]))
                j = int(np.searchsorted(ds, r["disturbance_scale"]))
                v = r[index]
                grid[i, j] = np.log10(v) if np.isfinite(v) and v > 0 else np.nan
                div[i, j] = bool(r["diverged"])
            image = ax.imshow(grid, origin="lower", aspect="auto", vmin=lo, vmax=hi, cmap="viridis")
            for i, j in zip(*np.nonzero(div)):
                ax.text(j, i, "x", ha="center", va="center", color="red", fontsize=12)
            ax.set_xticks(range(ds.size), [f"{x:g}" for x in ds])
            ax.set_yticks(range(ps.size), [f"{x:g}" for x in ps])
            ax.set_title(name.upper())
            ax.set_xlabel("Disturbance I scale")
            ax.set_ylabel("plant mass scale")
        if image is not None:
            fig.colorbar(image, ax=axes, label=f"log10 {index} [{unit}] (x: diverged)")
        fig.suptitle(f"{index} over disturbance x payload (robustness campaign)")
        path = out / f"heatmap_{index}.png"
        with atomic_output(path) as tmp:
            fig.savefig(tmp, dpi=110)
        plt.close(fig)
        written[path.name] = path
    return written


def kf_heat_map(table, out: Path) -> dict[str, Path]:
    """AFSMC's supervisor over the disturbance-payload grid: the fraction of its K_f range it
    swept and the lowest and highest K_f it set [N m], disturbance scale across, plant mass
    scale up (``heatmap_kf.png``): where the adaptation acts at all.

    Parameters
    ----------
    table : pandas.DataFrame
        :attr:`Campaign.table`.
    out : Path
        The folder to write to.

    Returns
    -------
    dict of str to Path
        Nothing when the table has no AFSMC disturbance-payload rows.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    rows = table[
        (table["family"] == "disturbance-payload")
        & (table["controller"] == "afsmc")
        & (table["sensor_noise"] == 0)
    ]
    if rows.empty:
        return {}
    ds = np.sort(rows["disturbance_scale"].unique())
    ps = np.sort(rows["payload_scale"].unique())
    panels = (
        ("kf_range_used", "fraction of [kf_min, kf_max] swept"),
        ("kf_min_seen", "lowest K_f [N m]"),
        ("kf_max_seen", "highest K_f [N m]"),
    )
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 3.6), constrained_layout=True)
    for ax, (col, label) in zip(axes, panels):
        grid = np.full((ps.size, ds.size), np.nan)
        for _, r in rows.iterrows():
            grid[
                np.searchsorted(ps, r["payload_scale"]), np.searchsorted(ds, r["disturbance_scale"])
            ] = r[col]
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="magma")
        for i, j in zip(*np.nonzero(np.isfinite(grid))):
            text = f"{grid[i, j]:.2f}" if col == "kf_range_used" else f"{grid[i, j]:.4g}"
            ax.text(j, i, text, ha="center", va="center", color="c", fontsize=7)
        ax.set_xticks(range(ds.size), [f"{x:g}" for x in ds])
        ax.set_yticks(range(ps.size), [f"{x:g}" for x in ps])
        ax.set_xlabel("Disturbance I scale")
        ax.set_ylabel("plant mass scale")
        ax.set_title(label)
        fig.colorbar(image, ax=ax)
    fig.suptitle("AFSMC supervisor K_f over disturbance x payload (blank: diverged)")
    path = out / "heatmap_kf.png"
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return {path.name: path}


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "nan"
    return f"{x:.4g}"


def controller_summary(table):
    """Per controller over the whole campaign: runs, diverged, ITAE min / median / max, worst
    peak error, median chattering, worst saturation fraction, worst recovery time (over the
    runs that did not diverge): the numbers of ``summary.md``'s first table.

    Parameters
    ----------
    table : pandas.DataFrame
        :attr:`Campaign.table`.

    Returns
    -------
    pandas.DataFrame
        Indexed by controller, in the table's order.
    """
    import pandas as pd

    out = []
    for name in dict.fromkeys(table["controller"]):
        sub = table[table["controller"] == name]
        ok = sub[sub["status"] == "ok"]
        rec = ok["recovery_time"].dropna()
        out.append(
            {
                "controller": name,
                "runs": len(sub),
                "diverged": int(sub["diverged"].sum()),
                "itae_min": ok["itae"].min(),
                "itae_median": ok["itae"].median(),
                "itae_max": ok["itae"].max(),
                "peak_error_max": ok["peak_error"].max(),
                "chattering_median": ok["chattering"].median(),
                "saturation_max": ok["saturation_fraction"].max(),
                "recovery_max": rec.max() if len(rec) else float("nan"),
            }
        )
    return pd.DataFrame(out).set_index("controller")


#: What pairs a noisy run with its noise-free twin (the scenario name differs).
_NOISE_PAIR = ["controller", "family", "sample", *PARAMETER_COLUMNS, "tool_mass", "initial_offset"]


def noise_effect(table):
    """ITAE of every noisy run over its noise-free twin (same controller, family and
    condition), and the noise-free run's ITAE.

    Parameters
    ----------
    table : pandas.DataFrame
        :attr:`Campaign.table`.

    Returns
    -------
    pandas.DataFrame
        ``_NOISE_PAIR`` columns, ``sensor_noise``, ``itae``, ``itae_ideal`` and ``ratio``
        (NaN where either run diverged or failed); empty without noisy runs.
    """
    ok = table.assign(itae=table["itae"].where(table["status"] == "ok"))
    ideal = ok[ok["sensor_noise"] == 0][[*_NOISE_PAIR, "itae"]]
    noisy = ok[ok["sensor_noise"] != 0][[*_NOISE_PAIR, "sensor_noise", "itae"]]
    merged = noisy.merge(ideal.rename(columns={"itae": "itae_ideal"}), on=_NOISE_PAIR)
    merged["ratio"] = merged["itae"] / merged["itae_ideal"]
    return merged


def _noise_lines(t) -> list[str]:
    """The sensor-noise section of summary.md: the ranking at each level on the noise
    families' conditions, and each controller's ITAE ratio to its noise-free twin."""
    effect = noise_effect(t)
    if effect.empty:
        return []
    fams = list(dict.fromkeys(effect["family"]))
    lines = [
        "",
        "## Sensor noise (x the realistic scenario's; families: " + ", ".join(fams) + ")",
        "",
        "| noise | runs | ranking (median ITAE) | median ITAE / noise-free, per controller |",
        "|---|---|---|---|",
    ]
    same = t[t["family"].isin(fams)]
    first: list[str] = []
    lines_after: list[str] = []
    for level in sorted(same["sensor_noise"].unique()):
        sub = same[(same["sensor_noise"] == level) & (same["status"] == "ok")]
        med = sub.groupby("controller", sort=False)["itae"].median().sort_values()
        rank = ", ".join(f"{k} {_fmt(v)}" for k, v in med.items())
        eff = effect[effect["sensor_noise"] == level]
        ratio = eff.groupby("controller", sort=False)["ratio"].median()
        ratios = ", ".join(f"{k} {_fmt(v)}" for k, v in ratio.items()) if len(eff) else "1"
        n = int((same["sensor_noise"] == level).sum())
        lines.append(f"| x{level:g} | {n} | {rank} | {ratios} |")
        order = list(med.index)
        if level == 0:
            first = order
        elif order:
            moved = sum(a != b for a, b in zip(order, first))
            lines_after.append(
                f"At x{level:g} the lowest median ITAE is {order[0]}'s ({_fmt(med.iloc[0])}; "
                f"x0: {first[0]}'s); {moved} of {len(order)} controllers change rank."
            )
    return lines + ([""] + lines_after if lines_after else [])


def cached_robot_units(robot: str) -> tuple[str, ...]:
    """``"rad"`` or ``"m"`` per joint of the robot a study names."""
    from .sweep import cached_robot

    return tuple(cached_robot(str(robot)).joint_units)


def _unit_note(robot: str) -> str:
    """What the totals cover on an arm with prismatic joints (empty for an all-revolute one)."""
    units = cached_robot_units(robot)
    if "m" not in units:
        return ""
    rad = [str(j + 1) for j, u in enumerate(units) if u == "rad"]
    metres = [str(j + 1) for j, u in enumerate(units) if u == "m"]
    return (
        f" On this arm they cover its revolute joints ({', '.join(rad)}) only: its prismatic "
        f"joints ({', '.join(metres)}, in m and N) are not added to radians "
        "(metrics.compute_indices gives their totals as NAME_m)."
    )


def _summary(c: Campaign) -> str:
    t = c.table
    s = controller_summary(t)
    lines = [
        f"# Robustness campaign: {c.robot}, budget {c.budget}, seed {c.seed}",
        "",
        f"{len(t)} runs ({int(t['diverged'].sum())} diverged, "
        f"{int((t['status'] == 'failed').sum())} failed) over {t['family'].nunique()} families "
        f"and {t['controller'].nunique()} controllers, in {c.wall_time:.1f} s on {c.executor}. "
        "Every number below is computed from campaign.parquet.",
        "",
        "ITAE [rad s^2] and peak error [rad] are summed / maxed over joints; recovery is the "
        "time after a payload leaves until the error is back within max(1 mrad, 2x its level "
        "before the payload came) (inf: never, within the run); saturation is the fraction of "
        "samples with a commanded torque above the URDF effort limit (on the thesis arm a "
        "10 kN m placeholder the plant does not clip)." + _unit_note(c.robot),
        "",
        "## Per controller, over every run that did not diverge",
        "",
        "| controller | runs | diverged | ITAE min | ITAE median | ITAE max | peak error max "
        "[rad] | chattering median [N m/s] | saturation max | recovery max [s] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in s.iterrows():
        lines.append(
            f"| {name} | {int(r['runs'])} | {int(r['diverged'])} | {_fmt(r['itae_min'])} | "
            f"{_fmt(r['itae_median'])} | {_fmt(r['itae_max'])} | {_fmt(r['peak_error_max'])} | "
            f"{_fmt(r['chattering_median'])} | {_fmt(r['saturation_max'])} | "
            f"{_fmt(r['recovery_max'])} |"
        )
    lines += [
        "",
        "## Median ITAE per family (lowest first; noise-free runs)",
        "",
        "| family | runs | ranking (median ITAE) |",
        "|---|---|---|",
    ]
    ideal = t[t["sensor_noise"] == 0]
    for fam in dict.fromkeys(ideal["family"]):
        sub = ideal[(ideal["family"] == fam) & (ideal["status"] == "ok")]
        med = sub.groupby("controller")["itae"].median().sort_values()
        rank = ", ".join(f"{k} {_fmt(v)}" for k, v in med.items())
        lines.append(f"| {fam} | {int((ideal['family'] == fam).sum())} | {rank} |")
    lines += _noise_lines(t)
    if {"afsmc", "fsmc"} <= set(t["controller"]):
        p = paired_ratio(ideal)
        r = p["ratio"].dropna()
        if len(r):
            better = int((r < 0.99).sum())
            worse = int((r > 1.01).sum())
            lines += [
                "",
                "## AFSMC against FSMC on the same conditions (noise-free runs)",
                "",
                f"Paired conditions: {len(r)}; AFSMC ITAE lower by more than 1 %: {better}; "
                f"higher by more than 1 %: {worse}; ratio AFSMC/FSMC min {_fmt(r.min())}, "
                f"median {_fmt(r.median())}, max {_fmt(r.max())}.",
            ]
    kf = t[(t["controller"] == "afsmc") & t["kf_range_used"].notna()]
    for noisy, title, by in (
        (False, "## K_f of AFSMC, per family (noise-free runs)", "family"),
        (True, "## K_f of AFSMC under sensor noise, per level", "sensor_noise"),
    ):
        part = kf[(kf["sensor_noise"] > 0) == noisy]
        if not len(part):
            continue
        lines += [
            "",
            title,
            "",
            f"| {by.replace('_', ' ')} | runs | K_f min seen [N m] | K_f max seen [N m] "
            "| range used median | range used max |",
            "|---|---|---|---|---|---|",
        ]
        for key, sub in part.groupby(by, sort=False):
            lines.append(
                f"| {key if not noisy else _fmt(key)} | {len(sub)} | "
                f"{_fmt(sub['kf_min_seen'].min())} | {_fmt(sub['kf_max_seen'].max())} | "
                f"{_fmt(sub['kf_range_used'].median())} | "
                f"{_fmt(sub['kf_range_used'].max())} |"
            )
    return "\n".join(lines) + "\n"


__all__ = [
    "BUDGETS",
    "CAMPAIGN_CONTROLLERS",
    "COLUMNS",
    "FAMILIES",
    "Budget",
    "Campaign",
    "controller_summary",
    "heat_maps",
    "kf_heat_map",
    "n_runs",
    "paired_ratio",
    "parse_variant",
    "recovery_time",
    "run_campaign",
    "supervisor_gains",
    "variant_scenario",
]
