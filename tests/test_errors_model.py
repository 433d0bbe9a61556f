"""Bad URDFs and bad states: clear errors that name the problem."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from armfuzzy import InputError, RobotModel, UnreachableError, URDFError, default_urdf_path


def _variant(tmp_path: Path, old: str, new: str, count: int = 1) -> Path:
    text = default_urdf_path().read_text()
    assert old in text
    path = tmp_path / "variant.urdf"
    path.write_text(text.replace(old, new, count))
    return path


_MASSLESS = '<mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>'


def _link_inertial(tmp_path: Path, link: str, inner: str) -> Path:
    """The thesis arm with the mass and inertia of ``link`` replaced by ``inner``."""
    text = default_urdf_path().read_text()
    pattern = (
        rf'(<link name="{link}">\s*<inertial>\s*<origin[^>]*/>\s*)<mass[^>]*/>\s*<inertia[^>]*/>'
    )
    new, count = re.subn(pattern, lambda m: m.group(1) + inner, text)
    assert count == 1
    path = tmp_path / f"{link}_variant.urdf"
    path.write_text(new)
    return path


def test_missing_file(tmp_path):
    with pytest.raises(URDFError, match="not found.*nope.urdf"):
        RobotModel(tmp_path / "nope.urdf")


def test_malformed_xml(tmp_path):
    path = _variant(tmp_path, "</robot>", "</robo")
    with pytest.raises(URDFError, match="malformed URDF XML"):
        RobotModel(path)


def test_not_a_robot(tmp_path):
    path = tmp_path / "x.urdf"
    path.write_text("<model/>")
    with pytest.raises(URDFError, match="root element must be <robot>"):
        RobotModel(path)


@pytest.mark.parametrize(
    "mass, match",
    [
        ("-10", "non-positive mass"),
        ("0", "non-positive mass"),
        ("nan", "must be finite"),
        ("ten", "not a number"),
    ],
)
def test_bad_mass(tmp_path, mass, match):
    path = _variant(tmp_path, '<mass value="10"/>', f'<mass value="{mass}"/>')
    with pytest.raises(URDFError, match=match) as info:
        RobotModel(path)
    assert "link 'link1'" in str(info.value) and str(path) in str(info.value)


def test_non_physical_inertia(tmp_path):
    path = _variant(
        tmp_path,
        'ixx="0.05" ixy="0" ixz="0" iyy="125" iyz="0" izz="125"',
        'ixx="0.05" ixy="0" ixz="0" iyy="1" iyz="0" izz="125"',
    )
    with pytest.raises(URDFError, match="triangle inequality"):
        RobotModel(path)
    path = _variant(
        tmp_path,
        'ixx="0.05" ixy="0" ixz="0" iyy="125" iyz="0" izz="125"',
        'ixx="-1" ixy="0" ixz="0" iyy="125" iyz="0" izz="125"',
    )
    with pytest.raises(URDFError, match="positive semi-definite"):
        RobotModel(path)


def test_zero_joints(tmp_path):
    path = tmp_path / "empty.urdf"
    path.write_text(
        '<robot name="r"><link name="a"/><link name="b"/>'
        '<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>'
    )
    with pytest.raises(URDFError, match="zero joints"):
        RobotModel(path)


def test_unknown_tool_frame():
    with pytest.raises(InputError, match="tool frame 'gripper'"):
        RobotModel(tool_frame="gripper")


@pytest.mark.parametrize(
    "method, args",
    [
        ("mass", ([0.0, 0.0],)),
        ("gravity", ([0.0, 0.0, 0.0, 0.0],)),
        ("nle", (np.zeros(3), np.zeros(2))),
        ("forward_dynamics", (np.zeros(3), np.zeros(3), np.zeros(4))),
    ],
)
def test_wrong_length(robot, method, args):
    with pytest.raises(InputError, match="must have shape"):
        getattr(robot, method)(*args)


@pytest.mark.parametrize(
    "name, args",
    [
        ("q", ([0.0, np.nan, 0.0], np.zeros(3), np.zeros(3))),
        ("v", (np.zeros(3), [np.inf, 0, 0], np.zeros(3))),
        ("tau", (np.zeros(3), np.zeros(3), [0, 0, np.nan])),
    ],
)
def test_not_finite(robot, name, args):
    with pytest.raises(InputError, match=f"{name} contains a non-finite value"):
        robot.forward_dynamics(*args)


def test_bad_mass_scale(robot):
    arm = robot.copy()
    with pytest.raises(InputError, match="mass scale"):
        arm.set_mass_scale(-1.0)
    np.testing.assert_allclose(arm.link_masses, [10, 10, 10])


def test_massless_moving_tip_link_refused(tmp_path):
    """Issue 13: a moving link with zero mass and inertia made ABA return NaN; now refused."""
    path = _link_inertial(tmp_path, "link3", _MASSLESS)
    with pytest.raises(URDFError, match="zero mass and zero inertia") as info:
        RobotModel(path)
    msg = str(info.value)
    assert str(path) in msg and "joint 'joint3'" in msg and "link 'link3'" in msg


def test_massless_middle_link_with_massive_child_accepted(tmp_path):
    """A massless link between two joints is fine when the links beyond it carry mass:
    M(q) stays positive definite and ABA finite, so it must not be refused."""
    arm = RobotModel(_link_inertial(tmp_path, "link2", _MASSLESS))
    q, v, tau = np.array([0.3, -0.7, 1.1]), np.array([0.5, -0.2, 0.1]), np.array([5.0, -3, 1])
    a = arm.forward_dynamics(q, v, tau)
    assert np.all(np.isfinite(a))
    np.testing.assert_allclose(arm.inverse_dynamics(q, v, a), tau, atol=1e-9)


def test_mass_only_on_joint_axis_refused(tmp_path):
    """A point mass on the last joint's axis (no rotational inertia): M(q) singular."""
    text = default_urdf_path().read_text()
    new, count = re.subn(
        r'(<link name="link3">\s*<inertial>\s*)<origin[^>]*/>\s*<mass[^>]*/>\s*<inertia[^>]*/>',
        lambda m: (
            m.group(1) + '<origin xyz="0 0 0" rpy="0 0 0"/><mass value="1"/>'
            '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>'
        ),
        text,
    )
    assert count == 1
    path = tmp_path / "axis.urdf"
    path.write_text(new)
    with pytest.raises(URDFError, match="no effective inertia") as info:
        RobotModel(path)
    assert "joint 'joint3'" in str(info.value) and str(path) in str(info.value)


