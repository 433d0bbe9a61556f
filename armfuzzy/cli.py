"""The ``armfuzzy`` command line.

Exit status: 0 on success; 2 for bad input or a run that cannot complete (a diverged simulation,
an unwritable file), with exactly one line ``armfuzzy: error: ...`` on stderr; 130 on Ctrl-C;
1 for an unexpected exception, which is a bug in armfuzzy: one line saying so (set
``ARMFUZZY_DEBUG=1`` to get the traceback instead). Every input, gains file and output path is
checked before any simulation starts.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .core.errors import ArmfuzzyError, InputError, MemoryBudgetError, OutputError
from .core.files import check_output_dir, check_output_file, dumps
from .core.locks import FOLDER_LOCK, output_lock
from .report.figures import indices_table
from .sim.realism import EFFECTS as _EFFECTS

_JSON_HELP = (
    "print the indices as strict JSON (a value that is not finite, e.g. a settling time never "
    "reached, is null)"
)


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _figure_path(arg: str | None, default_name: str, option: str) -> Path | None:
    """The figure file of ``--plot``: an existing folder gets ``default_name`` inside it; the
    format comes from the extension, which must be one matplotlib writes."""
    if arg is None:
        return None
    if not arg.strip():
        raise InputError(f"{option} is empty: give a figure file (.png, .pdf, ...) or a folder")
    from matplotlib.backend_bases import FigureCanvasBase

    path = Path(arg)
    if path.is_dir():
        path = path / default_name
    formats = FigureCanvasBase.get_supported_filetypes()
    if path.suffix.lower().lstrip(".") not in formats:
        raise InputError(
            f"{option} {arg}: the extension {path.suffix or '(none)'} is not a figure format; "
            f"use one of {', '.join('.' + f for f in sorted(formats))}"
        )
    return check_output_file(path, option)


def _gains_per_controller(files: list[str] | None, names: tuple[str, ...]) -> dict[str, dict]:
    """Each ``--gains`` file applied to the controller it names, which must be one of ``names``."""
    from .control.gains import read_gains

    gains: dict[str, dict] = {}
    source: dict[str, str] = {}
    for file in files or []:
        name, values = read_gains(file)
        if name not in names:
            raise InputError(
                f"--gains {file} is for {name}, which is not among the controllers run "
                f"({', '.join(names)})"
            )
        if name in gains:
            raise InputError(f"two --gains files for {name}: {source[name]} and {file}")
        gains[name], source[name] = values, file
    return gains


def _single_gains(files: list[str] | None, controller: str) -> dict | None:
    from .control.gains import load_gains

    if not files:
        return None
    if len(files) > 1:
        raise InputError(f"one --gains file for --controller {controller}, got {len(files)}")
    return load_gains(files[0], controller)


def _robot(args: argparse.Namespace):
    """The robot of ``--robot NAME|PATH`` (default: the thesis arm) with the loading options
    ``--tool-frame``, ``--lock-joints``, ``--package-dir``, ``--strict``, ``--joint-friction``."""
    from .robot.robots import load

    options: dict = {}
    if getattr(args, "tool_frame", None) is not None:
        options["tool_frame"] = args.tool_frame
    if getattr(args, "lock_joints", None) is not None:
        joints = [j.strip() for j in args.lock_joints.split(",")]
        if "" in joints:
            raise InputError(f"--lock-joints {args.lock_joints!r}: an empty joint name")
        options["locked_joints"] = joints
    if getattr(args, "package_dir", None):
        options["package_dirs"] = list(args.package_dir)
    if getattr(args, "strict", False):
        options["strict"] = True
    if getattr(args, "joint_friction", None) is not None:
        options["joint_friction"] = args.joint_friction
    if getattr(args, "continuous", None) is not None:
        options["continuous"] = args.continuous
    return load(args.robot, **options)


def _robot_options(args: argparse.Namespace) -> dict:
    """The loading options given on the command line, for the JSON output."""
    keys = ("tool_frame", "lock_joints", "payload", "package_dir", "strict", "joint_friction")
    out = {key: getattr(args, key, None) for key in (*keys, "continuous")}
    return {key: value for key, value in out.items() if value not in (None, False)}


def _payload(text: str):
    """``--payload KG[@FRAME]``: mass [kg] and frame (None: the robot's tool frame)."""
    mass, _, frame = text.partition("@")
    try:
        kg = float(mass)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give KG or KG@FRAME, e.g. 2.5 or 2.5@tool0"
        ) from None
    if not (math.isfinite(kg) and kg >= 0):
        raise argparse.ArgumentTypeError(f"{text!r}: the mass must be finite and >= 0 kg")
    if "@" in text and not frame:
        raise argparse.ArgumentTypeError(f"{text!r}: no frame after @")
    return kg, frame or None


