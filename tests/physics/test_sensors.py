"""Claims of sensors.py: the per-sample noise of every channel is density * sqrt(f_s / 2); biases reach the
gyro and the accelerometer only; zero noise gives back the truth exactly; measurements are reproducible from a
seed and differ between seeds; seed and rng together are refused; negative or NaN noise densities are refused
with the field named; ``scaled`` multiplies every density and keeps the biases; ``intensity`` is density^2 / 2
and agrees with ``sample_std``; and measuring leaves numpy's global random state alone."""

import math

import numpy as np
import pytest

from wheelrail_env.errors import ParameterError
from wheelrail_env.physics.plant import N_SIGNALS, PlantOutput
from wheelrail_env.physics.sensors import MEASURED_CHANNELS, Sensors, SensorSpec

SAMPLE_TIME = 1e-3
NOISE_FIELDS = ("gyro_noise", "accel_noise", "wheel_speed_noise", "speed_noise", "force_noise")
#: Which noise density each measured channel draws on.
CHANNEL_DENSITY = {"yaw_rate": "gyro_noise", "lateral_accel": "accel_noise", "omega_left": "wheel_speed_noise",
                   "omega_right": "wheel_speed_noise", "speed": "speed_noise", "tractive_force": "force_noise"}
QUIET = SensorSpec(**{name: 0.0 for name in NOISE_FIELDS})


def zero_output(n_steps: int, batch: int = 1) -> PlantOutput:
    return PlantOutput(time=SAMPLE_TIME * np.arange(n_steps), signals=np.zeros((n_steps, batch, N_SIGNALS)))


def random_output(n_steps: int = 500, batch: int = 2) -> PlantOutput:
    rng = np.random.default_rng(99)
    signals = rng.normal(size=(n_steps, batch, N_SIGNALS))
    signals[::5] = 0.0  # exact zeros too, where any leftover perturbation would show
    return PlantOutput(time=SAMPLE_TIME * np.arange(n_steps), signals=signals)


def test_every_measured_channel_has_a_density():
    assert set(CHANNEL_DENSITY) == set(MEASURED_CHANNELS)


@pytest.mark.parametrize("channel", MEASURED_CHANNELS)
def test_per_sample_std_is_density_times_sqrt_half_sampling_rate(channel):
    spec = SensorSpec()
    measured = Sensors(spec, seed=1).measure(zero_output(200_000), SAMPLE_TIME)[channel]
    expected = getattr(spec, CHANNEL_DENSITY[channel]) * math.sqrt(0.5 / SAMPLE_TIME)
    assert np.std(measured) == pytest.approx(expected, rel=0.02)
    assert spec.sample_std(SAMPLE_TIME)[channel] == pytest.approx(expected, rel=1e-12)


def test_biases_are_added_to_gyro_and_accelerometer_only():
    spec = SensorSpec(**{name: 0.0 for name in NOISE_FIELDS}, gyro_bias=0.01, accel_bias=-0.2)
    output = random_output()
    measured = Sensors(spec, seed=0).measure(output, SAMPLE_TIME)
    offsets = {"yaw_rate": 0.01, "lateral_accel": -0.2}
    for channel in MEASURED_CHANNELS:
        np.testing.assert_allclose(measured[channel] - getattr(output, channel), offsets.get(channel, 0.0),
                                   rtol=0.0, atol=1e-12, err_msg=channel)


def test_zero_noise_returns_the_truth_exactly():
    output = random_output()
    measured = Sensors(QUIET, seed=0).measure(output, SAMPLE_TIME)
    for channel in MEASURED_CHANNELS:
        np.testing.assert_array_equal(measured[channel], getattr(output, channel), err_msg=channel)


def test_measurements_have_the_shape_of_the_plant_signals():
    output = random_output(n_steps=37, batch=3)
    measured = Sensors(seed=0).measure(output, SAMPLE_TIME)
    assert {name: array.shape for name, array in measured.items()} == {name: (37, 3) for name in MEASURED_CHANNELS}


def test_same_seed_gives_identical_measurements():
    output = random_output()
    first = Sensors(seed=7).measure(output, SAMPLE_TIME)
    second = Sensors(seed=7).measure(output, SAMPLE_TIME)
    for channel in MEASURED_CHANNELS:
        assert first[channel].tobytes() == second[channel].tobytes(), channel


def test_different_seeds_give_different_measurements():
    output = random_output()
    first = Sensors(seed=7).measure(output, SAMPLE_TIME)
    second = Sensors(seed=8).measure(output, SAMPLE_TIME)
    for channel in MEASURED_CHANNELS:
        assert not np.array_equal(first[channel], second[channel]), channel


def test_seed_and_rng_together_are_refused():
    with pytest.raises(ParameterError, match="seed"):
        Sensors(seed=1, rng=np.random.default_rng(1))


@pytest.mark.parametrize("value", [-1e-3, math.nan], ids=["negative", "nan"])
@pytest.mark.parametrize("field", NOISE_FIELDS)
def test_negative_or_nan_noise_is_refused_naming_the_field(field, value):
    with pytest.raises(ParameterError, match=field):
        SensorSpec(**{field: value})


def test_scaled_multiplies_every_noise_density_and_keeps_biases():
    spec = SensorSpec(gyro_bias=0.003, accel_bias=0.05)
    scaled = spec.scaled(2.5)
    for name in NOISE_FIELDS:
        assert getattr(scaled, name) == pytest.approx(2.5 * getattr(spec, name), rel=1e-15), name
    assert (scaled.gyro_bias, scaled.accel_bias) == (spec.gyro_bias, spec.accel_bias)


def test_intensity_is_half_the_squared_density():
    spec = SensorSpec()
    np.testing.assert_allclose(spec.intensity(), [spec.gyro_noise**2 / 2.0, spec.accel_noise**2 / 2.0],
                               rtol=1e-15)


@pytest.mark.parametrize("sample_time", [1e-3, 2.5e-4])
def test_intensity_over_sample_time_is_the_per_sample_variance(sample_time):
    spec = SensorSpec()
    std = spec.sample_std(sample_time)
    np.testing.assert_allclose(spec.intensity() / sample_time, [std["yaw_rate"] ** 2, std["lateral_accel"] ** 2],
                               rtol=1e-12)


def test_measuring_leaves_numpy_global_random_state_alone():
    np.random.seed(12345)
    before = np.random.get_state()
    Sensors(seed=3).measure(random_output(), SAMPLE_TIME)
    Sensors().measure(random_output(), SAMPLE_TIME)
    after = np.random.get_state()
    assert before[0] == after[0]
    np.testing.assert_array_equal(before[1], after[1])
    assert before[2:] == after[2:]


def test_each_channel_uses_its_own_density():
    spec = SensorSpec(gyro_noise=1.0, accel_noise=2.0, wheel_speed_noise=3.0, speed_noise=4.0, force_noise=5.0)
    scale = math.sqrt(500.0)
    assert spec.sample_std(1e-3) == pytest.approx({"yaw_rate": scale, "lateral_accel": 2 * scale,
                                                   "omega_left": 3 * scale, "omega_right": 3 * scale,
                                                   "speed": 4 * scale, "tractive_force": 5 * scale})
