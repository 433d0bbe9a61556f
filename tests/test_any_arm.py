"""Any arm, real actuators: the UR5 and the Panda (example-robot-data) with every controller's
robot-sized defaults stay inside their effort, position and velocity limits; user gains arrive
unchanged on arms of 1, 2 and 7 joints; the thesis arm's results do not move."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import armfuzzy as af
from armfuzzy.core.errors import ArmfuzzyWarning
from armfuzzy.sim.metrics import compute_indices, limit_report, rmse
from armfuzzy.studies.scenarios import get_scenario
from armfuzzy.studies.tuning import tune

ACCEPTANCE_SCENARIOS = ("disturbance-1", "payload", "rest-to-rest")
GOLDEN = Path(__file__).parent / "data" / "thesis_indices_v0.1.json"


@pytest.fixture(scope="module")
def arms():
    return {name: af.robots.load(name) for name in ("ur5", "panda")}


@pytest.mark.slow
@pytest.mark.parametrize("tool_kg", [0.0, 2.0], ids=["bare", "2kg-tool"])
@pytest.mark.parametrize("scenario", ACCEPTANCE_SCENARIOS)
@pytest.mark.parametrize("arm_name", ["ur5", "panda"])
def test_every_controller_within_the_limits(arms, arm_name, scenario, tool_kg):
    arm = arms[arm_name]
    sc = get_scenario(scenario, arm)
    if tool_kg:
        sc = sc.with_(payload=af.Payload(arm.tool_frame, tool_kg))
    failures = []
    for controller in af.CONTROLLERS:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ArmfuzzyWarning)
            res = af.run_scenario(controller, sc, arm)  # raises if it diverges
        report = limit_report(res)
        assert res.limits.saturating  # a real arm saturates at its effort limits
        assert np.all(report["peak_tau"] <= arm.effort_limit)
        left = [str(w.message) for w in caught if issubclass(w.category, ArmfuzzyWarning)]
        error = float(rmse(res))
        if (
            error >= 0.05
            or left
            or np.any(report["position_violation"] > 0)
            or np.any(report["velocity_violation"] > 0)
        ):
            failures.append((controller, round(error, 4), left))
    assert failures == []


def test_robot_defaults_are_sized_from_the_robot(arms):
    ur5, panda = arms["ur5"], arms["panda"]
    for arm in (ur5, panda):
        sc = get_scenario("disturbance-1", arm)
        smc = af.default_gains("smc", arm, sc.reference)
        k = np.asarray(smc["k"])
        # Within each joint's own effort limit: the 5750 N m thesis value is gone.
        assert np.all(k <= arm.effort_limit + 1e-12) and np.all(k > 0)
        # The rated payload's model error raises FSMC's K_f (Panda: its 3 kg datasheet rating);
        # sign-based SMC's K keeps the bare arm's chattering budget.
        unrated = arm.copy()
        unrated.payload_rating = 0.0
        kf = np.asarray(af.default_gains("fsmc", arm, sc.reference)["kf"])
        bare = np.asarray(af.default_gains("fsmc", unrated, sc.reference)["kf"])
        assert np.all(kf >= bare - 1e-12) and np.any(kf > bare)
        np.testing.assert_array_equal(k, af.default_gains("smc", unrated, sc.reference)["k"])
        afsmc = af.default_gains("afsmc", arm, sc.reference)
        np.testing.assert_allclose(afsmc["kf_min"], 0.7 * kf)
        np.testing.assert_allclose(afsmc["kf_max"], 1.3 * kf)
    # The wrist gets a smaller gain than the shoulder on both arms.
    k5 = np.asarray(af.default_gains("smc", ur5)["k"])
    assert k5[5] < k5[0]


def test_thesis_arm_keeps_the_thesis_preset(robot):
    for name in af.CONTROLLERS:
        assert af.default_gains(name, robot) == dict(af.REGISTRY[name].thesis_defaults)


@pytest.mark.slow
def test_thesis_indices_unchanged(robot):
    """Every index of every controller on every thesis scenario, against the values the package
    gave before this change (tests/data/thesis_indices_v0.1.json, from commit 1b97ba4): within
    1 % (they are in fact bit-identical today)."""
    golden = json.loads(GOLDEN.read_text())
    for key, expected in golden.items():
        controller, scenario = key.split("/")
        got = compute_indices(af.run_scenario(controller, scenario, robot))
        for index, value in expected.items():
            assert got[index] == pytest.approx(value, rel=0.01), (key, index)


def _one_joint():
    return af.RobotModel(locked_joints=["joint2", "joint3"])


ARMS = {
    "1-joint": _one_joint,
    "2-joint": lambda: af.robots.load("double_pendulum"),
    "7-joint": lambda: af.robots.load("panda"),
}


@pytest.mark.parametrize("arm_name", list(ARMS))
@pytest.mark.parametrize("controller", ["smc", "fsmc", "afsmc", "asmc", "pid", "ctc"])
def test_user_gains_arrive_unchanged(arm_name, controller):
    arm = ARMS[arm_name]()
    n = arm.n
    ref = get_scenario("high-speed", arm).reference
    kp = np.linspace(1.0, 2.0, n) * (1000.0 if controller in ("pid", "ctc") else 10.0)
    ctrl = af.make_controller(controller, arm, ref, {"kp": kp.tolist()})
    np.testing.assert_array_equal(ctrl.kp, kp)
    batch = np.vstack([kp, 2 * kp, 3 * kp])
    ctrl = af.make_controller(controller, arm, ref, {"kp": batch})
    np.testing.assert_array_equal(ctrl.kp, batch)
    with pytest.raises(af.InputError, match=rf"gain kp must be a scalar, \({n},\)"):
        af.make_controller(controller, arm, ref, {"kp": [1.0] * (n + 1)})


@pytest.mark.parametrize("arm_name", list(ARMS))
def test_tune_runs_on_any_joint_count(arm_name):
    arm = ARMS[arm_name]()
    sc = get_scenario("disturbance-1", arm).with_(duration=0.2)
    result = tune("ctc", sc, arm, n_particles=3, iters=2, seed=1, warm_start=True)
    assert len(result.best_position) == 3 * arm.n
    assert np.isfinite(result.best_cost)
    costs = np.array(result.iteration_costs[0])
    assert np.unique(costs).size > 1  # each particle's own gains were evaluated


def test_panda_loads_with_seven_joints_and_starts_inside_its_limits(arms):
    panda = arms["panda"]
    assert panda.n == 7
    for name in af.scenarios.SCENARIOS:
        sc = get_scenario(name, panda)
        q0, _ = sc.initial_state(panda.n)
        assert np.all(q0 >= panda.position_lower) and np.all(q0 <= panda.position_upper), name


@pytest.fixture
def registered_gpd():
    """The examples' gravity-compensated PD registered for one test, then removed."""
    import sys

    from armfuzzy.control import controllers

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    try:
        from custom_controller import SPEC
    finally:
        sys.path.pop(0)
    saved = dict(controllers.REGISTRY)
    af.register(SPEC)
    yield SPEC
    controllers.REGISTRY.clear()
    controllers.REGISTRY.update(saved)


