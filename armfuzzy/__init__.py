"""armfuzzy: SMC, fuzzy SMC and adaptive fuzzy SMC of robot arms on Pinocchio.

Data path: URDF -> :class:`RobotModel` -> controller -> :func:`simulate` ->
:class:`SimulationResult` -> indices, plots, HTML.
"""

from . import robots
from .errors import (
    ArmfuzzyError,
    InputError,
    SimulationDiverged,
    UnreachableError,
    URDFError,
)
from .model import RobotModel, load_robot
from .result import SimulationResult
from .simulate import OpenLoop, TorqueSource, simulate
from .urdf import check_meshes, check_urdf, default_urdf_path

__version__ = "0.1.0"

__all__ = [
    "ArmfuzzyError",
    "InputError",
    "OpenLoop",
    "RobotModel",
    "SimulationDiverged",
    "SimulationResult",
    "TorqueSource",
    "URDFError",
    "UnreachableError",
    "check_meshes",
    "check_urdf",
    "default_urdf_path",
    "load_robot",
    "robots",
    "simulate",
]
