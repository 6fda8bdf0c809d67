"""A fleet of wheelsets, each in its own randomised episode: plant, sensors, filter bank and drive, batched.

Both environments, single and vectorised, are this one object seen through a task (adhesion_env.py,
traction_env.py): one environment is a fleet of one. Each wheelset keeps its own scenario (scenario.py) and
its own noise generator, and the compiled plant and bank treat wheelsets independently, so a wheelset's
trajectory does not depend on the others: N single environments and one fleet of N give the same bits.

One decision interval (:meth:`WheelsetFleet.advance`) runs, at the plant's 1 kHz:

* the drive: every ``control_interval`` the torque is ``2 N r_o x demand x multiplier``. The multiplier is
  the agent's command (TractionControl) or the drive's own slip protection (AdhesionEstimation): it cuts the
  multiplier by ``slip_cut`` whenever the measured creepage of a wheel exceeds ``slip_threshold`` and lets
  it recover at ``slip_recovery`` per second, the cut-and-reapply scheme of conventional WSP;
* the sensors: gyro and accelerometer samples with white noise (sensors.py, scaled by the episode's noise
  factor), a share ``drop_fraction`` of them lost (NaN: the bank predicts through them); wheel speeds and
  the speed reference averaged over each control period, the reference carrying the episode's relative error;
* the bank of the paper's four filters, designed for ``design_params`` (default: the plant's ``params``),
  the line's nominal track class ``design_track`` (never the episode's own) and, on a grid of
  ``design_speed_step``, for the wheelset's speed: the bank is redesigned (gain scheduling, keeping the
  estimates and windows) when the measured speed has moved 0.75 of a grid cell away from the design speed.
* with ``imm=True``, the IMM (imm.py) over the same four filters, redesigned with them: the summary's
  ``model_probabilities`` are its probabilities after the interval's last sample.

A patch's rail condition takes effect from the first decision interval that starts past its boundary (a
quantisation of v x decision_interval, 2 m at 20 m/s, against patches of hundreds of metres).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields, replace
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from ..errors import ConfigError
from ..estimation.bank import FilterBank
from ..estimation.filters import KalmanBucyFilter, bank_designs, moving_designs, scheduled_bank_designs
from ..estimation.imm import IMMEstimator, IMMOutput
from ..physics.creep import CreepCurve
from ..physics.params import STANDARD_GRAVITY
from ..physics.plant import N_STATES, OMEGA_L, OMEGA_R, SIGNAL_NAMES, V, WheelsetPlant, X, Y, integrate
from .config import REGIONS, SATURATION_UTILISATION, EnvConfig, adhesion_class
from .scenario import TRACK_SPACING, Scenario, draw_scenario, track_length

_SIGNAL = {name: i for i, name in enumerate(SIGNAL_NAMES)}
_SENSOR_CHANNELS = [_SIGNAL["yaw_rate"], _SIGNAL["lateral_accel"]]
_ROLL_ANGLE = _SIGNAL["roll_angle"]
_OMEGA_LEFT, _OMEGA_RIGHT, _SPEED = _SIGNAL["omega_left"], _SIGNAL["omega_right"], _SIGNAL["speed"]
_TRUTH_CHANNELS = np.array([_SIGNAL["creepage_left"], _SIGNAL["creepage_right"], _SIGNAL["tractive_force"]])


@njit(cache=True)
def _sample_means(signals: np.ndarray, channels: np.ndarray) -> np.ndarray:
    """(B, len(channels)) means over the samples of wheelset-major signals (B, n, S), summed in sample order
    for each wheelset alone, so that a wheelset's figures do not depend on the batch around it."""
    out = np.zeros((signals.shape[0], channels.size))
    for b in range(signals.shape[0]):
        for j in range(channels.size):
            total = 0.0
            for k in range(signals.shape[1]):
                total += signals[b, k, channels[j]]
            out[b, j] = total / signals.shape[1]
    return out


@njit(cache=True)
def _largest_magnitude(signals: np.ndarray, channels: np.ndarray) -> np.ndarray:
    """(B,) largest |value| of the given channels over the samples of wheelset-major signals (B, n, S)."""
    out = np.zeros(signals.shape[0])
    for b in range(signals.shape[0]):
        for j in range(channels.size):
            for k in range(signals.shape[1]):
                out[b] = max(out[b], abs(signals[b, k, channels[j]]))
    return out


