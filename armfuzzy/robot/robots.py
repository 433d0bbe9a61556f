"""Named robots: the thesis arm and the fixed-base arms shipped by example-robot-data.

>>> from armfuzzy import robots
>>> robots.names()[:3]
['thesis', 'ur3', 'ur3_limited']
>>> ur5 = robots.load("ur5")            # doctest: +SKIP

example-robot-data (``pip install "armfuzzy[robots]"``) ships URDFs and meshes only (its
Python loaders are a separate package, not needed here); :func:`data_dir` finds its
``robots`` folder. Each preset fixes the URDF, the tool frame and the joints to lock (grippers
and fingers: armfuzzy controls arms), and, for arms with ``continuous`` joints, builds them as
unbounded revolute joints.
"""

from __future__ import annotations

import os
import sys
import sysconfig
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.errors import InputError
from .model import RobotModel
from .urdf import default_urdf_path

_ERD = Path("share") / "example-robot-data" / "robots"


@dataclass(frozen=True)
class RobotSpec:
    """One named robot.

    Attributes
    ----------
    urdf : str
        URDF path inside example-robot-data's ``robots`` folder ("" for the thesis arm).
    tool_frame : str
        Frame taken as the tool.
    locked_joints : tuple of str
        Joints locked at 0 (grippers, fingers).
    continuous : str
        ``"revolute"`` where the URDF has continuous joints, else ``"refuse"``.
    description : str
    payload_rating : float kg or None
        The maker's rated payload, where known; None: derived from the limits.
    """

    urdf: str
    tool_frame: str
    locked_joints: tuple[str, ...] = ()
    continuous: str = "refuse"
    description: str = ""
    payload_rating: float | None = None


_UR = "ur_description/urdf/"
_SPECS: dict[str, RobotSpec] = {
    "thesis": RobotSpec("", "tool", description="planar 3R arm of the thesis (packaged)"),
    "ur3": RobotSpec(
        _UR + "ur3_robot.urdf", "tool0", description="Universal Robots UR3, 6R", payload_rating=3.0
    ),
    "ur3_limited": RobotSpec(
        _UR + "ur3_joint_limited_robot.urdf", "tool0", description="UR3, joint ranges ±π"
    ),
    "ur5": RobotSpec(
        _UR + "ur5_robot.urdf", "tool0", description="Universal Robots UR5, 6R", payload_rating=5.0
    ),
    "ur5_limited": RobotSpec(
        _UR + "ur5_joint_limited_robot.urdf", "tool0", description="UR5, joint ranges ±π"
    ),
    "ur10": RobotSpec(
        _UR + "ur10_robot.urdf",
        "tool0",
        description="Universal Robots UR10, 6R",
        payload_rating=10.0,
    ),
    "ur10_limited": RobotSpec(
        _UR + "ur10_joint_limited_robot.urdf", "tool0", description="UR10, joint ranges ±π"
    ),
    "panda": RobotSpec(
        "panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
        ("panda_finger_joint1", "panda_finger_joint2"),
        description="Franka Emika Panda, 7R, fingers locked",
        payload_rating=3.0,
    ),
    "kinova": RobotSpec(
        "kinova_description/robots/kinova.urdf",
        "j2s6s200_end_effector",
        continuous="revolute",
        description="Kinova Jaco j2s6s200, 6R (3 continuous joints as unbounded revolute)",
    ),
    "z1": RobotSpec(
        "z1_description/urdf/z1.urdf",
        "gripperStator",
        ("jointGripper",),
        description="Unitree Z1, 6R, gripper locked",
    ),
    "xarm7": RobotSpec(
        "xarm_description/urdf/xarm7.urdf",
        "link_eef",
        description="UFactory xArm7, 7R",
        payload_rating=3.5,
    ),
    # Its jaw stays a joint: its joint and link are both named "gripper", which Pinocchio's
    # buildReducedModel cannot tell apart.
    "so100": RobotSpec(
        "so_arm_description/urdf/so100.urdf",
        "gripper",
        description="SO-100 arm, 5R + jaw joint",
    ),
    "so101": RobotSpec(
        "so_arm_description/urdf/so101.urdf",
        "gripper_frame_link",
        ("gripper",),
        description="SO-101 arm, 5R, jaw locked",
    ),
    "talos_arm": RobotSpec(
        "talos_data/robots/talos_left_arm.urdf",
        "gripper_left_base_link",
        ("gripper_left_joint",),
        description="PAL Talos left arm, 6R, gripper locked",
    ),
    "finger_edu": RobotSpec(
        "finger_edu_description/robots/finger_edu.urdf",
        "finger_tip_link",
        description="Open Dynamic Robot Initiative finger, 3R",
    ),
    "asr_twodof": RobotSpec(
        "asr_twodof_description/urdf/TwoDofs.urdf", "Tip", description="ASR planar 2R arm"
    ),
    "double_pendulum": RobotSpec(
        "double_pendulum_description/urdf/double_pendulum.urdf",
        "link2",
        description="double pendulum, 2R (no limits declared)",
    ),
    "double_pendulum_continuous": RobotSpec(
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
        "link2",
        continuous="revolute",
        description="double pendulum with continuous joints, as unbounded revolute",
    ),
}


