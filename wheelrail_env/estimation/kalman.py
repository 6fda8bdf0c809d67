"""What the multiple-model bank and the IMM share: the compiled covariance kernels of a Kalman filter on the
5-state reformulated model (innovation covariance, Joseph update, propagation), and the checks of the filter
rows, wheelset indices and sample arrays both accept.

The kernels are inlined into the callers' compiled loops (numba ``inline="always"``); the stacked design
arrays are (M, F, ...) with M = 1 (one design shared by every wheelset) or B, indexed by (m, f).
"""

from __future__ import annotations

from typing import Sequence, cast

import numpy as np
from numba import njit

from .._jit import FAST
from ..errors import InputShapeError, InvalidSampleError, ParameterError
from ..physics.sensors import SensorSpec
from .filters import N_SENSORS, N_STATES, KalmanBucyFilter

#: Full scales (gyro rad/s, accelerometer m/s^2) the bank and the IMM check samples against by default.
DEFAULT_MEASUREMENT_RANGE = SensorSpec().inertial_range


@njit(cache=True, fastmath=FAST, inline="always")
def innovation_covariance(p, output, noise, m, f, pc):
    """(S00, S01, S10, S11) of S = C P C' + R_d for the covariance ``p`` (5 x 5) of model (m, f) of the stacked
    ``output`` C (M, F, 2, 5) and ``noise`` R_d (M, F, 2, 2); ``pc`` (5, 2) receives P C'."""
    for i in range(N_STATES):
        for s in range(N_SENSORS):
            total = 0.0
            for j in range(N_STATES):
                total += p[i, j] * output[m, f, s, j]
            pc[i, s] = total
    s00, s01, s10, s11 = noise[m, f, 0, 0], noise[m, f, 0, 1], noise[m, f, 1, 0], noise[m, f, 1, 1]
    for j in range(N_STATES):
        s00 += output[m, f, 0, j] * pc[j, 0]
        s01 += output[m, f, 0, j] * pc[j, 1]
        s10 += output[m, f, 1, j] * pc[j, 0]
        s11 += output[m, f, 1, j] * pc[j, 1]
    return s00, s01, s10, s11


@njit(cache=True, fastmath=FAST, inline="always")
def joseph_update(prior, gain, output, noise, m, f, joseph, temporary, posterior):
    """posterior := (I - K C) P (I - K C)' + K R_d K' (Joseph form) for the covariance ``prior`` P of model
    (m, f), with gain K (5, 2); ``joseph`` and ``temporary`` (5, 5) are scratch. Symmetric: the upper triangle
    is computed and mirrored."""
    for r in range(N_STATES):
        for c in range(N_STATES):
            joseph[r, c] = (1.0 if r == c else 0.0) - gain[r, 0] * output[m, f, 0, c] - gain[r, 1] * output[m, f, 1, c]
    for r in range(N_STATES):
        for c in range(N_STATES):
            total = 0.0
            for a in range(N_STATES):
                total += joseph[r, a] * prior[a, c]
            temporary[r, c] = total
    for r in range(N_STATES):
        for c in range(r, N_STATES):
            total = 0.0
            for a in range(N_STATES):
                total += temporary[r, a] * joseph[c, a]
            for s in range(N_SENSORS):
                total += gain[r, s] * (noise[m, f, s, 0] * gain[c, 0] + noise[m, f, s, 1] * gain[c, 1])
            posterior[r, c] = total
            posterior[c, r] = total


@njit(cache=True, fastmath=FAST, inline="always")
def propagate_covariance(posterior, transition, process, m, f, temporary, prior):
    """prior := Phi P Phi' + Q_d for the covariance ``posterior`` P of model (m, f); ``temporary`` (5, 5) is
    scratch. Symmetric: the upper triangle is computed and mirrored."""
    for r in range(N_STATES):
        for c in range(N_STATES):
            total = 0.0
            for a in range(N_STATES):
                total += transition[m, f, r, a] * posterior[a, c]
            temporary[r, c] = total
    for r in range(N_STATES):
        for c in range(r, N_STATES):
            total = process[m, f, r, c]
            for a in range(N_STATES):
                total += temporary[r, a] * transition[m, f, c, a]
            prior[r, c] = total
            prior[c, r] = total


