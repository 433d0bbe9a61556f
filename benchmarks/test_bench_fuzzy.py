"""Fuzzy inference speed: the per-tick three-joint call and a 10^4 batch, side by side with the
numpy reference path and scikit-fuzzy on the same FSMC system.

Goals (issue 3): 3 joints <= 20 us median; >= 1000x faster than scikit-fuzzy's
ControlSystemSimulation; 10^4 pairs <= 5 ms. The batch has two scikit-fuzzy peers' worth of
comparison: its array mode (one compute() over all pairs, its fastest) in this file, and its
scalar calls from the three-joint group times 10^4/3 (issue 14).
"""

from __future__ import annotations

import numpy as np
import pytest
import skfuzzy as fuzz
from skfuzzy import control as ctrl

from armfuzzy.control.rules import FSMC_RULES, LABELS, fsmc_system

S3 = np.array([0.12, -0.47, 0.81])
SD3 = np.array([0.05, 0.33, -0.62])
_rng = np.random.default_rng(0)
S_BATCH = _rng.uniform(-1.2, 1.2, 10_000)
SD_BATCH = _rng.uniform(-1.2, 1.2, 10_000)


def _skfuzzy_fsmc(n_points: int = 201):
    universe = np.linspace(-1, 1, n_points)
    c = np.linspace(-1, 1, 7)
    h = c[1] - c[0]
    s = ctrl.Antecedent(universe, "S")
    sd = ctrl.Antecedent(universe, "Sdot")
    u = ctrl.Consequent(universe, "u_f", defuzzify_method="centroid")
    for var in (s, sd, u):
        for label, centre in zip(LABELS, c):
            var[label] = fuzz.trimf(universe, [centre - h, centre, centre + h])
    rules = [
        ctrl.Rule(s[LABELS[i]] & sd[LABELS[j]], u[FSMC_RULES[i][j]])
        for i in range(7)
        for j in range(7)
    ]
    # cache=False: skfuzzy memoises repeated inputs, which a benchmark repeats by design.
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False)


@pytest.mark.benchmark(group="fuzzy: 3 joints, one control tick")
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_three_joints(benchmark, backend):
    system = fsmc_system(backend=backend)
    system(S3, SD3)  # compile outside the timing
    out = benchmark(system, S3, SD3)
    assert out.shape == (3,)


@pytest.mark.benchmark(group="fuzzy: 3 joints, one control tick")
def test_three_joints_scikit_fuzzy(benchmark):
    sim = _skfuzzy_fsmc()

    def run():
        out = []
        for s, sd in zip(S3, SD3):
            sim.input["S"] = s
            sim.input["Sdot"] = sd
            sim.compute()
            out.append(sim.output["u_f"])
        return out

    out = benchmark.pedantic(run, rounds=5, iterations=1)
    np.testing.assert_allclose(out, fsmc_system()(S3, SD3), atol=5e-3)


@pytest.mark.benchmark(group="fuzzy: batch of 10^4 pairs")
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_batch(benchmark, backend):
    system = fsmc_system(backend=backend)
    system(S_BATCH[:3], SD_BATCH[:3])
    out = benchmark(system, S_BATCH, SD_BATCH)
    assert out.shape == (10_000,)


@pytest.mark.benchmark(group="fuzzy: batch of 10^4 pairs")
def test_batch_scikit_fuzzy_array_mode(benchmark):
    """scikit-fuzzy's fairest peer for a batch: ControlSystemSimulation in array mode (one
    compute() over all 10^4 pairs), not 10^4 scalar calls."""
    sim = _skfuzzy_fsmc()

    def run():
        sim.input["S"] = S_BATCH
        sim.input["Sdot"] = SD_BATCH
        sim.compute()
        return np.asarray(sim.output["u_f"])

    out = benchmark.pedantic(run, rounds=3, iterations=1)
    assert out.shape == (10_000,)
    # scikit-fuzzy samples the universe at 201 points: its centroid is ~5e-3 off the exact one.
    np.testing.assert_allclose(out, fsmc_system()(S_BATCH, SD_BATCH), atol=1e-2)
