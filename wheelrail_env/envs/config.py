"""Every option of the environments, in one frozen dataclass: :class:`EnvConfig`.

``gymnasium.make(id, **options)`` accepts any of its fields as keyword arguments; :func:`make_config` turns
them into a validated config and raises :class:`ConfigError` naming the option when one is unknown or
invalid (an unknown one raises its subclass :class:`UnknownOptionError`, also a ``TypeError`` as for any
unknown keyword argument; both live in errors.py). Defaults reproduce the seed paper's setting (its
four-filter bank, FRA-class track, MEMS sensors) inside randomised episodes; ``docs/environments.md``
explains each choice and the measurements behind it.

Adhesion classes follow the paper's practical thresholds (sec. 4): at least 0.25 (traction and braking
fine), 0.10 to 0.25 (braking fine, traction limited), 0.05 to 0.10, below 0.05. Class indices grow with the
adhesion, so that "over-estimating the grip", the unsafe error, is a predicted index above the true one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from ..errors import ConfigError, ParameterError, UnknownConditionError, UnknownOptionError
from ..estimation.conditioning import DEFAULT_HIGHPASS
from ..estimation.filters import paper_designs
from ..estimation.imm import (
    DEFAULT_SWITCH_RATE,
    LIKELIHOOD_SCALE_RANGE,
    SWITCH_RATE_RANGE,
    plausible_likelihood_scale,
    plausible_switch_rate,
)
from ..physics.conditions import creep_curve
from ..physics.creep import CreepCurve
from ..physics.curve_generator import DISTRIBUTIONS, CurveDistribution, check_disjoint, check_not_drawable
from ..physics.params import MAX_SPEED, MIN_SPEED, MODELS, WheelsetParams, wheelset_params
from ..physics.plant import MAX_TIME_STEP
from ..physics.sensors import SENSOR_SETS, SensorSpec
from ..physics.track import alignment_spectrum

#: Lower edges (peak adhesion, -) of classes 1, 2, 3; class 0 lies below the first.
ADHESION_THRESHOLDS = (0.05, 0.10, 0.25)
#: Names of the default classes, index 0 (least grip) to 3 (most).
ADHESION_CLASS_NAMES = ("below 0.05", "0.05-0.10", "0.10-0.25", "at least 0.25")
#: Tolerance of the class boundaries, so that a curve built to peak at exactly 0.10 (C_C) is in [0.10, 0.25).
CLASS_TOLERANCE = 1e-9

#: Conditions the agents may train on: the paper's design curves (C_A..C_D) and the catalogue's physical
#: contaminants. Each default class holds at least one of them.
DEFAULT_TRAIN_CONDITIONS = ("C_A", "C_B", "C_C", "C_D", "dry", "wet", "damp", "ice", "oil", "leaves", "sanded",
                            "polach-dry", "polach-wet")
#: What train_conditions defaults to (issue #17): the curve generator's TRAINING_DISTRIBUTION
#: (physics/curve_generator.py), a fresh curve per patch with peak, peak creepage and initial slope drawn apart,
#: so that slope cannot stand in for peak; DEFAULT_TRAIN_CONDITIONS, the catalogue list, by option.
DEFAULT_TRAIN_SOURCE: tuple[str, ...] | CurveDistribution = DISTRIBUTIONS["generator"]
#: The paper's remaining curves, never drawn in training episodes: peaks 0.35, 0.25, 0.15, 0.03, so classes 3, 3,
#: 2 and 0 (none lies in [0.05, 0.10); pass heldout_conditions to test that class on unseen curves).
DEFAULT_HELDOUT_CONDITIONS = ("C_E", "C_F", "C_G", "C_H")

#: Reference adhesion of the torque features and of the demand: torque / (2 N r_o ADHESION_REFERENCE).
ADHESION_REFERENCE = 0.5
#: Regions of operation reported in ``info["region"]``, in index order.
REGIONS = ("linear", "saturation", "slip")
#: Utilisation (adhesion in use / peak adhesion) from which the wheelset counts as in its saturation region;
#: the paper's saturation-region filters sit at 0.9, its linear-region filter at 0.
SATURATION_UTILISATION = 0.5

_OBSERVATIONS = ("residuals", "residuals+measured")
_ACTIONS = ("discrete", "continuous")
_MODES = ("traction", "braking")
_SPLITS = ("train", "heldout")


@dataclass(frozen=True)
class EnvConfig:
    """Options of AdhesionEstimation and TractionControl; ``docs/environments.md`` tabulates them."""

    # -- time ------------------------------------------------------------------------------------------------
    episode_seconds: float = 30.0
    """Simulated time of an episode, s, after the warm-up; the episode truncates there."""
    decision_interval: float = 0.1
    """Simulated time between two agent decisions, s."""
    control_interval: float = 0.01
    """Period of the drive's own slip protection (AdhesionEstimation), s; divides decision_interval."""
    time_step: float = 1e-3
    """Plant step and sensor sample interval, s (the paper's 1 kHz)."""
    warmup_seconds: float = 1.0
    """Coasting run before the first observation, s, so that the residual windows are full (0: none)."""

    # -- rail ------------------------------------------------------------------------------------------------
    train_conditions: tuple[str | CreepCurve, ...] | CurveDistribution = DEFAULT_TRAIN_SOURCE
    """Rail conditions of training episodes: catalogue names or CreepCurve objects, each patch drawing one uniformly;
    or a curve distribution (physics/curve_generator.py; or its name, "generator"), each patch drawing a fresh
    curve from it."""
    heldout_conditions: tuple[str | CreepCurve, ...] | CurveDistribution = DEFAULT_HELDOUT_CONDITIONS
    """Rail conditions kept for evaluation, as train_conditions ("generator-heldout": the generator's held-out
    region); never drawn when split="train", and disjoint from the above."""
    split: str = "train"
    """Which set the patches draw from: "train" or "heldout"."""
    patch_length: tuple[float, float] = (100.0, 400.0)
    """Range of a contamination patch's length, m (uniform)."""

    # -- randomised run ------------------------------------------------------------------------------------------
    speed_range: tuple[float, float] = (15.0, 30.0)
    """Range of the initial forward speed, m/s (uniform)."""
    tracks: tuple[str, ...] = ("fra3", "fra4", "fra5")
    """Alignment spectra an episode's track is synthesised from (one drawn per episode)."""
    design_track: str = "fra4"
    """Alignment spectrum the bank's filters are designed for, whatever the episode's track: a train knows its
    line's nominal class, not the class of the track under it today (issue #15: no oracle knowledge). The default,
    FRA class 4, is the middle of ``tracks``."""
    noise_range: tuple[float, float] = (0.5, 1.5)
    """Range of the factor on every sensor noise density (uniform); the filters keep the nominal design."""
    speed_reference_error: float = 0.005
    """Largest relative error of the train's speed reference (uniform in +-, drawn per episode), -."""

    # -- traction demand -------------------------------------------------------------------------------------
    mode: str = "traction"
    """"traction" (positive torque) or "braking" (negative torque, the wheel slides instead of slipping)."""
    demand_phase_seconds: tuple[float, float] = (2.0, 6.0)
    """Range of the duration of one phase of the driver's demand, s (uniform)."""
    demand_mix: tuple[float, float, float] = (0.25, 0.35, 0.40)
    """Probabilities of a coasting, a moderate and a high demand phase."""
    moderate_demand: tuple[float, float] = (0.02, 0.08)
    """Range of a moderate demand, as adhesion: torque / (2 N r_o), -."""
    high_demand: tuple[float, float] = (0.15, 0.45)
    """Range of a high demand, as adhesion, -: above a low-adhesion rail's peak, so the wheelset saturates."""
    demand_rate: float = 0.25
    """Slew limit of the drive's torque, as adhesion per second (1/s)."""

    # -- drive's own slip protection (AdhesionEstimation) ------------------------------------------------------
    slip_threshold: float = 0.03
    """Measured creepage (-) beyond which the drive cuts its torque."""
    slip_cut: float = 0.5
    """Factor the drive applies to its torque limit at each control period above the threshold."""
    slip_recovery: float = 0.5
    """Rate at which the limit recovers towards the full demand, 1/s."""

    # -- filter bank -------------------------------------------------------------------------------------------
    window: float = 1.0
    """Moving window of the residuals, s."""
    band_limit: float | None = 20.0
    """Band limit of the residuals, Hz (None: raw innovations)."""
    highpass_hz: float | None = DEFAULT_HIGHPASS
    """Corner of the bias-blind conditioner, Hz (estimation/conditioning.py: a first-order DC-blocking high-pass
    on the gyro and accelerometer before the bank and the IMM), 0.1 Hz by default for both models; None: off, the
    paper's bank (the paper command's Table 1 runs without it). With it a sensor's turn-on bias leaves the
    residuals as they were (docs/filters.md, "Sensor biases")."""
    filter3: str = "C_D"
    """Design curve of filter 3 (must not be a held-out condition)."""
    design_speed_step: float = 1.0
    """Grid of the bank's design speeds, m/s: the bank is redesigned when the speed moves to another cell."""
    design_adhesion_step: float | None = None
    """Grid of the bank's design adhesion in use, - (None: off, the paper's fixed operating points): filters 1-3
    then sit where their curves carry the adhesion in use measured from the drive, |torque| / (2 N r_o)
    (filters.scheduled_designs), redesigned from a cache when it moves 0.75 of a cell away, as for the speed."""
    imm: bool = False
    """Also run the IMM estimator (imm.py) over the bank's four models: ``info["model_probabilities"]`` then
    holds each model's probability at the decision (about 1 us more per sample and wheelset)."""
    imm_switch_rate: float = DEFAULT_SWITCH_RATE
    """The IMM's expected rate of switching between models, 1/s (imm.transition_matrix)."""
    imm_conditions: tuple[str, ...] = ()
    """The IMM's own model set (empty: the bank's four filters, followed through their redesigns): one model per
    named training condition, each designed where its curve carries the adhesion in use measured from the drive
    (filters.operating_point_designs), on the grid of ``design_adhesion_step`` (0.025 when that is None), from a
    cache; at least two, none a held-out condition."""
    imm_likelihood_scale: float = 1.0
    """kappa, the factor on each sample's log-likelihood in the IMM's probabilities (imm.IMMEstimator), in
    [1e-4, 1]: 1 treats the 1 kHz innovations as independent (the textbook IMM); 1 / tau counts tau
    correlated samples as one (imm.likelihood_scale_of, which the IMM agent's training estimates)."""
    info_strings: bool = True
    """Whether ``info`` carries the truth's four text entries (class_name, condition, region, track); False
    leaves only numbers and arrays (their indices adhesion_class and region_index stay), which is what
    libraries that turn ``info`` into tensors (TorchRL, RLlib) can hold."""

    # -- observation, action, reward ------------------------------------------------------------------------
    observation: str = "residuals+measured"
    """"residuals" (the four residuals) or "residuals+measured" (plus torque, wheel creepages, speed)."""
    residual_ceiling: float = 10.0
    """Upper bound of the residual features (a residual above it, a wheel far past its peak, is clipped)."""
    action_type: str = "discrete"
    """AdhesionEstimation: "discrete" (a class) or "continuous" (the estimated peak adhesion)."""
    thresholds: tuple[float, ...] = ADHESION_THRESHOLDS
    """Class boundaries, peak adhesion, increasing."""
    overestimate_penalty: float = 2.0
    """Penalty per class of over-estimation (the unsafe direction)."""
    underestimate_penalty: float = 1.0
    """Penalty per class of under-estimation."""
    observe_previous_estimate: bool = False
    """AdhesionEstimation: whether the observation ends with the class answered at the previous decision, one-hot
    (``previous_class_0`` ..; all zero before an episode's first answer), so that a policy can weigh a change of
    answer (``change_penalty``). A deployed agent fills these features with its own last answer
    (agents/policies.py)."""
    change_penalty: float = 0.0
    """AdhesionEstimation: reward subtracted when the answer differs from the previous decision's (a learned cost
    on class changes, against the flicker of issue #17); needs ``observe_previous_estimate``, since a reward
    that depends on a hidden previous answer is not a function of the observation."""
    slip_penalty: float = 1.0
    """TractionControl: penalty per peak creepage beyond the curve's peak creepage."""
    slip_limit: float = 0.2
    """TractionControl: creepage magnitude (-) that ends the episode (a wheel slip or slide event)."""
    termination_penalty: float = 10.0
    """TractionControl: reward subtracted when the episode ends on a slip or slide event."""
    min_speed: float = 5.0
    """Speed (m/s) below which an episode truncates (a braking train has stopped)."""

    # -- hardware ----------------------------------------------------------------------------------------------
    model: str = "realistic"
    """The physical model (issue #15): "realistic" (the default) is the suspended wheelset of the Manchester
    Benchmarks' passenger vehicle with gravitational stiffness, spin and flange (params.REALISTIC_WHEELSET),
    sensors on the axlebox with turn-on biases and the gravity of the wheelset's roll (sensors.REALISTIC_SENSORS),
    filters designed on the linearised full plant with a shaped track model; "paper" is the seed paper's
    simplified wheelset, ideal sensors and its eq. 15 filters with a white track model (Table 1 reproduces with
    it). Both run the bias-blind 0.1 Hz measurement conditioner (``highpass_hz``). ``params`` and ``sensors``
    left at their defaults follow it. On the realistic wheelset the residual signal is weaker than on the
    paper's (docs/model.md, "Status of the realistic model"): the stiff primary yaw suspension locks the yaw
    below the gyro's noise, and the agents lean more on the measured drive."""
    params: WheelsetParams | None = None
    """Wheelset and vehicle (params.py; None: the model's wheelset); its speed field is replaced by the drawn
    initial speed. Read the resolved value as :attr:`plant_params`."""
    design_params: WheelsetParams | None = None
    """Wheelset the bank's filters are designed for (None: ``params``); the plant runs on ``params``, so a
    robustness run perturbs ``params`` and keeps the nominal design here. Its speed field is replaced by the
    design speed, as that of ``params`` is."""
    sensors: SensorSpec | None = None
    """Nominal sensors (None: the model's set): the filters are designed for their noise densities; episodes
    scale the noise by noise_range. Read the resolved value as :attr:`sensor_spec`."""
    drop_fraction: float = 0.0
    """Share of inertial sensor samples (gyro and accelerometer together) lost, independently per sample, in
    [0, 0.5]; a lost sample is NaN, which the bank skips (the filters predict through it)."""

    def __post_init__(self) -> None:
        for name in ("train_conditions", "heldout_conditions"):
            value = getattr(self, name)
            if isinstance(value, str) and value in DISTRIBUTIONS:
                object.__setattr__(self, name, DISTRIBUTIONS[value])
        for name in ("train_conditions", "heldout_conditions", "tracks", "thresholds", "patch_length", "speed_range",
                     "noise_range", "demand_phase_seconds", "demand_mix", "moderate_demand", "high_demand"):
            value = getattr(self, name)
            if isinstance(value, CurveDistribution) and name.endswith("_conditions"):
                continue
            if isinstance(value, (str, CreepCurve)) or not hasattr(value, "__iter__"):
                raise ConfigError(f"{name} must be a sequence, got {value!r}")
            object.__setattr__(self, name, tuple(value))
        imm_conditions: object = self.imm_conditions
        if isinstance(imm_conditions, list):  # as JSON (train.py --option) gives it
            object.__setattr__(self, "imm_conditions", tuple(imm_conditions))
        _check_time(self)
        _check_choices(self)
        _check_ranges(self)
        _check_conditions(self)
        _check_scalars(self)

    @property
    def decision_samples(self) -> int:
        """Plant steps (sensor samples) per decision."""
        return int(round(self.decision_interval / self.time_step))

    @property
    def control_samples(self) -> int:
        """Plant steps per period of the drive's slip protection."""
        return int(round(self.control_interval / self.time_step))

    @property
    def max_steps(self) -> int:
        """Decisions in an episode that runs to its time limit: the first whose end reaches ``episode_seconds``
        (to within adhesion_env.truncated_now's 1e-9 s), so ``episode_seconds=5.05`` gives 51 decisions of 0.1 s."""
        return max(1, math.ceil((self.episode_seconds - 1e-9) / self.decision_interval))

    @property
    def condition_source(self) -> tuple[CreepCurve, ...] | CurveDistribution:
        """What this config's patches draw from (its split's set): a tuple of curves, or a curve distribution."""
        chosen = self.train_conditions if self.split == "train" else self.heldout_conditions
        if isinstance(chosen, CurveDistribution):
            return chosen
        return tuple(creep_curve(c) for c in chosen)

    @property
    def conditions(self) -> tuple[CreepCurve, ...]:
        """The curves this config's episodes draw from (its split's set). Raises ConfigError when that set is a
        curve distribution (it has no finite list: see :attr:`condition_source`)."""
        source = self.condition_source
        if isinstance(source, CurveDistribution):
            raise ConfigError(f"split {self.split!r} draws from curve distribution {source.name}, not a list of "
                              "curves: read condition_source")
        return source

    @property
    def placeholder_condition(self) -> CreepCurve:
        """A curve to build a plant with before any episode starts: the split's first curve, or the catalogue's
        C_A when the split draws from a distribution (every episode's start replaces it)."""
        source = self.condition_source
        return creep_curve("C_A") if isinstance(source, CurveDistribution) else source[0]

    @property
    def plant_params(self) -> WheelsetParams:
        """The plant's wheelset: ``params``, or the model's (params.wheelset_params) when None."""
        return wheelset_params(self.model) if self.params is None else self.params

    @property
    def sensor_spec(self) -> SensorSpec:
        """The nominal sensors: ``sensors``, or the model's set (sensors.SENSOR_SETS) when None."""
        return SENSOR_SETS[self.model] if self.sensors is None else self.sensors

    @property
    def track_model(self) -> str:
        """The filters' track model: "shaped" for the realistic model, the paper's "white" otherwise."""
        return "shaped" if self.model == "realistic" else "white"

    @property
    def filter_params(self) -> WheelsetParams:
        """The wheelset the bank's filters are designed for: ``design_params``, or the plant's when None."""
        return self.plant_params if self.design_params is None else self.design_params

    @property
    def n_classes(self) -> int:
        """Number of adhesion classes."""
        return len(self.thresholds) + 1


