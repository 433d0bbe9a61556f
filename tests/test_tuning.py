"""Batched closed loop and PSO tuning."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from armfuzzy import InputError
from armfuzzy import metrics as mx
from armfuzzy.control.controllers import make_controller
from armfuzzy.control.gains import load_gains
from armfuzzy.sim.simulate import simulate
from armfuzzy.studies import tuning
from armfuzzy.studies.experiment import run_scenario
from armfuzzy.studies.scenarios import get_scenario
from armfuzzy.studies.tuning import TuningInterrupted, decode, evaluate_swarm, tune

SHORT = get_scenario("disturbance-1").with_(duration=1.0)


@pytest.mark.parametrize("controller", ["smc", "fsmc", "afsmc", "pid", "ctc"])
def test_batched_run_equals_separate_runs(robot, controller):
    rng = np.random.default_rng(3)
    B = 5
    kp = rng.uniform(0.5, 1.5, (B, 3)) * (10.0 if controller in ("smc", "fsmc", "afsmc") else 1.0)
    gains = {
        "kp": kp * (1 if controller not in ("pid", "ctc") else (1e4 if controller == "pid" else 40))
    }
    sc = SHORT
    ctrl = make_controller(controller, robot, sc.reference, gains)
    batch = simulate(robot, ctrl, sc.duration, np.zeros((B, 3)), disturbance=sc.disturbance)
    for i in range(B):
        single = run_scenario(controller, sc, robot, {"kp": gains["kp"][i]})
        member = batch.member(i)
        np.testing.assert_allclose(member.q, single.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(member.tau, single.tau, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(member.e, single.e, rtol=0, atol=1e-12)


def test_batched_plant_variations_equal_separate_runs(robot):
    """Monte-Carlo use: each arm of the batch gets its own plant masses."""
    scales = np.array([[1.0, 1.0, 1.0], [1.3, 0.8, 1.1], [0.7, 1.2, 1.5]])
    sc = SHORT
    ctrl = make_controller("afsmc", robot, sc.reference)
    batch = simulate(robot, ctrl, sc.duration, np.zeros((3, 3)), mass_scale=lambda t: scales)
    for i in range(3):
        single = simulate(
            robot,
            make_controller("afsmc", robot, sc.reference),
            sc.duration,
            np.zeros(3),
            mass_scale=lambda t, s=scales[i]: s,
        )
        np.testing.assert_allclose(batch.member(i).q, single.q, rtol=0, atol=1e-12)
    assert not np.allclose(batch.member(0).q, batch.member(2).q)


def test_decode_maps_nine_variables_per_joint():
    x = np.arange(9.0) / 10
    g = decode(x, 3)
    np.testing.assert_array_equal(g["kp"], [0.0, 0.3, 0.6])
    np.testing.assert_array_equal(g["ki"], [0.1, 0.4, 0.7])
    np.testing.assert_array_equal(g["kd"], [0.2, 0.5, 0.8])
    assert decode(np.zeros(9), 3)["kd"].min() == pytest.approx(0.01)  # the floor


def test_same_seed_same_result_and_global_state_untouched(robot):
    original = np.random.get_state()  # noqa: NPY002 - restored at the end for the other tests
    np.random.seed(1234)  # noqa: NPY002 - the caller's global state, which tune must restore
    before = np.random.get_state()  # noqa: NPY002
    a = tune("fsmc", SHORT, robot, n_particles=4, iters=3, seed=7)
    after = np.random.get_state()  # noqa: NPY002
    assert before[0] == after[0] and np.array_equal(before[1], after[1]) and before[2] == after[2]
    b = tune("fsmc", SHORT, robot, n_particles=4, iters=3, seed=7)
    c = tune("fsmc", SHORT, robot, n_particles=4, iters=3, seed=8)
    assert a.best_position == b.best_position and a.cost_history == b.cost_history
    assert a.iteration_costs == b.iteration_costs
    assert a.iteration_costs[0] != c.iteration_costs[0]
    np.random.set_state(original)  # noqa: NPY002


# Thesis Appendix A, Listing A.1 ("Modified PSO implementation"), lines 4-13, copied verbatim.
LISTING_A1 = """
4  lowerBound = [0 0.01 0 0 0.1 0 0 0.01 0];
5  upperBound = [2 1 3 2 1 3 2 1 3];
9  swarmSize = 10;
10 maxIter = 10;
11 inertia = 0.9;
12 cognitiveCoeff = 1.8;
13 socialCoeff = 1.8;
"""
THESIS_TEXT = Path("/work/shared/thesis/000_2077778d8efca250.txt")


def _matlab_assignments(text: str) -> dict[str, object]:
    """``name = value;`` lines of MATLAB code: numbers and row vectors ``[a b c]``."""
    out: dict[str, object] = {}
    for name, value in re.findall(r"^\s*\d+\s+(\w+)\s*=\s*([^;]+);", text, re.MULTILINE):
        value = value.strip()
        if value.startswith("["):
            out[name] = [float(x) for x in value.strip("[]").split()]
        else:
            try:
                out[name] = float(value)
            except ValueError:
                out[name] = value
    return out


def test_listing_excerpt_is_the_thesis_text():
    if not THESIS_TEXT.is_file():
        pytest.skip(f"thesis text not available at {THESIS_TEXT}")
    text = THESIS_TEXT.read_text()
    listing = text[text.index("Listing A.1") :]
    found = _matlab_assignments(listing)
    for name, value in _matlab_assignments(LISTING_A1).items():
        assert found[name] == value, name


def test_thesis_preset_is_what_pyswarms_receives(robot, monkeypatch):
    """Spy on pyswarms: the default tune() hands it the swarm, iterations, coefficients and
    bounds of the thesis's listing (parsed from its MATLAB text, not from armfuzzy's constants)."""
    with tuning._quiet_pyswarms():  # noqa: SLF001 - importing pyswarms writes report.log
        import pyswarms

    thesis = _matlab_assignments(LISTING_A1)
    received = {}

    class Spy(pyswarms.single.GlobalBestPSO):
        def __init__(self, **kwargs):
            received["init"] = kwargs
            super().__init__(**kwargs)

        def optimize(self, objective, iters, **kwargs):
            received["iters"] = iters
            return super().optimize(objective, iters, **kwargs)

    def cheap(controller, scenario, robot, positions, **kwargs):
        received.setdefault("controller", controller)
        received.setdefault("scenario", scenario.name)
        return positions.sum(axis=1), np.zeros(len(positions), dtype=bool)

    monkeypatch.setattr(pyswarms.single, "GlobalBestPSO", Spy)
    monkeypatch.setattr(tuning, "evaluate_swarm", cheap)
    res = tune(robot=robot)
    init = received["init"]
    assert init["n_particles"] == thesis["swarmSize"] == 10
    assert received["iters"] == thesis["maxIter"] == 10
    assert init["options"] == {
        "w": thesis["inertia"],
        "c1": thesis["cognitiveCoeff"],
        "c2": thesis["socialCoeff"],
    }
    lo, hi = init["bounds"]
    np.testing.assert_array_equal(lo, thesis["lowerBound"])
    np.testing.assert_array_equal(hi, thesis["upperBound"])
    assert init["dimensions"] == len(thesis["lowerBound"]) == 9 and init["init_pos"] is None
    # the thesis tunes its AFSMC (fitnessFunc = @afsmc) on the disturbance scenario by ITAE
    assert received["controller"] == "afsmc" and received["scenario"] == "disturbance-1"
    assert res.iterations_completed == 10 and not res.interrupted


def test_tuned_itae_not_worse_than_defaults_on_small_budget(robot):
    """Warm-started from the defaults (inside these bounds), PSO can only improve on them."""
    default = float(mx.itae(run_scenario("afsmc", SHORT, robot)))
    res = tune(
        "afsmc",
        SHORT,
        robot,
        n_particles=5,
        iters=3,
        seed=0,
        warm_start=True,
        lower=[0, 0, 0.01] * 3,
        upper=[30, 60, 3] * 3,
    )
    tuned = float(mx.itae(run_scenario("afsmc", SHORT, robot, res.best_gains)))
    assert tuned <= default + 1e-15
    assert tuned == pytest.approx(res.best_cost, rel=1e-9)  # the batch's cost is the single run's
    assert res.cost_history[0] <= default + 1e-15


def test_divergent_particles_get_a_finite_penalty(robot):
    # CTC with K_d far above the discrete limit (K_d dt ~ 2) diverges; the others are fine.
    positions = np.array([[400, 0, 40] * 3, [400, 0, 40] * 3, [400, 0, 1e5] * 3], dtype=float)
    cost, diverged = evaluate_swarm("ctc", SHORT, robot, positions, penalty=123.0)
    np.testing.assert_array_equal(diverged, [False, False, True])
    assert cost[2] == 123.0 and np.all(cost[:2] < 1)
    res = tune(
        "ctc",
        SHORT,
        robot,
        n_particles=6,
        iters=2,
        seed=0,
        lower=[0, 0, 1] * 3,
        upper=[500, 10, 2600] * 3,
    )
    assert sum(res.diverged_per_iteration) > 0
    assert np.isfinite(res.best_cost) and res.best_cost < 1e6


def test_results_file_round_trip(robot, tmp_path):
    res = tune("smc", SHORT, robot, n_particles=3, iters=2, seed=0)
    path = res.save(tmp_path / "g.json")
    gains = load_gains(path, "smc")
    assert gains["kp"] == res.best_gains["kp"]
    doc = json.loads(path.read_text())
    assert doc["cost_history"] == res.cost_history and doc["variables"][:3] == ["kp1", "ki1", "kd1"]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"lower": [0.0] * 8}, "bounds must have 9 entries"),
        ({"upper": [1.0] * 10}, "bounds must have 9 entries"),
        (
            {"lower": [0.5] + [0.0] * 8, "upper": [0.1] + [1.0] * 8},
            "lower bound > upper bound for kp1",
        ),
        ({"n_particles": 0}, "n_particles must be an integer >= 1"),
        ({"iters": 0}, "iters must be an integer >= 1"),
        ({"options": {"w": 0.9}}, "missing \\['c1', 'c2'\\]"),
    ],
)
def test_bad_tuning_arguments(robot, kwargs, match):
    with pytest.raises(InputError, match=match):
        tune("smc", SHORT, robot, **kwargs)


def test_bad_gains_files(tmp_path):
    with pytest.raises(InputError, match="gains file not found"):
        load_gains(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_gains(bad)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"controller": "fsmc", "gains": {"kp": 1.0}}))
    with pytest.raises(InputError, match="for controller 'fsmc', not 'afsmc'"):
        load_gains(wrong, "afsmc")
    shape = tmp_path / "shape.json"
    shape.write_text(json.dumps({"gains": {"kp": 1.0}}))
    with pytest.raises(InputError, match="must be an object with 'controller' and 'gains'"):
        load_gains(shape)
    unknown = tmp_path / "unknown.json"
    unknown.write_text(json.dumps({"controller": "pid", "gains": {"lambda": 1.0}}))
    with pytest.raises(InputError, match="unknown gains \\['lambda'\\] for pid"):
        load_gains(unknown)


def test_tune_leaves_no_pyswarms_log_file(robot, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    tune("smc", SHORT, robot, n_particles=2, iters=1)
    assert list(tmp_path.iterdir()) == []


def _strict(text: str):
    def refuse(name):
        raise AssertionError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def test_checkpoint_after_every_iteration(robot, tmp_path):
    path = tmp_path / "ckpt.json"
    seen = []

    def progress(k, best, n_diverged):
        doc = _strict(path.read_text())  # written before the callback, atomically
        seen.append((k, doc["iterations_completed"], doc["interrupted"], doc["best_cost"], best))

    res = tune(
        "smc", SHORT, robot, n_particles=3, iters=3, seed=0, progress=progress, checkpoint=path
    )
    assert [s[:3] for s in seen] == [(1, 1, False), (2, 2, False), (3, 3, False)]
    assert all(s[3] == s[4] for s in seen)  # the file's best is the best so far
    assert [s[3] for s in seen] == res.cost_history
    final = _strict(path.read_text())
    assert final["iterations_completed"] == 3 and final["interrupted"] is False
    assert final["best_cost"] == res.best_cost and final["best_position"] == res.best_position
    assert load_gains(path, "smc") == res.best_gains
    assert [p.name for p in tmp_path.iterdir()] == ["ckpt.json"]


def test_ctrl_c_at_iteration_2_keeps_the_best_so_far(robot, tmp_path):
    path = tmp_path / "ckpt.json"
    bests = []

    def progress(k, best, n_diverged):
        bests.append(best)
        if k == 2:
            raise KeyboardInterrupt

    state = np.random.get_state()  # noqa: NPY002 - tune must restore it, interrupted too
    with pytest.raises(TuningInterrupted) as info:
        tune(
            "smc", SHORT, robot, n_particles=3, iters=5, seed=0, progress=progress, checkpoint=path
        )
    assert isinstance(info.value, KeyboardInterrupt)  # a script still stops on Ctrl-C
    assert np.array_equal(np.random.get_state()[1], state[1])  # noqa: NPY002
    res = info.value.result
    assert res.interrupted and res.iterations_completed == 2
    assert info.value.checkpoint == path
    assert len(res.iteration_costs) == 2 and res.best_cost == min(map(min, res.iteration_costs))
    assert res.cost_history == bests
    # the best-so-far gains are those of the particle that scored it: re-run them alone
    single = float(mx.itae(run_scenario("smc", SHORT, robot, res.best_gains)))
    assert single == pytest.approx(res.best_cost, rel=1e-9)
    doc = _strict(path.read_text())
    assert doc["interrupted"] is True and doc["iterations_completed"] == 2
    assert doc["best_cost"] == res.best_cost and doc["gains"] == res.best_gains
    assert [p.name for p in tmp_path.iterdir()] == ["ckpt.json"]  # no .tmp


def test_ctrl_c_same_as_an_uninterrupted_shorter_run(robot):
    """Interrupted after k iterations = the first k iterations of the same seeded run."""

    def stop_at_2(k, best, n):
        if k == 2:
            raise KeyboardInterrupt

    with pytest.raises(TuningInterrupted) as info:
        tune("fsmc", SHORT, robot, n_particles=3, iters=4, seed=5, progress=stop_at_2)
    short = tune("fsmc", SHORT, robot, n_particles=3, iters=2, seed=5)
    part = info.value.result
    assert part.best_cost == short.best_cost and part.best_position == short.best_position
    assert part.iteration_costs == short.iteration_costs and part.cost_history == short.cost_history


@pytest.mark.parametrize("kind", ["folder", "missing-folder"])
def test_bad_checkpoint_fails_before_any_simulation(robot, tmp_path, monkeypatch, kind):
    calls = []
    monkeypatch.setattr(tuning, "evaluate_swarm", lambda *a, **k: calls.append(1))
    path = tmp_path if kind == "folder" else tmp_path / "no" / "ckpt.json"
    with pytest.raises(InputError, match="folder"):
        tune("smc", SHORT, robot, checkpoint=path)
    assert calls == [] and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"seed": -1}, "seed must be an integer"),
        ({"seed": 1.5}, "seed must be an integer"),
        ({"seed": 2**32}, "seed must be an integer"),
        ({"penalty": float("inf")}, "penalty must be a finite cost"),
        ({"penalty": "big"}, "penalty must be a finite cost"),
        ({"penalty": 0.0}, r"penalty = 0.0 must be > 0.*diverged particles win"),
        ({"penalty": -1.0}, r"penalty = -1.0 must be > 0"),
        ({"n_particles": True}, "n_particles must be an integer"),
    ],
)
def test_bad_seed_and_penalty(robot, kwargs, match):
    with pytest.raises(InputError, match=match):
        tune("smc", SHORT, robot, **kwargs)


def test_gains_file_is_strict_json_and_refuses_non_finite_gains(tmp_path):
    from armfuzzy.control.gains import save_gains

    path = save_gains(tmp_path / "g.json", "smc", {"kp": np.array([1.0, 2.0, 3.0])}, cost=np.inf)
    doc = _strict(path.read_text())
    assert doc["cost"] is None and doc["gains"]["kp"] == [1.0, 2.0, 3.0]
    with pytest.raises(InputError, match="gain 'kp'"):
        save_gains(tmp_path / "h.json", "smc", {"kp": [1.0, np.nan, 3.0]})
    with pytest.raises(InputError, match="existing folder"):
        save_gains(tmp_path, "smc", {"kp": 1.0})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.json"]


def test_a_swarm_that_only_diverges_is_a_failed_tuning_not_a_result(robot, tmp_path, capsys):
    """Every particle's K_d far beyond the discrete limit: the result says it failed, its file
    would be marked so and refused as gains, the checkpoint (an existing good gains file) is left
    as it was, and the CLI exits 2 in one line saying why (it printed 'best ITAE 1e+06 ... gains
    written' and exited 0 before)."""
    from armfuzzy.cli import main
    from armfuzzy.control.gains import load_gains

    good = tune("ctc", SHORT, robot, n_particles=3, iters=1, seed=0)
    assert not good.failed
    existing = good.save(tmp_path / "existing.json")
    assert not json.loads(existing.read_text())["failed"]
    before = existing.read_bytes()
    kw = dict(n_particles=3, iters=2, seed=0, lower=[400, 0, 1e5] * 3, upper=[401, 1, 2e5] * 3)
    res = tune("ctc", SHORT, robot, checkpoint=existing, **kw)
    assert res.failed and res.best_cost == res.settings["penalty"]
    assert existing.read_bytes() == before  # not replaced by gains that diverge
    path = res.save(tmp_path / "failed.json")
    assert json.loads(path.read_text())["failed"] is True
    with pytest.raises(InputError, match="failed tuning"):
        load_gains(path)

    argv = ["tune", "--controller", "ctc", "--quiet", "--out", str(existing), "--iters", "2"]
    import armfuzzy.studies.tuning as tuning_module

    monkeypatch = pytest.MonkeyPatch()
    real = tuning_module.tune
    monkeypatch.setattr(tuning_module, "tune", lambda *a, **k: real(*a, **{**k, **kw}))
    try:
        code = main(argv)
    finally:
        monkeypatch.undo()
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("armfuzzy: error: tuning failed")
    assert f"nothing written to {existing}" in err and "--warm-start" in err
    assert existing.read_bytes() == before


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"options": {"w": np.nan, "c1": 1.8, "c2": 1.8}}, "PSO option w must be a finite number"),
        ({"options": {"w": 0.9, "c1": np.inf, "c2": 1.8}}, "PSO option c1 must be a finite"),
        ({"options": {"w": "0.9", "c1": 1.8, "c2": 1.8}}, "PSO option w must be a finite"),
        ({"options": {"w": 0.9, "c1": 1.8, "c2": 1.8, "foo": 1}}, "unknown PSO options ['foo']"),
        ({"options": {"w": 0.9, "c1": 1.8}}, "missing ['c2']"),
        ({"options": {"w": 1e6, "c1": 1.8, "c2": 1.8}}, "w = 1e+06 must be in [0, 1)"),
        ({"options": {"w": 0.9, "c1": -1, "c2": 1.8}}, "c1 = -1 must be >= 0"),
        ({"options": {"w": 0.5, "c1": 0, "c2": 0}}, "both 0"),
        ({"options": [1, 2, 3]}, "must be a mapping of w, c1 and c2"),
        ({"lower": "abc"}, "lower bounds must be a list of numbers"),
        ({"upper": [1.0] * 8 + ["x"]}, "upper bounds must be a list of numbers"),
        ({"lower": [np.nan] + [0.0] * 8}, "lower bounds must be finite numbers: kp1 = nan"),
        ({"upper": [1e3] * 8 + [np.inf]}, "upper bounds must be finite numbers: kd3 = inf"),
        ({"lower": [5.0] * 9, "upper": [5.0] + [10.0] * 8}, "lower bound == upper bound for kp1"),
    ],
)
def test_bad_pso_options_and_bounds_are_named_before_any_run(kwargs, fragment, monkeypatch):
    """They were blamed on a gain ("gain kp must be finite") after an iteration, raised numpy's
    own errors, or (unknown names, c1 < 0, w = 1e6) were accepted."""
    import armfuzzy.studies.tuning as tuning_module

    def forbidden(*args, **kw):
        raise AssertionError("a swarm was evaluated before the input was checked")

    monkeypatch.setattr(tuning_module, "evaluate_swarm", forbidden)
    with pytest.raises(InputError) as info:
        tune("smc", SHORT, n_particles=2, iters=2, **kwargs)
    assert fragment in str(info.value), str(info.value)


