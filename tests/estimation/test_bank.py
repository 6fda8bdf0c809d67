"""Claims of bank.py: the steady bank is the discrete Kalman filter filterpy runs on the same model and data,
the time-varying form is filterpy's from the same start and converges to the steady bank, a matched filter's
innovations are white with the predicted covariance, and the bank is one object for batch and stream use,
batched without changing a bit, with residuals equal to their offline definition and safe with bad samples."""

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from hypothesis import given, settings
from hypothesis import strategies as st

from wheelrail_env.errors import InputShapeError, InvalidSampleError, ParameterError
from wheelrail_env.estimation.bank import FilterBank
from wheelrail_env.estimation.filters import N_STATES, BankSetup, design_bank, design_filter, paper_designs
from wheelrail_env.estimation.residuals import moving_rms_ratio
from wheelrail_env.tools.simulate import SimulationConfig, simulate

FILTERS = design_bank()
#: A smooth random 0.6 s stream (yaw rate, lateral acceleration) for the property-based tests.
SHORT_RECORD = np.cumsum(np.random.default_rng(11).standard_normal((600, 2)), axis=0) * [1e-4, 1e-3]


@pytest.fixture(scope="module")
def record():
    """3 s of gyro and accelerometer samples of the nonlinear plant at 90 % of C_C's peak, (n, 2)."""
    run = simulate(SimulationConfig(condition="C_C", seconds=3.0, seed=3))
    return np.stack([run.measured["yaw_rate"][:, 0], run.measured["lateral_accel"][:, 0]], axis=-1)


def filterpy_run(kalman_filter, measurements, initial_covariance):
    """A straightforward filterpy KalmanFilter on the same discretised model: (posterior states, innovations)."""
    reference = KalmanFilter(dim_x=N_STATES, dim_z=2)
    reference.F = kalman_filter.transition
    reference.H = kalman_filter.model.C
    reference.Q = kalman_filter.process_covariance
    reference.R = kalman_filter.measurement_covariance
    reference.P = initial_covariance.copy()
    reference.x = np.zeros((N_STATES, 1))
    states, innovations = [], []
    for sample in measurements:
        reference.update(sample)
        states.append(reference.x[:, 0].copy())
        innovations.append(reference.y[:, 0].copy())
        reference.predict()
    return np.array(states), np.array(innovations)


def relative_error(ours, reference):
    """Largest error of each column relative to that column's largest reference value (states differ in scale)."""
    return float(np.max(np.abs(ours - reference).max(axis=0) / np.abs(reference).max(axis=0)))


# --- against filterpy ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("index", range(4))
def test_steady_bank_matches_filterpy(record, index):
    output = FilterBank(FILTERS).run(record, keep_states=True)
    states, innovations = filterpy_run(FILTERS[index], record, FILTERS[index].prior_covariance)
    assert relative_error(output.states[:, 0, index], states) < 1e-9
    assert relative_error(output.innovations[:, 0, index], innovations) < 1e-9


@pytest.mark.parametrize("index", range(4))
def test_time_varying_bank_matches_filterpy_from_the_same_start(record, index):
    bank = FilterBank(FILTERS, time_varying=True)
    output = bank.run(record, keep_states=True)
    start = bank._initial_covariance[0, index]
    states, innovations = filterpy_run(FILTERS[index], record, start)
    assert relative_error(output.states[:, 0, index], states) < 1e-7
    assert relative_error(output.innovations[:, 0, index], innovations) < 1e-7


def test_time_varying_gain_reaches_the_steady_gain_and_the_bank_switches():
    # the covariance does not depend on the data; the slowest closed-loop pole (track drift, ~0.03 1/s) makes
    # the last rows of the gain take minutes to settle
    bank = FilterBank(FILTERS, time_varying=True, convergence_tolerance=1e-6)
    assert not bank.converged.any()
    zeros = np.zeros((50_000, 2))
    for _ in range(8):
        bank.run(zeros)
    assert bank.converged.all()


