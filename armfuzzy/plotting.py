"""Matplotlib figures of results (always the non-interactive Agg backend when saving)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .result import SimulationResult  # noqa: E402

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
