"""The compiled tick (armfuzzy.sim.compiled) against the reference loop it stands in for:
bit-identical results on every law, arm and option it takes; the reference loop (and its
diagnostics) for everything else; reference blocks exactly the reference's own values."""

from __future__ import annotations

import math
import pickle
import re

import numpy as np
import pytest

import armfuzzy as af
from armfuzzy import robots
from armfuzzy.control import trajectories
from armfuzzy.control.controllers import AFSMC, FSMC, PID, make_controller
from armfuzzy.control.trajectories import (
    FunctionReference,
    MinimumJerkReference,
    SampledReference,
    ShapedProfile,
    high_speed,
    pick_and_place,
)
from armfuzzy.core.errors import SimulationDiverged
from armfuzzy.sim import compiled as _compiled_loop
from armfuzzy.sim import memory as _memory
from armfuzzy.studies.scenarios import SCENARIOS, get_scenario


@pytest.fixture(scope="module")
def arms():
    return {name: robots.load(name) for name in ("thesis", "ur5", "panda")}


@pytest.fixture
def compiled_runs(monkeypatch):
    """A list that gets one entry per compiled attempt: True if it produced the result."""
    calls: list[bool | str] = []
    real = _compiled_loop.run

    def spy(*args, **kwargs):
        try:
            done = real(*args, **kwargs)
        except Exception:
            calls.append("raised")
            raise
        calls.append(done)
        return done

    monkeypatch.setattr(_compiled_loop, "run", spy)
    return calls


def _both(monkeypatch, make, robot, duration, q0, v0=None, **kwargs):
    """The same run through the compiled loop and the reference loop (a fresh controller each)."""
    out = []
    for enabled in (True, False):
        monkeypatch.setattr(_compiled_loop, "ENABLED", enabled)
        out.append(af.simulate(robot, make(), duration, q0, v0, **kwargs))
    monkeypatch.setattr(_compiled_loop, "ENABLED", True)
    return out


