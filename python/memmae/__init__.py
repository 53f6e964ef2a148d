"""memmae: fault detection and diagnosis of spacecraft reaction wheels.

A deterministic Rust core (plant models, simulator, RLS, EKF banks, MEMMAE and
EMMAE) with a Python API. Units are SI; wheels are numbered from 1.
"""

from __future__ import annotations

from . import _core
from ._core import Diagnoser, Emmae, Memmae, Rls, Step
from .columns import ColumnMap
from .config import SensorConfig, SpacecraftConfig, WheelConfig
from .diagnosis import Diagnosis, StreamingDiagnoser, diagnose, diagnose_file
from .errors import ConfigError, InputError, MemmaeError, NumericalError, TelemetryError
from .estimators import make_estimator
from .scenarios import SCENARIOS, FaultSpec, Maneuver, Scenario, get_scenario
from .simulation import SimRun, Simulator, simulate
from .telemetry import Telemetry, iter_telemetry, read_telemetry

__version__: str = _core.__version__
#: The cause banks' scalar: "f64", or "f32" in a build with the Rust
#: feature ``f32-filters`` (see the embedded docs).
FILTER_SCALAR: str = _core.FILTER_SCALAR

__all__ = [
    "FILTER_SCALAR",
    "SCENARIOS",
    "ColumnMap",
    "ConfigError",
    "Diagnoser",
    "Diagnosis",
    "Emmae",
    "FaultSpec",
    "InputError",
    "Maneuver",
    "Memmae",
    "MemmaeError",
    "NumericalError",
    "Rls",
    "Scenario",
    "SensorConfig",
    "SimRun",
    "Simulator",
    "StreamingDiagnoser",
    "SpacecraftConfig",
    "Step",
    "Telemetry",
    "TelemetryError",
    "WheelConfig",
    "__version__",
    "diagnose",
    "diagnose_file",
    "get_scenario",
    "make_estimator",
    "iter_telemetry",
    "read_telemetry",
    "simulate",
]