def make_config(config: EnvConfig | None = None, **options: Any) -> EnvConfig:
    """``config`` (default EnvConfig()) with ``options`` replaced. An unknown option raises UnknownOptionError (a
    ConfigError and a TypeError, worded as Python words an unexpected keyword argument), an invalid value
    ConfigError (a ValueError); both name the option."""
    base = EnvConfig() if config is None else config
    if not isinstance(base, EnvConfig):
        raise ConfigError(f"config must be an EnvConfig, got {type(base).__name__}")
    valid = {f.name for f in fields(EnvConfig)}
    unknown = sorted(set(options) - valid)
    if unknown:
        raise UnknownOptionError(f"got an unexpected keyword argument {unknown[0]!r}: unknown environment option; "
                                 f"valid options: {', '.join(sorted(valid))}")
    try:
        return replace(base, **options)
    except ConfigError:
        raise
    except (ParameterError, TypeError) as error:
        raise ConfigError(f"invalid environment option: {error}") from None


def adhesion_class(peak_adhesion: np.ndarray | float, thresholds: tuple[float, ...] = ADHESION_THRESHOLDS
                   ) -> np.ndarray:
    """Class index (0 = least grip) of each peak adhesion (-): the number of thresholds it reaches."""
    return np.searchsorted(np.asarray(thresholds), np.asarray(peak_adhesion) + CLASS_TOLERANCE, side="right")