def _assert_identical(a, b):
    for name in ("t", "q", "v", "tau", "tau_d", "diverged"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.signals.keys() == b.signals.keys()
    for name in a.signals:
        assert np.array_equal(a.signals[name], b.signals[name]), name
        assert a.signals[name].shape == b.signals[name].shape
    assert a.meta == b.meta


CASES = [
    ("thesis", "smc", "high-speed", {}),
    ("thesis", "smc", "high-speed", {"boundary_layer": [0.1, 0.0, 0.2]}),
    ("thesis", "fsmc", "pick-and-place", {"sdot_filter": 0.01}),
    ("thesis", "fsmc", "high-speed", {"scale_s": [5.0, 4.0, 3.0]}),
    ("thesis", "afsmc", "high-speed", {}),
    ("thesis", "afsmc", "pick-and-place", {"kf_min": [4000.0, 3000.0, 2000.0]}),
    ("thesis", "ctc", "high-speed", {}),
    ("thesis", "pid", "high-speed", {}),
    ("ur5", "afsmc", "high-speed", {}),  # saturating: tau_command recorded
    ("ur5", "smc", "high-speed", {}),
    ("panda", "ctc", "high-speed", {}),
    ("panda", "fsmc", "pick-and-place", {}),
]


@pytest.mark.parametrize(("arm", "name", "scenario", "gains"), CASES)
def test_one_arm_is_bit_identical_to_the_reference_loop(
    monkeypatch, compiled_runs, arms, arm, name, scenario, gains
):
    robot = arms[arm]
    sc = get_scenario(scenario, robot)
    q0, v0 = sc.initial_state(robot.n)
    fast, ref = _both(
        monkeypatch, lambda: make_controller(name, robot, sc.reference, gains), robot, 0.6, q0, v0
    )
    assert compiled_runs == [True]  # the compiled loop gave the first result, once
    _assert_identical(fast, ref)
    if arm != "thesis":
        assert "tau_command" in fast.signals and fast.limits.saturating


@pytest.mark.parametrize("name", ["smc", "afsmc", "ctc", "pid", "afsmc-range"])
def test_batch_with_gains_per_arm_is_bit_identical(monkeypatch, compiled_runs, arms, name):
    robot = arms["thesis"]
    B = 5
    kp = np.linspace(5.0, 15.0, B * 3).reshape(B, 3)
    gains = {"kp": kp} if name != "pid" else {"kp": 100 * kp, "ki": 10.0, "kd": 20.0}
    if name == "afsmc-range":  # a K_f range per arm: the supervisor mapped per arm and joint
        name, gains = "afsmc", {"kf_min": 300.0 * kp, "kf_max": 800.0 * kp}
    sc = get_scenario("high-speed")
    q0 = np.linspace(-0.2, 0.2, B * 3).reshape(B, 3)
    fast, ref = _both(
        monkeypatch, lambda: make_controller(name, robot, sc.reference, gains), robot, 0.4, q0
    )
    assert compiled_runs == [True]
    _assert_identical(fast, ref)
    assert fast.q.shape == (401, B, 3)


@pytest.mark.parametrize(
    "options",
    [
        {"substeps": 3},
        {"record_every": 7},
        {"record": ("e", "K_f", "state.int_e")},
        {"record": ()},
        {"saturate": True},
        {"dt": 2e-3},
    ],
)
def test_run_options_are_bit_identical(monkeypatch, compiled_runs, arms, options):
    robot = arms["thesis"]
    sc = get_scenario("high-speed")
    dt = options.get("dt", 1e-3)
    fast, ref = _both(
        monkeypatch, lambda: AFSMC(robot, sc.reference, dt=dt), robot, 0.5, np.zeros(3), **options
    )
    assert compiled_runs == [True]
    _assert_identical(fast, ref)


def test_long_run_crosses_reference_blocks(monkeypatch, compiled_runs, arms):
    robot = arms["thesis"]
    ticks = 3 * _compiled_loop.REFERENCE_BLOCK + 17
    fast, ref = _both(
        monkeypatch,
        lambda: make_controller("fsmc", robot, pick_and_place()),
        robot,
        ticks * 1e-3,
        np.zeros(3),
    )
    assert compiled_runs == [True]
    _assert_identical(fast, ref)


def test_user_references_take_the_compiled_loop_through_calls(monkeypatch, compiled_runs, arms):
    robot = arms["thesis"]
    ref = MinimumJerkReference(np.array([[0.0, 0.0, 0.0], [0.5, -0.3, 0.2]]), np.array([0.3]))
    fast, slow = _both(monkeypatch, lambda: AFSMC(robot, ref), robot, 0.5, np.zeros(3))
    assert compiled_runs == [True]
    _assert_identical(fast, slow)

    def wave(t):
        return math.sin(t), math.cos(t), -math.sin(t)  # scalars: the same on every joint

    pid = lambda: PID(robot, wave, kp=200, ki=5, kd=30)  # noqa: E731
    fast, slow = _both(monkeypatch, pid, robot, 0.3, np.zeros(3))
    _assert_identical(fast, slow)


# ------------------------------------------------ scenarios: disturbances, schedules, payloads
LAWS = ("smc", "fsmc", "afsmc", "asmc", "pid", "ctc")


@pytest.mark.parametrize("realism", ["off", "on"])
@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
@pytest.mark.parametrize("name", LAWS)
@pytest.mark.parametrize("batch", [None, 3])
def test_every_builtin_scenario_and_law_is_bit_identical(
    monkeypatch, compiled_runs, arms, scenario, name, batch, realism
):
    """The thesis's own runs (Table 5.2's Disturbance I, PSO's objective, the payload scenario)
    take the compiled loop: waveform disturbances and mass windows are data its kernels
    evaluate at every RK4 stage time; with realism on (the realistic scenario's effects, sized
    for the arm: friction, current loop, quantisation, encoder, noise, estimator, delay), the
    compiled law and sample around realism's actuators and plant tick, against realism's loop."""
    robot = arms["thesis"]
    sc = get_scenario(scenario, robot)
    effects = get_scenario("realistic", robot).realism if realism == "on" else sc.realism
    if scenario == "realistic" and realism == "off":
        effects = None
    q0, v0 = sc.initial_state(robot.n)
    if batch:
        q0 = q0 + np.linspace(-0.05, 0.05, batch)[:, None]
        if effects is not None:
            effects = effects.with_(seed=[1, 2, 3])
    # Windows at 2-4 s: run past their start (and the disturbance steps at 0.5 and 1 s).
    duration = 2.1 if scenario in ("disturbance-2", "payload") else 1.1
    fast, ref = _both(
        monkeypatch,
        lambda: make_controller(name, robot, sc.reference),
        robot,
        duration,
        q0,
        v0,
        disturbance=sc.disturbance,
        mass_scale=sc.mass_scale,
        payload=sc.payload,
        realism=effects,
    )
    assert compiled_runs == [True]
    _assert_identical(fast, ref)
    if sc.disturbance is not None:
        assert np.abs(fast.tau_d).max() > 0


@pytest.mark.parametrize("arm", ["ur5", "panda"])
@pytest.mark.parametrize("scenario", ["disturbance-1", "disturbance-2", "payload"])
def test_sized_scenarios_on_other_arms_are_bit_identical(
    monkeypatch, compiled_runs, arms, arm, scenario
):
    """Per-joint scaled waveforms and windows of the sized scenarios, saturating arms."""
    robot = arms[arm]
    sc = get_scenario(scenario, robot)
    q0, v0 = sc.initial_state(robot.n)
    start = 0.0 if sc.mass_scale is None and scenario != "disturbance-2" else sc.duration / 3
    fast, ref = _both(
        monkeypatch,
        lambda: make_controller("afsmc", robot, sc.reference),
        robot,
        round(start + 0.3, 3),
        q0,
        v0,
        disturbance=sc.disturbance,
        mass_scale=sc.mass_scale,
        substeps=2,
    )
    assert compiled_runs == [True]
    _assert_identical(fast, ref)


@pytest.mark.parametrize("substeps", [1, 3])
def test_waveforms_per_member_payload_and_frozen_arms(monkeypatch, compiled_runs, arms, substeps):
    """A disturbance scaled per batch member (the sweeps' disturbance_scale), a tool payload in
    a window and a mass window together, with a member that diverges and is frozen."""
    from armfuzzy.sim import waveforms as wf

    robot = arms["thesis"]
    sc = get_scenario("disturbance-1")
    dist = sc.disturbance.per_member(np.array([0.5, 400.0, 1.0, 2.0]), 3)
    mass = wf.waveform(wf.window(1.3, 1.0, 0.2, 0.6))
    payload = af.Payload(robot.tool_frame, 5.0, start=0.3, stop=0.7)
    q0 = np.zeros((4, 3))
    fast, ref = _both(
        monkeypatch,
        lambda: make_controller("fsmc", robot, sc.reference),
        robot,
        0.8,
        q0,
        disturbance=dist,
        mass_scale=mass,
        payload=payload,
        substeps=substeps,
        velocity_bound=6.0,  # the 400x member runs away (the others peak at 3.2 rad/s)
        on_diverge="freeze",
    )
    assert compiled_runs == [True]
    _assert_identical(fast, ref)
    assert fast.diverged.tolist() == [False, True, False, False]


def test_waveform_calls_equal_the_compiled_evaluation():
    """Every term kind, scalar and per joint, joint and member scales: the kernel's values are
    the Python definition's, bit for bit, over 20,000 times (and on the thesis's own
    Disturbance I written out as the thesis prints it)."""
    from armfuzzy.control import workspace as ws
    from armfuzzy.sim import _tick_kernel as tk
    from armfuzzy.sim import waveforms as wf
    from armfuzzy.studies.scenarios import disturbance_1

    n = 3
    shapes = [
        disturbance_1,
        disturbance_1.scaled([0.1, 2.0, -3.0]),
        disturbance_1.per_member(2.5),
        disturbance_1.scaled([1.0, 2.0, 3.0]).per_member(np.array([0.5, -1.0]), n),
        wf.waveform(wf.window([1.0, -2.0, 3.0], [0.0, -0.0, 0.5], 0.1, 0.7)),
        wf.waveform(wf.sine([1.0, 2.0, -3.0], 2.0 * math.pi * 2.0), wf.step(-1.5, 0.25)),
    ]
    times = np.linspace(0.0, 2.0, 20001)
    for shape in shapes:
        D = shape.packed(n)
        Dw = np.empty(len(shape.terms))
        B = np.size(shape.member_scale) if np.ndim(shape.member_scale) == 1 else 1
        W = np.zeros((ws.N_ROWS, B, n))
        for t in times.tolist():
            tk._disturb(D, Dw, t, W, ws.TAU_D, False)
            expected = np.broadcast_to(shape(t), (B, n))
            assert np.array_equal(W[ws.TAU_D], expected), (shape, t)

    def printed(t):
        return (
            20.0
            + 20.0 * math.sin(20.0 * (t - 1.0))
            + 30.0 * math.sin(10.0 * (t - 0.5))
            + (20.0 if t >= 0.5 else 0.0)
            + (20.0 if t >= 1.0 else 0.0)
        )

    assert all(disturbance_1(t) == printed(t) for t in times.tolist())


# ----------------------------------------------------------------- what takes the reference loop
def test_callable_disturbances_and_mass_schedules_take_the_reference_loop(compiled_runs, arms):
    """A Python callable may keep state of its own (a random draw per call): it is called by
    the reference loop, exactly once per stage time (a mass schedule once per tick)."""
    robot = arms["thesis"]
    sc = get_scenario("high-speed")
    ctrl = AFSMC(robot, sc.reference)
    af.simulate(robot, ctrl, 0.05, np.zeros(3), disturbance=lambda t: np.ones(3))
    af.simulate(robot, ctrl, 0.05, np.zeros(3), mass_scale=lambda t: 1.0)
    per_arm = np.array([[1.0] * 3, [1.1] * 3])
    af.simulate(robot, ctrl, 0.05, np.zeros((2, 3)), mass_scale=lambda t: per_arm)
    assert compiled_runs == []


@pytest.mark.parametrize("substeps", [1, 2])
@pytest.mark.parametrize("name", ["smc", "afsmc", "ctc"])
def test_per_arm_masses_are_bit_identical(monkeypatch, compiled_runs, arms, name, substeps):
    """(B, n) mass schedules as data (the sweeps' model errors and per-arm payload windows): one
    model per arm on both loops, the same bits; with a disturbance, a tool payload in a window and
    a member (first, middle, last) that runs away and is frozen."""
    from armfuzzy.sim import waveforms as wf

    robot = arms["thesis"]
    sc = get_scenario("disturbance-1")
    error = np.array([0.8, 1.0, 1.2, 0.9, 1.1])[:, None] * np.ones((1, 3))
    schedules = {
        "model error": wf.PiecewiseConstant([error]),
        "payload window": wf.PiecewiseConstant.window(
            error * [[2.0], [1.0], [5.0], [3.0], [1.5]], error, 0.1, 0.3
        ),
        "waveform": wf.waveform(wf.window(1.3, 1.0, 0.05, 0.2)).per_member(error[:, 0], 3),
    }
    payload = af.Payload(robot.tool_frame, 5.0, start=0.15, stop=0.25)
    for bad in (0, 2, 4):
        scale = np.ones(5)
        scale[bad] = 1e4
        dist = sc.disturbance.per_member(scale, 3)
        for what, schedule in schedules.items():
            compiled_runs.clear()
            fast, ref = _both(
                monkeypatch,
                lambda: make_controller(name, robot, sc.reference),
                robot,
                0.35,
                np.zeros((5, 3)),
                disturbance=dist,
                mass_scale=schedule,
                payload=payload,
                substeps=substeps,
                velocity_bound=8.0,
                on_diverge="freeze",
            )
            assert compiled_runs == [True], what
            _assert_identical(fast, ref)
            assert fast.diverged[bad] and fast.diverged.sum() == 1, (what, fast.diverged)


def test_per_arm_masses_on_one_arm(monkeypatch, compiled_runs, arms):
    """A (1, n) schedule: the one-arm tick on the arm's own model."""
    from armfuzzy.sim import waveforms as wf

    robot = arms["thesis"]
    sc = get_scenario("payload", robot)
    window = wf.PiecewiseConstant.window(np.full((1, 3), 1.7), np.full((1, 3), 1.0), 0.0105, 0.2)
    fast, ref = _both(
        monkeypatch,
        lambda: make_controller("fsmc", robot, sc.reference),
        robot,
        0.3,
        np.zeros((1, 3)),
        mass_scale=window,
    )
    assert compiled_runs == [True]
    _assert_identical(fast, ref)


def test_subclasses_with_their_own_law_take_the_reference_loop(compiled_runs, arms):
    robot = arms["thesis"]
    ref = get_scenario("high-speed").reference

    class Halved(FSMC):
        def switching(self, s, sdot, e, ed, state):
            tau, extra = super().switching(s, sdot, e, ed, state)
            return 0.5 * tau, extra

    class Logged(AFSMC):
        def step(self, t, q, v, state):
            return super().step(t, q, v, state)

    # An instance cannot replace its law: controllers are frozen.
    with pytest.raises(af.FrozenError, match="switching"):
        AFSMC(robot, ref).switching = lambda *a: (np.zeros((1, 3)), {"u_f": np.zeros((1, 3))})
    for ctrl in (Halved(robot, ref), Logged(robot, ref)):
        assert ctrl.tick_law() is None
        af.simulate(robot, ctrl, 0.05, np.zeros(3))
    assert compiled_runs == []


def test_open_loop_takes_the_reference_loop(compiled_runs, arms):
    robot = arms["thesis"]
    af.simulate(robot, af.OpenLoop(np.zeros(3)), 0.05, np.zeros(3))
    assert compiled_runs == []


def test_a_diverging_arm_is_reported_as_by_the_reference_loop(monkeypatch, compiled_runs, arms):
    robot = arms["thesis"]
    sc = get_scenario("high-speed")
    errors = []
    for enabled in (True, False):
        monkeypatch.setattr(_compiled_loop, "ENABLED", enabled)
        ctrl = PID(robot, sc.reference, kp=1e9, ki=0.0, kd=0.0)  # unstable at 1 kHz
        with pytest.raises(SimulationDiverged) as info:
            af.simulate(robot, ctrl, 1.0, np.zeros(3))
        errors.append(info.value)
    assert compiled_runs == ["raised"]  # the compiled loop's guard raised, no second run
    fast, ref = errors
    assert str(fast) == str(ref)
    assert fast.time == ref.time and fast.causes == ref.causes
    assert np.array_equal(fast.q, ref.q) and np.array_equal(fast.v, ref.v)


UNSTABLE = {1: 1e9, 3: 1e8, 5: 1e7}  # PID gains unstable at 1 kHz, each at its own rate


@pytest.mark.parametrize(
    ("unstable", "substeps"),
    [({0: 1e9}, 1), ({2: 1e9}, 1), ({5: 1e9}, 1), (UNSTABLE, 1), (UNSTABLE, 3)],
    ids=["first", "middle", "last", "three-at-three-ticks", "three-substeps"],
)
def test_frozen_members_as_the_reference_loop(monkeypatch, compiled_runs, arms, unstable, substeps):
    robot = arms["thesis"]
    kp = np.full((6, 3), 1e3)
    for member, gain in unstable.items():
        kp[member] = gain
    fast, ref = _both(
        monkeypatch,
        lambda: PID(robot, high_speed(), kp=kp, ki=0.0, kd=20.0),
        robot,
        0.4,
        np.zeros((6, 3)),
        on_diverge="freeze",
        substeps=substeps,
    )
    assert compiled_runs == [True]  # frozen in the compiled loop itself, no second run
    _assert_identical(fast, ref)
    assert fast.diverged.tolist() == [i in unstable for i in range(6)]
    times = {fast.meta["divergence"][i]["time"] for i in unstable}
    assert len(times) == len(unstable)


@pytest.mark.parametrize("loop", ["compiled", "reference", "realism"])
def test_a_diverging_arm_does_not_shorten_the_others_tick(monkeypatch, arms, loop):
    """Member 0 leaves the bound in an intermediate substep; member 1's run is its run alone
    (each loop; all three used to cut every arm's tick to the substeps before the divergence)."""
    monkeypatch.setattr(_compiled_loop, "ENABLED", loop == "compiled")
    robot = arms["thesis"]
    q0, v0 = np.zeros((2, 3)), np.zeros((2, 3))
    q0[0, 0], v0[0, 0] = 0.99, 30.0  # crosses position_bound = 1 in the first substeps
    kwargs: dict = dict(substeps=3, position_bound=1.0)
    if loop == "realism":
        kwargs["realism"] = af.Realism(friction=af.JointFriction(viscous=[2.0, 1.0, 0.5]))
    pid = lambda: PID(robot, high_speed(), kp=100.0, ki=0.0, kd=20.0)  # noqa: E731
    pair = af.simulate(robot, pid(), 0.2, q0, v0, on_diverge="freeze", **kwargs)
    alone = af.simulate(robot, pid(), 0.2, q0[1], v0[1], **kwargs)
    assert pair.diverged.tolist() == [True, False]
    # To rounding: a batch member's ABA is the pool's, the lone arm's pin.aba (the bug this
    # guards against moved the arm by ~1e-4 rad).
    np.testing.assert_allclose(pair.q[:, 1], alone.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pair.tau[:, 1], alone.tau, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("enabled", [True, False], ids=["compiled", "reference"])
def test_a_frozen_arm_does_not_shorten_the_others_tick(monkeypatch, arms, enabled):
    """A frozen arm held near a tight bound, which gravity takes across it within a substep
    every tick: the healthy arm's run is its run alone."""
    monkeypatch.setattr(_compiled_loop, "ENABLED", enabled)
    robot = arms["thesis"]
    held = np.array([0.0, 1.0, 0.0])
    acc = robot.forward_dynamics(held, np.zeros(3), np.zeros(3))
    j = int(np.argmax(np.abs(acc)))
    held[j] = np.sign(acc[j]) * 1.0
    acc = robot.forward_dynamics(held, np.zeros(3), np.zeros(3))
    h = 1e-3 / 3
    kwargs = dict(substeps=3, position_bound=1.0 + 0.25 * abs(acc[j]) * h * h)
    kp, kd = np.array([[0.0] * 3, [100.0] * 3]), np.array([[0.0] * 3, [20.0] * 3])
    ref = FunctionReference(lambda t: (0.0, 0.0, 0.0), 3)
    pair = af.simulate(robot, PID(robot, ref, kp=kp, ki=0.0, kd=kd), 0.05,
                       np.array([held, np.zeros(3)]), on_diverge="freeze", **kwargs)  # fmt: skip
    alone = af.simulate(robot, PID(robot, ref, kp=100.0, ki=0.0, kd=20.0), 0.05, np.zeros(3),
                        **kwargs)  # fmt: skip
    assert pair.diverged.tolist() == [True, False]
    # To rounding (pool ABA against pin.aba); the bug ran the healthy arm at a third of real
    # time, 9x too little displacement.
    np.testing.assert_allclose(pair.q[:, 1], alone.q, rtol=0, atol=1e-12)


def test_nan_torque_under_saturation_diverges_as_the_reference_loop(
    monkeypatch, compiled_runs, arms
):
    robot = arms["ur5"]  # saturating: the clamp must keep NaN (np.maximum/np.minimum do)
    for mode, B in (("raise", None), ("freeze", 3)):

        def ref(t):
            return 0.1, 0.0, np.nan if abs(t - 0.201) < 1e-9 else 0.0

        q0 = np.zeros(6) if B is None else np.zeros((B, 6))
        outcomes = []
        for enabled in (True, False):
            monkeypatch.setattr(_compiled_loop, "ENABLED", enabled)
            ctrl = af.ComputedTorque(robot, ref, kp=400.0, ki=0.0, kd=40.0)
            try:
                outcomes.append(af.simulate(robot, ctrl, 0.4, q0, on_diverge=mode))
            except SimulationDiverged as exc:
                outcomes.append(exc)
        fast, slow = outcomes
        if mode == "raise":
            assert isinstance(fast, SimulationDiverged) and str(fast) == str(slow)
        else:
            _assert_identical(fast, slow)
            assert fast.diverged.all()
    assert compiled_runs == ["raised", True]  # raised, then froze, in the compiled loop


def test_infinite_torque_clipped_then_flagged_as_the_reference_loop(
    monkeypatch, compiled_runs, arms
):
    robot = arms["ur5"]
    ref = FunctionReference(lambda t: (np.inf if t > 0.2 else 0.1, 0.0, 0.0), 6)
    fast, slow = _both(
        monkeypatch,
        lambda: PID(robot, ref, kp=100.0, ki=1.0, kd=10.0),  # no inf * 0: no NaN
        robot,
        0.3,
        np.zeros((2, 6)),
        on_diverge="freeze",
    )
    _assert_identical(fast, slow)
    # The clamp made the applied torque finite; the final scan flags the infinite command.
    assert fast.diverged.all() and fast.meta["divergence"][0]["cause"] == "signal"
    assert compiled_runs == [True]


def test_nan_fuzzy_input_is_named_by_the_reference_loop(compiled_runs, arms):
    robot = arms["thesis"]
    nan_ref = FunctionReference(lambda t: (np.nan if t > 0.01 else 0.0, 0.0, 0.0), 3)
    with pytest.raises(af.InputError, match="NaN"):
        af.simulate(robot, AFSMC(robot, nan_ref), 0.05, np.zeros(3))
    assert compiled_runs == [False]


def test_references_the_compiled_loop_cannot_sample_itself(monkeypatch, compiled_runs, arms):
    """A profile subclass with its own __call__ is sampled by calls (still compiled); a
    reference without tick_values, or one giving per-arm values, gives way to the reference
    loop."""
    robot = arms["thesis"]

    class Offset(trajectories.ScalarProfile):  # its own __call__: its samples are not the base's
        def __call__(self, t):
            q, v, a = super().__call__(t)
            return q + 0.5, v, a

    fast, slow = _both(
        monkeypatch,
        lambda: make_controller("smc", robot, Offset(trajectories.high_speed_profile, 3)),
        robot,
        0.3,
        np.zeros(3),
    )
    _assert_identical(fast, slow)

    # A controller's reference cannot be swapped for one without tick_values: it is frozen.
    with pytest.raises(af.FrozenError, match="reference"):
        make_controller("fsmc", robot, high_speed()).reference = lambda t: (0.1, 0.0, 0.0)

    class PerArm(trajectories.Reference):  # (B, n) values: the reference loop broadcasts them
        n_joints = 3

        def __call__(self, t):
            return np.array([[0.1] * 3, [0.2] * 3]), np.zeros(3), np.zeros(3)

    fast, slow = _both(monkeypatch, lambda: af.FSMC(robot, PerArm()), robot, 0.2, np.zeros((2, 3)))
    _assert_identical(fast, slow)
    assert compiled_runs == [True, False]


def test_a_reference_that_raises_is_named_by_the_reference_loop(monkeypatch, compiled_runs, arms):
    robot = arms["thesis"]

    def ref(t):
        if t > 0.2005:
            raise RuntimeError("lost the trajectory server")
        return 0.1, 0.0, 0.0

    messages = []
    for enabled in (True, False):
        monkeypatch.setattr(_compiled_loop, "ENABLED", enabled)
        with pytest.raises(af.InputError, match="lost the trajectory server") as info:
            af.simulate(robot, make_controller("afsmc", robot, ref), 0.5, np.zeros(3))
        messages.append(str(info.value))
    assert messages[0] == messages[1] and "t = 0.201" in messages[0]
    assert compiled_runs == [False]  # its block raised: the reference loop named it


# ------------------------------------------------------------------------ reference blocks
REFERENCES = [
    high_speed(3),
    pick_and_place(6),
    ShapedProfile(
        trajectories.high_speed_profile, np.array([0.1, -0.2]), np.array([0.3, 0.5]), 1.7
    ),
    ShapedProfile(trajectories.pick_and_place_profile, np.zeros(3), np.ones(3), 2.0),
    MinimumJerkReference(np.array([[0.0, 1.0], [1.0, -1.0], [0.5, 0.5]]), np.array([0.4, 0.7])),
    SampledReference(np.linspace(0.0, 1.0, 6), np.linspace(0.0, 1.0, 12).reshape(6, 2)),
    FunctionReference(lambda t: (t, 2.0 * t, np.array([1.0, 2.0])), 2),
]


@pytest.mark.parametrize("reference", REFERENCES, ids=lambda r: type(r).__name__)
def test_tick_values_are_the_calls_bit_for_bit(reference):
    t = np.arange(-3, 40_000) * 1e-3  # before the start, across every segment, beyond the end
    got = reference.tick_values(t)
    want = np.array([np.stack([np.broadcast_to(x, (reference.n_joints,)) for x in reference(ti)])
                     for ti in t.tolist()])  # fmt: skip
    assert got.shape == (t.size, 3, reference.n_joints)
    assert np.array_equal(got, want)


def test_a_sampler_that_disagrees_is_never_used(monkeypatch):
    ref = high_speed(3)
    monkeypatch.setattr(trajectories, "_SAMPLER_AGREES", {})

    def wrong(t, out):
        out[:] = 0.0

    monkeypatch.setattr(trajectories, "_sample_high_speed", wrong)
    t = np.arange(100) * 1e-3
    by_calls = trajectories.Reference.tick_values(ref, t)  # the base class: one call a time
    assert np.array_equal(ref.tick_values(t), by_calls)
    assert trajectories._SAMPLER_AGREES["_sample_high_speed"] is False
    assert trajectories._profile_values(trajectories.high_speed_profile, t) is None


# ------------------------------------------------------------------------------ memory
def test_large_recordings_are_ordinary_writeable_arrays():
    shape = (1001, 1000, 3)
    a = _memory.empty(shape)
    assert a.shape == shape and a.dtype == np.float64 and a.flags.c_contiguous
    assert a.flags.writeable
    a[...] = 1.5
    a[-1, -1, -1] = 2.0
    b = pickle.loads(pickle.dumps(a))
    assert np.array_equal(a, b) and b.flags.writeable
    small = _memory.empty((4, 3))
    assert small.shape == (4, 3) and small.flags.writeable


def test_batched_recording_of_a_thousand_arms_is_the_reference_loops(monkeypatch, arms):
    robot = arms["thesis"]
    B = 1000
    rng = np.random.default_rng(1)
    gains = {"kp": rng.uniform(8, 12, (B, 3))}
    fast, ref = _both(
        monkeypatch,
        lambda: make_controller("afsmc", robot, high_speed(), gains),
        robot,
        0.05,
        rng.normal(scale=0.05, size=(B, 3)),
        record=("e",),
    )
    _assert_identical(fast, ref)


# ------------------------------------------------------------ a law of one's own, compiled
numba = pytest.importorskip("numba")
from armfuzzy.control import workspace as ws  # noqa: E402
from armfuzzy.control.controllers import REGISTRY, ControllerSpec, GainSpec, register  # noqa: E402
from armfuzzy.control.frozen import FrozenController, readonly  # noqa: E402
from armfuzzy.control.protocol import TickLaw  # noqa: E402
from armfuzzy.control.trajectories import as_reference  # noqa: E402


@numba.njit(cache=False)
def _pid_ff_step(W, ref, G, P):
    """The compiled step of PIDFeedforward below, into the workspace rows it declares."""
    B, n, R = W.shape[1], W.shape[2], G.shape[1]
    dt = P[0]
    for b in range(B):
        r = b if R > 1 else 0
        for j in range(n):
            e = ref[0, j] - W[ws.Q, b, j]
            ed = ref[1, j] - W[ws.V, b, j]
            int_e = W[ws.USER, b, j]
            W[ws.E, b, j] = e
            W[ws.EDOT, b, j] = ed
            W[ws.ACC, b, j] = ref[2, j]
            W[ws.TAU_SW, b, j] = G[0, r, j] * e + G[1, r, j] * ed + G[2, r, j] * int_e
            W[ws.USER + 1, b, j] = int_e + e * dt
    return 0


class PIDFeedforward(FrozenController):
    """tau = ID(q, v, a_d) + K_p e + K_d edot + K_i int(e): a user's law, numpy step and compiled
    step written separately (the test holds them equal)."""

    name = "pid-ff"

    def __init__(self, model, reference, *, kp=400.0, kd=40.0, ki=50.0, dt=1e-3):
        n = model.n
        self.model = model
        self.reference = as_reference(reference, n)
        self.dt = dt
        self.gains = readonly(np.array([np.broadcast_to(g, (n,)) for g in (kp, kd, ki)], float))

    def initial_state(self, t0, q0, v0):
        return {"int_e": np.zeros_like(q0)}

    def step(self, t, q, v, state):
        qd, vd, ad = self.reference(t)
        e, ed, int_e = qd - q, vd - v, state["int_e"]
        kp, kd, ki = self.gains
        tau = self.model.inverse_dynamics(q, v, np.broadcast_to(ad, q.shape)) + (
            kp * e + kd * ed + ki * int_e
        )
        return tau, {"int_e": int_e + e * self.dt}, {"e": e, "edot": ed}

    def tick_law(self):
        return TickLaw(
            law=-1,
            gains=np.ascontiguousarray(self.gains[:, None, :]),
            params=np.array([self.dt]),
            rows={"e": ws.E, "edot": ws.EDOT, "state.int_e": ws.USER},
            rnea_model=self.model,
            reference=self.reference,
            state_rows={"int_e": ws.USER},
            torque=ws.TORQUE_EQ_SW,
            advance=((ws.USER, ws.USER + 1),),
            step=_pid_ff_step,
        )


@pytest.fixture
def pid_ff():
    spec = ControllerSpec(
        "pid-ff",
        "PID+FF",
        PIDFeedforward,
        "tau = ID(q, v, a_d) + K_p e + K_d edot + K_i int(e)",
        "#17becf",
        tuple(GainSpec(g, "", g) for g in ("kp", "kd", "ki")),
        {"kp": 400.0, "kd": 40.0, "ki": 50.0},
    )
    register(spec)
    yield spec
    REGISTRY.pop("pid-ff")


@pytest.mark.parametrize("batch", [None, 3])
def test_a_registered_law_with_its_own_compiled_step_is_bit_identical(
    monkeypatch, compiled_runs, arms, pid_ff, batch
):
    """A user's law that brings a compiled step runs in the compiled tick, which names none of
    its internals (its state lives in the workspace's free rows), bit for bit its numpy step."""
    robot = arms["thesis"]
    sc = get_scenario("disturbance-1")
    q0 = np.zeros(3) if batch is None else np.linspace(-0.1, 0.1, 3 * batch).reshape(batch, 3)
    fast, ref = _both(
        monkeypatch,
        lambda: make_controller("pid-ff", robot, sc.reference),
        robot,
        1.2,
        q0,
        disturbance=sc.disturbance,
        record=("e", "state.int_e"),
    )
    assert compiled_runs == [True]
    _assert_identical(fast, ref)
    assert np.abs(fast.signals["state.int_e"]).max() > 0


def test_what_the_compiled_loop_must_not_take(monkeypatch, compiled_runs, arms):
    """A Waveform subclass computes its values itself (the reference loop calls it); per-joint
    steps and windows keep one value shape at every time (both loops run them the same)."""
    from dataclasses import dataclass

    from armfuzzy.sim import waveforms as wf

    robot = arms["thesis"]
    ref = get_scenario("high-speed").reference

    @dataclass(frozen=True, eq=False)
    class Doubled(wf.Waveform):
        def __call__(self, t):
            return 2.0 * np.asarray(super().__call__(t), float)

    res = af.simulate(
        robot, make_controller("smc", robot, ref), 0.05, np.zeros(3),
        disturbance=Doubled((wf.constant(100.0),)),
    )  # fmt: skip
    assert compiled_runs == [] and np.all(res.tau_d == 200.0)
    for dist in (
        wf.waveform(wf.step([50.0, 0.0, 0.0], 0.1)),
        wf.waveform(wf.window([50.0, 0.0, 0.0], 0.0, 0.1, 0.2)),
        wf.waveform(wf.constant(1.0), wf.window(2.0, [0.0, 1.0, 0.0], 0.05, 0.15)),
    ):
        fast, slow = _both(
            monkeypatch, lambda: make_controller("smc", robot, ref), robot, 0.3, np.zeros(3),
            disturbance=dist,
        )  # fmt: skip
        _assert_identical(fast, slow)
    assert compiled_runs == [True, True, True]


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"rows": {"e": 500}}, r"rows\['e'\] = 500 is not a workspace row"),
        ({"rows": {"q": 20}}, "may not map 'q'"),
        ({"state_rows": {"int_e": 99}}, r"state_rows\['int_e'\] = 99"),
        ({"advance": ((38, 10_000),)}, "advance next-state row = 10000"),
        ({"torque": 7}, "torque = 7"),
        ({"step": lambda W, r, G, P: 0}, "numba-compiled"),
    ],
)
def test_a_tick_law_that_would_write_outside_the_workspace_is_refused(pid_ff, arms, change, match):
    from dataclasses import replace

    ctrl = make_controller("pid-ff", arms["thesis"], get_scenario("high-speed").reference)
    with pytest.raises(af.InputError, match=match):
        replace(ctrl.tick_law(), **change)


