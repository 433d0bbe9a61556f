"""Realism (issue 10): what the effects cost.

Goals: all effects on cost at most 25 % more per simulated second than the ideal plant (AFSMC,
thesis arm, Disturbance I), and a batch of 1,000 seeds stays within 1.3x the per-arm cost of the
ideal batch of 1,000 arms. Issue 19: a realism on the sensors only (the campaign's sensor-noise
studies) runs in the compiled tick, within 1.3x of the ideal run (its own group, beside the same
run through the realism loop).

The two benchmark groups give the medians side by side; ``test_ratios`` times the ideal and the
realistic run alternately (best of several rounds each, so a busy machine slows both alike) and
prints the ratios. Run::

    pytest benchmarks/test_bench_realism.py --benchmark-only -s
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest

import armfuzzy as af
from armfuzzy.core.errors import ArmfuzzyWarning
from armfuzzy.studies.scenarios import get_scenario

ARMS = ("thesis", "ur5", "panda")
BATCH = 1000
BATCH_DURATION = 0.1  # s: 100 ticks of 1,000 arms


@pytest.fixture(scope="module")
def arms():
    return {name: af.robots.load(name) for name in ARMS}


def _single(arm, realistic: bool):
    sc = get_scenario("realistic", arm).with_(duration=1.0)
    realism = sc.realism if realistic else None
    return lambda: af.run_scenario("afsmc", sc, arm, realism=realism)


def _batch(arm, realistic: bool):
    sc = get_scenario("realistic", arm).with_(duration=BATCH_DURATION)
    q0, v0 = sc.initial_state(arm.n)
    q0, v0 = np.tile(q0, (BATCH, 1)), np.tile(v0, (BATCH, 1))
    realism = sc.realism.with_(seed=list(range(BATCH))) if realistic else None

    def run():
        ctrl = af.make_controller("afsmc", arm, sc.reference)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ArmfuzzyWarning)
            return af.simulate(
                arm, ctrl, sc.duration, q0, v0, disturbance=sc.disturbance, realism=realism,
                record=("e",), on_diverge="freeze",
            )  # fmt: skip

    return run


@pytest.mark.benchmark(group="realism: one AFSMC simulated second, thesis arm")
@pytest.mark.parametrize("realistic", [False, True], ids=["ideal", "all-effects"])
def test_simulated_second(benchmark, arms, realistic):
    run = _single(arms["thesis"], realistic)
    run()
    res = benchmark(run)
    assert res.q.shape == (1001, 3) and ("q_measured" in res.signals) == realistic


@pytest.mark.benchmark(group="realism: AFSMC batch of 1,000 (seeds), 0.1 s")
@pytest.mark.parametrize("realistic", [False, True], ids=["ideal", "1000-seeds"])
@pytest.mark.parametrize("arm_name", ARMS)
def test_batch_of_seeds(benchmark, arms, arm_name, realistic):
    run = _batch(arms[arm_name], realistic)
    res = benchmark.pedantic(run, rounds=3, warmup_rounds=1)
    assert res.q.shape == (101, BATCH, arms[arm_name].n)


def _ratio(ideal, real, rounds: int) -> tuple[float, float, float]:
    best_i = best_r = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        ideal()
        best_i = min(best_i, time.perf_counter() - t0)
        t0 = time.perf_counter()
        real()
        best_r = min(best_r, time.perf_counter() - t0)
    return best_i, best_r, best_r / best_i


def test_ratios(arms, capsys):
    lines = []
    ideal, real = _single(arms["thesis"], False), _single(arms["thesis"], True)
    ideal(), real()
    ti, tr, ratio = _ratio(ideal, real, 7)
    lines.append(
        f"AFSMC thesis arm, one simulated second: ideal {ti * 1e3:.1f} ms, all effects "
        f"{tr * 1e3:.1f} ms: {ratio:.3f}x (goal <= 1.25x)"
    )
    for name in ARMS:
        ideal, real = _batch(arms[name], False), _batch(arms[name], True)
        ideal(), real()
        ti, tr, ratio = _ratio(ideal, real, 3)
        per_arm = 1e6 / (BATCH * BATCH_DURATION * 1e3)  # us per arm and tick, per second of run
        lines.append(
            f"{name}: batch of {BATCH} for {BATCH_DURATION:g} s: ideal {ti:.3f} s "
            f"({ti * per_arm:.2f} us per arm-tick), {BATCH} seeds {tr:.3f} s: {ratio:.3f}x "
            "(goal <= 1.3x)"
        )
    with capsys.disabled():
        print("\n" + "\n".join(lines))


def _sensor_noise(arm, loop: str):
    """AFSMC on Disturbance I for one second with the realistic scenario's sensor noise alone
    (``loop``: "ideal" without it, "compiled" or "realism-loop" with it)."""
    sc = get_scenario("realistic", arm).with_(duration=1.0)
    realism = None if loop == "ideal" else af.Realism(noise=sc.realism.noise, seed=1)
    q0, v0 = sc.initial_state(arm.n)

    def run():
        ctrl = af.make_controller("afsmc", arm, sc.reference)
        return af.simulate(
            arm, ctrl, sc.duration, q0, v0, disturbance=sc.disturbance, realism=realism
        )

    return run


@pytest.mark.benchmark(group="realism: sensor noise only, AFSMC one simulated second, thesis")
@pytest.mark.parametrize("loop", ["ideal", "compiled", "realism-loop"])
def test_sensor_noise_second(benchmark, arms, loop, monkeypatch):
    from armfuzzy.sim import compiled

    monkeypatch.setattr(compiled, "ENABLED", loop != "realism-loop")
    run = _sensor_noise(arms["thesis"], loop)
    run()
    res = benchmark(run)
    assert ("q_measured" in res.signals) == (loop != "ideal")
