"""Bad URDFs and bad states: clear errors that name the problem."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from armfuzzy import InputError, RobotModel, URDFError, default_urdf_path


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