def _with_payload(args: argparse.Namespace, sc, robot):
    """The scenario with ``--payload`` attached for the whole run (plant only)."""
    if getattr(args, "payload", None) is None:
        return sc
    from .robot.payload import Payload
    from .studies.scenarios import get_scenario

    if isinstance(sc, str):
        sc = get_scenario(sc, robot)
    kg, frame = args.payload
    # An unknown frame is named, with the robot's frames, when the payload is attached.
    return sc.with_(payload=Payload(robot.tool_frame if frame is None else frame, kg))


def _scenario_with_effects(args: argparse.Namespace, robot):
    """The scenario of ``--scenario`` with the realism of ``--effects`` and ``--seed``."""
    from .studies.scenarios import get_scenario, realistic_effects

    sc = _with_payload(args, get_scenario(args.scenario, robot), robot)
    if args.effects is not None:
        names = [e.strip() for e in args.effects.split(",")]
        alone = {"all", "none"} & set(names)
        if alone and len(names) > 1:
            raise InputError(
                f"--effects {args.effects!r}: {' and '.join(sorted(alone))} "
                f"{'stand' if len(alone) > 1 else 'stands'} alone; give "
                f"--effects all, --effects none, or a comma-separated list of {', '.join(_EFFECTS)}"
            )
        if names in (["all"], ["none"]):
            names = list(_EFFECTS) if names == ["all"] else []
        unknown = sorted(set(names) - set(_EFFECTS))
        if unknown:
            what = "an empty item" if unknown == [""] else f"unknown {unknown}"
            raise InputError(
                f"--effects {args.effects!r}: {what}; give a comma-separated list of "
                f"{', '.join(_EFFECTS)}, or all, or none"
            )
        twice = sorted({e for e in names if names.count(e) > 1})
        if twice:
            raise InputError(f"--effects {args.effects!r}: {', '.join(twice)} given twice")
        full = sc.realism if sc.realism is not None else realistic_effects(robot)
        kept = full.with_(**{e: None for e in _EFFECTS if e not in names})
        sc = sc.with_(realism=kept if names else None)
    if args.seed is not None:
        if sc.realism is None:
            raise InputError(
                "--seed sets the sensor noise of the realism effects, and this run has none: "
                "use --scenario realistic or --effects with at least one effect"
            )
        sc = sc.with_(realism=sc.realism.with_(seed=args.seed))
    _warn_infeasible(sc, robot)
    return sc


def _as_scenario(sc, robot):
    from .studies.scenarios import get_scenario

    return get_scenario(sc, robot) if isinstance(sc, str) else sc


def _warn_infeasible(sc, robot) -> None:
    """One warning line when no controller can track the scenario within the arm's limits."""
    if robot.is_thesis_arm:  # its limits are placeholders (see RobotModel.is_thesis_arm)
        return
    from .core.errors import ArmfuzzyWarning

    report = sc.feasibility(robot)
    if not report.feasible:
        warnings.warn(
            f"{sc.name} is infeasible on this arm: {'; '.join(report.problems())} "
            "(the reference's inverse dynamics with its payload and disturbance)",
            ArmfuzzyWarning,
            stacklevel=2,
        )


def _print_effects(sc) -> None:
    if sc.realism is not None:
        print(f"effects: {', '.join(sc.realism.effects)} (seed {sc.realism.seed})")


