"""Studies (issue 12): the spec and its validation, the run table, chunked batched evaluation,
Parquet parts with resume, and the same table in-process, on a 2-worker LocalCluster and on an
external scheduler + workers started here (one of them killed mid-study); PSO on 2 workers."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
pytest.importorskip("dask.distributed")

from armfuzzy.cli import main  # noqa: E402
from armfuzzy.control.controllers import make_controller  # noqa: E402
from armfuzzy.core.errors import ArmfuzzyWarning, InputError  # noqa: E402
from armfuzzy.sim.metrics import itae  # noqa: E402
from armfuzzy.sim.simulate import simulate  # noqa: E402
from armfuzzy.studies import scenarios, sweep  # noqa: E402
from armfuzzy.studies.executors import DASK_HINT, InProcessExecutor, make_executor  # noqa: E402
from armfuzzy.studies.scenarios import Scenario, get_scenario  # noqa: E402
from armfuzzy.studies.sweep import EXAMPLE_SPEC, Study, SweepInterrupted, run_study  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

# 2 controllers x 3 disturbance scales x 3 random model errors = 18 runs; chunks of 4 -> per
# controller 4 + 4 + 1 (a lone run: the padded path), 6 chunks in all.
SMALL = Study(
    controllers=("smc", "afsmc"),
    scenario="disturbance-1",
    duration=0.3,
    grid={"disturbance_scale": [0.5, 1.0, 2.0]},
    random={"model_error": [0.8, 1.2]},
    samples=3,
    seed=7,
    chunk_size=4,
    indices=("itae", "rmse", "peak_error", "chattering", "saturation_fraction"),
)


def _bytes(path: Path) -> bytes:
    return Path(path).read_bytes()


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The small study, in-process: the table every executor must reproduce byte for byte."""
    out = tmp_path_factory.mktemp("ref") / "ref.parquet"
    run_study(SMALL, out)
    return out


@pytest.fixture(scope="module")
def cluster():
    """A 2-worker LocalCluster, started once for the module."""
    ex = make_executor(workers=2)
    yield ex
    ex.close()


# --------------------------------------------------------------------------------- the spec
def test_example_spec_is_valid_and_round_trips(tmp_path):
    spec = tmp_path / "study.toml"
    spec.write_text(EXAMPLE_SPEC)
    study = Study.from_toml(spec)
    assert study.controllers == ("smc", "fsmc", "afsmc")
    assert study.n_runs == 3 * 4 * 4
    again = Study.from_dict(study.to_dict())
    assert again == study and again.fingerprint() == study.fingerprint()


@pytest.mark.parametrize(
    "text, match",
    [
        ('controllers = ["smc"]\n[grid]\npayload = [1.0]\n', "grid: unknown parameter 'payload'"),
        (
            'controllers = ["smc"]\n[grid]\nmodel_error = []\n',
            "grid.model_error: the grid is empty",
        ),
        ('controllers = ["smc"]\n[grid]\nmodel_error = 1.2\n', "grid.model_error: must be a list"),
        ('controllers = ["smc"]\n[grid]\nmodel_error = ["a"]\n', "grid.model_error: must be fin"),
        ('controllers = ["smc"]\n[grid]\nmodel_error = [0.0]\n', "grid.model_error: .*> 0"),
        ('controllers = "smc"\n', "controllers: must be a list"),
        ('controllers = ["smcc"]\n', "unknown controller 'smcc'"),
        ('controllers = ["smc"]\nsamples = 3\n', "samples: is 3 but \\[random\\]"),
        ('controllers = ["smc"]\nseed = -1\n', "seed: must be an integer"),
        ('controllers = ["smc"]\nchunk_size = 2.5\n', "chunk_size: must be an integer"),
        ('controllers = ["smc"]\nindices = ["itea"]\n', "unknown index 'itea'"),
        ('controllers = ["smc"]\nduraton = 1.0\n', "unknown key 'duraton'"),
        ('scenario = "high-speed"\n', "controllers is missing"),
        ('controllers = ["smc"]\n[random]\nmodel_error = [1.2, 0.8]\n', "low <= high"),
        (
            'controllers = ["smc"]\n[grid]\nmodel_error = [1.0]\n[random]\nmodel_error = [1, 2]\n',
            "random.model_error: is also in grid",
        ),
        ('controllers = ["smc"]\n[gain_grid.smc]\nkq = [1.0]\n', "unknown gain 'kq' for smc"),
        ('controllers = ["smc"]\n[gains.pid]\nkp = 1.0\n', "gains.pid: is not among"),
        ('controllers = ["smc"\n', "not valid TOML"),
    ],
)
def test_bad_spec_names_the_problem(tmp_path, text, match):
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    with pytest.raises(InputError, match=match) as info:
        Study.from_toml(spec)
    assert str(spec) in str(info.value)


def test_spec_checks_that_need_the_robot_come_before_any_run(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "evaluate_chunk", _must_not_run)
    no_disturbance = Study(
        controllers=("smc",), scenario="high-speed", grid={"disturbance_scale": [2.0]}
    )
    with pytest.raises(InputError, match="high-speed has no disturbance"):
        run_study(no_disturbance, tmp_path / "r.parquet")
    bad_gain = Study(controllers=("smc",), gains={"smc": {"kp": [1.0, 2.0]}})
    with pytest.raises(InputError, match="gains.smc: .*kp"):
        run_study(bad_gain, tmp_path / "r.parquet")
    assert list(tmp_path.iterdir()) == []


