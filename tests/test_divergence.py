"""Divergence is found at the tick it happens, for every batch member wherever it sits, and no
result carries NaN or inf for a member whose ``diverged`` flag is False."""

from __future__ import annotations

import numpy as np
import pytest

import armfuzzy
from armfuzzy import OpenLoop, RobotModel, SimulationDiverged, simulate
from armfuzzy.studies.experiment import run_scenario
from armfuzzy.studies.scenarios import get_scenario

B = 5
T_BAD = 0.05  # s: when the bad member goes bad
DURATION = 0.2


def _all_finite(res, member: int) -> bool:
    arrays = [res.q, res.v, res.tau, res.tau_d, *res.signals.values()]
    return all(np.all(np.isfinite(a[:, member])) for a in arrays)


def _healthy_reference(robot):
    return simulate(robot, OpenLoop(np.zeros(3)), DURATION, np.zeros(3))


def _controller_torque(bad: int, value: float):
    def torque(t, q, v):
        out = np.zeros_like(q)
        if t >= T_BAD - 1e-12:
            out[bad, 1] = value
        return out

    return dict(controller=OpenLoop(torque))


def _disturbance(bad: int, value: float):
    def dist(t):
        out = np.zeros((B, 3))
        if t >= T_BAD - 1e-12:
            out[bad, 2] = value
        return out

    return dict(controller=OpenLoop(np.zeros(3)), disturbance=dist)


def _dynamics(bad: int, value: float):
    # A member whose bodies weigh almost nothing (a denormal scale): ABA's articulated inertias
    # underflow and it returns a non-finite acceleration from a finite state and torque.
    def scale(t):
        out = np.ones((B, 3))
        if t >= T_BAD - 1e-12:
            out[bad] = 1e-320
        return out

    return dict(controller=OpenLoop(np.full(3, 1.0)), mass_scale=scale)


SOURCES = {"controller": _controller_torque, "disturbance": _disturbance, "dynamics": _dynamics}


