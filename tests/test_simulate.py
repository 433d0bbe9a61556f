"""The fixed-step RK4 / zero-order-hold engine, open loop."""

from __future__ import annotations

import numpy as np
import pytest

from armfuzzy import InputError, OpenLoop, SimulationDiverged, simulate
from armfuzzy.studies.verification import VERIFICATION_Q0, run_open_loop_verification

ENERGY_TOL_J = 1e-8  # over 10 s, tau = 0, dt = 1 ms: measured ~2e-11 J of ~310 J


def test_energy_conserved_with_zero_torque(robot):
    res = simulate(robot, OpenLoop(np.zeros(3)), 10.0, VERIFICATION_Q0)
    energy = robot.energy(res.q, res.v)
    assert np.abs(energy - energy[0]).max() < ENERGY_TOL_J
    # and the arm really moved: this is not a trivially resting state
    assert np.ptp(res.q[:, 0]) > 1.0


def test_rk4_fourth_order_convergence(robot):
    """Halving the step divides the global error by ~16 (vs a fine-step reference)."""
    q0 = VERIFICATION_Q0
    ref = simulate(robot, OpenLoop(np.zeros(3)), 1.0, q0, dt=0.05, substeps=400).q[-1]
    errors = []
    for substeps in (4, 8, 16):
        q_end = simulate(robot, OpenLoop(np.zeros(3)), 1.0, q0, dt=0.05, substeps=substeps).q[-1]
        errors.append(np.abs(q_end - ref).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 12) & (ratios < 20)), (errors, ratios)


def test_zero_order_hold_holds_torque_between_ticks(robot):
    """A torque source that changes within a tick is sampled only at the tick."""
    calls = []

    def torque(t, q, v):
        calls.append(t)
        return np.array([100.0 * t, 0.0, 0.0])

    res = simulate(robot, OpenLoop(torque), 0.01, np.zeros(3), dt=1e-3, substeps=5)
    np.testing.assert_allclose(calls, np.arange(11) * 1e-3)
    np.testing.assert_allclose(res.tau[:, 0], 100 * res.t)


def test_disturbance_adds_at_plant(robot):
    d = np.array([5.0, -3.0, 1.0])
    a = simulate(robot, OpenLoop(d), 0.5, VERIFICATION_Q0)
    b = simulate(robot, OpenLoop(np.zeros(3)), 0.5, VERIFICATION_Q0, disturbance=lambda t: d)
    np.testing.assert_allclose(a.q, b.q, atol=1e-12)
    np.testing.assert_allclose(b.tau_d[-1], d)


def test_batch_equals_separate_runs(robot, rng):
    q0 = rng.uniform(-1, 1, (4, 3))
    batch = simulate(robot, OpenLoop(np.array([20.0, 0, 0])), 0.3, q0)
    assert batch.q.shape == (301, 4, 3)
    for i in range(4):
        single = simulate(robot, OpenLoop(np.array([20.0, 0, 0])), 0.3, q0[i])
        np.testing.assert_allclose(batch.member(i).q, single.q, rtol=0, atol=1e-12)


def test_deterministic(robot):
    a = simulate(robot, OpenLoop(np.array([1.0, 2.0, 3.0])), 0.5, VERIFICATION_Q0)
    b = simulate(robot, OpenLoop(np.array([1.0, 2.0, 3.0])), 0.5, VERIFICATION_Q0)
    np.testing.assert_array_equal(a.q, b.q)


def test_mass_scale_schedule_does_not_touch_callers_model(robot):
    res = simulate(robot, OpenLoop(np.zeros(3)), 0.2, np.zeros(3), mass_scale=lambda t: 1.5)
    np.testing.assert_allclose(robot.link_masses, [10, 10, 10])
    # Gravity alone: acceleration does not depend on a uniform mass scale ...
    ref = simulate(robot, OpenLoop(np.zeros(3)), 0.2, np.zeros(3))
    np.testing.assert_allclose(res.q, ref.q, atol=1e-12)
    # ... but a fixed torque has a smaller effect on a heavier arm.
    heavy = simulate(
        robot, OpenLoop(np.array([500.0, 0, 0])), 0.2, np.zeros(3), mass_scale=lambda t: 1.5
    )
    light = simulate(robot, OpenLoop(np.array([500.0, 0, 0])), 0.2, np.zeros(3))
    assert heavy.q[-1, 0] < light.q[-1, 0]


def test_open_loop_verification_reports_physics(robot):
    runs = run_open_loop_verification(robot, duration=2.0)
    for run in runs.values():
        s = run.summary()
        # 20 N m is small against ~380 N m of gravity on joint 1: the arm falls in all three cases.
        assert s["q1_rises_at_start"] is False
        assert s["q_final_rad"][0] < s["q_initial_rad"][0]
    assert runs["tau=0"].energy_drift < ENERGY_TOL_J
    q_plus = runs["tau1=+20"].result.q[200, 0]
    q_zero = runs["tau=0"].result.q[200, 0]
    q_minus = runs["tau1=-20"].result.q[200, 0]
    assert q_minus < q_zero < q_plus


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": -1e-3}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"substeps": 0}, "substeps"),
        ({"duration": -1.0}, "duration"),
        ({"q0": [0.0, 0.0]}, "q0 must have shape"),
        ({"q0": [0.0, np.nan, 0.0]}, "q0 contains a non-finite"),
        ({"v0": [0.0, np.inf, 0.0]}, "v0 contains a non-finite"),
        ({"on_diverge": "ignore"}, "on_diverge"),
    ],
)
def test_bad_arguments(robot, kwargs, match):
    args = {"duration": 0.1, "q0": np.zeros(3)} | kwargs
    duration, q0 = args.pop("duration"), args.pop("q0")
    with pytest.raises(InputError, match=match):
        simulate(robot, OpenLoop(np.zeros(3)), duration, q0, **args)


def test_diverging_run_names_time_and_state(robot):
    with pytest.raises(SimulationDiverged, match=r"diverged at t = .* q = \[") as info:
        simulate(robot, OpenLoop(np.array([1e7, 0, 0])), 1.0, np.zeros(3), velocity_bound=1e3)
    assert 0 < info.value.time < 1.0
    assert np.all(np.isfinite(info.value.q))


def test_batched_freeze_keeps_healthy_members(robot):
    def torque(t, q, v):
        out = np.zeros_like(q)
        out[1, 0] = 1e7  # member 1 runs away
        return out

    res = simulate(
        robot, OpenLoop(torque), 0.5, np.zeros((3, 3)), velocity_bound=1e3, on_diverge="freeze"
    )
    np.testing.assert_array_equal(res.diverged, [False, True, False])
    assert np.all(np.isfinite(res.q))
    ref = simulate(robot, OpenLoop(np.zeros(3)), 0.5, np.zeros(3))
    np.testing.assert_allclose(res.member(0).q, ref.q, rtol=0, atol=1e-12)
