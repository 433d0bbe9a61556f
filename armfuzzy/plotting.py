"""Matplotlib figures of results (always the non-interactive Agg backend when saving)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .result import SimulationResult  # noqa: E402

if TYPE_CHECKING:
    from .tuning import TuningResult

JOINT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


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
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.9 * n + 0.6), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(result.t, data[:, j], color=JOINT_COLOURS[j % 6], lw=1.2, label=f"joint {j + 1}")
        if reference is not None:
            ax.plot(result.t, result.signal(reference)[:, j], "k--", lw=1.0, label="reference")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].set_title(title)
    return _save(fig, path)


def plot_open_loop(runs: Mapping[str, SimulationResult], path: str | Path) -> Path:
    """Thesis Fig. 3.3-3.5: joint angles of the open-loop runs, one column per torque case."""
    fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 3.6), squeeze=False, sharey=True)
    for ax, (name, res) in zip(axes[0], runs.items()):
        for j in range(res.n_joints):
            ax.plot(res.t, np.rad2deg(res.q[:, j]), color=JOINT_COLOURS[j % 6], label=f"θ{j + 1}")
        ax.set_title(f"open loop, {name} N·m")
        ax.set_xlabel("time [s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("joint angle [deg]")
    axes[0, 0].legend()
    return _save(fig, path)


def plot_membership_functions(system, path: str | Path, title: str | None = None) -> Path:
    """Membership functions of both inputs and the output of a :class:`MamdaniSystem`
    (thesis Fig. 4.7 for the FSMC, Fig. 4.8 for the AFSMC supervisor)."""
    variables = (*system.inputs, system.output)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.2))
    for ax, var in zip(axes, variables):
        lo, hi = var.universe
        x = np.linspace(lo, hi, 601)
        mu = var.membership(x)
        for k, label in enumerate(var.labels):
            ax.plot(x, mu[:, k], lw=1.4)
            ax.text(var.centres[k], 1.04, label, ha="center", fontsize=8)
        ax.set_ylim(0, 1.15)
        ax.set_xlim(lo, hi)
        ax.set_xlabel(var.name)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("membership μ")
    fig.suptitle(title or f"{system.name}: membership functions", y=1.03)
    return _save(fig, path)


def plot_control_surface(system, path: str | Path, title: str | None = None, n: int = 81) -> Path:
    """The defuzzified output over both inputs' universes (thesis Fig. 4.5, 4.8)."""
    (lo1, hi1), (lo2, hi2) = (v.universe for v in system.inputs)
    s1, s2 = system.input_scales
    x = np.linspace(lo1, hi1, n) / s1
    y = np.linspace(lo2, hi2, n) / s2
    X, Y = np.meshgrid(x, y, indexing="ij")
    Z = system(X, Y)
    fig = plt.figure(figsize=(7, 5.2))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(X, Y, Z, cmap="viridis", linewidth=0, antialiased=True)
    ax.set_xlabel(system.inputs[0].name)
    ax.set_ylabel(system.inputs[1].name)
    ax.set_zlabel(system.output.name)
    ax.view_init(elev=28, azim=-130)
    ax.set_title(title or f"{system.name}: control surface")
    return _save(fig, path)


def controller_colour(name: str, default: str | None = None) -> str | None:
    """The plot colour of a registered controller (:data:`armfuzzy.controllers.REGISTRY`)."""
    from .controllers import REGISTRY

    spec = REGISTRY.get(name)
    return spec.colour if spec is not None else default


def plot_tool_path(result: SimulationResult, robot, path: str | Path, title: str) -> Path:
    """The tool's (x, y) path in the arm plane, actual against reference (thesis Fig. 5.11)."""
    actual = robot.fk(result.q)
    ref = robot.fk(result.signal("q_d"))
    fig, ax = plt.subplots(figsize=(5.5, 5))
    ax.plot(ref[:, 0], ref[:, 1], "k--", lw=1.2, label="reference")
    ax.plot(actual[:, 0], actual[:, 1], color="tab:red", lw=1.2, label="actual")
    ax.plot(actual[0, 0], actual[0, 1], "o", color="tab:red", ms=5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title)
    return _save(fig, path)


def plot_comparison(results: Mapping[str, SimulationResult], path: str | Path, title: str) -> Path:
    """Tracking error (left) and torque (right) of several controllers, one row per joint
    (thesis Fig. 5.20-5.22)."""
    first = next(iter(results.values()))
    n = first.n_joints
    fig, axes = plt.subplots(n, 2, figsize=(12, 2.1 * n + 0.8), sharex=True, squeeze=False)
    for name, res in results.items():
        colour = controller_colour(name)
        for j in range(n):
            axes[j, 0].plot(res.t, res.e[:, j], lw=1.0, color=colour, label=name.upper())
            axes[j, 1].plot(res.t, res.tau[:, j], lw=0.7, color=colour, label=name.upper())
    for j in range(n):
        axes[j, 0].set_ylabel(f"e{j + 1} [rad]")
        axes[j, 1].set_ylabel(f"τ{j + 1} [N·m]")
        for ax in axes[j]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, ncol=len(results))
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.suptitle(title, y=1.0)
    return _save(fig, path)


def plot_phase_portrait(
    result: SimulationResult, kp: float, path: str | Path, title: str, joint: int = 0
) -> Path:
    """Error phase portrait (e, ė) of one joint with the sliding line ė = −K_p e (thesis Fig. 2.2:
    reaching phase, then sliding)."""
    e = result.e[:, joint]
    ed = result.signal("edot")[:, joint]
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(e, ed, lw=0.8, color="tab:red", label="trajectory")
    span = np.linspace(min(e.min(), -0.05), max(e.max(), 0.05), 50)
    ax.plot(span, -kp * span, "k--", lw=1.0, label=f"sliding line ė = −{kp:g} e")
    ax.plot(e[0], ed[0], "o", color="tab:red", label="start")
    ax.set_xlabel(f"e{joint + 1} [rad]")
    ax.set_ylabel(f"ė{joint + 1} [rad/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return _save(fig, path)


def plot_itae_table(
    itae: Mapping[str, float], thesis: Mapping[str, float], path: str | Path, title: str
) -> Path:
    """Bar chart of ITAE per controller beside the thesis's values (Table 5.2)."""
    names = list(itae)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    axes[0].bar(
        [k.upper() for k in names],
        [itae[k] for k in names],
        color=[controller_colour(k, "tab:gray") for k in names],
    )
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
