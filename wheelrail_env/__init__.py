"""wheelrail: real-time estimation of wheel-rail adhesion from a wheelset's lateral dynamics.

The physics lives in one module per idea: :mod:`params` (wheelset parameters), :mod:`creep` (creep curves and
the catalogue of rail conditions), :mod:`track` (irregularity spectra and synthesis), :mod:`plant` (the
nonlinear wheelset, eqs. 1-9), :mod:`linear` (the small-signal models, eqs. 12-16) and :mod:`sensors`; the
estimator in :mod:`filters`, :mod:`bank`, :mod:`residuals` and :mod:`imm` (the Bayesian multiple-model
estimator); estimation from recorded data in :mod:`recording`, :mod:`estimate` and :mod:`calibration`; the
environments in :mod:`config`, :mod:`scenario`, :mod:`fleet`, :mod:`observation`, :mod:`adhesion_env`,
:mod:`traction_env` and :mod:`vector_env`, registered with gymnasium on import (:mod:`registration`), and
stable-baselines3's VecEnv over the native vector form (:mod:`sb3_vec_env`, ``wheelrail_env.NativeVecEnv``,
imported on first use).
"""

from .envs.adhesion_env import AdhesionEstimationEnv
from .envs.config import ADHESION_CLASS_NAMES, ADHESION_THRESHOLDS, EnvConfig, make_config
from .envs.registration import ENVIRONMENTS, register_environments
from .envs.traction_env import TractionControlEnv
from .envs.vector_env import AdhesionEstimationVectorEnv, TractionControlVectorEnv, WheelRailVectorEnv
from .errors import (
    CalibrationError,
    ConfigError,
    DesignError,
    InputShapeError,
    InvalidSampleError,
    MissingColumnError,
    ParameterError,
    RecordingError,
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


def __getattr__(name: str):
    """``NativeVecEnv`` (envs/sb3_vec_env.py) loads stable-baselines3, which nothing else here needs: it is
    imported on first use only, so ``import wheelrail_env`` works without stable-baselines3 installed."""
    if name == "NativeVecEnv":
        from .envs.sb3_vec_env import NativeVecEnv

        return NativeVecEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "PAPER_CURVES", "RAIL_CONDITIONS", "CreepCurve", "ExponentialCurve", "PolachCurve", "TabulatedCurve",
    "creep_coefficients", "creep_curve", "creep_forces", "rail_condition", "InputShapeError", "ParameterError",
    "SpeedRangeError", "UnknownConditionError", "WheelrailError", "DesignError", "InvalidSampleError", "BankOutput",
    "BankSetup", "DesignPoint", "FilterBank", "KalmanBucyFilter", "design_bank", "design_filter", "paper_designs",
    "reformulated_model", "small_signal_model", "WheelsetParams",
    "WheelsetPlant", "max_stable_step", "state_derivative", "steady_traction_state", "Sensors", "SensorSpec",
    "SimulationConfig", "simulate", "TrackProfile", "alignment_spectrum", "synthesise", "__version__",
    "AdhesionEstimationEnv", "TractionControlEnv", "WheelRailVectorEnv", "AdhesionEstimationVectorEnv",
    "TractionControlVectorEnv", "EnvConfig", "ConfigError", "make_config", "ADHESION_CLASS_NAMES",
    "ADHESION_THRESHOLDS", "ENVIRONMENTS", "register_environments", "IMMEstimator", "IMMOutput", "ModelPeaks",
    "estimate_adhesion", "AdhesionEstimator", "EstimateSeries", "EstimatorConfig", "Sample", "Recording",
    "read_recording", "Calibration", "load_calibration", "RecordingError", "MissingColumnError", "UnknownUnitError",
    "TimestampError", "CalibrationError", "UnknownOptionError",
]