@pytest.mark.parametrize("attr", ["izz", "ixy", "ixx"])
def test_missing_inertia_attribute_named(tmp_path, attr):
    """Issue 13: a missing attribute used to default silently to 0."""
    full = 'ixx="0.05" ixy="0" ixz="0" iyy="125" iyz="0" izz="125"'
    without = re.sub(rf'\s*{attr}="[^"]*"', "", full)
    path = _variant(tmp_path, full, without)
    with pytest.raises(URDFError, match=rf"missing attribute\(s\) \['{attr}'\]") as info:
        RobotModel(path)
    assert "link 'link1'" in str(info.value) and str(path) in str(info.value)


def test_missing_mass_value_named(tmp_path):
    path = _variant(tmp_path, '<mass value="10"/>', "<mass/>")
    with pytest.raises(URDFError, match="link 'link1' mass is missing"):
        RobotModel(path)


# ------------------------------------------------------------- batch shapes, empty batches
@pytest.mark.parametrize(
    "method, shapes",
    [
        ("forward_dynamics", [(0, 3), (0, 3), (2, 3)]),
        ("forward_dynamics", [(2, 3), (2, 3), (0, 3)]),
        ("forward_dynamics", [(2, 3), (3,), (4, 3)]),
        ("inverse_dynamics", [(2, 3), (2, 3), (0, 3)]),
        ("inverse_dynamics", [(0, 3), (3,), (2, 3)]),
        ("nle", [(2, 3), (0, 3)]),
        ("coriolis", [(2, 3), (3, 3)]),
        ("energy", [(0, 3), (2, 3)]),
    ],
)
def test_batches_that_do_not_broadcast_name_every_shape(robot, method, shapes):
    """A property test found a raw numpy 'operands could not be broadcast' here."""
    args = [np.zeros(s) for s in shapes]
    with pytest.raises(InputError, match="do not broadcast to one batch") as info:
        getattr(robot, method)(*args)
    msg = str(info.value)
    assert method in msg
    for name, shape in zip(("q", "v", "tau" if method == "forward_dynamics" else "a"), shapes):
        assert f"{name} {shape}" in msg


