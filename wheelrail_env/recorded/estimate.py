"""Adhesion estimation from recorded or streamed sensor data: :class:`AdhesionEstimator`.

One wheelset's gyro and accelerometer samples go through the paper's four filters twice, as in the
environments (fleet.py): the steady-state :class:`~wheelrail_env.estimation.bank.FilterBank` gives each filter's
band-limited normalised RMS residual (1 s window, 20 Hz band limit), and the
:class:`~wheelrail_env.estimation.imm.IMMEstimator` over the same designs gives each model's probability. The
probabilities become a peak-adhesion estimate, the median of a log-normal mixture with a one-sigma band and
P(peak < 0.10) (imm.estimate_adhesion), using what each model stands for (calibration.py; by default its
design curve's peak).

Gain scheduling. The filters are designed at the recording's sample interval, on a grid of
``design_speed_step`` (1 m/s) in speed, and redesigned for both the bank and the IMM (``set_filters``: the
estimates, windows and probabilities carry on) before the first sample whose speed lies more than 0.75 of a
grid cell from the design speed, the rule of fleet.py's ``_reschedule``. Designs come from
``fleet.bank_designs`` (cached). Without a speed channel the speed is the constant ``EstimatorConfig.speed``
(default the design speed, 20 m/s), flagged ``speed_assumed`` on every sample.

Rules, sample by sample (the flags of :data:`FLAGS`):

* ``out_of_range``: the yaw rate or the lateral acceleration is at or beyond its sensor's full scale
  (``SensorSpec.gyro_range``, ``accel_range``): a saturated or corrupt reading, also flagged ``dropped``;
* ``restarted``: the bank's or the IMM's state became non-finite in this block of samples and restarted (a
  numerical safeguard; with the range check it has not been seen);
* ``dropped``: the yaw rate or the lateral acceleration is missing (NaN/inf) or out of range: the filters
  predict through the sample (the bank and IMM skip it) and the estimate carries on from their prediction;
* ``standstill``: the speed is below params.MIN_SPEED (2 m/s), where the small-signal model, whose terms go
  as 1/v, is undefined; ``overspeed``: above params.MAX_SPEED (100 m/s), where no filter is designed. The
  filters receive NaN (they coast), nothing is divided by the speed, and the sample has no estimate: NaN
  residuals, probabilities and peak, most likely model -1;
* ``speed_held``: the speed channel is missing at this sample: the last valid speed is used; ``no_speed``:
  missing with no valid speed before it: handled as a standstill (no estimate);
* ``gap``: the sample lies inside a gap of the recording (recording.py: all channels NaN), or, streaming,
  samples are missing before it: :meth:`AdhesionEstimator.update` lets the filters predict through the
  missing samples (up to ``max_catch_up`` s, beyond which it restarts them);
* ``resampled``: the recording's timestamps were irregular and the sample was interpolated onto the grid;
* ``warming_up``: fewer than one window of samples has been accepted since the start: the residuals are
  not yet over a full window and the probabilities are still near their uniform start.

:meth:`AdhesionEstimator.run` processes a whole recording in blocks between redesign points through the
compiled bank and IMM; :meth:`AdhesionEstimator.update` processes one sample through the same code, so that
both give the same numbers (tested); :meth:`AdhesionEstimator.run_chunks` runs the chunks of a recording read
in pieces (recording.iter_recording) one after the other, again with the same numbers.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Iterable, Iterator, Mapping, Sequence

import numpy as np

from ..errors import CalibrationError, DesignError, ParameterError, TimestampError
from ..estimation.bank import FilterBank
from ..estimation.filters import DesignPoint, KalmanBucyFilter, bank_designs
from ..estimation.imm import (
    DEFAULT_SWITCH_RATE,
    SWITCH_RATE_RANGE,
    IMMEstimator,
    ModelPeaks,
    estimate_adhesion,
    plausible_switch_rate,
)
from ..estimation.residuals import DEFAULT_BAND_LIMIT, window_samples
from ..physics.conditions import creep_curve
from ..physics.params import MAX_SPEED, MIN_SPEED, WheelsetParams
from ..physics.sensors import SensorSpec
from ..physics.track import alignment_spectrum
from .calibration import Calibration
from .recording import MAX_SAMPLE_TIME, Recording, RecordingStream

#: Per-sample flags, in bit order (see the module docstring).
FLAGS = ("dropped", "standstill", "overspeed", "no_speed", "speed_held", "speed_assumed", "gap", "resampled",
         "warming_up", "out_of_range", "restarted")
FLAG_BITS = {name: 1 << i for i, name in enumerate(FLAGS)}
#: Flags of samples that get no estimate.
NO_ESTIMATE = FLAG_BITS["standstill"] | FLAG_BITS["overspeed"] | FLAG_BITS["no_speed"]
#: A design is kept until the speed is this fraction of a grid cell away from it (fleet.py's rule).
RESCHEDULE_FRACTION = 0.75
#: The braking threshold of the paper's sec. 4: P(peak < 0.10) is the probability that braking is impaired.
BRAKING_THRESHOLD = 0.10


def flag_names(flags: int) -> tuple[str, ...]:
    """The names of the flags set in the bit set ``flags``."""
    return tuple(name for name in FLAGS if int(flags) & FLAG_BITS[name])


@dataclass(frozen=True)
class EstimatorConfig:
    """Everything the estimator is built from; units SI."""

    sample_time: float = 1e-3
    """Sample interval the filters are designed at, s (the recording's: :meth:`AdhesionEstimator.for_recording`)."""
    speed: float = 20.0
    """Forward speed assumed when the data hold none, m/s; also the first design speed."""
    track: str = "fra4"
    """Alignment spectrum whose level sets the filters' process noise (track.py)."""
    filter3: str = "C_D"
    """Design curve of filter 3 (docs/filters.md)."""
    window: float = 1.0
    """Moving window of the residuals, s."""
    band_limit: float | None = DEFAULT_BAND_LIMIT
    """Band limit of the residuals, Hz (None: off; switched off where it is not below the Nyquist frequency)."""
    switch_rate: float = DEFAULT_SWITCH_RATE
    """The IMM's expected rate of switching between models, 1/s."""
    threshold: float = BRAKING_THRESHOLD
    """Peak adhesion whose probability of being undercut is reported, -."""
    design_speed_step: float = 1.0
    """Speed grid of the designs, m/s."""
    max_catch_up: float = 10.0
    """Longest stretch of missing samples a stream is carried through (predicting), s; longer: a restart."""
    params: WheelsetParams = WheelsetParams()
    """The wheelset the filters are designed for."""
    sensors: SensorSpec = SensorSpec()
    """The sensors' noise densities the filters are designed for."""

    def __post_init__(self) -> None:
        def positive(name: str, value: object, upper: float = math.inf) -> None:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0.0 < value <= upper):
                raise ParameterError(f"{name} must be a number in (0, {upper:g}], got {value!r}")

        positive("sample_time", self.sample_time, MAX_SAMPLE_TIME)
        positive("window", self.window)
        if not plausible_switch_rate(self.switch_rate):
            raise ParameterError(f"switch_rate must be a rate in [{SWITCH_RATE_RANGE[0]:g}, "
                                 f"{SWITCH_RATE_RANGE[1]:g}] 1/s, got {self.switch_rate!r}")
        positive("threshold", self.threshold, 1.0)
        positive("design_speed_step", self.design_speed_step, MAX_SPEED)
        positive("max_catch_up", self.max_catch_up)
        if isinstance(self.speed, bool) or not isinstance(self.speed, (int, float)) or \
                not MIN_SPEED <= self.speed <= MAX_SPEED:
            raise ParameterError(f"speed must lie in [{MIN_SPEED:g}, {MAX_SPEED:g}] m/s, got {self.speed!r}")
        if self.band_limit is not None:
            positive("band_limit", self.band_limit)
        alignment_spectrum(self.track)
        creep_curve(self.filter3)

    @property
    def effective_band_limit(self) -> float | None:
        """The band limit used: ``band_limit``, or None where it is not below the Nyquist frequency."""
        if self.band_limit is None or self.band_limit >= 0.5 / self.sample_time:
            return None
        return float(self.band_limit)

    def grid_speed(self, speed: float) -> float:
        """The design speed of ``speed`` (m/s): the nearest point of the grid, within [MIN_SPEED, MAX_SPEED]."""
        step = self.design_speed_step
        return float(min(MAX_SPEED, max(MIN_SPEED, step, round(speed / step) * step)))