def _must_not_run(chunk):
    raise AssertionError("a chunk ran although the study should have been refused")


# ---------------------------------------------------------------------------- the run table
def test_run_table_is_the_deterministic_product():
    runs = SMALL.to_runs()
    assert runs["run_id"].tolist() == list(range(18))
    assert runs["controller"].tolist() == ["smc"] * 9 + ["afsmc"] * 9
    assert runs["disturbance_scale"][:9].tolist() == [0.5] * 3 + [1.0] * 3 + [2.0] * 3
    assert runs["sample"][:9].tolist() == [0, 1, 2] * 3
    me = runs["model_error"]
    # Common random numbers: the same three draws for every controller and grid point.
    assert np.array_equal(me[:3], me[3:6]) and np.array_equal(me[:9], me[9:])
    assert np.all((me >= 0.8) & (me <= 1.2)) and len(set(me[:3])) == 3
    assert np.array_equal(Study.from_dict(SMALL.to_dict()).to_runs()["model_error"], me)
    other = Study.from_dict({**SMALL.to_dict(), "seed": 8}).to_runs()["model_error"]
    assert not np.array_equal(other, me)
    assert np.all(runs["payload_scale"] == 1.0)


def test_gain_grid_columns_and_grouping():
    study = Study(
        controllers=("smc", "pid"),
        duration=0.2,
        gain_grid={"smc": {"kp": [5.0, 10.0], "k": [1000.0, 2000.0]}, "pid": {"kp": [1e5]}},
        chunk_size=8,
    )
    runs = study.to_runs()
    assert study.gain_columns == ("k", "kp")
    assert runs["gain_k"].tolist()[:4] == [1000.0, 1000.0, 2000.0, 2000.0]
    assert runs["gain_kp"].tolist() == [5.0, 10.0, 5.0, 10.0, 1e5]
    assert np.isnan(runs["gain_k"][4])
    # k is not batchable (a switching gain, not a tuned one): one chunk per k value, so three
    # chunks although chunk_size would hold all of smc's runs.
    assert [c.size for c in sweep._chunks(study)] == [2, 2, 1]


# --------------------------------------------------------------------------- in-process runs
def test_in_process_table_matches_a_hand_built_run(reference):
    table = pq.read_table(reference)
    assert table.num_rows == 18
    assert table["run_id"].to_pylist() == list(range(18))
    assert set(table["status"].to_pylist()) == {"ok"}
    assert not Path(str(reference) + ".parts").exists()
    assert json.loads(table.schema.metadata[b"armfuzzy.study"]) == SMALL.to_dict()
    # Run 13 by hand: afsmc, disturbance x1.0, model error of sample 1 on the plant only.
    row = {k: v[13] for k, v in SMALL.to_runs().items()}
    robot = sweep.cached_robot("thesis")
    sc = get_scenario("disturbance-1", robot)
    ctrl = make_controller("afsmc", robot, sc.reference)
    plant = robot.copy()
    plant.set_mass_scale(row["model_error"])
    res = simulate(
        plant,
        ctrl,
        0.3,
        np.tile(sc.q0 if sc.q0 is not None else np.zeros(3), (2, 1)),
        disturbance=lambda t: row["disturbance_scale"] * np.asarray(sc.disturbance(t)),
        record=("e",),
    )
    assert table["itae"][13].as_py() == pytest.approx(float(itae(res)[0]), rel=1e-9)
    # ... and the model error changes it (the parameter reaches the plant).
    assert table["itae"][12].as_py() != pytest.approx(table["itae"][13].as_py(), rel=1e-6)


def test_values_do_not_depend_on_the_chunking_beyond_rounding(reference, tmp_path):
    # Another chunk_size changes which batched code path a run takes (one plant for a chunk
    # whose runs share their masses, a plant per run otherwise): the same values to rounding.
    whole = Study.from_dict({**SMALL.to_dict(), "chunk_size": 9})
    run_study(whole, tmp_path / "whole.parquet")
    a = pq.read_table(reference)
    b = pq.read_table(tmp_path / "whole.parquet")
    for name in ("itae", "rmse", "peak_error", "chattering", "saturation_fraction"):
        np.testing.assert_allclose(a[name].to_numpy(), b[name].to_numpy(), rtol=1e-11, atol=0)


def test_diverged_and_failed_runs_are_rows_not_losses(tmp_path, monkeypatch):
    study = Study(
        controllers=("pid",),
        duration=0.3,
        grid={"disturbance_scale": [1.0, 1e7]},
        chunk_size=2,
        indices=("itae",),
    )
    run_study(study, tmp_path / "div.parquet")
    t = pq.read_table(tmp_path / "div.parquet").to_pydict()
    assert t["status"] == ["ok", "diverged"] and t["diverged"] == [False, True]
    assert np.isfinite(t["itae"][0]) and np.isnan(t["itae"][1])

    real = sweep._simulate_chunk

    def flaky(chunk):
        if chunk.index == 1:
            raise RuntimeError("boom in chunk 1")
        return real(chunk)

    monkeypatch.setattr(sweep, "_simulate_chunk", flaky)
    summary = run_study(SMALL, tmp_path / "failed.parquet")
    t = pq.read_table(tmp_path / "failed.parquet").to_pydict()
    failed = [i for i, s in enumerate(t["status"]) if s == "failed"]
    assert failed == [4, 5, 6, 7] and summary.n_failed == 4 and t["run_id"] == list(range(18))
    assert all(t["error"][i] == "RuntimeError: boom in chunk 1" for i in failed)
    assert all(np.isnan(t["itae"][i]) for i in failed)


