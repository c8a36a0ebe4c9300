"""fosc-mj: Bin Yao's adaptive robust control of the floating oscillator, validated in MuJoCo."""

from fosc_mj.errors import ConfigError, FoscError, SimulationDiverged
from fosc_mj.model import EngineOptions, load, params_from_model
from fosc_mj.params import MotorConstants, PlantParams
from fosc_mj.plant import Plant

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