# ---------------------------------------------------------------------------------------------------------
# Validation, one rule per option, each naming the option it checks
# ---------------------------------------------------------------------------------------------------------
def _require(ok: bool, name: str, value: object, rule: str) -> None:
    if not ok:
        raise ConfigError(f"option {name}={value!r} is invalid: {rule}")


def _is_number(value: object) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.floating, np.integer)) \
        and math.isfinite(value)


#: Upper bounds that keep an episode's arrays to a few tens of MB per wheelset (docs/environments.md, "Options"):
#: an hour of running is 108 km of synthesised track at 30 m/s.
MAX_EPISODE_SECONDS = 3600.0
MAX_WARMUP_SECONDS = 60.0
MAX_WINDOW_SECONDS = 60.0
MAX_DECISION_INTERVAL = 10.0
#: Shortest contamination patch, m: the patch boundary is quantised to v x decision_interval anyway.
MIN_PATCH_LENGTH = 1.0


def _check_time(c: EnvConfig) -> None:
    _require(_is_number(c.time_step) and 0.0 < c.time_step <= MAX_TIME_STEP, "time_step", c.time_step,
             f"must lie in (0, {MAX_TIME_STEP}] s")
    for name in ("decision_interval", "control_interval"):
        value = getattr(c, name)
        _require(_is_number(value) and 0.0 < value <= MAX_DECISION_INTERVAL, name, value,
                 f"must be a positive number of seconds, at most {MAX_DECISION_INTERVAL:g}")
        samples = value / c.time_step
        _require(abs(samples - round(samples)) < 1e-6 and round(samples) >= 1, name, value,
                 f"must be a whole number of time steps ({c.time_step} s)")
    ratio = c.decision_interval / c.control_interval
    _require(round(ratio) >= 1 and abs(ratio - round(ratio)) < 1e-6, "control_interval", c.control_interval,
             f"must divide decision_interval ({c.decision_interval} s)")
    _require(_is_number(c.episode_seconds) and c.decision_interval <= c.episode_seconds <= MAX_EPISODE_SECONDS,
             "episode_seconds", c.episode_seconds,
             f"must be at least one decision interval and at most {MAX_EPISODE_SECONDS:g} s")
    _require(_is_number(c.warmup_seconds) and 0.0 <= c.warmup_seconds <= MAX_WARMUP_SECONDS, "warmup_seconds",
             c.warmup_seconds, f"must lie in [0, {MAX_WARMUP_SECONDS:g}] s")