class DriveState(NamedTuple):
    """Every wheelset's drive over one decision interval, as :func:`_drive` reads and updates it."""

    demand: np.ndarray       # (B, ticks) the driver's demand per control tick, as adhesion (signed), -
    tick: np.ndarray         # (B,) int64 each wheelset's current control tick, advanced by _drive
    limit: np.ndarray        # (B,) the drive's own slip-protection multiplier, updated unless use_command
    command: np.ndarray      # (B,) the multiplier in force: the agent's command, or ``limit``
    use_command: bool        # whether ``command`` (TractionControl) or the drive's protection sets the torque
    noise: np.ndarray        # (B, periods, 3) wheel-speed (left, right) and speed-reference noise, rad/s and m/s
    speed_error: np.ndarray  # (B,) relative error of each wheelset's speed reference, -
    measured: np.ndarray     # (B, 3) out: mean measured creepage left, right (-) and speed reference (m/s)
    applied: np.ndarray      # (B,) out: mean applied torque, N m


class DriveSettings(NamedTuple):
    """The drive's constants (from EnvConfig and the wheelset's parameters)."""

    wheel_radius: float      # r_o, m
    torque_scale: float      # 2 N r_o: the torque of a demand of adhesion 1, N m
    slip_threshold: float    # measured creepage beyond which the protection cuts, -
    slip_cut: float          # factor applied to the limit on a cut, -
    recovery_step: float     # recovery of the limit per control period, -


@njit(cache=True)
def _drive(plant, drive, settings, torques, signals):
    """One decision interval of every wheelset's drive and plant, period by period (see the module docstring).

    ``plant`` is WheelsetPlant.kernel_arrays(); ``torques`` (control samples, B) are overwritten here and
    ``signals`` (B, n, S) filled for the whole interval. ``drive`` (:class:`DriveState`): the demand is indexed
    by the tick, advanced here; the limit is updated here unless ``use_command``. ``settings``:
    :class:`DriveSettings`. Returns the integrator's (status, step, wheelset).
    """
    demand, tick, limit, command, use_command, drive_noise, speed_error, measured, applied = drive
    radius, torque_scale, slip_threshold, slip_cut, recovery_step = settings
    states = plant.states
    periods = drive_noise.shape[1]
    per = signals.shape[1] // periods
    last_tick = demand.shape[1] - 1
    measured[:, :] = 0.0
    applied[:] = 0.0
    for period in range(periods):
        for b in range(states.shape[0]):
            multiplier = command[b] if use_command else limit[b]
            torques[:, b] = torque_scale * demand[b, min(tick[b], last_tick)] * multiplier
        start = period * per
        status, done, which = integrate(plant, torques, signals[:, start:start + per])
        if status != 0:
            return status, start + done, which
        for b in range(states.shape[0]):
            omega_left = omega_right = speed = 0.0
            for k in range(start, start + per):
                omega_left += signals[b, k, _OMEGA_LEFT]
                omega_right += signals[b, k, _OMEGA_RIGHT]
                speed += signals[b, k, _SPEED]
            reference = speed / per * (1.0 + speed_error[b]) + drive_noise[b, period, 2]
            creep_left = radius * (omega_left / per + drive_noise[b, period, 0]) / reference - 1.0
            creep_right = radius * (omega_right / per + drive_noise[b, period, 1]) / reference - 1.0
            measured[b, 0] += creep_left / periods
            measured[b, 1] += creep_right / periods
            measured[b, 2] += reference / periods
            applied[b] += torques[0, b] / periods
            if not use_command:
                if max(abs(creep_left), abs(creep_right)) > slip_threshold:
                    limit[b] *= slip_cut
                else:
                    limit[b] = min(1.0, limit[b] + recovery_step)
            tick[b] += 1
    return 0, 0, 0


