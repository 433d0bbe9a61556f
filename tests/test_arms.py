"""Arms as they come: vendor-file quirks load with a warning (refused when strict), MJCF arms
through Pinocchio checked against MuJoCo, what the file declares (friction, effort="0", the
tool frame) used or named, joint units, and the CLI's loading options."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from armfuzzy import (
    ArmfuzzyWarning,
    InputError,
    JointFriction,
    OpenLoop,
    Realism,
    RobotModel,
    URDFError,
    robots,
    simulate,
)
from armfuzzy.cli import main
from armfuzzy.robot.urdf import TRIANGLE_TOLERANCE

DATA = Path(__file__).parent / "data"
MJCF = DATA / "mjcf_arm4.xml"

_ARM = """<?xml version="1.0"?>
<robot name="quirks">
  <link name="base">{base_inertial}</link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="{effort1}" velocity="5"/>{dynamics1}
  </joint>
  <link name="l1">
    <inertial><origin xyz="0.2 0 0"/><mass value="2"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/></inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.4 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="7" velocity="3"/>{dynamics2}
  </joint>
  <link name="l2">
    <inertial><origin xyz="0.15 0.02 0"/><mass value="1"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    {visual2}
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="l2"/><child link="{tip}"/><origin xyz="0.3 0 0"/>
  </joint>
  <link name="{tip}">{tip_inertial}</link>
