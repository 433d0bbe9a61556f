"""Closed-loop controllers on the thesis scenarios."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from armfuzzy import InputError, RobotModel, SimulationDiverged
from armfuzzy import metrics as mx
from armfuzzy.control.controllers import CONTROLLERS, SMC, make_controller
from armfuzzy.control.trajectories import SampledReference, high_speed, pick_and_place
from armfuzzy.sim.simulate import simulate
from armfuzzy.studies.experiment import run_scenario
from armfuzzy.studies.scenarios import SCENARIOS as ALL_SCENARIOS
from armfuzzy.studies.scenarios import get_scenario

# The ideal plant's scenarios: realism has its own bounds (tests/test_realism.py).
SCENARIOS = tuple(s for s in ALL_SCENARIOS if s != "realistic")


@pytest.fixture(scope="module")
def runs(robot):
    """Every controller on every scenario, once for the module."""
    return {(c, s): run_scenario(c, s, robot) for c in CONTROLLERS for s in SCENARIOS}


def test_reference_derivatives_are_consistent():
    for ref in (high_speed(), pick_and_place()):
        t = np.linspace(0.1, 11.9, 200)
        h = 1e-5
        q, v, a = ref.sample(t)
        qp, vp, _ = ref.sample(t + h)
        qm, vm, _ = ref.sample(t - h)
        np.testing.assert_allclose(v, (qp - qm) / (2 * h), atol=1e-6 * max(1, np.abs(v).max()))
        np.testing.assert_allclose(a, (vp - vm) / (2 * h), atol=1e-5 * max(1, np.abs(a).max()))
    q0, _, _ = pick_and_place()(0.0)
    assert q0[0] == pytest.approx(1 + np.tanh(10.0))  # ~2 rad from q(0) = 0: a reaching phase


def test_equivalent_control_matches_documented_formula(robot, rng):
    """tau_eq = M(q)[a_d + (Kp ed + Ki e)/Kd] + C v + g, recomputed with RNEA (not CRBA)."""
    kp, ki, kd = np.array([3.0, 5.0, 7.0]), np.array([0.5, 1.0, 2.0]), np.array([1.0, 2.0, 0.5])
    ctrl = SMC(robot, high_speed(), kp=kp, ki=ki, kd=kd, k=0.0)
    for _ in range(50):
        q, v = rng.uniform(-2, 2, (1, 3)), rng.uniform(-2, 2, (1, 3))
        t = rng.uniform(0, 6)
        state = ctrl.initial_state(0.0, q, v)
        state["int_e"] = rng.uniform(-0.1, 0.1, (1, 3))
        tau, _, sig = ctrl.step(t, q, v, state)
        qd, vd, ad = high_speed()(t)
        e, ed = qd - q[0], vd - v[0]
        expected = robot.inverse_dynamics(q[0], v[0], ad + (kp * ed + ki * e) / kd)
        np.testing.assert_allclose(tau[0], expected, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(sig["s"][0], ed + kp * e + ki * state["int_e"][0], atol=1e-15)


def test_equivalent_control_alone_tracks_to_discretisation_accuracy(robot):
    """True model, no disturbance, zero initial error: the computed-torque part alone tracks;
    the residual is the zero-order hold's O(dt) error, and halves with dt."""
    errors = []
    for dt in (1e-3, 5e-4):
        ctrl = SMC(robot, high_speed(), k=0.0, dt=dt)
        res = simulate(robot, ctrl, 6.0, np.zeros(3), dt=dt)
        errors.append(np.abs(res.e).max())
    assert errors[0] < 1e-3  # measured 6.1e-4 rad against a 2 rad, pi^2 rad/s^2 reference
    assert 1.8 < errors[0] / errors[1] < 2.2, errors


@pytest.mark.parametrize("name", ["smc", "fsmc", "afsmc", "asmc"])
def test_lyapunov_function_decreases_outside_boundary_layer(robot, name):
    """V = 1/2 s^T M s decreases at every tick while |s| is outside the boundary layer, with
    Disturbance II (30 N m) below the switching gain and a 0.4 rad initial error. Sign-based SMC
    at 1 kHz chatters in a band |s| ~ K dt / lambda_min(M) = 0.15 rad/s; its layer is 3x that."""
    scenario = get_scenario("disturbance-2").with_(q0=np.array([0.4, -0.3, 0.2]))
    res = run_scenario(name, scenario, robot)
    s = res.signal("s")
    V = 0.5 * np.einsum("ti,tij,tj->t", s, robot.mass(res.q), s)
    lam_min = np.linalg.eigvalsh(robot.mass(res.q)).min()
    layer = 3 * 5750 * 1e-3 / lam_min if name == "smc" else 0.01
    outside = np.abs(s[:-1]).max(axis=1) > layer
    assert outside.sum() > 100  # there is a reaching phase to check
    assert np.all(np.diff(V)[outside] < 0)
    assert V[-1] < 1e-3 * V[0]


