"""Matplotlib figures of results (always the non-interactive Agg backend when saving)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..core.errors import InputError  # noqa: E402
from ..core.files import atomic_output  # noqa: E402
from ..sim.metrics import joint_units  # noqa: E402
from ..sim.result import SimulationResult  # noqa: E402

if TYPE_CHECKING:
    from ..studies.realism_comparison import RealismComparison
    from ..studies.tuning import TuningResult

#: Joint colours: none of them a controller's (REGISTRY colours are tab:red, blue, green, orange,
#: purple, grey), so a torque panel's joints never read as controllers.
JOINT_COLOURS = ("#000000", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#393b79")
#: A controller whose error peaks above this many times the median peak is drawn off scale.
OFF_SCALE_FACTOR = 4.0


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    formats = fig.canvas.get_supported_filetypes()
    if path.suffix.lower().lstrip(".") not in formats:
        plt.close(fig)
        raise InputError(
            f"figure {path}: the extension {path.suffix or '(none)'} is not a figure format; "
            f"use one of {', '.join('.' + f for f in sorted(formats))}"
        )
    try:
        with atomic_output(path) as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)
    return path


def _for_joint(label: str, unit: str) -> str:
    """An axis label in a prismatic joint's units (m for rad, N for N·m)."""
    if unit != "m":
        return label
    return label.replace("N·m", "N").replace("rad", "m")


def plot_joint_series(
    result: SimulationResult,
    series: str,
    title: str,
    ylabel: str,
    path: str | Path,
    reference: str | None = None,
) -> Path:
    """One panel per joint of ``series`` (``"q"``, ``"tau"``, ``"e"``...) against time."""
    data = (
        getattr(result, series) if series in ("q", "v", "tau", "tau_d") else result.signal(series)
    )
    n = data.shape[-1]
    units = joint_units(result)
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.9 * n + 0.6), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(result.t, data[:, j], color=JOINT_COLOURS[j % 6], lw=1.2, label=f"joint {j + 1}")
        if reference is not None:
            ax.plot(result.t, result.signal(reference)[:, j], "k--", lw=1.0, label="reference")
        ax.set_ylabel(_for_joint(ylabel, units[j]))
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].set_title(title)
    return _save(fig, path)


def plot_open_loop(runs: Mapping[str, SimulationResult], path: str | Path) -> Path:
    """Thesis Fig. 3.3-3.5: joint angles of the open-loop runs, one column per torque case, in
    the thesis's order (τ = 0, τ1 = +20, τ1 = −20 N·m), each titled with its thesis figure and
    the measured θ1 at the end."""
    fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 3.9), squeeze=False, sharey=True)
    for k, (ax, (name, res)) in enumerate(zip(axes[0], runs.items())):
        for j in range(res.n_joints):
            ax.plot(res.t, np.rad2deg(res.q[:, j]), color=JOINT_COLOURS[j % 6], label=f"θ{j + 1}")
        start, end = np.rad2deg(res.q[0, 0]), np.rad2deg(res.q[-1, 0])
        ax.set_title(
            f"thesis Fig. 3.{3 + k}: {name} N·m\nθ1 {start:.0f}° → {end:.0f}° at {res.t[-1]:g} s",
            fontsize=10,
        )
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("joint angle [deg]")
    axes[0, 0].legend()
    fig.suptitle(
        "open loop from the thesis's θ(0), θ̇(0) = 0 (§3.4): gravity, not the 20 N·m, sets θ1",
        y=1.03,
    )
    return _save(fig, path)


def _axis_name(var, unit: str | None) -> str:
    return f"{var.name} [{unit}]" if unit else var.name


def plot_membership_functions(
    system, path: str | Path, title: str | None = None, units: Sequence[str] | None = None
) -> Path:
    """Membership functions of both inputs and the output of a :class:`MamdaniSystem`
    (thesis Fig. 4.7 for the FSMC, Fig. 4.8 for the AFSMC supervisor); ``units`` label the
    inputs' and the output's axes."""
    variables = (*system.inputs, system.output)
    labels: tuple[str | None, ...] = tuple(units) if units is not None else (None,) * 3
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.2))
    for i, (ax, var) in enumerate(zip(axes, variables)):
        lo, hi = var.universe
        x = np.linspace(lo, hi, 601)
        mu = var.membership(x)
        for k, label in enumerate(var.labels):
            ax.plot(x, mu[:, k], lw=1.4)
            ax.text(var.centres[k], 1.04, label, ha="center", fontsize=8)
        ax.set_ylim(0, 1.15)
        ax.set_xlim(lo, hi)
        ax.set_xlabel(_axis_name(var, labels[i]))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("membership μ")
    fig.suptitle(title or f"{system.name}: membership functions", y=1.03)
    return _save(fig, path)