# ------------------------------------------------------------------------ interrupt, resume
def test_interrupt_then_resume_equals_the_uninterrupted_table(reference, tmp_path, monkeypatch):
    out = tmp_path / "r.parquet"

    def stop_after_two(index, done, total):
        if len(list(sweep.parts_dir(out).glob("chunk-*.parquet"))) == 2:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted, match="2 of 6 chunks saved"):
        run_study(SMALL, out, callback=stop_after_two)
    parts = sweep.parts_dir(out)
    saved = {p.name: p.stat().st_mtime_ns for p in parts.glob("chunk-*.parquet")}
    assert len(saved) == 2 and not out.exists()

    with pytest.raises(InputError, match="--resume"):
        run_study(SMALL, out)
    other = Study.from_dict({**SMALL.to_dict(), "seed": 8})
    with pytest.raises(InputError, match="different study"):
        run_study(other, out, resume=True)

    ran = []
    real = sweep.evaluate_chunk
    monkeypatch.setattr(sweep, "evaluate_chunk", lambda c: ran.append(c.index) or real(c))
    mtimes = {}

    def note(index, done, total):
        mtimes.update({p.name: p.stat().st_mtime_ns for p in parts.glob("chunk-*.parquet")})

    summary = run_study(SMALL, out, resume=True, callback=note)
    assert summary.chunks_skipped == 2 and summary.chunks_run == 4
    finished_before = {int(name[6:12]) for name in saved}
    assert sorted(ran) == sorted(set(range(6)) - finished_before)
    assert all(mtimes[name] == saved[name] for name in saved)  # untouched, not rewritten
    assert _bytes(out) == _bytes(reference)


def test_resume_of_a_finished_study_returns_at_once(reference, tmp_path, monkeypatch):
    out = tmp_path / "r.parquet"
    out.write_bytes(_bytes(reference))
    monkeypatch.setattr(sweep, "evaluate_chunk", _must_not_run)
    summary = run_study(SMALL, out, resume=True)
    assert summary.finished_before and summary.chunks_run == 0 and summary.runs_run == 0
    assert summary.n_runs == SMALL.n_runs and "nothing to resume" in summary.line()
    assert _bytes(out) == _bytes(reference) and sorted(tmp_path.iterdir()) == [out]
    # A different study in the same file is no finished resume: it would be run afresh.
    monkeypatch.undo()
    other = Study.from_dict({**SMALL.to_dict(), "seed": 8})
    again = run_study(other, out, resume=True)
    assert not again.finished_before and again.chunks_run == sweep._n_chunks(other)


def test_a_second_writer_of_the_same_output_is_refused_naming_the_holder(
    tmp_path, monkeypatch, lock_holder
):

    out = tmp_path / "r.parquet"
    lock = tmp_path / ".r.parquet.lock"
    with lock_holder(lock) as pid:
        monkeypatch.setattr(sweep, "evaluate_chunk", _must_not_run)
        with pytest.raises(InputError, match=f"is being written by pid {pid} on "):
            run_study(SMALL, out, resume=True)
    assert list(tmp_path.iterdir()) == []  # the holder's lock went with it; nothing of ours


