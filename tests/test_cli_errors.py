"""Every bad input to the ``armfuzzy`` CLI: one line ``armfuzzy: error: ...``, exit 2, no traceback,
and nothing simulated or written first."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

import armfuzzy.report.reproduce
import armfuzzy.studies.experiment
import armfuzzy.studies.tuning
import armfuzzy.studies.verification
from armfuzzy.cli import main


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse's own exits
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, *fragments: str) -> str:
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("armfuzzy: error: "), err
    assert code == 2, err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


@pytest.fixture
def no_work(monkeypatch):
    """Any simulation, PSO or reproduction started is a failure of the test (exit 1 'bug')."""

    def forbidden(*args, **kwargs):
        raise AssertionError("work started before the input was checked")

    monkeypatch.setattr(armfuzzy.studies.experiment, "run_scenario", forbidden)
    monkeypatch.setattr(armfuzzy.studies.tuning, "evaluate_swarm", forbidden)
    monkeypatch.setattr(armfuzzy.studies.verification, "run_open_loop_verification", forbidden)
    monkeypatch.setattr(armfuzzy.report.reproduce, "reproduce", forbidden)


def _probe_fails(folder: Path) -> bool:
    try:
        fd, name = tempfile.mkstemp(dir=folder)
    except OSError:
        return True
    os.close(fd)
    os.unlink(name)
    return False


@pytest.fixture
def unwritable_dir(tmp_path):
    """A folder this process cannot create files in (chmod, or /sys when running as root)."""
    folder = tmp_path / "read-only"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        if _probe_fails(folder):
            yield folder
        elif Path("/sys").is_dir() and _probe_fails(Path("/sys")):
            yield Path("/sys")
        else:
            pytest.skip("no unwritable folder available (root without a read-only /sys)")
    finally:
        folder.chmod(0o700)


# --- gains files ------------------------------------------------------------------------------

BAD_GAINS = {
    "string-value": ('{"controller": "smc", "gains": {"kp": "fast"}}', ["'kp'", "'fast'"]),
    "dict-value": ('{"controller": "smc", "gains": {"kp": {"a": 1}}}', ["'kp'", '{"a": 1}']),
    "null-value": ('{"controller": "smc", "gains": {"k": null}}', ["'k'", "null"]),
    "bool-value": ('{"controller": "smc", "gains": {"kd": true}}', ["'kd'", "true"]),
    "list-for-name": (
        '{"controller": "afsmc", "gains": {"supervisor": ["amer2011"]}}',
        ["'supervisor'", "preset names"],
    ),
    "nested-too-deep-layer": (
        '{"controller": "smc", "gains": {"boundary_layer": [[[0.1, 0.2, 0.3]]]}}',
        ["'boundary_layer'", "a number, a list of numbers"],
    ),
    "list-of-strings": ('{"controller": "smc", "gains": {"kp": ["a", 1, 2]}}', ["'kp'"]),
    "ragged-batch": ('{"controller": "smc", "gains": {"kp": [[1, 2, 3], [1, 2]]}}', ["'kp'"]),
    "empty-list": ('{"controller": "smc", "gains": {"kp": []}}', ["'kp'"]),
    "nested-too-deep": ('{"controller": "smc", "gains": {"kp": [[[1, 2, 3]]]}}', ["'kp'"]),
    "unknown-supervisor": (
        '{"controller": "afsmc", "gains": {"supervisor": "nope"}}',
        ["'supervisor'", "amer2011", "'nope'"],
    ),
    "numeric-supervisor": (
        '{"controller": "afsmc", "gains": {"supervisor": 3}}',
        ["'supervisor'", "amer2011"],
    ),
    "nan": ('{"controller": "smc", "gains": {"kp": NaN}}', ["NaN"]),
    "infinity": ('{"controller": "smc", "gains": {"kp": [1, Infinity, 2]}}', ["Infinity"]),
    "overflow": ('{"controller": "smc", "gains": {"kp": 1e999}}', ["1e999"]),
    "not-json": ("{kp: 1", ["not valid JSON"]),
    "not-an-object": ("[1, 2, 3]", ["'controller' and 'gains'"]),
    "gains-not-object": ('{"controller": "smc", "gains": [1, 2]}', ["'controller' and 'gains'"]),
    "unknown-controller": ('{"controller": "lqr", "gains": {}}', ["unknown controller 'lqr'"]),
    "controller-not-string": ('{"controller": ["smc"], "gains": {}}', ["unknown controller"]),
    "unknown-gain": ('{"controller": "smc", "gains": {"lambda": 1}}', ["'lambda'", "valid:"]),
    "other-controller": ('{"controller": "fsmc", "gains": {}}', ["'fsmc', not"]),
}


@pytest.mark.parametrize("case", sorted(BAD_GAINS))
def test_bad_gains_file(case, tmp_path, capsys, no_work):
    text, fragments = BAD_GAINS[case]
    controller = "afsmc" if "supervisor" in case else "smc"
    gains = tmp_path / f"{case}.json"
    gains.write_text(text)
    argv = ["simulate", "--controller", controller, "--scenario", "payload", "--gains", gains]
    code, _, err = run_cli(argv, capsys)
    line = assert_one_line_error(code, err, *fragments)
    assert str(gains) in line  # the file is named


@pytest.mark.parametrize(
    "value, fragments",
    [([1, 2], ["kp", "shape"]), (-1, ["kp", ">= 0"]), ([[1, 2, 3], [4, 5, 6]], ["batch"])],
    ids=["wrong-shape", "negative", "batch-for-one-arm"],
)
def test_gains_of_the_right_type_but_a_bad_value(value, fragments, tmp_path, capsys):
    """Shapes and ranges depend on the arm: the controller checks them, still as one line."""
    gains = tmp_path / "g.json"
    gains.write_text(json.dumps({"controller": "smc", "gains": {"kp": value}}))
    argv = ["simulate", "--controller", "smc", "--scenario", "payload", "--gains", gains]
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, *fragments)


def test_missing_gains_file(tmp_path, capsys, no_work):
    argv = ["simulate", "--controller", "smc", "--scenario", "payload"]
    code, _, err = run_cli([*argv, "--gains", tmp_path / "none.json"], capsys)
    assert_one_line_error(code, err, "gains file not found", "none.json")


def test_two_gains_files_for_one_controller(tmp_path, capsys, no_work):
    g = tmp_path / "g.json"
    g.write_text('{"controller": "smc", "gains": {}}')
    argv = ["simulate", "--controller", "smc", "--scenario", "payload", "--gains", g, "--gains", g]
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, "one --gains file")


# --- names and numbers ------------------------------------------------------------------------

BAD_ARGS = {
    "unknown-controller": (
        ["simulate", "--controller", "lqr", "--scenario", "payload"],
        ["--controller", "'lqr'", "afsmc"],
    ),
    "unknown-scenario": (
        ["simulate", "--controller", "smc", "--scenario", "moon"],
        ["--scenario", "'moon'", "payload"],
    ),
    "compare-unknown-scenario": (["compare", "--scenario", "moon"], ["'moon'"]),
    "tune-unknown-controller": (["tune", "--controller", "lqr", "--out", "x.json"], ["'lqr'"]),
    "effects-all-and-none": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--effects", "all,none"],
        ["all and none stand alone", "--effects all"],
    ),
    "effects-all-and-one": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--effects", "all,friction"],
        ["all stands alone"],
    ),
    "effects-twice": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--effects", "delay,delay"],
        ["delay given twice"],
    ),
    "particles-huge": (
        ["tune", "--controller", "smc", "--particles", "9" * 20, "--out", "x.json"],
        ["--particles", "[1, 1000000]"],
    ),
    "particles-beyond-the-cap": (
        ["tune", "--controller", "smc", "--particles", "2000000", "--out", "x.json"],
        ["--particles", "2000000", "[1, 1000000]"],
    ),
    "out-empty": (["robustness", "--out", ""], ["--out is empty"]),
    "verify-out-empty": (["verify", "--out", ""], ["--out is empty"]),
    "tune-out-empty": (["tune", "--controller", "smc", "--out", ""], ["--out is empty"]),
    "plot-empty": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--plot", ""],
        ["--plot is empty"],
    ),
    "timeout-without-scheduler": (
        ["tune", "--controller", "smc", "--out", "x.json", "--timeout", "1"],
        ["--timeout", "give --scheduler too"],
    ),
    "robot-empty": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--robot", ""],
        ["the robot name is empty"],
    ),
    "robot-is-a-folder": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--robot", "/tmp"],
        ["robot '/tmp' is a folder", "give its .urdf file"],
    ),
    "gains-is-a-folder": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--gains", "/tmp"],
        ["gains file /tmp is a folder"],
    ),
    "gains-is-a-device": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--gains", "/dev/null"],
        ["gains file /dev/null is a character device, not a regular file"],
    ),
    "scheduler-http": (
        ["tune", "--controller", "smc", "--out", "x.json", "--scheduler", "http://127.0.0.1:1"],
        ["unknown scheme http://", "tcp://HOST:PORT"],
    ),
    "scheduler-tls": (
        ["tune", "--controller", "smc", "--out", "x.json", "--scheduler", "tls://127.0.0.1:1"],
        ["tls:// needs TLS certificates", "DaskExecutor(client)"],
    ),
    "scheduler-made-up-scheme": (
        ["tune", "--controller", "smc", "--out", "x.json", "--scheduler", "foo://x"],
        ["unknown scheme foo://"],
    ),
    "scheduler-no-port": (
        ["tune", "--controller", "smc", "--out", "x.json", "--scheduler", "tcp://127.0.0.1"],
        ["tcp://HOST:PORT", "'tcp://127.0.0.1'"],
    ),
    "scheduler-port-out-of-range": (
        ["tune", "--controller", "smc", "--out", "x.json", "--scheduler", "tcp://h:70000"],
        ["port 70000"],
    ),
    "workers-beyond-the-cap": (
        ["tune", "--controller", "smc", "--out", "x.json", "--workers", "1000"],
        ["--workers 1000", "at most", "per CPU", "--scheduler"],
    ),
    "dt-not-a-number": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--dt", "fast"],
        ["--dt", "'fast'"],
    ),
    "dt-nan": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--dt", "nan"],
        ["--dt", "finite"],
    ),
    "dt-inf": (
        ["compare", "--scenario", "payload", "--dt", "inf"],
        ["--dt", "finite"],
    ),
    "dt-negative": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--dt", "-0.001"],
        ["--dt", "> 0"],
    ),
    "substeps-zero": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--substeps", "0"],
        ["--substeps", ">= 1"],
    ),
    "substeps-fraction": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--substeps", "1.5"],
        ["--substeps", "'1.5'"],
    ),
    "particles-text": (
        ["tune", "--controller", "smc", "--out", "x.json", "--particles", "ten"],
        ["--particles", "'ten'"],
    ),
    "iters-zero": (
        ["tune", "--controller", "smc", "--out", "x.json", "--iters", "0"],
        ["--iters", ">= 1"],
    ),
    "seed-negative": (
        ["tune", "--controller", "smc", "--out", "x.json", "--seed", "-1"],
        ["--seed", "2**32"],
    ),
    "fps-zero": (
        [
            "animate",
            "--controller",
            "smc",
            "--scenario",
            "payload",
            "--out",
            "a.html",
            "--fps",
            "0",
        ],
        ["--fps"],
    ),
    "duration-text": (["verify", "--duration", "long"], ["--duration", "'long'"]),
    "no-command": ([], ["COMMAND"]),
    "unknown-command": (["fly"], ["'fly'"]),
    "unknown-option": (["compare", "--scenario", "payload", "--colour", "red"], ["--colour"]),
    "animate-neither": (
        ["animate", "--scenario", "payload", "--out", "a.html"],
        ["--controller NAME or --compare"],
    ),
    "animate-both": (
        ["animate", "--compare", "--controller", "smc", "--scenario", "payload", "--out", "a.html"],
        ["--controller NAME or --compare"],
    ),
    "animate-controllers-without-compare": (
        ["animate", "--controller", "smc", "--controllers", "smc,fsmc", "--scenario", "payload"]
        + ["--out", "a.html"],
        ["--controllers goes with --compare"],
    ),
    "animate-unknown-in-list": (
        ["animate", "--compare", "--controllers", "smc,lqr", "--scenario", "payload"]
        + ["--out", "a.html"],
        ["'lqr'"],
    ),
    "animate-empty-name-in-list": (
        ["animate", "--compare", "--controllers", "smc,,fsmc", "--scenario", "payload"]
        + ["--out", "a.html"],
        ["unknown controller ''"],
    ),
    "animate-duplicate-in-list": (
        ["animate", "--compare", "--controllers", "smc,smc", "--scenario", "payload"]
        + ["--out", "a.html"],
        ["twice"],
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_ARGS))
def test_bad_argument(case, tmp_path, capsys, monkeypatch, no_work):
    monkeypatch.chdir(tmp_path)  # relative outputs, if any were written, would land here
    argv, fragments = BAD_ARGS[case]
    code, out, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, *fragments)
    assert out == ""
    assert list(tmp_path.iterdir()) == []


# --- output paths, checked before any work ----------------------------------------------------


def _bad_paths(tmp_path: Path, create: bool = True) -> dict[str, tuple[list, list[str]]]:
    a_file = tmp_path / "a-file.txt"
    folder = tmp_path / "folder"
    fifo = tmp_path / "fifo"
    sock = tmp_path / "sock"
    link_to_folder = tmp_path / "link-to-folder"
    spec = tmp_path / "study.toml"
    loop = tmp_path / "loop-a"
    dangling = tmp_path / "dangling"
    if create:
        a_file.write_text("x")
        folder.mkdir()
        os.mkfifo(fifo)
        import socket

        server = socket.socket(socket.AF_UNIX)
        server.bind(str(sock))  # the socket file stays after close
        server.close()
        link_to_folder.symlink_to(folder)
        loop.symlink_to(tmp_path / "loop-b")
        (tmp_path / "loop-b").symlink_to(loop)
        dangling.symlink_to(tmp_path / "nowhere")
        spec.write_text('controllers = ["smc"]\nscenario = "payload"\nduration = 0.05\n')
    missing = tmp_path / "missing" / "x"
    sim = ["simulate", "--controller", "smc", "--scenario", "payload"]
    tune = ["tune", "--controller", "smc"]
    anim = ["animate", "--controller", "smc", "--scenario", "payload"]
    return {
        "simulate-plot-missing-folder": ([*sim, "--plot", f"{missing}.png"], ["does not exist"]),
        "simulate-plot-no-extension": ([*sim, "--plot", tmp_path / "fig"], ["(none)", ".png"]),
        "simulate-plot-unknown-extension": ([*sim, "--plot", tmp_path / "f.xyz"], [".xyz"]),
        "simulate-plot-under-a-file": ([*sim, "--plot", a_file / "f.png"], ["not a folder"]),
        "compare-plot-missing-folder": (
            ["compare", "--scenario", "payload", "--plot", f"{missing}.png"],
            ["does not exist"],
        ),
        "tune-out-existing-folder": ([*tune, "--out", folder], ["existing folder"]),
        "tune-out-missing-folder": ([*tune, "--out", f"{missing}.json"], ["does not exist"]),
        "tune-plot-missing-folder": (
            [*tune, "--out", tmp_path / "g.json", "--plot", f"{missing}.png"],
            ["does not exist"],
        ),
        "tune-out-is-plot": (
            [*tune, "--out", tmp_path / "g.png", "--plot", tmp_path / "g.png"],
            ["same file"],
        ),
        "animate-out-existing-folder": ([*anim, "--out", folder], ["existing folder"]),
        "animate-out-missing-folder": ([*anim, "--out", f"{missing}.html"], ["does not exist"]),
        "verify-out-is-a-file": (["verify", "--out", a_file], ["is a file"]),
        "tune-out-fifo": ([*tune, "--out", fifo], ["FIFO", "only regular files"]),
        "tune-out-device": ([*tune, "--out", "/dev/null"], ["character device", "/dev/null"]),
        "tune-out-socket": ([*tune, "--out", sock], ["socket"]),
        "tune-out-link-to-folder": ([*tune, "--out", link_to_folder], ["link to", "folder"]),
        "animate-out-fifo": ([*anim, "--out", fifo], ["FIFO"]),
        "animate-out-device": ([*anim, "--out", "/dev/null"], ["character device"]),
        "sweep-out-fifo": (["sweep", spec, "--out", fifo], ["FIFO"]),
        "sweep-out-device": (["sweep", spec, "--out", "/dev/null"], ["character device"]),
        "sweep-out-link-to-folder": (["sweep", spec, "--out", link_to_folder], ["link to"]),
        "verify-out-fifo": (["verify", "--out", fifo], ["FIFO", "not a folder"]),
        "tune-out-link-loop": ([*tune, "--out", loop], ["loop of symbolic links"]),
        "verify-out-link-loop": (["verify", "--out", loop], ["loop of symbolic links"]),
        "verify-out-dangling-link": (["verify", "--out", dangling], ["dangling symbolic link"]),
        "sweep-out-is-the-spec": (["sweep", spec, "--out", spec], ["is the study spec"]),
        "sweep-out-link-loop": (["sweep", spec, "--out", loop], ["loop of symbolic links"]),
        "sweep-spec-link-loop": (["sweep", loop, "--out", tmp_path / "r.parquet"], ["loop"]),
        "compare-plot-empty": (["compare", "--scenario", "payload", "--plot", ""], ["is empty"]),
        "reproduce-out-under-a-file": (["reproduce", "--out", a_file / "out"], ["is a file"]),
    }


PATH_CASES = sorted(_bad_paths(Path("unused"), create=False))


@pytest.mark.parametrize("case", PATH_CASES)
def test_bad_output_path(case, tmp_path, capsys, no_work):
    argv, fragments = _bad_paths(tmp_path)[case]
    before = sorted(tmp_path.rglob("*"))
    code, out, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, *fragments)
    assert sorted(tmp_path.rglob("*")) == before  # no stray .tmp, no half-written file


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--controller", "smc", "--scenario", "payload", "--plot", "{d}/f.png"],
        ["compare", "--scenario", "payload", "--plot", "{d}/f.png"],
        ["tune", "--controller", "smc", "--out", "{d}/g.json"],
        ["tune", "--controller", "smc", "--out", "{t}/g.json", "--plot", "{d}/p.png"],
        ["animate", "--controller", "smc", "--scenario", "payload", "--out", "{d}/a.html"],
        ["verify", "--out", "{d}/out"],
        ["reproduce", "--out", "{d}"],
    ],
    ids=[
        "simulate-plot",
        "compare-plot",
        "tune-out",
        "tune-plot",
        "animate",
        "verify",
        "reproduce",
    ],
)
def test_unwritable_output(argv, unwritable_dir, tmp_path, capsys, no_work):
    argv = [a.format(d=unwritable_dir, t=tmp_path) for a in argv]
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, "not writable", str(unwritable_dir))
    assert [p.name for p in tmp_path.rglob("*")] == ["read-only"]  # nothing written anywhere


# --- behaviour at the edges -------------------------------------------------------------------


def test_simulate_plot_into_existing_folder_writes_named_figure(tmp_path, capsys):
    code, out, err = run_cli(
        ["simulate", "--controller", "ctc", "--scenario", "high-speed", "--plot", tmp_path], capsys
    )
    assert code == 0, err
    figure = tmp_path / "ctc_high-speed.png"
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"figure: {figure}" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ctc_high-speed.png"]
    assert not (tmp_path.parent / f"{tmp_path.name}.png").exists()  # the old DIR.png


def test_tune_out_existing_folder_runs_no_pso_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    calls = []
    monkeypatch.setattr(armfuzzy.studies.tuning, "evaluate_swarm", lambda *a, **k: calls.append(1))
    code, _, err = run_cli(["tune", "--controller", "smc", "--out", tmp_path, "--quiet"], capsys)
    assert_one_line_error(code, err, "existing folder", str(tmp_path))
    assert calls == [] and list(tmp_path.iterdir()) == []


def _fake_swarm(fail_at: int | None = None):
    """A cheap objective (sum of the positions) that raises Ctrl-C at evaluation ``fail_at``."""
    calls = []

    def evaluate(controller, scenario, robot, positions, **kwargs):
        calls.append(np.array(positions))
        if len(calls) == fail_at:
            raise KeyboardInterrupt
        return positions.sum(axis=1), np.zeros(len(positions), dtype=bool)

    return evaluate, calls


def test_tune_ctrl_c_saves_best_so_far_and_exits_130(tmp_path, capsys, monkeypatch):
    evaluate, calls = _fake_swarm(fail_at=3)
    monkeypatch.setattr(armfuzzy.studies.tuning, "evaluate_swarm", evaluate)
    out = tmp_path / "g.json"
    argv = ["tune", "--controller", "smc", "--out", out, "--particles", "4", "--iters", "6"]
    code, stdout, err = run_cli([*argv, "--quiet"], capsys)
    assert code == 130
    lines = err.splitlines()
    assert len(lines) == 1 and "interrupted after 2 of 6" in lines[0] and str(out) in lines[0]
    doc = json.loads(out.read_text())
    assert doc["interrupted"] is True and doc["iterations_completed"] == 2
    evaluated = np.concatenate(calls[:2])
    best = evaluated.sum(axis=1).argmin()
    assert doc["best_cost"] == pytest.approx(evaluated[best].sum(), rel=1e-12)
    assert doc["best_position"] == pytest.approx(evaluated[best].tolist(), rel=1e-12)
    assert doc["gains"]["kp"] == pytest.approx(evaluated[best][0::3].tolist(), rel=1e-12)
    assert len(doc["diverged_per_iteration"]) == 2 and len(doc["cost_history"]) == 2
    assert [p.name for p in tmp_path.iterdir()] == ["g.json"]  # no .tmp left


def test_tune_ctrl_c_before_first_iteration_saves_nothing(tmp_path, capsys, monkeypatch):
    evaluate, _ = _fake_swarm(fail_at=1)
    monkeypatch.setattr(armfuzzy.studies.tuning, "evaluate_swarm", evaluate)
    out = tmp_path / "g.json"
    code, _, err = run_cli(["tune", "--controller", "smc", "--out", out, "--quiet"], capsys)
    assert code == 130 and len(err.splitlines()) == 1 and "nothing saved" in err
    assert list(tmp_path.iterdir()) == []


def test_animate_compare_applies_each_gains_file_to_its_controller(tmp_path, capsys, monkeypatch):
    applied = {}
    real_run = armfuzzy.studies.experiment.run_scenario

    def spy(controller, scenario, robot=None, gains=None, **kwargs):
        applied[controller] = gains
        return real_run(controller, scenario, robot, gains, **kwargs)

    monkeypatch.setattr(armfuzzy.studies.experiment, "run_scenario", spy)
    smc = tmp_path / "smc.json"
    smc.write_text(json.dumps({"controller": "smc", "gains": {"boundary_layer": 0.05}}))
    fsmc = tmp_path / "fsmc.json"
    fsmc.write_text(json.dumps({"controller": "fsmc", "gains": {"kf": 4000.0}}))
    out = tmp_path / "a.html"
    argv = ["animate", "--compare", "--scenario", "high-speed", "--out", out, "--fps", "5"]
    code, _, err = run_cli([*argv, "--gains", fsmc, "--gains", smc], capsys)
    assert code == 0, err
    assert applied == {"smc": {"boundary_layer": 0.05}, "fsmc": {"kf": 4000.0}, "afsmc": None}
    assert out.stat().st_size > 0


def test_animate_compare_refuses_gains_for_a_controller_not_shown(tmp_path, capsys, no_work):
    pid = tmp_path / "pid.json"
    pid.write_text(json.dumps({"controller": "pid", "gains": {"kp": 1.0}}))
    argv = ["animate", "--compare", "--scenario", "payload", "--out", tmp_path / "a.html"]
    code, _, err = run_cli([*argv, "--gains", pid], capsys)
    assert_one_line_error(code, err, str(pid), "pid", "smc, fsmc, afsmc")


def test_animate_compare_refuses_two_files_for_one_controller(tmp_path, capsys, no_work):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for f in (a, b):
        f.write_text(json.dumps({"controller": "fsmc", "gains": {}}))
    argv = ["animate", "--compare", "--scenario", "payload", "--out", tmp_path / "x.html"]
    code, _, err = run_cli([*argv, "--gains", a, "--gains", b], capsys)
    assert_one_line_error(code, err, "two --gains files for fsmc")


def test_unexpected_exception_is_one_line_saying_bug(capsys, monkeypatch):
    def broken(*args, **kwargs):
        raise ZeroDivisionError("boom\nsecond line")

    monkeypatch.setattr(armfuzzy.studies.experiment, "run_scenario", broken)
    code, _, err = run_cli(["simulate", "--controller", "smc", "--scenario", "payload"], capsys)
    assert code == 1 and "Traceback" not in err
    assert err.splitlines() == [
        "armfuzzy: error: internal error (a bug in armfuzzy, please report it; "
        "ARMFUZZY_DEBUG=1 shows the traceback): ZeroDivisionError: boom second line"
    ]


@pytest.mark.parametrize(
    "gains",
    [
        '{"controller": "smc", "gains": {"kp": "fast"}}',
        '{"controller": "afsmc", "gains": {"supervisor": "nope"}}',
    ],
    ids=["kp-string", "unknown-supervisor"],
)
def test_console_script_error_has_no_traceback(gains, tmp_path):
    """The real entry point, in a subprocess: what a user sees."""
    f = tmp_path / "g.json"
    f.write_text(gains)
    controller = json.loads(gains)["controller"]
    proc = subprocess.run(
        [sys.executable, "-m", "armfuzzy.cli", "simulate", "--controller", controller]
        + ["--scenario", "payload", "--gains", str(f)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.splitlines()) == 1 and proc.stderr.startswith("armfuzzy: error:")


def test_a_warning_is_one_line_naming_armfuzzy(capsys):
    """Warnings printed as Python's 'file:line: ArmfuzzyWarning:' and the source line before."""
    code, out, err = run_cli(
        # CTC's reaching step in pick-and-place leaves the UR5's velocity limits.
        ["simulate", "--controller", "ctc", "--scenario", "pick-and-place", "--robot", "ur5"],
        capsys,
    )
    assert code == 0 and "itae" in out
    lines = err.splitlines()
    assert lines and all(line.startswith("armfuzzy: warning: ") for line in lines), err
    assert "left the robot's limits" in err and ".py:" not in err