def test_piecewise_constant_values_and_errors():
    from armfuzzy.sim import waveforms as wf

    inside, outside = np.full((2, 3), 2.0), np.ones((2, 3))
    w = wf.PiecewiseConstant.window(inside, outside, 0.1, 0.3)
    assert w(0.0) is w(0.0999) and np.array_equal(w(0.0), outside)
    assert np.array_equal(w(0.1), inside) and np.array_equal(w(0.2999), inside)
    assert np.array_equal(w(0.3), outside) and np.array_equal(w(1e9), outside)
    assert not w(0.2).flags.writeable  # the schedule's own object: a caller cannot change it
    inside[:] = 7.0
    assert np.all(w(0.2) == 2.0)  # copied at construction
    assert wf.PiecewiseConstant([1.5])(3.0) == 1.5
    for args, fragment in [
        (([1.0, 2.0], ()), "one value more than times"),
        (([1.0, 2.0, 3.0], (0.5, 0.2)), "must increase"),
        (([np.ones(3), np.ones(2)], (0.5,)), "different shapes"),
        (([np.nan], ()), "value 0 must be finite"),
        (([np.ones((2, 2, 2))], ()), "(B, n)"),
        ((["x"], ()), "value 0 must be finite"),
        (([1.0, 2.0], (np.nan,)), "time 0 must be finite"),
    ]:
        with pytest.raises(af.InputError, match=re.escape(fragment)):
            wf.PiecewiseConstant(*args)


