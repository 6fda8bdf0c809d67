"""wheelrail: real-time estimation of wheel-rail adhesion from a wheelset's lateral dynamics.

The package is built in layers, each a subpackage that imports only the ones below it (docs/architecture.md):

* :mod:`wheelrail_env.physics`: wheelset parameters, creep curves and the rail-condition catalogue, track
  irregularities, the nonlinear plant, the small-signal design models, the sensors;
* :mod:`wheelrail_env.estimation`: the Kalman-Bucy filters, the multiple-model bank and its residuals, the IMM;
* :mod:`wheelrail_env.recorded`: estimation from recorded data (CSV in, estimates out);
* :mod:`wheelrail_env.envs`: the Gymnasium environments, registered with gymnasium on import;
* :mod:`wheelrail_env.tools`: simulation, the paper's reproduction, plots and the command line.

The names most users need are re-exported here; ``wheelrail_env.NativeVecEnv`` (stable-baselines3's VecEnv over
the native vector form, envs/sb3_vec_env.py) is imported on first use.
"""

from .envs.adhesion_env import AdhesionEstimationEnv
from .envs.config import ADHESION_CLASS_NAMES, ADHESION_THRESHOLDS, EnvConfig, make_config
from .envs.registration import ENVIRONMENTS, register_environments
from .envs.traction_env import TractionControlEnv
from .envs.vector_env import AdhesionEstimationVectorEnv, TractionControlVectorEnv, WheelRailVectorEnv
from .errors import (
    ArgumentTypeError,
    CalibrationError,
    ConfigError,
    CurveFileError,
    DesignError,
    InputShapeError,
    InvalidSampleError,
    MissingColumnError,
    MissingDependencyError,
    NonFiniteStateError,
    OutputError,
    ParameterError,
    RecordingError,
    RenderModeError,
    ResetNeededError,
    SpeedRangeError,
    TimestampError,
    UnknownConditionError,
    UnknownOptionError,
    UnknownUnitError,
    WheelrailError,
)
from .estimation.bank import BankOutput, FilterBank
from .estimation.filters import BankSetup, DesignPoint, KalmanBucyFilter, design_bank, design_filter, paper_designs
from .estimation.imm import IMMEstimator, IMMOutput, ModelPeaks, estimate_adhesion
from .physics.conditions import PAPER_CURVES, RAIL_CONDITIONS, creep_curve, rail_condition
from .physics.creep import CreepCurve, ExponentialCurve, PolachCurve, TabulatedCurve, creep_coefficients, creep_forces
from .physics.linear import reformulated_model, small_signal_model
from .physics.params import WheelsetParams
from .physics.plant import WheelsetPlant, max_stable_step, state_derivative, steady_traction_state
from .physics.sensors import Sensors, SensorSpec
from .physics.track import TrackProfile, alignment_spectrum, synthesise
from .recorded.calibration import Calibration, load_calibration
from .recorded.estimate import AdhesionEstimator, EstimateSeries, EstimatorConfig, Sample
from .recorded.recording import Recording, read_recording
from .tools.simulate import SimulationConfig, simulate

register_environments()

__version__ = "0.1.0"


def __getattr__(name: str) -> object:
    """``NativeVecEnv`` (envs/sb3_vec_env.py) loads stable-baselines3, which nothing else here needs: it is
    imported on first use only, so ``import wheelrail_env`` works without stable-baselines3 installed."""
    if name == "NativeVecEnv":
        from .envs.sb3_vec_env import NativeVecEnv

        return NativeVecEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "ADHESION_CLASS_NAMES",
    "ADHESION_THRESHOLDS",
    "AdhesionEstimationEnv",
    "AdhesionEstimationVectorEnv",
    "AdhesionEstimator",
    "ArgumentTypeError",
    "BankOutput",
    "BankSetup",
    "Calibration",
    "CalibrationError",
    "ConfigError",
    "CreepCurve",
    "CurveFileError",
    "DesignError",
    "DesignPoint",
    "ENVIRONMENTS",
    "EnvConfig",
    "EstimateSeries",
    "EstimatorConfig",
    "ExponentialCurve",
    "FilterBank",
    "IMMEstimator",
    "IMMOutput",
    "InputShapeError",
    "InvalidSampleError",
    "KalmanBucyFilter",
    "MissingColumnError",
    "MissingDependencyError",
    "ModelPeaks",
    "NonFiniteStateError",
    "OutputError",
    "PAPER_CURVES",
    "ParameterError",
    "PolachCurve",
    "RAIL_CONDITIONS",
    "Recording",
    "RecordingError",
    "RenderModeError",
    "ResetNeededError",
    "Sample",
    "SensorSpec",
    "Sensors",
    "SimulationConfig",
    "SpeedRangeError",
    "TabulatedCurve",
    "TimestampError",
    "TrackProfile",
    "TractionControlEnv",
    "TractionControlVectorEnv",
    "UnknownConditionError",
    "UnknownOptionError",
    "UnknownUnitError",
    "WheelRailVectorEnv",
    "WheelrailError",
    "WheelsetParams",
    "WheelsetPlant",
    "__version__",
    "alignment_spectrum",
    "creep_coefficients",
    "creep_curve",
    "creep_forces",
    "design_bank",
    "design_filter",
    "estimate_adhesion",
    "load_calibration",
    "make_config",
    "max_stable_step",
    "paper_designs",
    "rail_condition",
    "read_recording",
    "reformulated_model",
    "register_environments",
    "simulate",
    "small_signal_model",
    "state_derivative",
    "steady_traction_state",
    "synthesise",
]