# Tracking bounds (rad) a reviewer would call tracking: (final = max |e| over the last second,
# rms over the whole run). Pick-and-place starts 2 rad off, so its rms includes the reaching.
BOUNDS = {
    "smc": (2e-3, 1e-2),
    "fsmc": (2e-3, 1e-2),
    "afsmc": (2e-3, 1e-2),
    "asmc": (2e-3, 1e-2),
    "pid": (2e-2, 2e-2),
    "ctc": (2e-3, 1e-2),
}
PICK_AND_PLACE_RMS = 0.35


@pytest.mark.slow
@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_each_controller_tracks_each_scenario(runs, controller, scenario):
    res = runs[(controller, scenario)]
    final_bound, rms_bound = BOUNDS[controller]
    last_second = res.t >= res.t[-1] - 1.0
    assert np.abs(res.e[last_second]).max() < final_bound
    rms = float(mx.rmse(res))
    assert rms < (PICK_AND_PLACE_RMS if scenario == "pick-and-place" else rms_bound)
    assert np.all(np.isfinite(res.tau))


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["disturbance-1", "disturbance-2", "payload"])
def test_fuzzy_controllers_chatter_less_than_smc(runs, scenario, capsys):
    chat = {c: float(mx.chattering(runs[(c, scenario)])) for c in ("smc", "fsmc", "afsmc")}
    assert chat["fsmc"] < 0.01 * chat["smc"]
    assert chat["afsmc"] < 0.01 * chat["smc"]
    itae = {c: float(mx.itae(runs[(c, scenario)])) for c in ("smc", "fsmc", "afsmc")}
    with capsys.disabled():
        order = " < ".join(sorted(itae, key=itae.get))
        print(f"\n[{scenario}] ITAE ordering: {order}  {itae}  chattering {chat}")


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["fsmc", "afsmc", "pid", "ctc"])
def test_halving_the_step_changes_itae_by_at_most_one_percent(robot, controller):
    """On pick-and-place, where the error is physics (a 2 rad reaching phase), not sampling.
    (On high-speed the smooth controllers track to ~1e-4 rad and that residual *is* the
    zero-order-hold error, so its ITAE halves with dt by construction.)"""
    coarse = mx.itae(run_scenario(controller, "pick-and-place", robot, dt=1e-3))
    fine = mx.itae(run_scenario(controller, "pick-and-place", robot, dt=5e-4))
    assert abs(fine / coarse - 1) <= 0.01