# ------------------------------------------------------------------ tuning over conditions
CONDITIONS = ("disturbance-1", "disturbance-2", "campaign/impulse")


def _short(names, robot, duration=1.0):
    from armfuzzy.studies.tuning import _conditions

    return [sc.with_(duration=duration) for sc in _conditions(list(names), robot, "test")]


@pytest.mark.parametrize("objective", ["mean", "worst", "q50", "q90"])
def test_multi_condition_objective_is_the_statistic_of_the_separate_runs(robot, objective):
    conditions = _short(CONDITIONS, robot)
    result = tune("fsmc", conditions, robot, n_particles=4, iters=1, objective=objective, seed=3)
    tuned = result.evaluation["tuning"]
    # Each condition's ITAE of the tuned gains, run alone (not as a batch member), in the test.
    alone = np.array(
        [float(mx.itae(run_scenario("fsmc", sc, robot, result.best_gains))) for sc in conditions]
    )
    np.testing.assert_allclose(tuned["tuned_per_condition"], alone, rtol=1e-12)
    statistic = {
        "mean": alone.mean(),
        "worst": alone.max(),
        "q50": float(np.median(alone)),
        "q90": float(np.quantile(alone, 0.9)),
    }[objective]
    assert tuned["tuned"] == pytest.approx(statistic, rel=1e-12)
    assert result.best_cost == pytest.approx(statistic, rel=1e-12)


