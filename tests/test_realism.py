"""Realism effects (issue 10): each one against a closed form or an independent computation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from armfuzzy import InputError, OpenLoop, RobotModel, simulate
from armfuzzy.sim.realism import (
    Actuator,
    Delay,
    Encoder,
    JointFriction,
    Realism,
    SensorNoise,
    VelocityEstimator,
)
from armfuzzy.studies.experiment import run_scenario
from armfuzzy.studies.scenarios import get_scenario

ZERO = OpenLoop(np.zeros(3))


def _pendulum(mass: float = 2.0, length: float = 0.5, inertia: float = 0.01) -> RobotModel:
    """One revolute joint about y carrying a point-like body ``length`` below the axis."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "swing")
    body = pin.Inertia(mass, np.array([0.0, 0.0, -length]), np.eye(3) * inertia)
    model.appendBodyToJoint(j, body, pin.SE3.Identity())
    model.addFrame(pin.Frame("tool", j, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model.effortLimit = np.array([1e4])
    model.velocityLimit = np.array([1e3])
    model.lowerPositionLimit = np.array([-10.0])
    model.upperPositionLimit = np.array([10.0])
    return RobotModel(model)


# ------------------------------------------------------------------------------ friction
def test_friction_makes_the_energy_of_an_unactuated_arm_fall_monotonically(robot):
    realism = Realism(friction=JointFriction(viscous=[4.0, 2.0, 1.0], coulomb=[6.0, 3.0, 1.0]))
    res = simulate(
        robot, ZERO, 2.0, np.array([0.3, -0.4, 0.8]), np.array([1.0, -2.0, 3.0]), realism=realism
    )
    energy = robot.energy(res.q, res.v)
    steps = np.diff(energy)
    assert energy[-1] < 0.5 * energy[0] or energy[0] - energy[-1] > 10.0
    # RK4 on the conservative part errs by far less than this per tick (checked without friction).
    assert steps.max() <= 1e-9 * np.abs(energy).max()
    free = simulate(robot, ZERO, 2.0, np.array([0.3, -0.4, 0.8]), np.array([1.0, -2.0, 3.0]))
    free_energy = robot.energy(free.q, free.v)
    assert np.ptp(free_energy) < 1e-3 * (energy[0] - energy[-1])


def test_viscous_friction_matches_the_damped_linearised_pendulum():
    m, length, ic, b = 2.0, 0.5, 0.01, 1.0
    arm = _pendulum(m, length, ic)
    g = 9.81
    inertia = ic + m * length**2
    k = m * g * length
    theta0 = 1e-3
    res = simulate(
        arm,
        OpenLoop(np.zeros(1)),
        3.0,
        np.array([theta0]),
        realism=Realism(friction=JointFriction(viscous=b)),
    )
    zeta_w = b / (2 * inertia)
    wd = np.sqrt(k / inertia - zeta_w**2)
    t = res.t
    expected = theta0 * np.exp(-zeta_w * t) * (np.cos(wd * t) + zeta_w / wd * np.sin(wd * t))
    # sin(theta) = theta - theta^3/6: the linearisation errs by ~theta0^3 / 6 ~ 2e-10 rad.
    np.testing.assert_allclose(res.q[:, 0], expected, atol=1e-8)
    assert np.abs(res.q[-300:, 0]).max() < 0.1 * theta0  # it did decay


def test_coulomb_friction_law_and_zero_crossing():
    fr = JointFriction(
        viscous=0.5, coulomb=2.0, smoothing_velocity=1e-3, static=3.0, stribeck_velocity=0.05
    )
    v = np.array([-2.0, -1e-2, 0.0, 1e-2, 2.0])
    tau = fr.torque(v[:, None])[:, 0]
    expected = 0.5 * v + (2.0 + np.exp(-((v / 0.05) ** 2))) * np.tanh(v / 1e-3)
    np.testing.assert_allclose(tau, expected, rtol=1e-15)
    assert tau[2] == 0.0 and np.all(v * tau >= 0)  # dissipative at every speed


# ------------------------------------------------------------------------------ armature
def test_armature_adds_to_the_plant_mass_matrix_only(robot):
    act = Actuator(rotor_inertia=[2e-4, 1e-4, 5e-5], gear_ratio=[100.0, 120.0, 80.0])
    arm = np.array([2e-4 * 100**2, 1e-4 * 120**2, 5e-5 * 80**2])
    np.testing.assert_allclose(act.armature, arm)
    plant = robot.copy()
    Realism(actuator=act).bind(3, 1, 1e-3).prepare_plant(plant)
    q = np.array([0.2, -0.7, 1.1])
    crba = pin.crba(robot.model, robot.model.createData(), q)
    np.testing.assert_allclose(plant.mass(q), crba + np.diag(arm), rtol=1e-14, atol=1e-12)
    assert not np.any(robot.model.armature)  # the caller's (and controller's) model is untouched
    # The simulated plant is that one: an ideal run on a plant given the armature by hand.
    by_hand = robot.copy()
    by_hand.model.armature = arm
    by_hand.data = by_hand.model.createData()
    tau = OpenLoop(lambda t, q, v: np.array([50.0, -20.0, 5.0]) * np.cos(5 * t))
    ideal = simulate(by_hand, tau, 0.3, q)
    real = simulate(robot, tau, 0.3, q, realism=Realism(actuator=act))
    np.testing.assert_array_equal(real.q, ideal.q)
    # Per-member plant copies (a (B, n) mass schedule) carry it too.
    scale = np.array([[1.0, 1.2, 0.8], [1.5, 1.0, 1.0]])
    qb = np.tile(q, (2, 1))
    ideal_b = simulate(by_hand, tau, 0.3, qb, mass_scale=lambda t: scale)
    real_b = simulate(
        robot, tau, 0.3, qb, mass_scale=lambda t: scale, realism=Realism(actuator=act)
    )
    np.testing.assert_array_equal(real_b.q, ideal_b.q)
    assert not np.array_equal(real_b.q, simulate(robot, tau, 0.3, qb, mass_scale=lambda t: scale).q)


def test_limit_warnings_name_the_caller():
    import warnings

    from armfuzzy.robot.robots import load

    ur5 = load("ur5")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        simulate(
            ur5,
            OpenLoop(np.zeros(6)),
            0.3,
            np.linspace(-0.5, 0.5, 6),
            realism=Realism(friction=JointFriction(viscous=0.01)),
        )
    assert caught and all(w.filename == __file__ for w in caught)


# -------------------------------------------------------------------------------- lag
def test_torque_lag_step_response_is_the_first_order_one(robot):
    T, t1 = 2e-3, 0.05
    step = np.array([30.0, -10.0, 4.0])
    ctrl = OpenLoop(lambda t, q, v: step if t >= t1 - 1e-12 else np.zeros(3))
    q0 = np.array([0.1, 0.2, 0.3])
    res = simulate(robot, ctrl, 0.1, q0, realism=Realism(actuator=Actuator(time_constant=T)))
    after = np.clip(res.t - t1, 0.0, None)[:, None]
    expected = step * (1.0 - np.exp(-after / T))
    np.testing.assert_allclose(res.tau, expected, rtol=0, atol=1e-6)
    assert np.all(res.signals["tau_setpoint"][res.t >= t1] == step)

    # Within the tick the plant feels the exponential at the RK4 stage times: the same torque
    # as an ideal run's disturbance (evaluated at those times) moves it the same way.
    def lagged(t: float) -> np.ndarray:
        return step * (1.0 - np.exp(-max(t - t1, 0.0) / T))

    ideal = simulate(robot, ZERO, 0.1, q0, disturbance=lagged)
    np.testing.assert_allclose(res.q, ideal.q, rtol=0, atol=1e-11)
    np.testing.assert_allclose(res.v, ideal.v, rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------- encoders
def test_encoder_error_is_at_most_half_a_count(robot):
    counts = np.array([2**12, 2**10, 5000])
    res = run_scenario(
        "pid",
        get_scenario("high-speed", robot).with_(duration=1.0),
        robot,
        realism=Realism(encoder=Encoder(counts)),
    )
    half = np.pi / counts
    err = np.abs(res.signals["q_measured"] - res.q)
    assert np.all(err <= half * (1 + 1e-9))
    assert np.all(err.max(axis=0) > 0.9 * half)  # the bound is reached, not loose
    # Whole counts: every measured angle is a multiple of the resolution.
    ratio = res.signals["q_measured"] / (2 * half)
    np.testing.assert_allclose(ratio, np.round(ratio), atol=1e-6)


def test_velocity_estimator_recovers_a_constant_velocity():
    dt, counts = 1e-3, 2**17
    res = 2 * np.pi / counts
    w = np.array([[7 * res / dt, -3 * res / dt, 0.0]])  # whole counts per tick
    bound = Realism(encoder=Encoder(counts), velocity=VelocityEstimator(cutoff_hz=50.0)).bind(
        3, 1, dt
    )
    q0 = np.array([[0.25, -1.0, 0.5]])
    bound.start_sensors(q0, np.zeros((1, 3)))
    for k in range(2000):
        _, vm = bound.measure(k, q0 + w * k * dt, w)
    np.testing.assert_allclose(vm, w, rtol=1e-10, atol=1e-9)
    # Not a whole number of counts per tick: the raw difference is off by at most one count per
    # tick, and its average over whole periods of the pattern is exact.
    raw = Realism(encoder=Encoder(counts), velocity=VelocityEstimator()).bind(3, 1, dt)
    w2 = np.array([[2.5 * res / dt, 0.1, -0.37]])
    raw.start_sensors(q0, w2)
    est = np.array([raw.measure(k, q0 + w2 * k * dt, w2)[1][0] for k in range(4001)])
    assert np.all(np.abs(est - w2) <= res / dt * (1 + 1e-6))
    np.testing.assert_allclose(est[1:].mean(axis=0), w2[0], atol=2 * res / dt / 4000)


# ------------------------------------------------------------------------------- delay
@pytest.mark.parametrize("delay", [Delay(ticks=3), Delay(seconds=0.002)])
def test_delay_shifts_the_torque_by_whole_ticks(robot, delay):
    ctrl = OpenLoop(lambda t, q, v: np.array([40.0, 20.0, -5.0]) * np.sin(30 * t) + 10 * t)
    q0 = np.array([0.1, 0.2, 0.3])
    plain = simulate(robot, ctrl, 0.2, q0)
    late = simulate(robot, ctrl, 0.2, q0, realism=Realism(delay=delay))
    d = delay.in_ticks(1e-3)
    np.testing.assert_array_equal(late.tau[d:], plain.tau[:-d])
    np.testing.assert_array_equal(late.tau[:d], np.tile(plain.tau[0], (d, 1)))
    np.testing.assert_array_equal(late.tau_command, plain.tau)


# ------------------------------------------------------------------------------- noise
def test_noise_statistics(robot):
    q_std, v_std = np.array([1e-3, 2e-3, 5e-4]), np.array([0.01, 0.03, 0.02])
    res = simulate(
        robot, ZERO, 5.0, np.zeros(3), realism=Realism(noise=SensorNoise(q_std, v_std), seed=11)
    )
    for meas, true, std in (
        (res.signals["q_measured"], res.q, q_std),
        (res.signals["v_measured"], res.v, v_std),
    ):
        noise = meas - true
        n = noise.shape[0]  # 5001 samples
        assert np.all(np.abs(noise.mean(axis=0)) < 4 * std / np.sqrt(n))
        # The sample std's relative standard error is 1/sqrt(2n) = 1 %; 4 of them.
        np.testing.assert_allclose(noise.std(axis=0), std, rtol=0.04)
        # Independent ticks: the lag-1 correlation is within 4/sqrt(n) of 0.
        corr = [np.corrcoef(noise[1:, j], noise[:-1, j])[0, 1] for j in range(3)]
        assert np.all(np.abs(corr) < 4 / np.sqrt(n))


NOISY = Realism(
    noise=SensorNoise(2e-4, 0.02),
    encoder=Encoder(2**16),
    velocity=VelocityEstimator(200.0),
    delay=Delay(ticks=1),
    actuator=Actuator(time_constant=2e-3),
    friction=JointFriction(1.0, 2.0),
)


def _pid_run(robot, realism, q0=None):
    sc = get_scenario("high-speed", robot).with_(duration=0.5)
    from armfuzzy.control.controllers import make_controller

    ctrl = make_controller("pid", robot, sc.reference)
    q0 = np.zeros(3) if q0 is None else q0
    return simulate(robot, ctrl, sc.duration, q0, realism=realism)


def test_same_seed_same_run_other_seed_other_run(robot):
    a = _pid_run(robot, NOISY.with_(seed=5))
    b = _pid_run(robot, NOISY.with_(seed=5))
    c = _pid_run(robot, NOISY.with_(seed=6))
    for key in ("q", "v", "tau"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    np.testing.assert_array_equal(a.signals["q_measured"], b.signals["q_measured"])
    assert not np.array_equal(a.q, c.q)
    assert np.abs(a.signals["q_measured"] - c.signals["q_measured"]).max() > 1e-4
    # A Generator is consumed: the same one twice gives two different runs.
    gen = np.random.default_rng(5)
    first = _pid_run(robot, NOISY.with_(seed=gen))
    np.testing.assert_array_equal(first.q, a.q)
    assert not np.array_equal(_pid_run(robot, NOISY.with_(seed=gen)).q, a.q)


def test_a_batch_of_seeds_is_the_separate_runs(robot):
    seeds = [3, 17, 4]
    batch = _pid_run(robot, NOISY.with_(seed=seeds), q0=np.zeros((3, 3)))
    for i, s in enumerate(seeds):
        alone = _pid_run(robot, NOISY.with_(seed=s))
        # A batch of one takes Pinocchio's single-arm ABA, which rounds differently (~1e-15).
        np.testing.assert_allclose(batch.q[:, i], alone.q, rtol=0, atol=1e-10)
        np.testing.assert_allclose(batch.tau[:, i], alone.tau, rtol=1e-9, atol=1e-9)
    # Within the batched path, a member's run does not depend on its neighbours: exact.
    swapped = _pid_run(robot, NOISY.with_(seed=[17, 3, 9]), q0=np.zeros((3, 3)))
    for key in ("q", "v", "tau"):
        np.testing.assert_array_equal(getattr(swapped, key)[:, 0], getattr(batch, key)[:, 1])
        np.testing.assert_array_equal(getattr(swapped, key)[:, 1], getattr(batch, key)[:, 0])
    # One int is shared by every member (common random numbers).
    shared = _pid_run(robot, NOISY.with_(seed=3), q0=np.zeros((2, 3)))
    np.testing.assert_array_equal(shared.q[:, 0], shared.q[:, 1])


# ------------------------------------------------------------------------ ideal = ideal
@pytest.mark.parametrize(
    "realism",
    [
        Realism(),
        Realism(
            friction=JointFriction(),
            actuator=Actuator(),
            noise=SensorNoise(),
            delay=Delay(ticks=0),
            velocity=None,
        ),
    ],
    ids=["empty", "all-zero"],
)
def test_a_realism_that_adds_nothing_is_the_ideal_run_bit_for_bit(robot, realism):
    sc = get_scenario("disturbance-1", robot).with_(duration=0.5)
    ideal = run_scenario("afsmc", sc, robot)
    also_ideal = run_scenario("afsmc", sc, robot, realism=None)
    real = run_scenario("afsmc", sc, robot, realism=realism)
    for key in ("q", "v", "tau", "tau_d"):
        np.testing.assert_array_equal(getattr(also_ideal, key), getattr(ideal, key))
        np.testing.assert_array_equal(getattr(real, key), getattr(ideal, key))
    for key, value in ideal.signals.items():
        np.testing.assert_array_equal(real.signals[key], value)
    np.testing.assert_array_equal(real.signals["q_measured"], ideal.q)
    assert "realism" in real.meta and "realism" not in ideal.meta


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: JointFriction(viscous=-1.0), ["JointFriction.viscous", "-1.0"]),
        (lambda: JointFriction(coulomb=[1.0, -2.0, 0.0]), ["JointFriction.coulomb", "-2.0"]),
        (lambda: JointFriction(smoothing_velocity=0.0), ["smoothing_velocity", "> 0"]),
        (lambda: Actuator(time_constant=-1e-3), ["Actuator.time_constant", "-0.001"]),
        (lambda: Actuator(gear_ratio=0.0), ["Actuator.gear_ratio"]),
        (lambda: Actuator(torque_step=np.nan), ["Actuator.torque_step", "finite"]),
        (lambda: Encoder(-4096), ["Encoder.counts_per_rev", "-4096"]),
        (lambda: Encoder(1000.5), ["Encoder.counts_per_rev", "whole"]),
        (lambda: Delay(ticks=1.5), ["Delay.ticks", "1.5"]),
        (lambda: Delay(ticks=-1), ["Delay.ticks", "-1"]),
        (lambda: Delay(), ["exactly one"]),
        (lambda: SensorNoise(q_std=np.zeros((2, 3))), ["SensorNoise.q_std", "(2, 3)"]),
        (lambda: SensorNoise(v_std=-0.1), ["SensorNoise.v_std", "-0.1"]),
        (lambda: VelocityEstimator(cutoff_hz=0.0), ["cutoff_hz"]),
        (lambda: Realism(friction=1.0), ["Realism.friction", "JointFriction"]),
        (lambda: Realism(seed="abc"), ["Realism.seed", "abc"]),
        (lambda: Realism(seed=None), ["Realism.seed", "None"]),
        (lambda: Realism().with_(colour=1), ["colour"]),
        (lambda: JointFriction(coulomb=2.0, static=1.0), ["JointFriction.static", ">= coulomb"]),
    ],
)
def test_bad_effect_parameters_are_refused_with_their_name_and_value(make, words):
    with pytest.raises(InputError) as info:
        make()
    for word in words:
        assert word in str(info.value)


@pytest.mark.parametrize(
    ("realism", "words"),
    [
        (Realism(delay=Delay(seconds=1.5e-3)), ["Delay.seconds", "0.0015", "whole number"]),
        (Realism(noise=SensorNoise(q_std=[1e-3, 1e-3])), ["SensorNoise.q_std", "(2,)", "3 joints"]),
        (Realism(friction=JointFriction(viscous=[1, 2, 3, 4])), ["JointFriction.viscous", "(4,)"]),
        (Realism(noise=SensorNoise(1e-3), seed=[1, 2]), ["2 seeds", "batch of 3"]),
        (Realism(noise=SensorNoise(1e-3), seed=np.random.default_rng(0)), ["Generator", "3"]),
    ],
)
def test_effects_that_do_not_fit_the_run_are_refused_before_it(robot, realism, words):
    with pytest.raises(InputError) as info:
        simulate(robot, ZERO, 0.01, np.zeros((3, 3)), realism=realism)
    for word in words:
        assert word in str(info.value)


def test_realism_must_be_a_realism(robot):
    with pytest.raises(InputError, match="realism must be an armfuzzy.Realism"):
        simulate(robot, ZERO, 0.01, np.zeros(3), realism={"friction": 1.0})


# ------------------------------------------------------------------- the realistic scenario
@pytest.mark.parametrize("name", ["thesis", "ur5", "panda"])
def test_realistic_scenario_is_disturbance_1_with_every_effect_sized_from_the_robot(name):
    from armfuzzy.robot.robots import load
    from armfuzzy.studies.scenarios import scenarios_for

    arm = load(name)
    every = scenarios_for(arm)
    sc, d1 = every["realistic"], every["disturbance-1"]
    assert sc.reference is d1.reference and sc.duration == d1.duration
    assert sc.disturbance is d1.disturbance and sc.q0 is d1.q0
    r = sc.realism
    assert r.effects == ("friction", "actuator", "encoder", "noise", "velocity", "delay")
    assert np.all(r.encoder.counts_per_rev == 2**17) and r.delay.in_ticks(1e-3) == 1
    assert np.all(r.actuator.time_constant == 2e-3) and r.velocity.cutoff_hz == 200.0
    np.testing.assert_allclose(r.noise.q_std, 2 * np.pi / 2**17)
    t = np.linspace(0, sc.duration, 121)
    q, v, _ = sc.reference.sample(t)
    if arm.is_thesis_arm:
        # The placeholder effort limit is not used: twice the largest gravity torque is.
        rating = 2 * np.max([np.abs(arm.gravity(x)) for x in q[::10]], axis=0)
        np.testing.assert_allclose(r.friction.coulomb, 0.02 * rating)
        assert np.all(r.friction.coulomb > 1.0) and np.all(r.friction.coulomb < 20.0)
    else:
        assert np.all(r.friction.coulomb <= 0.02 * arm.effort_limit * (1 + 1e-12))
        assert np.all(r.friction.coulomb > 0)
    np.testing.assert_allclose(
        r.friction.viscous * np.abs(v).max(axis=0), r.friction.coulomb, rtol=1e-12
    )
    masses = [arm.mass(x) for x in q[::10]]
    eff = np.min([1 / np.diag(np.linalg.inv(m)) for m in masses], axis=0)
    np.testing.assert_allclose(r.actuator.armature, 0.1 * eff, rtol=1e-12)


def test_realistic_scenario_needs_a_model_for_other_joint_counts():
    from armfuzzy.studies.scenarios import scenarios_for

    with pytest.raises(InputError, match="RobotModel"):
        get_scenario("realistic", 4)
    assert "realistic" not in scenarios_for(4) and "realistic" in scenarios_for(3)


@pytest.mark.parametrize("controller", ["smc", "fsmc", "afsmc", "asmc", "pid", "ctc"])
def test_every_controller_runs_the_realistic_scenario(robot, controller):
    sc = get_scenario("realistic", robot).with_(duration=1.0)
    res = run_scenario(controller, sc, robot)
    assert np.all(np.isfinite(res.tau)) and float(np.abs(res.e).max()) < 0.05
    assert res.meta["realism"]["delay"]["seconds"] == 1e-3


def test_cli_realistic_seed(capsys):
    import json

    from armfuzzy.cli import main

    argv = ["simulate", "--controller", "fsmc", "--scenario", "realistic", "--json", "--seed"]
    assert main([*argv, "7"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["seed"] == 7 and len(doc["effects"]) == 6 and doc["indices"]["itae"] > 0
    ideal_argv = ["simulate", "--controller", "fsmc", "--scenario", "high-speed"]
    assert main([*ideal_argv, "--seed", "1"]) == 2
    assert "--seed" in capsys.readouterr().err
    assert main([*argv[:-1], "--effects", "friction,wind"]) == 2
    assert "wind" in capsys.readouterr().err
    assert main([*argv[:-1], "--effects", "friction,,delay"]) == 2
    assert "an empty item" in capsys.readouterr().err
    assert main([*argv[:-1], "--effects", "none", "--seed", "2"]) == 2
    assert "this run has none" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_realistic_seed_and_effects(capsys):
    import json

    from armfuzzy.cli import main

    def run(*extra):
        argv = ["simulate", "--controller", "fsmc", "--scenario", "realistic", "--json"]
        assert main([*argv, *extra]) == 0
        return json.loads(capsys.readouterr().out)

    a, b, c = run("--seed", "4"), run("--seed", "4"), run("--seed", "5")
    assert a == b and a["seed"] == 4 and len(a["effects"]) == 6
    assert a["indices"]["itae"] != c["indices"]["itae"]
    none = run("--effects", "none")
    assert none["effects"] == [] and none["seed"] is None
    argv = ["simulate", "--controller", "fsmc", "--scenario", "disturbance-1", "--json"]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["indices"] == none["indices"]
    some = run("--effects", "friction,delay")
    assert some["effects"] == ["friction", "delay"]


# ------------------------------------------------------------------ comparison under realism
def test_comparison_under_realism_is_the_batched_seeds_beside_the_ideal_runs(robot, tmp_path):
    from armfuzzy import metrics
    from armfuzzy.report.plotting import plot_realism_torques
    from armfuzzy.studies.realism_comparison import COMPARISON_INDICES, compare_under_realism

    cmp = compare_under_realism(robot, seeds=(2, 9), controllers=("smc", "afsmc"), duration=0.2)
    assert [r["controller"] for r in cmp.rows] == ["smc", "afsmc"]
    sc = get_scenario("realistic", robot).with_(duration=0.2)
    for row in cmp.rows:
        name = row["controller"]
        ideal = run_scenario(name, sc, robot, realism=None)
        np.testing.assert_array_equal(cmp.ideal[name].q, ideal.q)
        assert row["itae_ideal"] == float(metrics.itae(ideal))
        per_seed = []
        for i, seed in enumerate(cmp.seeds):
            alone = run_scenario(name, sc.with_(realism=sc.realism.with_(seed=seed)), robot)
            np.testing.assert_allclose(cmp.realistic[name].member(i).q, alone.q, atol=1e-10)
            per_seed.append(float(metrics.itae(alone)))
        assert row["itae_realistic"] == pytest.approx(np.mean(per_seed), rel=1e-6)
        assert row["itae_realistic_std"] == pytest.approx(np.std(per_seed), rel=1e-3, abs=1e-12)
        for key in COMPARISON_INDICES:
            assert np.isfinite(row[f"{key}_realistic"]) and row[f"{key}_ideal"] >= 0
    table = cmp.to_markdown()
    assert sum(line.startswith("| ") for line in table.splitlines()) == 3  # header + 2 rows
    assert "± " in table and "[2, 9]" in table
    assert cmp.to_dict()["rows"] == cmp.rows
    path = plot_realism_torques(cmp, tmp_path / "torques.png")
    assert path.stat().st_size > 10_000
    fig = plot_realism_torques(cmp)  # no path: the figure, for a notebook
    assert [ax.get_visible() for ax in fig.axes] == [True, True]
    import matplotlib.pyplot as plt

    plt.close(fig)


@pytest.mark.slow
def test_reproduce_writes_the_realism_table_and_figure(robot, tmp_path):
    import json

    from armfuzzy.report.reproduce import _realism

    summary = _realism(robot, tmp_path, quick=True)
    assert [r["controller"] for r in summary["rows"]] == [
        "smc",
        "fsmc",
        "afsmc",
        "asmc",
        "pid",
        "ctc",
    ]
    assert json.loads((tmp_path / "realism_table.json").read_text()) == json.loads(
        json.dumps(summary)
    )
    assert (tmp_path / "realism_table.md").read_text().count("| AFSMC |") == 1
    assert (tmp_path / "fig_realism_torques.png").stat().st_size > 10_000


def test_docs_realism_example_runs():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "realism.md").read_text()
    code = text.split("```python", 1)[1].split("```", 1)[0]
    namespace: dict = {}
    exec(compile(code, "docs/realism.md", "exec"), namespace)  # noqa: S102
    res = namespace["res"]
    assert res.q.shape == (6001, 8, 3) and res.signals["q_measured"].shape == res.q.shape
    assert not np.array_equal(res.q[:, 0], res.q[:, 1])  # each member its own noise


def test_a_recorded_subset_keeps_the_added_signals_asked_for_and_their_values(robot):
    # The loop writes q_measured/v_measured/tau_setpoint itself (not via the controller's
    # dict): a subset must keep exactly those asked for, with the full run's values.
    realism = get_scenario("realistic", robot).realism
    sc = get_scenario("high-speed", robot).with_(duration=0.2)
    from armfuzzy.control.controllers import make_controller

    def run(record):
        ctrl = make_controller("afsmc", robot, sc.reference)
        return simulate(robot, ctrl, sc.duration, np.zeros(3), realism=realism, record=record)

    full, part = run(None), run(("e", "v_measured"))
    assert set(part.signals) == {"e", "v_measured", "tau_command"}
    assert {"q_measured", "v_measured", "tau_setpoint"} <= set(full.signals)
    for key in ("e", "v_measured", "tau_command"):
        np.testing.assert_array_equal(part.signals[key], full.signals[key])
    np.testing.assert_array_equal(part.q, full.q)
    # Each added signal is its own: the position within counts and noise of the true one, the
    # setpoint the command of the tick before (1 ms delay), quantised to half a torque step.
    assert 0 < np.abs(full.signals["q_measured"] - full.q).max() < 1e-3
    step = np.asarray(realism.actuator.torque_step)
    lag = np.abs(full.signals["tau_setpoint"][1:] - full.signals["tau_command"][:-1])
    assert np.all(lag <= 0.5 * step + 1e-12)
    assert not np.array_equal(full.signals["tau_setpoint"], full.signals["tau_command"])


@pytest.mark.parametrize("record", [None, ("e",), ("e", "e_measured")])
def test_indices_score_the_true_error_not_the_measured_one(robot, record):
    # The controller sees q_m; the indices must see the arm: signals["e"] = q_d - q (true),
    # signals["e_measured"] = q_d - q_m (what the controller saw), whatever subset is recorded.
    from armfuzzy.control.controllers import make_controller
    from armfuzzy.sim.metrics import compute_indices

    sc = get_scenario("high-speed", robot).with_(duration=0.3)
    realism = Realism(encoder=Encoder(256), noise=SensorNoise(q_std=1e-3), seed=4)
    full = simulate(
        robot, make_controller("fsmc", robot, sc.reference), sc.duration, np.zeros(3),
        realism=realism,
    )  # fmt: skip
    q_d = full.signals["q_d"]
    np.testing.assert_allclose(full.e, q_d - full.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        full.signals["e_measured"], q_d - full.signals["q_measured"], rtol=0, atol=1e-12
    )
    # The sensor error is large here (a 256-count encoder), so the two differ clearly.
    assert np.abs(full.signals["e_measured"] - full.e).max() > 1e-3
    part = simulate(
        robot, make_controller("fsmc", robot, sc.reference), sc.duration, np.zeros(3),
        realism=realism, record=record,
    )  # fmt: skip
    np.testing.assert_array_equal(part.e, full.e)
    if record is not None:
        assert ("e_measured" in part.signals) == ("e_measured" in record)
    true_itae = compute_indices(full)["itae"]
    assert compute_indices(part)["itae"] == true_itae


def test_a_delay_as_long_as_the_run_is_refused(robot):
    with pytest.raises(InputError, match=r"Delay of 10 ticks .* not shorter than the run"):
        simulate(robot, ZERO, 0.01, np.zeros(3), realism=Realism(delay=Delay(ticks=10)))


@pytest.mark.parametrize("seeds", [[1.5], ["a"], [-1], []])
def test_compare_under_realism_refuses_bad_seeds(robot, seeds):
    from armfuzzy.studies.realism_comparison import compare_under_realism

    with pytest.raises(InputError, match="seeds must be a non-empty sequence of ints"):
        compare_under_realism(robot, seeds=seeds)


@pytest.mark.parametrize("substeps", [1, 3])
def test_the_one_arm_direct_aba_path_is_the_wrapper_path_bit_for_bit(robot, monkeypatch, substeps):
    # One arm calls pin.aba on 1-D rows (as the ideal tick); it must be the (B, n) path's bits.
    from armfuzzy.control.controllers import make_controller

    sc = get_scenario("realistic", robot).with_(duration=0.2)

    def run():
        ctrl = make_controller("afsmc", robot, sc.reference)
        return simulate(
            robot, ctrl, sc.duration, np.zeros(3), disturbance=sc.disturbance,
            realism=sc.realism, substeps=substeps,
        )  # fmt: skip

    direct = run()
    monkeypatch.setattr(RobotModel, "_aba_one", lambda self: None)
    wrapped = run()
    for a, b in ((direct.q, wrapped.q), (direct.v, wrapped.v), (direct.tau, wrapped.tau)):
        np.testing.assert_array_equal(a, b)