def test_deterministic(robot):
    a = run_scenario("afsmc", "disturbance-1", robot)
    b = run_scenario("afsmc", "disturbance-1", robot)
    for key in ("q", "v", "tau"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    for key in a.signals:
        np.testing.assert_array_equal(a.signals[key], b.signals[key])


@pytest.mark.slow
def test_controller_states_are_recorded(runs):
    res = runs[("afsmc", "high-speed")]
    for key in ("state.int_e", "state.s_prev", "state.sdot", "K_f", "s", "u_f", "q_d"):
        assert res.signal(key).shape == res.q.shape, key
    assert res.signal("K_f").min() >= 4000 and res.signal("K_f").max() <= 7500


def test_payload_changes_the_plant_only(robot):
    res = run_scenario("ctc", "payload", robot)
    nominal = run_scenario("ctc", "high-speed", robot)
    early = res.t < 2.0
    np.testing.assert_array_equal(res.q[early], nominal.q[early])
    assert np.abs(res.e[(res.t > 2.1) & (res.t < 4)]).max() > 10 * np.abs(nominal.e).max()
    np.testing.assert_allclose(robot.link_masses, [10, 10, 10])


def test_user_reference_sampled(robot):
    t = np.linspace(0, 3, 301)
    q = 0.5 * np.sin(t)[:, None] * np.ones(3)
    ref = SampledReference(t, q)
    sc = get_scenario("high-speed").with_(reference=ref, duration=3.0)
    res = run_scenario("fsmc", sc, robot)
    assert np.abs(res.e[-500:]).max() < 2e-3


def test_unknown_names_list_the_valid_ones(robot):
    with pytest.raises(
        InputError, match="unknown controller 'lqr'; valid: smc, fsmc, afsmc, asmc, pid, ctc"
    ):
        run_scenario("lqr", "high-speed", robot)
    with pytest.raises(
        InputError, match="unknown scenario 'moon'; valid: high-speed, pick-and-place"
    ):
        run_scenario("smc", "moon", robot)
    with pytest.raises(InputError, match="unknown gain 'lambda' for smc"):
        make_controller("smc", robot, high_speed(), {"lambda": 1.0})


@pytest.mark.parametrize(
    "gains, match",
    [
        ({"kp": [1.0, 2.0]}, "gain kp must be a scalar, \\(3,\\) or \\(batch, 3\\)"),
        ({"kp": [1.0, -2.0, 1.0]}, "gain kp must be >= 0"),
        ({"ki": [1.0, np.nan, 1.0]}, "gain ki must be finite"),
        ({"kd": 0.0}, "gain kd must be > 0"),
        ({"k": np.inf}, "gain k must be finite"),
    ],
)
def test_bad_gains(robot, gains, match):
    with pytest.raises(InputError, match=match):
        make_controller("smc", robot, high_speed(), gains)


def test_diverging_run_stops_with_time_and_state(robot):
    with pytest.raises(SimulationDiverged, match=r"diverged at t = [0-9.]+ s .* q = \["):
        run_scenario("pid", "high-speed", robot, {"kd": 1e8})


@pytest.mark.slow
def test_cli_errors_are_one_line_without_traceback(tmp_path):
    for argv in (
        ["simulate", "--controller", "lqr", "--scenario", "high-speed"],
        ["simulate", "--controller", "smc", "--scenario", "moon"],
        [
            "simulate",
            "--controller",
            "smc",
            "--scenario",
            "payload",
            "--gains",
            str(tmp_path / "missing.json"),
        ],
    ):
        out = subprocess.run(
            [sys.executable, "-m", "armfuzzy.cli", *argv], capture_output=True, text=True
        )
        assert out.returncode != 0
        assert out.stderr.count("\n") == 1 and out.stderr.startswith("armfuzzy: error:"), out.stderr
        assert "Traceback" not in out.stderr


@pytest.mark.slow
def test_cli_simulate_json_and_gains_file(tmp_path):
    gains = tmp_path / "g.json"
    gains.write_text(
        json.dumps({"controller": "smc", "gains": {"k": 3000.0, "boundary_layer": 0.05}})
    )
    plot = tmp_path / "p.png"
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "armfuzzy.cli",
            "simulate",
            "--controller",
            "smc",
            "--scenario",
            "disturbance-2",
            "--gains",
            str(gains),
            "--json",
            "--plot",
            str(plot),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    doc = json.loads(out.stdout)
    assert doc["indices"]["itae"] > 0 and plot.stat().st_size > 10_000
    # the boundary layer removes SMC's chattering
    assert doc["indices"]["chattering"] < 1e6


def test_adaptive_smc_update_law_recomputed(robot):
    """K_hat follows K(k+1) = clip(K + dt (gamma (|s| - delta)+ - leak (K - K_min))) from the
    recorded s, grows under Disturbance I and relaxes after it, within its bounds."""
    g = {"gamma": 2e5, "dead_zone": 0.002, "leak": 0.2, "k0": 1000.0, "k_min": 0.0, "k_max": 7500.0}
    res = run_scenario("asmc", "disturbance-1", robot, g)
    k = res.signal("state.k_hat")
    s = res.signal("s")
    dt = res.dt
    expected = np.clip(
        k[:-1] + dt * (2e5 * np.maximum(np.abs(s[:-1]) - 0.002, 0) - 0.2 * k[:-1]), 0.0, 7500.0
    )
    np.testing.assert_allclose(k[1:], expected, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(res.signal("K_hat"), k)
    assert k.max() > 1500 and k.min() >= 0 and k.max() <= 7500
    quiet = run_scenario("asmc", "high-speed", robot, g).signal("state.k_hat")
    assert quiet[-1].max() < k[-1].max()  # without the disturbance the gain stays lower


@pytest.mark.parametrize(
    "gains, match",
    [
        ({"gamma": 0.0}, "gain gamma must be > 0"),
        ({"k_min": 8000.0}, "need k_min <= k0 <= k_max"),
        ({"dead_zone": -1.0}, "gain dead_zone must be >= 0"),
        ({"boundary_layer": 0.0}, "gain boundary_layer must be > 0"),
    ],
)
def test_adaptive_smc_bad_parameters(robot, gains, match):
    with pytest.raises(InputError, match=match):
        make_controller("asmc", robot, high_speed(), gains)


def test_afsmc_supervisor_universes_are_gains():
    """universe_e / universe_edot scale a preset supervisor's inputs: the same K_f as the
    preset built with input scales 0.01 / u by hand, for a scalar and a per-joint range."""
    from armfuzzy.control.controllers import AFSMC
    from armfuzzy.control.rules import afsmc_supervisor

    robot = RobotModel()
    ref = get_scenario("high-speed").reference
    e = np.array([[1e-4, -3e-4, 2e-3]])
    ed = np.array([[-2e-3, 5e-4, 1e-4]])
    for lo, hi in ((4000.0, 7500.0), ([4000.0, 3000.0, 2000.0], [7500.0, 6000.0, 5000.0])):
        ctrl = AFSMC(robot, ref, kf_min=lo, kf_max=hi, universe_e=1e-3, universe_edot=4e-3)
        by_hand = afsmc_supervisor(
            "amer2011",
            gain_range=(lo, hi) if np.ndim(lo) == 0 else (0.0, 1.0),
            scale_e=0.01 / 1e-3,
            scale_edot=0.01 / 4e-3,
        )
        want = by_hand(e, ed)
        if np.ndim(lo):
            want = np.asarray(lo) + (np.asarray(hi) - np.asarray(lo)) * want
        _, extra = ctrl.switching(np.zeros((1, 3)), np.zeros((1, 3)), e, ed, {})
        np.testing.assert_array_equal(extra["K_f"], want)
        default = AFSMC(robot, ref, kf_min=lo, kf_max=hi)
        _, base = default.switching(np.zeros((1, 3)), np.zeros((1, 3)), e, ed, {})
        assert not np.array_equal(base["K_f"], extra["K_f"])  # the universe changed K_f


@pytest.mark.parametrize(
    ("gains", "match"),
    [
        ({"universe_e": 0.0}, "universe_e"),
        ({"universe_edot": -1e-3}, "universe_edot"),
        ({"universe_e": [1e-3, 1e-3, 1e-3]}, "universe_e"),
        ({"universe_e": "wide"}, "universe_e"),
    ],
)
def test_afsmc_bad_universes_are_named(gains, match):
    from armfuzzy.core.errors import InputError

    with pytest.raises(InputError, match=match):
        make_controller("afsmc", RobotModel(), get_scenario("high-speed").reference, gains)


def test_afsmc_universes_with_a_user_supervisor_are_refused():
    from armfuzzy.control.controllers import AFSMC
    from armfuzzy.control.rules import afsmc_supervisor
    from armfuzzy.core.errors import InputError

    with pytest.raises(InputError, match="keeps its own"):
        AFSMC(RobotModel(), get_scenario("high-speed").reference,
              supervisor=afsmc_supervisor(), universe_e=1e-3)  # fmt: skip


def test_afsmc_k_f_range_per_arm_of_a_batch():
    """kf_min / kf_max given per arm ``(B, n)`` make a batch (they were left out of batch_size,
    so the run failed on a broadcast); each arm runs as it would alone."""
    robot = RobotModel()
    ref = get_scenario("high-speed").reference
    lo = np.array([[4000.0] * 3, [3000.0] * 3])
    ctrl = make_controller("afsmc", robot, ref, {"kf_min": lo})
    assert ctrl.batch_size == 2
    both = simulate(robot, ctrl, 0.3, np.zeros((2, 3)), record=("K_f",))
    for arm in range(2):
        alone = simulate(
            robot, make_controller("afsmc", robot, ref, {"kf_min": lo[arm]}), 0.3, np.zeros(3),
            record=("K_f",),
        )  # fmt: skip
        # To rounding: the batch's ABA is Pinocchio's pool, the lone arm's pin.aba.
        np.testing.assert_allclose(both.signals["K_f"][:, arm], alone.signals["K_f"], rtol=1e-12)
    assert not np.allclose(both.signals["K_f"][:, 0], both.signals["K_f"][:, 1])
