"""The thesis reproduction: every figure and table the package can make, written to a folder."""

from __future__ import annotations

import json
import time
from pathlib import Path

from .model import RobotModel
from .plotting import plot_open_loop
from .verification import run_open_loop_verification


def _log(msg: str, quiet: bool) -> None:
    if not quiet:
        print(msg, flush=True)


def reproduce(out_dir: str | Path, *, quick: bool = False, quiet: bool = False) -> dict:
    """Run the reproduction and write figures (PNG) and ``summary.json`` to ``out_dir``.

    ``quick`` shortens long runs (for CI smoke tests); figures are still all written.
    Returns the summary dictionary.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robot = RobotModel()
    summary: dict = {"robot": {"urdf": str(robot.urdf_path), "n_joints": robot.n}}
    t0 = time.perf_counter()

    _log("[1/1] open-loop model verification (thesis Fig. 3.3-3.5)", quiet)
    runs = run_open_loop_verification(robot, duration=2.0 if quick else 10.0)
    plot_open_loop({k: r.result for k, r in runs.items()}, out / "fig3_3-3_5_open_loop.png")
    summary["open_loop_verification"] = {k: r.summary() for k, r in runs.items()}

    summary["wall_time_s"] = round(time.perf_counter() - t0, 3)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    _log(f"wrote {out / 'summary.json'} and figures in {summary['wall_time_s']} s", quiet)
    return summary
