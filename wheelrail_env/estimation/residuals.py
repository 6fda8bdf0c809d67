"""Normalised RMS residuals over a moving window (paper, sec. 4: "normalised rms values of the residuals
with moving time window of one second").

Definition used throughout wheelrail. For filter f and sensor s over the last W accepted samples,

    rho_fs = sqrt( sum_w e_fs^2 / sum_w z_s^2 )

the RMS of the filter's innovation e (measurement minus the filter's one-step prediction) over the RMS of
the measurement z itself in the same window. It is dimensionless and shares its denominator across filters,
so filters are compared on equal terms; and it is independent of the track's amplitude and of the sensor's
units, so values are comparable across conditions, track classes and speeds. rho ~ 0 means the filter
predicts the sensor to within its noise, rho ~ 1 means it predicts nothing. The residual of a filter
combines its two sensors with equal weight:

    r_f = sqrt( (rho_f,yaw^2 + rho_f,accel^2) / 2 ).

Band limit. Before they are squared, innovations and measurements pass through the same low-pass filter
(second-order Butterworth, default corner 20 Hz = v / 1 m, the shortest track wavelength at 20 m/s). The
track excites the wheelset only inside that band; outside it the innovation is sensor noise alone and says
nothing about which model fits. Without it (``band_limit=None``, the paper's unspecified raw form) the
one-step innovations at 1 kHz are dominated by the white noise of the default MEMS sensors in the
saturation region, where the motion is smallest, and no filter stands out; docs/filters.md gives figures.

Running sums make each update O(1): the newest squared value is added and the one leaving the window
subtracted; every W samples the sums are recomputed from the window itself so that rounding cannot drift.
Samples the bank drops (NaN/inf) do not enter the window or the low-pass: the window holds the last W
accepted samples.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy import signal

from .._jit import FAST
from ..errors import InputShapeError, ParameterError

#: Floor of a window's measurement energy, so that an all-zero window gives 0 rather than 0/0.
ENERGY_FLOOR = 1e-300
#: Default corner of the residuals' band limit, Hz (see module docstring).
DEFAULT_BAND_LIMIT = 20.0
#: Order of the Butterworth band-limiting filter.
BAND_LIMIT_ORDER = 2


def window_samples(window_seconds: float, sample_time: float) -> int:
    """Number of samples in a moving window of ``window_seconds`` (s) at ``sample_time`` (s), at least 1."""
    if not (math.isfinite(window_seconds) and window_seconds > 0.0):
        raise ParameterError(f"window must be a positive number of seconds, got {window_seconds!r}")
    return max(1, int(round(window_seconds / sample_time)))


def lowpass_coefficients(band_limit: float | None, sample_time: float) -> np.ndarray:
    """One second-order section [b0, b1, b2, 1, a1, a2] of the band-limiting low-pass at ``band_limit`` Hz
    (scipy.signal.butter); ``None`` gives the identity [1, 0, 0, 1, 0, 0]."""
    if band_limit is None:
        return np.array([1.0, 0.0, 0.0, 1.0, 0.0, 0.0])
    nyquist = 0.5 / sample_time
    if not (math.isfinite(band_limit) and 0.0 < band_limit < nyquist):
        raise ParameterError(f"band_limit must lie in (0, {nyquist:g}) Hz (the Nyquist frequency), got {band_limit!r}")
    return signal.butter(BAND_LIMIT_ORDER, band_limit, fs=1.0 / sample_time, output="sos")[0].astype(np.float64)


@njit(cache=True, fastmath=FAST, inline="always")
def lowpass_step(coefficients, value, memory0, memory1):
    """One step of the second-order section (transposed direct form II): (output, new memory0, new memory1)."""
    out = coefficients[0] * value + memory0
    return out, coefficients[1] * value - coefficients[4] * out + memory1, coefficients[2] * value - \
        coefficients[5] * out


@njit(cache=True, fastmath=FAST, inline="always")
def window_replace(window, b, channel, position, s, square, energy):
    """Put ``square`` in place of the oldest square of channel (b, channel, s) in its moving window
    (B, channels, W, 2) and return the running sum ``energy`` updated by the difference."""
    energy += square - window[b, channel, position, s]
    window[b, channel, position, s] = square
    return energy


@njit(cache=True, fastmath=FAST, inline="always")
def window_sum(window, b, channel, s):
    """The exact sum of channel (b, channel, s)'s window, to refresh its running sum once a window."""
    total = 0.0
    for w in range(window.shape[2]):
        total += window[b, channel, w, s]
    return total


@njit(cache=True, fastmath=FAST, inline="always")
def window_push(window, energy, b, position, channel, s, square, refresh):
    """:func:`window_replace` on the energies array (B, channels, 2); on ``refresh`` the exact sum instead."""
    energy[b, channel, s] = window_replace(window, b, channel, position, s, square, energy[b, channel, s])
    if refresh:
        energy[b, channel, s] = window_sum(window, b, channel, s)


@njit(cache=True, fastmath=FAST, inline="always")
def rms_ratio(innovation_energy: float, measurement_energy: float) -> float:
    """rho = sqrt(sum e^2 / sum z^2) of the module docstring, with the all-zero window giving 0."""
    return math.sqrt(innovation_energy / max(measurement_energy, ENERGY_FLOOR))


@njit(cache=True, fastmath=FAST, inline="always")
def combined_residual(ratio_yaw: float, ratio_accel: float) -> float:
    """r = sqrt((rho_yaw^2 + rho_accel^2) / 2), a filter's residual from its two sensors' ratios."""
    return math.sqrt(0.5 * (ratio_yaw * ratio_yaw + ratio_accel * ratio_accel))


def moving_rms_ratio(innovations: np.ndarray, measurements: np.ndarray, width: int,
                     band_limit: float | None = None, sample_time: float = 1e-3) -> np.ndarray:
    """Offline rho, shaped like ``innovations`` (n, [batch,] filters, 2), from the measurements (n, [batch,] 2).

    The same definition as the bank's streaming residuals, computed independently: scipy's sosfilt for the
    band limit, cumulative sums for the windows (no dropped samples). Leading partial windows use the
    samples seen so far.
    """
    innovations = np.asarray(innovations, dtype=np.float64)
    measurements = np.asarray(measurements, dtype=np.float64)
    if (measurements.ndim != innovations.ndim - 1 or innovations.shape[0] != measurements.shape[0]
            or innovations.shape[-1] != 2 or measurements.shape[-1] != 2):
        raise InputShapeError(f"innovations {innovations.shape} must be (n, [batch,] filters, 2) and measurements "
                              f"{measurements.shape} (n, [batch,] 2)")
    if width < 1:
        raise ParameterError(f"width must be >= 1 sample, got {width!r}")

    sos = lowpass_coefficients(band_limit, sample_time)[None, :]

    def windowed(values: np.ndarray) -> np.ndarray:
        total = np.cumsum(signal.sosfilt(sos, values, axis=0) ** 2, axis=0)
        total[width:] = total[width:] - total[:-width]
        return total

    measurement_energy = np.expand_dims(windowed(measurements), -2)
    return np.sqrt(windowed(innovations) / np.maximum(measurement_energy, ENERGY_FLOOR))