def _effects_doc(sc) -> dict:
    if sc.realism is None:
        return {"effects": [], "seed": None}
    return {"effects": list(sc.realism.effects), "seed": sc.realism.seed}


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .sim.metrics import compute_indices
    from .studies.experiment import run_scenario

    plot = _figure_path(args.plot, f"{args.controller}_{args.scenario}.png", "--plot")
    gains = _single_gains(args.gains, args.controller)
    robot = _robot(args)
    sc = _scenario_with_effects(args, robot)
    res = run_scenario(args.controller, sc, robot, gains=gains, dt=args.dt, substeps=args.substeps)
    indices = compute_indices(res)
    failure = None
    if plot is not None:
        from .report.plotting import plot_comparison

        title = f"{args.controller.upper()}, {args.scenario}"
        failure = _try_write(lambda: plot_comparison({args.controller: res}, plot, title))
    if args.json:
        doc = {
            "controller": args.controller,
            "scenario": args.scenario,
            "robot": args.robot,
            **({"robot_options": options} if (options := _robot_options(args)) else {}),
            **_effects_doc(sc),
            "indices": indices,
        }
        if plot is not None:
            doc["plot"] = None if failure else str(plot)
        print(dumps(doc))
    else:
        print(f"scenario {args.scenario}, dt = {args.dt} s, {args.substeps} RK4 substep(s)")
        _print_effects(sc)
        print(indices_table({args.controller: indices}))
        if "limit_verdict" in indices:
            print(f"limits: {indices['limit_verdict']}")
        if plot is not None and failure is None:
            print(f"figure: {plot}")
    if failure is not None:
        raise failure  # after the indices: the run's numbers are never lost to a full disk
    return 0


def _same_file(a: str, b: str) -> bool:
    """Whether paths ``a`` and ``b`` name one file (False when either cannot be resolved: the
    output check then names what is wrong with it)."""
    try:
        return bool(a.strip()) and Path(a).resolve() == Path(b).resolve()
    except (OSError, RuntimeError):  # a loop of symbolic links
        return False


def _try_write(write: Callable[[], object]) -> OutputError | None:
    """Run ``write``; the OutputError it raised (a full disk), or None."""
    try:
        write()
    except OutputError as exc:
        return exc
    return None