# --------------------------------------------------------------- realism: sensors only
def _sensor_realisms():
    from armfuzzy import Encoder, Realism, SensorNoise, VelocityEstimator

    return {
        "noise": Realism(noise=SensorNoise(q_std=1e-4, v_std=2e-3), seed=3),
        "encoder": Realism(encoder=Encoder(counts_per_rev=4096)),
        "estimator": Realism(encoder=Encoder(counts_per_rev=4096), velocity=VelocityEstimator()),
        "all sensors": Realism(
            encoder=Encoder(counts_per_rev=4096),
            noise=SensorNoise(q_std=1e-4, v_std=2e-3),
            velocity=VelocityEstimator(),
            seed=[5, 6, 7, 8],
        ),
    }


@pytest.mark.parametrize("effect", sorted(_sensor_realisms()))
@pytest.mark.parametrize("name", LAWS)
def test_sensor_realism_is_bit_identical_to_the_realism_loop(
    monkeypatch, compiled_runs, arms, effect, name
):
    """A realism whose effects are on the measurement only runs in the compiled tick: the law
    and its RNEA see the measured state, the plant the true one; every array (measured state,
    true and measured error, setpoint) equals the realism loop's, the noise drawn alike."""
    robot = arms["thesis"]
    sc = get_scenario("disturbance-1")
    realism = _sensor_realisms()[effect]
    fast, ref = _both(
        monkeypatch,
        lambda: make_controller(name, robot, sc.reference),
        robot,
        0.6,
        np.zeros((4, 3)),
        disturbance=sc.disturbance,
        realism=realism,
    )
    assert compiled_runs == [True]
    _assert_identical(fast, ref)
    assert "q_measured" in fast.signals and "tau_setpoint" in fast.signals


