"""Scenarios for any arm: the thesis's on the thesis arm, sized from the limits elsewhere."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import armfuzzy as af
from armfuzzy import InputError, robots, scenarios
from armfuzzy.control.trajectories import MinimumJerkReference
from armfuzzy.robot.payload import Payload
from armfuzzy.studies.scenarios import (
    DISTURBANCE_1_PEAK,
    SCENARIOS,
    THESIS_SCENARIOS,
    Scenario,
    _thesis_limits,
    disturbance_1,
    get_scenario,
    home_configuration,
    scenarios_for,
    thesis_scenarios,
    with_tool_payload,
)

OTHER_ARMS = ("ur5", "panda")


@pytest.fixture(scope="module")
def arms():
    return {name: robots.load(name) for name in (*OTHER_ARMS, "thesis", "double_pendulum")}


def _dense(sc: Scenario, samples: int = 20001):
    t = np.linspace(0.0, sc.duration, samples)
    return (t, *sc.reference.sample(t))


# ------------------------------------------------------------------ names
def test_scenario_names():
    assert THESIS_SCENARIOS == (
        "high-speed",
        "pick-and-place",
        "disturbance-1",
        "disturbance-2",
        "payload",
    )
    assert SCENARIOS == (*THESIS_SCENARIOS, "rest-to-rest", "realistic")
    assert tuple(thesis_scenarios(3)) == THESIS_SCENARIOS


def test_unknown_scenario_lists_the_valid_ones(arms):
    valid = (
        "high-speed, pick-and-place, disturbance-1, disturbance-2, payload, rest-to-rest, realistic"
    )
    for where in (3, arms["ur5"]):
        with pytest.raises(InputError, match=f"unknown scenario 'moon'; valid: {valid}$"):
            get_scenario("moon", where)


def test_robot_argument_is_checked():
    with pytest.raises(InputError, match="n_joints must be an integer >= 1, got 0"):
        get_scenario("high-speed", 0)
    with pytest.raises(InputError, match="scenarios need a RobotModel or a number of joints"):
        get_scenario("high-speed", "ur5")
    with pytest.raises(InputError, match="scenarios need a RobotModel or a number of joints"):
        scenarios_for(True)


# ------------------------------------------------------------------ the thesis arm
def _thesis_formulas(t: float):
    """Thesis §5.2–5.5, written out again here."""
    hs = (1 - math.cos(math.pi * t), math.pi * math.sin(math.pi * t))
    z = 10 * math.cos(0.25 * t)
    pp = 1 + math.tanh(z)
    d1 = (
        20
        + 20 * math.sin(20 * (t - 1))
        + 30 * math.sin(10 * (t - 0.5))
        + 20 * (t >= 0.5)
        + 20 * (t >= 1)
    )
    d2 = 30.0 if 2 <= t < 4 else 0.0
    mass = 1.5 if 2 <= t < 4 else 1.0
    return hs, pp, d1, d2, mass


@pytest.mark.parametrize("where", ["int", "robot"])
def test_thesis_arm_scenarios_are_the_thesis_formulas(arms, where):
    arm = 3 if where == "int" else arms["thesis"]
    sc = scenarios_for(arm)
    assert tuple(sc) == SCENARIOS
    for name in THESIS_SCENARIOS:
        assert sc[name].q0 is None and sc[name].v0 is None  # q(0) = 0, at rest
        assert sc[name].payload is None
        assert sc[name].duration == (12.0 if name == "pick-and-place" else 6.0)
        q0, v0 = sc[name].initial_state(3)
        assert not q0.any() and not v0.any()
    assert sc["high-speed"].disturbance is None and sc["high-speed"].mass_scale is None
    for t in np.linspace(0, 12, 241):
        (hs_q, hs_v), pp, d1, d2, mass = _thesis_formulas(t)
        for name in ("high-speed", "disturbance-1", "disturbance-2", "payload"):
            q, v, _ = sc[name].reference(t)
            np.testing.assert_allclose(q, [hs_q] * 3, atol=1e-12)
            np.testing.assert_allclose(v, [hs_v] * 3, atol=1e-12)
        np.testing.assert_allclose(sc["pick-and-place"].reference(t)[0], [pp] * 3, atol=1e-12)
        assert sc["disturbance-1"].disturbance(t) == pytest.approx(d1, abs=1e-12)
        assert sc["disturbance-2"].disturbance(t) == d2
        assert sc["payload"].mass_scale(t) == mass


def test_thesis_arm_scenarios_are_the_same_objects_as_before(arms):
    # get_scenario(name, 3) is thesis_scenarios(3)[name] itself; the URDF arm must match it.
    before = thesis_scenarios(3)
    for name in THESIS_SCENARIOS:
        assert get_scenario(name, arms["thesis"]) == before[name]  # same callables and values
    assert get_scenario("high-speed", 7).reference.n_joints == 7


def test_thesis_limits_for_an_int_are_the_thesis_urdfs(arms):
    urdf, lim = arms["thesis"], _thesis_limits(3)
    np.testing.assert_array_equal(lim.position_lower, urdf.position_lower)
    np.testing.assert_array_equal(lim.position_upper, urdf.position_upper)
    np.testing.assert_array_equal(lim.velocity_limit, urdf.velocity_limit)
    assert lim.joint_names == list(urdf.joint_names)
    a, b = get_scenario("rest-to-rest", 3), get_scenario("rest-to-rest", urdf)
    np.testing.assert_array_equal(a.reference.waypoints, b.reference.waypoints)
    np.testing.assert_array_equal(a.reference.durations, b.reference.durations)


def test_thesis_arm_rest_to_rest(arms):
    sc = get_scenario("rest-to-rest", arms["thesis"])
    np.testing.assert_array_equal(sc.reference.waypoints, [[0] * 3, [1] * 3, [-1] * 3, [0] * 3])
    np.testing.assert_allclose(sc.reference.durations, [1.0, 1.0, 1.0])  # 100 rad/s: minimum
    assert sc.duration == pytest.approx(4.0)


# ------------------------------------------------------------------ other arms
def _margins(arm):
    lo, hi = arm.position_lower, arm.position_upper
    span = hi - lo
    return lo + 0.1 * span, hi - 0.1 * span


def test_panda_home_is_inside_its_limits_where_zero_is_not(arms):
    panda = arms["panda"]
    assert not (panda.position_lower[3] <= 0.0 <= panda.position_upper[3])
    home = home_configuration(panda)
    np.testing.assert_allclose(home, 0.5 * (panda.position_lower + panda.position_upper))
    assert home[3] == pytest.approx(-1.5708, abs=1e-4)
    np.testing.assert_array_equal(home_configuration(arms["ur5"]), np.zeros(6))


@pytest.mark.parametrize("arm_name", OTHER_ARMS)
@pytest.mark.parametrize("name", SCENARIOS)
def test_sized_scenarios_stay_inside_the_limits(arms, arm_name, name):
    arm = arms[arm_name]
    sc = get_scenario(name, arm)
    lo, hi = _margins(arm)
    t, q, v, a = _dense(sc)
    assert q.shape == (t.size, arm.n)
    tol = 1e-9
    assert np.all(q >= lo - tol) and np.all(q <= hi + tol), (q.min(0), q.max(0), lo, hi)
    assert np.all(np.abs(v) <= 0.5 * arm.velocity_limit * (1 + 1e-9))
    assert np.abs(v).max(0).max() / arm.velocity_limit.max() > 0.3  # not uselessly slow
    q0, v0 = sc.initial_state(arm.n)
    assert np.all(q0 >= lo - tol) and np.all(q0 <= hi + tol)
    assert not v0.any()
    assert sc.duration >= (12.0 if name == "pick-and-place" else 4.0)
    # A whole number of 1 ms control periods (and of 0.1 s).
    assert abs(sc.duration * 10 - round(sc.duration * 10)) < 1e-9


@pytest.mark.parametrize("arm_name", OTHER_ARMS)
def test_tracking_scenarios_start_at_rest_on_their_reference(arms, arm_name):
    arm = arms[arm_name]
    home = home_configuration(arm)
    for name in ("high-speed", "disturbance-1", "disturbance-2", "payload", "rest-to-rest"):
        sc = get_scenario(name, arm)
        qd, vd, _ = sc.reference(0.0)
        np.testing.assert_allclose(sc.q0, qd, atol=1e-12)
        np.testing.assert_allclose(vd, 0.0, atol=1e-12)
    # Pick-and-place keeps a reaching phase: it starts at rest a tenth of its swing off.
    pp = get_scenario("pick-and-place", arm)
    offset = pp.reference(0.0)[0] - pp.q0
    np.testing.assert_allclose(offset, 0.1 * pp.reference.amplitude)
    np.testing.assert_allclose(
        pp.reference(0.0)[0] - home, pp.reference.amplitude * math.tanh(10.0)
    )
    assert np.all(pp.q0 > arm.position_lower) and np.all(pp.q0 < arm.position_upper)


def test_ur5_and_panda_sizing_numbers(arms):
    """The numbers the module docstring's rules give (they run at the thesis's durations)."""
    ur5 = scenarios_for(arms["ur5"])
    np.testing.assert_allclose(
        ur5["high-speed"].reference.amplitude, 0.5 * arms["ur5"].velocity_limit / math.pi
    )
    np.testing.assert_allclose(ur5["pick-and-place"].reference.amplitude, [0.63] * 3 + [0.64] * 3)
    assert ur5["high-speed"].duration == 6.0 and ur5["pick-and-place"].duration == 12.0
    np.testing.assert_allclose(
        ur5["rest-to-rest"].reference.durations, np.array([1, 2, 1]) * 1.875 / (0.5 * 3.15)
    )
    panda = scenarios_for(arms["panda"])
    np.testing.assert_allclose(
        panda["high-speed"].reference.amplitude, 0.5 * arms["panda"].velocity_limit / math.pi
    )
    assert panda["high-speed"].duration == 6.0
    np.testing.assert_allclose(
        panda["rest-to-rest"].reference.durations, np.array([1, 2, 1]) * 1.875 / (0.5 * 2.175)
    )


def test_disturbance_1_peak_constant_is_the_thesis_waveforms_peak():
    t = np.linspace(0, 6, 600001)
    peak = max(abs(disturbance_1(x)) for x in t)
    assert peak == pytest.approx(DISTURBANCE_1_PEAK, abs=1e-6)
    assert peak <= DISTURBANCE_1_PEAK


def _usable_torque(arm, rating):
    """The documented usable torque: the rating, at most 2 min(0.35, 0.1 v_max) / 1 ms times the
    smallest effective inertia 1/(M^-1)_ii at home and home +- room."""
    home = home_configuration(arm)
    room = scenarios.swing_room(arm)
    inertia = np.min(
        [1.0 / np.diag(np.linalg.inv(arm.mass(q))) for q in (home, home + room, home - room)], 0
    )
    accel = 2.0 * np.minimum(0.35, 0.1 * arm.velocity_limit) / 1e-3
    return np.minimum(rating, accel * inertia)


@pytest.mark.parametrize("arm_name", OTHER_ARMS)
def test_disturbance_peaks_are_ten_percent_of_the_usable_torque(arms, arm_name):
    arm = arms[arm_name]
    usable = _usable_torque(arm, arm.effort_limit)
    # Never above the rating; the light last wrist is capped by its inertia.
    assert np.all(usable <= arm.effort_limit) and usable[-1] < arm.effort_limit[-1]
    d1 = get_scenario("disturbance-1", arm)
    t = np.linspace(0, d1.duration, 60001)
    tau = np.array([d1.disturbance(x) for x in t])
    np.testing.assert_allclose(np.abs(tau).max(0), 0.1 * usable, rtol=1e-6)
    # Its time shape is the thesis's, per joint.
    shape = np.array([disturbance_1(x) for x in t])
    np.testing.assert_allclose(tau, np.outer(shape, 0.1 * usable / DISTURBANCE_1_PEAK))
    d2 = get_scenario("disturbance-2", arm)
    T = d2.duration
    for x in np.linspace(0, T, 601):
        inside = T / 3 <= x < 2 * T / 3
        np.testing.assert_allclose(d2.disturbance(x), 0.1 * usable * inside)
    payload = get_scenario("payload", arm)
    assert [payload.mass_scale(x) for x in (0.0, T / 3, 2 * T / 3 - 1e-9, 2 * T / 3)] == [
        1.0,
        1.5,
        1.5,
        1.0,
    ]


def test_no_effort_limit_uses_the_documented_stand_in(arms):
    arm = arms["double_pendulum"]  # declares no limits at all
    assert not arm.has_effort_limits
    home = home_configuration(arm)
    np.testing.assert_array_equal(home, [0.0, 0.0])
    room = np.ones(2)  # unbounded: the thesis's 1 rad
    gravity = np.max([np.abs(arm.gravity(q)) for q in (home, home + room, home - room)], 0)
    rating = _usable_torque(arm, 2 * gravity + np.diag(arm.mass(home)) * 10.0)
    d2 = get_scenario("disturbance-2", arm)
    np.testing.assert_allclose(d2.disturbance(d2.duration / 2), 0.1 * rating)
    assert np.all(0.1 * rating > 0.01)
    t, q, _, _ = _dense(get_scenario("high-speed", arm))
    np.testing.assert_allclose(np.abs(q).max(0), 1.0, rtol=1e-6)  # no velocity limit either


def _fake_arm(vmax: float):
    return SimpleNamespace(
        n=2,
        joint_names=["a", "b"],
        position_lower=np.array([-1.0, 0.0]),
        position_upper=np.array([1.0, 4.0]),
        velocity_limit=np.array([vmax, 10.0]),
        effort_limit=np.array([50.0, 20.0]),
    )


def test_slow_joints_stretch_time_rather_than_shrink_below_a_quarter_radian():
    arm = _fake_arm(0.2)  # 0.5 * 0.2 / pi = 0.032 rad at the thesis's pace: too small
    sc = scenarios_for(arm)
    hs = sc["high-speed"]
    # 0.25 rad needs s = 0.25 / 0.0318 = 7.85: 47.12 s, rounded up to 47.2 s.
    stretch = math.ceil(10 * 6.0 * 0.25 / (0.5 * 0.2 / math.pi)) / 10 / 6.0
    assert hs.duration == pytest.approx(47.2)
    assert hs.reference.time_scale == pytest.approx(stretch)
    np.testing.assert_allclose(hs.reference.amplitude, [stretch * 0.5 * 0.2 / math.pi, 1.0])
    assert hs.reference.amplitude[0] == pytest.approx(0.25, abs=1e-3)
    t, q, v, _ = _dense(hs)
    np.testing.assert_allclose(np.abs(v).max(0)[0], 0.5 * 0.2, rtol=1e-6)
    assert np.all(np.abs(v).max(0) <= 0.5 * arm.velocity_limit * (1 + 1e-9))
    a0 = hs.reference.amplitude[0]
    np.testing.assert_allclose(q.min(0), [-a0, 1.0], atol=1e-9)
    np.testing.assert_allclose(q.max(0), [a0, 3.0], atol=1e-9)  # 10 % margin of [0, 4]
    assert sc["payload"].mass_scale(hs.duration / 2) == 1.5
    assert sc["payload"].mass_scale(hs.duration / 3 - 1e-9) == 1.0
    fast = scenarios_for(_fake_arm(100.0))["high-speed"]
    assert fast.duration == 6.0  # limits that allow the thesis's pace keep its duration
    np.testing.assert_allclose(fast.reference.amplitude, [0.8, 1.0])  # [-1, 1] less 10 %


def test_rest_to_rest_is_a_min_jerk_reference_that_ends_at_rest(arms):
    sc = get_scenario("rest-to-rest", arms["panda"])
    ref = sc.reference
    assert isinstance(ref, MinimumJerkReference)
    home = home_configuration(arms["panda"])
    np.testing.assert_array_equal(ref.waypoints[0], home)
    np.testing.assert_array_equal(ref.waypoints[-1], home)
    assert sc.duration == pytest.approx(math.ceil(10 * (ref.duration + 1.0)) / 10)
    assert sc.duration >= ref.duration + 1.0
    q, v, a = ref(sc.duration)
    np.testing.assert_array_equal(q, home)
    assert not v.any() and not a.any()


# ------------------------------------------------------------------ payload field
def test_scenario_payload_field_and_tool_helper(arms):
    ur5 = arms["ur5"]
    sc = get_scenario("disturbance-1", ur5)
    assert sc.payload is None
    loaded = with_tool_payload(sc, ur5, 2.0, stop=3.0)
    assert loaded.payload == Payload("tool0", 2.0, (0.0, 0.0, 0.0), 0.0, 3.0)
    assert loaded.name == sc.name and "payload 2 kg at tool0" in loaded.description
    assert loaded.disturbance is sc.disturbance
    same = sc.with_(payload=Payload(ur5.tool_frame, 2.0))
    assert same.payload.frame == "tool0" and same.payload.mass == 2.0
    with pytest.raises(
        InputError, match="scenario payload must be an armfuzzy.robot.payload.Payload"
    ):
        sc.with_(payload=2.0)


@pytest.mark.parametrize("arm_name", OTHER_ARMS)
def test_an_ideal_controller_has_effort_headroom(arms, arm_name):
    """Inverse dynamics along each sized reference (with the disturbance added and, in the
    payload window, masses x1.5) stays below 80 % of the effort limits: the scenarios leave
    room for feedback."""
    arm = arms[arm_name].copy()
    for name in SCENARIOS:
        sc = get_scenario(name, arm)
        t, q, v, a = _dense(sc, 601)
        tau = np.abs([arm.inverse_dynamics(*x) for x in zip(q, v, a, strict=True)])
        if sc.mass_scale is not None:
            arm.set_mass_scale(1.5)
            heavy = np.abs([arm.inverse_dynamics(*x) for x in zip(q, v, a, strict=True)])
            arm.set_mass_scale(1.0)
            tau = np.maximum(tau, heavy)
        if sc.disturbance is not None:
            tau = tau + np.abs([sc.disturbance(x) for x in t])
        assert np.all(tau.max(0) < 0.8 * arm.effort_limit), (name, tau.max(0) / arm.effort_limit)


# ------------------------------------------------------------------ the scenario registry
@pytest.fixture
def registered():
    """A user's scenario in the registry for one test (removed after)."""
    from armfuzzy.sim import waveforms as wf
    from armfuzzy.studies.scenarios import SCENARIO_REGISTRY, ScenarioSpec, register_scenario

    def build(robot):
        base = get_scenario("high-speed", robot)
        step = wf.waveform(wf.step(0.05 * np.asarray(robot.effort_limit, float).clip(max=100), 0.2))
        return base.with_(name="shove", duration=0.5, disturbance=step)

    spec = register_scenario(ScenarioSpec("shove", "a step shove at 0.2 s", build))
    yield spec
    SCENARIO_REGISTRY.pop("shove")