def _cmd_compare(args: argparse.Namespace) -> int:
    from .control.controllers import CONTROLLERS

    default = f"compare_{args.scenario}.png"
    plot = _figure_path(default if args.plot is None else args.plot, default, "--plot")
    assert plot is not None  # a name was given
    gains = _gains_per_controller(args.gains, CONTROLLERS)

    from .report.plotting import plot_comparison
    from .sim.metrics import compute_indices
    from .studies.experiment import compare

    robot = _robot(args)
    sc = _scenario_with_effects(args, robot)
    results = compare(sc, CONTROLLERS, robot, gains=gains, dt=args.dt, substeps=args.substeps)
    indices = {name: compute_indices(res) for name, res in results.items()}
    title = f"all controllers, {args.scenario}"
    from .report.reproduce import scenario_windows

    windows = scenario_windows(sc)
    failure = _try_write(lambda: plot_comparison(results, plot, title, windows))
    if args.json:
        doc = {"scenario": args.scenario, "robot": args.robot, **_effects_doc(sc)}
        if options := _robot_options(args):
            doc["robot_options"] = options
        print(dumps({**doc, "indices": indices, "plot": None if failure else str(plot)}))
    else:
        print(f"scenario {args.scenario}, dt = {args.dt} s")
        _print_effects(sc)
        print(indices_table(indices))
        if failure is None:
            print(f"figure: {plot}")
    if failure is not None:
        raise failure
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    out = check_output_file(args.out, "--out")
    plot = _figure_path(args.plot, f"pso_{args.controller}_{args.scenario}.png", "--plot")
    if plot is not None and plot.resolve() == out.resolve():
        raise InputError(f"--out and --plot are the same file: {out}")

    from .studies.executors import make_executor
    from .studies.tuning import TuningInterrupted, check_objective, condition_set, tune

    objective = check_objective(args.objective)
    executor = make_executor(args.workers, args.scheduler, timeout=_timeout(args))
    robot = _robot(args)
    held_out = None
    if args.conditions is not None:
        names, held_out = condition_set(args.conditions, robot)
        scenario = [_with_payload(args, name, robot) if args.payload else name for name in names]
    else:
        scenario = _with_payload(args, args.scenario, robot)
        _warn_infeasible(_as_scenario(scenario, robot), robot)
    try:
        result = tune(
            args.controller,
            scenario,
            robot,
            objective=objective,
            held_out=held_out or None,
            n_particles=args.particles,
            iters=args.iters,
            seed=args.seed,
            warm_start=args.warm_start,
            progress=not args.quiet,
            checkpoint=out,
            executor=None if args.workers is None and args.scheduler is None else executor,
        )
    except TuningInterrupted as exc:
        r = exc.result
        kept = (
            f'best-so-far gains (ITAE {r.best_cost:.6g}, marked "interrupted": true) saved to {out}'
            if exc.checkpoint is not None
            else f"every particle so far diverged; nothing written to {out}"
        )
        print(
            f"armfuzzy: interrupted after {r.iterations_completed} of {args.iters} PSO "
            f"iterations; {kept}",
            file=sys.stderr,
        )
        return 130
    except KeyboardInterrupt:
        print(
            "armfuzzy: interrupted before the first PSO iteration completed; nothing saved",
            file=sys.stderr,
        )
        return 130
    finally:
        executor.close()
    if plot is not None:
        from .report.plotting import plot_tuning_history

        plot_tuning_history(
            {args.controller: result},
            plot,
            f"PSO, {args.controller.upper()} on {args.scenario}",
        )
    n_div = sum(result.diverged_per_iteration)
    if result.failed:
        print(
            f"armfuzzy: error: tuning failed: every particle of {len(result.cost_history)} "
            f"iterations diverged or did no better than the penalty "
            f"({result.settings['penalty']:g}, the cost of a diverged run; {n_div} diverged "
            f"evaluations); nothing written to {out}: narrow the bounds or start from working "
            "gains (--warm-start)",
            file=sys.stderr,
        )
        return 2
    what = "ITAE" if len(result.conditions) <= 1 else f"{result.objective} ITAE"
    print(
        f"best {what} {result.best_cost:.6g} after {len(result.cost_history)} iterations "
        f"({n_div} diverged particle evaluations); gains written to {out}"
    )
    for key, label in (("tuning", "tuning conditions"), ("held_out", "held-out conditions")):
        part = result.evaluation.get(key)
        if part:
            print(
                f"  {label} ({', '.join(part['conditions'])}): {result.objective} ITAE tuned "
                f"{part['tuned']:.6g}, defaults {part['defaults']:.6g}"
            )
    from .studies.tuning import tuned_variables

    for key in tuned_variables(args.controller):
        values = np.asarray(result.best_gains[key], dtype=float).round(6).tolist()
        print(f"  {key} = {values}")
    if plot is not None:
        print(f"figure: {plot}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .studies.sweep import EXAMPLE_SPEC, Study, SweepInterrupted, run_study

    if args.example_spec:
        if args.spec is not None or args.out is not None:
            raise InputError("--example-spec takes no SPEC and no --out")
        print(EXAMPLE_SPEC, end="")
        return 0
    if args.spec is None or args.out is None:
        raise InputError("give a study spec and --out FILE.parquet (or --example-spec)")
    study = Study.from_toml(args.spec)  # the spec checked first (a folder, a FIFO, a loop)
    if _same_file(args.out, args.spec):
        raise InputError(f"--out {args.out} is the study spec {args.spec}: give another file")
    try:
        summary = run_study(
            study,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            keep_series=args.keep_series,
            progress=not args.quiet,
            timeout=_timeout(args),
        )
    except SweepInterrupted as exc:
        print(f"armfuzzy: {exc}", file=sys.stderr)
        return 130
    print(summary.line())
    if summary.n_failed:
        import pyarrow.parquet as pq

        errors = pq.read_table(summary.out, columns=["status", "error"]).to_pydict()
        first = next(e for st, e in zip(errors["status"], errors["error"]) if st == "failed")
        n = summary.n_failed
        what = "every run" if n == summary.n_runs else f"{n} run{'s' if n != 1 else ''}"
        print(
            f"armfuzzy: {'error' if what == 'every run' else 'warning'}: {what} of the study "
            f"failed (the table's error column; the first: {_one_line(first)})",
            file=sys.stderr,
        )
        if what == "every run":
            return 2
    return 0


def _cmd_robustness(args: argparse.Namespace) -> int:
    out = check_output_dir(args.out, "--out")
    from .studies.robustness import CampaignInterrupted, run_campaign

    say = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    try:
        campaign = run_campaign(
            args.robot,
            args.budget,
            args.seed,
            workers=args.workers,
            progress=say or False,
            out=out,
            resume=args.resume,
        )
    except CampaignInterrupted as exc:
        print(f"armfuzzy: {exc}", file=sys.stderr)
        return 130
    written = campaign.written or {}
    t = campaign.table
    print(
        f"{len(t)} runs ({int(t['diverged'].sum())} diverged) in {campaign.wall_time:.1f} s "
        f"on {campaign.executor}; wrote {', '.join(str(p) for p in written.values())}"
    )
    return 0


def _robustness_parser(sub) -> None:
    from .studies.robustness import BUDGETS

    p = sub.add_parser(
        "robustness",
        help="run the robustness campaign and the adaptation study; table, heat maps, summary",
        description="Run every controller over families of references, disturbances, "
        "payloads, model errors and initial offsets (batched sweeps), and the AFSMC adaptation "
        "study; write campaign.parquet (a row per run), heat maps (controller x disturbance "
        "scale x payload) and summary.md (numbers computed from the table) into --out. "
        "Each finished study is saved in --out/studies/ as it completes; after Ctrl-C, "
        "--resume runs the rest.",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output folder, created")
    p.add_argument(
        "--budget",
        choices=tuple(BUDGETS),
        default="small",
        help="tiny (tests, seconds), small (a few minutes), full (the study to cite); "
        "default %(default)s",
    )
    p.add_argument(
        "--robot", default="thesis", metavar="NAME|PATH.urdf", help="the arm (default thesis)"
    )
    p.add_argument("--seed", type=_seed, default=0, help="seed of the model-error draws and PSO")
    p.add_argument(
        "--workers",
        type=_positive_int,
        metavar="N",
        help='run the chunks on a Dask LocalCluster of N processes (pip install "armfuzzy[dask]")',
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="finish an interrupted campaign in --out (its studies/ folder), running only the "
        "studies not saved yet",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd_robustness)


def _executor_options(p: argparse.ArgumentParser, what: str) -> None:
    """``--workers N | --scheduler ADDRESS`` (and ``--timeout``) of ``sweep`` and ``tune``."""
    group = p.add_mutually_exclusive_group()
    group.add_argument(
        "--workers",
        type=_positive_int,
        metavar="N",
        help=f"{what} on a Dask LocalCluster of N worker processes (needs the dask extra: "
        'pip install "armfuzzy[dask]")',
    )
    group.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help=f"{what} on a running Dask cluster ('dask scheduler', 'dask worker ADDRESS')",
    )
    p.add_argument(
        "--timeout",
        type=_positive_float,
        help="seconds to try to reach --scheduler (default 10)",
    )


def _timeout(args: argparse.Namespace) -> float:
    """``--timeout``, which only a ``--scheduler`` takes (default: executors.CONNECT_TIMEOUT)."""
    from .studies.executors import CONNECT_TIMEOUT

    if args.timeout is None:
        return CONNECT_TIMEOUT
    if args.scheduler is None:
        raise InputError("--timeout is how long to try to reach --scheduler: give --scheduler too")
    return args.timeout


def _sweep_parser(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a parameter study (TOML spec): a row per run in a Parquet table",
        description="Run a study: every run of the spec's grid and random samples, chunked "
        "into batched simulations, in-process or on Dask; results (a row per run: parameters, "
        "indices, diverged, status) to a Parquet file, written chunk by chunk into OUT.parts/ "
        "and joined at the end. 'armfuzzy sweep --example-spec' prints a commented spec.",
    )
    p.add_argument("spec", nargs="?", metavar="SPEC.toml", help="the study spec")
    p.add_argument("--out", metavar="FILE.parquet", help="the result table to write")
    p.add_argument(
        "--example-spec", action="store_true", help="print a valid, commented spec and exit"
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted study (its OUT.parts/ folder), skipping finished chunks",
    )
    p.add_argument(
        "--keep-series",
        action="store_true",
        help="also keep the time series (q, v, tau, e): one .npz per chunk in OUT.series/ "
        "(armfuzzy.studies.sweep.load_series reads a run's)",
    )
    _executor_options(p, "run the chunks")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)