def test_time_varying_bank_started_at_the_steady_covariance_is_the_steady_bank(record):
    steady = FilterBank(FILTERS).run(record).innovations
    start = np.array([f.prior_covariance for f in FILTERS])
    varying = FilterBank(FILTERS, time_varying=True, initial_covariance=start).run(record).innovations
    np.testing.assert_allclose(varying, steady, rtol=1e-9, atol=1e-12)


def test_time_varying_bank_approaches_the_steady_bank(record):
    # the gains converge within a second; the estimates then approach the steady filter's at its closed-loop
    # rates (the slowest, the track state's, is slow), so the innovations agree to a fraction of their size
    steady = FilterBank(FILTERS).run(record).innovations
    varying = FilterBank(FILTERS, time_varying=True).run(record).innovations
    scale = np.sqrt(np.mean(steady**2, axis=0))
    early = (np.abs(varying[:50] - steady[:50]) / scale).max()
    late = (np.abs(varying[-500:] - steady[-500:]) / scale).max()
    assert late < 0.02 and late < 0.05 * early


# --- statistics of a matched filter -------------------------------------------------------------------------
def test_matched_filter_innovations_are_white_with_the_predicted_covariance():
    f = FILTERS[1]
    rng = np.random.default_rng(7)
    n = 60_000
    process = rng.multivariate_normal(np.zeros(N_STATES), f.process_covariance, size=n, method="eigh")
    noise = rng.multivariate_normal(np.zeros(2), f.measurement_covariance, size=n)
    state = np.zeros(N_STATES)
    measurements = np.empty((n, 2))
    for k in range(n):
        measurements[k] = f.model.C @ state + noise[k]
        state = f.transition @ state + process[k]
    innovations = FilterBank([f]).run(measurements).innovations[5000:, 0, 0]
    predicted = f.model.C @ f.prior_covariance @ f.model.C.T + f.measurement_covariance
    np.testing.assert_allclose(np.cov(innovations.T), predicted, rtol=0.05, atol=0.05 * np.sqrt(
        np.outer(np.diag(predicted), np.diag(predicted))).max())
    for sensor in range(2):
        series = innovations[:, sensor]
        lag1 = np.corrcoef(series[:-1], series[1:])[0, 1]
        assert abs(lag1) < 4.0 / np.sqrt(len(series))


# --- batch, stream, reproducibility -------------------------------------------------------------------------
def test_stream_of_single_samples_equals_one_batch_call(record):
    batch = FilterBank(FILTERS, window=0.2).run(record[:1500])
    stream = FilterBank(FILTERS, window=0.2)
    residuals = np.concatenate([stream.step(sample).residuals for sample in record[:1500]])
    np.testing.assert_array_equal(residuals, batch.residuals)


@pytest.mark.parametrize("time_varying", [False, True])
def test_chunked_calls_equal_one_call(record, time_varying):
    whole = FilterBank(FILTERS, time_varying=time_varying).run(record)
    chunked = FilterBank(FILTERS, time_varying=time_varying)
    cuts = [0, 1, 7, 300, 301, 1999, len(record)]
    parts = [chunked.run(record[a:b]) for a, b in zip(cuts[:-1], cuts[1:])]
    for name in ("innovations", "ratios", "residuals"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, name) for p in parts]), getattr(whole, name))


def test_reset_restarts_the_bank(record):
    bank = FilterBank(FILTERS)
    first = bank.run(record).residuals
    bank.reset()
    np.testing.assert_array_equal(bank.run(record).residuals, first)


