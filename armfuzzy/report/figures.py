"""The reproduction's tables and figure lists, in one place for the CLI, the main job
(:func:`armfuzzy.report.reproduce.reproduce`) and the notebook
(``notebooks/thesis_reproduction.ipynb``).

* Tables: :func:`indices_table` (every index, one row per controller: the CLI's text table or
  Markdown), :func:`itae_table` (ITAE, one row per scenario), :func:`table5_2` and
  :func:`table5_2_markdown` (thesis Table 5.2 beside the measured ITAE).
* Figure lists: :data:`PER_CONTROLLER_FIGURES` (thesis Figs 5.1-5.19 with the thesis's captions and
  numbers), :data:`COMPARISON_FIGURES` (Figs 5.20-5.22), :func:`kf_figure_name` (K_f(t) of an
  AFSMC run, no thesis counterpart) and :data:`THESIS_FIGURE_NUMBERS` (every figure the thesis
  shows that is reproduced).
* Drawing: :func:`draw_figure` (one per-controller figure) and :func:`draw_kf`, so that the
  main job and the notebook write the same files with the same titles.
* The thesis-conditions variant of Figs 5.1-5.9: :func:`thesis_conditions` and
  :func:`transient_summary`.

The thesis prints one tool path only (Fig. 5.11, SMC); the FSMC and AFSMC paths the reproduction
also draws carry no thesis number (``number=None``) and say so in their titles.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from ..core.errors import InputError
from ..core.validation import choice
from ..sim.metrics import THESIS_ITAE_DISTURBANCE_1, settling_time

#: The indices of :func:`armfuzzy.sim.metrics.compute_indices` that the tables show, in order.
INDEX_COLUMNS = (
    "itae",
    "iae",
    "rmse",
    "peak_error",
    "settling_time",
    "chattering",
    "control_effort",
    "energy",
)

#: The three controllers the thesis compares (its Figs 5.1-5.22 and Table 5.2).
SLIDING = ("smc", "fsmc", "afsmc")


def _text_cell(value: object, width: int = 15) -> str:
    if isinstance(value, int | float):
        return f"{value:>{width}.5g}"
    return f"{'-' if value is None else str(value):>{width}}"


def _md_cell(value: object) -> str:
    if isinstance(value, int | float):
        return f"{value:.5g}"
    return "-" if value is None else str(value)


def indices_table(
    rows: Mapping[str, Mapping[str, object]],
    columns: Sequence[str] = INDEX_COLUMNS,
    fmt: str = "text",
) -> str:
    """One row per controller, one column per index.

    Parameters
    ----------
    rows : mapping of str to mapping
        Controller name to its indices (e.g. :func:`~armfuzzy.sim.metrics.compute_indices`); a
        missing
        or ``None`` index prints ``-``, ``inf`` prints ``inf``.
    columns : sequence of str
        Index names to show, in order (default :data:`INDEX_COLUMNS`, and their ``NAME_m``
        prismatic totals where the rows have them).
    fmt : {"text", "markdown"}
        Fixed-width text (the CLI's) or a Markdown table.

    Returns
    -------
    str
        The table, lines joined by newlines, no trailing newline.
    """
    choice(fmt, ("text", "markdown"), "fmt")
    if columns is INDEX_COLUMNS:  # an arm with prismatic joints: their totals beside (in m)
        extra = [f"{c}_m" for c in columns if any(f"{c}_m" in idx for idx in rows.values())]
        columns = [*columns, *extra]
    if fmt == "markdown":
        lines = ["| controller | " + " | ".join(columns) + " |", "|---" * (len(columns) + 1) + "|"]
        for name, idx in rows.items():
            cells = " | ".join(_md_cell(idx.get(c)) for c in columns)
            lines.append(f"| {name.upper()} | {cells} |")
        return "\n".join(lines)
    widths = [max(15, len(c) + 2) for c in columns]
    head = f"{'controller':<10}" + "".join(f"{c:>{w}}" for c, w in zip(columns, widths))
    lines = [head, "-" * len(head)]
    for name, idx in rows.items():
        cells = "".join(_text_cell(idx.get(c), w) for c, w in zip(columns, widths))
        lines.append(f"{name:<10}" + cells)
    return "\n".join(lines)


def _value(entry: object, index: str) -> float:
    value: Any = entry[index] if isinstance(entry, Mapping) else entry
    return float(value)


def itae_table(
    indices: Mapping[str, Mapping[str, object]],
    controllers: Sequence[str] | None = None,
    index: str = "itae",
) -> str:
    """Markdown table of one index, one row per scenario and one column per controller.

    Parameters
    ----------
    indices : mapping
        Scenario name to {controller: indices mapping or a number}.
    controllers : sequence of str, optional
        Columns, in order (default: the first scenario's controllers).
    index : str
        The index shown when the values are mappings (default ``"itae"``, rad s²).

    Returns
    -------
    str
        The Markdown table.
    """
    if not indices:
        raise InputError("itae_table needs at least one scenario, got none")
    names = list(controllers or next(iter(indices.values())))
    lines = [
        "| scenario | " + " | ".join(c.upper() for c in names) + " |",
        "|---" * (len(names) + 1) + "|",
    ]
    for scenario, row in indices.items():
        missing = [c for c in names if c not in row]
        if missing:
            raise InputError(f"itae_table: scenario {scenario!r} has no entry for {missing}")
        cells = " | ".join(f"{_value(row[c], index):.4g}" for c in names)
        lines.append(f"| {scenario} | {cells} |")
    return "\n".join(lines)


def table5_2(
    itae: Mapping[str, float], thesis: Mapping[str, float] = THESIS_ITAE_DISTURBANCE_1
) -> dict:
    """Thesis Table 5.2 beside the measured ITAE, as a JSON-ready dictionary.

    Parameters
    ----------
    itae : mapping of str to float
        Measured ITAE [rad s²] per controller under Disturbance I; must include ``"smc"`` (the
        ratios are to it) and every controller of ``thesis``.
    thesis : mapping of str to float
        The thesis's values (default SMC 10.02, FSMC 8.25, AFSMC 5.12).

    Returns
    -------
    dict
        ``armfuzzy`` and ``thesis`` (the values), ``ratio_to_smc`` and ``thesis_ratio_to_smc``,
        and ``sliding_order_best_first`` (the thesis's controllers sorted by measured ITAE; the
        thesis's order is afsmc, fsmc, smc).
    """
    missing = sorted({"smc", *thesis} - set(itae))
    if missing:
        raise InputError(f"table5_2: no measured ITAE for {missing}; got {sorted(itae)}")
    values = {c: float(v) for c, v in itae.items()}
    return {
        "armfuzzy": values,
        "thesis": dict(thesis),
        "ratio_to_smc": {c: v / values["smc"] for c, v in values.items()},
        "thesis_ratio_to_smc": {c: v / thesis["smc"] for c, v in thesis.items()},
        "sliding_order_best_first": sorted(thesis, key=lambda c: values[c]),
    }


def table5_2_markdown(
    itae: Mapping[str, float], thesis: Mapping[str, float] = THESIS_ITAE_DISTURBANCE_1
) -> str:
    """Markdown of :func:`table5_2`: a row per controller, then the sliding controllers' order.

    Parameters
    ----------
    itae : mapping of str to float
        Measured ITAE [rad s²] per controller under Disturbance I (as :func:`table5_2`).
    thesis : mapping of str to float
        The thesis's values.

    Returns
    -------
    str
        The table and one sentence comparing the orderings, newline-terminated.
    """
    doc = table5_2(itae, thesis)
    lines = [
        "| controller | ITAE armfuzzy [rad s^2] | ITAE thesis | ratio to SMC (armfuzzy) |"
        " ratio to SMC (thesis) |",
        "|---|---|---|---|---|",
    ]
    for c, value in doc["armfuzzy"].items():
        t = thesis.get(c)
        t_value = "-" if t is None else f"{t}"
        t_ratio = "-" if t is None else f"{doc['thesis_ratio_to_smc'][c]:.3g}"
        lines.append(
            f"| {c.upper()} | {value:.5g} | {t_value} | {doc['ratio_to_smc'][c]:.3g} | {t_ratio} |"
        )
    thesis_order = " < ".join(sorted(thesis, key=thesis.__getitem__))
    lines += [
        "",
        f"Sliding controllers from best to worst ITAE here: "
        f"{' < '.join(doc['sliding_order_best_first'])} (thesis: {thesis_order}).",
    ]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class ThesisFigure:
    """One figure of the reproduction and the thesis figure it stands for.

    Attributes
    ----------
    number : str or None
        The thesis's figure number (``"5.1"``); None where the thesis has no such figure.
    kind : str
        ``"tracking"``, ``"xy_path"``, ``"torque"``, ``"error"`` or ``"comparison"``.
    scenario : str
        The built-in scenario it shows.
    controller : str or None
        The controller (None for a comparison of several).
    caption : str
        The thesis's caption (or, without a thesis figure, what it shows).
    claim : str
        What the thesis says in numbers about it ("" where it gives none).
    """

    number: str | None
    kind: str
    scenario: str
    controller: str | None
    caption: str
    claim: str = ""

    @property
    def tag(self) -> str:
        """``5_01``-style file tag of the number (``_xy`` without a thesis number)."""
        if self.number is None:
            return "_xy" if self.kind == "xy_path" else "_extra"
        chapter, k = self.number.split(".")
        return f"{chapter}_{int(k):02d}"

    def filename(self, variant: str = "") -> str:
        """The PNG file name, e.g. ``fig5_01_smc_high-speed_tracking.png``.

        Parameters
        ----------
        variant : str
            Inserted before the extension (``"_thesis-conditions"``); "" for the default run.
        """
        who = self.controller if self.controller is not None else self.scenario
        if self.kind == "comparison":
            return f"fig{self.tag}_{self.scenario}_comparison{variant}.png"
        return f"fig{self.tag}_{who}_{self.scenario}_{self.kind}{variant}.png"

    def title(self, variant: str = "") -> str:
        """Figure title: what it shows, the thesis number and caption, and the thesis's numbers.

        Parameters
        ----------
        variant : str
            A note on the run's conditions appended to the first line ("" for the default run).
        """
        who = self.controller.upper() if self.controller else "all controllers"
        head = f"{who}, {self.scenario}: {self.kind.replace('_', ' ')}"
        if variant:
            head += f" ({variant})"
        if self.number is None:
            ref = f"no thesis figure: {self.caption}"
        else:
            ref = f"thesis Fig. {self.number} \u201c{self.caption}\u201d"
        if self.claim:
            ref += f"; thesis: {self.claim}"
        return f"{head}\n{ref}"


_HS_SMC = "e peaks -1.5 / -1.2 rad (j1 / j2), j3 overshoots 1.5 rad; settle 2 / 3 / 4 s"
_PER_CONTROLLER: list[ThesisFigure] = [
    ThesisFigure(
        "5.1", "tracking", "high-speed", "smc", "Conventional SMC joint tracking", _HS_SMC
    ),
    ThesisFigure("5.2", "torque", "high-speed", "smc", "Conventional SMC joint controlling torque"),
    ThesisFigure("5.3", "error", "high-speed", "smc", "CSMC joint tracking error", _HS_SMC),
    ThesisFigure(
        "5.4",
        "tracking",
        "high-speed",
        "fsmc",
        "FSMC joint trajectory tracking",
        "j2 within ±0.2 rad; j3 settles in 2.5 s (SMC: 4 s)",
    ),
    ThesisFigure("5.5", "torque", "high-speed", "fsmc", "FSMC controlling torque"),
    ThesisFigure(
        "5.6",
        "error",
        "high-speed",
        "fsmc",
        "FSMC tracking error",
        "j3 settles in 2.5 s (SMC: 4 s)",
    ),
    ThesisFigure("5.7", "tracking", "high-speed", "afsmc", "AFSMC joint trajectory tracking"),
    ThesisFigure("5.8", "torque", "high-speed", "afsmc", "AFSMC controlling torque"),
    ThesisFigure("5.9", "error", "high-speed", "afsmc", "AFSMC tracking error"),
    ThesisFigure("5.10", "tracking", "pick-and-place", "smc", "Conventional SMC position tracking"),
    ThesisFigure("5.11", "xy_path", "pick-and-place", "smc", "Conventional SMC xy-trajectory"),
    ThesisFigure("5.12", "torque", "pick-and-place", "smc", "Conventional SMC torque"),
    ThesisFigure("5.13", "error", "pick-and-place", "smc", "Conventional SMC tracking error"),
    ThesisFigure("5.14", "tracking", "pick-and-place", "fsmc", "FSMC joint position"),
    ThesisFigure(
        None,
        "xy_path",
        "pick-and-place",
        "fsmc",
        "the FSMC tool path (the thesis shows SMC's only, Fig. 5.11)",
    ),
    ThesisFigure("5.15", "torque", "pick-and-place", "fsmc", "FSMC torque"),
    ThesisFigure("5.16", "error", "pick-and-place", "fsmc", "FSMC tracking error"),
    ThesisFigure("5.17", "tracking", "pick-and-place", "afsmc", "AFSMC joint position"),
    ThesisFigure(
        None,
        "xy_path",
        "pick-and-place",
        "afsmc",
        "the AFSMC tool path (the thesis shows SMC's only, Fig. 5.11)",
    ),
    ThesisFigure("5.18", "torque", "pick-and-place", "afsmc", "AFSM torque"),
    ThesisFigure("5.19", "error", "pick-and-place", "afsmc", "AFSMC tracking error"),
]
#: Thesis Figs 5.1-5.19 (plus the FSMC/AFSMC tool paths, which have no thesis number), in order.
PER_CONTROLLER_FIGURES: tuple[ThesisFigure, ...] = tuple(_PER_CONTROLLER)

_ITAE_CLAIM = "ITAE SMC 10.02, FSMC 8.25, AFSMC 5.12 (Table 5.2)"
#: Thesis Figs 5.20-5.22: every controller compared on a robustness scenario.
COMPARISON_FIGURES: tuple[ThesisFigure, ...] = (
    ThesisFigure(
        "5.20",
        "comparison",
        "disturbance-1",
        None,
        "Compares the controllers' disturbance rejection performance",
        _ITAE_CLAIM,
    ),
    ThesisFigure(
        "5.21",
        "comparison",
        "disturbance-2",
        None,
        "Tracking performance a constant disturbance applied on the link",
    ),
    ThesisFigure(
        "5.22",
        "comparison",
        "payload",
        None,
        "Tracking performance with parametric uncertainty (payload variation)",
        "link masses x1.5 for 2 s <= t < 4 s (Table 5.1)",
    ),
)

#: Every thesis figure the reproduction draws (the notebook's text names each one).
THESIS_FIGURE_NUMBERS: tuple[str, ...] = (
    "2.1",
    "2.2",
    "3.3",
    "3.4",
    "3.5",
    "4.5",
    "4.7",
    "4.8",
    *(f"5.{k}" for k in range(1, 23)),
)


def figures_for(scenario: str, controller: str | None = None) -> tuple[ThesisFigure, ...]:
    """The figures of :data:`PER_CONTROLLER_FIGURES` and :data:`COMPARISON_FIGURES` for one
    scenario (and controller).

    Parameters
    ----------
    scenario : str
        A scenario name (``"high-speed"``...).
    controller : str, optional
        Only this controller's figures.
    """
    return tuple(
        f
        for f in (*PER_CONTROLLER_FIGURES, *COMPARISON_FIGURES)
        if f.scenario == scenario and (controller is None or f.controller == controller)
    )


def kf_figure_name(scenario: str, variant: str = "") -> str:
    """File name of the K_f(t) figure of the AFSMC run on ``scenario``: ``fig_kf_<scenario>.png``.

    Parameters
    ----------
    scenario : str
        The scenario name.
    variant : str
        Inserted before the extension ("" for the default run).
    """
    return f"fig_kf_{scenario}{variant}.png"


def draw_figure(
    fig: ThesisFigure, result, robot, out_dir, variant: str = "", note: str = ""
) -> str:
    """Draw one of :data:`PER_CONTROLLER_FIGURES` from a run; the main job and the notebook both
    call this, so their files and titles are the same.

    Parameters
    ----------
    fig : ThesisFigure
        Which figure (its kind picks the plot).
    result : SimulationResult
        The run of ``fig.controller`` on ``fig.scenario`` (or its variant).
    robot : RobotModel
        For the tool path's forward kinematics.
    out_dir : str or Path
        Existing folder to write into.
    variant : str
        File-name suffix (:meth:`ThesisFigure.filename`).
    note : str
        Title note (:meth:`ThesisFigure.title`).

    Returns
    -------
    str
        The file name written inside ``out_dir``.
    """
    from pathlib import Path

    from . import plotting  # matplotlib only when a figure is drawn

    path = Path(out_dir) / fig.filename(variant)
    title = fig.title(note)
    if fig.kind == "xy_path":
        plotting.plot_tool_path(result, robot, path, title)
    elif fig.kind == "tracking":
        plotting.plot_joint_series(result, "q", title, "q [rad]", path, reference="q_d")
    elif fig.kind == "torque":
        plotting.plot_joint_series(result, "tau", title, "τ [N·m]", path)
    elif fig.kind == "error":
        plotting.plot_joint_series(result, "e", title, "e [rad]", path)
    else:
        raise InputError(f"draw_figure draws per-controller figures, not {fig.kind!r}")
    return path.name


def draw_kf(
    result,
    scenario: str,
    out_dir,
    variant: str = "",
    note: str = "",
    kf_range: tuple[object, object] | None = None,
) -> dict:
    """Draw K_f(t) of an AFSMC run with its supervisor's range and say what range it used.

    Parameters
    ----------
    result : SimulationResult
        An AFSMC run.
    scenario : str
        Scenario name (file name and title).
    out_dir : str or Path
        Existing folder to write into.
    variant : str
        File-name suffix (:func:`kf_figure_name`).
    note : str
        Title note.
    kf_range : (kf_min, kf_max), float or (n,) N m, optional
        The range of the AFSMC that ran (``(ctrl.kf_min, ctrl.kf_max)``); default the thesis
        arm's defaults (4000, 7500).

    Returns
    -------
    dict
        ``figure`` (file name), ``kf_min``, ``kf_max`` [N m], and ``min_per_joint``,
        ``max_per_joint`` (the K_f the run used, lists).
    """
    from pathlib import Path

    from ..control.controllers import default_gains
    from .plotting import plot_kf

    if kf_range is None:
        gains = default_gains("afsmc")
        kf_range = (gains["kf_min"], gains["kf_max"])
    lo_j, hi_j = (np.asarray(cast(Any, x), dtype=float) for x in kf_range)
    kf = result.signal("K_f")
    span = (
        f"[{float(lo_j):g}, {float(hi_j):g}]"
        if lo_j.ndim == 0 and hi_j.ndim == 0
        else "per-joint ranges"
    )
    title = f"AFSMC, {scenario}{f' ({note})' if note else ''}: supervisor gain K_f(t)\n"
    title += f"thesis §4.4: K_f in {span} N·m, set online from (e, ė); no thesis figure"
    name = kf_figure_name(scenario, variant)
    plot_kf(result, lo_j, hi_j, Path(out_dir) / name, title)
    return {
        "figure": name,
        "kf_min": lo_j.tolist(),
        "kf_max": hi_j.tolist(),
        "min_per_joint": kf.min(axis=0).tolist(),
        "max_per_joint": kf.max(axis=0).tolist(),
    }


#: The initial joint angles [rad] of the thesis-conditions variant of Figs 5.1-5.9. The thesis
#: never prints its initial state; its Fig. 5.3 errors start at -1.5, -1.2 and -1.5 rad, and the
#: high-speed reference starts at q_d(0) = 0, so the plant started at q(0) = -e(0).
THESIS_CONDITIONS_Q0 = (1.5, 1.2, 1.5)
#: File-name suffix of the thesis-conditions figures.
THESIS_CONDITIONS_VARIANT = "_thesis-conditions"


def thesis_conditions(scenario, q0: Sequence[float] = THESIS_CONDITIONS_Q0):
    """The scenario started away from its reference, as the thesis's Figs 5.1-5.9 evidently were.

    With q(0) = q_d(0) (the built-in scenarios) the sliding controllers hold s near 0 from the
    first tick and the errors stay near 1e-3 rad; started at ``q0`` they show the reaching phase,
    the overshoot and the seconds of settling the thesis describes.

    Parameters
    ----------
    scenario : Scenario
        Usually the high-speed scenario (:func:`armfuzzy.studies.scenarios.get_scenario`).
    q0 : sequence of float, rad
        Initial joint angles, one per joint (default :data:`THESIS_CONDITIONS_Q0`); v(0) stays 0.

    Returns
    -------
    Scenario
        A copy of ``scenario`` with ``q0`` set and ``-thesis-conditions`` appended to its name.
    """
    q = np.asarray(q0, dtype=float)
    if q.ndim != 1 or not np.all(np.isfinite(q)):
        raise InputError(f"thesis_conditions: q0 must be a finite (n,) vector, got {q0!r}")
    return scenario.with_(q0=q, name=f"{scenario.name}-thesis-conditions")


def transient_summary(result, band: float = 0.05) -> dict[str, list[float]]:
    """The numbers the thesis quotes for a transient, per joint.

    Parameters
    ----------
    result : SimulationResult
        One (unbatched) run.
    band : float, rad
        Settling band: the time after which |e| stays within it (default 0.05 rad, about 3 % of
        the thesis's 1.5 rad initial errors).

    Returns
    -------
    dict
        ``initial_error`` e(0), ``peak_error`` max |e|, ``overshoot`` (the largest error of the
        sign opposite to e(0), 0 if none) [rad], and ``settling_time`` [s] (``inf`` if the run
        ends outside the band), each a list with one value per joint.
    """
    e = np.asarray(result.e)
    if e.ndim != 2:
        raise InputError(f"transient_summary takes one run, got errors of shape {e.shape}")
    e0 = e[0]
    sign = np.where(e0 == 0, 1.0, np.sign(e0))
    overshoot = np.maximum(0.0, (-sign * e).max(axis=0))
    settle = settling_time(result, band=band, per_joint=True)
    return {
        "initial_error": e0.tolist(),
        "peak_error": np.abs(e).max(axis=0).tolist(),
        "overshoot": overshoot.tolist(),
        "settling_time": settle.tolist(),
    }


def open_loop_energy_check(run, robot) -> dict[str, float]:
    """What the energy of an open-loop run (thesis Figs 3.3-3.5) says, by the kind of run.

    With τ = 0 and no friction the energy is conserved, and its change is the integrator's
    drift. With a constant torque the energy changes by the torque's work W(t) = τ·(q(t) − q(0))
    (exact for a constant τ), so the change is not drift: the check is the energy balance
    E(t) − E(0) − W(t), which is the integrator's error there.

    Parameters
    ----------
    run : VerificationRun
        One run of :func:`armfuzzy.studies.verification.run_open_loop_verification`.
    robot : RobotModel
        The model it ran on (for :meth:`~armfuzzy.robot.model.RobotModel.energy`).

    Returns
    -------
    dict
        τ = 0: ``{"energy_drift_J": max |E(t) − E(0)|}``. Otherwise ``work_by_torque_J`` (W at the
        end), ``energy_change_J`` (E(T) − E(0)) and ``energy_balance_error_J``
        (max |E(t) − E(0) − W(t)|), all in J.
    """
    res = run.result
    tau = np.asarray(run.torque, dtype=float)
    energy = np.asarray(robot.energy(res.q, res.v), dtype=float)
    if not np.any(tau):
        return {"energy_drift_J": float(np.abs(energy - energy[0]).max())}
    work = (res.q - res.q[0]) @ tau
    return {
        "work_by_torque_J": float(work[-1]),
        "energy_change_J": float(energy[-1] - energy[0]),
        "energy_balance_error_J": float(np.abs(energy - energy[0] - work).max()),
    }