def _comparison_names(arg: str | None) -> tuple[str, ...]:
    from .control.controllers import CONTROLLERS

    if arg is None:
        return ("smc", "fsmc", "afsmc")
    names = tuple(name.strip() for name in arg.split(","))
    for name in names:
        if name not in CONTROLLERS:
            raise InputError(
                f"--controllers: unknown controller {name!r}; valid: {', '.join(CONTROLLERS)}"
            )
    if len(set(names)) != len(names):
        raise InputError(f"--controllers names a controller twice: {arg}")
    return names


def _cmd_animate(args: argparse.Namespace) -> int:
    if args.compare == bool(args.controller):
        raise InputError("give either --controller NAME or --compare")
    if args.controllers is not None and not args.compare:
        raise InputError("--controllers goes with --compare")
    if args.fps > 1.0 / 1e-3:
        raise InputError(
            f"--fps {args.fps:g} is above the 1000 samples per second the runs are recorded at"
        )
    out = check_output_file(args.out, "--out")
    if not str(out).lower().endswith((".html", ".htm")):
        raise InputError(f"--out must name an .html file, got {out}")
    if args.compare:
        names = _comparison_names(args.controllers)
        gains = _gains_per_controller(args.gains, names)
    else:
        names = (args.controller,)
        single = _single_gains(args.gains, args.controller)
        gains = {} if single is None else {args.controller: single}

    from .report.animation import export_html
    from .studies.experiment import compare

    robot = _robot(args)
    scenario = _with_payload(args, args.scenario, robot)
    _warn_infeasible(_as_scenario(scenario, robot), robot)
    runs = compare(scenario, names, robot, gains=gains)
    path = export_html(runs, out, robot, fps=args.fps)
    print(
        f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB, {', '.join(runs)} on {args.scenario})"
    )
    return 0


