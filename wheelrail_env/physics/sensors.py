"""Vehicle-mounted sensors: what the estimator and a WSP controller actually see of the plant.

The inertial sensors of the seed paper (eq. 16): a yaw-rate gyro and a lateral accelerometer on the
wheelset; plus what a traction/WSP system has: wheel speed probes, the forward speed and the tractive
effort estimated by the drive. Each channel adds a constant bias and white Gaussian noise to the plant's
true signal.

Noise is specified as a one-sided noise density (unit/sqrt(Hz), the IEEE Std 952 / 1293 convention of IMU
datasheets); sampled at f_s its standard deviation per sample is density * sqrt(f_s / 2), and its
continuous-time intensity, which a Kalman-Bucy filter's R needs, is density^2 / 2 (unit^2 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..errors import ParameterError
from .plant import PlantOutput

MEASURED_CHANNELS = ("yaw_rate", "lateral_accel", "omega_left", "omega_right", "speed", "tractive_force")


@dataclass(frozen=True)
class SensorSpec:
    """Noise densities and biases of each measured channel.

    Defaults are representative of an industrial-grade MEMS IMU (gyro angle random walk 0.3 deg/sqrt(h),
    i.e. 0.005 deg/s/sqrt(Hz); accelerometer 100 micro-g/sqrt(Hz)), an incremental wheel-speed probe with
    0.01 rad/s resolution at 1 kHz, and a drive whose tractive-effort estimate from motor current is good to
    about 1 % of a 20 kN effort.
    """

    gyro_noise: float = math.radians(0.005)
    """Yaw-rate noise density, rad/s/sqrt(Hz)."""
    accel_noise: float = 100e-6 * 9.80665
    """Lateral acceleration noise density, m/s^2/sqrt(Hz)."""
    wheel_speed_noise: float = 0.01 / math.sqrt(500.0)
    """Wheel angular speed noise density, rad/s/sqrt(Hz) (0.01 rad/s RMS at 1 kHz)."""
    speed_noise: float = 0.01 / math.sqrt(500.0)
    """Forward speed noise density, m/s/sqrt(Hz) (0.01 m/s RMS at 1 kHz, a radar or GNSS-aided estimate)."""
    force_noise: float = 200.0 / math.sqrt(500.0)
    """Tractive force noise density, N/sqrt(Hz) (200 N RMS at 1 kHz)."""
    gyro_bias: float = 0.0
    """Constant yaw-rate bias, rad/s."""
    accel_bias: float = 0.0
    """Constant lateral acceleration bias, m/s^2."""
    gyro_range: float = math.radians(2000.0)
    """Full scale of the gyro, rad/s: +-2000 deg/s, the widest range of industrial MEMS IMUs (Analog Devices
    ADIS16475-3 and Bosch BMI088 datasheets). The output saturates there; a value beyond it is no measurement."""
    accel_range: float = 40.0 * 9.80665
    """Full scale of the lateral accelerometer, m/s^2: +-40 g (ADIS16475-3 datasheet), enough for axlebox
    shocks. The output saturates there; a value beyond it is no measurement."""

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ParameterError(f"{field.name} must be a finite number, got {value!r}")
            if field.name.endswith("_noise") and value < 0.0:
                raise ParameterError(f"{field.name} must be >= 0, got {value!r}")
            if field.name.endswith("_range") and value <= 0.0:
                raise ParameterError(f"{field.name} must be > 0, got {value!r}")

    @property
    def inertial_range(self) -> tuple[float, float]:
        """(gyro, accelerometer) full scales, rad/s and m/s^2: the estimators treat a sample at or beyond
        either as missing (a saturated or corrupt reading carries no information)."""
        return (self.gyro_range, self.accel_range)

    def scaled(self, noise_factor: float) -> "SensorSpec":
        """The same sensors with every noise density multiplied by ``noise_factor`` (biases and ranges kept)."""
        if not (math.isfinite(noise_factor) and noise_factor >= 0.0):
            raise ParameterError(f"noise_factor must be finite and >= 0, got {noise_factor!r}")
        changes = {f.name: getattr(self, f.name) * noise_factor for f in fields(self) if f.name.endswith("_noise")}
        return SensorSpec(**{**{f.name: getattr(self, f.name) for f in fields(self)}, **changes})

    def sample_std(self, sample_time: float) -> dict[str, float]:
        """Standard deviation per sample of each channel at sampling interval ``sample_time`` (s)."""
        half_rate = 0.5 / sample_time
        densities = (self.gyro_noise, self.accel_noise, self.wheel_speed_noise, self.wheel_speed_noise,
                     self.speed_noise, self.force_noise)
        return {name: density * math.sqrt(half_rate) for name, density in zip(MEASURED_CHANNELS, densities)}

    def intensity(self) -> np.ndarray:
        """Continuous-time measurement noise intensity diag(R) of (yaw rate, lateral accel), unit^2 s."""
        return np.array([self.gyro_noise**2 / 2.0, self.accel_noise**2 / 2.0])


class Sensors:
    """Turns plant outputs into noisy measurements with its own random generator (seeded, reproducible)."""

    def __init__(self, spec: SensorSpec = SensorSpec(), seed: int | None = None,
                 rng: np.random.Generator | None = None) -> None:
        if seed is not None and rng is not None:
            raise ParameterError("give seed or rng, not both")
        self.spec = spec
        self.rng = rng if rng is not None else np.random.default_rng(seed)

    def measure(self, output: PlantOutput, sample_time: float) -> dict[str, np.ndarray]:
        """Noisy copies of the measured channels, arrays of shape (n_steps, batch), keyed by channel name."""
        std = self.spec.sample_std(sample_time)
        bias = {"yaw_rate": self.spec.gyro_bias, "lateral_accel": self.spec.accel_bias}
        full_scale = {"yaw_rate": self.spec.gyro_range, "lateral_accel": self.spec.accel_range}
        measured = {}
        for name in MEASURED_CHANNELS:
            truth = getattr(output, name)
            noise = self.rng.standard_normal(truth.shape) * std[name] if std[name] > 0.0 else 0.0
            measured[name] = truth + bias.get(name, 0.0) + noise
            if name in full_scale:  # the inertial sensors saturate at their full scale
                measured[name] = np.clip(measured[name], -full_scale[name], full_scale[name])
        return measured
