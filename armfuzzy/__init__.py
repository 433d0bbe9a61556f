"""armfuzzy: SMC, fuzzy SMC and adaptive fuzzy SMC of robot arms on Pinocchio.

Data path: URDF -> :class:`RobotModel` -> controller -> :func:`simulate` ->
:class:`SimulationResult` -> indices, plots, HTML.
"""

from . import robots
from .controllers import (
    AFSMC,
    CONTROLLERS,
    FSMC,
    PID,
    REGISTRY,
    SMC,
    AdaptiveSMC,
    ComputedTorque,
    ControllerSpec,
    GainSpec,
    SlidingModeController,
    default_gains,
    make_controller,
    register,
)
from .errors import (
    ArmfuzzyError,
    ArmfuzzyWarning,
    InputError,
    SimulationDiverged,
    UnreachableError,
    URDFError,
)
from .experiment import compare, run_scenario
from .model import RobotModel, load_robot
from .payload import Payload
from .result import JointLimits, SimulationResult
from .simulate import OpenLoop, TorqueSource, simulate
from .urdf import check_meshes, check_urdf, default_urdf_path

__version__ = "0.1.0"

__all__ = [
    "AFSMC",
    "CONTROLLERS",
    "FSMC",
    "PID",
    "REGISTRY",
    "SMC",
    "AdaptiveSMC",
    "ArmfuzzyError",
    "ArmfuzzyWarning",
    "ComputedTorque",
    "ControllerSpec",
    "GainSpec",
    "InputError",
    "JointLimits",
    "OpenLoop",
    "Payload",
    "RobotModel",
    "SimulationDiverged",
    "SimulationResult",
    "SlidingModeController",
    "TorqueSource",
    "URDFError",
    "UnreachableError",
    "check_meshes",
    "check_urdf",
    "compare",
    "default_gains",
    "default_urdf_path",
    "load_robot",
    "make_controller",
    "register",
    "robots",
    "run_scenario",
    "simulate",
]