def plot_control_surface(
    system,
    path: str | Path,
    title: str | None = None,
    n: int = 81,
    units: Sequence[str] | None = None,
) -> Path:
    """The defuzzified output over both inputs' universes (thesis Fig. 4.5, 4.8); ``units``
    label the inputs' and the output's axes."""
    names = [
        _axis_name(var, unit)
        for var, unit in zip(
            (*system.inputs, system.output), tuple(units) if units is not None else (None,) * 3
        )
    ]
    (lo1, hi1), (lo2, hi2) = (v.universe for v in system.inputs)
    s1, s2 = system.input_scales
    x = np.linspace(lo1, hi1, n) / s1
    y = np.linspace(lo2, hi2, n) / s2
    X, Y = np.meshgrid(x, y, indexing="ij")
    Z = system(X, Y)
    fig = plt.figure(figsize=(7, 5.2))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(X, Y, Z, cmap="viridis", linewidth=0, antialiased=True)
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    ax.set_zlabel(names[2])
    ax.view_init(elev=28, azim=-130)
    ax.set_title(title or f"{system.name}: control surface")
    return _save(fig, path)


def controller_colour(name: str, default: str | None = None) -> str | None:
    """The plot colour of a registered controller
    (:data:`armfuzzy.control.controllers.REGISTRY`)."""
    from ..control.controllers import REGISTRY

    spec = REGISTRY.get(name)
    return spec.colour if spec is not None else default


