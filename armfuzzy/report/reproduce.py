"""The thesis reproduction: every figure and table the package can make, written to a folder."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from ..control.controllers import CONTROLLERS, default_gains
from ..control.rules import afsmc_supervisor, fsmc_system, print_tables
from ..core.files import check_output_dir, dumps, write_text_atomic
from ..robot.model import RobotModel
from ..sim.metrics import THESIS_ITAE_DISTURBANCE_1, compute_indices
from ..studies.experiment import run_scenario
from ..studies.scenarios import THESIS_SCENARIOS as SCENARIOS
from ..studies.scenarios import get_scenario
from ..studies.tuning import tune
from ..studies.verification import run_open_loop_verification
from .animation import export_html
from .figures import (
    COMPARISON_FIGURES,
    PER_CONTROLLER_FIGURES,
    SLIDING,
    THESIS_CONDITIONS_Q0,
    THESIS_CONDITIONS_VARIANT,
    draw_figure,
    draw_kf,
    figures_for,
    itae_table,
    open_loop_energy_check,
    table5_2,
    table5_2_markdown,
    thesis_conditions,
    transient_summary,
)
from .plotting import (
    plot_comparison,
    plot_control_surface,
    plot_itae_table,
    plot_joint_series,
    plot_membership_functions,
    plot_open_loop,
    plot_phase_portrait,
    plot_tuning_history,
)


def _log(msg: str, quiet: bool) -> None:
    if not quiet:
        print(msg, flush=True)


def reproduce(out_dir: str | Path, *, quick: bool = False, quiet: bool = False) -> dict:
    """Run the reproduction and write figures (PNG) and ``summary.json`` to ``out_dir``.

    Besides the thesis's figures (names and titles from :mod:`armfuzzy.report.figures`) it writes,
    for
    every AFSMC run, K_f(t) with the supervisor's range (``fig_kf_<scenario>.png``; summary key
    ``closed_loop.kf``), and a thesis-conditions variant of Figs 5.1-5.9 with the plant started
    at :data:`~armfuzzy.report.figures.THESIS_CONDITIONS_Q0` (``*_thesis-conditions.png``; summary
    key
    ``closed_loop.thesis_conditions``), which shows the transients the thesis describes.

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
        error still outside the band at the end, ``inf`` in
        :func:`~armfuzzy.sim.metrics.settling_time`)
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
    # "energy_drift_J" means drift only with tau = 0; a torque run reports its work instead.
    summary["open_loop_verification"] = {
        k: {
            **{key: v for key, v in r.summary().items() if key != "energy_drift_J"},
            **open_loop_energy_check(r, robot),
        }
        for k, r in runs.items()
    }

    _log(
        "[2/5] fuzzy systems: membership functions and surfaces (thesis Fig. 4.5, 4.7, 4.8)", quiet
    )
    fsmc, supervisor = fsmc_system(), afsmc_supervisor()
    # The FSMC works on scaled inputs (S = scale_s s, Sdot = scale_sdot ṡ) and a normalised
    # output (times K_f [N m]); the supervisor on e [rad], ė [rad/s] and gives K_f [N m].
    fsmc_units = ("- (scale_s · s)", "- (scale_sdot · ṡ)", "- (× K_f N·m)")
    supervisor_units = ("rad", "rad/s", "N·m")
    plot_control_surface(
        fsmc,
        out / "fig4_5_fsmc_surface.png",
        "FSMC u_f(s, ṡ) (thesis Fig. 4.5)",
        units=fsmc_units,
    )
    plot_membership_functions(
        fsmc,
        out / "fig4_7_fsmc_membership.png",
        "FSMC membership functions (thesis Fig. 4.7)",
        units=fsmc_units,
    )
    plot_membership_functions(
        supervisor,
        out / "fig4_8_afsmc_membership.png",
        "AFSMC supervisor membership functions (thesis Fig. 4.8)",
        units=supervisor_units,
    )
    plot_control_surface(
        supervisor,
        out / "fig4_8_afsmc_gain_surface.png",
        "AFSMC supervisor K_f(e, ė) (thesis Fig. 4.8)",
        units=supervisor_units,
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

    _log("[4/5] the comparison under realism: realistic scenario vs ideal plant", quiet)
    summary["realism"] = _realism(robot, out, quick)

    _log("[5/5] PSO tuning, thesis preset (Appendix A): AFSMC, FSMC, SMC on disturbance-1", quiet)
    summary["pso"] = _pso(robot, out, quick, quiet)

    summary["wall_time_s"] = round(time.perf_counter() - t0, 3)
    write_text_atomic(out / "summary.json", dumps(summary) + "\n")
    _log(f"wrote {out / 'summary.json'} and figures in {summary['wall_time_s']} s", quiet)
    return summary


# The figure lists live in armfuzzy.report.figures; these views keep the (scenario, controller) ->
# (tracking, xy path, torque, error) file tags that callers (and the CLI test) index by.
_KINDS = ("tracking", "xy_path", "torque", "error")
_FIGURES = {
    key: tuple(
        next(
            (
                f.tag
                for f in PER_CONTROLLER_FIGURES
                if (f.scenario, f.controller, f.kind) == (*key, k)
            ),
            None,
        )
        for k in _KINDS
    )
    for key in dict.fromkeys((f.scenario, f.controller) for f in PER_CONTROLLER_FIGURES)
}
_COMPARISON_FIGURES = {f.scenario: f.tag for f in COMPARISON_FIGURES}


def scenario_windows(sc) -> list[tuple[float, float, str]]:
    """The time windows a scenario switches something in, to shade: its payload (carried or
    a mass schedule's window) and a disturbance that is one window (a step)."""
    from ..sim.waveforms import Waveform

    out = []
    if sc.payload is not None:
        out.append((sc.payload.start, min(sc.payload.stop, sc.duration), "payload carried"))
    for fn, label in (
        (sc.mass_scale, "payload window (plant masses changed)"),
        (sc.disturbance, "disturbance step"),
    ):
        bounds = fn.window_bounds() if isinstance(fn, Waveform) else None
        if bounds is not None:
            out.append((bounds[0], bounds[1], label))
    return out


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

    for fig in PER_CONTROLLER_FIGURES:
        draw_figure(fig, results[fig.scenario][fig.controller], robot, out)
    for fig in COMPARISON_FIGURES:
        windows = scenario_windows(get_scenario(fig.scenario, robot.n))
        plot_comparison(results[fig.scenario], out / fig.filename(), fig.title(), windows)
    summary["kf"] = {name: draw_kf(results[name]["afsmc"], name, out) for name in SCENARIOS}
    summary["thesis_conditions"] = _thesis_conditions(robot, out, quick)

    smc_pp = results["pick-and-place"]["smc"]
    plot_phase_portrait(
        smc_pp,
        out / "fig2_2_smc_phase_portrait.png",
        "SMC, pick-and-place, joint 1: the controller's surface s = ė + K_p e + K_i∫e\n"
        "thesis Fig. 2.2: reaching phase, then sliding on s = 0",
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
        "ITAE under Disturbance I (thesis Table 5.2: SMC 10.02, FSMC 8.25, AFSMC 5.12)",
    )
    (out / "table5_2_itae.md").write_text(table5_2_markdown(itae))
    (out / "itae_all_scenarios.md").write_text(
        "ITAE [rad s^2]\n\n" + itae_table(summary["indices"], CONTROLLERS) + "\n"
    )
    summary["table5_2"] = table5_2(itae)
    return summary


def _thesis_conditions(robot: RobotModel, out: Path, quick: bool) -> dict:
    """Figs 5.1-5.9 again, the plant started at THESIS_CONDITIONS_Q0 (the thesis's transients);
    also the same start with gains at the top of the thesis's PSO box (K_p 2, K_i 1, K_d 1)."""
    base = get_scenario("high-speed", robot.n)
    if quick:
        base = base.with_(duration=min(base.duration, 2.0))
    scenario = thesis_conditions(base)
    note = f"thesis conditions: q(0) = {THESIS_CONDITIONS_Q0} rad"
    runs = {c: run_scenario(c, scenario, robot) for c in SLIDING}
    files = [
        draw_figure(fig, runs[str(fig.controller)], robot, out, THESIS_CONDITIONS_VARIANT, note)
        for fig in figures_for("high-speed")
    ]
    kf = draw_kf(runs["afsmc"], "high-speed", out, THESIS_CONDITIONS_VARIANT, note)
    box = {"kp": 2.0, "ki": 1.0, "kd": 1.0}
    box_runs = {c: run_scenario(c, scenario, robot, box) for c in SLIDING}
    return {
        "q0": list(THESIS_CONDITIONS_Q0),
        "figures": [*files, kf["figure"]],
        "kf": kf,
        "default_gains": {
            c: {"itae": compute_indices(r)["itae"], **transient_summary(r)} for c, r in runs.items()
        },
        "thesis_box_gains": {
            "gains": box,
            **{
                c: {"itae": compute_indices(r)["itae"], **transient_summary(r)}
                for c, r in box_runs.items()
            },
        },
    }


def _realism(robot: RobotModel, out: Path, quick: bool) -> dict:
    """Every controller ideal vs realistic (a batch of noise seeds): ``realism_table.md`` /
    ``.json`` and ``fig_realism_torques.png``."""
    from ..studies.realism_comparison import compare_under_realism
    from .plotting import plot_realism_torques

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