# Refused by the simulator's own checks, at its start (before any tick: nothing is simulated).
AT_THE_START = {
    "dt-subnormal": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--dt", "1e-320"],
        ["control periods", "give a larger dt"],
    ),
    "substeps-huge": (
        ["simulate", "--controller", "smc", "--scenario", "payload", "--substeps", "9" * 20],
        ["substeps", "2**53"],
    ),
    "verify-duration-overflow": (
        ["verify", "--duration", "1e308", "--out", "v"],
        ["control periods"],
    ),
}


@pytest.mark.parametrize("case", sorted(AT_THE_START))
def test_bad_argument_refused_at_the_simulators_start(case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv, fragments = AT_THE_START[case]
    code, out, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, *fragments)
    assert out == "" and list(tmp_path.iterdir()) == []


def test_a_folder_a_campaign_writes_is_not_written_by_verify(tmp_path, capsys, lock_holder):
    """verify and reproduce wrote into a folder whose campaign was running."""

    from armfuzzy.core.locks import FOLDER_LOCK

    out = tmp_path / "d"
    out.mkdir()
    with lock_holder(out / FOLDER_LOCK) as pid:
        code, out_text, err = run_cli(["verify", "--duration", "0.05", "--out", out], capsys)
        assert_one_line_error(code, err, f"is being written by pid {pid}")
    assert list(out.iterdir()) == []


def test_a_closed_pipe_ends_quietly():
    """simulate --json | head -1 printed '[Errno 32] Broken pipe' (exit 2). The reader is gone
    before the first line is written (a pipe whose read end is closed), so the write fails
    inside main()."""
    code = (
        "import os, sys\n"
        "r, w = os.pipe(); os.close(r)\n"
        "sys.stdout = os.fdopen(w, 'w', buffering=1)\n"
        "from armfuzzy.cli import main\n"
        "rc = main(['simulate', '--controller', 'smc', '--scenario', 'payload', '--json'])\n"
        "sys.stderr.write(f'rc={rc}\\n')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.stderr == "rc=141\n", proc.stderr