def plot_tool_path(result: SimulationResult, robot, path: str | Path, title: str) -> Path:
    """The tool's (x, y) path in the arm plane, actual against reference (thesis Fig. 5.11 for
    SMC; the thesis draws no other controller's)."""
    actual = robot.fk(result.q)
    ref = robot.fk(result.signal("q_d"))
    fig, ax = plt.subplots(figsize=(5.5, 5))
    # The reference on top, thin and dashed over the wider actual path, so that where the two
    # coincide both stay visible.
    ax.plot(actual[:, 0], actual[:, 1], color="tab:red", lw=3.0, alpha=0.45, label="actual")
    ax.plot(ref[:, 0], ref[:, 1], "k--", lw=1.0, label="reference", zorder=3)
    ax.plot(actual[0, 0], actual[0, 1], "o", color="tab:red", ms=6, label="start (actual)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title)
    return _save(fig, path)


#: Line styles by position in a comparison, so that controllers whose curves coincide (FSMC and
#: AFSMC usually do) stay distinguishable where their colours overlap.
LINE_STYLES = ("-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1)))


def _error_limit(peaks: Mapping[str, float]) -> tuple[float | None, list[str]]:
    """A symmetric error axis limit that shows the controllers alike, and those left off it:
    any whose peak is above :data:`OFF_SCALE_FACTOR` times the median peak."""
    values = np.array(list(peaks.values()), dtype=float)
    if values.size < 3 or not np.all(np.isfinite(values)):
        return None, []
    median = float(np.median(values))
    off = [name for name, peak in peaks.items() if peak > OFF_SCALE_FACTOR * median > 0]
    if not off:
        return None, []
    kept = max(peak for name, peak in peaks.items() if name not in off)
    return 1.3 * kept, off


def plot_comparison(
    results: Mapping[str, SimulationResult],
    path: str | Path,
    title: str,
    windows: Sequence[tuple[float, float, str]] = (),
) -> Path:
    """Several controllers on one scenario (thesis Fig. 5.20-5.22).

    Top: one row per joint, tracking q against q_d (left) and the error e (right), every
    controller in its registry colour and its own line style. An error panel is scaled to the
    controllers that err alike: one whose peak is more than :data:`OFF_SCALE_FACTOR` times the
    median (PID under Disturbance I) runs off it, named with its peak in the panel. Then the
    disturbance τ_d, when the run has one. Below: one torque panel per controller (all joints,
    in :data:`JOINT_COLOURS`, none a controller's; each panel on its own scale), so that a
    chattering controller's band does not hide the others. ``windows`` are shaded in every
    panel (a payload carried, a step applied). The legend sits above the panels.

    Parameters
    ----------
    results : mapping of str to SimulationResult
        Controller name to its (unbatched) run, all on the same scenario.
    path : str or Path
        The image file to write.
    title : str
        Figure title.
    windows : sequence of (start s, stop s, label)
        Time windows to shade.

    Returns
    -------
    Path
        ``path``.
    """
    if not isinstance(results, Mapping) or not results:
        raise InputError(
            f"plot_comparison takes a non-empty mapping of controller names to results, got "
            f"{type(results).__name__} {results!r}"[:200]
        )
    first = next(iter(results.values()))
    n = first.n_joints
    k = len(results)
    disturbed = [r for r in results.values() if np.any(r.tau_d)]
    d_rows = 1 if disturbed else 0
    fig = plt.figure(figsize=(12, 2.0 * n + 1.5 * (k + d_rows) + 1.2))
    grid = fig.add_gridspec(
        n + d_rows + k, 2, height_ratios=[1.35] * n + [1.0] * (d_rows + k), hspace=0.45
    )
    track = [fig.add_subplot(grid[j, 0]) for j in range(n)]
    error = [fig.add_subplot(grid[j, 1], sharex=track[0]) for j in range(n)]
    dist_ax = fig.add_subplot(grid[n, :], sharex=track[0]) if disturbed else None
    torque = [fig.add_subplot(grid[n + d_rows + i, :], sharex=track[0]) for i in range(k)]
    ref = first.signal("q_d")
    units = joint_units(first)
    for j in range(n):
        track[j].plot(first.t, ref[:, j], color="k", lw=1.6, alpha=0.35, label="reference q_d")
    for i, (name, res) in enumerate(results.items()):
        colour, style = controller_colour(name), LINE_STYLES[i % len(LINE_STYLES)]
        for j in range(n):
            track[j].plot(res.t, res.q[:, j], lw=1.0, ls=style, color=colour, label=name.upper())
            error[j].plot(res.t, res.e[:, j], lw=1.0, ls=style, color=colour)
        ax = torque[i]
        for j in range(n):
            ax.plot(res.t, res.tau[:, j], lw=0.6, color=JOINT_COLOURS[j % 6], label=f"τ{j + 1}")
        prismatic = [str(j + 1) for j, u in enumerate(units) if u == "m"]
        ax.set_ylabel(f"τ [N·m; N: {', '.join(prismatic)}]" if prismatic else "τ [N·m]")
        ax.text(
            1.005,
            0.5,
            name.upper(),
            transform=ax.transAxes,
            color=colour,
            va="center",
            fontweight="bold",
        )
    for j in range(n):
        track[j].set_ylabel(f"q{j + 1} [{units[j]}]")
        error[j].set_ylabel(f"e{j + 1} [{units[j]}]")
        peaks = {name: float(np.abs(r.e[:, j]).max()) for name, r in results.items()}
        limit, off = _error_limit(peaks)
        if limit is not None:
            error[j].set_ylim(-limit, limit)
            error[j].text(
                0.99,
                0.95,
                "off scale: " + ", ".join(f"{c.upper()} (peak {peaks[c]:.3g})" for c in off),
                transform=error[j].transAxes,
                ha="right",
                va="top",
                fontsize=7,
                bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"},
            )
    if dist_ax is not None:
        tau_d = disturbed[0].tau_d
        for j in range(n):
            dist_ax.plot(disturbed[0].t, tau_d[:, j], lw=1.0, color=JOINT_COLOURS[j % 6])
        dist_ax.set_ylabel("τ_d [N·m]")
        dist_ax.text(
            1.005, 0.5, "disturbance", transform=dist_ax.transAxes, va="center", fontsize=8
        )
    panels = [*track, *error, *torque, *([dist_ax] if dist_ax is not None else [])]
    for ax in panels:
        ax.grid(alpha=0.3)
        for start, stop, _ in windows:
            ax.axvspan(start, stop, color="#f2c14e", alpha=0.18, lw=0)
    torque[-1].set_xlabel("time [s]")
    handles, labels = track[0].get_legend_handles_labels()
    joint_handles, joint_labels = torque[0].get_legend_handles_labels()
    extra_handles: list = []
    extra_labels: list[str] = []
    if windows:
        from matplotlib.patches import Patch

        for label in dict.fromkeys(w[2] for w in windows):
            extra_handles.append(Patch(color="#f2c14e", alpha=0.35))
            extra_labels.append(label)
    top = 1.0 - 1.1 / fig.get_figheight()
    fig.subplots_adjust(top=top)
    fig.legend(
        list(handles) + list(joint_handles) + extra_handles,
        labels + [f"{lab} (torque, disturbance panels)" for lab in joint_labels] + extra_labels,
        loc="lower center",
        bbox_to_anchor=(0.5, top + 0.2 / fig.get_figheight()),
        ncol=min(len(labels) + n + len(extra_labels), 6),
        fontsize=8,
        frameon=False,
    )
    fig.suptitle(title, y=1.0)
    return _save(fig, path)


def plot_phase_portrait(
    result: SimulationResult, path: str | Path, title: str, joint: int = 0
) -> Path:
    """The controller's own sliding surface s = ė + K_p e + K_i ∫e for one joint (thesis Fig. 2.2).

    Left: s(t) on a symmetric-log scale, the reaching phase (|s| large) then sliding (|s| near
    0). Right: the phase portrait in the surface's coordinates, ė against z = K_p e + K_i ∫e,
    where the surface s = 0 is exactly the line ė = −z. ``z`` is the recorded ``s`` minus the
    recorded ``edot``, so the figure shows the surface the controller used, whatever its gains.

    Parameters
    ----------
    result : SimulationResult
        A run of a sliding controller (records ``s`` and ``edot``).
    path : str or Path
        The image file to write.
    title : str
        Figure title.
    joint : int
        0-based joint index.

    Returns
    -------
    Path
        ``path``.
    """
    s = result.signal("s")[:, joint]
    ed = result.signal("edot")[:, joint]
    z = s - ed
    fig, (ax_s, ax_p) = plt.subplots(1, 2, figsize=(12, 4.5))
    ax_s.plot(result.t, s, lw=0.8, color="tab:red")
    ax_s.set_yscale("symlog", linthresh=max(1e-4, float(np.abs(s).max()) * 1e-4))
    ax_s.axhline(0.0, color="k", lw=0.8)
    ax_s.set_xlabel("time [s]")
    ax_s.set_ylabel(f"s{joint + 1} [rad/s]")
    ax_s.set_title("surface value s(t): reaching, then sliding")
    ax_s.grid(alpha=0.3)
    ax_p.plot(z, ed, lw=0.8, color="tab:red", label="trajectory")
    span = np.linspace(min(z.min(), -0.05), max(z.max(), 0.05), 50)
    ax_p.plot(span, -span, "k--", lw=1.0, label="surface s = 0:  ė = −z")
    ax_p.plot(z[0], ed[0], "o", color="tab:red", label="start")
    ax_p.set_xlabel(f"z{joint + 1} = K_p e + K_i ∫e [rad/s]")
    ax_p.set_ylabel(f"ė{joint + 1} [rad/s]")
    ax_p.grid(alpha=0.3)
    ax_p.legend(fontsize=8, loc="best")
    ax_p.set_title("phase portrait in the surface's coordinates")
    fig.suptitle(title, y=1.02)
    return _save(fig, path)


def plot_kf(
    result: SimulationResult,
    kf_min: float | np.ndarray,
    kf_max: float | np.ndarray,
    path: str | Path,
    title: str,
) -> Path:
    """AFSMC gain K_f(t) per joint with the supervisor's range [kf_min, kf_max] drawn.

    Parameters
    ----------
    result : SimulationResult
        An AFSMC run (records ``K_f``, ``(T, n)`` N·m).
    kf_min, kf_max : float or (n,) array, N·m
        The supervisor's output range.
    path : str or Path
        The image file to write.
    title : str
        Figure title.

    Returns
    -------
    Path
        ``path``.
    """
    kf = result.signal("K_f")
    n = kf.shape[-1]
    lo = np.broadcast_to(np.asarray(kf_min, dtype=float), (n,))
    hi = np.broadcast_to(np.asarray(kf_max, dtype=float), (n,))
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.9 * n + 0.8), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(result.t, kf[:, j], color=JOINT_COLOURS[j % 6], lw=1.0)
        for bound, label in ((lo[j], "kf_min"), (hi[j], "kf_max")):
            ax.axhline(bound, color="k", ls="--", lw=0.9)
            ax.text(
                1.005,
                bound,
                f"{label} {bound:g}",
                transform=ax.get_yaxis_transform(),
                va="center",
                fontsize=8,
            )
        pad = 0.05 * (hi[j] - lo[j])
        ax.set_ylim(lo[j] - pad, hi[j] + pad)
        used = f"used {kf[:, j].min():.0f}–{kf[:, j].max():.0f} N·m"
        ax.set_ylabel(f"K_f{j + 1} [N·m]")
        ax.text(1.005, 0.5, used, transform=ax.transAxes, va="center", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].set_title(title)
    return _save(fig, path)


def plot_itae_table(
    itae: Mapping[str, float], thesis: Mapping[str, float], path: str | Path, title: str
) -> Path:
    """Bar chart of ITAE per controller beside the thesis's values (Table 5.2). The measured
    values span decades (PID ~100x FSMC): a log axis, each bar labelled with its value."""
    names = list(itae)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    values = [itae[k] for k in names]
    bars = axes[0].bar(
        [k.upper() for k in names],
        values,
        color=[controller_colour(k, "tab:gray") for k in names],
    )
    positive = [v for v in values if v > 0 and math.isfinite(v)]
    if positive and max(positive) > 10 * min(positive):
        axes[0].set_yscale("log")
        axes[0].set_ylim(min(positive) / 3, max(positive) * 3)
    axes[0].bar_label(bars, labels=[f"{v:.3g}" for v in values], fontsize=8, padding=2)
    axes[0].set_title("armfuzzy (measured)")
    axes[0].set_ylabel("ITAE [rad·s²]")
    keys = [k for k in names if k in thesis]
    axes[1].bar(
        [k.upper() for k in keys],
        [thesis[k] for k in keys],
        color=[controller_colour(k, "tab:gray") for k in keys],
    )
    axes[1].set_title("thesis Table 5.2 (MATLAB, unpublished gains)")
    for ax in axes:
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(title, y=1.02)
    return _save(fig, path)


def plot_tuning_history(
    histories: Mapping[str, TuningResult], path: str | Path, title: str
) -> Path:
    """PSO convergence (thesis Appendix A): global best ITAE per iteration, and every particle's
    cost as dots, for each tuned controller (``TuningResult`` values)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, result in histories.items():
        colour = controller_colour(name)
        iters = np.arange(1, len(result.cost_history) + 1)
        ax.plot(iters, result.cost_history, "-o", color=colour, ms=4, label=f"{name.upper()} best")
        for k, costs in enumerate(result.iteration_costs, 1):
            finite = [c for c in costs if c < result.settings.get("penalty", np.inf)]
            ax.plot([k] * len(finite), finite, ".", color=colour, alpha=0.25, ms=4)
    ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("ITAE [rad·s²]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(title)
    return _save(fig, path)


def plot_realism_torques(comparison: RealismComparison, path=None, member: int = 0):
    """One panel per controller: each joint's applied torque under realism (seed
    ``seeds[member]``) under the ideal run's (thin black); returns the file's path, or the
    matplotlib Figure when ``path`` is None (for a notebook).

    Parameters
    ----------
    comparison : RealismComparison
        From :func:`compare_under_realism`.
    path : str or Path, optional
        The image file (format from the extension); None: return the figure, unsaved.
    member : int
        Which seed of the batch to draw.
    """
    names = list(comparison.realistic)
    cols = 2 if len(names) > 1 else 1
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(6.5 * cols, 3.0 * rows + 0.6), squeeze=False, constrained_layout=True
    )
    for ax, name in zip(axes.ravel(), names):
        real = comparison.realistic[name].member(member)
        ideal = comparison.ideal[name]
        for j in range(real.n_joints):
            ax.plot(ideal.t, ideal.tau[:, j], color="0.6", lw=0.8)
            ax.plot(
                real.t, real.tau[:, j], color=JOINT_COLOURS[j % 6], lw=0.7, label=f"joint {j + 1}"
            )
        ax.set_title(f"{name.upper()} (seed {comparison.seeds[member]}; grey: ideal)", fontsize=9)
        ax.set_ylabel("τ applied [N·m]")
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(names) :]:
        ax.set_visible(False)
    axes.ravel()[0].legend(loc="upper right", fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"Torques under realism, {comparison.scenario}")
    return fig if path is None else _save(fig, path)
