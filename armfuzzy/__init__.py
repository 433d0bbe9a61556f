"""armfuzzy: SMC, fuzzy SMC and adaptive fuzzy SMC of robot arms on Pinocchio.

Data path: URDF -> :class:`RobotModel` -> controller -> :func:`simulate` ->
:class:`SimulationResult` -> indices, plots, HTML.
"""

from .control.controllers import (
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
from .control.protocol import OpenLoop, TorqueSource
from .core.errors import (
    ArmfuzzyError,
    ArmfuzzyWarning,
    FrozenError,
    InputError,
    OutputError,
    SimulationDiverged,
    UnreachableError,
    URDFError,
)
from .robot import robots
from .robot.model import RobotModel, load_robot
from .robot.payload import Payload
from .robot.urdf import check_meshes, check_urdf, default_urdf_path
from .sim import metrics, realism
from .sim.realism import (
    Actuator,
    Delay,
    Encoder,
    JointFriction,
    Realism,
    SensorNoise,
    VelocityEstimator,
)
from .sim.result import JointLimits, SimulationResult
from .sim.simulate import simulate
from .studies import scenarios
from .studies.experiment import compare, run_scenario
from .studies.scenarios import Scenario, ScenarioSpec, get_scenario, register_scenario

__version__ = "0.1.0"


#: Public names whose modules load only when first used (matplotlib, the comparison study).
_LAZY = {
    "compare_under_realism": ("armfuzzy.studies.realism_comparison", "compare_under_realism"),
    "plot_realism_torques": ("armfuzzy.report.plotting", "plot_realism_torques"),
}


#: Submodules reachable as attributes (``af.animation.export_html``), loaded when first used.
_LAZY_MODULES = {
    "animation": "armfuzzy.report.animation",
    "plotting": "armfuzzy.report.plotting",
    "tuning": "armfuzzy.studies.tuning",
    "sweep": "armfuzzy.studies.sweep",
    "robustness": "armfuzzy.studies.robustness",
    "feasibility": "armfuzzy.sim.feasibility",
    "mjcf": "armfuzzy.robot.mjcf",
    "urdf": "armfuzzy.robot.urdf",
}


def __getattr__(name: str):
    if name in _LAZY or name in _LAZY_MODULES:
        import importlib

        if name in _LAZY_MODULES:
            return importlib.import_module(_LAZY_MODULES[name])
        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    # CONTROLLERS follows the registry: a controller added by register() is listed at once.
    if name == "CONTROLLERS":
        from .control import controllers as _controllers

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
    "OutputError",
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
    "Scenario",
    "ScenarioSpec",
    "get_scenario",
    "register_scenario",
    "scenarios",
    "simulate",
]
