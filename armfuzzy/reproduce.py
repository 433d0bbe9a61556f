"""The thesis reproduction: every figure and table the package can make, written to a folder."""

from __future__ import annotations

import json
import time
from pathlib import Path

from .model import RobotModel
from .plotting import plot_control_surface, plot_membership_functions, plot_open_loop
from .rules import afsmc_supervisor, fsmc_system, print_tables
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

    _log("[1/2] open-loop model verification (thesis Fig. 3.3-3.5)", quiet)
    runs = run_open_loop_verification(robot, duration=2.0 if quick else 10.0)
    plot_open_loop({k: r.result for k, r in runs.items()}, out / "fig3_3-3_5_open_loop.png")
    summary["open_loop_verification"] = {k: r.summary() for k, r in runs.items()}

    _log(
        "[2/2] fuzzy systems: membership functions and surfaces (thesis Fig. 4.5, 4.7, 4.8)", quiet
    )
    fsmc, supervisor = fsmc_system(), afsmc_supervisor()
    plot_control_surface(fsmc, out / "fig4_5_fsmc_surface.png", "FSMC u_f(s, ṡ) (thesis Fig. 4.5)")
    plot_membership_functions(
        fsmc, out / "fig4_7_fsmc_membership.png", "FSMC membership functions (thesis Fig. 4.7)"
    )
    plot_membership_functions(
        supervisor,
        out / "fig4_8_afsmc_membership.png",
        "AFSMC supervisor membership functions (thesis Fig. 4.8)",
    )
    plot_control_surface(
        supervisor,
        out / "fig4_8_afsmc_gain_surface.png",
        "AFSMC supervisor K_f(e, ė) (thesis Fig. 4.8)",
    )
    (out / "fuzzy_rule_tables.md").write_text(print_tables() + "\n")
    summary["fuzzy"] = {
        "fsmc_u_at_origin": float(fsmc(0.0, 0.0)),
        "fsmc_u_range": [float(fsmc(-1.0, -1.0)), float(fsmc(1.0, 1.0))],
        "afsmc_gain_at_origin": float(supervisor(0.0, 0.0)),
        "afsmc_gain_range": [float(supervisor(0.0, 0.01)), float(supervisor(0.01, 0.0))],
    }

    summary["wall_time_s"] = round(time.perf_counter() - t0, 3)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    _log(f"wrote {out / 'summary.json'} and figures in {summary['wall_time_s']} s", quiet)
    return summary
