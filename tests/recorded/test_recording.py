"""Claims of recording.py: the simulate command's CSV reads as is; units in brackets, suffixes or options are
converted to SI by the unit table; every kind of bad input is refused with a typed error that says where
(missing column, unknown unit, time that goes back or repeats, empty file, non-numeric cell, bad interval);
irregular timestamps are resampled by the documented rule, gaps left missing; empty and NaN cells stay NaN;
and no file, however malformed, raises anything but a RecordingError."""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wheelrail_env.errors import (
    MissingColumnError,
    RecordingError,
    TimestampError,
    UnknownUnitError,
    WheelrailError,
)
from wheelrail_env.recorded.recording import GAP_INTERVALS, Recording, parse_recording, read_recording
from wheelrail_env.tools.simulate import SimulationConfig, simulate


def csv_text(header: str, rows: list[tuple]) -> str:
    return header + "\n" + "\n".join(",".join("" if v is None else str(v) for v in row) for row in rows) + "\n"


def regular(n: int = 20, dt: float = 1e-3) -> str:
    return csv_text("time,yaw_rate,lateral_accel", [(k * dt, 0.001 * k, 0.01 * k) for k in range(n)])


# -- reading what the simulator writes -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    record = simulate(SimulationConfig(condition="C_C", seconds=0.3, seed=2))
    path = tmp_path_factory.mktemp("simulated") / "signals.csv"
    record.write_csv(path)
    return record, path


def test_the_simulate_csv_is_read_as_is(simulated):
    record, path = simulated
    recording = read_recording(path)
    assert len(recording) == 300 and recording.sample_time == 1e-3 and not recording.resampled
    np.testing.assert_array_equal(recording.yaw_rate, record.measured["yaw_rate"][:, 0])  # measured, not true_
    np.testing.assert_array_equal(recording.lateral_accel, record.measured["lateral_accel"][:, 0])
    np.testing.assert_array_equal(recording.speed, record.measured["speed"][:, 0])
    np.testing.assert_array_equal(recording.traction_torque, record.torque)
    np.testing.assert_array_equal(recording.omega_left, record.measured["omega_left"][:, 0])
    assert dict((q, unit) for q, _, unit in recording.columns)["lateral_accel"] == "m/s^2"
    assert recording.notes == ()


# -- units ------------------------------------------------------------------------------------------------------
def test_bracketed_units_are_converted_to_si():
    text = csv_text("Time [ms], Yaw rate [deg/s], lateral acceleration (g), speed [km/h], torque [kN m], "
                    "omega_left [rpm], omega_right (rad/s)",
                    [(0, 1.0, 0.5, 72.0, 2.0, 60.0, 3.0), (1, 2.0, 1.0, 36.0, 1.0, 30.0, 3.0)])
    recording = parse_recording(text)
    np.testing.assert_allclose(recording.time, [0.0, 1e-3])
    np.testing.assert_allclose(recording.yaw_rate, np.radians([1.0, 2.0]))
    np.testing.assert_allclose(recording.lateral_accel, [0.5 * 9.80665, 9.80665])
    np.testing.assert_allclose(recording.speed, [20.0, 10.0])
    np.testing.assert_allclose(recording.traction_torque, [2e3, 1e3])
    np.testing.assert_allclose(recording.omega_left, [2 * math.pi, math.pi])
    np.testing.assert_allclose(recording.omega_right, [3.0, 3.0])


def test_units_given_by_option_win_over_the_header_and_are_noted():
    text = csv_text("time_s,yaw_rate [rad/s],lateral_accel", [(0, 1.0, 1.0), (0.001, 2.0, 1.0)])
    recording = parse_recording(text, units={"yaw_rate": "deg/s", "lateral_accel": "g"})
    np.testing.assert_allclose(recording.yaw_rate, np.radians([1.0, 2.0]))
    np.testing.assert_allclose(recording.lateral_accel, [9.80665, 9.80665])
    assert any("given by option" in note for note in recording.notes)


def test_a_column_without_unit_is_taken_in_si_with_a_note():
    recording = parse_recording(regular())
    assert any("states no unit" in note and "rad/s" in note for note in recording.notes)


def test_unknown_unit_is_refused_with_the_known_ones():
    with pytest.raises(UnknownUnitError, match=r"'furlong/s'.*yaw_rate.*known units: rad/s, deg/s"):
        parse_recording(csv_text("time,yaw_rate [furlong/s],lateral_accel", [(0, 1, 1), (0.001, 1, 1)]))


def test_unknown_unit_suffix_of_a_required_column_is_explained():
    with pytest.raises(UnknownUnitError, match=r"'yaw_rate_dps' looks like the yaw rate.*known units"):
        parse_recording(csv_text("time,yaw_rate_dps,lateral_accel", [(0, 1, 1), (0.001, 1, 1)]))


def test_unknown_unit_in_the_options_is_refused():
    with pytest.raises(UnknownUnitError, match="known units: m/s, km/h"):
        parse_recording(regular(), units={"speed": "mph"})
    with pytest.raises(RecordingError, match="unknown quantity 'pitch'"):
        parse_recording(regular(), units={"pitch": "rad"})


