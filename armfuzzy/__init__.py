"""armfuzzy: SMC, fuzzy SMC and adaptive fuzzy SMC of robot arms on Pinocchio.

Data path: URDF -> :class:`RobotModel` -> controller -> :func:`simulate` ->
:class:`SimulationResult` -> indices, plots, HTML.
"""

from . import metrics, realism, robots, scenarios
from .controllers import (
    AFSMC,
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
    FrozenError,
    InputError,
    SimulationDiverged,
    UnreachableError,
    URDFError,
)
from .experiment import compare, run_scenario
from .model import RobotModel, load_robot
from .payload import Payload
from .realism import (
    Actuator,
    Delay,
    Encoder,
    JointFriction,
    Realism,
    SensorNoise,
    VelocityEstimator,
    compare_under_realism,
    plot_realism_torques,
)
from .result import JointLimits, SimulationResult
from .simulate import OpenLoop, TorqueSource, simulate
from .urdf import check_meshes, check_urdf, default_urdf_path

__version__ = "0.1.0"


def __getattr__(name: str):
    # CONTROLLERS follows the registry: a controller added by register() is listed at once.
    if name == "CONTROLLERS":
        from . import controllers as _controllers

        return _controllers.CONTROLLERS
    raise AttributeError(f"module 'armfuzzy' has no attribute {name!r}")


__all__ = [
    "AFSMC",
    "CONTROLLERS",
    "Actuator",
    "Delay",
    "Encoder",
    "JointFriction",
    "Realism",
    "SensorNoise",
    "VelocityEstimator",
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
    "FrozenError",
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
    "compare_under_realism",
    "default_gains",
    "default_urdf_path",
    "load_robot",
    "make_controller",
    "metrics",
    "plot_realism_torques",
    "realism",
    "register",
    "robots",
    "run_scenario",
    "scenarios",
    "simulate",
]