def test_condition_tuning_is_seeded_and_its_gains_file_names_the_conditions(robot, tmp_path):
    conditions = _short(CONDITIONS[:2], robot)
    held = _short(("campaign/sine-disturbance",), robot)
    runs = [
        tune("fsmc", conditions, robot, n_particles=4, iters=2, objective="worst", held_out=held)
        for _ in range(2)
    ]
    assert runs[0].best_position == runs[1].best_position
    assert runs[0].evaluation == runs[1].evaluation
    path = runs[0].save(tmp_path / "g.json")
    doc = json.loads(path.read_text())
    assert doc["conditions"] == ["disturbance-1", "disturbance-2"] and doc["objective"] == "worst"
    assert doc["evaluation"]["held_out"]["conditions"] == ["campaign/sine-disturbance"]
    assert load_gains(path, "fsmc")["kp"] == runs[0].best_gains["kp"]
    # The defaults' objective is reported beside the tuned one, on both sets.
    for part in ("tuning", "held_out"):
        assert np.isfinite(doc["evaluation"][part]["defaults"])


def test_worst_case_tuning_beats_the_worst_case_of_each_single_condition_tuning(robot):
    """Over the same evaluated swarm (one seeded iteration: the same positions), the robust
    tuning's worst case is no worse than that of the gains tuned on any one condition."""
    conditions = _short(CONDITIONS, robot)
    robust = tune("fsmc", conditions, robot, n_particles=6, iters=1, objective="worst", seed=5)
    for sc in conditions:
        single = tune("fsmc", sc, robot, n_particles=6, iters=1, seed=5)
        worst = max(
            float(mx.itae(run_scenario("fsmc", other, robot, single.best_gains)))
            for other in conditions
        )
        assert robust.best_cost <= worst * (1 + 1e-12), (sc.name, robust.best_cost, worst)