def test_batch_of_wheelsets_equals_single_banks(record):
    rng = np.random.default_rng(1)
    streams = np.stack([record, record[::-1], record * 0.5 + 1e-3 * rng.standard_normal(record.shape)], axis=1)
    together = FilterBank(FILTERS, batch_size=3).run(streams)
    for b in range(3):
        alone = FilterBank(FILTERS).run(streams[:, b])
        np.testing.assert_array_equal(together.residuals[:, b], alone.residuals[:, 0])
        np.testing.assert_array_equal(together.innovations[:, b], alone.innovations[:, 0])


def test_each_wheelset_can_have_its_own_designs(record):
    slow = design_bank(setup=BankSetup(speed=12.0))
    together = FilterBank([FILTERS, slow], batch_size=2).run(np.stack([record, record], axis=1))
    alone = FilterBank(slow).run(record)
    np.testing.assert_array_equal(together.residuals[:, 1], alone.residuals[:, 0])
    assert not np.array_equal(together.residuals[:, 0], together.residuals[:, 1])


@pytest.mark.parametrize("band_limit", [None, 20.0])
def test_bank_residuals_equal_the_offline_definition(record, band_limit):
    bank = FilterBank(FILTERS, window=0.5, band_limit=band_limit)
    output = bank.run(record)
    expected = moving_rms_ratio(output.innovations[:, 0], record, bank.window_samples, band_limit)
    np.testing.assert_allclose(output.ratios[:, 0], expected, rtol=1e-9, atol=1e-12)
    combined = np.sqrt(0.5 * (expected**2).sum(axis=-1))
    np.testing.assert_allclose(output.residuals[:, 0], combined, rtol=1e-9, atol=1e-12)


# --- bad input ----------------------------------------------------------------------------------------------
def test_dropped_sample_is_flagged_and_predicted_through(record):
    corrupted = record.copy()
    corrupted[1000, 0] = np.nan
    corrupted[1500, 1] = np.inf
    output = FilterBank(FILTERS).run(corrupted, keep_states=True)
    assert np.flatnonzero(output.dropped[:, 0]).tolist() == [1000, 1500]
    assert np.all(np.isnan(output.innovations[[1000, 1500], 0]))
    assert np.all(np.isfinite(output.residuals))
    # residual windows ignore the sample: the ratios do not move across it
    np.testing.assert_array_equal(output.ratios[1000], output.ratios[999])
    # the estimate is only predicted: the posterior at the dropped sample is Phi times the previous posterior
    for index, f in enumerate(FILTERS):
        np.testing.assert_allclose(output.states[1000, 0, index], f.transition @ output.states[999, 0, index],
                                   rtol=1e-9, atol=1e-15)


def test_dropped_samples_in_time_varying_form_are_skipped(record):
    corrupted = record.copy()
    corrupted[3] = np.nan
    output = FilterBank(FILTERS, time_varying=True).run(corrupted)
    assert output.dropped[3, 0] and np.all(np.isfinite(output.residuals))


def test_refusing_mode_raises_and_changes_nothing(record):
    bank = FilterBank(FILTERS, on_invalid="raise")
    bank.run(record[:100])
    corrupted = record[100:200].copy()
    corrupted[42, 1] = np.nan
    with pytest.raises(InvalidSampleError, match="sample 42"):
        bank.run(corrupted)
    fresh = FilterBank(FILTERS, on_invalid="raise")
    fresh.run(record[:100])
    np.testing.assert_array_equal(bank.run(record[100:200]).residuals, fresh.run(record[100:200]).residuals)


@pytest.mark.parametrize("shape", [(10, 3), (10, 2, 2), (10,), (10, 1, 2, 1)])
def test_wrong_measurement_shape_is_refused(shape):
    with pytest.raises(InputShapeError, match="shape"):
        FilterBank(FILTERS).run(np.zeros(shape))


@pytest.mark.parametrize("options", [{"batch_size": 0}, {"on_invalid": "ignore"}, {"window": 0.0},
                                     {"band_limit": 600.0}, {"initial_covariance": np.eye(3)}])
def test_impossible_bank_options_are_refused(options):
    with pytest.raises(ParameterError):
        FilterBank(FILTERS, **options)