@dataclass
class StepSummary:
    """What the latest decision interval produced, per wheelset (first axis B). Truth and measurement alike
    describe that interval: the rail it ran on, the residuals at its end."""

    residuals: np.ndarray            # (B, 4) each filter's normalised RMS residual, -
    torque: np.ndarray               # (B,) mean applied traction torque, N m
    demand: np.ndarray               # (B,) the driver's demand at the end, as adhesion (signed), -
    multiplier: np.ndarray           # (B,) the drive's multiplier of the demand at the end, -
    measured_creepage: np.ndarray    # (B, 2) left, right: r_o omega / v_reference - 1 from the sensors, -
    measured_speed: np.ndarray       # (B,) speed reference, m/s
    creepage: np.ndarray             # (B,) true longitudinal creepage, mean of both wheels over the interval, -
    max_creepage: np.ndarray         # (B,) largest |creepage| of either wheel at any sample, -
    adhesion_used: np.ndarray        # (B,) mean tractive force / (2 N), signed, -
    speed: np.ndarray                # (B,) true forward speed at the end, m/s
    peak_adhesion: np.ndarray        # (B,) of the rail the interval ran on, at the current speed, -
    peak_creepage: np.ndarray        # (B,) creepage at that peak, -
    upcoming_peak_adhesion: np.ndarray  # (B,) peak of the rail the next interval runs on (an oracle's view), -
    adhesion_class: np.ndarray       # (B,) int, class of peak_adhesion (config.thresholds)
    region: np.ndarray               # (B,) int, index into config.REGIONS
    condition: np.ndarray            # (B,) object, the rail condition's name
    seconds_on_patch: np.ndarray     # (B,) how long that rail has been under the wheelset, s
    time: np.ndarray                 # (B,) simulated time since the episode's start (after warm-up), s
    steps: np.ndarray                # (B,) int, decisions taken in the episode
    design_speed: np.ndarray         # (B,) speed the bank's filters are designed for, m/s
    track: np.ndarray                # (B,) object, the episode's track class (spectrum name)
    noise_factor: np.ndarray         # (B,) the episode's factor on the sensors' noise densities, -
    model_probabilities: np.ndarray  # (B, 4) the IMM's probability of each filter's model (config.imm), -
    previous_estimate: np.ndarray    # (B,) int, the class answered at the previous decision (AdhesionTask); -1: none

    @classmethod
    def empty(cls, batch_size: int, n_filters: int, n_models: int | None = None) -> "StepSummary":
        arrays: dict[str, np.ndarray] = {}
        for field in fields(cls):
            if field.name in ("residuals", "model_probabilities"):
                width = n_models if field.name == "model_probabilities" and n_models is not None else n_filters
                arrays[field.name] = np.zeros((batch_size, width))
            elif field.name == "measured_creepage":
                arrays[field.name] = np.zeros((batch_size, 2))
            elif field.name in ("condition", "track"):
                arrays[field.name] = np.full(batch_size, "", dtype=object)
            elif field.name in ("adhesion_class", "region", "steps"):
                arrays[field.name] = np.zeros(batch_size, dtype=np.int64)
            elif field.name == "previous_estimate":
                arrays[field.name] = np.full(batch_size, -1, dtype=np.int64)
            else:
                arrays[field.name] = np.zeros(batch_size)
        return cls(**arrays)

    def copy_row(self, row: int, source: "StepSummary", source_row: int) -> None:
        """Row ``row`` of every field := row ``source_row`` of ``source``'s."""
        for field in fields(self):
            getattr(self, field.name)[row] = getattr(source, field.name)[source_row]

    def info(self, class_names: tuple[str, ...], imm: bool = False) -> dict[str, np.ndarray]:
        """The truth and context of every wheelset as a dict of arrays with first axis B (residuals (B, F)):
        what ``info`` carries, in the vector environments' layout; ``imm`` adds the IMM's model
        probabilities (B, F)."""
        extra = {"model_probabilities": self.model_probabilities.copy()} if imm else {}
        return extra | {
            "peak_adhesion": self.peak_adhesion.copy(),
            "adhesion_class": self.adhesion_class.copy(),
            "class_name": np.array([class_names[k] for k in self.adhesion_class], dtype=object),
            "condition": self.condition.copy(),
            "region": np.array([REGIONS[k] for k in self.region], dtype=object),
            "region_index": self.region.copy(),
            "creepage": self.creepage.copy(),
            "max_creepage": self.max_creepage.copy(),
            "peak_creepage": self.peak_creepage.copy(),
            "upcoming_peak_adhesion": self.upcoming_peak_adhesion.copy(),
            "adhesion_used": self.adhesion_used.copy(),
            "utilisation": np.abs(self.adhesion_used) / self.peak_adhesion,
            "residuals": self.residuals.copy(),
            "seconds_on_patch": self.seconds_on_patch.copy(),
            "speed": self.speed.copy(),
            "torque": self.torque.copy(),
            "time": self.time.copy(),
            "design_speed": self.design_speed.copy(),
            "track": self.track.copy(),
            "noise_factor": self.noise_factor.copy(),
        }


def single_info(batch_info: dict[str, np.ndarray], row: int = 0) -> dict[str, Any]:
    """One wheelset's entries of a batch info dict: Python scalars, and arrays where the entry is an array."""
    out: dict[str, Any] = {}
    for key, value in batch_info.items():
        item = value[row]
        out[key] = item.item() if isinstance(item, np.generic) else item
    return out


