"""The ``armfuzzy`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .errors import ArmfuzzyError


def _indices_table(rows: dict[str, dict]) -> str:
    cols = (
        "itae",
        "iae",
        "rmse",
        "peak_error",
        "settling_time",
        "chattering",
        "control_effort",
        "energy",
    )
    head = f"{'controller':<10}" + "".join(f"{c:>15}" for c in cols)
    lines = [head, "-" * len(head)]
    for name, idx in rows.items():
        lines.append(f"{name:<10}" + "".join(f"{idx[c]:>15.5g}" for c in cols))
    return "\n".join(lines)


def _check_output_path(path: str | None) -> None:
    if path is not None and not Path(path).parent.is_dir():
        raise ArmfuzzyError(f"output folder {Path(path).parent} does not exist")


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .experiment import run_scenario
    from .gains import load_gains
    from .metrics import compute_indices

    _check_output_path(args.plot)
    gains = load_gains(args.gains, args.controller) if args.gains else None
    res = run_scenario(
        args.controller, args.scenario, gains=gains, dt=args.dt, substeps=args.substeps
    )
    indices = compute_indices(res)
    if args.plot:
        from .plotting import plot_comparison

        plot_comparison(
            {args.controller: res}, args.plot, f"{args.controller.upper()}, {args.scenario}"
        )
    if args.json:
        print(
            json.dumps(
                {"controller": args.controller, "scenario": args.scenario, "indices": indices},
                indent=2,
            )
        )
    else:
        print(f"scenario {args.scenario}, dt = {args.dt} s, {args.substeps} RK4 substep(s)")
        print(_indices_table({args.controller: indices}))
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from .controllers import CONTROLLERS
    from .experiment import compare
    from .metrics import compute_indices
    from .plotting import plot_comparison

    plot = args.plot or f"compare_{args.scenario}.png"
    _check_output_path(plot)
    results = compare(args.scenario, CONTROLLERS, dt=args.dt, substeps=args.substeps)
    indices = {name: compute_indices(res) for name, res in results.items()}
    plot_comparison(results, plot, f"all controllers, {args.scenario}")
    if args.json:
        print(json.dumps({"scenario": args.scenario, "indices": indices, "plot": plot}, indent=2))
    else:
        print(f"scenario {args.scenario}, dt = {args.dt} s")
        print(_indices_table(indices))
        print(f"figure: {plot}")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from .tuning import tune

    _check_output_path(args.out)
    _check_output_path(args.plot)
    result = tune(
        args.controller,
        args.scenario,
        n_particles=args.particles,
        iters=args.iters,
        seed=args.seed,
        warm_start=args.warm_start,
        progress=not args.quiet,
    )
    result.save(args.out)
    if args.plot:
        from .plotting import plot_tuning_history

        plot_tuning_history(
            {args.controller: result},
            args.plot,
            f"PSO, {args.controller.upper()} on {args.scenario}",
        )
    n_div = sum(result.diverged_per_iteration)
    print(
        f"best ITAE {result.best_cost:.6g} after {len(result.cost_history)} iterations "
        f"({n_div} diverged particle evaluations); gains written to {args.out}"
    )
    for key in ("kp", "ki", "kd"):
        print(f"  {key} = {[round(x, 6) for x in result.best_gains[key]]}")
    return 0


def _cmd_animate(args: argparse.Namespace) -> int:
    from .animation import export_html
    from .controllers import CONTROLLERS
    from .experiment import compare, run_scenario
    from .gains import load_gains

    _check_output_path(args.out)
    if args.compare == bool(args.controller):
        raise ArmfuzzyError("give either --controller NAME or --compare")
    if args.compare:
        names = tuple(args.controllers.split(",")) if args.controllers else ("smc", "fsmc", "afsmc")
        for name in names:
            if name not in CONTROLLERS:
                raise ArmfuzzyError(f"unknown controller {name!r}; valid: {', '.join(CONTROLLERS)}")
        runs = compare(args.scenario, names)
    else:
        gains = load_gains(args.gains, args.controller) if args.gains else None
        runs = {args.controller: run_scenario(args.controller, args.scenario, gains=gains)}
    path = export_html(runs, args.out, fps=args.fps)
    print(
        f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB, {', '.join(runs)} on {args.scenario})"
    )
    return 0


def _cmd_verify(args: argparse.Namespace) -> int:
    from .plotting import plot_open_loop
    from .verification import run_open_loop_verification

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = run_open_loop_verification(duration=args.duration)
    figure = plot_open_loop(
        {k: r.result for k, r in runs.items()}, out / "open_loop_verification.png"
    )
    summary = {k: r.summary() for k, r in runs.items()}
    (out / "open_loop_verification.json").write_text(json.dumps(summary, indent=2))
    for name, s in summary.items():
        energy = s["energy_drift_J"]
        what = (
            f"energy drift {energy:.2e} J"
            if name == "tau=0"
            else (f"energy change {energy:.3g} J (work of tau)")
        )
        print(
            f"{name:9s} q1: {s['q_initial_rad'][0]:+.3f} -> {s['q_final_rad'][0]:+.3f} rad, "
            f"rises at start: {s['q1_rises_at_start']}, {what}"
        )
    print(f"figure: {figure}")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    reproduce(args.out, quick=args.quick, quiet=args.quiet)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``armfuzzy`` and its subcommands."""
    from .controllers import CONTROLLERS
    from .scenarios import SCENARIOS

    parser = argparse.ArgumentParser(
        prog="armfuzzy",
        description="Adaptive fuzzy sliding mode control of robot arms (thesis reproduction).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def sim_options(p):
        p.add_argument(
            "--scenario", required=True, metavar="NAME", help=f"one of: {', '.join(SCENARIOS)}"
        )
        p.add_argument("--dt", type=float, default=1e-3, help="control period [s] (default 1e-3)")
        p.add_argument("--substeps", type=int, default=1, help="RK4 steps per control period")
        p.add_argument("--json", action="store_true", help="print machine-readable indices")

    p = sub.add_parser(
        "simulate",
        help="run one controller on one scenario, print its indices",
        description="Run one controller on one scenario and print its indices.",
    )
    p.add_argument(
        "--controller", required=True, metavar="NAME", help=f"one of: {', '.join(CONTROLLERS)}"
    )
    sim_options(p)
    p.add_argument("--gains", metavar="FILE", help="JSON gains file (from 'armfuzzy tune')")
    p.add_argument("--plot", metavar="FILE", help="write an error/torque figure (PNG)")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser(
        "compare",
        help="run every controller on one scenario: table and figure",
        description=f"Run every controller ({', '.join(CONTROLLERS)}) on one scenario.",
    )
    sim_options(p)
    p.add_argument("--plot", metavar="FILE", help="figure path (default compare_SCENARIO.png)")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser(
        "tune",
        help="PSO-tune kp, ki, kd (thesis preset) and write a gains file",
        description="Tune a controller's kp, ki, kd per joint with pyswarms' "
        "GlobalBestPSO (default: the thesis preset, 10 particles x 10 iterations, "
        "w = 0.9, c1 = c2 = 1.8, the thesis's bounds; fitness = ITAE).",
    )
    p.add_argument(
        "--controller", required=True, metavar="NAME", help=f"one of: {', '.join(CONTROLLERS)}"
    )
    p.add_argument(
        "--scenario",
        default="disturbance-1",
        metavar="NAME",
        help=f"objective scenario (default %(default)s), one of: {', '.join(SCENARIOS)}",
    )
    p.add_argument("--particles", type=int, default=10, help="swarm size (default 10)")
    p.add_argument("--iters", type=int, default=10, help="iterations (default 10)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument(
        "--warm-start",
        action="store_true",
        help="put the default gains (clipped to the bounds) in the initial swarm",
    )
    p.add_argument("--out", required=True, metavar="FILE", help="gains file to write (JSON)")
    p.add_argument("--plot", metavar="FILE", help="convergence figure (PNG)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_tune)

    p = sub.add_parser(
        "animate",
        help="export a Meshcat animation as one offline HTML file",
        description="Simulate and write a self-contained HTML animation (meshcat "
        "viewer embedded: plays offline, no server).",
    )
    p.add_argument("--controller", metavar="NAME", help=f"one of: {', '.join(CONTROLLERS)}")
    p.add_argument(
        "--compare",
        action="store_true",
        help="several controllers side by side (default smc, fsmc, afsmc)",
    )
    p.add_argument("--controllers", metavar="LIST", help="with --compare: comma-separated names")
    p.add_argument(
        "--scenario", required=True, metavar="NAME", help=f"one of: {', '.join(SCENARIOS)}"
    )
    p.add_argument("--gains", metavar="FILE", help="JSON gains file (single controller)")
    p.add_argument("--fps", type=float, default=30.0, help="animation frames per second")
    p.add_argument("--out", required=True, metavar="FILE.html", help="HTML file to write")
    p.set_defaults(func=_cmd_animate)

    p = sub.add_parser(
        "verify",
        help="open-loop model verification (thesis Fig. 3.3-3.5)",
        description="Run the thesis's three open-loop runs from (30, 40, 20) deg "
        "under tau = 0, +20, -20 N m on joint 1; write a figure and a JSON summary.",
    )
    p.add_argument("--out", default="armfuzzy-output", help="output folder (default: %(default)s)")
    p.add_argument("--duration", type=float, default=10.0, help="seconds (default 10)")
    p.set_defaults(func=_cmd_verify)

    p = sub.add_parser(
        "reproduce",
        help="run the thesis reproduction, write figures and a summary",
        description="Run every reproduced thesis figure/table into --out.",
    )
    p.add_argument("--out", default="armfuzzy-output", help="output folder (default: %(default)s)")
    p.add_argument("--quick", action="store_true", help="shortened runs, for smoke tests")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd_reproduce)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ArmfuzzyError, OSError) as exc:
        print(f"armfuzzy: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("armfuzzy: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