def filter_rows(filters: Sequence[KalmanBucyFilter] | Sequence[Sequence[KalmanBucyFilter]], batch_size: int,
                minimum: int = 1) -> tuple[list[list[KalmanBucyFilter]], float]:
    """(rows, sample time) of a batch's designs: one sequence of at least ``minimum`` filters shared by every
    wheelset, or one per wheelset, all with the same count and sample time; ParameterError otherwise."""
    # A flat sequence of filters is one row; anything else is taken as one row per wheelset, then checked.
    if all(isinstance(f, KalmanBucyFilter) for f in filters):
        rows = [list(cast(Sequence[KalmanBucyFilter], filters))]
    else:
        rows = [list(row) for row in cast(Sequence[Sequence[KalmanBucyFilter]], filters)]
    if len(rows) not in (1, batch_size) or len(rows[0]) < max(minimum, 1):
        raise ParameterError(f"give at least {max(minimum, 1)} filters, as one sequence or one per wheelset "
                             f"({batch_size}), got {len(rows)} sequences of {len(rows[0]) if rows else 0}")
    if any(len(row) != len(rows[0]) for row in rows) or not all(
            isinstance(f, KalmanBucyFilter) for row in rows for f in row):
        raise ParameterError("every wheelset needs the same number of KalmanBucyFilter objects")
    sample_times = {f.sample_time for row in rows for f in row}
    if len(sample_times) != 1:
        raise ParameterError(f"all filters must share one sample time, got {sorted(sample_times)}")
    return rows, sample_times.pop()


def wheelset_index(which: int, batch_size: int) -> int:
    """``which`` as the index of one of ``batch_size`` wheelsets; ParameterError otherwise."""
    if isinstance(which, bool) or not isinstance(which, (int, np.integer)) or not 0 <= which < batch_size:
        raise ParameterError(f"which must be a wheelset index in [0, {batch_size}), got {which!r}")
    return int(which)


def replacement_row(filters: Sequence[KalmanBucyFilter], count: int, sample_time: float) -> list[KalmanBucyFilter]:
    """``filters`` as a wheelset's new row of designs: ``count`` filters at ``sample_time``; ParameterError
    otherwise."""
    row = list(filters)
    if len(row) != count or not all(isinstance(f, KalmanBucyFilter) for f in row):
        raise ParameterError(f"give {count} KalmanBucyFilter objects, got {len(row)}")
    if any(f.sample_time != sample_time for f in row):
        raise ParameterError(f"all filters must share the sample time {sample_time}")
    return row


def as_samples(measurements: np.ndarray, batch_size: int, on_invalid: str,
               measurement_range: tuple[float, float] | None = None) -> np.ndarray:
    """(n, B, 2) float64 samples of a record for B = ``batch_size`` wheelsets ((n, 2) is taken for one);
    InputShapeError on another shape. A sample holding NaN or infinity, or a value at or beyond the sensors'
    full scale ``measurement_range`` (gyro rad/s, accelerometer m/s^2: a saturated or corrupt reading), is
    invalid: InvalidSampleError if ``on_invalid`` is "raise", else it comes back as NaN (both channels), which
    the compiled loops skip and flag as dropped. The caller's array is never written to."""
    z = np.asarray(measurements, dtype=np.float64)
    if z.ndim == 2 and batch_size == 1 and z.shape[1] == N_SENSORS:
        z = z[:, None, :]
    if z.ndim != 3 or z.shape[1:] != (batch_size, N_SENSORS):
        raise InputShapeError(f"measurements must have shape (n_samples, {batch_size}, 2) (yaw rate rad/s, "
                              f"lateral acceleration m/s^2), got {z.shape}")
    if on_invalid == "raise" and not np.all(np.isfinite(z)):
        sample, wheelset = np.argwhere(~np.isfinite(z).all(axis=2))[0]
        raise InvalidSampleError(f"sample {sample} of wheelset {wheelset} is not finite: {z[sample, wheelset]}")
    if measurement_range is not None:
        beyond: np.ndarray = np.any(np.abs(z) >= np.asarray(measurement_range), axis=2)  # NaN compares False
        if beyond.any():
            if on_invalid == "raise":
                sample, wheelset = np.argwhere(beyond)[0]
                raise InvalidSampleError(f"sample {sample} of wheelset {wheelset} is at or beyond the sensors' full "
                                         f"scale {measurement_range}: {z[sample, wheelset]}")
            z = np.where(beyond[:, :, None], np.nan, z)
    return np.ascontiguousarray(z)


def check_measurement_range(measurement_range: tuple[float, float] | None) -> tuple[float, float] | None:
    """``measurement_range`` as two positive floats (gyro rad/s, accelerometer m/s^2) or None; ParameterError
    otherwise."""
    if measurement_range is None:
        return None
    try:
        gyro, accel = (float(v) for v in measurement_range)
    except (TypeError, ValueError):
        raise ParameterError(f"measurement_range must be (gyro rad/s, accelerometer m/s^2) or None, got "
                             f"{measurement_range!r}") from None
    if not (0.0 < gyro < np.inf and 0.0 < accel < np.inf):
        raise ParameterError(f"measurement_range must hold two positive finite full scales, got "
                             f"{measurement_range!r}")
    return gyro, accel


def non_finite_rows(*arrays: np.ndarray) -> np.ndarray:
    """(B,) whether any value of wheelset b (first axis of every array) is NaN or infinite."""
    bad = np.zeros(arrays[0].shape[0], dtype=bool)
    for array in arrays:
        bad |= ~np.all(np.isfinite(array.reshape(array.shape[0], -1)), axis=1)
    return bad