@pytest.mark.parametrize("bad", [0, B // 2, B - 1], ids=["first", "middle", "last"])
@pytest.mark.parametrize("value", [np.nan, np.inf], ids=["nan", "inf"])
@pytest.mark.parametrize("source", list(SOURCES))
def test_freeze_flags_exactly_the_bad_member(robot, bad, value, source):
    setup = SOURCES[source](bad, value)
    controller = setup.pop("controller")
    res = simulate(robot, controller, DURATION, np.zeros((B, 3)), on_diverge="freeze", **setup)
    expected = np.zeros(B, dtype=bool)
    expected[bad] = True
    np.testing.assert_array_equal(res.diverged, expected)
    event = res.meta["divergence"][bad]
    assert event["cause"] == source
    assert event["time"] == pytest.approx(T_BAD, abs=1.5e-3)
    for i in range(B):
        assert _all_finite(res, i), f"member {i} has non-finite values"
    # The frozen member holds its last finite state with zero velocity.
    k = int(round(T_BAD / 1e-3))
    np.testing.assert_array_equal(
        res.q[k + 1 :, bad], np.broadcast_to(res.q[k, bad], res.q[k + 1 :, bad].shape)
    )
    assert np.all(res.v[k + 1 :, bad] == 0.0)
    if source != "dynamics":
        # The healthy members are untouched by their neighbour (the dynamics case changes the
        # other members' masses too, so it has no single-arm reference).
        ref = _healthy_reference(robot)
        for i in range(B):
            if i != bad:
                np.testing.assert_allclose(res.q[:, i], ref.q, rtol=0, atol=1e-12)


@pytest.mark.parametrize("bad", [0, B // 2, B - 1], ids=["first", "middle", "last"])
@pytest.mark.parametrize("value", [np.nan, np.inf], ids=["nan", "inf"])
@pytest.mark.parametrize("source", list(SOURCES))
def test_raise_names_member_time_state_and_cause(robot, bad, value, source):
    setup = SOURCES[source](bad, value)
    controller = setup.pop("controller")
    with pytest.raises(SimulationDiverged) as info:
        simulate(robot, controller, DURATION, np.zeros((B, 3)), **setup)
    err = info.value
    assert err.members.tolist() == [bad]
    assert err.causes == [source]
    assert err.time == pytest.approx(T_BAD, abs=1.5e-3)
    assert np.all(np.isfinite(err.q)) and np.all(np.isfinite(err.v))
    assert f"batch members [{bad}]" in str(err) and f"member {bad}" in str(err)


def test_single_run_reports_a_finite_last_state(robot):
    with pytest.raises(SimulationDiverged, match="the controller returned a non-finite") as info:
        simulate(robot, _controller_torque(0, np.nan)["controller"], DURATION, np.zeros(3))
    assert info.value.q.shape == (3,) and np.all(np.isfinite(info.value.q))
    assert np.all(np.isfinite(info.value.v))


def test_nan_in_velocity_alone_is_caught(robot):
    """The old peak test took max(|q|, |v|), which drops a NaN in v."""

    def torque(t, q, v):
        out = np.zeros_like(q)
        if t >= T_BAD - 1e-12:
            out[0, 0] = np.nan  # a NaN torque gives a NaN acceleration: v first, q later
        return out

    res = simulate(robot, OpenLoop(torque), DURATION, np.zeros((3, 3)), on_diverge="freeze")
    np.testing.assert_array_equal(res.diverged, [True, False, False])


def test_runaway_is_cause_bound(robot):
    with pytest.raises(SimulationDiverged, match="left the divergence bound") as info:
        simulate(robot, OpenLoop(np.array([1e7, 0, 0])), 1.0, np.zeros(3), velocity_bound=1e3)
    assert info.value.causes == ["bound"] and "velocity_bound" in info.value.detail
    assert 0 < info.value.time < 1.0


def test_last_tick_torque_is_checked(robot):
    def torque(t, q, v):
        out = np.zeros_like(q)
        if t >= DURATION - 1e-9:
            out[:] = np.nan
        return out

    with pytest.raises(SimulationDiverged, match="controller"):
        simulate(robot, OpenLoop(torque), DURATION, np.zeros(3))


def test_non_finite_signal_with_finite_torque_is_flagged(robot):
    """A controller that records NaN while its torque stays finite is caught by the final scan."""

    class Odd:
        name = "odd"

        def initial_state(self, t0, q0, v0):
            return {}

        def step(self, t, q, v, state):
            sig = np.zeros_like(q)
            if t > 0.1:
                sig[-1 if q.shape[0] == 1 else 1] = np.nan
            return np.zeros_like(q), state, {"x": sig}

    res = simulate(robot, Odd(), DURATION, np.zeros((3, 3)), on_diverge="freeze")
    np.testing.assert_array_equal(res.diverged, [False, True, False])
    assert res.meta["divergence"][1]["cause"] == "signal"
    assert np.all(np.isfinite(res.signals["x"]))
    with pytest.raises(SimulationDiverged, match="'x'"):
        simulate(robot, Odd(), DURATION, np.zeros(3))


@pytest.mark.parametrize("bad", [0, 1, 2], ids=["first", "middle", "last"])
def test_fsmc_batch_with_infinite_disturbance_on_one_member(robot, bad):
    """Used to die with a misleading fuzzy-input error, or return NaN with diverged all False."""
    sc = get_scenario("disturbance-1")
    base = sc.disturbance

    def dist(t):
        out = np.full((3, 3), base(t))
        if t >= 0.5:
            out[bad] = np.inf
        return out

    from armfuzzy.control.controllers import make_controller

    ctrl = make_controller("fsmc", robot, sc.reference)
    res = simulate(robot, ctrl, 1.0, np.zeros((3, 3)), disturbance=dist, on_diverge="freeze")
    expected = np.zeros(3, dtype=bool)
    expected[bad] = True
    np.testing.assert_array_equal(res.diverged, expected)
    single = run_scenario("fsmc", sc.with_(duration=1.0), robot)
    for i in range(3):
        assert _all_finite(res, i)
        if i != bad:
            np.testing.assert_allclose(res.q[:, i], single.q, rtol=0, atol=1e-12)


@pytest.mark.parametrize("loop", ["reference", "compiled", "realism"])
def test_cause_is_read_at_the_substep_that_left_the_bound(loop, monkeypatch):
    """Every substep runs on after a member leaves the bound; its cause is still the bound it
    left, with the value it had there -- not 'dynamics' from the NaN the later substeps made."""
    from armfuzzy.control.controllers import SMC
    from armfuzzy.control.trajectories import high_speed
    from armfuzzy.sim import compiled as _compiled_loop

    robot = RobotModel()
    kwargs: dict = dict(substeps=10, velocity_bound=100.0)
    if loop == "compiled":
        ctrl = SMC(robot, high_speed(), k=1e13)
    else:
        monkeypatch.setattr(_compiled_loop, "ENABLED", False)

        def torque(t, q, v):
            return np.where(np.arange(3) == 1, 1e12 if t >= 0.05 - 1e-12 else 0.0, 0.0)

        ctrl = OpenLoop(torque)
        if loop == "realism":
            kwargs["realism"] = armfuzzy.Realism(friction=armfuzzy.JointFriction(viscous=1.0))
    with pytest.raises(SimulationDiverged) as info:
        simulate(robot, ctrl, 0.2, np.zeros(3), **kwargs)
    assert info.value.causes == ["bound"]
    assert "> velocity_bound = 100" in str(info.value)


@pytest.mark.parametrize("bad", [0, 2, 4])
def test_indices_of_a_frozen_member_are_flagged_not_plausible(robot, bad):
    """compute_indices marks the frozen member (first, middle, last) and gives it no finite
    value; the healthy members keep the values the index functions give them."""
    from armfuzzy.control.controllers import make_controller
    from armfuzzy.sim import metrics
    from armfuzzy.sim.metrics import compute_indices

    sc = get_scenario("disturbance-1")

    def dist(t):
        out = np.full((B, 3), sc.disturbance(t))
        if t >= T_BAD:
            out[bad, 1] = 1e7  # runs away: frozen at the bound, its samples finite before
        return out

    ctrl = make_controller("smc", robot, sc.reference)
    res = simulate(
        robot,
        ctrl,
        DURATION,
        np.zeros((B, 3)),
        disturbance=dist,
        velocity_bound=1e3,
        on_diverge="freeze",
    )
    assert res.diverged.tolist() == [k == bad for k in range(B)]
    assert np.isfinite(metrics.itae(res)[bad])  # what a plain index says about the frozen samples
    out = compute_indices(res)
    assert out["diverged"] == [k == bad for k in range(B)]
    for name in (*metrics.INDICES, "itae_per_joint", "peak_tau", "saturation_fraction"):
        values = np.asarray(out[name], dtype=float)
        assert np.all(np.isnan(values[bad])), name
        healthy = np.delete(values, bad, axis=0)
        assert not np.any(np.isnan(healthy)), name
    np.testing.assert_array_equal(
        np.delete(np.asarray(out["itae"]), bad), np.delete(metrics.itae(res), bad)
    )


def test_indices_of_a_single_run_carry_its_flag(robot):
    from armfuzzy.sim.metrics import compute_indices
    from armfuzzy.studies.experiment import run_scenario

    out = compute_indices(run_scenario("smc", get_scenario("payload").with_(duration=0.1), robot))
    assert out["diverged"] is False and isinstance(out["itae"], float)