@pytest.mark.parametrize(
    "record", [None, ("e",), ("e", "e_measured"), ("q_measured",), ("e_measured",)]
)
@pytest.mark.parametrize("substeps", [1, 2])
def test_sensor_realism_with_everything_else_is_bit_identical(
    monkeypatch, compiled_runs, arms, record, substeps
):
    """Per-arm masses, a payload window, a saturating arm, a recorded subset (the true error
    needs q_m recorded aside), and a member (first, middle, last) that runs away and is frozen."""
    from armfuzzy.sim import waveforms as wf

    realism = _sensor_realisms()["all sensors"]
    for arm, bad in (("thesis", 0), ("ur5", 2), ("thesis", 3)):
        robot = arms[arm]
        sc = get_scenario("disturbance-1", robot)
        scale = np.ones(4)
        scale[bad] = 1e4
        error = np.array([0.9, 1.0, 1.1, 1.2])[:, None] * np.ones((1, robot.n))
        compiled_runs.clear()

        def make(robot=robot, sc=sc):
            return make_controller("afsmc", robot, sc.reference)

        fast, ref = _both(
            monkeypatch,
            make,
            robot,
            0.3,
            np.zeros((4, robot.n)),
            disturbance=sc.disturbance.per_member(scale, robot.n),
            mass_scale=wf.PiecewiseConstant.window(error * 1.5, error, 0.1, 0.2),
            payload=af.Payload(robot.tool_frame, 2.0, start=0.05, stop=0.25),
            realism=realism,
            substeps=substeps,
            record=record,
            velocity_bound=20.0,
            on_diverge="freeze",
        )
        assert compiled_runs == [True]
        _assert_identical(fast, ref)
        assert fast.diverged[bad] and fast.diverged.sum() == 1, (arm, fast.diverged)
        assert set(fast.signals) == set(ref.signals)