</robot>
"""
_MASSLESS_WITH_INERTIA = (
    '<inertial><mass value="0"/>'
    '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>'
)


def _arm(tmp_path: Path, **changes) -> Path:
    fields = {
        "base_inertial": "",
        "effort1": "11",
        "dynamics1": "",
        "dynamics2": "",
        "ixx": "0.01",
        "visual2": "",
        "tip": "tool",
        "tip_inertial": "",
    }
    fields.update(changes)
    path = tmp_path / "arm.urdf"
    path.write_text(_ARM.format(**fields))
    return path


def _load_warning(path, **kwargs) -> tuple[RobotModel, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        arm = RobotModel(path, **kwargs)
    return arm, [str(w.message) for w in caught if issubclass(w.category, ArmfuzzyWarning)]


# ------------------------------------------------------------------ quirks of vendor files
@pytest.mark.parametrize(
    "changes, words",
    [
        (
            {"base_inertial": _MASSLESS_WITH_INERTIA},
            ["link 'base'", "mass 0 kg", "0.001", "fixed base", "no effect"],
        ),
        (
            {"tip_inertial": _MASSLESS_WITH_INERTIA},
            ["link 'tool'", "mass 0 kg", "fixed to link 'l2'", "merged"],
        ),
        # Principal moments 0.03, 0.03, 0.07: 0.03 + 0.03 falls short of 0.07 by 14.3 % of it.
        ({"ixx": "0.07"}, ["link 'l1'", "triangle inequality", "14.3%", "loaded as given"]),
        (
            {
                "visual2": '<visual><geometry><mesh filename="package://gone/l2.stl"/></geometry>'
                "</visual>"
            },
            ["link 'l2'", "package://gone/l2.stl", "not found", "animations draw"],
        ),
    ],
    ids=["massless-base", "massless-fixed-link", "triangle", "missing-mesh"],
)
def test_a_quirk_loads_with_one_warning_and_strict_refuses_it(tmp_path, changes, words):
    path = _arm(tmp_path, **changes)
    arm, messages = _load_warning(path)
    assert arm.n == 2
    assert len(messages) == 1, messages
    for word in words:
        assert word in messages[0], (word, messages[0])
    assert str(path) in messages[0]
    with pytest.raises(URDFError) as info:
        RobotModel(path, strict=True)
    assert words[0] in str(info.value)


def test_the_quirk_loaded_is_exactly_what_pinocchio_builds(tmp_path):
    # Loaded as given: the same M(q) as Pinocchio's own model of the file.
    path = _arm(tmp_path, ixx="0.07", tip_inertial=_MASSLESS_WITH_INERTIA)
    arm, _ = _load_warning(path)
    model = pin.buildModelFromUrdf(str(path))
    q = np.array([0.3, -0.7])
    np.testing.assert_allclose(arm.mass(q), pin.crba(model, model.createData(), q), rtol=1e-14)


def test_missing_mesh_is_left_out_of_the_visual_model_and_the_rest_drawn(tmp_path):
    (tmp_path / "pkg" / "meshes").mkdir(parents=True)
    (tmp_path / "pkg" / "meshes" / "l1.stl").write_text("solid x\nendsolid x\n")
    visual = (
        '<visual><geometry><mesh filename="package://gone/l2.stl"/></geometry></visual>'
        '<visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual>'
    )
    arm, messages = _load_warning(_arm(tmp_path, visual2=visual))
    assert len(messages) == 1
    geometry = arm.visual_model
    assert geometry is not None and geometry.ngeoms == 1  # the box, not the missing mesh


def test_beyond_the_triangle_tolerance_is_refused(tmp_path):
    # ixx 0.1 against 0.03 + 0.03: 40 % of the largest moment, beyond TRIANGLE_TOLERANCE.
    assert TRIANGLE_TOLERANCE < 0.4
    with pytest.raises(URDFError, match=r"link 'l1'.*40\.0%.*beyond the 25% tolerance"):
        RobotModel(_arm(tmp_path, ixx="0.1"))


def test_a_moving_link_with_no_mass_but_inertia_is_refused_either_way(tmp_path):
    text = _arm(tmp_path).read_text().replace('<mass value="1"/>', '<mass value="0"/>')
    path = tmp_path / "moving.urdf"
    path.write_text(text)
    with pytest.raises(URDFError, match=r"link 'l2'.*moving link with no mass"):
        RobotModel(path)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda m: _set_inertia(m, 2, mass=-1.0), "negative mass"),
        (lambda m: _set_inertia(m, 1, mass=float("nan")), "non-finite mass"),
        (lambda m: _set_inertia(m, 2, rotational=np.diag([0.01, -0.02, 0.01])), "not positive"),
        (lambda m: _set_range(m, 0, 1.0, -1.0), "inverted position range"),
    ],
    ids=["negative-mass", "nan-mass", "non-psd-inertia", "inverted-range"],
)
def test_impossible_physics_is_refused_on_the_model_and_wrapper_paths(tmp_path, edit, match):
    model = pin.buildModelFromUrdf(str(_arm(tmp_path)))
    edit(model)
    with pytest.raises(URDFError, match=match):
        RobotModel(model, "tool")
    wrapper = pin.RobotWrapper(model)
    with pytest.raises(URDFError, match=match):
        RobotModel(wrapper, "tool")


def _set_inertia(model, j, mass=None, rotational=None):
    # From dynamic parameters: Pinocchio's Inertia constructor refuses what is tested here.
    old = model.inertias[j]
    m = old.mass if mass is None else mass
    rot = old.inertia if rotational is None else rotational
    about_origin = rot - m * pin.skew(old.lever) @ pin.skew(old.lever)
    i = about_origin
    params = [m, *(m * old.lever), i[0, 0], i[0, 1], i[1, 1], i[0, 2], i[1, 2], i[2, 2]]
    model.inertias[j] = pin.Inertia.FromDynamicParameters(np.array(params))


def _set_range(model, i, lower, upper):
    lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    lo[i], hi[i] = lower, upper
    model.lowerPositionLimit, model.upperPositionLimit = lo, hi


# ------------------------------------------------------------------ what the file declares
def test_effort_zero_is_stated_once_and_read_as_no_limit(tmp_path):
    arm, messages = _load_warning(_arm(tmp_path, effort1="0"))
    assert len(messages) == 1
    assert 'effort="0" on j1' in messages[0] and "no limit declared" in messages[0]
    assert arm.effort_limit[0] == np.inf and arm.effort_limit[1] == 7.0


def test_a_default_tool_frame_is_announced_and_an_explicit_one_is_not(tmp_path):
    path = _arm(tmp_path, tip="flange")
    arm, messages = _load_warning(path)
    assert arm.tool_frame == "flange"
    assert len(messages) == 1 and "'flange'" in messages[0] and "tool_frame=" in messages[0]
    assert _load_warning(path, tool_frame="flange")[1] == []
    assert _load_warning(_arm(tmp_path))[1] == []  # a frame named "tool" is the convention


def test_declared_damping_and_friction_are_the_plants_friction(tmp_path):
    path = _arm(tmp_path, dynamics1='<dynamics damping="0.8" friction="0.3"/>')
    arm = RobotModel(path)
    np.testing.assert_array_equal(arm.joint_damping, [0.8, 0.0])
    np.testing.assert_array_equal(arm.joint_friction, [0.3, 0.0])
    q0, zero = np.array([0.2, 0.4]), OpenLoop(lambda t, q, v: np.zeros(2))
    declared = simulate(arm, zero, 0.3, q0, v0=np.array([2.0, 0.0]))
    plain = RobotModel(path, joint_friction="ignore")
    assert not plain.joint_damping.any() and not plain.joint_friction.any()
    from armfuzzy.sim.simulate import plant_friction

    stated = plant_friction(arm, None, 1e-3).friction
    np.testing.assert_array_equal(stated.viscous, [0.8, 0.0])
    np.testing.assert_array_equal(stated.coulomb, [0.3, 0.0])
    same = simulate(plain, zero, 0.3, q0, v0=np.array([2.0, 0.0]), realism=Realism(friction=stated))
    np.testing.assert_array_equal(declared.q, same.q)
    ideal = simulate(plain, zero, 0.3, q0, v0=np.array([2.0, 0.0]))
    # Friction slows joint 1 (its speed falls faster than on the frictionless arm).
    assert abs(declared.v[-1, 0]) < abs(ideal.v[-1, 0]) - 0.1
    # A realism that sets its own friction keeps it.
    own = Realism(friction=JointFriction(viscous=5.0))
    assert plant_friction(arm, own, 1e-3) is own


def test_stiff_declared_damping_raises_the_substeps_instead_of_diverging(tmp_path):
    # 200 N m s/rad on joint 2's ~0.03 kg m^2: a decay rate of ~7000 1/s, beyond what RK4
    # steps of 1 ms integrate stably.
    arm = RobotModel(_arm(tmp_path, dynamics2='<dynamics damping="200"/>'))
    zero = OpenLoop(lambda t, q, v: np.zeros(2))
    with pytest.warns(ArmfuzzyWarning, match=r"substeps raised from 1 to \d+"):
        res = simulate(arm, zero, 0.2, np.array([0.0, 0.3]), v0=np.array([0.0, 1.0]))
    assert abs(res.v[-1, 1]) < 0.02  # creeping down under gravity: damped, not diverged
    energy = arm.energy(res.q, res.v)
    assert np.all(np.diff(energy) <= 1e-9)


def test_joint_units_name_prismatic_joints_in_metres():
    arm = RobotModel(MJCF)
    assert arm.joint_units == ("rad", "rad", "rad", "m")
    assert robots.load("ur5").joint_units == ("rad",) * 6


# ------------------------------------------------------------------ MJCF
def test_mjcf_arm_loads_with_the_limits_it_states():
    arm = RobotModel(MJCF)
    assert arm.n == 4 and arm.joint_names == ["j1", "j2", "j3", "j4"]
    assert arm.tool_frame == "tool"  # the <site name="tool">
    # j1: actuatorfrcrange 80; j2: motor gear 100 x ctrlrange 0.6; j3: 50 x 1; j4: 1 x 40 N.
    np.testing.assert_allclose(arm.effort_limit, [80.0, 60.0, 50.0, 40.0])
    assert np.all(np.isinf(arm.velocity_limit))  # MJCF states none
    np.testing.assert_allclose(arm.position_lower, [-2.9, -2.0, -2.5, 0.0])
    np.testing.assert_allclose(arm.position_upper, [2.9, 2.0, 2.5, 0.1])
    np.testing.assert_array_equal(arm.joint_damping, [0.5, 0, 0, 0])
    np.testing.assert_array_equal(arm.joint_friction, [0.2, 0, 0, 0])
    assert arm.visual_model is not None and arm.visual_model.ngeoms >= 4
    assert robots.load(str(MJCF)).n == 4


def test_mjcf_actuator_defaults_classes_and_forcerange(tmp_path):
    text = MJCF.read_text().replace(
        "<worldbody>",
        '<default><motor ctrlrange="-2 2"/><default class="strong"><motor gear="300"/>'
        "</default></default><worldbody>",
    )
    text = text.replace(
        '<motor name="m2" joint="j2" gear="100" ctrlrange="-0.6 0.6"/>',
        '<motor name="m2" joint="j2" class="strong"/>',
    ).replace(
        '<motor name="m3" joint="j3" gear="50" ctrlrange="-1 1"/>',
        '<motor name="m3" joint="j3" gear="50" forcerange="-0.5 0.5"/>',
    )
    path = tmp_path / "arm.xml"
    path.write_text(text)
    arm = RobotModel(path)
    # j2: class gear 300 x main ctrlrange 2; j3: gear 50 x min(ctrl 2, force 0.5).
    np.testing.assert_allclose(arm.effort_limit[1:3], [600.0, 25.0])


def _mujoco_model():
    import mujoco

    mj = mujoco.MjModel.from_xml_path(str(MJCF))
    # Compare the rigid-body dynamics: passive forces and limits off on MuJoCo's side.
    mj.dof_damping[:] = 0.0
    mj.dof_frictionloss[:] = 0.0
    mj.jnt_limited[:] = 0
    return mujoco, mj


def test_mjcf_dynamics_equal_mujocos_at_random_states():
    mujoco, mj = _mujoco_model()
    data = mujoco.MjData(mj)
    arm = RobotModel(MJCF)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 4)
        q[3] = rng.uniform(0.0, 0.1)
        v, tau = rng.normal(size=4), rng.normal(size=4) * 5
        data.qpos[:], data.qvel[:], data.qfrc_applied[:] = q, v, tau
        data.ctrl[:] = 0.0
        mujoco.mj_forward(mj, data)
        full = np.zeros((4, 4))
        mujoco.mj_fullM(mj, data, full)
        np.testing.assert_allclose(arm.mass(q), full, atol=1e-10)
        np.testing.assert_allclose(arm.nle(q, v), data.qfrc_bias, atol=1e-10)
        np.testing.assert_allclose(arm.forward_dynamics(q, v, tau), data.qacc, atol=1e-10)


def test_mjcf_open_loop_run_agrees_with_mujoco():
    mujoco, mj = _mujoco_model()
    mj.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    mj.opt.timestep = 1e-3
    data = mujoco.MjData(mj)
    arm = RobotModel(MJCF, joint_friction="ignore")
    q0, tau = np.array([0.3, -0.4, 0.8, 0.05]), np.array([1.0, -2.0, 0.5, 3.0])
    data.qpos[:], data.qvel[:], data.qfrc_applied[:] = q0, 0.0, tau
    for _ in range(500):
        mujoco.mj_step(mj, data)
    res = simulate(arm, OpenLoop(lambda t, q, v: tau), 0.5, q0, saturate=False)
    np.testing.assert_allclose(res.q[-1], data.qpos, atol=1e-9)
    np.testing.assert_allclose(res.v[-1], data.qvel, atol=1e-8)


def test_a_file_that_is_not_mjcf_or_urdf_is_named(tmp_path):
    path = tmp_path / "arm.xml"
    path.write_text("<robot><broken")
    with pytest.raises(URDFError, match="malformed URDF XML"):
        RobotModel(path)


# ------------------------------------------------------------------ the CLI
def test_cli_loads_with_tool_frame_lock_payload_and_strict(tmp_path, capsys):
    argv = [
        "simulate", "--robot", "panda", "--scenario", "high-speed", "--controller", "ctc",
        "--lock-joints", "panda_finger_joint1,panda_finger_joint2", "--tool-frame",
        "panda_link8", "--payload", "1.5@panda_link8", "--json",
    ]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["robot"] == "panda"
    # A bad payload and a frame that is not there are named.
    assert main([*argv[:-3], "--payload", "1.5@nowhere"]) == 2
    assert "'nowhere'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main([*argv[:-3], "--payload", "-1"])
    assert exit_.value.code == 2 and "finite and >= 0 kg" in capsys.readouterr().err
    # --strict refuses a quirk the default load warns about.
    path = _arm(tmp_path, base_inertial=_MASSLESS_WITH_INERTIA)
    args = ["simulate", "--robot", str(path), "--scenario", "high-speed", "--controller", "pid"]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "armfuzzy: warning:" in err and "link 'base'" in err and "\n  " not in err
    assert main([*args, "--strict"]) == 2
    assert "strict=True" in capsys.readouterr().err


def test_cli_runs_an_mjcf_arm(capsys):
    argv = ["simulate", "--robot", str(MJCF), "--scenario", "high-speed", "--controller", "smc"]
    assert main(argv) == 0


# ------------------------------------------------------------------ feasibility
def _payload_model(path: Path, kg: float) -> pin.Model:
    """Pinocchio's own model of the file with ``kg`` at the tool frame's origin."""
    model = pin.buildModelFromUrdf(str(path))
    frame = model.frames[model.getFrameId("tool")]
    point = pin.Inertia(kg, frame.placement.translation, np.zeros((3, 3)))
    model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + point
    return model


def test_a_reference_beyond_an_effort_limit_is_named_with_joint_ratio_and_time(tmp_path):
    from armfuzzy import Payload
    from armfuzzy.studies.scenarios import get_scenario

    path = _arm(tmp_path)
    arm = RobotModel(path)
    sc = get_scenario("high-speed", arm).with_(payload=Payload("tool", 3.0))
    report = sc.feasibility(arm)
    assert not report.feasible
    # Independently: Pinocchio's RNEA on the file's model with the point mass added.
    model = _payload_model(path, 3.0)
    data = model.createData()
    times = np.linspace(0.0, sc.duration, 400)
    need = np.array([np.abs(pin.rnea(model, data, *sc.reference(t))) for t in times]).max(0)
    np.testing.assert_allclose(report.peak_effort, need, rtol=2e-2)
    ratio = report.effort_ratio[1]
    assert ratio > 1.0
    problem = report.problems()[0]
    assert problem.startswith(f"joint 2 (j2) needs {ratio:.3g}x its effort limit at t = ")
    assert "infeasible" in str(report)
    # Without the payload the same reference is within limits.
    plain = get_scenario("high-speed", arm).feasibility(arm)
    assert plain.feasible and "within limits" in str(plain)


def test_cli_names_an_infeasible_task_before_the_run(tmp_path, capsys):
    path = _arm(tmp_path)
    argv = ["simulate", "--robot", str(path), "--scenario", "high-speed", "--controller", "pid"]
    assert main([*argv, "--payload", "3"]) == 0
    err = capsys.readouterr().err
    assert "armfuzzy: warning: high-speed is infeasible on this arm: joint 2 (j2) needs" in err
    assert main(argv) == 0
    assert "infeasible" not in capsys.readouterr().err


def test_limit_verdict_says_within_saturated_or_violated(tmp_path):
    from armfuzzy import Payload
    from armfuzzy.sim import metrics
    from armfuzzy.studies.experiment import run_scenario
    from armfuzzy.studies.scenarios import get_scenario

    arm = RobotModel(_arm(tmp_path))
    sc = get_scenario("high-speed", arm)
    assert metrics.limit_verdict(run_scenario("ctc", sc, arm)) == "within limits"
    # 1.5 kg: feasible (87 % of joint 2's limit) but CTC's transients clip; 3 kg: infeasible.
    loaded = sc.with_(payload=Payload("tool", 1.5))
    heavy = sc.with_(payload=Payload("tool", 3.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        saturated = metrics.limit_verdict(run_scenario("ctc", loaded, arm))
        unsaturated = run_scenario("ctc", heavy, arm, saturate=False)
    assert saturated.startswith("saturated ") and "(joint 2)" in saturated
    verdict = metrics.limit_verdict(unsaturated)
    assert verdict.startswith("violated: ") and "joint 2 effort" in verdict
    assert metrics.compute_indices(unsaturated)["limit_verdict"] == verdict


def test_scenario_text_says_where_the_effort_limit_is_a_stand_in(tmp_path):
    from armfuzzy.studies.scenarios import get_scenario

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        arm = RobotModel(_arm(tmp_path, effort1="0"))
    text = get_scenario("disturbance-1", arm).description
    assert "for j1, which declare none, of the stand-in rating" in text
    assert "stand-in" not in get_scenario("disturbance-1", RobotModel(_arm(tmp_path))).description


# ------------------------------------------------------------------ the rated payload
def test_rated_payload_is_declared_by_presets_and_derived_elsewhere(tmp_path):
    from armfuzzy.robot.envelope import PAYLOAD_EFFORT_FRACTION, rated_payload

    assert rated_payload(robots.load("panda")) == 3.0  # Franka's datasheet
    # The derived ratings the docstring quotes.
    for name, kg in (("panda", 2.1), ("ur5", 4.7), ("ur10", 6.7), ("xarm7", 1.8)):
        derived = rated_payload(robots.load(name, payload_rating=None))
        assert round(derived, 1) == kg, (name, derived)
    arm = RobotModel(_arm(tmp_path))
    kg = rated_payload(arm)
    # Derived: at that mass the tool's gravity torque alone takes 25 % of the tighter joint's
    # limit at one of the working configurations (checked here with Pinocchio's own RNEA).
    model = pin.buildModelFromUrdf(str(_arm(tmp_path)))
    frame = model.frames[model.getFrameId("tool")]
    model.inertias[frame.parentJoint] += pin.Inertia(
        kg, frame.placement.translation, np.zeros((3, 3))
    )
    from armfuzzy.robot.envelope import home_configuration, swing_room

    home, room = home_configuration(arm), swing_room(arm)
    worst = max(
        float(
            np.max(
                np.abs(pin.computeGeneralizedGravity(model, model.createData(), q) - arm.gravity(q))
                / arm.effort_limit
            )
        )
        for q in (home, home + room, home - room)
    )
    assert worst == pytest.approx(PAYLOAD_EFFORT_FRACTION, rel=1e-9)
    with pytest.raises(InputError, match="payload_rating"):
        RobotModel(_arm(tmp_path), payload_rating=-1.0)


@pytest.mark.slow
def test_defaults_hold_the_rated_payload_on_a_seven_joint_arm():
    """Panda + 3 kg (its rating) at the tool: every controller's defaults track each scenario
    to RMSE < 0.02 rad inside every position and velocity limit (saturation allowed)."""
    from armfuzzy import CONTROLLERS, Payload
    from armfuzzy.sim import metrics
    from armfuzzy.studies.experiment import run_scenario
    from armfuzzy.studies.scenarios import get_scenario

    arm = robots.load("panda")
    assert arm.n == 7 and arm.payload_rating == 3.0
    failures = []
    for name in ("disturbance-1", "payload", "rest-to-rest"):
        sc = get_scenario(name, arm).with_(payload=Payload(arm.tool_frame, arm.payload_rating))
        assert sc.feasibility(arm).feasible
        for controller in CONTROLLERS:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ArmfuzzyWarning)
                res = run_scenario(controller, sc, arm)
            error, verdict = float(metrics.rmse(res)), metrics.limit_verdict(res)
            if error >= 0.02 or verdict.startswith("violated"):
                failures.append((name, controller, round(error, 4), verdict))
    assert failures == []


# ------------------------------------------------------------------ units per joint type
@pytest.fixture(scope="module")
def mixed_run():
    """The MJCF arm (three hinges and a slide) tracking high-speed with FSMC."""
    from armfuzzy.studies.experiment import run_scenario
    from armfuzzy.studies.scenarios import get_scenario

    arm = RobotModel(MJCF)
    return arm, run_scenario("fsmc", get_scenario("high-speed", arm), arm)


def test_indices_of_a_mixed_arm_are_reported_per_unit_never_summed(mixed_run):
    from armfuzzy.sim import metrics

    arm, res = mixed_run
    assert res.limits.units == ("rad", "rad", "rad", "m")
    with pytest.raises(InputError, match=r"revolute \(rad\) and prismatic \(m\).*\[4\]"):
        metrics.itae(res)
    per_joint = metrics.itae(res, per_joint=True)
    indices = metrics.compute_indices(res)
    assert indices["itae"] == pytest.approx(per_joint[:3].sum(), rel=1e-12)
    assert indices["itae_m"] == pytest.approx(per_joint[3], rel=1e-12)
    rms = metrics.rmse(res, per_joint=True)
    assert indices["rmse"] == pytest.approx(np.sqrt(np.mean(rms[:3] ** 2)), rel=1e-12)
    assert indices["rmse_m"] == pytest.approx(rms[3], rel=1e-12)
    # Work is joules on either kind of joint: one total.
    assert "energy_m" not in indices
    assert indices["energy"] == pytest.approx(metrics.energy(res, per_joint=True).sum())
    from armfuzzy.report.figures import indices_table

    head = indices_table({"fsmc": indices}).splitlines()[0]
    assert "itae_m" in head and "rmse_m" in head


def test_plots_and_warnings_carry_metres_and_newtons_for_the_slide(mixed_run, tmp_path):
    import matplotlib

    from armfuzzy.report.plotting import plot_comparison, plot_joint_series

    arm, res = mixed_run
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        text = plot_comparison({"fsmc": res}, tmp_path / "c.svg", "mixed").read_text()
        series = plot_joint_series(res, "q", "q", "q [rad]", tmp_path / "q.svg").read_text()
    assert "q4 [m]" in text and "e4 [m]" in text and "q1 [rad]" in text
    assert "τ [N·m; N: 4]" in text
    assert series.count("q [m]") == 1 and series.count("q [rad]") == 3
    # A run that pushes the slide out of its range says so in metres.
    q0 = np.array([0.0, 0.0, 0.0, 0.05])
    push = OpenLoop(lambda t, q, v: np.array([0.0, 0.0, 0.0, 30.0]))
    with pytest.warns(ArmfuzzyWarning, match=r"j4 position outside \[0, 0.1\] m"):
        simulate(arm, push, 0.3, q0)


def _binary_stl(path: Path) -> None:
    """A tetrahedron as a binary STL (MuJoCo reads binary STL only)."""
    import struct

    pts = np.array([(0, 0, 0), (0.05, 0, 0), (0, 0.05, 0), (0, 0, 0.05)], dtype=float)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    body = b"".join(
        struct.pack("<12fH", 0, 0, 0, *pts[a], *pts[b], *pts[c], 0) for a, b, c in faces
    )
    path.write_bytes(b"\0" * 80 + struct.pack("<I", len(faces)) + body)


def test_mjcf_meshes_reach_the_visual_model_and_the_page(tmp_path):
    import mujoco

    (tmp_path / "meshes").mkdir()
    _binary_stl(tmp_path / "meshes" / "tet.stl")
    text = (
        MJCF.read_text()
        .replace(
            '<compiler angle="radian" autolimits="true"/>',
            '<compiler angle="radian" autolimits="true" meshdir="meshes"/>'
            '<asset><mesh name="tet" file="tet.stl"/></asset>',
        )
        .replace(
            '<geom type="box" size="0.03 0.02 0.02" contype="0" conaffinity="0"/>',
            '<geom type="mesh" mesh="tet" contype="0" conaffinity="0" mass="0"/>',
        )
    )
    path = tmp_path / "arm.xml"
    path.write_text(text)
    arm = RobotModel(path)
    meshes = [g.meshPath for g in arm.visual_model.geometryObjects]
    assert str(tmp_path / "meshes" / "tet.stl") in meshes
    assert mujoco.MjModel.from_xml_path(str(path)).nmesh == 1  # the same file, for MuJoCo
    import armfuzzy as af
    from armfuzzy.studies.experiment import run_scenario
    from armfuzzy.studies.scenarios import get_scenario

    res = run_scenario("pid", get_scenario("high-speed", arm).with_(duration=0.2), arm)
    page = af.animation.export_html({"pid": res}, tmp_path / "arm.html", arm)
    assert page.stat().st_size > 10_000


@pytest.mark.slow
def test_campaign_summary_on_a_mixed_arm_says_what_its_totals_cover(tmp_path):
    from armfuzzy.studies.robustness import run_campaign

    campaign = run_campaign(str(MJCF), "tiny", 0, progress=False)
    text = campaign.summary_markdown()
    assert "revolute joints (1, 2, 3) only: its prismatic joints (4, in m and N)" in text
    assert np.isfinite(campaign.table["itae"]).all()


# ------------------------------------------------------------------ review findings
def test_a_tool_fixed_to_the_base_rates_no_payload_and_the_defaults_still_build():
    from armfuzzy import default_gains
    from armfuzzy.robot.envelope import rated_payload
    from armfuzzy.studies.scenarios import get_scenario

    arm = RobotModel(MJCF, tool_frame="base")
    assert rated_payload(arm) == 0.0
    gains = default_gains("fsmc", arm, get_scenario("high-speed", arm).reference)
    assert np.all(np.asarray(gains["kf"]) > 0)


def _mjcf_variant(tmp_path: Path, old: str, new: str, name: str = "v.xml") -> Path:
    text = MJCF.read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    "old, new, match",
    [
        (
            '<inertial pos="0.2 0 0" mass="2.0"',
            '<inertial pos="0.2 0 0" mass="-2.0"',
            r"body 'link2' <inertial> has negative mass -2 kg",
        ),
        (
            'diaginertia="0.002 0.012 0.012"',
            'diaginertia="0.002 0.002 0.012"',
            r"body 'link3' <inertial> inertia violates the triangle inequality by 66\.7%",
        ),
        ('damping="0.5"', 'damping="nan"', r"joint 'j1' damping needs 1 finite numbers"),
        ('damping="0.5"', 'damping="-0.5"', r"joint 'j1' has damping -0.5"),
        ('gear="100"', 'gear="lots"', r"actuator 'm2' gear is not numbers: 'lots'"),
        ('joint="j3" gear="50"', 'joint="nope" gear="50"', r"actuator drives joint 'nope'"),
        ('joint="j3" gear="50"', 'joint="j3" class="ghost" gear="50"', r"class 'ghost'"),
    ],
    ids=["negative-mass", "triangle", "nan-damping", "negative-damping", "bad-gear",
         "unknown-joint", "unknown-class"],
)  # fmt: skip
def test_mjcf_impossible_physics_and_bad_actuators_are_named(tmp_path, old, new, match):
    path = _mjcf_variant(tmp_path, old, new)
    with pytest.raises(URDFError, match=match) as info:
        RobotModel(path)
    assert str(path) in str(info.value)


def test_mjcf_actuators_add_share_defaults_and_come_from_includes(tmp_path):
    two = _mjcf_variant(
        tmp_path,
        '<motor name="m4" joint="j4" gear="1" ctrlrange="-40 40"/>',
        '<motor name="m4" joint="j4" gear="1" ctrlrange="-40 40"/>'
        '<motor name="m4b" joint="j4" gear="10" ctrlrange="-1 1"/>',
        "two.xml",
    )
    assert RobotModel(two).effort_limit[3] == 50.0  # two motors on one joint add: 40 + 10
    shared = _mjcf_variant(
        tmp_path,
        "<worldbody>",
        '<default><general ctrlrange="-3 3"/></default><worldbody>',
        "shared.xml",
    )
    text = shared.read_text().replace(
        '<motor name="m3" joint="j3" gear="50" ctrlrange="-1 1"/>',
        '<motor name="m3" joint="j3" gear="50"/>',
    )
    shared.write_text(text)
    assert RobotModel(shared).effort_limit[2] == 150.0  # a <general> default sets a <motor>
    (tmp_path / "actuators.xml").write_text(
        '<mujoco><actuator><motor name="m2" joint="j2" gear="100" ctrlrange="-0.6 0.6"/>'
        '<motor name="m3" joint="j3" gear="50" ctrlrange="-1 1"/>'
        '<motor name="m4" joint="j4" gear="1" ctrlrange="-40 40"/></actuator></mujoco>'
    )
    main_text = MJCF.read_text()
    start, stop = main_text.index("<actuator>"), main_text.index("</actuator>") + 11
    included = tmp_path / "included.xml"
    included.write_text(main_text[:start] + '<include file="actuators.xml"/>' + main_text[stop:])
    np.testing.assert_allclose(RobotModel(included).effort_limit, [80.0, 60.0, 50.0, 40.0])


def test_mjcf_missing_mesh_warns_and_strict_refuses(tmp_path):
    path = _mjcf_variant(
        tmp_path,
        '<compiler angle="radian" autolimits="true"/>',
        '<compiler angle="radian" autolimits="true" meshdir="meshes"/>'
        '<asset><mesh name="gone" file="gone.stl"/></asset>',
    )
    arm, messages = _load_warning(path)
    assert len(messages) == 1 and "mesh 'gone'" in messages[0] and "stick figure" in messages[0]
    assert arm.visual_model is None
    with pytest.raises(URDFError, match="mesh 'gone'.*strict=True"):
        RobotModel(path, strict=True)


def test_mjcf_two_hinges_in_one_body_are_named_as_such(tmp_path):
    path = _mjcf_variant(
        tmp_path,
        '<joint name="j2" type="hinge" axis="0 1 0" range="-2.0 2.0"/>',
        '<joint name="j2" type="hinge" axis="0 1 0" range="-2.0 2.0"/>'
        '<joint name="j2b" type="hinge" axis="1 0 0" range="-2.0 2.0"/>',
    )
    with pytest.raises(URDFError, match=r"JointModelComposite"):
        RobotModel(path)


def test_feasibility_takes_batched_time_functions_and_names_bad_ones(tmp_path):
    from armfuzzy.sim.feasibility import check_feasibility
    from armfuzzy.studies.scenarios import get_scenario

    arm = RobotModel(_arm(tmp_path))
    ref = get_scenario("high-speed", arm).reference
    one = check_feasibility(arm, ref, 1.0, disturbance=lambda t: np.array([0.0, 5.0]))
    # A batch: the worst member counts (member 1 pushes joint 2 by 5 N m, member 0 not at all).
    both = check_feasibility(
        arm, ref, 1.0, disturbance=lambda t: np.array([[0.0, 0.0], [0.0, 5.0]])
    )
    np.testing.assert_allclose(both.peak_effort, one.peak_effort)
    with pytest.raises(InputError, match=r"disturbance at t = 0 s has shape \(3,\)"):
        check_feasibility(arm, ref, 1.0, disturbance=lambda t: np.zeros(3))
    with pytest.raises(InputError, match="sample_rate"):
        check_feasibility(arm, ref, 1.0, sample_rate=float("nan"))
    undefined = check_feasibility(arm, ref, 1.0, disturbance=lambda t: np.full(2, np.nan))
    assert not undefined.feasible and "undefined effort" in str(undefined)


def test_damping_beyond_the_substep_cap_is_refused_naming_the_remedy(tmp_path):
    arm = RobotModel(_arm(tmp_path, dynamics2='<dynamics damping="1e6"/>'))
    with pytest.raises(InputError, match=r"would need \d+ RK4 substeps.*joint_friction='ignore'"):
        simulate(arm, OpenLoop(lambda t, q, v: np.zeros(2)), 0.01, np.zeros(2))


def test_sweeps_take_the_prismatic_totals_of_a_mixed_arm(tmp_path):
    import pandas as pd

    from armfuzzy.studies.sweep import Study, run_study

    study = Study(
        controllers=("pid",),
        robot=str(MJCF),
        scenario="high-speed",
        duration=0.2,
        indices=("itae", "itae_m"),
    )
    run_study(study, tmp_path / "s.parquet")
    table = pd.read_parquet(tmp_path / "s.parquet")
    assert (table["status"] == "ok").all(), table["error"].tolist()
    assert np.isfinite(table["itae_m"]).all() and (table["itae_m"] > 0).all()