def _cmd_verify(args: argparse.Namespace) -> int:
    out = check_output_dir(args.out, "--out")

    from .core.files import write_text_atomic
    from .report.plotting import plot_open_loop
    from .studies.verification import run_open_loop_verification

    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    try:
        with output_lock(out / FOLDER_LOCK, f"--out {out}"):  # before the work: names a holder
            runs = run_open_loop_verification(duration=args.duration)
            figure = plot_open_loop(
                {k: r.result for k, r in runs.items()}, out / "open_loop_verification.png"
            )
            summary = {k: r.summary() for k, r in runs.items()}
            write_text_atomic(out / "open_loop_verification.json", dumps(summary) + "\n")
    except BaseException:
        if created and not any(out.iterdir()):
            out.rmdir()  # a refused run leaves no folder behind
        raise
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
    out = check_output_dir(args.out, "--out")

    from .report.reproduce import reproduce

    out.mkdir(parents=True, exist_ok=True)
    with output_lock(out / FOLDER_LOCK, f"--out {out}"):
        reproduce(out, quick=args.quick, quiet=args.quiet)
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``armfuzzy: error: ...`` (no usage block), exit 2."""

    def error(self, message: str):
        self.exit(2, f"armfuzzy: error: {_one_line(message)} (see '{self.prog} --help')\n")


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _integer(low: int, high: int | None = None, range_text: str = "") -> Callable[[str], int]:
    """An argparse type: an integer >= ``low`` (and < ``high``, shown as ``range_text``)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if value < low:
            what = f"in {range_text}" if range_text and low != 1 else f">= {low}"
            raise argparse.ArgumentTypeError(f"must be an integer {what}, got {text!r}")
        if high is not None and value >= high:
            raise argparse.ArgumentTypeError(f"must be an integer in {range_text}, got {text!r}")
        return value

    return parse