def test_a_registered_scenario_is_in_the_one_catalogue(registered, arms):
    from armfuzzy.studies import scenarios as S

    assert "shove" in S.SCENARIOS and S.SCENARIOS[: len(S.BUILTIN_SCENARIOS)] == S.BUILTIN_SCENARIOS
    for robot in (3, arms["thesis"], arms["ur5"]):
        sc = get_scenario("shove", robot)
        n = 3 if robot == 3 else robot.n
        assert sc.name == "shove" and sc.duration == 0.5 and sc.reference.n_joints == n
    assert set(S.scenarios_for(arms["ur5"])) == set(S.SCENARIOS)
    res = af.run_scenario("afsmc", "shove", arms["thesis"])
    assert res.t[-1] == pytest.approx(0.5) and np.abs(res.tau_d).max() > 0


def test_registering_a_scenario_refuses_what_cannot_work(registered, arms):
    from armfuzzy.studies.scenarios import ScenarioSpec, register_scenario

    with pytest.raises(af.InputError, match="already registered"):
        register_scenario(registered)
    with pytest.raises(af.InputError, match="built in"):
        register_scenario(ScenarioSpec("payload", "", registered.build))
    with pytest.raises(af.InputError, match="build"):
        register_scenario(ScenarioSpec("nothing", ""))
    with pytest.raises(af.InputError, match="campaign/"):
        register_scenario(ScenarioSpec("campaign/x", "", registered.build))
    bad = ScenarioSpec("bad", "", lambda robot: "not a scenario")
    with pytest.raises(af.InputError, match="'bad'.*must return a Scenario"):
        bad.scenario_for(arms["thesis"])
    wrong = ScenarioSpec("wrong", "", lambda robot: get_scenario("high-speed", 6))
    with pytest.raises(af.InputError, match="'wrong'.*6 joints, the robot 3"):
        wrong.scenario_for(arms["thesis"])
    with pytest.raises(af.InputError, match="'shove'.*not 4 joints"):
        get_scenario("shove", 4)
    with pytest.raises(af.InputError, match="unknown scenario|shove"):
        get_scenario("shov", arms["thesis"])
