"""The adaptation question with data: does AFSMC's supervisor K_f(e, ė) beat FSMC's fixed K_f?

Three pieces of evidence, run by :func:`run_adaptation` (part of every
:func:`~armfuzzy.studies.robustness.run_campaign`):

1. **K_f in the campaign**: every AFSMC run of the campaign carries ``kf_min_seen``,
   ``kf_max_seen`` and ``kf_range_used`` (:mod:`armfuzzy.studies.robustness`).
2. **Supervisor sweep**: the default supervisor's inputs live on ±0.01 rad and ±0.01 rad/s while
   the loop's errors are ~1e-3, so it barely moves. Here its input universes are set to
   ``factor`` times the peak |e| and |ė| the default AFSMC actually sees on Disturbance I
   (``reference_errors``), for each rule preset (:mod:`armfuzzy.control.rules`) and gain range
   ``[kf_min, kf_max]``, and run on Disturbance I x ``disturbance_scales`` and on a mass change
   x ``mass_scales``; against FSMC with ``fixed_gains`` fixed gains K_f spread over the same
   range (ends and middle included: an adaptive gain should beat every fixed gain it could have
   chosen in its range, not only one). The best AFSMC is the best of ``len(factors) + 1``
   universes x presets per range, the best FSMC of ``fixed_gains`` gains: a selection that
   favours AFSMC, if anything.
3. **PSO with equal budgets**: K_p, K_i, K_d of AFSMC and of FSMC tuned by the same PSO (same
   swarm, iterations, bounds and seed) on Disturbance I.

:func:`verdict` states where AFSMC beats FSMC and by how much, or that it does nowhere, from
those tables; :func:`summary_section` writes it into the campaign's ``summary.md``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..control.controllers import FSMC

from ..control.controllers import DEFAULT_GAINS
from ..control.rules import SUPERVISOR_INPUT_RANGE
from ..core.errors import InputError
from ..core.files import atomic_output, dumps, loads_strict, write_text_atomic
from ..sim import waveforms as wf

#: Relative ITAE difference below which two controllers count as equal.
TIE = 0.01
#: The default supervisor input universe (rad, rad/s).
DEFAULT_UNIVERSE = SUPERVISOR_INPUT_RANGE[1]
CONDITIONS = ("disturbance-1", "campaign/mass-change")
#: The thesis arm's default switching gain [N m] (K = K_f = the middle of 4000-7500): the unit of
#: a budget's gain ranges on any other arm (see :func:`gain_scale`).
THESIS_GAIN = float(cast(float, DEFAULT_GAINS["fsmc"]["kf"]))
#: The thesis arm's default AFSMC supervisor range [N m] (the registry's thesis preset).
THESIS_GAIN_RANGE = (
    float(cast(float, DEFAULT_GAINS["afsmc"]["kf_min"])),
    float(cast(float, DEFAULT_GAINS["afsmc"]["kf_max"])),
)


@dataclass(frozen=True)
class AdaptationBudget:
    """Sizes of the adaptation study.

    Parameters
    ----------
    duration : float s, optional
        Run length (default: each scenario's own).
    factors : sequence of float
        Supervisor input universes as multiples of the errors the loop sees.
    presets : sequence of str
        Rule presets (:data:`armfuzzy.control.rules.AFSMC_RULE_PRESETS`).
    gain_ranges : sequence of (float, float) N m
        ``(kf_min, kf_max)`` ranges on the thesis arm; on another arm the same multiples of
        its default switching gain, per joint (:func:`gain_scale`).
    disturbance_scales : sequence of float
        Disturbance I scales (one batched run per configuration).
    mass_scales : sequence of float
        Plant mass scales in the T/3 ... 2T/3 window.
    pso_particles, pso_iters : int
        PSO budget, the same for AFSMC and FSMC (0 iterations: no PSO).
    fixed_gains : int
        FSMC comparators: this many fixed gains evenly over each range, ends and middle
        included (odd, >= 3).
    """

    duration: float | None = None
    factors: Sequence[float] = (0.5, 1.0, 3.0)
    presets: Sequence[str] = ("amer2011", "symmetric")
    gain_ranges: Sequence[tuple[float, float]] = (THESIS_GAIN_RANGE,)
    disturbance_scales: Sequence[float] = (1.0, 10.0, 100.0)
    mass_scales: Sequence[float] = (1.5, 5.0, 10.0)
    pso_particles: int = 6
    pso_iters: int = 4
    fixed_gains: int = 5


@dataclass
class AdaptationStudy:
    """What :func:`run_adaptation` measured.

    Attributes
    ----------
    sweep : pandas.DataFrame
        A row per run of the supervisor sweep: ``controller``, ``universe_e`` [rad],
        ``universe_edot`` [rad/s] (NaN for FSMC), ``factor`` (NaN: the default universe),
        ``preset``, ``kf_min``, ``kf_max`` [N m] (the range), ``kf`` [N m] (FSMC's fixed gain),
        ``condition``, ``scale``, ``itae``, ``peak_error``, ``kf_min_seen``, ``kf_max_seen``,
        ``kf_range_used``, ``diverged``. ``kf_min``, ``kf_max`` and ``kf`` are on the thesis
        arm's scale: on another arm joint j ran with the value x ``gain_scale[j]``, and
        ``kf_min_seen``, ``kf_max_seen`` are the gains it actually had [N m] (over joints).
    pso : pandas.DataFrame
        A row per controller: ``best_itae``, ``particles``, ``iters``, ``seed``, the tuned gains.
    reference_errors : dict
        ``peak_e`` [rad] and ``peak_edot`` [rad/s] of the default AFSMC on Disturbance I.
    wall_time : float s
    budget : AdaptationBudget
        What was run.
    gain_scale : list of float
        Per joint, the factor from the table's thesis-scale gains to the gains run
        (:func:`gain_scale`; 1 on every joint of the thesis arm).
    """

    sweep: Any
    pso: Any
    reference_errors: dict[str, float]
    wall_time: float
    budget: AdaptationBudget = field(default_factory=AdaptationBudget)
    gain_scale: list[float] | None = None

    def write(self, out: Path) -> dict[str, Path]:
        """Write ``adaptation.parquet`` and ``pso.parquet`` into ``out``.

        Parameters
        ----------
        out : Path
            An existing folder.
        """
        paths = {
            "adaptation.parquet": out / "adaptation.parquet",
            "pso.parquet": out / "pso.parquet",
        }
        with atomic_output(paths["adaptation.parquet"]) as tmp:
            self.sweep.to_parquet(tmp, index=False)
        with atomic_output(paths["pso.parquet"]) as tmp:
            self.pso.to_parquet(tmp, index=False)
        return paths

    def meta(self) -> dict[str, Any]:
        """What the tables do not hold (:meth:`from_files` needs it), as JSON data."""
        return {
            "reference_errors": self.reference_errors,
            "wall_time": self.wall_time,
            "budget": asdict(self.budget),
            "gain_scale": self.gain_scale,
        }

    def save(self, folder: Path) -> None:
        """Write the study whole into ``folder`` (its tables and ``adaptation.json``) so that
        :meth:`load` gives it back: how an interrupted campaign keeps a finished study."""
        self.write(folder)
        write_text_atomic(folder / "adaptation.json", dumps(self.meta()) + "\n")

    @classmethod
    def load(cls, folder: Path) -> AdaptationStudy:
        """The study :meth:`save` wrote into ``folder``."""
        meta = loads_strict((folder / "adaptation.json").read_text(encoding="utf-8"))
        return cls.from_files(folder, cast(dict, meta))

    @classmethod
    def from_files(cls, folder: Path, meta: dict[str, Any]) -> AdaptationStudy:
        """The study whose tables :meth:`write` put in ``folder``, and whose :meth:`meta` is
        ``meta``."""
        import pandas as pd

        def frozen(v: Any) -> Any:  # JSON lists back to the budget's tuples
            return tuple(frozen(x) for x in v) if isinstance(v, list) else v

        return cls(
            pd.read_parquet(folder / "adaptation.parquet"),
            pd.read_parquet(folder / "pso.parquet"),
            {k: float(v) for k, v in meta["reference_errors"].items()},
            float(meta["wall_time"]),
            AdaptationBudget(**{k: frozen(v) for k, v in meta["budget"].items()}),
            meta["gain_scale"],
        )


def gain_scale(robot, reference) -> np.ndarray | None:
    """Per joint, the robot's default switching gain over :data:`THESIS_GAIN` (None on the
    thesis arm, whose gains are run as given).

    The budget's ranges (4000-7500 N m, ...) are the thesis arm's; on a UR5 (150 N m joints) they
    would saturate every joint. Their multiples of the thesis's 5750 N m are applied to the gain
    the ``robot`` preset sizes for each joint (:mod:`armfuzzy.control.sizing`) instead.

    Parameters
    ----------
    robot : RobotModel
    reference : callable
        The reference the defaults are sized along.

    Returns
    -------
    (n,) or None
    """
    if robot.is_thesis_arm:
        return None
    from ..control.controllers import make_controller

    fsmc = cast("FSMC", make_controller("fsmc", robot, reference, {}))
    return np.asarray(fsmc.kf, dtype=float) / THESIS_GAIN


def _afsmc_gains(preset: str, lo, hi, ue: float | None, ued: float | None) -> dict[str, Any]:
    """AFSMC gains for a range ``lo``, ``hi`` (scalars or per joint) and input universes
    (None: the default's)."""
    gains: dict[str, Any] = {"supervisor": preset, "kf_min": lo, "kf_max": hi}
    if ue is not None and ued is not None:
        gains.update(universe_e=ue, universe_edot=ued)
    return gains


def evaluate_config(cfg: dict[str, Any]) -> dict[str, np.ndarray]:
    """One configuration on one condition: one batched simulation over ``cfg["scales"]``.

    Runs on a worker: ``cfg`` holds names and numbers (robot, controller, condition, scales,
    duration, preset, kf_min, kf_max, kf, universe_e, universe_edot) and the condition's
    ``scenario`` as a value (pickled to the worker: no name is parsed back there). Gains are on
    the thesis arm's scale (:func:`gain_scale`); ``kf_min`` None runs the robot's default AFSMC.

    Parameters
    ----------
    cfg : dict

    Returns
    -------
    dict of str to (B,) arrays
        ``itae``, ``peak_error``, ``kf_min_seen``, ``kf_max_seen``, ``kf_range_used``,
        ``diverged``, ``peak_edot``.
    """
    import warnings

    from ..control.controllers import make_controller
    from ..core.errors import ArmfuzzyWarning
    from ..sim.metrics import index
    from ..sim.simulate import simulate
    from .sweep import cached_robot, cached_scenario

    robot = cached_robot(cfg["robot"]).copy()
    sc = cached_scenario(cfg["robot"], cfg.get("scenario", cfg["condition"]), cfg["duration"])
    n = robot.n
    scales = np.asarray(cfg["scales"], dtype=float)
    if scales.size == 1:  # a batch of one takes another dynamics path: keep every run batched
        scales = np.repeat(scales, 2)
    B = scales.size
    unit = gain_scale(robot, sc.reference)
    k = 1.0 if unit is None else unit
    if cfg["controller"] == "afsmc" and cfg.get("kf_min") is None:
        gains: dict[str, Any] = {}
        record: tuple[str, ...] = ("e", "edot", "K_f")
    elif cfg["controller"] == "afsmc":
        lo, hi = cfg["kf_min"] * k, cfg["kf_max"] * k
        gains = _afsmc_gains(cfg["preset"], lo, hi, cfg["universe_e"], cfg["universe_edot"])
        record = ("e", "edot", "K_f")
    else:
        gains = {"kf": cfg["kf"] * k}
        record = ("e", "edot")
    ctrl: Any = make_controller(cfg["controller"], robot, sc.reference, gains)
    disturbance: Callable[[float], Any] | None = None
    mass: Callable[[float], Any] | None = None
    if sc.disturbance is not None:
        base = sc.disturbance
        if isinstance(base, wf.Waveform) and base.member_scale is None:
            disturbance = base.per_member(np.asarray(scales, dtype=float), n)  # data: compiled
        else:
            col = scales[:, None] * np.ones((1, n))
            disturbance = lambda t: col * np.asarray(base(t), dtype=float)  # noqa: E731
    if sc.mass_scale is not None:
        bounds = sc.mass_scale.window_bounds() if isinstance(sc.mass_scale, wf.Waveform) else None
        if bounds is None:
            raise InputError(f"scenario {sc.name}'s mass schedule is not a window")
        start, stop = bounds
        # One plant per arm (a (B, n) mass scale): the reference loop.
        inside = scales[:, None] * np.ones((1, n))
        outside = np.ones((B, n))
        mass = lambda t: inside if start <= t < stop else outside  # noqa: E731
    q0, v0 = sc.initial_state(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmfuzzyWarning)
        res = simulate(
            robot,
            ctrl,
            sc.duration,
            np.tile(q0, (B, 1)),
            np.tile(v0, (B, 1)),
            disturbance=disturbance,
            mass_scale=mass,
            payload=sc.payload,  # none on today's conditions: kept, not dropped, if one has
            realism=sc.realism,
            record=record,
            on_diverge="freeze",
        )
    out = {
        "itae": np.asarray(index(res, "itae"), dtype=float),  # revolute joints if mixed
        "peak_error": np.asarray(index(res, "peak_error"), dtype=float),
        "peak_edot": np.abs(res.signal("edot")).max(axis=(0, 2)),
        "diverged": np.asarray(res.diverged, dtype=bool),
    }
    if cfg["controller"] == "afsmc":
        kf = res.signal("K_f")
        span = ctrl.kf_max - ctrl.kf_min  # (n,): per joint on another arm
        out["kf_min_seen"] = kf.min(axis=(0, 2))
        out["kf_max_seen"] = kf.max(axis=(0, 2))
        out["kf_range_used"] = ((kf.max(axis=0) - kf.min(axis=0)) / span).max(axis=-1)
    else:
        out.update({k: np.full(B, np.nan) for k in ("kf_min_seen", "kf_max_seen", "kf_range_used")})
    m = len(cfg["scales"])
    return {k: v[:m] for k, v in out.items()}


def _configs(robot: str, b: AdaptationBudget, ref: dict[str, float]) -> list[dict[str, Any]]:
    from .sweep import cached_scenario

    base = {"robot": robot, "duration": b.duration}
    # Each condition's scenario, built once here and handed to the workers as a value.
    values = {cond: cached_scenario(robot, cond, b.duration) for cond in CONDITIONS}
    configs = []
    scales = {
        "disturbance-1": tuple(b.disturbance_scales),
        "campaign/mass-change": tuple(b.mass_scales),
    }
    for lo, hi in b.gain_ranges:
        for preset in b.presets:
            universes = [(None, None, math.nan)] + [
                (f * ref["peak_e"], f * ref["peak_edot"], float(f)) for f in b.factors
            ]
            for ue, ued, factor in universes:
                for cond in CONDITIONS:
                    configs.append(
                        {
                            **base,
                            "controller": "afsmc",
                            "condition": cond,
                            "scenario": values[cond],
                            "scales": scales[cond],
                            "preset": preset,
                            "kf_min": float(lo),
                            "kf_max": float(hi),
                            "kf": math.nan,
                            "universe_e": ue,
                            "universe_edot": ued,
                            "factor": factor,
                        }
                    )
        for kf in np.linspace(lo, hi, b.fixed_gains):
            for cond in CONDITIONS:
                configs.append(
                    {
                        **base,
                        "controller": "fsmc",
                        "condition": cond,
                        "scenario": values[cond],
                        "scales": scales[cond],
                        "preset": "",
                        "kf_min": float(lo),
                        "kf_max": float(hi),
                        "kf": float(kf),
                        "universe_e": None,
                        "universe_edot": None,
                        "factor": math.nan,
                    }
                )
    return configs


def run_adaptation(
    robot: str = "thesis",
    budget: AdaptationBudget | None = None,
    seed: int = 0,
    *,
    executor=None,
    say: Callable[[str], None] | None = None,
) -> AdaptationStudy:
    """Run the supervisor sweep and the equal-budget PSO (see the module docstring).

    Parameters
    ----------
    robot : str
        A robot name or URDF path.
    budget : AdaptationBudget, optional
        Default :class:`AdaptationBudget` ().
    seed : int
        PSO seed (the same for both controllers).
    executor : executor, optional
        Of :mod:`armfuzzy.studies.executors` (not closed here); default in-process.
    say : callable, optional
        Receives a progress line per step.

    Returns
    -------
    AdaptationStudy
    """
    import pandas as pd

    from .executors import InProcessExecutor
    from .sweep import cached_robot, cached_scenario
    from .tuning import tune

    b = AdaptationBudget() if budget is None else budget
    for preset in b.presets:
        from ..control.rules import AFSMC_RULE_PRESETS

        if preset not in AFSMC_RULE_PRESETS:
            raise InputError(f"unknown supervisor preset {preset!r}; valid: {AFSMC_RULE_PRESETS}")
    if (
        isinstance(b.fixed_gains, bool)
        or not isinstance(b.fixed_gains, int)
        or b.fixed_gains < 3
        or b.fixed_gains % 2 == 0
    ):
        # Odd: the spread must contain the middle of the range (the "mid FSMC" comparison).
        raise InputError(f"fixed_gains must be an odd integer >= 3, got {b.fixed_gains!r}")
    say = say or (lambda line: None)
    ex = executor if executor is not None else InProcessExecutor()
    start = time.perf_counter()
    probe = {
        "robot": robot,
        "duration": b.duration,
        "controller": "afsmc",
        "condition": "disturbance-1",
        "scales": (1.0,),
        "preset": "amer2011",
        "kf_min": None,  # the robot's default AFSMC (on the thesis arm 4000-7500 N m)
        "kf_max": None,
        "universe_e": None,
        "universe_edot": None,
    }
    first = evaluate_config(probe)
    ref = {"peak_e": float(first["peak_error"][0]), "peak_edot": float(first["peak_edot"][0])}
    say(
        f"adaptation: default AFSMC on Disturbance I sees |e| <= {ref['peak_e']:.3g} rad, "
        f"|edot| <= {ref['peak_edot']:.3g} rad/s (supervisor universe {DEFAULT_UNIVERSE})"
    )
    configs = _configs(robot, b, ref)
    rows = []
    for i, value in ex.map_unordered(evaluate_config, configs):
        if isinstance(value, BaseException):
            raise value
        cfg = configs[i]
        for k, scale in enumerate(cfg["scales"]):
            rows.append(
                {
                    "config": i,
                    "controller": cfg["controller"],
                    "universe_e": np.nan if cfg["universe_e"] is None else cfg["universe_e"],
                    "universe_edot": np.nan
                    if cfg["universe_edot"] is None
                    else cfg["universe_edot"],
                    "factor": cfg["factor"],
                    "preset": cfg["preset"],
                    "kf_min": cfg["kf_min"],
                    "kf_max": cfg["kf_max"],
                    "kf": cfg["kf"],
                    "condition": cfg["condition"],
                    "scale": float(scale),
                    **{
                        key: (bool(v[k]) if key == "diverged" else float(v[k]))
                        for key, v in value.items()
                        if key != "peak_edot"
                    },
                }
            )
    sweep = pd.DataFrame(rows).sort_values(["config", "scale"], ignore_index=True)
    say(f"adaptation: supervisor sweep, {len(sweep)} runs in {len(configs)} simulations")
    pso_rows = []
    if b.pso_iters > 0:
        model = cached_robot(robot)
        sc = cached_scenario(robot, "disturbance-1", b.duration)
        for name in ("afsmc", "fsmc"):
            r = tune(
                name,
                sc,
                model,
                n_particles=b.pso_particles,
                iters=b.pso_iters,
                seed=seed,
                executor=executor,
            )
            gains = {
                f"{g}": float(np.mean(np.asarray(r.best_gains[g], dtype=float)))
                for g in ("kp", "ki", "kd")
            }
            pso_rows.append(
                {
                    "controller": name,
                    "best_itae": float(r.best_cost),
                    "particles": b.pso_particles,
                    "iters": b.pso_iters,
                    "seed": seed,
                    **{f"mean_{g}": v for g, v in gains.items()},
                }
            )
            say(f"adaptation: PSO {name} best ITAE {r.best_cost:.4g}")
    pso = pd.DataFrame(
        pso_rows,
        columns=[
            "controller",
            "best_itae",
            "particles",
            "iters",
            "seed",
            "mean_kp",
            "mean_ki",
            "mean_kd",
        ],
    )
    model = cached_robot(robot)
    unit = gain_scale(model, cached_scenario(robot, "disturbance-1", b.duration).reference)
    scale = [1.0] * model.n if unit is None else [float(x) for x in unit]
    return AdaptationStudy(sweep, pso, ref, time.perf_counter() - start, b, scale)


# ------------------------------------------------------------------------------ the verdict
def best_against_fixed(sweep):
    """Per condition and scale: the best AFSMC configuration against the best fixed-gain FSMC
    of the same gain range, and against FSMC at the middle of it.

    Parameters
    ----------
    sweep : pandas.DataFrame
        :attr:`AdaptationStudy.sweep`.

    Returns
    -------
    pandas.DataFrame
        ``condition``, ``scale``, ``kf_min``, ``kf_max``, ``afsmc_best`` (ITAE), its ``factor``
        and ``preset``, ``fsmc_best`` and its ``kf``, ``fsmc_mid``, ``ratio_best``
        (afsmc_best / fsmc_best), ``ratio_mid``.
    """
    import pandas as pd

    ok = sweep[~sweep["diverged"]]
    out = []
    for (cond, scale, lo, hi), sub in ok.groupby(
        ["condition", "scale", "kf_min", "kf_max"], sort=False
    ):
        a = sub[sub["controller"] == "afsmc"]
        f = sub[sub["controller"] == "fsmc"]
        if a.empty or f.empty:
            continue
        ai, fi = a["itae"].idxmin(), f["itae"].idxmin()
        mid = f[np.isclose(f["kf"], 0.5 * (lo + hi))]["itae"]
        out.append(
            {
                "condition": cond,
                "scale": scale,
                "kf_min": lo,
                "kf_max": hi,
                "afsmc_best": a.loc[ai, "itae"],
                "factor": a.loc[ai, "factor"],
                "preset": a.loc[ai, "preset"],
                "fsmc_best": f.loc[fi, "itae"],
                "fsmc_kf": f.loc[fi, "kf"],
                "fsmc_mid": float(mid.iloc[0]) if len(mid) else math.nan,
            }
        )
    frame = pd.DataFrame(out)
    if len(frame):
        frame["ratio_best"] = frame["afsmc_best"] / frame["fsmc_best"]
        frame["ratio_mid"] = frame["afsmc_best"] / frame["fsmc_mid"]
    return frame


def best_overall(sweep):
    """Per condition and scale: the best AFSMC of every configuration tried (universe, preset,
    range) against the best FSMC of every fixed gain tried.

    Parameters
    ----------
    sweep : pandas.DataFrame
        :attr:`AdaptationStudy.sweep`.

    Returns
    -------
    pandas.DataFrame
        ``condition``, ``scale``, ``afsmc_best`` with its ``factor``, ``preset``, ``kf_min``,
        ``kf_max``; ``fsmc_best`` with its ``kf``; ``ratio`` (afsmc_best / fsmc_best).
    """
    import pandas as pd

    ok = sweep[~sweep["diverged"]]
    out = []
    for (cond, scale), sub in ok.groupby(["condition", "scale"], sort=False):
        a = sub[sub["controller"] == "afsmc"]
        f = sub[sub["controller"] == "fsmc"]
        if a.empty or f.empty:
            continue
        ai, fi = a["itae"].idxmin(), f["itae"].idxmin()
        out.append(
            {
                "condition": cond,
                "scale": scale,
                "afsmc_best": a.loc[ai, "itae"],
                "factor": a.loc[ai, "factor"],
                "preset": a.loc[ai, "preset"],
                "kf_min": a.loc[ai, "kf_min"],
                "kf_max": a.loc[ai, "kf_max"],
                "fsmc_best": f.loc[fi, "itae"],
                "kf": f.loc[fi, "kf"],
            }
        )
    frame = pd.DataFrame(out)
    if len(frame):
        frame["ratio"] = frame["afsmc_best"] / frame["fsmc_best"]
    return frame


def verdict(campaign) -> str:
    """Where AFSMC beats FSMC (ITAE lower by more than :data:`TIE`) and by how much, or that it
    does nowhere: one paragraph, every number from the campaign's and the study's tables.

    Parameters
    ----------
    campaign : armfuzzy.studies.robustness.Campaign
    """
    from .campaign_table import paired_ratio

    parts = []
    t = campaign.table
    # Noise-free runs: the question is the supervisor's, not how each law takes sensor noise
    # (summary.md's sensor-noise section).
    p = paired_ratio(t[t["sensor_noise"] == 0]).dropna(subset=["ratio"])
    wins = p[p["ratio"] < 1 - TIE]
    if len(p):
        if len(wins):
            w = wins.loc[wins["ratio"].idxmin()]
            parts.append(
                f"In the campaign (default gains, noise-free) AFSMC has a lower ITAE than FSMC in "
                f"{len(wins)} of {len(p)} paired conditions (families: "
                f"{', '.join(sorted(wins['family'].unique()))}), at best by "
                f"{100 * (1 - w['ratio']):.1f} % ({w['family']}, {w['scenario']}, disturbance "
                f"x{w['disturbance_scale']:g}, plant masses x{w['payload_scale']:g}, model error "
                f"x{w['model_error']:.3g}: ITAE {w['afsmc']:.4g} vs {w['fsmc']:.4g}); it is worse "
                f"by more than {100 * TIE:g} % in {int((p['ratio'] > 1 + TIE).sum())}."
            )
        else:
            parts.append(
                f"In the campaign (default gains, noise-free) AFSMC's ITAE is nowhere lower "
                f"than FSMC's by more than {100 * TIE:g} % ({len(p)} paired conditions; "
                f"ratio AFSMC/FSMC "
                f"{p['ratio'].min():.3f} ... {p['ratio'].max():.3f})."
            )
    a = campaign.adaptation
    if a is not None and len(a.sweep):
        bf = best_against_fixed(a.sweep)
        if len(bf):
            beat_best = bf[bf["ratio_best"] < 1 - TIE]
            beat_mid = bf[bf["ratio_mid"] < 1 - TIE]
            text = (
                f"Supervisor sweep (universes x{', x'.join(f'{f:g}' for f in a.budget.factors)} "
                f"of the errors the loop sees, presets {', '.join(a.budget.presets)}, "
                f"{len(a.budget.gain_ranges)} gain range(s)): the best AFSMC beats the best "
                f"fixed-gain FSMC of its range in {len(beat_best)} of {len(bf)} conditions"
            )
            if len(beat_best):
                w = beat_best.loc[beat_best["ratio_best"].idxmin()]
                text += (
                    f", at best by {100 * (1 - w['ratio_best']):.1f} % ({w['condition']} "
                    f"x{w['scale']:g}, range {w['kf_min']:g}-{w['kf_max']:g} N m)"
                )
            text += (
                f"; it beats FSMC at the middle of its range in {len(beat_mid)} of {len(bf)} "
                f"(ratio best AFSMC / mid FSMC {bf['ratio_mid'].min():.3f} ... "
                f"{bf['ratio_mid'].max():.3f})"
            )
            bo = best_overall(a.sweep)
            n_af = a.sweep.loc[a.sweep["controller"] == "afsmc", "config"].nunique() // len(
                CONDITIONS
            )
            n_gains = a.sweep.loc[a.sweep["controller"] == "fsmc", "kf"].nunique()
            wins = bo[bo["ratio"] < 1 - TIE]
            losses = bo[bo["ratio"] > 1 + TIE]
            text += (
                f". Best of all {n_af} AFSMC configurations against the best of all {n_gains} "
                f"fixed FSMC gains, per condition: AFSMC wins in {len(wins)} of {len(bo)}"
            )
            if len(wins):
                w = wins.loc[wins["ratio"].idxmin()]
                text += (
                    f", at best by {100 * (1 - w['ratio']):.1f} % ({w['condition']} "
                    f"x{w['scale']:g}: ITAE {w['afsmc_best']:.4g} with K_f in "
                    f"{w['kf_min']:g}-{w['kf_max']:g} N m vs {w['fsmc_best']:.4g} at "
                    f"K_f = {w['kf']:g})"
                )
            if len(losses):
                w = losses.loc[losses["ratio"].idxmax()]
                text += (
                    f"; loses in {len(losses)}, at worst by {100 * (w['ratio'] - 1):.1f} % "
                    f"({w['condition']} x{w['scale']:g}: {w['afsmc_best']:.4g} vs "
                    f"{w['fsmc_best']:.4g} at K_f = {w['kf']:g})"
                )
            text += "."
            parts.append(text)
    if a is not None and len(a.pso) == 2:
        pa = float(a.pso.loc[a.pso["controller"] == "afsmc", "best_itae"].iloc[0])
        pf = float(a.pso.loc[a.pso["controller"] == "fsmc", "best_itae"].iloc[0])
        ratio = pa / pf
        word = (
            "lower" if ratio < 1 - TIE else ("higher" if ratio > 1 + TIE else "equal (within 1 %)")
        )
        parts.append(
            f"PSO with equal budgets ({int(a.pso['particles'].iloc[0])} particles x "
            f"{int(a.pso['iters'].iloc[0])} iterations, seed {int(a.pso['seed'].iloc[0])}) on "
            f"Disturbance I: tuned AFSMC ITAE {pa:.4g} vs FSMC {pf:.4g} "
            f"(ratio {ratio:.3f}: {word})."
        )
    return " ".join(parts)


def summary_section(campaign) -> str:
    """The adaptation part of ``summary.md``: the supervisor sweep's comparison, the PSO and
    the verdict.

    Parameters
    ----------
    campaign : armfuzzy.studies.robustness.Campaign
    """
    a = campaign.adaptation
    ref = a.reference_errors
    lines = [
        "## The adaptation question",
        "",
        f"The default AFSMC on Disturbance I sees |e| <= {ref['peak_e']:.3g} rad and "
        f"|edot| <= {ref['peak_edot']:.3g} rad/s against a supervisor universe of "
        f"+-{DEFAULT_UNIVERSE:g}; the sweep sets the universe to multiples of these.",
        "",
    ]
    scale = a.gain_scale
    if scale is not None and any(x != 1.0 for x in scale):
        lines += [
            f"Gains below are on the thesis arm's scale (its default K = {THESIS_GAIN:g} N m): "
            f"on {campaign.robot} joint j ran with the value x "
            f"({', '.join(f'{x:.4g}' for x in scale)}), its default gain / {THESIS_GAIN:g}.",
            "",
        ]
    bf = best_against_fixed(a.sweep)
    if len(bf):
        lines += [
            "| condition | scale | K_f range [N m] | best AFSMC ITAE | its universe factor, "
            "preset | best fixed FSMC ITAE (K_f) | FSMC mid-range ITAE | best AFSMC / best FSMC |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for _, r in bf.iterrows():
            factor = "default" if math.isnan(r["factor"]) else f"x{r['factor']:g}"
            lines.append(
                f"| {r['condition']} | {r['scale']:g} | {r['kf_min']:g}-{r['kf_max']:g} | "
                f"{r['afsmc_best']:.4g} | {factor}, {r['preset']} | {r['fsmc_best']:.4g} "
                f"({r['fsmc_kf']:g}) | {r['fsmc_mid']:.4g} | {r['ratio_best']:.3f} |"
            )
        lines.append("")
    bo = best_overall(a.sweep)
    if len(bo):
        lines += [
            "Best of everything tried, per condition:",
            "",
            "| condition | scale | best AFSMC ITAE | its K_f range, universe factor, preset | "
            "best FSMC ITAE | its K_f [N m] | AFSMC / FSMC |",
            "|---|---|---|---|---|---|---|",
        ]
        for _, r in bo.iterrows():
            factor = "default" if math.isnan(r["factor"]) else f"x{r['factor']:g}"
            lines.append(
                f"| {r['condition']} | {r['scale']:g} | {r['afsmc_best']:.4g} | "
                f"{r['kf_min']:g}-{r['kf_max']:g}, {factor}, {r['preset']} | "
                f"{r['fsmc_best']:.4g} | {r['kf']:g} | {r['ratio']:.3f} |"
            )
        lines.append("")
    lines += ["**Verdict.** " + verdict(campaign), ""]
    return "\n".join(lines)