def test_one_state_broadcasts_against_a_batch_of_torques(robot, rng):
    q, v = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
    tau = rng.uniform(-50, 50, (4, 3))
    a = robot.forward_dynamics(q, v, tau)
    assert a.shape == (4, 3)
    for i in range(4):
        np.testing.assert_allclose(a[i], robot.forward_dynamics(q, v, tau[i]), atol=1e-12)
    np.testing.assert_allclose(robot.inverse_dynamics(q, v, a), tau, atol=1e-9)


@pytest.mark.parametrize("lead", [(0,), (2, 0), (0, 4)])
def test_empty_batches_give_empty_arrays(robot, lead):
    q = np.zeros((*lead, 3))
    expected = {
        "mass": (robot.mass, (q,), (*lead, 3, 3)),
        "gravity": (robot.gravity, (q,), (*lead, 3)),
        "nle": (robot.nle, (q, q), (*lead, 3)),
        "coriolis": (robot.coriolis, (q, q), (*lead, 3, 3)),
        "forward_dynamics": (robot.forward_dynamics, (q, q, q), (*lead, 3)),
        "inverse_dynamics": (robot.inverse_dynamics, (q, q, q), (*lead, 3)),
        "energy": (robot.energy, (q, q), lead),
        "fk": (robot.fk, (q,), (*lead, 3)),
        "tool_position": (robot.tool_position, (q,), (*lead, 3)),
        "jacobian": (robot.jacobian, (q,), (*lead, 3, 3)),
        "ik": (robot.ik, (q,), (*lead, 3)),
    }
    for name, (fn, args, shape) in expected.items():
        out = fn(*args)
        assert out.shape == shape, name
        assert out.dtype == np.float64, name
    # An empty batch with a single state broadcasts to the empty batch.
    assert robot.forward_dynamics(q, np.zeros(3), np.zeros(3)).shape == (*lead, 3)


# ------------------------------------------------------------- huge but finite inputs
def test_angles_far_beyond_2pi_are_finite(robot):
    """Revolute joints only see sin/cos of q: q = 1e300 is a valid, finite-output angle."""
    q = np.full(3, 1e300)
    for fn in (robot.mass, robot.gravity, robot.fk, robot.jacobian, robot.tool_position):
        assert np.all(np.isfinite(fn(q)))
        assert np.all(np.isfinite(fn(np.tile(q, (2, 1)))))


@pytest.mark.parametrize("method", ["nle", "forward_dynamics", "energy"])
@pytest.mark.parametrize("speed", [1e155, 1e300])
def test_velocity_that_overflows_is_named(robot, method, speed):
    """v² overflows float64 inside the dynamics: a NaN used to come out, on the one-state fast
    path as on the batch path."""
    q, v = np.array([0.1, 0.2, 0.3]), np.array([0.0, speed, 0.0])
    args = (q, v, np.zeros(3)) if method == "forward_dynamics" else (q, v)
    fn = getattr(robot, method)
    with pytest.raises(InputError, match=r"v is too large.*max \|v\| = 1e\+(155|300)") as info:
        fn(*args)
    assert f"{method}(" in str(info.value) and "overflowed" in str(info.value)


def test_overflow_names_the_batch_member(robot):
    q = np.zeros((2, 3, 3))
    v = np.zeros((2, 3, 3))
    v[1, 2, 0] = 1e200
    with pytest.raises(InputError, match=r"at batch index \(1, 2\).*v is too large"):
        robot.forward_dynamics(q, v, np.zeros(3))
    with pytest.raises(InputError, match=r"at batch index \(1, 2\)"):
        robot.nle(q, v)


def test_mass_scale_that_overflows_is_named(robot):
    arm = robot.copy()
    arm.set_mass_scale(1e306)
    with pytest.raises(InputError, match="model's inertia is too large.*mass scale up to 1e\\+306"):
        arm.mass(np.array([0.1, 0.5, -0.3]))


def test_ik_of_a_target_beyond_float64_is_unreachable(robot):
    with pytest.raises(UnreachableError, match="out of reach: wrist at distance 1.41421e\\+300"):
        robot.ik(np.full(3, 1e300))