def wheelset_bytes(config: EnvConfig) -> int:
    """Bytes a fleet holds per wheelset for ``config``, an upper estimate: the episode's track (plant and
    scenario copies) and demand, the bank's (and IMM's) residual windows, a decision's signals and the buffered
    sensor noise, plus a fixed 64 KiB for the designs and Python objects (measured: about 520 KB at the
    defaults, traced peak, against 460 KB estimated)."""
    track_samples = track_length(config, config.speed_range[1]) / TRACK_SPACING
    ticks = (config.warmup_seconds + config.episode_seconds) / config.control_interval + 1
    window = config.window / config.time_step
    channels = 5 * 2 * (2 if config.imm else 1)  # (filters + measurement) x sensors, per estimator
    noise = NoiseStream.BUFFERED_INTERVALS * (2 * config.decision_samples + 3)
    floats = 2 * track_samples + 2 * ticks + channels * window + 12 * config.decision_samples + noise
    return int(8 * floats) + 64 * 1024


def check_fleet_memory(config: EnvConfig, batch_size: int, option: str = "num_envs") -> None:
    """ConfigError naming ``option`` when ``batch_size`` wheelsets of ``config`` would need more than half of
    this machine's physical memory (wheelset_bytes); checked before anything is allocated."""
    try:
        physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # not a POSIX system: no check
        return
    needed = wheelset_bytes(config) * batch_size
    if needed > physical / 2:
        raise ConfigError(f"{option}={batch_size} needs about {needed / 1e9:.1f} GB for these options "
                          f"({wheelset_bytes(config) / 1e6:.2f} MB per wheelset: episode_seconds, window, "
                          f"speed_range), more than half of this machine's {physical / 1e9:.1f} GB; use fewer")


class NoiseStream:
    """Standard normal draws of one wheelset's sensors, ``width`` per decision interval, drawn from its own
    generator ``BUFFERED_INTERVALS`` intervals at a time (a generator's stream does not depend on how it is
    chunked, so the values are those of one draw per interval)."""

    BUFFERED_INTERVALS = 16

    def __init__(self, rng: np.random.Generator, width: int) -> None:
        self.rng = rng
        self.width = width
        self._buffer = np.empty((0, width))
        self._position = 0

    def next(self) -> np.ndarray:
        """The next interval's ``width`` draws."""
        if self._position == len(self._buffer):
            self._buffer = self.rng.standard_normal((self.BUFFERED_INTERVALS, self.width))
            self._position = 0
        self._position += 1
        return self._buffer[self._position - 1]


#: Per-wheelset episode bookkeeping, each an array with first axis B.
_EPISODE_FIELDS = ("tick", "limit", "patch", "patch_seconds", "noise_factor", "speed_error", "design_speed",
                   "design_adhesion")


def config_designs(config: EnvConfig, speed: float, adhesion: float = 0.0) -> tuple[KalmanBucyFilter, ...]:
    """The bank's four filters for ``config`` at design ``speed`` (m/s) and, with ``config.design_adhesion_step``,
    design adhesion in use ``adhesion`` (-, filters.scheduled_bank_designs; ignored otherwise), from the cache
    that every fleet shares:
    designed for the filters' wheelset (``design_params``, which need not be the plant's), the nominal track
    class, the model's design and track models, and the nominal sensors' noise densities (the design reads
    nothing else, so biased sensors share the unbiased designs)."""
    sensors = config.sensor_spec
    if sensors.gyro_bias or sensors.accel_bias:
        sensors = replace(sensors, gyro_bias=0.0, accel_bias=0.0)
    if config.design_adhesion_step is not None:
        return scheduled_bank_designs(config.filter_params, sensors, config.design_track, speed, config.filter3,
                                      config.time_step, config.track_model, config.model, adhesion)
    return bank_designs(config.filter_params, sensors, config.design_track, speed, config.filter3, config.time_step,
                        track_model=config.track_model, model=config.model)


#: The grid of the design adhesion in use of the IMM's moving model set (imm_conditions) when
#: design_adhesion_step is None, -: the bank's demand steps are 0.02-0.45 (config.py), so 18 cells.
IMM_ADHESION_STEP = 0.025


def config_imm_designs(config: EnvConfig, speed: float, adhesion: float) -> tuple[KalmanBucyFilter, ...]:
    """The IMM's moving model set for ``config.imm_conditions`` at design ``speed`` (m/s) and adhesion in use
    ``adhesion`` (-): filters.moving_designs, cached, designed as config_designs designs the bank's."""
    sensors = config.sensor_spec
    if sensors.gyro_bias or sensors.accel_bias:
        sensors = replace(sensors, gyro_bias=0.0, accel_bias=0.0)
    return moving_designs(config.filter_params, sensors, config.design_track, speed, config.time_step,
                          config.track_model, config.model, tuple(config.imm_conditions), adhesion)