def _check_choices(c: EnvConfig) -> None:
    for name, choices in (("observation", _OBSERVATIONS), ("action_type", _ACTIONS), ("mode", _MODES),
                          ("split", _SPLITS)):
        _require(getattr(c, name) in choices, name, getattr(c, name), f"choose one of {', '.join(choices)}")
    _require(bool(c.tracks), "tracks", c.tracks, "give at least one spectrum name")
    for name, track in (*(("tracks", t) for t in c.tracks), ("design_track", c.design_track)):
        try:
            alignment_spectrum(track)
        except (ParameterError, UnknownConditionError, KeyError, TypeError) as error:
            raise ConfigError(f"option {name} holds {track!r}: {error}") from None
    _require(c.model in MODELS, "model", c.model, f"choose one of {', '.join(MODELS)}")
    _require(c.params is None or isinstance(c.params, WheelsetParams), "params", c.params,
             "must be a WheelsetParams or None (the model's wheelset)")
    _require(c.design_params is None or isinstance(c.design_params, WheelsetParams), "design_params",
             c.design_params, "must be a WheelsetParams or None (the filters are designed for params)")
    _require(c.sensors is None or isinstance(c.sensors, SensorSpec), "sensors", c.sensors,
             "must be a SensorSpec or None (the model's sensors)")


