"""fosc-mj: Bin Yao's adaptive robust control of the floating oscillator, validated in MuJoCo."""

from fosc_mj.errors import ConfigError, FoscError, SimulationDiverged
from fosc_mj.plant.engine import Plant
from fosc_mj.plant.model import EngineOptions, load, params_from_model
from fosc_mj.plant.params import MotorConstants, PlantParams

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "EngineOptions",
    "FoscError",
    "MotorConstants",
    "Plant",
    "PlantParams",
    "SimulationDiverged",
    "__version__",
    "load",
    "params_from_model",
]