def test_objective_and_conditions_are_checked(robot, tmp_path):
    from armfuzzy.studies.tuning import condition_set

    for bad in ("median", "q0", "q101", "p90", 3):
        with pytest.raises(InputError, match="objective must be"):
            tune("fsmc", "disturbance-1", robot, n_particles=2, iters=1, objective=bad)
    with pytest.raises(InputError, match="non-empty list"):
        tune("fsmc", [], robot)
    with pytest.raises(InputError, match="neither a family"):
        condition_set("nowhere.json", robot)
    spec = tmp_path / "c.json"
    spec.write_text('{"conditions": ["disturbance-1"], "extra": 1}')
    with pytest.raises(InputError, match="unknown key 'extra'"):
        condition_set(str(spec), robot)
    spec.write_text('{"conditions": ["disturbance-1", "campaign/tool-mass/1"], "held_out": []}')
    assert condition_set(str(spec), robot) == (["disturbance-1", "campaign/tool-mass/1"], [])
    tuning_set, held = condition_set("payloads", robot)
    assert len(tuning_set) == 2 and len(held) == 1 and held[0] not in tuning_set


def test_cli_tunes_over_a_condition_file_and_reports_the_held_out_check(tmp_path, capsys):
    from armfuzzy.cli import main

    spec = tmp_path / "c.json"
    spec.write_text(
        '{"conditions": ["disturbance-1", "campaign/impulse"], '
        '"held_out": ["campaign/sine-disturbance"]}'
    )
    out = tmp_path / "g.json"
    argv = ["tune", "--controller", "fsmc", "--conditions", str(spec), "--objective", "q90",
            "--particles", "2", "--iters", "1", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "best q90 ITAE" in text and "held-out conditions (campaign/sine-disturbance)" in text
    assert json.loads(out.read_text())["objective"] == "q90"
    assert main([*argv[:-3], "--objective", "median", "--out", str(out)]) == 2
    assert "objective must be" in capsys.readouterr().err
