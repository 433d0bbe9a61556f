"""Bad URDFs and bad states: clear errors that name the problem."""

from __future__ import annotations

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