def test_sensor_realism_on_one_arm_and_a_law_of_ones_own(monkeypatch, compiled_runs, arms, pid_ff):
    robot = arms["thesis"]
    sc = get_scenario("high-speed")
    realism = _sensor_realisms()["all sensors"].with_(seed=11)
    for law in ("fsmc", "pid-ff"):

        def make(law=law):
            return make_controller(law, robot, sc.reference)

        compiled_runs.clear()
        fast, ref = _both(monkeypatch, make, robot, 0.4, np.zeros(3), realism=realism)
        assert compiled_runs == [True]
        _assert_identical(fast, ref)


def test_a_realism_run_that_gives_way_redraws_the_same_noise(monkeypatch, compiled_runs, arms):
    """A compiled realism run that must give way (a NaN fuzzy input) is redone by the realism
    loop from t = 0 with the noise generators where they started: the same result as never
    trying."""
    robot = arms["thesis"]
    sc = get_scenario("high-speed")
    realism = _sensor_realisms()["noise"]

    def make():
        return make_controller("fsmc", robot, sc.reference)

    real = _compiled_loop.run
    monkeypatch.setattr(
        _compiled_loop,
        "run",
        lambda *a, **k: real(*a, **k) and False,  # ran, then gave way
    )
    fast = af.simulate(robot, make(), 0.3, np.zeros(3), realism=realism)
    monkeypatch.setattr(_compiled_loop, "ENABLED", False)
    ref = af.simulate(robot, make(), 0.3, np.zeros(3), realism=realism)
    _assert_identical(fast, ref)