def _check_range(c: EnvConfig, name: str, low: float, high: float) -> None:
    value = getattr(c, name)
    _require(len(value) == 2 and all(_is_number(v) for v in value) and low <= value[0] <= value[1] <= high,
             name, value, f"must be (lowest, highest) with {low} <= lowest <= highest <= {high}")


def _check_ranges(c: EnvConfig) -> None:
    _check_range(c, "patch_length", MIN_PATCH_LENGTH, math.inf)
    _check_range(c, "speed_range", MIN_SPEED, MAX_SPEED)
    _check_range(c, "noise_range", 0.0, 100.0)
    _check_range(c, "demand_phase_seconds", 1e-3, math.inf)
    _check_range(c, "moderate_demand", 0.0, ADHESION_REFERENCE)
    _check_range(c, "high_demand", 0.0, ADHESION_REFERENCE)
    mix = c.demand_mix
    _require(len(mix) == 3 and all(_is_number(p) and p >= 0.0 for p in mix) and abs(sum(mix) - 1.0) < 1e-9,
             "demand_mix", mix, "must be three probabilities (coast, moderate, high) summing to 1")
    thresholds = c.thresholds
    _require(len(thresholds) >= 1 and all(_is_number(t) and t > 0.0 for t in thresholds)
             and all(a < b for a, b in zip(thresholds, thresholds[1:])), "thresholds", thresholds,
             "must be positive and increasing")
    _require(c.min_speed < c.speed_range[0], "min_speed", c.min_speed, "must lie below the lowest initial speed")
    _require(_is_number(c.min_speed) and c.min_speed >= MIN_SPEED, "min_speed", c.min_speed,
             f"must be at least {MIN_SPEED} m/s, the plant's lower limit")


