"""Named robots, model sources, locked/mimic/continuous joints, limits and point-mass payloads."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from armfuzzy import ArmfuzzyWarning, InputError, RobotModel, URDFError, default_urdf_path, robots

# A two-link arm written out here, so each test controls the joint type and the limits.
_SMALL = """<?xml version="1.0"?>
<robot name="small">
  <link name="base"/>
  <joint name="j1" type="{type1}">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    {limit1}
  </joint>
  <link name="l1">
    <inertial><origin xyz="0.2 0 0"/><mass value="2"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/></inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.4 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="7" velocity="3"/>
    {mimic2}
  </joint>
  <link name="l2">
    <inertial><origin xyz="0.15 0.02 0"/><mass value="1"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    {visual2}
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="l2"/><child link="tip"/><origin xyz="0.3 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
"""
_LIMIT1 = '<limit lower="-3" upper="3" effort="11" velocity="5"/>'


def _small(
    tmp_path: Path, name="small.urdf", type1="revolute", limit1=_LIMIT1, mimic2="", visual2=""
) -> Path:
    path = tmp_path / name
    path.write_text(_SMALL.format(type1=type1, limit1=limit1, mimic2=mimic2, visual2=visual2))
    return path


def _erd(sub: str) -> Path:
    return robots.data_dir() / sub


# ---------------------------------------------------------------------------- named robots
def test_names_cover_the_presets():
    names = robots.names()
    for required in ("thesis", "ur5", "panda", "double_pendulum"):
        assert required in names
    assert len(names) == len(set(names))


@pytest.mark.parametrize("name", robots.names())
def test_each_named_robot_loads(name):
    arm = robots.load(name)
    assert arm.n >= 2 and len(arm.joint_names) == arm.n
    assert arm.tool_frame == robots.spec(name).tool_frame
    # A state inside the limits: finite, consistent forward and inverse dynamics.
    lo, hi = arm.position_lower, arm.position_upper
    bounded = np.isfinite(lo) & np.isfinite(hi)
    q = np.where(bounded, 0.5 * (np.where(bounded, lo, 0) + np.where(bounded, hi, 0)), 0.3)
    v = np.linspace(-0.2, 0.3, arm.n)
    tau = np.linspace(1.0, -1.0, arm.n)
    a = arm.forward_dynamics(q, v, tau)
    assert np.all(np.isfinite(a))
    np.testing.assert_allclose(arm.inverse_dynamics(q, v, a), tau, atol=1e-8)
    assert arm.is_thesis_arm == (name == "thesis")


def test_load_accepts_a_urdf_path(tmp_path):
    path = _small(tmp_path)
    for source in (path, str(path)):
        arm = robots.load(source, tool_frame="tip")
        assert arm.n == 2 and arm.urdf_path == path


def test_unknown_robot_name():
    with pytest.raises(InputError, match=r"unknown robot 'ur6'.*'ur5'"):
        robots.load("ur6")


def test_missing_example_robot_data(monkeypatch, tmp_path):
    monkeypatch.setattr(robots, "_candidates", lambda: [tmp_path / "nowhere"])
    with pytest.raises(InputError, match=r'pip install "armfuzzy\[robots\]"') as info:
        robots.load("ur5")
    assert str(tmp_path / "nowhere") in str(info.value)
    assert robots.load("thesis").is_thesis_arm  # the packaged arm needs no extra data


def test_ur5_limits_equal_the_urdf():
    path = _erd(robots.spec("ur5").urdf)
    arm = robots.load("ur5")
    assert arm.n == 6
    limits = {
        j.get("name"): j.find("limit")
        for j in ET.parse(path).getroot().findall("joint")
        if j.get("type") == "revolute"
    }
    assert list(limits) == arm.joint_names
    for attr, got in [
        ("effort", arm.effort_limit),
        ("velocity", arm.velocity_limit),
        ("lower", arm.position_lower),
        ("upper", arm.position_upper),
    ]:
        want = [float(limits[name].get(attr)) for name in arm.joint_names]
        np.testing.assert_allclose(got, want, rtol=0, atol=0, err_msg=attr)
    np.testing.assert_array_equal(arm.effort_limit, [150, 150, 150, 28, 28, 28])
    assert arm.has_effort_limits


def test_panda_has_seven_joints_with_fingers_locked():
    arm = robots.load("panda")
    assert arm.n == 7
    assert arm.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert set(arm.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    np.testing.assert_array_equal(arm.effort_limit, [87, 87, 87, 87, 12, 12, 12])
    # Joint 4's range excludes 0 (the reason scenarios may not start the Panda at q = 0).
    assert arm.position_upper[3] < 0


def test_limits_not_declared_are_infinite():
    arm = robots.load("double_pendulum")  # effort="0" velocity="0", no lower/upper
    assert np.all(np.isinf(arm.effort_limit)) and np.all(np.isinf(arm.velocity_limit))
    assert np.all(arm.position_lower == -np.inf) and np.all(arm.position_upper == np.inf)
    assert not arm.has_effort_limits


def test_thesis_arm_placeholder_effort():
    arm = RobotModel()
    assert arm.is_thesis_arm and arm.copy().is_thesis_arm
    np.testing.assert_array_equal(arm.effort_limit, [10000, 10000, 10000])
    assert "placeholder" in default_urdf_path().read_text()
    assert "placeholder" in RobotModel.__doc__


# ---------------------------------------------------------------------------- sources
def test_pin_model_and_robot_wrapper_sources():
    path = _erd(robots.spec("ur5").urdf)
    from_path = robots.load("ur5")
    user = pin.buildModelFromUrdf(str(path))
    from_model = RobotModel(user, tool_frame="tool0")
    assert from_model.urdf_path is None and from_model.n == 6
    assert from_model.joint_names == from_path.joint_names
    np.testing.assert_array_equal(from_model.effort_limit, from_path.effort_limit)
    q = np.linspace(-1, 1, 6)
    np.testing.assert_allclose(from_model.mass(q), from_path.mass(q), atol=1e-12)
    np.testing.assert_allclose(from_model.fk(q), from_path.fk(q), atol=1e-12)
    # The user's model is copied, never modified.
    mass0 = user.inertias[3].mass
    from_model.set_mass_scale(2.0)
    assert user.inertias[3].mass == mass0
    assert from_model.visual_model is None

    wrapper = pin.RobotWrapper.BuildFromURDF(str(path), [str(p) for p in path.parents])
    from_wrapper = RobotModel(wrapper, tool_frame="tool0", locked_joints=["wrist_3_joint"])
    assert from_wrapper.n == 5
    # The wrapper's visuals come along, reduced with the model.
    assert from_wrapper.visual_model.ngeoms == wrapper.visual_model.ngeoms


def test_locked_joints_equal_reduced_model_by_hand():
    path = _erd(robots.spec("ur5").urdf)
    q_ref = np.array([0.1, -0.5, 0.7, 0.2, -0.3, 0.9])
    locked = ["shoulder_pan_joint", "wrist_2_joint"]
    arm = RobotModel(path, tool_frame="tool0", locked_joints=locked, q_ref=q_ref)
    full = pin.buildModelFromUrdf(str(path))
    by_hand = pin.buildReducedModel(full, [full.getJointId(n) for n in locked], q_ref)
    data = by_hand.createData()
    assert arm.n == by_hand.nv == 4
    assert arm.joint_names == [str(n) for n in by_hand.names[1:]]
    assert arm.locked_joints == tuple(locked)
    q = np.array([0.4, -0.2, 1.0, 0.5])
    v = np.array([0.3, -0.1, 0.2, 0.4])
    np.testing.assert_allclose(arm.mass(q), pin.crba(by_hand, data, q), atol=1e-12)
    np.testing.assert_allclose(
        arm.gravity(q), pin.computeGeneralizedGravity(by_hand, data, q), atol=1e-12
    )
    np.testing.assert_allclose(arm.nle(q, v), pin.nonLinearEffects(by_hand, data, q, v), atol=1e-12)
    np.testing.assert_array_equal(arm.effort_limit, [150, 150, 28, 28])
    # A mapping q_ref gives the same model.
    mapped = RobotModel(
        path,
        tool_frame="tool0",
        locked_joints=locked,
        q_ref={"shoulder_pan_joint": 0.1, "wrist_2_joint": -0.3},
    )
    np.testing.assert_allclose(mapped.mass(q), arm.mass(q), atol=1e-12)


def test_unknown_locked_joint_names_valid_joints():
    with pytest.raises(InputError, match=r"locked joint 'elbow' is not a joint") as info:
        robots.load("ur5", locked_joints=["elbow"])
    assert "'elbow_joint'" in str(info.value) and "'wrist_3_joint'" in str(info.value)


def test_q_ref_wrong_shape():
    with pytest.raises(InputError, match=r"q_ref must have shape \(6,\)"):
        robots.load("ur5", locked_joints=["wrist_3_joint"], q_ref=np.zeros(5))


# ---------------------------------------------------------------------------- joint types
def test_continuous_refused_by_default(tmp_path):
    path = _small(tmp_path, type1="continuous", limit1="")
    with pytest.raises(URDFError, match=r"joint 'j1' is 'continuous'.*continuous='revolute'"):
        RobotModel(path)


@pytest.mark.parametrize("limit1", ["", '<limit effort="11" velocity="5"/>'])
def test_continuous_as_unbounded_revolute(tmp_path, limit1):
    cont = RobotModel(
        _small(tmp_path, type1="continuous", limit1=limit1), "tip", continuous="revolute"
    )
    rev = RobotModel(_small(tmp_path, name="rev.urdf"), "tip")
    assert cont.n == 2 and cont.model.nq == 2  # one angle per joint, not (cos, sin)
    assert cont.position_lower[0] == -np.inf and cont.position_upper[0] == np.inf
    np.testing.assert_array_equal(cont.position_lower[1:], [-2.0])
    want_effort = 11.0 if limit1 else np.inf
    np.testing.assert_array_equal(cont.effort_limit, [want_effort, 7.0])
    # Same dynamics as the joint declared revolute, also far beyond one turn.
    q = np.array([9.0, 0.7])
    v = np.array([1.5, -0.4])
    np.testing.assert_allclose(cont.mass(q), rev.mass(q), atol=1e-12)
    np.testing.assert_allclose(cont.nle(q, v), rev.nle(q, v), atol=1e-12)
    np.testing.assert_allclose(cont.fk(q), rev.fk(q), atol=1e-12)


def test_named_robot_with_continuous_joints():
    arm = robots.load("kinova")
    assert arm.n == arm.model.nq == 6
    assert np.isinf(arm.position_upper).sum() == 3


def test_mimic_joint_honoured(tmp_path):
    """j2 follows j1 (j2 = 0.5 j1 + 0.1): one coordinate; M = Gᵀ M_full G; FD inverts ID."""
    path = _small(tmp_path, mimic2='<mimic joint="j1" multiplier="0.5" offset="0.1"/>')
    arm = RobotModel(path, "tip")
    assert arm.n == 1 and arm.joint_names == ["j1"]
    full = pin.buildModelFromUrdf(str(path))  # mimic ignored: two free joints
    G = np.array([[1.0], [0.5]])
    q, v = np.array([0.8]), np.array([0.6])
    q_full = np.array([0.8, 0.5 * 0.8 + 0.1])
    data = full.createData()
    np.testing.assert_allclose(arm.mass(q), G.T @ pin.crba(full, data, q_full) @ G, atol=1e-12)
    np.testing.assert_allclose(
        arm.gravity(q), G.T @ pin.computeGeneralizedGravity(full, data, q_full), atol=1e-12
    )
    a = arm.forward_dynamics(q, v, np.array([0.3]))
    np.testing.assert_allclose(arm.inverse_dynamics(q, v, a), [0.3], atol=1e-10)
    batch = arm.forward_dynamics(np.stack([q, q]), np.stack([v, v]), np.array([[0.3], [0.3]]))
    np.testing.assert_allclose(batch, np.stack([a, a]), atol=1e-12)
    # Energy: the potential part equals the full model's at the coupled configuration.
    energy = arm.energy(q, np.zeros(1))
    np.testing.assert_allclose(energy, pin.computePotentialEnergy(full, data, q_full), atol=1e-10)


def test_floating_base_urdf_refused(tmp_path):
    text = (
        _small(tmp_path)
        .read_text()
        .replace('<joint name="j1" type="revolute">', '<joint name="j1" type="floating">')
    )
    path = tmp_path / "floating.urdf"
    path.write_text(text)
    with pytest.raises(URDFError, match=r"joint 'j1' is 'floating'.*base is not supported"):
        RobotModel(path)


def test_floating_base_pin_model_refused(tmp_path):
    model = pin.buildModelFromUrdf(str(_small(tmp_path)), pin.JointModelFreeFlyer())
    with pytest.raises(URDFError, match="floating .*base is not supported"):
        RobotModel(model)


def test_closed_loop_refused(tmp_path):
    text = (
        _small(tmp_path)
        .read_text()
        .replace(
            "</robot>",
            '<joint name="loop" type="revolute"><parent link="base"/><child link="l2"/>'
            '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
            "</robot>",
        )
    )
    path = tmp_path / "loop.urdf"
    path.write_text(text)
    with pytest.raises(URDFError, match=r"link 'l2' is the child of joints 'j2' and 'loop'"):
        RobotModel(path)


def test_missing_mesh_names_file_and_search_paths(tmp_path):
    visual = (
        '<visual><geometry><mesh filename="package://nopkg/meshes/l2.stl"/></geometry></visual>'
    )
    path = _small(tmp_path, visual2=visual)
    with pytest.raises(URDFError, match=r"mesh 'package://nopkg/meshes/l2.stl' not found") as e:
        RobotModel(path, "tip", strict=True)
    msg = str(e.value)
    assert str(path) in msg and str(tmp_path) in msg and "link 'l2'" in msg
    # Without strict: the same words as a warning, and the arm loads.
    with pytest.warns(ArmfuzzyWarning, match=r"mesh 'package://nopkg/meshes/l2.stl' not found"):
        assert RobotModel(path, "tip").n == 2
    # Found once the package folder exists; and dynamics alone can skip the check.
    (tmp_path / "pkgs" / "nopkg" / "meshes").mkdir(parents=True)
    (tmp_path / "pkgs" / "nopkg" / "meshes" / "l2.stl").write_text("solid x\nendsolid x\n")
    assert RobotModel(path, "tip", package_dirs=[tmp_path / "pkgs"]).n == 2
    assert RobotModel(path, "tip", check_visual_meshes=False).n == 2


# ---------------------------------------------------------------------------- payload
def _point_jacobian(arm: RobotModel, frame: str, offset: np.ndarray, q: np.ndarray):
    """World position of a point fixed in ``frame`` and its Jacobian by central differences."""

    def position(qq):
        data = arm.model.createData()
        pin.framesForwardKinematics(arm.model, data, qq)
        return data.oMf[arm.model.getFrameId(frame)].act(offset)

    h = 1e-6
    jac = np.column_stack(
        [(position(q + h * e) - position(q - h * e)) / (2 * h) for e in np.eye(arm.n)]
    )
    return position(q), jac


@pytest.mark.parametrize(
    "name, frame, offset",
    [
        ("ur5", "tool0", [0.0, 0.02, 0.1]),
        ("thesis", "tool", [0.0, 0.0, 0.0]),
        ("panda", "panda_hand_tcp", [0.01, 0.0, 0.05]),
    ],
)
def test_point_mass_adds_its_dynamics(name, frame, offset):
    base = robots.load(name)
    mass, offset = 2.0, np.array(offset)
    arm = base.with_point_mass(frame, mass, offset)
    rng = np.random.default_rng(7)
    gravity = base.model.gravity.linear
    for _ in range(3):
        q = rng.uniform(-1.0, 1.0, base.n)
        _, jac = _point_jacobian(base, frame, offset, q)
        np.testing.assert_allclose(
            arm.mass(q), base.mass(q) + mass * jac.T @ jac, rtol=1e-7, atol=1e-7
        )
        # g(q) = ∂U/∂q with U = −m gᵀ p(q).
        np.testing.assert_allclose(
            arm.gravity(q), base.gravity(q) - mass * jac.T @ gravity, rtol=1e-7, atol=1e-7
        )
    np.testing.assert_allclose(arm.link_masses.sum(), base.link_masses.sum() + mass)
    assert arm.payloads[0][:2] == (frame, mass)
    assert arm.is_thesis_arm == base.is_thesis_arm


def test_point_mass_switch_and_mass_scale():
    base = robots.load("ur5")
    arm = base.with_point_mass("tool0", 2.0)
    q = np.linspace(-0.5, 0.8, 6)
    loaded = arm.gravity(q)
    arm.set_payload_active(False)
    assert not arm.payload_active
    np.testing.assert_allclose(arm.gravity(q), base.gravity(q), atol=1e-12)
    arm.set_payload_active(True)
    np.testing.assert_allclose(arm.gravity(q), loaded, atol=1e-12)
    # The batch path (ModelPool) sees the switch as well.
    batch = np.stack([q, q, q])
    arm.set_payload_active(False)
    np.testing.assert_allclose(arm._rnea(batch, 0 * batch, 0 * batch)[1], base.gravity(q))
    arm.set_payload_active(True)
    np.testing.assert_allclose(arm._rnea(batch, 0 * batch, 0 * batch)[2], loaded, atol=1e-12)
    # Mass scale scales the links only, not the point mass: g is linear in both.
    arm.set_mass_scale(1.5)
    np.testing.assert_allclose(
        arm.gravity(q), 1.5 * base.gravity(q) + (loaded - base.gravity(q)), atol=1e-9
    )
    # The base model is never changed.
    np.testing.assert_allclose(base.link_masses, robots.load("ur5").link_masses)


def test_point_mass_unknown_frame():
    with pytest.raises(InputError, match=r"payload frame 'gripper' not in .*'tool0'"):
        robots.load("ur5").with_point_mass("gripper", 1.0)


@pytest.mark.parametrize("mass", [-1.0, math.nan, math.inf, "heavy"])
def test_point_mass_bad_mass(robot, mass):
    with pytest.raises(InputError, match="payload mass"):
        robot.with_point_mass("tool", mass)


def test_point_mass_bad_offset(robot):
    with pytest.raises(InputError, match="payload offset must be 3 finite values"):
        robot.with_point_mass("tool", 1.0, [0.0, 0.1])


def test_point_mass_on_base_frame_refused(robot):
    with pytest.raises(InputError, match="fixed to the base"):
        robot.with_point_mass("base_link", 1.0)


def test_locking_a_mimic_leader_locks_its_follower():
    arm = robots.load("panda", locked_joints=["panda_finger_joint1"])
    assert arm.n == 7
    assert arm.locked_joints == ("panda_finger_joint1", "panda_finger_joint2")


def test_bad_source_type():
    with pytest.raises(InputError, match="source must be a URDF path"):
        RobotModel(3)


def test_mimic_arm_with_per_member_masses_uses_its_own_forward_dynamics(tmp_path):
    # A (B, n) mass schedule gives each member its own model; a mimic arm's forward dynamics
    # is not pin.aba's, so the members must use the model's own (unit scales: the plain run).
    from armfuzzy import OpenLoop, simulate

    path = _small(tmp_path, mimic2='<mimic joint="j1" multiplier="0.5" offset="0.1"/>')
    arm = RobotModel(path, "tip")
    q0 = np.array([[0.8], [0.2]])
    plain = simulate(arm, OpenLoop(np.zeros(1)), 0.05, q0)
    per_member = simulate(
        arm, OpenLoop(np.zeros(1)), 0.05, q0, mass_scale=lambda t: np.ones((2, 1))
    )
    np.testing.assert_array_equal(per_member.q, plain.q)