# -- bad input, one case each ---------------------------------------------------------------------------------
def test_missing_column_is_named_with_the_columns_found():
    with pytest.raises(MissingColumnError, match=r"no lateral acceleration column.*columns found: 'time', 'yaw_rate'"):
        parse_recording(csv_text("time,yaw_rate", [(0, 1), (0.001, 1)]))


def test_true_columns_are_not_read():
    with pytest.raises(MissingColumnError, match="yaw rate"):
        parse_recording(csv_text("time_s,true_yaw_rate_rad/s,measured_lateral_accel_m/s2", [(0, 1, 1), (1e-3, 1, 1)]))


def test_time_that_goes_back_is_refused_with_its_line():
    rows = [(0.0, 1, 1), (0.001, 1, 1), (0.0005, 1, 1), (0.002, 1, 1)]
    with pytest.raises(TimestampError, match=r"line 4: time goes back"):
        parse_recording(csv_text("time,yaw_rate,lateral_accel", rows))


def test_repeated_time_is_refused_with_its_line():
    text = "# a comment line\n" + csv_text("time,yaw_rate,lateral_accel", [(0.0, 1, 1), (0.001, 1, 1), (0.001, 2, 2)])
    with pytest.raises(TimestampError, match=r"line 5: time repeats.*line 4"):
        parse_recording(text)


def test_empty_file_and_header_only_are_refused(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(RecordingError, match="empty"):
        read_recording(empty)
    with pytest.raises(RecordingError, match="0 data row"):
        parse_recording("time,yaw_rate,lateral_accel\n")
    with pytest.raises(RecordingError, match="at least two samples"):
        parse_recording(csv_text("time,yaw_rate,lateral_accel", [(0, 1, 1)]))


def test_non_numeric_cell_is_refused_with_line_and_column():
    rows = [(0.0, 1, 1), (0.001, "fast", 1)]
    with pytest.raises(RecordingError, match=r"line 3: column 'yaw_rate' holds 'fast', not a number"):
        parse_recording(csv_text("time,yaw_rate,lateral_accel", rows))


def test_row_of_the_wrong_width_is_refused():
    with pytest.raises(RecordingError, match="line 3: 2 cells where the header has 3"):
        parse_recording("time,yaw_rate,lateral_accel\n0,1,1\n0.001,1\n")


def test_missing_time_is_refused():
    with pytest.raises(TimestampError, match="line 3.*finite time"):
        parse_recording(csv_text("time,yaw_rate,lateral_accel", [(0, 1, 1), (None, 1, 1), (0.002, 1, 1)]))


@pytest.mark.parametrize("interval", [0.2, 1.0])
def test_sample_interval_above_a_tenth_of_a_second_is_refused(interval):
    text = csv_text("time,yaw_rate,lateral_accel", [(k * interval, 1, 1) for k in range(5)])
    with pytest.raises(TimestampError, match=r"outside \[5e-05, 0.1\] s"):
        parse_recording(text)


def test_unreadable_files_are_recording_errors(tmp_path):
    with pytest.raises(RecordingError, match="cannot be read"):
        read_recording(tmp_path / "nothing.csv")
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81garbage\x00\x9c")
    with pytest.raises(RecordingError, match="not a text CSV"):
        read_recording(binary)


def test_two_columns_for_one_quantity_are_refused():
    with pytest.raises(RecordingError, match="both give the yaw rate"):
        parse_recording(csv_text("time,yaw_rate,gyro_z,lateral_accel", [(0, 1, 1, 1), (0.001, 1, 1, 1)]))


# -- timestamps ----------------------------------------------------------------------------------------------
def test_small_jitter_counts_as_regular():
    rng = np.random.default_rng(0)
    time = np.arange(200) * 1e-3 + rng.uniform(-2e-6, 2e-6, 200)  # at most 0.4 % of an interval per step
    recording = parse_recording(csv_text("time,yaw_rate,lateral_accel", [(t, 1, 1) for t in time]))
    assert not recording.resampled and recording.jitter <= 0.01
    np.testing.assert_array_equal(recording.time, time)
    assert recording.sample_time == pytest.approx(1e-3, rel=1e-3)


def test_irregular_timestamps_are_resampled_onto_the_median_interval():
    rng = np.random.default_rng(1)
    time = np.cumsum(rng.uniform(0.8e-3, 1.2e-3, 500))
    rows = [(t, 2.0 * t, 1.0 - 3.0 * t) for t in time]  # linear: interpolation reproduces it
    recording = parse_recording(csv_text("time,yaw_rate,lateral_accel", rows))
    assert recording.resampled and recording.jitter > 0.01 and not recording.gap.any()
    dt = recording.sample_time
    np.testing.assert_allclose(np.diff(recording.time), dt, rtol=1e-9)
    assert recording.time[0] == time[0] and recording.time[-1] <= time[-1]
    np.testing.assert_allclose(recording.yaw_rate, 2.0 * recording.time, rtol=1e-9)
    np.testing.assert_allclose(recording.lateral_accel, 1.0 - 3.0 * recording.time, rtol=1e-9)
    assert any("resampled" in note for note in recording.notes)


def test_gaps_longer_than_a_few_intervals_are_missing_not_invented():
    time = [k * 1e-3 for k in range(10)] + [0.020 + k * 1e-3 for k in range(10)]  # an 11-interval hole
    time[3] = 0.0032  # and some jitter
    rows = [(t, 1.0, 2.0) for t in time]
    recording = parse_recording(csv_text("time,yaw_rate,lateral_accel", rows))
    assert recording.resampled
    inside = (recording.time > 0.009 + 1e-9) & (recording.time < 0.020 - 1e-9)
    assert inside.sum() == 10
    np.testing.assert_array_equal(recording.gap, inside)
    assert np.isnan(recording.yaw_rate[inside]).all() and np.isnan(recording.lateral_accel[inside]).all()
    assert np.isfinite(recording.yaw_rate[~inside]).all()


def test_a_short_hole_is_interpolated():
    time = [k * 1e-3 for k in range(20) if k not in (7, 8)]  # 3 intervals: not more than GAP_INTERVALS
    assert GAP_INTERVALS >= 3
    time[2] += 2e-5
    recording = parse_recording(csv_text("time,yaw_rate,lateral_accel", [(t, t, 1.0) for t in time]))
    assert recording.resampled and not recording.gap.any()
    np.testing.assert_allclose(recording.yaw_rate, recording.time, atol=1e-12)


def test_empty_and_nan_cells_stay_nan():
    rows = [(0.0, 1, 1), (0.001, None, 1), (0.002, "nan", "inf"), (0.003, 1, None)]
    recording = parse_recording(csv_text("time,yaw_rate,lateral_accel", rows))
    np.testing.assert_array_equal(np.isnan(recording.yaw_rate), [False, True, True, False])
    np.testing.assert_array_equal(np.isnan(recording.lateral_accel), [False, False, True, True])


def test_semicolon_delimiter_and_comments_are_read():
    recording = parse_recording("# exported by a logger\ntime;yaw_rate;lateral_accel\n0;1;2\n\n0.001;1;2\n")
    assert len(recording) == 2


def test_a_recording_validates_its_arrays():
    with pytest.raises(TimestampError):
        Recording(time=np.array([0.0, 0.0]), yaw_rate=np.zeros(2), lateral_accel=np.zeros(2), sample_time=1e-3)
    with pytest.raises(RecordingError, match="shape"):
        Recording(time=np.array([0.0, 1e-3]), yaw_rate=np.zeros(3), lateral_accel=np.zeros(2), sample_time=1e-3)


# -- property-based: any file gives a Recording or a RecordingError ---------------------------------------------
def read_or_refuse(text: str) -> None:
    try:
        recording = parse_recording(text)
    except RecordingError:
        return
    assert isinstance(recording, Recording) and len(recording) >= 2
    assert np.all(np.diff(recording.time) > 0.0) and 0.0 < recording.sample_time <= 0.1


CELLS = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr), st.integers(-10**30, 10**30).map(str),
                  st.text(max_size=6), st.sampled_from(["", "nan", "-", "1e400", "0x10", ";", '"', "1,5"]))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(max_size=300))