class WheelsetFleet:
    """B wheelsets in independent episodes of ``config``; :meth:`start` begins one, :meth:`advance` moves all
    by one decision interval and leaves the results in :attr:`last`."""

    def __init__(self, config: EnvConfig, batch_size: int = 1, warm_up_helper: bool = True) -> None:
        self.config = config
        self.batch_size = int(batch_size)
        speed = config.speed_range[0]
        params = config.plant_params.replace(speed=speed)
        self.plant = WheelsetPlant(params, config.placeholder_condition, batch_size=self.batch_size,
                                   time_step=config.time_step)
        designs = self._designs(speed)
        self.bank = FilterBank(designs, batch_size=self.batch_size, window=config.window,
                               band_limit=config.band_limit, measurement_range=config.sensor_spec.inertial_range,
                               highpass=config.highpass_hz)
        self.n_filters = self.bank.n_filters
        #: The IMM over the bank's models or config.imm_conditions' moving set (config.imm), else None.
        self.imm = IMMEstimator(self._imm_designs(speed, 0.0, designs), batch_size=self.batch_size,
                                switch_rate=config.imm_switch_rate, measurement_range=config.sensor_spec.inertial_range,
                                highpass=config.highpass_hz, likelihood_scale=config.imm_likelihood_scale
                                ) if config.imm else None
        #: The IMM's output over the latest :meth:`advance` (every sample's log-likelihoods: what
        #: imm.likelihood_scale_of reads), None before the first or without the IMM.
        self.imm_output: IMMOutput | None = None
        self.last = StepSummary.empty(self.batch_size, self.n_filters,
                                      self.imm.n_models if self.imm is not None else None)
        self.scenarios: list[Scenario | None] = [None] * self.batch_size
        #: The rail (creep curve) each wheelset's :attr:`last` summary describes.
        self.summary_curves: list[CreepCurve | None] = [None] * self.batch_size
        self._noise: list[NoiseStream | None] = [None] * self.batch_size
        #: Each wheelset's generator of lost inertial samples (None unless config.drop_fraction > 0).
        self._drops: list[np.random.Generator | None] = [None] * self.batch_size
        ticks = int(round((config.warmup_seconds + config.episode_seconds) / config.control_interval)) + 1
        self._demand = np.zeros((self.batch_size, ticks))
        self._patch_starts = np.full((self.batch_size, 1), np.inf)
        self._episode: dict[str, np.ndarray] = {
            name: np.zeros(self.batch_size, dtype=np.int64 if name in ("tick", "patch") else np.float64)
            for name in _EPISODE_FIELDS}
        std = config.sensor_spec.sample_std(config.time_step)
        self._sample_std = np.array([std["yaw_rate"], std["lateral_accel"]])
        self._bias = np.array([config.sensor_spec.gyro_bias, config.sensor_spec.accel_bias])
        self._gravity_in_accel = config.sensor_spec.gravity_in_accel
        self._full_scale = np.array(config.sensor_spec.inertial_range)
        per_period = np.sqrt(config.control_samples)
        self._period_std = np.array([std["omega_left"], std["omega_right"], std["speed"]]) / per_period
        self._drive_settings = DriveSettings(config.plant_params.wheel_radius,
                                             2.0 * config.plant_params.normal_load * config.plant_params.wheel_radius,
                                             config.slip_threshold, config.slip_cut,
                                             config.slip_recovery * config.control_interval)
        self._stale_peak = np.ones(self.batch_size, dtype=bool)
        self._speed_dependent = np.zeros(self.batch_size, dtype=bool)
        self._helper = WheelsetFleet(config, 1, warm_up_helper=False) if (
            warm_up_helper and config.warmup_seconds > 0.0) else None

    # -- episodes ------------------------------------------------------------------------------------------
    def _designs(self, speed: float, adhesion: float = 0.0) -> tuple[KalmanBucyFilter, ...]:
        return config_designs(self.config, speed, adhesion)

    def _imm_designs(self, speed: float, adhesion: float, bank: tuple[KalmanBucyFilter, ...]
                     ) -> tuple[KalmanBucyFilter, ...]:
        """The IMM's models: ``bank`` (the bank's own filters), or with ``imm_conditions`` its moving set."""
        return config_imm_designs(self.config, speed, adhesion) if self.config.imm_conditions else bank

    @property
    def _adhesion_step(self) -> float | None:
        """The grid of the design adhesion in use, -, when anything is scheduled on it, else None."""
        step = self.config.design_adhesion_step
        return step if step is not None or not self.config.imm_conditions else IMM_ADHESION_STEP

    def _scenario(self, b: int) -> Scenario:
        """Wheelset b's scenario: every wheelset has one once started (as it must be before it advances)."""
        scenario = self.scenarios[b]
        assert scenario is not None, f"wheelset {b} has not been started"
        return scenario

    def _grid_speed(self, speed: float) -> float:
        step = self.config.design_speed_step
        return max(step, round(speed / step) * step)

    def start(self, which: int, rng: np.random.Generator, scenario: Scenario | None = None) -> None:
        """Begin a new episode for wheelset ``which``, drawn from ``rng`` (or the given ``scenario``, whose
        sensor noise still comes from ``rng``), and run its warm-up; the others are untouched. :attr:`last`
        then holds its first observation's data."""
        scenario = draw_scenario(self.config, rng) if scenario is None else scenario
        noise_rng = rng.spawn(1)[0]
        # spawned only when samples are lost, so that episodes without losses keep their bits
        drop_rng = rng.spawn(1)[0] if self.config.drop_fraction > 0.0 else None
        warmup_steps = int(round(self.config.warmup_seconds / self.config.decision_interval))
        if self._helper is None or warmup_steps == 0:
            self._load(which, scenario, noise_rng)
            self._drops[which] = drop_rng
        else:
            helper = self._helper
            helper._load(0, scenario, noise_rng)
            helper._drops[0] = drop_rng
            helper.advance(intervals=warmup_steps)
            self._adopt(which, helper)
        self.last.time[which] = 0.0
        self.last.steps[which] = 0
        self.last.previous_estimate[which] = -1  # the warm-up answers nothing

    def _load(self, b: int, scenario: Scenario, noise_rng: np.random.Generator) -> None:
        """Put wheelset b at the start of ``scenario``: rolling freely, centred on the track, empty windows."""
        params = self.config.plant_params
        state = np.zeros(N_STATES)
        state[V] = scenario.speed
        state[Y] = float(scenario.track.values[0])  # y_t at distance 0, the first grid point
        state[OMEGA_L] = state[OMEGA_R] = scenario.speed / params.wheel_radius
        self.plant.restart(b, state, scenario.track, scenario.patch_curves[0])
        design_speed = self._grid_speed(scenario.speed)
        self.bank.set_filters(b, self._designs(design_speed))
        self.bank.reset(b)
        if self.imm is not None:
            self.imm.set_filters(b, self._imm_designs(design_speed, 0.0, self.bank.filters[b]))
            self.imm.reset(b)
        self.scenarios[b] = scenario
        periods = self.config.decision_samples // self.config.control_samples
        self._noise[b] = NoiseStream(noise_rng, 2 * self.config.decision_samples + 3 * periods)
        self._demand[b] = scenario.demand
        self._set_patch_starts(b, scenario.patch_starts)
        episode = self._episode
        episode["tick"][b] = 0
        episode["limit"][b] = 1.0
        episode["patch"][b] = 0
        episode["patch_seconds"][b] = 0.0
        episode["noise_factor"][b] = scenario.noise_factor
        episode["speed_error"][b] = scenario.speed_reference_error
        episode["design_speed"][b] = design_speed
        episode["design_adhesion"][b] = 0.0
        self._summarise_start(b, scenario, design_speed)
        self._stale_peak[b] = True
        self._speed_dependent[b] = scenario.patch_curves[0].speed_dependent

    def _set_patch_starts(self, b: int, starts: np.ndarray) -> None:
        """Row b of the (B, most patches) table of patch starts (m), padded with infinity."""
        if len(starts) > self._patch_starts.shape[1]:
            grown = np.full((self.batch_size, len(starts)), np.inf)
            grown[:, : self._patch_starts.shape[1]] = self._patch_starts
            self._patch_starts = grown
        self._patch_starts[b] = np.inf
        self._patch_starts[b, : len(starts)] = starts

    def _summarise_start(self, b: int, scenario: Scenario, design_speed: float) -> None:
        """The summary row of a wheelset that has not moved yet: no samples, nothing measured."""
        last = self.last
        curve = scenario.patch_curves[0]
        peak_creepage, peak_adhesion = curve.peak_on_grid(scenario.speed)
        for field in fields(last):
            getattr(last, field.name)[b] = 0
        last.measured_speed[b] = scenario.speed * (1.0 + scenario.speed_reference_error)
        last.speed[b] = scenario.speed
        last.peak_adhesion[b] = peak_adhesion
        last.peak_creepage[b] = peak_creepage
        last.upcoming_peak_adhesion[b] = peak_adhesion
        last.adhesion_class[b] = adhesion_class(peak_adhesion, self.config.thresholds)
        last.condition[b] = curve.name
        self.summary_curves[b] = curve
        last.multiplier[b] = 1.0
        last.design_speed[b] = design_speed
        last.track[b] = scenario.track_name
        last.noise_factor[b] = scenario.noise_factor
        if self.imm is not None:
            last.model_probabilities[b] = self.imm.initial_probabilities

    def _adopt(self, b: int, other: "WheelsetFleet", source: int = 0) -> None:
        """Wheelset b := wheelset ``source`` of ``other`` (same config): plant, bank, episode and summary."""
        scenario = other._scenario(source)
        self.plant.restart(b, other.plant.state[source], scenario.track,
                           other.plant.curves[source])
        self.bank.transplant(b, other.bank, source)
        if self.imm is not None:
            assert other.imm is not None  # the same config: both run the IMM
            self.imm.transplant(b, other.imm, source)
        self.scenarios[b] = scenario
        self._noise[b] = other._noise[source]
        self._drops[b] = other._drops[source]
        self._demand[b] = other._demand[source]
        self._set_patch_starts(b, other._patch_starts[source])
        for name in _EPISODE_FIELDS:
            self._episode[name][b] = other._episode[name][source]
        self.last.copy_row(b, other.last, source)
        self.summary_curves[b] = other.summary_curves[source]
        self._stale_peak[b] = True
        self._speed_dependent[b] = other._speed_dependent[source]

    # -- one decision interval ------------------------------------------------------------------------------
    def _draw_noise(self, intervals: int) -> tuple[np.ndarray, np.ndarray]:
        """Sensor noise of ``intervals`` decision intervals: per-sample gyro/accel (n, B, 2), per-period wheel
        speeds and speed reference (B, periods, 3), each wheelset from its own generator."""
        c = self.config
        n, periods = c.decision_samples, c.decision_samples // c.control_samples
        samples = np.empty((self.batch_size, intervals, 2 * n + 3 * periods))
        for b, stream in enumerate(self._noise):
            assert stream is not None, f"wheelset {b} has not been started"  # start() gives each its stream
            for interval in range(intervals):
                samples[b, interval] = stream.next()
        factor = self._episode["noise_factor"].reshape(-1, 1, 1)
        inertial = samples[:, :, : 2 * n].reshape(self.batch_size, intervals * n, 2) * self._sample_std * factor
        drive = samples[:, :, 2 * n:].reshape(self.batch_size, intervals * periods, 3) * self._period_std * factor
        return inertial.transpose(1, 0, 2), drive

    def _lost_samples(self, n: int) -> np.ndarray:
        """(n, B) bool: the inertial samples lost (both channels), each with probability ``drop_fraction``,
        each wheelset from its own generator."""
        lost = np.zeros((n, self.batch_size), dtype=bool)
        for b, drops in enumerate(self._drops):
            if drops is not None:
                lost[:, b] = drops.random(n) < self.config.drop_fraction
        return lost

    def advance(self, command: np.ndarray | None = None, intervals: int = 1) -> StepSummary:
        """Run every wheelset through ``intervals`` decision intervals (one by default; the warm-up runs its
        whole length at once). ``command`` (B,) is the multiplier of the demand (TractionControl's action),
        or None for the drive's own slip protection. Returns :attr:`last`, which then summarises the whole run
        (its means are over all the intervals, its residuals those at the end)."""
        c = self.config
        episode = self._episode
        inertial_noise, drive_noise = self._draw_noise(intervals)
        signals = np.empty((self.batch_size, intervals * c.decision_samples, len(SIGNAL_NAMES)))  # wheelset-major
        torques = np.empty((c.control_samples, self.batch_size))
        measured = np.empty((self.batch_size, 3))
        applied = np.empty(self.batch_size)
        use_command = command is not None
        multiplier = np.ascontiguousarray(command, dtype=np.float64) if use_command else episode["limit"]
        drive = DriveState(self._demand, episode["tick"], episode["limit"], multiplier, use_command, drive_noise,
                           episode["speed_error"], measured, applied)
        status = _drive(self.plant.kernel_arrays(), drive, self._drive_settings, torques, signals)
        self.plant.check_status(*status)
        measurements = signals[:, :, _SENSOR_CHANNELS].transpose(1, 0, 2) + self._bias + inertial_noise
        if self._gravity_in_accel:  # the axlebox accelerometer tilts with the wheelset's roll (sensors.py)
            measurements[:, :, 1] += STANDARD_GRAVITY * signals[:, :, _ROLL_ANGLE].T
        np.clip(measurements, -self._full_scale, self._full_scale, out=measurements)  # the sensors saturate
        if c.drop_fraction > 0.0:
            measurements[self._lost_samples(measurements.shape[0])] = np.nan  # the bank skips and flags them
        residuals = self.bank.run(measurements).residuals[-1]
        if self.imm is not None:
            self.imm_output = self.imm.run(measurements)
            self.last.model_probabilities[:] = self.imm_output.probabilities[-1]
        last_tick = self._demand.shape[1] - 1
        demand = self._demand[np.arange(self.batch_size), np.minimum(episode["tick"], last_tick)]
        self._summarise(signals, residuals, applied, measured, demand, multiplier.copy(), intervals)
        self.last.upcoming_peak_adhesion[:] = self.last.peak_adhesion
        for b in self._next_patch():
            self.last.upcoming_peak_adhesion[b] = self.plant.curves[b].peak_on_grid(self.last.speed[b])[1]
        self._reschedule()
        return self.last

    def _summarise(self, signals: np.ndarray, residuals: np.ndarray, torque: np.ndarray, measured: np.ndarray,
                   demand: np.ndarray, multiplier: np.ndarray, intervals: int) -> None:
        """Fill :attr:`last` from the interval's wheelset-major signals (B, n, N_SIGNALS) and the rest."""
        c = self.config
        last = self.last
        means = _sample_means(signals, _TRUTH_CHANNELS)  # creepage left, right, tractive force
        last.residuals[:] = residuals
        last.torque[:] = torque
        last.demand[:] = demand
        last.multiplier[:] = multiplier
        last.measured_creepage[:] = measured[:, :2]
        last.measured_speed[:] = measured[:, 2]
        last.creepage[:] = 0.5 * (means[:, 0] + means[:, 1])
        last.max_creepage[:] = _largest_magnitude(signals, _TRUTH_CHANNELS[:2])
        last.adhesion_used[:] = means[:, 2] / (2.0 * c.plant_params.normal_load)
        last.speed[:] = self.plant.state[:, V]
        for b in np.flatnonzero(self._stale_peak | self._speed_dependent):  # the rest keep their rail's peak
            curve = self.plant.curves[b]
            last.peak_creepage[b], last.peak_adhesion[b] = curve.peak_on_grid(last.speed[b])
            last.condition[b] = curve.name
            self.summary_curves[b] = curve
        self._stale_peak[:] = False
        last.adhesion_class[:] = adhesion_class(last.peak_adhesion, c.thresholds)
        utilisation = np.abs(last.adhesion_used) / last.peak_adhesion
        # regions judge the traction creepage (both wheels' mean): the two wheels' opposite creepages of yaw and
        # lateral motion cancel in it, and no torque can change them
        last.region[:] = np.where(np.abs(last.creepage) > last.peak_creepage, 2,
                                  np.where(utilisation >= SATURATION_UTILISATION, 1, 0))
        self._episode["patch_seconds"] += intervals * c.decision_interval
        last.seconds_on_patch[:] = self._episode["patch_seconds"]
        last.time += intervals * c.decision_interval
        last.steps += intervals
        last.design_speed[:] = self._episode["design_speed"]

    def _next_patch(self) -> np.ndarray:
        """Give the wheelsets that crossed into a new patch its rail condition, from the next interval on;
        returns their indices."""
        patch = (self.plant.state[:, X, None] >= self._patch_starts).sum(axis=1) - 1
        moved = np.flatnonzero(patch != self._episode["patch"])
        if moved.size:
            curves = [self._scenario(b).patch_curves[min(patch[b], len(self._scenario(b).patch_curves) - 1)]
                      for b in moved.tolist()]
            self.plant.set_conditions(curves, which=moved)
            self._stale_peak[moved] = True
            self._speed_dependent[moved] = [curve.speed_dependent for curve in curves]
            self._episode["patch"][moved] = patch[moved]
            self._episode["patch_seconds"][moved] = 0.0
        return moved

    def _reschedule(self) -> None:
        """Redesign the bank of wheelsets whose measured speed left their design cell, or with
        ``design_adhesion_step`` whose adhesion in use measured from the drive (|torque| / (2 N r_o)) left its
        cell (gain scheduling)."""
        design = self._episode["design_speed"]
        away = np.abs(self.last.measured_speed - design) > 0.75 * self.config.design_speed_step
        step = self._adhesion_step
        adhesion = self._episode["design_adhesion"]
        moved = np.zeros_like(away)
        if step is not None:
            in_use = np.abs(self.last.torque) / self._drive_settings.torque_scale
            moved = np.abs(in_use - adhesion) > 0.75 * step
            adhesion[moved] = np.round(in_use[moved] / step) * step
        bank_moved = away | moved if self.config.design_adhesion_step is not None else away
        for b in np.flatnonzero(away | moved).tolist():
            speed = self._grid_speed(self.last.measured_speed[b]) if away[b] else float(design[b])
            if bank_moved[b]:
                self.bank.set_filters(b, self._designs(speed, float(adhesion[b])))
            if self.imm is not None and (bank_moved[b] or self.config.imm_conditions):
                self.imm.set_filters(b, self._imm_designs(speed, float(adhesion[b]), self.bank.filters[b]))
            design[b] = speed