def describe_design(design: DesignPoint) -> str:
    """A design point in words, e.g. "C_A at 90% of peak" or "C_A linear region (zero creepage)"."""
    name = design.condition if isinstance(design.condition, str) else design.curve.name
    if design.traction_ratio == 0.0:
        return f"{name} linear region (zero creepage)"
    return f"{name} at {design.traction_ratio:.0%} of peak"


@dataclass(frozen=True)
class Sample:
    """One sample for :meth:`AdhesionEstimator.update`: ``time`` (s), ``yaw_rate`` (rad/s), ``lateral_accel``
    (m/s^2), NaN where missing; ``speed`` (m/s; None: no speed channel, NaN: missing) and ``traction_torque``
    (N m) if measured; ``gap`` and ``resampled``: the recording's flags of the sample."""

    time: float
    yaw_rate: float
    lateral_accel: float
    speed: float | None = None
    traction_torque: float | None = None
    gap: bool = False
    resampled: bool = False

    def __post_init__(self) -> None:
        for name in ("time", "yaw_rate", "lateral_accel", "speed", "traction_torque"):
            value = getattr(self, name)
            if value is None and name in ("speed", "traction_torque"):
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ParameterError(f"sample {name} must be a number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if not math.isfinite(self.time):
            raise TimestampError(f"sample time must be finite, got {self.time!r}")


def samples(recording: Recording) -> Iterator[Sample]:
    """The recording's samples one by one, as an on-board stream would deliver them."""
    def channel(values: np.ndarray | None, k: int) -> float | None:
        return None if values is None else float(values[k])

    gap = recording.gap
    assert gap is not None  # Recording.__post_init__ always fills it (all False when not given)
    for k in range(len(recording)):
        yield Sample(float(recording.time[k]), float(recording.yaw_rate[k]), float(recording.lateral_accel[k]),
                     channel(recording.speed, k), channel(recording.traction_torque, k), bool(gap[k]),
                     recording.resampled)


@dataclass(frozen=True)
class EstimateRow:
    """The estimate at one sample. ``residuals`` and ``probabilities``: one per filter, in the bank's order;
    ``most_likely``: the index of the most probable model (-1: no estimate) with its ``most_likely_label``
    and ``most_likely_design``; ``peak`` the median peak adhesion, ``peak_low``/``peak_high`` its one-sigma
    band, ``probability_below`` P(peak < threshold); ``speed`` the speed used and ``design_speed`` the
    filters' (m/s); ``traction_torque`` (N m, NaN if not measured); ``flags`` the names of the flags set."""

    time: float
    speed: float
    design_speed: float
    traction_torque: float
    residuals: tuple[float, ...]
    probabilities: tuple[float, ...]
    most_likely: int
    most_likely_label: str
    most_likely_design: str
    peak: float
    peak_low: float
    peak_high: float
    probability_below: float
    flags: tuple[str, ...]

    @property
    def has_estimate(self) -> bool:
        """Whether the sample has an estimate (not at standstill, overspeed or without speed)."""
        return self.most_likely >= 0


@dataclass(frozen=True, eq=False)
class EstimateSeries:
    """The estimates of n samples, arrays with first axis n (see :class:`EstimateRow` for each field; ``flags``
    is the bit set of :data:`FLAG_BITS`), with the models' ``labels`` and ``designs`` (descriptions), the
    ``threshold`` and the ``sample_time`` (s)."""

    time: np.ndarray
    speed: np.ndarray
    design_speed: np.ndarray
    traction_torque: np.ndarray
    residuals: np.ndarray
    probabilities: np.ndarray
    most_likely: np.ndarray
    peak: np.ndarray
    peak_low: np.ndarray
    peak_high: np.ndarray
    probability_below: np.ndarray
    flags: np.ndarray
    labels: tuple[str, ...]
    designs: tuple[str, ...]
    threshold: float
    sample_time: float

    def __len__(self) -> int:
        return int(self.time.size)

    def flag(self, name: str) -> np.ndarray:
        """(n,) bool: the samples with flag ``name`` set."""
        if name not in FLAG_BITS:
            raise ParameterError(f"unknown flag {name!r}; flags: {', '.join(FLAGS)}")
        return (self.flags & FLAG_BITS[name]) != 0

    @property
    def has_estimate(self) -> np.ndarray:
        """(n,) bool: the samples with an estimate."""
        return self.most_likely >= 0

    def row(self, k: int) -> EstimateRow:
        """Sample ``k`` as an :class:`EstimateRow`."""
        best = int(self.most_likely[k])
        return EstimateRow(float(self.time[k]), float(self.speed[k]), float(self.design_speed[k]),
                           float(self.traction_torque[k]), tuple(float(v) for v in self.residuals[k]),
                           tuple(float(v) for v in self.probabilities[k]), best,
                           self.labels[best] if best >= 0 else "", self.designs[best] if best >= 0 else "",
                           float(self.peak[k]), float(self.peak_low[k]), float(self.peak_high[k]),
                           float(self.probability_below[k]), flag_names(self.flags[k]))

    def _arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if isinstance(getattr(self, f.name), np.ndarray)}

    def _with_arrays(self, arrays: Mapping[str, np.ndarray]) -> "EstimateSeries":
        """This series with the array fields named in ``arrays`` replaced (every other field as it is)."""
        changes: Mapping[str, Any] = arrays  # only array fields' names: replace() takes them as keywords
        return dataclasses.replace(self, **changes)

    def take(self, index: np.ndarray | slice) -> "EstimateSeries":
        """The series at the samples ``index`` (flags as they are)."""
        return self._with_arrays({name: values[index] for name, values in self._arrays().items()})

    def decimate(self, every: float) -> "EstimateSeries":
        """One sample every ``every`` seconds (0: all), from the first; each kept sample's flags are those of
        every sample since the previous kept one, so that no flagged sample disappears from the output."""
        if not (math.isfinite(every) and every >= 0.0):
            raise ParameterError(f"every must be a number of seconds >= 0, got {every!r}")
        step = max(1, int(round(every / self.sample_time)))
        if step == 1 or len(self) == 0:
            return self
        kept = np.arange(0, len(self), step)
        starts = np.concatenate([[0], kept[1:] - step + 1])
        flags = np.bitwise_or.reduceat(self.flags[: kept[-1] + 1], starts)
        return dataclasses.replace(self.take(kept), flags=flags)

    @classmethod
    def concatenate(cls, parts: Sequence["EstimateSeries"]) -> "EstimateSeries":
        """One series of several, in order (e.g. the rows of a stream)."""
        if not parts:
            raise ParameterError("nothing to concatenate")
        arrays = {name: np.concatenate([p._arrays()[name] for p in parts]) for name in parts[0]._arrays()}
        return parts[0]._with_arrays(arrays)