def test_random_text_gives_a_recording_or_a_recording_error(text):
    read_or_refuse(text)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_corrupted_files_give_a_recording_or_a_recording_error(data):
    n = data.draw(st.integers(2, 30))
    lines = regular(n).splitlines()
    for _ in range(data.draw(st.integers(1, 4))):
        kind = data.draw(st.sampled_from(["cell", "delete", "swap", "duplicate", "insert", "truncate", "header"]))
        k = data.draw(st.integers(0, len(lines) - 1))
        if kind == "cell":
            cells = lines[k].split(",")
            cells[data.draw(st.integers(0, len(cells) - 1))] = data.draw(CELLS)
            lines[k] = ",".join(cells)
        elif kind == "delete" and len(lines) > 1:
            del lines[k]
        elif kind == "swap":
            j = data.draw(st.integers(0, len(lines) - 1))
            lines[k], lines[j] = lines[j], lines[k]
        elif kind == "duplicate":
            lines.insert(k, lines[k])
        elif kind == "insert":
            lines.insert(k, data.draw(st.text(max_size=40)))
        elif kind == "truncate":
            lines[k] = lines[k][: data.draw(st.integers(0, len(lines[k])))]
        else:
            lines[0] = data.draw(st.sampled_from(["time [ms],yaw_rate [deg/s],lateral_accel [g]",
                                                  "t,yaw_rate [x],ay", "time,yaw_rate,lateral_accel,speed",
                                                  "time_s;yaw_rate;ay", "yaw_rate,time,lateral_accel [m/s^2]"]))
    read_or_refuse("\n".join(lines))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=200))
def test_random_bytes_give_a_recording_or_a_recording_error(tmp_path, content):
    path = Path(tmp_path) / "random.csv"
    path.write_bytes(b"time,yaw_rate,lateral_accel\n" + content)
    try:
        read_recording(path)
    except RecordingError:
        pass
    except WheelrailError as error:  # pragma: no cover - would be a wrong error type
        pytest.fail(f"{type(error).__name__}: {error}")
