"""The thesis reproduction: every figure and table the package can make, written to a folder."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ._io import check_output_dir, dumps, write_text_atomic
from .animation import export_html
from .controllers import CONTROLLERS, default_gains
from .experiment import run_scenario
from .metrics import THESIS_ITAE_DISTURBANCE_1, compute_indices
from .model import RobotModel
from .plotting import (
    plot_comparison,
    plot_control_surface,
    plot_itae_table,
    plot_joint_series,
    plot_membership_functions,
    plot_open_loop,
    plot_phase_portrait,
    plot_tool_path,
    plot_tuning_history,
)
from .rules import afsmc_supervisor, fsmc_system, print_tables
from .scenarios import THESIS_SCENARIOS as SCENARIOS
from .scenarios import get_scenario
from .tuning import tune
from .verification import run_open_loop_verification


def _log(msg: str, quiet: bool) -> None:
    if not quiet:
        print(msg, flush=True)


def reproduce(out_dir: str | Path, *, quick: bool = False, quiet: bool = False) -> dict:
    """Run the reproduction and write figures (PNG) and ``summary.json`` to ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Output folder, created with its parents; checked writable before any run.
    quick : bool
        Shorten long runs (for CI smoke tests); figures are still all written.
    quiet : bool
        No progress lines on stdout.

    Returns
    -------
    dict
        The summary, as written to ``summary.json``. That file is strict JSON: every value that
        is not finite is ``null``; in particular a settling time that is never reached (the
        error still outside the band at the end, ``inf`` in :func:`~armfuzzy.metrics.settling_time`)
        is ``null`` under ``closed_loop.indices.SCENARIO.CONTROLLER.settling_time``. The returned
        dictionary keeps the floats (``inf``) as computed.

    Raises
    ------
    InputError
        If ``out_dir`` cannot be created or written, before any simulation.
    """
    out = check_output_dir(out_dir, "output folder")
    out.mkdir(parents=True, exist_ok=True)
    robot = RobotModel()
    summary: dict = {"robot": {"urdf": str(robot.urdf_path), "n_joints": robot.n}}
    t0 = time.perf_counter()

    _log("[1/5] open-loop model verification (thesis Fig. 3.3-3.5)", quiet)
    runs = run_open_loop_verification(robot, duration=2.0 if quick else 10.0)
    plot_open_loop({k: r.result for k, r in runs.items()}, out / "fig3_3-3_5_open_loop.png")
    summary["open_loop_verification"] = {k: r.summary() for k, r in runs.items()}

    _log(
        "[2/5] fuzzy systems: membership functions and surfaces (thesis Fig. 4.5, 4.7, 4.8)", quiet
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

    _log(
        "[3/5] closed loop: every controller on every scenario (thesis Fig. 5.1-5.22, Table 5.2)",
        quiet,
    )
    summary["closed_loop"] = _closed_loop(robot, out, quick, quiet)

    _log("[4/5] the comparison under realism: realistic scenario vs ideal plant (issue 10)", quiet)
    summary["realism"] = _realism(robot, out, quick)

    _log("[5/5] PSO tuning, thesis preset (Appendix A): AFSMC, FSMC, SMC on disturbance-1", quiet)
    summary["pso"] = _pso(robot, out, quick, quiet)

    summary["wall_time_s"] = round(time.perf_counter() - t0, 3)
    write_text_atomic(out / "summary.json", dumps(summary) + "\n")
    _log(f"wrote {out / 'summary.json'} and figures in {summary['wall_time_s']} s", quiet)
    return summary


# Thesis figure numbers of the per-controller plots: (tracking, [xy path], torque, error).
_FIGURES = {
    ("high-speed", "smc"): ("5_01", None, "5_02", "5_03"),
    ("high-speed", "fsmc"): ("5_04", None, "5_05", "5_06"),
    ("high-speed", "afsmc"): ("5_07", None, "5_08", "5_09"),
    ("pick-and-place", "smc"): ("5_10", "5_11", "5_12", "5_13"),
    ("pick-and-place", "fsmc"): ("5_14", "5_14b", "5_15", "5_16"),
    ("pick-and-place", "afsmc"): ("5_17", "5_17b", "5_18", "5_19"),
}
_COMPARISON_FIGURES = {"disturbance-1": "5_20", "disturbance-2": "5_21", "payload": "5_22"}


def _closed_loop(robot: RobotModel, out: Path, quick: bool, quiet: bool) -> dict:
    results: dict = {}
    summary: dict = {"gains": {c: default_gains(c) for c in CONTROLLERS}, "indices": {}}
    for k, name in enumerate(SCENARIOS, 1):
        scenario = get_scenario(name, robot.n)
        if quick:
            scenario = scenario.with_(duration=min(scenario.duration, 2.0))
        t0 = time.perf_counter()
        runs = {c: run_scenario(c, scenario, robot) for c in CONTROLLERS}
        results[name] = runs
        summary["indices"][name] = {c: compute_indices(r) for c, r in runs.items()}
        itae = {c: summary["indices"][name][c]["itae"] for c in CONTROLLERS}
        _log(
            f"      {k}/{len(SCENARIOS)} {name:<15} ({time.perf_counter() - t0:.1f} s)  ITAE "
            + "  ".join(f"{c}={v:.4g}" for c, v in itae.items()),
            quiet,
        )

    for (name, ctrl), (f_track, f_xy, f_tau, f_err) in _FIGURES.items():
        res = results[name][ctrl]
        label = f"{ctrl.upper()}, {name}"
        plot_joint_series(
            res,
            "q",
            f"{label}: joint tracking (thesis Fig. {f_track.replace('_', '.')})",
            "q [rad]",
            out / f"fig{f_track}_{ctrl}_{name}_tracking.png",
            reference="q_d",
        )
        if f_xy is not None:
            plot_tool_path(
                res,
                robot,
                out / f"fig{f_xy}_{ctrl}_{name}_xy_path.png",
                f"{label}: tool path (thesis Fig. 5.11)",
            )
        plot_joint_series(
            res,
            "tau",
            f"{label}: control torque (thesis Fig. {f_tau.replace('_', '.')})",
            "τ [N·m]",
            out / f"fig{f_tau}_{ctrl}_{name}_torque.png",
        )
        plot_joint_series(
            res,
            "e",
            f"{label}: tracking error (thesis Fig. {f_err.replace('_', '.')})",
            "e [rad]",
            out / f"fig{f_err}_{ctrl}_{name}_error.png",
        )
    for name, fig in _COMPARISON_FIGURES.items():
        plot_comparison(
            results[name],
            out / f"fig{fig}_{name}_comparison.png",
            f"{name}: all controllers (thesis Fig. {fig.replace('_', '.')})",
        )

    smc_pp = results["pick-and-place"]["smc"]
    plot_phase_portrait(
        smc_pp,
        float(np.asarray(default_gains("smc")["kp"], dtype=float).max()),
        out / "fig2_2_smc_phase_portrait.png",
        "SMC, pick-and-place: reaching then sliding (thesis Fig. 2.2)",
    )
    zoom = smc_pp.t <= min(smc_pp.t[-1], 1.0)

    plot_joint_series(
        replace(
            smc_pp,
            t=smc_pp.t[zoom],
            q=smc_pp.q[zoom],
            v=smc_pp.v[zoom],
            tau=smc_pp.tau[zoom],
            tau_d=smc_pp.tau_d[zoom],
            signals={k: v[zoom] for k, v in smc_pp.signals.items()},
        ),
        "tau",
        "SMC torque chattering, first second of pick-and-place (thesis Fig. 2.1)",
        "τ [N·m]",
        out / "fig2_1_smc_chattering.png",
    )

    itae = {c: summary["indices"]["disturbance-1"][c]["itae"] for c in CONTROLLERS}
    for name in SCENARIOS:
        export_html(
            {c: results[name][c] for c in ("smc", "fsmc", "afsmc")},
            out / f"animation_{name}.html",
            robot,
        )
    summary["animations"] = [f"animation_{name}.html" for name in SCENARIOS]

    plot_itae_table(
        itae,
        THESIS_ITAE_DISTURBANCE_1,
        out / "table5_2_itae.png",
        "ITAE under Disturbance I (thesis Table 5.2)",
    )
    lines = [
        "| controller | ITAE armfuzzy [rad s^2] | ITAE thesis | ratio to SMC (armfuzzy) |"
        " ratio to SMC (thesis) |",
        "|---|---|---|---|---|",
    ]
    for c in CONTROLLERS:
        thesis = THESIS_ITAE_DISTURBANCE_1.get(c)
        thesis_value = "-" if thesis is None else f"{thesis}"
        thesis_ratio = "-" if thesis is None else f"{thesis / THESIS_ITAE_DISTURBANCE_1['smc']:.3g}"
        lines.append(
            f"| {c.upper()} | {itae[c]:.5g} | {thesis_value} | {itae[c] / itae['smc']:.3g} | "
            f"{thesis_ratio} |"
        )
    ordering = sorted(("smc", "fsmc", "afsmc"), key=lambda c: itae[c])
    lines += [
        "",
        f"Sliding controllers from best to worst ITAE here: {' < '.join(ordering)} "
        "(thesis: afsmc < fsmc < smc).",
    ]
    (out / "table5_2_itae.md").write_text("\n".join(lines) + "\n")
    summary["table5_2"] = {
        "armfuzzy": itae,
        "thesis": THESIS_ITAE_DISTURBANCE_1,
        "sliding_order_best_first": ordering,
    }
    return summary


def _realism(robot: RobotModel, out: Path, quick: bool) -> dict:
    """Every controller ideal vs realistic (a batch of noise seeds): ``realism_table.md`` /
    ``.json`` and ``fig_realism_torques.png``."""
    from .realism import compare_under_realism, plot_realism_torques

    if quick:
        comparison = compare_under_realism(robot, seeds=(0, 1), duration=1.0)
    else:
        comparison = compare_under_realism(robot, seeds=(0, 1, 2, 3))
    write_text_atomic(out / "realism_table.md", comparison.to_markdown())
    write_text_atomic(out / "realism_table.json", dumps(comparison.to_dict()) + "\n")
    plot_realism_torques(comparison, out / "fig_realism_torques.png")
    return comparison.to_dict()


def _pso(robot: RobotModel, out: Path, quick: bool, quiet: bool) -> dict:
    """Thesis preset (10 particles x 10 iterations, its bounds, ITAE) for the sliding controllers;
    the tuned gains then run beside the defaults on the objective scenario."""
    scenario = get_scenario("disturbance-1", robot.n)
    particles, iters = (4, 2) if quick else (10, 10)
    if quick:
        scenario = scenario.with_(duration=2.0)
    results = {}
    tuned_runs = {}
    summary: dict = {
        "settings": {"particles": particles, "iters": iters, "seed": 0, "scenario": scenario.name}
    }
    for name in ("afsmc", "fsmc", "smc"):
        t0 = time.perf_counter()

        def report(k: int, best: float, n_diverged: int, _n: str = name) -> None:
            diverged = f", {n_diverged} diverged" if n_diverged else ""
            _log(f"      {_n} iteration {k}/{iters}: best ITAE {best:.5g}{diverged}", quiet)

        res = tune(
            name,
            scenario,
            robot,
            n_particles=particles,
            iters=iters,
            seed=0,
            progress=None if quiet else report,
        )
        results[name] = res
        res.save(out / f"pso_gains_{name}.json")
        default_itae = compute_indices(run_scenario(name, scenario, robot))["itae"]
        tuned_runs[name] = run_scenario(name, scenario, robot, res.best_gains)
        tuned_itae = compute_indices(tuned_runs[name])["itae"]
        summary[name] = {
            "best_cost": res.best_cost,
            "cost_history": res.cost_history,
            "best_gains": res.best_gains,
            "itae_tuned": tuned_itae,
            "itae_default": default_itae,
            "diverged_per_iteration": res.diverged_per_iteration,
            "wall_time_s": round(time.perf_counter() - t0, 2),
        }
        _log(
            f"      {name}: tuned ITAE {tuned_itae:.5g} vs default gains {default_itae:.5g} "
            f"({summary[name]['wall_time_s']} s)",
            quiet,
        )
    plot_tuning_history(
        results,
        out / "appendixA_pso_convergence.png",
        f"PSO convergence, thesis preset, {scenario.name} (thesis Appendix A)",
    )
    plot_comparison(
        tuned_runs,
        out / "appendixA_pso_tuned_comparison.png",
        f"PSO-tuned gains (thesis bounds), {scenario.name}",
    )
    return summary
