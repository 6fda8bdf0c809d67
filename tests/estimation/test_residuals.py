"""Claims of residuals.py: the normalisation is the RMS ratio of innovation to measurement over the window,
its band limit is scipy's Butterworth, and the offline form handles windows and shapes as documented."""

import numpy as np
import pytest
from scipy import signal

from wheelrail_env.errors import InputShapeError, ParameterError
from wheelrail_env.estimation.residuals import (
    combined_residual,
    lowpass_coefficients,
    moving_rms_ratio,
    rms_ratio,
    window_samples,
)


def test_window_samples_rounds_seconds_to_samples():
    assert window_samples(1.0, 1e-3) == 1000
    assert window_samples(0.25, 1e-3) == 250
    assert window_samples(1e-5, 1e-3) == 1


@pytest.mark.parametrize("seconds", [0.0, -1.0, float("nan"), float("inf")])
def test_impossible_window_is_refused(seconds):
    with pytest.raises(ParameterError, match="window"):
        window_samples(seconds, 1e-3)


def test_band_limit_is_scipy_butterworth():
    expected = signal.butter(2, 20.0, fs=1000.0, output="sos")[0]
    np.testing.assert_allclose(lowpass_coefficients(20.0, 1e-3), expected, rtol=1e-15)


def test_no_band_limit_is_the_identity_section():
    assert lowpass_coefficients(None, 1e-3).tolist() == [1.0, 0.0, 0.0, 1.0, 0.0, 0.0]


@pytest.mark.parametrize("band", [0.0, 500.0, -3.0, float("nan")])
def test_band_limit_beyond_nyquist_is_refused(band):
    with pytest.raises(ParameterError, match="band_limit"):
        lowpass_coefficients(band, 1e-3)


def test_ratio_of_a_scaled_copy_is_the_scale():
    rng = np.random.default_rng(0)
    measurements = rng.standard_normal((3000, 2))
    innovations = np.stack([0.5 * measurements, 2.0 * measurements], axis=1)  # (n, 2 filters, 2)
    ratios = moving_rms_ratio(innovations, measurements, 400)
    np.testing.assert_allclose(ratios[:, 0], 0.5, rtol=1e-12)
    np.testing.assert_allclose(ratios[:, 1], 2.0, rtol=1e-12)


def test_ratio_forgets_what_left_the_window():
    measurements = np.ones((100, 2))
    innovations = np.zeros((100, 1, 2))
    innovations[:10] = 1.0
    ratios = moving_rms_ratio(innovations, measurements, 20)
    assert ratios[9, 0, 0] == pytest.approx(1.0)
    assert ratios[19, 0, 0] == pytest.approx(np.sqrt(10 / 20))
    assert ratios[30, 0, 0] == pytest.approx(0.0, abs=1e-12)


def test_all_zero_window_gives_zero_not_nan():
    assert rms_ratio(0.0, 0.0) == 0.0
    assert moving_rms_ratio(np.zeros((5, 1, 2)), np.zeros((5, 2)), 3).max() == 0.0


def test_combined_residual_is_the_rms_of_the_two_ratios():
    assert combined_residual(0.3, 0.4) == pytest.approx(np.sqrt((0.09 + 0.16) / 2))


@pytest.mark.parametrize("innovation_shape, measurement_shape", [((10, 4, 2), (10, 3)), ((10, 4, 2), (9, 2)),
                                                                 ((10, 4, 3), (10, 3)), ((10, 2), (10, 2))])
def test_offline_ratio_refuses_mismatched_shapes(innovation_shape, measurement_shape):
    with pytest.raises(InputShapeError):
        moving_rms_ratio(np.zeros(innovation_shape), np.zeros(measurement_shape), 5)


def test_window_samples_rounds_rather_than_truncates():
    assert 0.7 / 1e-3 < 700  # 699.99999999999989
    assert window_samples(0.7, 1e-3) == 700
    assert window_samples(0.35, 1e-3) == 350