# A revolute joint carrying a slider: the prismatic coordinate is a lever arm, so M11 ~ m q².
_SLIDER = """<robot name="slider_arm">
  <link name="base"/>
  <link name="arm"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="carriage"><inertial><origin xyz="0 0 0"/><mass value="1"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="tool"/>
  <joint name="turn" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="100" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="arm"/><child link="carriage"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
  <joint name="tip" type="fixed"><parent link="carriage"/><child link="tool"/>
    <origin xyz="0.1 0 0"/></joint>
</robot>
"""


def test_prismatic_position_that_overflows_is_named(tmp_path):
    """A prismatic coordinate is a length: at 1e160 m, m q² overflows (an angle never does)."""
    path = tmp_path / "slider.urdf"
    path.write_text(_SLIDER)
    arm = RobotModel(path)
    q, v = np.array([0.3, 1e160]), np.array([1.0, 1.0])
    for method, args in [
        ("mass", (q,)),
        ("coriolis", (q, v)),
        ("energy", (q, v)),
        ("forward_dynamics", (q, v, np.zeros(2))),
    ]:
        with pytest.raises(InputError, match=r"q is too large.*max \|q\| = 1e\+160"):
            getattr(arm, method)(*args)
    # Linear in the lever arm: large but finite, so returned.
    for out in (arm.gravity(q), arm.nle(q, v), arm.fk(q), arm.jacobian(q)):
        assert np.all(np.isfinite(out))
    assert abs(arm.gravity(q)[0]) > 1e160


@pytest.mark.parametrize(
    "bad, match",
    [
        ([10**400, 0, 0], "must be numbers"),
        (["1", "2", "3"], "must be numbers, got <U1 values"),
        (np.array([1, 2, 3], dtype="datetime64[s]"), "datetime64"),
    ],
)
def test_values_that_are_not_float64_numbers(robot, bad, match):
    with pytest.raises(InputError, match=match) as info:
        robot.gravity(bad)
    assert len(str(info.value)) < 200  # a 400-digit integer is cut in the message


# ------------------------------------------------------------- property: any shape, any size
_magnitudes = st.one_of(
    st.floats(-1e3, 1e3),
    st.floats(-1.7e308, 1.7e308),
    st.sampled_from([1e155, -1e155, 1e200, 1e300, -1e300, 1.7e308]),
)
_leads = st.sampled_from([(), (0,), (1,), (2,), (3,), (2, 2), (0, 2)])


def _array(lead: tuple[int, ...]):
    return hnp.arrays(np.float64, (*lead, 3), elements=_magnitudes)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(data=st.data())
def test_model_api_finite_or_input_error(robot, data):
    """Every public method on any batch shapes (broadcastable or not, empty included) and any
    finite magnitude: a finite result of the broadcast shape, or an InputError."""
    q, v, x = (data.draw(_array(data.draw(_leads)), label=k) for k in ("q", "v", "x"))
    calls = {
        "mass": (q,),
        "gravity": (q,),
        "fk": (q,),
        "jacobian": (q,),
        "tool_position": (q,),
        "nle": (q, v),
        "coriolis": (q, v),
        "energy": (q, v),
        "forward_dynamics": (q, v, x),
        "inverse_dynamics": (q, v, x),
    }
    for name, args in calls.items():
        try:
            out = getattr(robot, name)(*args)
        except InputError:
            continue
        assert np.all(np.isfinite(out)), name
        lead = np.broadcast_shapes(*(a.shape for a in args))[:-1]
        assert out.shape[: len(lead)] == lead, name


def _nth_variant(tmp_path: Path, old: str, new: str, nth: int) -> Path:
    """The thesis arm with the ``nth`` (0-based) occurrence of ``old`` replaced by ``new``."""
    text = default_urdf_path().read_text()
    parts = text.split(old)
    assert len(parts) > nth + 1
    path = tmp_path / "variant.urdf"
    path.write_text(old.join(parts[: nth + 1]) + new + old.join(parts[nth + 1 :]))
    return path


@pytest.mark.parametrize("nth, joint", [(0, "joint1"), (1, "joint2"), (2, "joint3")])
def test_an_inverted_position_range_names_its_joint(tmp_path, nth, joint):
    """lower 1 > upper -1 loaded, and every run then failed at its first waypoint."""
    limit = 'lower="-6.283185307179586" upper="6.283185307179586"'
    path = _nth_variant(tmp_path, limit, 'lower="1" upper="-1"', nth)
    with pytest.raises(
        URDFError,
        match=f"joint '{joint}' has an inverted position range: lower 1 rad > upper -1 rad",
    ):
        RobotModel(path)


