"""Any arm: control step and simulated second on the thesis arm, the UR5 and the Panda side by
side, and the cost of actuator saturation and limit bookkeeping (the same run with
``saturate=False``: compare the two medians of each arm's group)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import armfuzzy as af
from armfuzzy.core.errors import ArmfuzzyWarning
from armfuzzy.studies.scenarios import get_scenario

ARMS = ("thesis", "ur5", "panda")


@pytest.fixture(scope="module")
def arms():
    return {name: af.robots.load(name) for name in ARMS}


@pytest.mark.benchmark(group="any arm: one AFSMC control step")
@pytest.mark.parametrize("arm_name", ARMS)
def test_control_step(benchmark, arms, arm_name):
    arm = arms[arm_name]
    sc = get_scenario("high-speed", arm)
    ctrl = af.make_controller("afsmc", arm, sc.reference)
    q, v = sc.initial_state(arm.n)
    q, v = q[None] + 0.01, v[None]
    state = ctrl.initial_state(0.0, q, v)
    ctrl.step(0.1, q, v, state)
    tau, _, _ = benchmark(ctrl.step, 0.1, q, v, state)
    assert tau.shape == (1, arm.n)


@pytest.mark.benchmark(group="any arm: one AFSMC simulated second")
@pytest.mark.parametrize("saturate", [True, False], ids=["saturated", "unsaturated"])
@pytest.mark.parametrize("arm_name", ARMS)
def test_simulated_second(benchmark, arms, arm_name, saturate):
    arm = arms[arm_name]
    sc = get_scenario("disturbance-1", arm).with_(duration=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmfuzzyWarning)
        res = benchmark(af.run_scenario, "afsmc", sc, arm, saturate=saturate)
    # The thesis arm has placeholder limits: saturate=True clips at 10 kN m, never reached here.
    assert res.limits.saturating == (saturate and np.isfinite(arm.effort_limit).any())
    assert res.q.shape == (1001, arm.n)