def test_filters_with_different_sample_times_are_refused():
    other = design_filter(paper_designs()[0], BankSetup(sample_time=5e-4))
    with pytest.raises(ParameterError, match="sample time"):
        FilterBank([FILTERS[0], other])


def test_residuals_keep_their_definition_across_the_switch_to_the_steady_loop(record):
    # started at the steady covariance, the time-varying bank converges after one sample and hands its
    # windows to the steady loop: the ratios must not notice
    start = np.array([f.prior_covariance for f in FILTERS])
    bank = FilterBank(FILTERS, window=0.5, time_varying=True, initial_covariance=start)
    output = bank.run(record)
    assert bank.converged.all()
    expected = moving_rms_ratio(output.innovations[:, 0], record, bank.window_samples, bank.band_limit)
    np.testing.assert_allclose(output.ratios[:, 0], expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("time_varying", [False, True])
def test_residuals_with_a_dropped_sample_are_those_of_the_accepted_samples(record, time_varying):
    corrupted = record.copy()
    corrupted[300, 0] = np.nan
    bank = FilterBank(FILTERS, window=0.2, time_varying=time_varying)
    output = bank.run(corrupted)
    assert bank.converged.all() != time_varying  # the time-varying bank never leaves its covariance loop here
    assert np.all(np.isnan(output.innovations[300, 0]))
    kept = ~output.dropped[:, 0]
    expected = moving_rms_ratio(output.innovations[kept, 0], corrupted[kept], bank.window_samples, bank.band_limit)
    np.testing.assert_allclose(output.ratios[kept, 0], expected, rtol=1e-9, atol=1e-12)


def test_running_sums_recover_exactly_after_a_huge_sample():
    # a huge square leaves rounding debris in a running sum; the exact refresh once a window removes it
    rng = np.random.default_rng(2)
    measurements = 1e-3 * rng.standard_normal((3000, 2))
    measurements[10] = 1e6
    bank = FilterBank(FILTERS, window=0.2, band_limit=None)
    output = bank.run(measurements)
    width = bank.window_samples

    def exact(values):  # sum of the last `width` squares, summed afresh at every sample
        squares = values**2
        return np.array([squares[max(0, k - width + 1):k + 1].sum(axis=0) for k in range(len(values))])

    expected = np.sqrt(exact(output.innovations[:, 0]) / exact(measurements)[:, None, :])
    late = slice(5 * width, None)
    np.testing.assert_allclose(output.ratios[late, 0], expected[late], rtol=1e-6)


def test_convergence_is_judged_relative_to_each_gain_row():
    # the first gain of a bank started 1 % off the steady covariance, judged as documented: row by row,
    # relative to the steady gain's row
    f = FILTERS[1]
    start = 1.01 * f.prior_covariance
    C, R = f.model.C, f.measurement_covariance
    gain = start @ C.T @ np.linalg.inv(C @ start @ C.T + R)
    change = np.abs(gain - f.discrete_gain).max(axis=1)
    relative = (change / np.abs(f.discrete_gain).max(axis=1)).max()
    for tolerance, expected in ((0.5 * relative, False), (2.0 * relative, True)):
        bank = FilterBank([f], time_varying=True, initial_covariance=start, convergence_tolerance=tolerance)
        bank.run(np.zeros((1, 2)))
        assert bank.converged[0, 0] == expected


# --- properties over random chunkings and corruptions -------------------------------------------------------
@settings(max_examples=25, deadline=None)
@given(cuts=st.lists(st.integers(min_value=0, max_value=600), max_size=6))
def test_any_chunking_equals_one_call(cuts):
    whole = FilterBank(FILTERS, window=0.05).run(SHORT_RECORD)
    bank = FilterBank(FILTERS, window=0.05)
    bounds = [0, *sorted(cuts), len(SHORT_RECORD)]
    parts = [bank.run(SHORT_RECORD[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]
    np.testing.assert_array_equal(np.concatenate([p.residuals for p in parts]), whole.residuals)


@settings(max_examples=25, deadline=None)
@given(bad=st.lists(st.tuples(st.integers(min_value=0, max_value=599), st.integers(min_value=0, max_value=1),
                              st.sampled_from([np.nan, np.inf, -np.inf])), max_size=20))
def test_any_corruption_is_flagged_exactly_and_never_reaches_the_residuals(bad):
    data = SHORT_RECORD.copy()
    for index, sensor, value in bad:
        data[index, sensor] = value
    output = FilterBank(FILTERS, window=0.05).run(data)
    expected = sorted({index for index, _, _ in bad})
    assert np.flatnonzero(output.dropped[:, 0]).tolist() == expected
    assert np.all(np.isfinite(output.residuals)) and np.all(np.isfinite(output.ratios))
    assert np.all(np.isnan(output.innovations[expected, 0]))


def test_reset_of_one_wheelset_leaves_the_others_running(record):
    z = np.stack([record, record[::-1]], axis=1)
    bank = FilterBank(FILTERS, batch_size=2)
    bank.run(z[:1234])  # not a whole window, so the ring position matters
    bank.reset(which=1)
    out = bank.run(z[1234:]).residuals
    alone = FilterBank(FILTERS)
    alone.run(z[:1234, 0])
    fresh = FilterBank(FILTERS)
    np.testing.assert_array_equal(out[:, 0], alone.run(z[1234:, 0]).residuals[:, 0])
    np.testing.assert_array_equal(out[:, 1], fresh.run(z[1234:, 1]).residuals[:, 0])


def test_set_filters_changes_one_wheelset_and_keeps_its_estimates(record):
    other = design_bank(paper_designs(), BankSetup(speed=25.0))
    z = np.stack([record, record], axis=1)
    bank = FilterBank(FILTERS, batch_size=2)
    bank.run(z[:1000])
    bank.set_filters(1, other)
    out = bank.run(z[1000:]).residuals
    reference = FilterBank(FILTERS)
    reference.run(z[:1000, 0])
    np.testing.assert_array_equal(out[:, 0], reference.run(z[1000:, 0]).residuals[:, 0])
    switched = FilterBank(FILTERS)
    switched.run(z[:1000, 0])
    switched.set_filters(0, other)
    np.testing.assert_array_equal(out[:, 1], switched.run(z[1000:, 0]).residuals[:, 0])
    assert not np.array_equal(out[:, 0], out[:, 1])


def test_transplant_continues_another_banks_run(record):
    source = FilterBank(FILTERS)
    source.run(record[:1000])
    target = FilterBank(FILTERS, batch_size=3)
    target.transplant(2, source)
    continued = target.run(np.repeat(record[1000:, None], 3, axis=1)).residuals[:, 2]
    np.testing.assert_array_equal(continued, source.run(record[1000:]).residuals[:, 0])


@pytest.mark.parametrize("call", [lambda bank: bank.reset(which=5), lambda bank: bank.set_filters(-1, FILTERS),
                                  lambda bank: bank.set_filters(0, FILTERS[:3])])
def test_bad_wheelset_edits_are_refused(call):
    with pytest.raises(ParameterError):
        call(FilterBank(FILTERS, batch_size=2))


def test_set_filters_is_refused_in_the_time_varying_form():
    with pytest.raises(ParameterError, match="steady"):
        FilterBank(FILTERS, time_varying=True).set_filters(0, FILTERS)


@pytest.mark.parametrize("options", [{"window": 0.5}, {"band_limit": None}])
def test_transplant_from_an_incompatible_bank_is_refused(options):
    with pytest.raises(ParameterError, match="same filter count"):
        FilterBank(FILTERS).transplant(0, FilterBank(FILTERS, **options))