def test_a_damaged_part_is_named_and_run_again(reference, tmp_path):
    out = tmp_path / "r.parquet"

    def stop_after_two(index, done, total):
        if len(list(sweep.parts_dir(out).glob("chunk-*.parquet"))) == 2:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted):
        run_study(SMALL, out, callback=stop_after_two)
    part = sorted(sweep.parts_dir(out).glob("chunk-*.parquet"))[0]
    data = bytearray(part.read_bytes())
    data[len(data) // 3 : len(data) // 3 + 64] = b"\xff" * 64  # the footer intact: rows counted
    part.write_bytes(bytes(data))
    with pytest.warns(ArmfuzzyWarning, match=f"part file {part} is damaged .*run again"):
        summary = run_study(SMALL, out, resume=True)
    assert summary.chunks_skipped == 1 and summary.chunks_run == sweep._n_chunks(SMALL) - 1
    assert _bytes(out) == _bytes(reference)


# ------------------------------------------------------------------ errors before any work
def test_unwritable_output_is_refused_before_any_work(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "evaluate_chunk", _must_not_run)
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(InputError, match="is not a folder"):
        run_study(SMALL, blocker / "r.parquet")
    with pytest.raises(InputError, match="does not exist"):
        run_study(SMALL, tmp_path / "missing" / "r.parquet")
    with pytest.raises(InputError, match="existing folder"):
        run_study(SMALL, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_fails_fast(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "evaluate_chunk", _must_not_run)
    address = f"tcp://127.0.0.1:{_free_port()}"
    with pytest.raises(InputError, match=f"cannot reach the Dask scheduler at {address} within 2"):
        run_study(SMALL, tmp_path / "r.parquet", scheduler=address, timeout=2)
    assert list(tmp_path.iterdir()) == []  # no parts folder left behind
    with pytest.raises(InputError, match="tcp://HOST:PORT"):
        make_executor(scheduler="localhost:8786")


def test_missing_dask_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(
        InputError, match=f"--workers needs dask.distributed.*{re.escape(DASK_HINT)}"
    ):
        make_executor(workers=2)
    assert isinstance(make_executor(), InProcessExecutor)  # the default needs no dask


def test_missing_pyarrow_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(InputError, match="pyarrow.*armfuzzy\\[dask\\]"):
        run_study(SMALL, tmp_path / "r.parquet")


# -------------------------------------------------------------------------------------- CLI
def test_cli_example_spec_run_and_errors(tmp_path, capsys, monkeypatch):
    assert main(["sweep", "--example-spec"]) == 0
    spec = tmp_path / "s.toml"
    spec.write_text(capsys.readouterr().out)
    assert Study.from_toml(spec).n_runs == 48

    small = tmp_path / "small.toml"
    small.write_text(
        'controllers = ["pid"]\nduration = 0.2\nindices = ["itae"]\n'
        "[grid]\nmodel_error = [0.9, 1.1]\n"
    )
    out = tmp_path / "r.parquet"
    assert main(["sweep", str(small), "--out", str(out), "--quiet"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("2 runs (0 diverged, 0 failed)") and "runs/s" in line
    assert pq.read_table(out).num_rows == 2

    monkeypatch.setattr(sweep, "evaluate_chunk", _must_not_run)
    bad = tmp_path / "bad.toml"
    bad.write_text('controllers = ["pid"]\n[grid]\npayload = [1.0]\n')
    cases = [
        ["sweep", str(bad), "--out", str(out)],
        ["sweep", str(small), "--out", str(tmp_path / "no" / "r.parquet")],
        ["sweep", str(small)],
        ["sweep", str(small), "--out", str(out), "--scheduler", "nonsense"],
    ]
    for argv in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("armfuzzy: error: ") and err.count("\n") == 1


# ------------------------------------------------------------------------------------- Dask
@pytest.mark.slow
def test_local_cluster_gives_the_identical_table(reference, cluster, tmp_path):
    summary = run_study(SMALL, tmp_path / "r.parquet", executor=cluster)
    assert summary.executor.startswith("dask tcp://")
    assert _bytes(tmp_path / "r.parquet") == _bytes(reference)


@pytest.mark.slow
def test_pso_on_two_workers_equals_in_process(cluster):
    from armfuzzy.studies.tuning import tune

    sc = get_scenario("disturbance-1", 3).with_(duration=0.4)
    kwargs = {"n_particles": 6, "iters": 3, "seed": 3}
    here = tune("afsmc", sc, **kwargs)
    there = tune("afsmc", sc, executor=cluster, **kwargs)
    assert there.best_gains == here.best_gains
    assert there.iteration_costs == here.iteration_costs
    assert there.best_cost == here.best_cost


def _start(args: list[str]) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # the workers import this checkout
    return subprocess.Popen(
        [sys.executable, "-m", *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


@pytest.fixture(scope="module")
def external(tmp_path_factory):
    """``dask scheduler`` and two ``dask worker`` processes (no nanny: a killed worker stays
    dead) on 127.0.0.1, as a user would start them."""
    folder = tmp_path_factory.mktemp("dask")
    sched_file = folder / "scheduler.json"
    procs = [
        _start(
            [
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ]
        )
    ]
    try:
        deadline = time.monotonic() + 60
        address = None
        while address is None and time.monotonic() < deadline:
            # The scheduler creates the file before it has written it: wait for whole JSON.
            try:
                address = json.loads(sched_file.read_text())["address"]
            except (OSError, ValueError, KeyError):
                time.sleep(0.1)
        assert address is not None, "the dask scheduler wrote no address within 60 s"
        for _ in range(2):
            procs.append(
                _start(
                    [
                        "distributed.cli.dask_worker",
                        address,
                        "--nthreads",
                        "1",
                        "--no-nanny",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                    ]
                )
            )
        yield address, procs[1:]
    finally:
        for p in reversed(procs):  # workers first: a worker whose scheduler left waits for it
            if p.poll() is None:
                p.terminate()
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.mark.slow
def test_external_scheduler_and_workers_give_the_identical_table(reference, external, tmp_path):
    address, workers = external
    ex = make_executor(scheduler=address, timeout=10)
    try:
        ex.client.wait_for_workers(2, timeout=60)
        run_study(SMALL, tmp_path / "r.parquet", executor=ex)
    finally:
        ex.close()
    assert _bytes(tmp_path / "r.parquet") == _bytes(reference)


@pytest.mark.slow
def test_killing_a_worker_mid_study_still_gives_the_same_table(external, tmp_path):
    address, workers = external
    study = Study.from_dict({**SMALL.to_dict(), "chunk_size": 2, "duration": 0.5})
    in_process = tmp_path / "here.parquet"
    run_study(study, in_process)

    ex = make_executor(scheduler=address, timeout=10)
    pids = ex.client.run(os.getpid)  # worker address -> pid
    assert {w.pid for w in workers} <= set(pids.values())
    killed_at, busy, victims = [], [], []

    def kill_a_busy_worker(index, done, total):
        # The first worker seen with a task in hand (on a loaded machine a given worker may be
        # between tasks at a given callback: then wait for the next one).
        if killed_at:
            return
        for addr, tasks in ex.client.processing().items():
            if tasks and len(pids) > 1:
                victim = next(w for w in workers if w.pid == pids[addr])
                busy.extend(tasks)
                os.kill(victim.pid, signal.SIGKILL)
                killed_at.append(done)
                victims.append(victim)
                return

    try:
        ex.client.wait_for_workers(2, timeout=60)
        summary = run_study(
            study, tmp_path / "there.parquet", executor=ex, callback=kill_a_busy_worker
        )
    finally:
        ex.close()
    assert victims, "no worker had a task at any callback: nothing was killed"
    assert victims[0].wait(timeout=10) == -signal.SIGKILL
    assert killed_at[0] < study.n_runs  # the kill came with chunks still to run
    assert busy, "the killed worker had no task at the time: nothing was retried"
    assert summary.n_failed == 0
    assert _bytes(tmp_path / "there.parquet") == _bytes(in_process)


@pytest.mark.slow
def test_cli_tune_with_two_workers_writes_the_in_process_gains(tmp_path, capsys):
    common = ["tune", "--controller", "smc", "--scenario", "disturbance-2", "--particles", "4"]
    common += ["--iters", "2", "--seed", "5", "--quiet"]
    assert main([*common, "--out", str(tmp_path / "here.json")]) == 0
    assert main([*common, "--out", str(tmp_path / "there.json"), "--workers", "2"]) == 0
    here = json.loads((tmp_path / "here.json").read_text())
    there = json.loads((tmp_path / "there.json").read_text())
    assert there["gains"] == here["gains"] and there["best_cost"] == here["best_cost"]
    capsys.readouterr()
    assert (
        main(
            [
                *common,
                "--out",
                str(tmp_path / "x.json"),
                "--scheduler",
                "tcp://127.0.0.1:1",
                "--timeout",
                "1",
            ]
        )
        == 2
    )
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err


# ------------------------------------------------------------------- reference parameters
class _HandReference:
    """The reference of a study run, written out independently of sweep.ScaledReference."""

    def __init__(self, base, a, s):
        self.base, self.a, self.s = base, a, s
        self.n_joints = base.n_joints
        self.q0 = np.asarray(base(0.0)[0], dtype=float)

    def __call__(self, t):
        q, v, acc = self.base(self.s * t)
        return self.q0 + self.a * (q - self.q0), self.a * self.s * v, self.a * self.s**2 * acc


def test_scaled_reference_is_the_stretched_reference_and_consistent():
    base = get_scenario("high-speed", sweep.cached_robot("thesis")).reference
    ref = sweep.ScaledReference(base, 0.5, 2.0)
    q0 = base(0.0)[0]
    for t in (0.0, 0.13, 0.4):
        q, v, acc = ref(t)
        bq, bv, ba = base(2.0 * t)
        np.testing.assert_allclose(q, q0 + 0.5 * (bq - q0), rtol=0, atol=1e-15)
        np.testing.assert_allclose(v, bv, rtol=1e-12)  # a * s = 1
        np.testing.assert_allclose(acc, 2.0 * ba, rtol=1e-12)
        # v is the derivative of q (central differences).
        h = 1e-6
        np.testing.assert_allclose((ref(t + h)[0] - ref(t - h)[0]) / (2 * h), v, atol=1e-6)
    np.testing.assert_array_equal(ref(0.0)[0], q0)
    with pytest.raises(InputError, match="reference_speed: must be a finite number > 0"):
        sweep.ScaledReference(base, 1.0, 0.0)
    with pytest.raises(InputError, match="reference_amplitude: .* > 0, got nan"):
        sweep.ScaledReference(base, float("nan"), 1.0)


REF_STUDY = Study(
    controllers=("smc",),
    scenario="disturbance-1",
    duration=0.3,
    grid={"reference_amplitude": [0.5, 1.0], "disturbance_scale": [1.0, 2.0]},
    random={"reference_speed": [1.5, 2.0]},
    samples=2,
    seed=3,
    chunk_size=4,
    indices=("itae", "peak_error"),
)


def test_reference_parameters_group_runs_and_match_hand_built_runs(tmp_path):
    runs = REF_STUDY.to_runs()
    # Reference grid values form groups (outermost after the controller); a random reference
    # parameter gives every run its own reference, so chunks of one run.
    assert runs["reference_amplitude"].tolist() == [0.5] * 4 + [1.0] * 4
    assert runs["disturbance_scale"].tolist() == [1.0, 1.0, 2.0, 2.0] * 2
    speeds = runs["reference_speed"]
    assert np.all((speeds >= 1.5) & (speeds <= 2.0)) and np.array_equal(speeds[:2], speeds[2:4])
    assert [c.size for c in sweep._chunks(REF_STUDY)] == [1] * 8
    grid_only = Study(
        controllers=("smc",),
        duration=0.3,
        grid={"reference_speed": [1.0, 2.0], "disturbance_scale": [1.0, 2.0, 3.0]},
        chunk_size=2,
    )
    chunks = list(sweep._chunks(grid_only))
    assert [c.size for c in chunks] == [2, 1, 2, 1]
    for c in chunks:  # one reference per batched simulation
        assert len(set(c.params["reference_speed"])) == 1

    out = tmp_path / "ref.parquet"
    run_study(REF_STUDY, out)
    table = pq.read_table(out)
    assert set(table["status"].to_pylist()) == {"ok"}
    robot = sweep.cached_robot("thesis")
    sc = get_scenario("disturbance-1", robot)
    for i in (1, 6):
        row = {k: v[i] for k, v in runs.items()}
        ref = _HandReference(sc.reference, row["reference_amplitude"], row["reference_speed"])
        ctrl = make_controller("smc", robot, ref)
        res = simulate(
            robot,
            ctrl,
            0.3,
            np.tile(sc.q0 if sc.q0 is not None else np.zeros(3), (2, 1)),
            disturbance=lambda t, k=row["disturbance_scale"]: k * np.asarray(sc.disturbance(t)),
            record=("e",),
        )
        assert table["itae"][i].as_py() == pytest.approx(float(itae(res)[0]), rel=1e-9)
        assert table["reference_speed"][i].as_py() == row["reference_speed"]
    # The parameters reach the run: amplitude 0.5 vs 1.0 at the same disturbance and sample.
    assert table["peak_error"][1].as_py() != pytest.approx(table["peak_error"][5].as_py(), 1e-6)


@pytest.mark.parametrize(
    "text, match",
    [
        ("[grid]\nreference_speed = [0.0]\n", "grid.reference_speed: values must be > 0"),
        ("[grid]\nreference_amplitude = [-1.0]\n", "grid.reference_amplitude: .*> 0"),
        ("[grid]\nreference_amplitude = []\n", "grid.reference_amplitude: the grid is empty"),
        ("[random]\nreference_speed = [0.0, 2.0]\n", "random.reference_speed: .*> 0"),
        ('[grid]\nreference_speed = ["fast"]\n', "grid.reference_speed: must be finite"),
        ("[grid]\nreference_scale = [1.0]\n", "grid: unknown parameter 'reference_scale'"),
    ],
)
def test_bad_reference_parameters_are_refused(tmp_path, text, match):
    spec = tmp_path / "bad.toml"
    spec.write_text('controllers = ["smc"]\n' + text)
    with pytest.raises(InputError, match=match):
        Study.from_toml(spec)


# ------------------------------------------------------------------------------ time series
@pytest.fixture(scope="module")
def with_series(tmp_path_factory) -> Path:
    """The small study with keep_series, in-process."""
    out = tmp_path_factory.mktemp("series") / "s.parquet"
    summary = run_study(SMALL, out, keep_series=True)
    assert summary.series == sweep.series_dir(out) and str(summary.series) in summary.line()
    return out


def test_series_files_and_the_unchanged_table(reference, with_series):
    assert _bytes(with_series) == _bytes(reference)  # the table does not see keep_series
    folder = sweep.series_dir(with_series)
    assert folder.name == "s.parquet.series" and not sweep.parts_dir(with_series).exists()
    names = sorted(p.name for p in folder.iterdir())
    assert names == [f"chunk-{i:06d}.npz" for i in range(6)] + ["study.json"]  # no tmp files
    run_ids = []
    for i, chunk in enumerate(sweep._chunks(SMALL)):
        with np.load(folder / f"chunk-{i:06d}.npz") as f:
            # AFSMC's chunks also carry the K_f its supervisor set.
            kf = ["K_f"] if chunk.controller == "afsmc" else []
            assert sorted(f.files) == sorted(["e", "q", "run_id", "t", "tau", "v", *kf])
            assert np.array_equal(f["run_id"], chunk.run_id)
            T = f["t"].size
            for name in ("q", "v", "tau", "e", *kf):
                assert f[name].shape == (T, chunk.size, 3) and f[name].dtype == np.float64
            run_ids += f["run_id"].tolist()
    assert run_ids == list(range(18))  # the lone run 8 too (its padding dropped)


def test_series_of_a_run_equal_a_hand_built_simulate(with_series):
    row = {k: v[13] for k, v in SMALL.to_runs().items()}
    robot = sweep.cached_robot("thesis")
    sc = get_scenario("disturbance-1", robot)
    plant = robot.copy()
    plant.set_mass_scale(row["model_error"])
    res = simulate(
        plant,
        make_controller("afsmc", robot, sc.reference),
        0.3,
        np.tile(sc.q0 if sc.q0 is not None else np.zeros(3), (2, 1)),
        disturbance=lambda t: row["disturbance_scale"] * np.asarray(sc.disturbance(t)),
        record=("e", "K_f"),
    )
    got = sweep.load_series(with_series, 13)
    np.testing.assert_array_equal(got["t"], res.t)
    for name in ("q", "v", "tau", "e", "K_f"):
        want = res.signals[name][:, 0] if name in ("e", "K_f") else getattr(res, name)[:, 0]
        np.testing.assert_allclose(got[name], want, rtol=1e-9, atol=1e-9)
    assert "K_f" not in sweep.load_series(with_series, 0)  # an SMC run: no supervisor
    other = sweep.load_series(with_series, 12)
    assert not np.allclose(other["tau"], got["tau"])  # a row of its own, not a neighbour's
    with pytest.raises(InputError, match="run_id 18 is not in the study"):
        sweep.load_series(with_series, 18)
    with pytest.raises(InputError, match="keep-series"):
        sweep.load_series(with_series.with_name("none.parquet"), 0)


def test_series_resume_reruns_a_chunk_whose_series_is_missing(with_series, tmp_path, monkeypatch):
    out = tmp_path / "r.parquet"

    def stop_after_three(index, done, total):
        if len(list(sweep.parts_dir(out).glob("chunk-*.parquet"))) == 3:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted):
        run_study(SMALL, out, keep_series=True, callback=stop_after_three)
    series = sweep.series_dir(out)
    saved = sorted(int(p.name[6:12]) for p in series.glob("chunk-*.npz"))
    parts = sorted(int(p.name[6:12]) for p in sweep.parts_dir(out).glob("chunk-*.parquet"))
    assert saved == parts and len(saved) == 3
    assert not [p for p in series.iterdir() if p.name.endswith(".tmp")]
    # Resuming without --keep-series, or starting afresh, would mix series: refused first.
    monkeypatch.setattr(sweep, "evaluate_chunk", _must_not_run)
    with pytest.raises(InputError, match="resume with --keep-series"):
        run_study(SMALL, out, resume=True)
    lost = saved[0]
    _series = series / f"chunk-{lost:06d}.npz"
    _series.unlink()

    ran = []
    monkeypatch.setattr(
        sweep, "evaluate_chunk", lambda c: ran.append(c.index) or sweep._simulate_chunk(c)
    )
    summary = run_study(SMALL, out, resume=True, keep_series=True)
    assert sorted(ran) == sorted({lost} | (set(range(6)) - set(saved)))
    assert summary.chunks_skipped == 2
    assert _bytes(out) == _bytes(with_series)
    for i in range(6):
        a = np.load(series / f"chunk-{i:06d}.npz")
        b = np.load(sweep.series_dir(with_series) / f"chunk-{i:06d}.npz")
        assert sorted(a.files) == sorted(b.files)
        assert all(np.array_equal(a[k], b[k]) for k in a.files)
    # A finished study's series folder: a new run on the same output is refused before work.
    monkeypatch.setattr(sweep, "evaluate_chunk", _must_not_run)
    for keep in (False, True):
        with pytest.raises(InputError, match=r"r.parquet.series exists .*remove the folder"):
            run_study(SMALL, out, keep_series=keep)


def test_series_write_is_atomic_and_failed_chunks_say_so(tmp_path, monkeypatch):
    real_replace = os.replace

    def fail_on_series(src, dst):
        if str(dst).endswith(".npz"):
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    out = tmp_path / "a.parquet"
    monkeypatch.setattr(sweep.os, "replace", fail_on_series)
    with pytest.raises(OSError, match="No space left"):
        run_study(SMALL, out, keep_series=True)
    monkeypatch.setattr(sweep.os, "replace", real_replace)
    # Neither the series file nor its tmp, and no part: the chunk is not counted as finished.
    assert [p.name for p in sweep.series_dir(out).iterdir()] == ["study.json"]
    assert list(sweep.parts_dir(out).glob("chunk-*")) == []

    real = sweep._simulate_chunk

    def flaky(chunk):
        if chunk.index == 1:
            raise RuntimeError("boom in chunk 1")
        return real(chunk)

    monkeypatch.setattr(sweep, "_simulate_chunk", flaky)
    run_study(SMALL, out, keep_series=True, resume=True)
    with pytest.raises(InputError, match=r"run 5 failed \(RuntimeError: boom in chunk 1\)"):
        sweep.load_series(out, 5)
    assert sweep.load_series(out, 8)["q"].shape[1:] == (3,)


def test_cli_keep_series(tmp_path, capsys):
    spec = tmp_path / "small.toml"
    spec.write_text(
        'controllers = ["pid"]\nduration = 0.1\nindices = ["itae"]\n'
        "[grid]\nreference_speed = [1.0, 2.0]\n"
    )
    out = tmp_path / "r.parquet"
    assert main(["sweep", str(spec), "--out", str(out), "--quiet", "--keep-series"]) == 0
    assert "r.parquet.series" in capsys.readouterr().out
    assert sweep.load_series(out, 1)["q"].shape == (101, 3)


def test_a_scenario_value_travels_to_the_workers(reference, cluster, tmp_path):
    """A study may carry a Scenario value instead of a name: the workers run it as it is (they
    know no scenario registered in this process). The value of a built-in scenario gives that
    scenario's table; a scenario of one's own runs in-process and on the cluster alike."""
    from armfuzzy.sim import waveforms as wf
    from armfuzzy.studies.sweep import cached_robot

    value = get_scenario("disturbance-1", cached_robot("thesis"))
    same = SMALL.__class__(**{**SMALL.__dict__, "scenario": value})
    assert same.scenario_name == "disturbance-1" and same.fingerprint() != SMALL.fingerprint()
    run_study(same, tmp_path / "value.parquet")
    assert pq.read_table(tmp_path / "value.parquet").equals(pq.read_table(reference))

    own = value.with_(
        name="own-shove", disturbance=wf.waveform(wf.step(40.0, 0.1), wf.sine(5.0, 30.0))
    )
    study = SMALL.__class__(**{**SMALL.__dict__, "scenario": own})
    run_study(study, tmp_path / "own-in.parquet", keep_series=True)
    series = sweep.load_series(tmp_path / "own-in.parquet", 5)  # its study.json: "own-shove"
    assert series["q"].shape[1] == 3 and np.abs(series["e"]).max() > 0
    run_study(study, tmp_path / "own-dask.parquet", executor=cluster)
    here, there = (
        pq.read_table(tmp_path / "own-in.parquet"),
        pq.read_table(tmp_path / "own-dask.parquet"),
    )
    assert here.equals(there)
    assert not here.column("itae").equals(pq.read_table(reference).column("itae"))


def test_scenario_values_and_registered_names_reach_the_workers_right(tmp_path):
    """What the review found: an unpicklable value failed deep inside (leaving an empty parts
    folder), a re-registered name kept its old cached scenario, and a registered name reached
    the workers as a name they cannot know."""
    from armfuzzy.sim import waveforms as wf
    from armfuzzy.studies.scenarios import SCENARIO_REGISTRY, ScenarioSpec, register_scenario
    from armfuzzy.studies.sweep import _chunks, cached_robot, cached_scenario

    base = get_scenario("disturbance-1", cached_robot("thesis"))
    with pytest.raises(InputError, match="cannot be pickled.*lambdas"):
        Study(controllers=("pid",), scenario=base.with_(name="x", disturbance=lambda t: 1.0))
    assert not list(tmp_path.iterdir())

    def short(robot):
        return get_scenario("high-speed", robot).with_(name="mine", duration=0.1)

    def longer(robot):
        return get_scenario("high-speed", robot).with_(name="mine", duration=0.3)

    try:
        register_scenario(ScenarioSpec("mine", "", short))
        assert cached_scenario("thesis", "mine", None).duration == 0.1
        register_scenario(ScenarioSpec("mine", "", longer), replace=True)
        assert cached_scenario("thesis", "mine", None).duration == 0.3
        study = Study(controllers=("pid",), scenario="mine", grid={"model_error": [1.0, 1.1]})
        chunk = next(iter(_chunks(study)))
        assert isinstance(chunk.scenario, Scenario) and chunk.scenario.duration == 0.3
        assert scenarios.scenarios_for(6).keys() >= {"high-speed"}  # int arms: built-ins

        def own(level):
            value = base.with_(name="own", disturbance=wf.waveform(wf.constant(level)))
            return Study(controllers=("pid",), scenario=value)

        # Same name, other values: a resume can tell them apart; equal values agree.
        assert own(5.0).fingerprint() == own(5.0).fingerprint() != own(6.0).fingerprint()
    finally:
        SCENARIO_REGISTRY.pop("mine", None)


def test_a_function_reference_pickles_the_same_before_and_after_a_call():
    import math
    import pickle

    from armfuzzy.control.trajectories import FunctionReference

    ref = FunctionReference(_wave, 3)
    before = pickle.dumps(ref)
    ref(0.1)
    assert pickle.dumps(ref) == before
    assert pickle.loads(before)(0.2)[0][0] == math.sin(0.2)


def _wave(t):
    import math

    return math.sin(t), math.cos(t), -math.sin(t)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"out": 5}, "--out must be a path, got 5"),
        ({"out": None}, "--out must be a path, got None"),
        ({"out": "r.parquet", "timeout": float("nan")}, "timeout must be a finite number"),
        ({"out": "r.parquet", "executor": object()}, "executor must be one of"),
    ],
)
def test_run_study_arguments_are_named(kwargs, fragment, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sweep, "evaluate_chunk", _must_not_run)
    with pytest.raises(InputError, match=re.escape(fragment)):
        run_study(SMALL, **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_a_mass_scale_beyond_double_precision_is_refused():
    """payload_scale = 1e308 overflowed (three numpy warnings) and every row failed."""
    with pytest.raises(InputError, match=r"grid.payload_scale: 1e\+308 x the plant's masses"):
        Study(controllers=("smc",), grid={"payload_scale": [1e308]})


@pytest.mark.slow
def test_ctrl_c_on_workers_is_one_line_and_keeps_the_parts(tmp_path):
    """SIGINT to a sweep on a 2-worker LocalCluster: exit 130, one line (every worker printed a
    KeyboardInterrupt traceback before: 67 lines), the finished parts kept for --resume."""
    import signal
    import subprocess
    import sys

    spec = tmp_path / "s.toml"
    scales = ", ".join(f"{0.1 * i:.1f}" for i in range(1, 40))
    spec.write_text(
        'controllers = ["smc", "fsmc"]\nscenario = "disturbance-1"\nduration = 6.0\n'
        f"chunk_size = 2\n[grid]\ndisturbance_scale = [{scales}]\n"
    )
    out = tmp_path / "r.parquet"
    proc = subprocess.Popen(
        [sys.executable, "-c", "import sys; from armfuzzy.cli import main; sys.exit(main())",
         "sweep", str(spec), "--out", str(out), "--workers", "2", "--quiet"],
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    parts = sweep.parts_dir(out)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(parts.glob("chunk-*.parquet")):
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    assert err.splitlines() == [err.strip()] and "rerun with --resume" in err, err
    assert list(parts.glob("chunk-*.parquet"))


@pytest.mark.parametrize("failing", ["all", "one"])
def test_the_cli_says_when_runs_failed(tmp_path, monkeypatch, capsys, failing):
    """Every run failed used to exit 0 with no word; now exit 2 (some: a warning), the first
    error quoted."""
    real = sweep._simulate_chunk

    def flaky(chunk):
        if failing == "all" or chunk.index == 1:
            raise RuntimeError(f"boom in chunk {chunk.index}")
        return real(chunk)

    monkeypatch.setattr(sweep, "_simulate_chunk", flaky)
    spec = tmp_path / "s.toml"
    spec.write_text('controllers = ["smc"]\nduration = 0.1\nchunk_size = 1\n'
                    "[grid]\ndisturbance_scale = [1.0, 2.0]\n")  # fmt: skip
    code = main(["sweep", str(spec), "--out", str(tmp_path / "r.parquet"), "--quiet"])
    out, err = capsys.readouterr()
    assert "2 runs" in out and err.count("\n") == 1, err
    if failing == "all":
        assert code == 2 and err.startswith("armfuzzy: error: every run of the study failed")
        assert "boom in chunk 0" in err
    else:
        assert code == 0 and err.startswith("armfuzzy: warning: 1 run of the study failed")
        assert "boom in chunk 1" in err


def test_a_scenario_value_is_never_read_back_as_the_registered_scenario_of_its_name():
    import armfuzzy as af

    value = af.scenarios.get_scenario("high-speed", 3).with_(duration=0.5, name="disturbance-1")
    doc = Study(controllers=("pid",), scenario=value).to_dict()
    assert doc["scenario"] == "disturbance-1" and doc["scenario_value"] is True
    with pytest.raises(InputError, match=r"Scenario value named 'disturbance-1'.*register"):
        Study.from_dict(doc)
    plain = Study(controllers=("pid",)).to_dict()
    assert "scenario_value" not in plain and Study.from_dict(plain).scenario == "disturbance-1"
