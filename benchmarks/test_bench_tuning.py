"""Batched closed loop and PSO: the thesis preset against the same 100 runs one by one, batch
throughput at 1,000 arms, and the peak memory of 1,000 arms over the 12 s scenario.

Goals (issue 5): thesis preset <= 10 s; batch speed-up >= 3x; <= 12 ms per arm per simulated
second at 1,000 arms; 1,000 arms x 12 s under 2 GB peak.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from armfuzzy import RobotModel
from armfuzzy.control.controllers import make_controller
from armfuzzy.sim.simulate import simulate
from armfuzzy.studies.experiment import run_scenario
from armfuzzy.studies.scenarios import get_scenario
from armfuzzy.studies.tuning import THESIS_LOWER, THESIS_UPPER, decode, tune


@pytest.fixture(scope="module")
def robot():
    return RobotModel()


@pytest.mark.benchmark(group="thesis PSO preset: 100 runs of disturbance-1 (AFSMC)")
def test_thesis_preset_batched(benchmark, robot):
    res = benchmark.pedantic(
        tune, ("afsmc", "disturbance-1", robot), kwargs={"seed": 0}, rounds=1, iterations=1
    )
    assert len(res.cost_history) == 10


@pytest.mark.benchmark(group="thesis PSO preset: 100 runs of disturbance-1 (AFSMC)")
def test_same_100_runs_one_by_one(benchmark, robot):
    rng = np.random.default_rng(0)
    lo, hi = np.array(THESIS_LOWER), np.array(THESIS_UPPER)
    positions = rng.uniform(lo, hi, (100, 9))

    def one_by_one():
        return [
            run_scenario(
                "afsmc",
                "disturbance-1",
                robot,
                {k: v.tolist() for k, v in decode(p, 3).items()},
                record=("e",),
            )
            for p in positions
        ]

    runs = benchmark.pedantic(one_by_one, rounds=1, iterations=1)
    assert len(runs) == 100


@pytest.mark.benchmark(group="batch throughput, AFSMC, 1 simulated second")
@pytest.mark.parametrize("arms", [1, 100, 1000])
def test_batch_throughput(benchmark, robot, arms):
    """Divide the time by ``arms`` for the cost per arm per simulated second."""
    sc = get_scenario("high-speed")
    rng = np.random.default_rng(1)
    gains = {"kp": rng.uniform(8, 12, (arms, 3)), "ki": rng.uniform(20, 30, (arms, 3))}
    ctrl = make_controller("afsmc", robot, sc.reference, gains)
    res = benchmark.pedantic(
        simulate,
        (robot, ctrl, 1.0, np.zeros((arms, 3))),
        kwargs={"record": ("e",)},
        rounds=1 if arms == 1000 else 3,
        iterations=1,
    )
    assert res.q.shape == (1001, arms, 3)


_MEMORY_SCRIPT = """
import json, resource, sys, time
import numpy as np
from armfuzzy import RobotModel
from armfuzzy.control.controllers import make_controller
from armfuzzy.studies.scenarios import get_scenario
from armfuzzy.sim.simulate import simulate
from armfuzzy.sim.metrics import itae
arms = int(sys.argv[1]); robot = RobotModel(); sc = get_scenario("pick-and-place")
ctrl = make_controller("afsmc", robot, sc.reference)
t0 = time.perf_counter()
res = simulate(robot, ctrl, sc.duration, np.zeros((arms, 3)), record=("e",), memory_budget=4e9)
wall = time.perf_counter() - t0
print(json.dumps({"peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "wall_s": wall, "itae_mean": float(itae(res).mean())}))
"""


@pytest.mark.benchmark(group="memory: 1,000 arms x 12 s pick-and-place")
def test_memory_1000_arms_12s(benchmark):
    """Peak resident memory of a fresh process running the batch (recording only what ITAE
    needs: q, v, tau and e)."""

    def run():
        out = subprocess.run(
            [sys.executable, "-c", _MEMORY_SCRIPT, "1000"],
            capture_output=True,
            text=True,
            check=True,
        )
        return json.loads(out.stdout)

    stats = benchmark.pedantic(run, rounds=1, iterations=1)
    benchmark.extra_info.update(stats)
    print(
        f"\n1,000 arms x 12 s: peak RSS {stats['peak_rss_mb']:.0f} MB, "
        f"wall {stats['wall_s']:.1f} s, "
        f"{1e3 * stats['wall_s'] / (1000 * 12):.2f} ms per arm per simulated second"
    )
    assert stats["peak_rss_mb"] < 2048
