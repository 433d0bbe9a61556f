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