@pytest.mark.parametrize("effect", ["friction", "lag", "quantise", "delay", "armature"])
def test_each_torque_path_effect_is_bit_identical(monkeypatch, compiled_runs, arms, effect):
    """Each effect of the torque path alone (the compiled law and sample around realism's
    actuators and plant tick), on a batch with a disturbance and a member that runs away and is
    frozen, on a saturating arm."""
    from armfuzzy import Actuator, Delay, JointFriction, Realism

    realism = {
        "friction": Realism(friction=JointFriction(viscous=0.5, coulomb=2.0, static=3.0)),
        "lag": Realism(actuator=Actuator(time_constant=0.002)),
        "quantise": Realism(actuator=Actuator(torque_step=0.05)),
        "delay": Realism(delay=Delay(ticks=2)),
        "armature": Realism(actuator=Actuator(rotor_inertia=1e-4, gear_ratio=50.0)),
    }[effect]
    robot = arms["ur5"]
    sc = get_scenario("disturbance-1", robot)
    scale = np.array([1.0, 1e4, 1.0])
    fast, ref = _both(
        monkeypatch,
        lambda: make_controller("fsmc", robot, sc.reference),
        robot,
        0.3,
        np.zeros((3, robot.n)),
        disturbance=sc.disturbance.per_member(scale, robot.n),
        realism=realism,
        substeps=2,
        velocity_bound=20.0,
        on_diverge="freeze",
    )
    assert compiled_runs == [True]
    _assert_identical(fast, ref)
    assert fast.diverged.tolist() == [False, True, False]