_positive_int = _integer(1, 2**53 + 1, "[1, 2**53]")
_swarm_size = _integer(1, 1_000_001, "[1, 1000000] (each particle is an arm of the batch)")
_seed = _integer(0, 2**32, "[0, 2**32)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``armfuzzy`` and its subcommands."""
    from .control.controllers import CONTROLLERS
    from .studies.scenarios import SCENARIOS

    parser = _Parser(
        prog="armfuzzy",
        description="Adaptive fuzzy sliding mode control of robot arms (thesis reproduction).",
        epilog="Exit status: 0 success; 2 bad input or a run that cannot complete (one line "
        "'armfuzzy: error: ...' on stderr); 130 interrupted; 1 an internal error (a bug). "
        "Output paths are checked before any work starts. JSON output is strict: a value that "
        "is not finite, such as a settling time never reached, is null.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def controller_option(p, required=True):
        p.add_argument(
            "--controller",
            required=required,
            choices=CONTROLLERS,
            metavar="NAME",
            help=f"one of: {', '.join(CONTROLLERS)}",
        )

    def robot_option(p):
        from .robot.robots import names

        p.add_argument(
            "--robot",
            default="thesis",
            metavar="NAME|PATH",
            help=f"the arm (default: thesis); one of {', '.join(names())}, or a URDF or MJCF "
            "(MuJoCo .xml) file",
        )
        p.add_argument(
            "--tool-frame",
            metavar="FRAME",
            help="the tool frame (default: the preset's, else "
            "a frame named tool, else the last frame, announced)",
        )
        p.add_argument(
            "--lock-joints",
            metavar="J1,J2",
            help="joints held at 0 (grippers, fingers), comma-separated; replaces a preset's",
        )
        p.add_argument(
            "--payload",
            type=_payload,
            metavar="KG[@FRAME]",
            help="a point mass on the plant for the whole run, at the tool frame unless @FRAME "
            "(the controller's model does not know it)",
        )
        p.add_argument(
            "--package-dir",
            action="append",
            metavar="DIR",
            help="a folder searched for package:// meshes (repeatable; before ROS_PACKAGE_PATH "
            "and the URDF's parent folders)",
        )
        p.add_argument(
            "--strict",
            action="store_true",
            help="refuse what otherwise loads with a warning (a massless link with inertia, a "
            "small triangle-inequality violation, a missing mesh)",
        )
        p.add_argument(
            "--continuous",
            choices=("refuse", "revolute"),
            help="URDF continuous joints: refused (default) or built as revolute joints with "
            "no position limit",
        )
        p.add_argument(
            "--joint-friction",
            choices=("plant", "ignore"),
            help="the file's joint damping and friction: the plant's friction (default) or "
            "left out",
        )

    def sim_options(p):
        robot_option(p)
        p.add_argument(
            "--scenario",
            required=True,
            choices=SCENARIOS,
            metavar="NAME",
            help=f"one of: {', '.join(SCENARIOS)}",
        )
        p.add_argument(
            "--dt", type=_positive_float, default=1e-3, help="control period [s] (default 1e-3)"
        )
        p.add_argument(
            "--substeps", type=_positive_int, default=1, help="RK4 steps per control period"
        )
        p.add_argument(
            "--effects",
            metavar="LIST",
            help="realism effects to switch on, comma-separated from "
            f"{','.join(_EFFECTS)}; or all, or none (default: the scenario's: all for "
            "realistic, none for the others). On another scenario they are the robot's "
            "realistic values (scenarios.realistic_effects)",
        )
        p.add_argument(
            "--seed",
            type=_seed,
            default=None,
            help="seed of the sensor noise (default 0; needs realistic or --effects)",
        )
        p.add_argument("--json", action="store_true", help=_JSON_HELP)

    p = sub.add_parser(
        "simulate",
        help="run one controller on one scenario, print its indices",
        description="Run one controller on one scenario and print its indices.",
    )
    controller_option(p)
    sim_options(p)
    p.add_argument(
        "--gains",
        action="append",
        metavar="FILE",
        help="JSON gains file (from 'armfuzzy tune') for this controller",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="write an error/torque figure (format from the extension: .png, .pdf, .svg ...); "
        "an existing folder DIR gets DIR/CONTROLLER_SCENARIO.png",
    )
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser(
        "compare",
        help="run every controller on one scenario: table and figure",
        description=f"Run every controller ({', '.join(CONTROLLERS)}) on one scenario.",
    )
    sim_options(p)
    p.add_argument(
        "--gains",
        action="append",
        metavar="FILE",
        help="gains file, applied to the controller it names (repeat for several)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="figure path (default compare_SCENARIO.png); an existing folder DIR gets "
        "DIR/compare_SCENARIO.png",
    )
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser(
        "tune",
        help="PSO-tune kp, ki, kd (thesis preset) and write a gains file",
        description="Tune a controller's kp, ki, kd per joint with pyswarms' "
        "GlobalBestPSO (default: the thesis preset, 10 particles x 10 iterations, "
        "w = 0.9, c1 = c2 = 1.8, the thesis's bounds; fitness = ITAE). --out is written after "
        'every iteration (the best so far, "iterations_completed": k) and at the end; on '
        'Ctrl-C it keeps the best so far, marked "interrupted": true (exit status 130). '
        "On another robot the box is sized around its defaults.",
    )
    controller_option(p)
    robot_option(p)
    p.add_argument(
        "--scenario",
        default="disturbance-1",
        choices=SCENARIOS,
        metavar="NAME",
        help=f"objective scenario (default %(default)s), one of: {', '.join(SCENARIOS)}",
    )
    p.add_argument(
        "--conditions",
        metavar="FAMILY|FILE",
        help="tune over a set of conditions instead of one scenario: a family (disturbances, "
        'payloads, noise, mixed) or a JSON file {"conditions": [...], "held_out": [...]}; the '
        "result is checked on the held-out ones too",
    )
    p.add_argument(
        "--objective",
        default="mean",
        metavar="mean|worst|qNN",
        help="a particle's cost over the conditions: the mean ITAE (default), the worst, or a "
        "percentile (q90)",
    )
    p.add_argument("--particles", type=_swarm_size, default=10, help="swarm size (default 10)")
    p.add_argument("--iters", type=_positive_int, default=10, help="iterations (default 10)")
    p.add_argument("--seed", type=_seed, default=0, help="random seed (default 0)")
    p.add_argument(
        "--warm-start",
        action="store_true",
        help="put the default gains (clipped to the bounds) in the initial swarm",
    )
    p.add_argument(
        "--out", required=True, metavar="FILE", help="gains file to write (JSON, not a folder)"
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="convergence figure; an existing folder DIR gets DIR/pso_CONTROLLER_SCENARIO.png",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _executor_options(p, "evaluate each swarm")
    p.set_defaults(func=_cmd_tune)

    p = sub.add_parser(
        "animate",
        help="export a Meshcat animation as one offline HTML file",
        description="Simulate and write a self-contained HTML animation (meshcat "
        "viewer embedded: plays offline, no server).",
    )
    controller_option(p, required=False)
    robot_option(p)
    p.add_argument(
        "--compare",
        action="store_true",
        help="several controllers side by side (default smc, fsmc, afsmc)",
    )
    p.add_argument("--controllers", metavar="LIST", help="with --compare: comma-separated names")
    p.add_argument(
        "--scenario",
        required=True,
        choices=SCENARIOS,
        metavar="NAME",
        help=f"one of: {', '.join(SCENARIOS)}",
    )
    p.add_argument(
        "--gains",
        action="append",
        metavar="FILE",
        help="gains file; with --compare repeat it, each applied to the controller it names "
        "(which must be in the comparison)",
    )
    p.add_argument(
        "--fps",
        type=_positive_float,
        default=30.0,
        help="animation frames per second of simulated time (default 30, at most 1000)",
    )
    p.add_argument("--out", required=True, metavar="FILE.html", help="HTML file to write")
    p.set_defaults(func=_cmd_animate)

    p = sub.add_parser(
        "verify",
        help="open-loop model verification (thesis Fig. 3.3-3.5)",
        description="Run the thesis's three open-loop runs from (30, 40, 20) deg "
        "under tau = 0, +20, -20 N m on joint 1; write a figure and a JSON summary "
        "(strict JSON).",
    )
    p.add_argument(
        "--out", default="armfuzzy-output", help="output folder, created (default: %(default)s)"
    )
    p.add_argument("--duration", type=_positive_float, default=10.0, help="seconds (default 10)")
    p.set_defaults(func=_cmd_verify)

    p = sub.add_parser(
        "reproduce",
        help="run the thesis reproduction, write figures and a summary",
        description="Run every reproduced thesis figure/table into --out: PNG figures, gains "
        "files, HTML animations and summary.json (strict JSON: a settling time never "
        "reached is null).",
    )
    p.add_argument(
        "--out", default="armfuzzy-output", help="output folder, created (default: %(default)s)"
    )
    p.add_argument("--quick", action="store_true", help="shortened runs, for smoke tests")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd_reproduce)
    _sweep_parser(sub)
    _robustness_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 success, 2 bad input or a failed run, 130 interrupted, 1 internal error
        (see the module docstring). Errors are one line on stderr, never a traceback.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    with warnings.catch_warnings():
        warnings.showwarning = _warning_line
        return _run(args)


def _warning_line(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line ``armfuzzy: warning: ...`` (not Python's file:line: source)."""
    print(f"armfuzzy: warning: {_one_line(message)}", file=sys.stderr, flush=True)


def _run(args: argparse.Namespace) -> int:
    try:
        return int(args.func(args))
    except BrokenPipeError:
        # The reader went away (``| head``): nothing to tell it; stdout must not be flushed again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except MemoryBudgetError as exc:
        # The library's advice names its own options; the command line has --duration.
        print(
            f"armfuzzy: error: the run would record {exc.nbytes / 1e9:.3g} GB, above the "
            f"{exc.budget / 1e9:.3g} GB memory budget: at this dt the run may last at most "
            f"{exc.duration_fit:.6g} s (shorten it, or give a larger --dt)",
            file=sys.stderr,
        )
        return 2
    except (ArmfuzzyError, OSError) as exc:
        print(f"armfuzzy: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("armfuzzy: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        # The last line of defence: armfuzzy raises its own errors for bad input, so anything
        # else is a bug; say so, in one line, and keep the traceback for whoever debugs it.
        if os.environ.get("ARMFUZZY_DEBUG"):
            raise
        print(
            f"armfuzzy: error: internal error (a bug in armfuzzy, please report it; "
            f"ARMFUZZY_DEBUG=1 shows the traceback): {type(exc).__name__}: {_one_line(exc)}",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
