"""Limits, used: actuator saturation at the effort limit, limit bookkeeping, one warning when a
run leaves a limit, and a payload carried as a body by the plant only."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from armfuzzy import InputError, OpenLoop, robots, simulate
from armfuzzy.core.errors import ArmfuzzyWarning
from armfuzzy.robot.payload import Payload
from armfuzzy.sim.metrics import compute_indices, limit_report
from armfuzzy.studies.experiment import run_scenario


@pytest.fixture(scope="module")
def ur5():
    return robots.load("ur5")


def _quiet(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmfuzzyWarning)
        return fn(*args, **kwargs)


def test_plant_saturates_at_the_effort_limit(ur5):
    command = np.array([400.0, -300.0, 10.0, 50.0, -5.0, 0.0])
    res = _quiet(simulate, ur5, OpenLoop(command), 0.05, np.zeros(6))
    assert res.limits.saturating
    applied = np.clip(command, -ur5.effort_limit, ur5.effort_limit)
    np.testing.assert_array_equal(res.tau, np.broadcast_to(applied, res.tau.shape))
    np.testing.assert_array_equal(res.tau_command, np.broadcast_to(command, res.tau.shape))
    # The same as commanding the clipped torque to an unsaturated plant, bit for bit.
    ref = _quiet(simulate, ur5, OpenLoop(applied), 0.05, np.zeros(6), saturate=False)
    np.testing.assert_array_equal(res.q, ref.q)
    report = limit_report(res)
    np.testing.assert_array_equal(report["saturation_fraction"], [1, 1, 0, 1, 0, 0])
    np.testing.assert_array_equal(report["peak_tau"], np.abs(applied))
    np.testing.assert_array_equal(report["peak_tau_command"], np.abs(command))
    np.testing.assert_array_equal(report["effort_limit"], ur5.effort_limit)


def test_saturation_can_be_switched_off(ur5):
    command = np.full(6, 400.0)
    res = _quiet(simulate, ur5, OpenLoop(command), 0.02, np.zeros(6), saturate=False)
    assert not res.limits.saturating and "tau_command" not in res.signals
    np.testing.assert_array_equal(res.tau[-1], command)
    with pytest.raises(InputError, match="saturate must be"):
        simulate(ur5, OpenLoop(command), 0.02, np.zeros(6), saturate="yes")


def test_thesis_arm_runs_unsaturated_by_default_and_reports_its_peaks(robot):
    res = run_scenario("smc", "disturbance-1", robot)
    assert not res.limits.saturating and res.limits.placeholder
    peak = limit_report(res)["peak_tau_command"]
    # SMC's 5750 N m switching on top of tau_eq exceeds the 10000 N m placeholder.
    assert peak.max() > 10000.0
    clipped = run_scenario("smc", "disturbance-1", robot, saturate=True)
    assert clipped.limits.saturating and np.abs(clipped.tau).max() <= 10000.0


def test_leaving_a_limit_warns_once_naming_the_joints(ur5):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = simulate(ur5, OpenLoop(np.zeros(6)), 0.5, np.zeros(6))  # falls freely
    ours = [w for w in caught if issubclass(w.category, ArmfuzzyWarning)]
    assert len(ours) == 1
    message = str(ours[0].message)
    report = limit_report(res)
    for j, name in enumerate(ur5.joint_names):
        assert (name in message) == bool(
            report["velocity_violation"][j] > 0 or report["position_violation"][j] > 0
        )


def test_limit_fractions_recomputed_independently(ur5):
    res = _quiet(simulate, ur5, OpenLoop(np.zeros(6)), 0.5, np.zeros(6))
    report = limit_report(res)
    for j in range(6):
        outside = [not (ur5.position_lower[j] <= qk <= ur5.position_upper[j]) for qk in res.q[:, j]]
        fast = [abs(vk) > ur5.velocity_limit[j] for vk in res.v[:, j]]
        assert report["position_violation"][j] == pytest.approx(sum(outside) / len(outside))
        assert report["velocity_violation"][j] == pytest.approx(sum(fast) / len(fast))


def test_indices_carry_the_limit_report(robot):
    indices = compute_indices(run_scenario("afsmc", "high-speed", robot))
    for key in ("peak_tau", "effort_limit", "position_violation", "velocity_violation"):
        assert len(indices[key]) == 3
    assert indices["effort_limit"] == [10000.0] * 3


def test_thesis_arm_does_not_warn(robot):
    with warnings.catch_warnings():
        warnings.simplefilter("error", ArmfuzzyWarning)
        simulate(robot, OpenLoop(np.zeros(3)), 2.0, np.array([0.5, 0.7, 0.3]))  # spins past 2 pi


def test_payload_is_a_body_of_the_plant_only(ur5):
    q0 = np.array([0.0, -1.0, 1.0, 0.0, 0.5, 0.0])
    tool = Payload(ur5.tool_frame, 2.0, (0.0, 0.0, 0.05))
    res = _quiet(simulate, ur5, OpenLoop(np.zeros(6)), 0.1, q0, payload=tool)
    heavy = ur5.with_point_mass(ur5.tool_frame, 2.0, (0.0, 0.0, 0.05))
    ref = _quiet(simulate, heavy, OpenLoop(np.zeros(6)), 0.1, q0)
    np.testing.assert_array_equal(res.q, ref.q)
    bare = _quiet(simulate, ur5, OpenLoop(np.zeros(6)), 0.1, q0)
    assert np.abs(res.q - bare.q).max() > 1e-4  # the 2 kg changes the motion
    assert ur5.payloads == []  # the caller's model is untouched
    assert "2 kg at tool0" in res.meta["payload"]


def test_payload_window(ur5):
    q0 = np.array([0.0, -1.0, 1.0, 0.0, 0.5, 0.0])
    late = Payload(ur5.tool_frame, 5.0, start=0.05)
    res = _quiet(simulate, ur5, OpenLoop(np.zeros(6)), 0.1, q0, payload=late)
    bare = _quiet(simulate, ur5, OpenLoop(np.zeros(6)), 0.1, q0)
    k = 50  # the tick at which the payload is picked up
    np.testing.assert_array_equal(res.q[: k + 1], bare.q[: k + 1])
    assert np.abs(res.q[-1] - bare.q[-1]).max() > 1e-5


def test_payload_batch_equals_single(ur5, rng):
    q0 = rng.uniform(-0.5, 0.5, (3, 6))
    tool = Payload(ur5.tool_frame, 2.0)
    batch = _quiet(simulate, ur5, OpenLoop(np.zeros(6)), 0.05, q0, payload=tool)
    for i in range(3):
        single = _quiet(simulate, ur5, OpenLoop(np.zeros(6)), 0.05, q0[i], payload=tool)
        np.testing.assert_allclose(batch.q[:, i], single.q, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"frame": "no_such_frame", "mass": 1.0}, "no_such_frame"),
        ({"frame": "tool0", "mass": -1.0}, "payload mass must be finite and >= 0"),
        ({"frame": "tool0", "mass": np.nan}, "payload mass"),
        ({"frame": "tool0", "mass": "heavy"}, "payload mass must be a real number"),
        ({"frame": "tool0", "mass": 1.0, "offset": (0, 0)}, "payload offset"),
        ({"frame": "tool0", "mass": 1.0, "start": 2.0, "stop": 1.0}, "payload window"),
    ],
)
def test_bad_payload(ur5, kwargs, match):
    with pytest.raises(InputError, match=match):
        simulate(ur5, OpenLoop(np.zeros(6)), 0.02, np.zeros(6), payload=Payload(**kwargs))


def test_payload_must_be_a_payload(ur5):
    with pytest.raises(InputError, match="payload must be an armfuzzy.Payload"):
        simulate(ur5, OpenLoop(np.zeros(6)), 0.02, np.zeros(6), payload=2.0)