def _check_conditions(c: EnvConfig) -> None:
    """Train and held-out sets disjoint (curve lists by name and parameters; a distribution against a list: no
    listed curve drawable from it; two distributions: curve_generator.check_disjoint), and no bank design on a
    held-out curve. Overlaps raise ConditionOverlapError (a ConfigError)."""
    curves: dict[str, list[CreepCurve]] = {}
    distributions: dict[str, CurveDistribution] = {}
    for name in ("train_conditions", "heldout_conditions"):
        value = getattr(c, name)
        if isinstance(value, CurveDistribution):
            distributions[name] = value
            continue
        _require(bool(value), name, value, "give at least one condition")
        try:
            curves[name] = [creep_curve(item) for item in value]
        except UnknownConditionError as error:
            raise ConfigError(f"option {name}: {error}") from None
    try:
        designs = paper_designs(c.filter3)
    except (UnknownConditionError, ParameterError) as error:
        raise ConfigError(f"option filter3: {error}") from None
    if len(distributions) == 2:
        check_disjoint(distributions["train_conditions"], distributions["heldout_conditions"])
    elif "train_conditions" in distributions:
        check_not_drawable(distributions["train_conditions"], tuple(curves["heldout_conditions"]))
    elif "heldout_conditions" in distributions:
        check_not_drawable(distributions["heldout_conditions"], tuple(curves["train_conditions"]))
    if "heldout_conditions" in distributions:
        _require(not any(distributions["heldout_conditions"].could_draw(d.curve) for d in designs), "filter3",
                 c.filter3, f"the bank would be designed on a curve of {distributions['heldout_conditions'].name}")
        return
    held_out = curves["heldout_conditions"]
    for curve in curves.get("train_conditions", []):
        for other in held_out:
            _require(curve.name != other.name and not _same_curve(curve, other), "train_conditions", curve.name,
                     f"is also a held-out condition ({other.name}); the two sets must be disjoint")
    for design in designs:
        for other in held_out:
            _require(not _same_curve(design.curve, other) and design.curve.name != other.name, "filter3",
                     c.filter3, f"the bank would be designed on held-out condition {other.name}")
    for name in c.imm_conditions if isinstance(c.imm_conditions, tuple) else ():
        try:
            imm_curve = creep_curve(name)
        except (UnknownConditionError, ParameterError) as error:
            raise ConfigError(f"option imm_conditions: {error}") from None
        for other in held_out:
            _require(not _same_curve(imm_curve, other) and imm_curve.name != other.name, "imm_conditions",
                     c.imm_conditions, f"the IMM would be designed on held-out condition {other.name}")


