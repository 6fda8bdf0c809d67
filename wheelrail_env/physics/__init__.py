"""The physics layer: what the wheelset, the rail and the sensors do, with no estimator in sight.

One idea a module: :mod:`.params` (the wheelset's parameters, SI units, with sources), :mod:`.creep` (the
creep-curve families and the combined creep law), :mod:`.conditions` (the catalogue of named rail conditions),
:mod:`.curve_file` (creep curves from JSON files), :mod:`.track` (alignment spectra and their synthesis),
:mod:`.plant` (the nonlinear wheelset, batched RK4), :mod:`.linear` (the small-signal models the filters are
designed on) and :mod:`.sensors`. Nothing here imports from the layers above (estimation, envs, tools).
"""

from .conditions import PAPER_CURVES, RAIL_CONDITIONS, RailCondition, creep_curve, rail_condition
from .creep import CreepCurve, ExponentialCurve, PolachCurve, TabulatedCurve, creep_coefficients, creep_forces
from .curve_file import curve_to_json, load_curves
from .linear import LinearModel, reformulated_model, small_signal_model
from .params import WheelsetParams
from .plant import PlantOutput, WheelsetPlant, max_stable_step, state_derivative, steady_traction_state
from .sensors import Sensors, SensorSpec
from .track import AlignmentSpectrum, TrackProfile, alignment_spectrum, synthesise

__all__ = [
    "AlignmentSpectrum",
    "CreepCurve",
    "ExponentialCurve",
    "LinearModel",
    "PAPER_CURVES",
    "PlantOutput",
    "PolachCurve",
    "RAIL_CONDITIONS",
    "RailCondition",
    "SensorSpec",
    "Sensors",
    "TabulatedCurve",
    "TrackProfile",
    "WheelsetParams",
    "WheelsetPlant",
    "alignment_spectrum",
    "creep_coefficients",
    "creep_curve",
    "creep_forces",
    "curve_to_json",
    "load_curves",
    "max_stable_step",
    "rail_condition",
    "reformulated_model",
    "small_signal_model",
    "state_derivative",
    "steady_traction_state",
    "synthesise",
]