def redesign_points(speed: np.ndarray, usable: np.ndarray, design_speed: float, config: EstimatorConfig
                    ) -> tuple[list[tuple[int, float]], float]:
    """([(index, new design speed), ...], final design speed): where the filters are redesigned, before the
    sample at ``index``, for a run of samples with ``speed`` (m/s) starting at ``design_speed``. Only ``usable``
    samples count. Searched block by block (no Python loop per sample)."""
    limit = RESCHEDULE_FRACTION * config.design_speed_step
    points: list[tuple[int, float]] = []
    position, block = 0, 4096
    while position < speed.size:
        end = min(speed.size, position + block)
        with np.errstate(invalid="ignore"):
            away = usable[position:end] & (np.abs(speed[position:end] - design_speed) > limit)
        hits = np.flatnonzero(away)
        if hits.size == 0:
            position, block = end, min(4 * block, 1 << 20)
            continue
        index = position + int(hits[0])
        design_speed = config.grid_speed(float(speed[index]))
        points.append((index, design_speed))
        position, block = index + 1, 4096
    return points, design_speed


def held_speed(speed: np.ndarray, previous: float) -> np.ndarray:
    """Each sample's speed, a missing one (NaN) replaced by the last valid speed before it (``previous`` before
    the first sample; NaN when there is none)."""
    valid = np.isfinite(speed)
    last = np.maximum.accumulate(np.where(valid, np.arange(speed.size), -1))
    return np.where(last >= 0, speed[np.maximum(last, 0)], previous)