@pytest.mark.parametrize("mass", ["1e30", "1e308"])
@pytest.mark.parametrize("nth, link", [(0, "link1"), (1, "link2"), (2, "link3")])
def test_an_absurd_mass_is_named_with_its_cause_not_the_neighbour(tmp_path, nth, link, mass):
    """1e30 kg on a link was reported as another joint having no effective inertia; 1e308
    printed numpy's overflow warnings first."""
    import warnings

    path = _nth_variant(tmp_path, '<mass value="10"/>', f'<mass value="{mass}"/>', nth)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warning before the error
        with pytest.raises(URDFError) as info:
            RobotModel(path)
    text = str(info.value)
    assert f"link '{link}' mass {float(mass):g} kg" in text and "double precision" in text, text


def _model_with(change) -> object:
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(default_urdf_path()))
    change(model)
    return model


def _set_mass(j, mass):
    import pinocchio as pin

    def change(model):
        old = model.inertias[j]
        model.inertias[j] = pin.Inertia(mass, old.lever, old.inertia)

    return change


def _set_lower(j, value):
    def change(model):
        lower = model.lowerPositionLimit.copy()
        lower[j] = value
        model.lowerPositionLimit = lower

    return change


@pytest.mark.parametrize(
    "change, fragment",
    [
        (_set_mass(1, -10.0), "link 'link1' (joint 'joint1') has negative mass -10 kg"),
        (_set_mass(3, np.nan), "link 'link3' (joint 'joint3') has a non-finite mass"),
        (_set_lower(1, 10.0), "joint 'joint2' has an inverted position range: lower 10 rad"),
    ],
)
def test_impossible_physics_is_refused_on_the_pinocchio_model_path(change, fragment):
    """A pinocchio.Model was accepted with a negative mass and no warning."""
    with pytest.raises(URDFError) as info:
        RobotModel(_model_with(change))
    assert fragment in str(info.value), str(info.value)


def test_a_folder_given_as_a_urdf_says_so(tmp_path):
    with pytest.raises(URDFError, match=f"{tmp_path} is a folder, not a URDF file"):
        RobotModel(tmp_path)


_J2_LIMIT = (
    '<limit lower="-6.283185307179586" upper="6.283185307179586" effort="10000" velocity="100"/>'
)


@pytest.mark.parametrize(
    "old, new, fragment",
    [
        (
            '<axis xyz="0 0 1"/>',
            '<axis xyz="nan 0 1"/>',
            "joint 'joint2' <axis xyz> must be finite",
        ),
        ('<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>', "needs 3 numbers"),
        ('<origin xyz="1 0 0" rpy="0 0 0"/>', '<origin xyz="1 0 0" rpy="a b c"/>', "not a number"),
        (_J2_LIMIT, "", "revolute joint 'joint2' has no <limit>"),
        (
            _J2_LIMIT,
            _J2_LIMIT.replace('lower="-6.283185307179586"', 'lower="nan"'),
            "joint 'joint2' limit lower must be finite",
        ),
        (
            _J2_LIMIT,
            _J2_LIMIT.replace('velocity="100"', 'velocity="nan"'),
            "joint 'joint2' limit velocity must be finite",
        ),
        ('<child link="link2"/>', '<child link="link9"/>', "child link 'link9' is not defined"),
        ('<parent link="link1"/>', '<parent link="link3"/>', "cycle"),
        ('<joint name="joint2"', '<joint name="joint1"', "joint 'joint1' is defined twice"),
    ],
)
def test_urdfs_urdfdom_refuses_are_named_by_joint(tmp_path, capfd, old, new, fragment):
    """urdfdom printed lines of its own on stderr and Pinocchio's message named no joint."""
    text = default_urdf_path().read_text()
    joint2 = re.search(r'<joint name="joint2".*?</joint>', text, re.S)
    assert joint2 is not None
    block = joint2.group(0)
    if old in block:  # change joint2 (the first occurrence otherwise)
        text = text.replace(block, block.replace(old, new, 1))
    else:
        assert old in text
        text = text.replace(old, new, 1)
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(URDFError) as info:
        RobotModel(path)
    assert fragment in str(info.value), str(info.value)
    assert capfd.readouterr().err == ""  # nothing from urdfdom on stderr