def names() -> list[str]:
    """Names :func:`load` accepts (besides a path ending in ``.urdf``)."""
    return list(_SPECS)


def spec(name: str) -> RobotSpec:
    """The preset of a named robot (URDF, tool frame, locked joints)."""
    if name not in _SPECS:
        if not str(name).strip():
            raise InputError(
                f"the robot name is empty; robots: {names()} or a path ending in .urdf"
            )
        if Path(name).is_dir():
            urdfs = sorted(p.name for p in Path(name).glob("*.urdf"))[:3]
            hint = f" (it holds {', '.join(urdfs)})" if urdfs else ""
            raise InputError(
                f"robot {name!r} is a folder{hint}: give its .urdf file, or a name of {names()}"
            )
        raise InputError(f"unknown robot {name!r}; robots: {names()} or a path ending in .urdf")
    return _SPECS[name]


def _candidates() -> list[Path]:
    roots: list[Path] = []
    try:  # the separate loaders package, when installed, knows where the data is
        from example_robot_data.path import EXAMPLE_ROBOT_DATA_MODEL_DIR

        roots.append(Path(EXAMPLE_ROBOT_DATA_MODEL_DIR))
    except ImportError:
        pass
    sites = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"], *sys.path]
    roots += [Path(s) / "cmeel.prefix" / _ERD for s in sites if s]  # the PyPI wheel (cmeel)
    prefixes = [sys.prefix, *os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)]
    prefixes += os.environ.get("CMAKE_PREFIX_PATH", "").split(os.pathsep)
    roots += [Path(p) / _ERD for p in prefixes if p]  # conda, robotpkg, ROS
    return list(dict.fromkeys(roots))


def data_dir() -> Path:
    """example-robot-data's ``robots`` folder.

    Raises
    ------
    armfuzzy.core.errors.InputError
        If it is not installed, naming the pip command and the folders searched.
    """
    candidates = _candidates()
    for root in candidates:
        if root.is_dir():
            return root
    raise InputError(
        'example-robot-data is not installed: pip install "armfuzzy[robots]" '
        f"(searched {[str(c) for c in candidates]})"
    )


def load(name: str | os.PathLike, **kwargs) -> RobotModel:
    """A named robot, or a URDF file, as a :class:`~armfuzzy.robot.model.RobotModel`.

    Parameters
    ----------
    name : str or path
        One of :func:`names`, or a path ending in ``.urdf``, or ``.xml`` / ``.mjcf`` (MJCF).
    **kwargs
        Keyword arguments of :class:`~armfuzzy.robot.model.RobotModel`; for a named robot they
        replace the preset's (``tool_frame``, ``locked_joints``, ``continuous``).

    Returns
    -------
    RobotModel
    """
    if isinstance(name, os.PathLike) or str(name).lower().endswith((".urdf", ".xml", ".mjcf")):
        return RobotModel(Path(name), **kwargs)
    s = spec(str(name))
    options: dict[str, Any] = {
        "tool_frame": s.tool_frame,
        "continuous": s.continuous,
        "payload_rating": s.payload_rating,
    }
    if s.locked_joints:
        options["locked_joints"] = list(s.locked_joints)
    options.update(kwargs)
    path = default_urdf_path() if not s.urdf else data_dir() / s.urdf
    return RobotModel(path, **options)