def test_a_registered_controller_is_known_everywhere(registered_gpd, tmp_path, arms, capsys):
    from armfuzzy import cli
    from armfuzzy.control.gains import load_gains, save_gains
    from armfuzzy.report.plotting import controller_colour

    assert "gpd" in af.CONTROLLERS
    assert controller_colour("gpd") == registered_gpd.colour
    panda = arms["panda"]
    sc = get_scenario("disturbance-1", panda).with_(duration=0.2)
    runs = af.compare(sc, ("gpd", "ctc"), panda)
    assert set(runs) == {"gpd", "ctc"}
    result = tune("gpd", sc, panda, n_particles=3, iters=2, seed=0)
    assert sorted(result.best_gains) == ["kd", "kp"] and len(result.best_position) == 14
    assert result.settings["variables"][:2] == ["kp1", "kd1"]
    path = save_gains(tmp_path / "gpd.json", "gpd", result.best_gains)
    assert load_gains(path, "gpd")["kp"] == result.best_gains["kp"]
    # The CLI's choices come from the registry at parse time.
    argv = ["simulate", "--controller", "gpd", "--scenario", "rest-to-rest", "--robot", "panda"]
    assert cli.main([*argv, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["controller"] == "gpd" and len(doc["indices"]["peak_tau"]) == 7


@pytest.mark.slow
@pytest.mark.parametrize("arm_name", af.robots.names())
def test_every_shipped_robot_runs_disturbance_1(arm_name):
    """Every robot armfuzzy names completes disturbance-1 with every controller's defaults:
    no divergence, finite results, RMS error below 0.05 rad for the sliding controllers and CTC
    (PID, the model-free baseline, is reported, not bounded: 0.0002-0.13 rad measured, the
    worst on the xarm7 with its declared friction).

    The plant carries the joint friction the file declares. On the xarm7 (Coulomb 1 N m on a
    wrist of 1.4e-4 kg m² effective inertia) CTC, whose model knows no friction and whose
    feedback scales with the inertia, is reported, not bounded (0.30 rad); the sliding
    controllers' switching gains carry the declared friction (sizing) and track."""
    arm = af.robots.load(arm_name)
    sc = get_scenario("disturbance-1", arm)
    for controller in af.CONTROLLERS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ArmfuzzyWarning)
            res = af.run_scenario(controller, sc, arm)
        assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.tau))
        if controller == "ctc" and arm_name == "xarm7":
            continue
        if controller != "pid":
            assert float(rmse(res)) < 0.05, (arm_name, controller, float(rmse(res)))