def _same_curve(first: CreepCurve, second: CreepCurve) -> bool:
    return first.family == second.family and np.array_equal(first.coefficients(), second.coefficients())


def _check_scalars(c: EnvConfig) -> None:
    positive = ("demand_rate", "slip_threshold", "slip_recovery", "window", "design_speed_step", "residual_ceiling",
                "slip_limit")
    for name in positive:
        _require(_is_number(getattr(c, name)) and getattr(c, name) > 0.0, name, getattr(c, name), "must be > 0")
    non_negative = ("speed_reference_error", "overestimate_penalty", "underestimate_penalty", "slip_penalty",
                    "termination_penalty", "change_penalty")
    for name in non_negative:
        _require(_is_number(getattr(c, name)) and getattr(c, name) >= 0.0, name, getattr(c, name), "must be >= 0")
    _require(c.speed_reference_error < 0.1, "speed_reference_error", c.speed_reference_error, "must be below 0.1")
    _require(_is_number(c.slip_cut) and 0.0 <= c.slip_cut < 1.0, "slip_cut", c.slip_cut, "must lie in [0, 1)")
    _require(c.band_limit is None or (_is_number(c.band_limit) and 0.0 < c.band_limit < 0.5 / c.time_step),
             "band_limit", c.band_limit, "must be None or a frequency below the Nyquist frequency")
    _require(c.highpass_hz is None or (_is_number(c.highpass_hz) and 0.0 < c.highpass_hz < 0.5 / c.time_step),
             "highpass_hz", c.highpass_hz, "must be None or a frequency below the Nyquist frequency")
    _require(c.time_step <= c.window <= MAX_WINDOW_SECONDS, "window", c.window,
             f"must hold at least one sample and last at most {MAX_WINDOW_SECONDS:g} s")
    _require(isinstance(c.imm, (bool, np.bool_)), "imm", c.imm, "must be True or False")
    _require(isinstance(c.imm_conditions, tuple) and all(isinstance(n, str) for n in c.imm_conditions) and
             (not c.imm_conditions or len(set(c.imm_conditions)) >= 2), "imm_conditions", c.imm_conditions,
             "must be () or a tuple of at least two distinct condition names")
    _require(c.design_adhesion_step is None or (_is_number(c.design_adhesion_step) and
                                                 0.005 <= c.design_adhesion_step <= 0.2),
             "design_adhesion_step", c.design_adhesion_step, "must be None or a step in [0.005, 0.2]")
    _require(isinstance(c.info_strings, (bool, np.bool_)), "info_strings", c.info_strings, "must be True or False")
    _require(isinstance(c.observe_previous_estimate, (bool, np.bool_)), "observe_previous_estimate",
             c.observe_previous_estimate, "must be True or False")
    _require(c.change_penalty == 0.0 or c.observe_previous_estimate, "change_penalty", c.change_penalty,
             "needs observe_previous_estimate=True: the policy must see the answer a change is judged against")
    _require(plausible_switch_rate(c.imm_switch_rate), "imm_switch_rate", c.imm_switch_rate,
             f"must be a rate in [{SWITCH_RATE_RANGE[0]:g}, {SWITCH_RATE_RANGE[1]:g}] 1/s")
    _require(plausible_likelihood_scale(c.imm_likelihood_scale), "imm_likelihood_scale", c.imm_likelihood_scale,
             f"must be a number in [{LIKELIHOOD_SCALE_RANGE[0]:g}, {LIKELIHOOD_SCALE_RANGE[1]:g}]")
    _require(_is_number(c.drop_fraction) and 0.0 <= c.drop_fraction <= 0.5, "drop_fraction", c.drop_fraction,
             "must lie in [0, 0.5]")