class AdhesionEstimator:
    """The streaming estimator of one wheelset (see the module docstring): :meth:`update` one sample at a time,
    :meth:`run` a whole recording; both keep the state (filters, windows, probabilities, speed) between calls.

    Parameters
    ----------
    config : EstimatorConfig, default EstimatorConfig()
        What the filters are designed from and the estimate is made with, in SI units (see
        :class:`EstimatorConfig`): the sample interval the filters are designed at (s, 1 ms by default;
        :meth:`for_recording` takes a recording's), the speed assumed without a speed channel, which is also
        the first design speed (m/s), the track class, filter 3's design curve, the residuals' window (s)
        and band limit (Hz), the IMM's switching rate (1/s), the reported threshold (-), the design-speed
        grid (m/s), the longest gap carried through (s), the wheelset and the sensors.
    peaks : ModelPeaks or Calibration, optional
        What peak adhesion (-) each model stands for: an :class:`~wheelrail_env.estimation.imm.ModelPeaks`,
        or a :class:`~wheelrail_env.recorded.calibration.Calibration` (calibration.load_calibration) whose
        peaks are used and whose demand bands, if it has them, apply to the samples with a measured
        traction torque (by the adhesion in use, |torque| / (2 N r_o)); a calibration's switching rate is
        not applied (set ``config.switch_rate``). Default None: each design curve's peak at
        ``config.speed``, spread by a factor of 1.5 either side (ModelPeaks.from_filters).

    Raises
    ------
    DesignError
        If the filters cannot be designed at the first design speed (``config.speed`` on the design grid)
        for the sample interval ``config.sample_time``.
    CalibrationError
        If ``peaks`` describes another number of models than the bank has filters.
    """

    def __init__(self, config: EstimatorConfig = EstimatorConfig(),
                 peaks: ModelPeaks | Calibration | None = None) -> None:
        self.config = config
        self._window = window_samples(config.window, config.sample_time)
        filters = self._designs(config.grid_speed(config.speed))
        self.calibration = peaks if isinstance(peaks, Calibration) else None
        if isinstance(peaks, Calibration):
            peaks = peaks.peaks
        self.peaks = ModelPeaks.from_filters(filters, config.speed) if peaks is None else peaks
        if self.peaks.n_models != len(filters):
            raise CalibrationError(f"the calibration describes {self.peaks.n_models} models; the bank has "
                                   f"{len(filters)}")
        self.labels = tuple(f.label for f in filters)
        self.designs = tuple(describe_design(f.design) for f in filters)
        self._initial = filters
        self.reset()

    @classmethod
    def for_recording(cls, recording: Recording | RecordingStream, config: EstimatorConfig = EstimatorConfig(),
                      peaks: ModelPeaks | None = None) -> "AdhesionEstimator":
        """An estimator designed at ``recording``'s sample interval (``config``'s other settings); a
        Recording, or a RecordingStream (recording.iter_recording)."""
        return cls(dataclasses.replace(config, sample_time=recording.sample_time), peaks)

    def _designs(self, speed: float) -> tuple[KalmanBucyFilter, ...]:
        c = self.config
        try:
            return bank_designs(c.params, c.sensors, c.track, speed, c.filter3, c.sample_time)
        except DesignError as error:
            raise DesignError(f"the filters cannot be designed at {speed:g} m/s for a sample interval of "
                              f"{c.sample_time:g} s: {error}") from None

    def reset(self) -> None:
        """Back to the start: filters at the first design speed, empty windows, uniform probabilities."""
        c = self.config
        self.bank = FilterBank(self._initial, window=c.window, band_limit=c.effective_band_limit,
                               measurement_range=c.sensors.inertial_range)
        self.imm = IMMEstimator(self._initial, switch_rate=c.switch_rate, measurement_range=c.sensors.inertial_range)
        self.design_speed = c.grid_speed(c.speed)
        self.redesigns = 0
        self._last_time: float | None = None
        self._last_speed = math.nan
        self._accepted = 0

    @property
    def filters(self) -> tuple[KalmanBucyFilter, ...]:
        """The filters in use now."""
        return self.bank.filters[0]

    def _redesign(self, speed: float) -> None:
        filters = self._designs(speed)
        self.bank.set_filters(0, filters)
        self.imm.set_filters(0, filters)
        self.design_speed = speed
        self.redesigns += 1

    def _catch_up(self, time: float) -> bool:
        """Before a block starting at ``time``: let the filters predict through samples missing since the last
        one (or restart them after more than max_catch_up s); True if samples were missing."""
        if self._last_time is None:
            return False
        step = time - self._last_time
        if not step > 0.0:
            raise TimestampError(f"time {time:.9g} s does not follow the previous sample's {self._last_time:.9g} s;"
                                 " timestamps must increase")
        missing = int(round(step / self.config.sample_time)) - 1
        if step <= 1.5 * self.config.sample_time or missing < 1:
            return False
        if missing * self.config.sample_time > self.config.max_catch_up:
            last_speed, redesigns = self._last_speed, self.redesigns
            self.reset()
            self._last_speed, self.redesigns = last_speed, redesigns
            return True
        blank = np.full((missing, 2), np.nan)
        self.bank.run(blank)
        self.imm.run(blank)
        return True

    def update(self, sample: Sample | Mapping[str, object]) -> EstimateRow:
        """Process one sample (a :class:`Sample` or a mapping with its fields) and return its estimate."""
        if not isinstance(sample, Sample):
            if not isinstance(sample, Mapping):
                raise ParameterError(f"a sample is a Sample or a mapping of its fields, got {type(sample).__name__}")
            known = {f.name for f in dataclasses.fields(Sample)}
            unknown = sorted(set(sample) - known)
            if unknown:
                raise ParameterError(f"unknown sample field(s) {unknown}; fields: {', '.join(sorted(known))}")
            given: Mapping[str, Any] = sample  # Sample.__post_init__ checks each value's type
            try:
                sample = Sample(**given)
            except TypeError as error:
                raise ParameterError(f"sample: {error}") from None
        extra = (FLAG_BITS["gap"] if sample.gap else 0) | (FLAG_BITS["resampled"] if sample.resampled else 0)
        series = self._process(np.array([sample.time]), np.array([[sample.yaw_rate, sample.lateral_accel]]),
                               None if sample.speed is None else np.array([sample.speed]),
                               np.array([np.nan if sample.traction_torque is None else sample.traction_torque]),
                               np.array([extra], dtype=np.int64))
        return series.row(0)

    def run(self, recording: Recording) -> EstimateSeries:
        """Process a whole recording (designed at its sample interval: see :meth:`for_recording`)."""
        if not math.isclose(recording.sample_time, self.config.sample_time, rel_tol=1e-9):
            raise ParameterError(f"the estimator is designed at {self.config.sample_time:g} s, the recording is "
                                 f"sampled at {recording.sample_time:g} s: use AdhesionEstimator.for_recording")
        assert recording.gap is not None  # Recording.__post_init__ always fills it (all False when not given)
        extra = np.where(recording.gap, FLAG_BITS["gap"], 0).astype(np.int64)
        if recording.resampled:
            extra |= FLAG_BITS["resampled"]
        torque = recording.traction_torque if recording.traction_torque is not None else np.full(len(recording),
                                                                                                  np.nan)
        return self._process(recording.time, recording.inertial, recording.speed, torque, extra)

    def run_chunks(self, chunks: Iterable[Recording]) -> Iterator[EstimateSeries]:
        """Process a recording chunk by chunk, e.g. a RecordingStream (recording.iter_recording), yielding each
        chunk's estimates when it is done: the numbers of :meth:`run` on the whole recording, bit for bit (the
        filters, windows, probabilities and speed carry on from one chunk to the next), in memory bounded by
        the chunk."""
        for chunk in chunks:
            yield self.run(chunk)

    def _speeds(self, speed: np.ndarray | None, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(speed used (n,), flags (n,)) from the speed channel (None: the constant config.speed)."""
        if speed is None:
            return np.full(n, float(self.config.speed)), np.full(n, FLAG_BITS["speed_assumed"], dtype=np.int64)
        used = held_speed(speed, self._last_speed)
        if np.isfinite(used[-1]):
            self._last_speed = float(used[-1])
        held = ~np.isfinite(speed)
        flags = np.where(held & np.isfinite(used), FLAG_BITS["speed_held"], 0)
        flags |= np.where(~np.isfinite(used), FLAG_BITS["no_speed"], 0)
        return used, flags.astype(np.int64)

    def _process(self, time: np.ndarray, z: np.ndarray, speed: np.ndarray | None, torque: np.ndarray,
                 extra: np.ndarray) -> EstimateSeries:
        """The core of update and run: a block of n samples on the filters' grid (module docstring)."""
        n = time.size
        caught_up = self._catch_up(float(time[0]))
        self._last_time = float(time[-1])
        used, flags = self._speeds(speed, n)
        flags |= extra
        if caught_up:
            flags[0] |= FLAG_BITS["gap"]
        with np.errstate(invalid="ignore"):
            flags |= np.where(used < MIN_SPEED, FLAG_BITS["standstill"], 0)
            flags |= np.where(used > MAX_SPEED, FLAG_BITS["overspeed"], 0)
        usable = (flags & NO_ESTIMATE) == 0
        with np.errstate(invalid="ignore"):
            beyond = np.any(np.abs(z) >= np.asarray(self.config.sensors.inertial_range), axis=1)
        missing = ~np.all(np.isfinite(z), axis=1) | beyond
        flags |= np.where(missing, FLAG_BITS["dropped"], 0)
        flags |= np.where(beyond, FLAG_BITS["out_of_range"], 0)
        measurements = np.where(usable[:, None], z, np.nan)

        residuals = np.empty((n, len(self.labels)))
        probabilities = np.empty((n, len(self.labels)))
        design_speed = np.empty(n)
        points, _ = redesign_points(used, usable, self.design_speed, self.config)
        bounds = [0] + [index for index, _ in points] + [n]
        for block, (start, end) in enumerate(zip(bounds[:-1], bounds[1:])):
            if block > 0:
                self._redesign(points[block - 1][1])
            if end > start:
                restarts = int(self.bank.restarts[0]) + int(self.imm.restarts[0])
                residuals[start:end] = self.bank.run(measurements[start:end]).residuals[:, 0]
                probabilities[start:end] = self.imm.run(measurements[start:end]).probabilities[:, 0]
                if int(self.bank.restarts[0]) + int(self.imm.restarts[0]) > restarts:  # a numerical safeguard
                    flags[end - 1] |= FLAG_BITS["restarted"]
            design_speed[start:end] = self.design_speed

        accepted = usable & ~missing
        counts = self._accepted + np.cumsum(accepted)
        self._accepted = int(counts[-1])
        flags |= np.where(counts < self._window, FLAG_BITS["warming_up"], 0)
        return self._series(time, used, design_speed, torque, residuals, probabilities, usable, flags)

    def _series(self, time: np.ndarray, used: np.ndarray, design_speed: np.ndarray, torque: np.ndarray,
                residuals: np.ndarray, probabilities: np.ndarray, usable: np.ndarray, flags: np.ndarray
                ) -> EstimateSeries:
        n = time.size
        most_likely = np.full(n, -1, dtype=np.int64)
        peak, low, high, below = (np.full(n, np.nan) for _ in range(4))
        bands = self._bands(torque)
        for band in np.unique(bands[usable]):
            rows = usable & (bands == band)
            if band < 0:
                peaks = self.peaks
            else:
                assert self.calibration is not None  # bands >= 0 come from its demand edges only (_bands)
                peaks = self.calibration.band_peaks[band]
            # one (1, F) matrix per sample: numpy's matmul then computes each row alone, so that a row's numbers do
            # not depend on how many rows are estimated together (a plain (n, F) product's rounding does)
            estimate = estimate_adhesion(probabilities[rows][:, None, :], peaks, self.config.threshold)
            most_likely[rows] = estimate.most_likely[:, 0]
            peak[rows], low[rows], high[rows] = estimate.peak[:, 0], estimate.peak_low[:, 0], estimate.peak_high[:, 0]
            below[rows] = estimate.probability_below[:, 0]
        residuals[~usable] = np.nan
        probabilities[~usable] = np.nan
        return EstimateSeries(np.asarray(time, dtype=np.float64).copy(), used, design_speed,
                              np.asarray(torque, dtype=np.float64).copy(), residuals, probabilities, most_likely, peak,
                              low, high, below, flags, self.labels, self.designs, float(self.config.threshold),
                              float(self.config.sample_time))

    def _bands(self, torque: np.ndarray) -> np.ndarray:
        """(n,) each sample's demand band of the calibration (-1: the overall peaks: no bands, or no torque)."""
        if self.calibration is None or not self.calibration.demand_edges:
            return np.full(torque.size, -1, dtype=np.int64)
        params = self.config.params
        in_use = np.abs(torque) / (2.0 * params.normal_load * params.wheel_radius)
        bands = np.searchsorted(self.calibration.demand_edges, in_use, side="right")
        return np.where(np.isfinite(in_use), bands, -1).astype(np.int64)

    def settings(self) -> dict[str, object]:
        """The estimator's settings as JSON-ready values (for the outputs)."""
        c = self.config
        return {
            "sample_time_s": c.sample_time, "assumed_speed_m_s": c.speed, "track": c.track, "filter3": c.filter3,
            "window_s": c.window, "band_limit_hz": c.effective_band_limit, "switch_rate_per_s": c.switch_rate,
            "threshold": c.threshold, "design_speed_step_m_s": c.design_speed_step,
            "reschedule_fraction": RESCHEDULE_FRACTION, "max_catch_up_s": c.max_catch_up,
            "models": [{"label": label, "design": design, "log_mean": mean, "log_std": std,
                        "median_peak": math.exp(mean)}
                       for label, design, mean, std in zip(self.labels, self.designs, self.peaks.log_mean,
                                                           self.peaks.log_std)],
            "demand_edges": list(self.calibration.demand_edges) if self.calibration else [],
            "band_median_peaks": [[math.exp(m) for m in band.log_mean] for band in self.calibration.band_peaks]
            if self.calibration else [],
        }
