"""Control-loop rates: one control step, one closed-loop simulated second, the 12 s
pick-and-place run, beside the cost of the Pinocchio calls alone in the same run.

Goals (issue 4): AFSMC step <= 50 us median; one simulated second (1 kHz, RK4, AFSMC) <= 0.05 s;
pick-and-place (12 s) <= 0.6 s. Issue 14: AFSMC step <= 8 us; a simulated second within 2.5x of
the Pinocchio calls it makes, on the thesis arm, the UR5 and the Panda (one group per arm: the
ratio is read within the group, beside the same second through the reference loop).
Issue 19: AFSMC on disturbance-1 (the thesis's Table 5.2 run) and ASMC within 2.0x of the
Pinocchio calls, high-speed within 1.9x (thesis arm's group); a 10-particle PSO swarm on
disturbance-1 within 1.3x of its pool calls (its own group).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armfuzzy import RobotModel, robots
from armfuzzy.control.controllers import make_controller
from armfuzzy.sim import compiled as _compiled_loop
from armfuzzy.sim.simulate import simulate
from armfuzzy.studies.experiment import run_scenario
from armfuzzy.studies.scenarios import get_scenario
from benchmarks import tick_breakdown

Q = np.array([[0.3, -0.5, 0.8]])
V = np.array([[0.4, 0.2, -0.6]])


@pytest.fixture(scope="module")
def robot():
    return RobotModel()


@pytest.mark.benchmark(group="one control step (3R arm)")
@pytest.mark.parametrize("name", ["smc", "fsmc", "afsmc", "pid", "ctc"])
def test_control_step(benchmark, robot, name):
    ctrl = make_controller(name, robot, get_scenario("high-speed").reference)
    state = ctrl.initial_state(0.0, Q, V)
    ctrl.step(0.1, Q, V, state)  # compile the fuzzy kernel outside the timing
    tau, _, _ = benchmark(ctrl.step, 0.1, Q, V, state)
    assert tau.shape == (1, 3)


ARMS = ("thesis", "ur5", "panda")


@pytest.fixture(scope="module")
def arms():
    return {name: robots.load(name) for name in ARMS}


@pytest.mark.parametrize("arm_name", ARMS)
def test_pinocchio_calls_alone(benchmark, arms, arm_name):
    """Baseline: the calls the simulator makes per tick for a sliding controller or CTC -- 1 RNEA
    (the equivalent control) and 4 ABA (one RK4 step) -- 1000 ticks, raw Pinocchio in a Python
    loop."""
    benchmark.group = f"one simulated second (1 kHz, RK4), {arm_name}"
    arm = arms[arm_name]
    m, d = arm.model, arm.data
    q, v, tau = np.full(arm.n, 0.3), np.full(arm.n, 0.2), np.zeros(arm.n)

    def second():
        for _ in range(1000):
            pin.rnea(m, d, q, v, tau)
            for _ in range(4):
                pin.aba(m, d, q, v, tau)

    benchmark(second)


@pytest.mark.parametrize("name", ["smc", "fsmc", "afsmc", "ctc"])
@pytest.mark.parametrize("arm_name", ARMS)
def test_closed_loop_second(benchmark, arms, arm_name, name):
    """simulate() alone: the controller is built once outside the timing (its construction --
    the robot preset's sizing costs ~5 ms on the UR5 -- is not part of the loop)."""
    benchmark.group = f"one simulated second (1 kHz, RK4), {arm_name}"
    arm = arms[arm_name]
    scenario = get_scenario("high-speed", arm)
    ctrl = make_controller(name, arm, scenario.reference)
    q0, v0 = scenario.initial_state(arm.n)
    simulate(arm, ctrl, 1.0, q0, v0)
    res = benchmark(simulate, arm, ctrl, 1.0, q0, v0)
    assert res.q.shape == (1001, arm.n)


@pytest.mark.parametrize(
    ("name", "scenario_name"), [("afsmc", "disturbance-1"), ("asmc", "high-speed")]
)
def test_closed_loop_second_thesis_runs(benchmark, arms, name, scenario_name):
    """AFSMC under Disturbance I (a waveform the compiled tick evaluates at each RK4 stage) and
    the Lyapunov-adaptive SMC, in the thesis arm's group."""
    benchmark.group = "one simulated second (1 kHz, RK4), thesis"
    arm = arms["thesis"]
    sc = get_scenario(scenario_name, arm)
    ctrl = make_controller(name, arm, sc.reference)
    q0, v0 = sc.initial_state(arm.n)
    kwargs = {"disturbance": sc.disturbance}
    simulate(arm, ctrl, 1.0, q0, v0, **kwargs)
    res = benchmark(simulate, arm, ctrl, 1.0, q0, v0, **kwargs)
    assert res.q.shape == (1001, arm.n)


@pytest.mark.parametrize("arm_name", ARMS)
def test_closed_loop_second_reference_loop(benchmark, arms, arm_name, monkeypatch):
    """The same AFSMC second through the reference loop (controller.step every tick, the loop
    the compiled tick is tested against): what the compiled tick saves."""
    monkeypatch.setattr(_compiled_loop, "ENABLED", False)
    benchmark.group = f"one simulated second (1 kHz, RK4), {arm_name}"
    arm = arms[arm_name]
    scenario = get_scenario("high-speed", arm)
    ctrl = make_controller("afsmc", arm, scenario.reference)
    q0, v0 = scenario.initial_state(arm.n)
    res = benchmark(simulate, arm, ctrl, 1.0, q0, v0)
    assert res.q.shape == (1001, arm.n)


@pytest.mark.benchmark(group="pick-and-place 12 s (AFSMC)")
def test_pick_and_place_afsmc(benchmark, robot):
    res = benchmark.pedantic(
        run_scenario, ("afsmc", "pick-and-place", robot), rounds=3, iterations=1
    )
    assert res.q.shape == (12001, 3)


@pytest.mark.benchmark(group="batched 1,000 arms, AFSMC, 1 simulated second")
def test_batched_raw_pool_calls(benchmark, robot):
    """Baseline of the batch: the pool calls the simulator makes per tick at B = 1000 (1 RNEA +
    4 ABA), 1000 ticks; read beside test_batched_simulate (goal, issue 14: <= 1.15x)."""
    benchmark.pedantic(tick_breakdown.pool_calls_second(robot, 1000), rounds=3, iterations=1)


@pytest.mark.benchmark(group="batched 1,000 arms, AFSMC, 1 simulated second")
def test_batched_simulate(benchmark, robot):
    B = 1000
    ctrl = tick_breakdown.batched_afsmc(robot, B)
    res = benchmark.pedantic(
        simulate, (robot, ctrl, 1.0, np.zeros((B, 3))), {"record": ("e",)}, rounds=3, iterations=1
    )
    assert res.q.shape == (1001, B, 3)


@pytest.mark.benchmark(group="PSO swarm of 10 particles, disturbance-1 (6 s), AFSMC")
def test_swarm_pool_calls(benchmark, robot):
    """Baseline: the pool calls of the swarm's batched run (10 arms, 6 simulated seconds)."""
    second = tick_breakdown.pool_calls_second(robot, 10)

    def six():
        for _ in range(6):
            second()

    benchmark.pedantic(six, rounds=3, iterations=1)


@pytest.mark.benchmark(group="PSO swarm of 10 particles, disturbance-1 (6 s), AFSMC")
def test_swarm_evaluation(benchmark, robot):
    """One PSO iteration's objective: every particle's ITAE from one batched run."""
    from armfuzzy.studies.tuning import THESIS_LOWER, THESIS_UPPER, evaluate_swarm

    rng = np.random.default_rng(0)
    positions = rng.uniform(THESIS_LOWER, THESIS_UPPER, (10, 9))
    sc = get_scenario("disturbance-1")
    evaluate_swarm("afsmc", sc, robot, positions)
    costs, _ = benchmark.pedantic(
        evaluate_swarm, ("afsmc", sc, robot, positions), rounds=3, iterations=1
    )
    assert costs.shape == (10,)
