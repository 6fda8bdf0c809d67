"""Recorded sensor data: a CSV file read into a validated :class:`Recording`, in SI units on a regular time grid.

Columns. One header row names the columns (case and spacing are free, ``#`` lines are comments, the delimiter
is a comma, or a semicolon or tab when the header holds no comma). The estimate needs **time**, **yaw rate**
and **lateral acceleration**; it also reads **speed**, **traction torque** and the **wheel speeds** when
present (:data:`QUANTITIES` lists the names each may go by). A ``measured_`` prefix is ignored and ``true_``
columns (a simulation's ground truth) are never read, so the CSV that ``python -m wheelrail_env simulate``
writes is readable as is.

Units. A column's unit is stated in its header, in brackets (``yaw_rate [deg/s]``, ``speed (km/h)``) or as a
suffix (``measured_yaw_rate_rad/s``, ``time_s``, ``torque_Nm``: the simulate writer's style), or given by the
caller (``units={"yaw_rate": "deg/s"}``, which wins over the header); a column with neither is taken to be
in SI units and a note says so. :data:`UNITS` is the table (time s, ms; angular rate rad/s, deg/s;
acceleration m/s^2, g = 9.80665 m/s^2; speed m/s, km/h; torque N m, kN m; wheel speed rad/s, rpm); any other
unit is refused with the list of the known ones.

Timestamps. Time must increase strictly: a time that goes back or repeats is refused with its line number.
The sample interval is the median of the time steps and must lie in (0, 0.1] s (and, against unit mistakes,
be at least 1 µs). If every step is within :data:`JITTER_TOLERANCE` (1 %) of it the timestamps count as
regular and the samples are kept as read. Otherwise the recording is resampled onto the regular grid
t_0 + k dt at the median interval dt, each channel by linear interpolation between the two samples around a
grid time; a grid time that falls strictly inside a step longer than :data:`GAP_INTERVALS` (3) intervals is
a **gap**: every channel is NaN there and the sample is flagged, rather than invented. Resampling may not
grow a file more than tenfold (a gap of hours would fill memory with NaN): split such a file at its gaps.

Missing values. An empty cell, ``nan`` or an infinite value in a data channel is kept as NaN: the filter
bank and the IMM predict through such a sample and flag it (on_invalid="skip"). A time cell must hold a
finite number. Any other non-numeric cell is refused with its line and column.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, Mapping

import numpy as np

from ..errors import MissingColumnError, RecordingError, TimestampError, UnknownUnitError
from ..physics.params import STANDARD_GRAVITY

#: Steps within this fraction of the median interval count as regular timestamps (no resampling).
JITTER_TOLERANCE = 0.01
#: A step longer than this many median intervals is a gap: grid samples inside it are NaN, not interpolated.
GAP_INTERVALS = 3.0
#: Longest sample interval accepted, s (the filters are designed at the recording's interval).
MAX_SAMPLE_TIME = 0.1
#: Shortest, s: no inertial sensor samples above 1 MHz; below it the timestamps are a unit mistake or rounding.
MIN_SAMPLE_TIME = 1e-6
#: Resampling may not make the recording longer than this many times its rows (plus MIN_GRID_ALLOWANCE): a
#: file with a gap of hours would otherwise fill memory with NaN.
MAX_GRID_GROWTH = 10
MIN_GRID_ALLOWANCE = 100_000


@dataclass(frozen=True)
class Unit:
    """A unit of measurement: its usual spelling and the factor that takes a value in it to SI."""

    name: str
    factor: float


#: Known units by dimension; each is matched case-insensitively, ignoring spaces, '^', '.', '*' and '·'.
UNITS: dict[str, tuple[tuple[Unit, tuple[str, ...]], ...]] = {
    "time": ((Unit("s", 1.0), ("s", "sec")), (Unit("ms", 1e-3), ("ms",))),
    "angular rate": ((Unit("rad/s", 1.0), ("rad/s",)), (Unit("deg/s", math.pi / 180.0), ("deg/s", "°/s"))),
    "acceleration": ((Unit("m/s^2", 1.0), ("m/s2", "m/s²")), (Unit("g", STANDARD_GRAVITY), ("g",))),
    "speed": ((Unit("m/s", 1.0), ("m/s",)), (Unit("km/h", 1.0 / 3.6), ("km/h", "kmh", "kph"))),
    "torque": ((Unit("N m", 1.0), ("nm",)), (Unit("kN m", 1e3), ("knm",))),
    "wheel speed": ((Unit("rad/s", 1.0), ("rad/s",)), (Unit("rpm", 2.0 * math.pi / 60.0), ("rpm", "r/min"))),
}


@dataclass(frozen=True)
class Quantity:
    """A channel the estimate reads: its field name in :class:`Recording`, the names a header may give it,
    its dimension (a key of :data:`UNITS`) and whether a recording must have it."""

    name: str
    description: str
    dimension: str
    required: bool
    aliases: tuple[str, ...]


QUANTITIES = (
    Quantity("time", "time", "time", True, ("time", "t", "timestamp")),
    Quantity("yaw_rate", "yaw rate", "angular rate", True, ("yaw_rate", "yawrate", "gyro_z", "psi_dot")),
    Quantity("lateral_accel", "lateral acceleration", "acceleration", True,
             ("lateral_accel", "lateral_acceleration", "lat_accel", "accel_y", "ay")),
    Quantity("speed", "speed", "speed", False, ("speed", "forward_speed", "velocity", "v")),
    Quantity("traction_torque", "traction torque", "torque", False, ("traction_torque", "torque")),
    Quantity("omega_left", "left wheel speed", "wheel speed", False,
             ("omega_left", "wheel_speed_left", "left_wheel_speed")),
    Quantity("omega_right", "right wheel speed", "wheel speed", False,
             ("omega_right", "wheel_speed_right", "right_wheel_speed")),
)
_BY_NAME = {q.name: q for q in QUANTITIES}
_OPTIONAL = tuple(q.name for q in QUANTITIES if not q.required)
_BRACKETED = re.compile(r"^(?P<name>.*?)\s*[\[(](?P<unit>[^\[\]()]*)[\])]\s*$")


def known_units(dimension: str) -> str:
    """The known units of a dimension, comma-separated (for error messages)."""
    return ", ".join(unit.name for unit, _ in UNITS[dimension])


def _unit_key(text: str) -> str:
    return re.sub(r"[\s^.*·_]", "", text.strip().lower())


def find_unit(dimension: str, text: str) -> Unit | None:
    """The unit of ``dimension`` spelt ``text``, or None if it is not in the table."""
    key = _unit_key(text)
    for unit, spellings in UNITS[dimension]:
        if key in spellings or key == _unit_key(unit.name):
            return unit
    return None


@dataclass(frozen=True)
class ColumnMatch:
    """A header cell recognised as a quantity: its position, its text and the unit it states (or None)."""

    quantity: str
    index: int
    header: str
    unit_text: str | None
    suffix_unknown: bool = False


def _normalised(name: str) -> str:
    return re.sub(r"[\s\-]+", "_", name.strip().lower())


def match_header(index: int, header: str) -> ColumnMatch | None:
    """Recognise one header cell (see the module docstring), or None for a column the estimate does not read.

    A name followed by ``_`` and a known unit (``yaw_rate_deg/s``) matches; a name followed by something else
    (``speed_ref``) is returned with ``suffix_unknown`` set, so that a missing column can be explained.
    """
    bracketed = _BRACKETED.match(header)
    name, unit_text = (bracketed["name"], bracketed["unit"]) if bracketed else (header, None)
    name = _normalised(name)
    if name.startswith("true_"):
        return None
    name = name.removeprefix("measured_")
    candidates = [(quantity, alias) for quantity in QUANTITIES for alias in quantity.aliases]
    for quantity, alias in candidates:
        if name == alias:
            return ColumnMatch(quantity.name, index, header, unit_text)
    if unit_text is not None:
        return None
    prefixed = [(quantity, alias) for quantity, alias in candidates if name.startswith(alias + "_")]
    for quantity, alias in prefixed:
        suffix = name[len(alias) + 1:]
        if find_unit(quantity.dimension, suffix) is not None:
            return ColumnMatch(quantity.name, index, header, suffix)
    if not prefixed:
        return None
    quantity, alias = prefixed[0]
    return ColumnMatch(quantity.name, index, header, name[len(alias) + 1:], suffix_unknown=True)


def match_columns(header: list[str], source: str, notes: list[str] | None = None) -> dict[str, ColumnMatch]:
    """The columns of each quantity found in ``header``; MissingColumnError for a required one that is not
    there (UnknownUnitError if a column looks like it but for an unknown unit suffix), RecordingError for one
    named twice. Near misses of optional quantities are noted in ``notes`` and not read."""
    found: dict[str, ColumnMatch] = {}
    near: dict[str, ColumnMatch] = {}
    for index, cell in enumerate(header):
        match = match_header(index, cell)
        if match is None:
            continue
        if match.suffix_unknown:
            near.setdefault(match.quantity, match)
            continue
        if match.quantity in found:
            raise RecordingError(f"{source}: columns {found[match.quantity].header!r} and {cell!r} both give the "
                                 f"{_BY_NAME[match.quantity].description}; keep one")
        found[match.quantity] = match
    for quantity in QUANTITIES:
        if quantity.name in found:
            continue
        miss = near.get(quantity.name)
        if quantity.required and miss is not None:
            raise UnknownUnitError(f"{source}: column {miss.header!r} looks like the {quantity.description} but "
                                   f"{miss.unit_text!r} is not a known unit; known units: "
                                   f"{known_units(quantity.dimension)} (or name the unit in brackets, e.g. "
                                   f"'{quantity.aliases[0]} [{UNITS[quantity.dimension][0][0].name}]')")
        if quantity.required:
            listed = ", ".join(repr(c) for c in header) or "none"
            raise MissingColumnError(f"{source}: no {quantity.description} column (a header such as "
                                     f"'{quantity.aliases[0]} [{UNITS[quantity.dimension][0][0].name}]'); "
                                     f"columns found: {listed}")
        if miss is not None and notes is not None:
            notes.append(f"column {miss.header!r} not read: {miss.unit_text!r} is not a known unit of "
                         f"{quantity.description} ({known_units(quantity.dimension)})")
    return found


def resolve_unit(match: ColumnMatch, override: str | None, source: str, notes: list[str]) -> Unit:
    """The unit of a matched column: the caller's ``override``, else the header's, else SI (with a note)."""
    quantity = _BY_NAME[match.quantity]
    text = override if override is not None else match.unit_text
    if text is None or not text.strip():
        si_unit = UNITS[quantity.dimension][0][0]
        notes.append(f"column {match.header!r} states no unit: {quantity.description} taken in {si_unit.name}")
        return si_unit
    unit = find_unit(quantity.dimension, text)
    if unit is None:
        where = "given for" if override is not None else "of column"
        raise UnknownUnitError(f"{source}: unknown unit {text!r} {where} {match.header!r} "
                               f"({quantity.description}); known units: {known_units(quantity.dimension)}")
    if override is not None and match.unit_text and find_unit(quantity.dimension, match.unit_text) != unit:
        notes.append(f"column {match.header!r}: unit {override!r} given by option, not the header's "
                     f"{match.unit_text!r}")
    return unit


def check_unit_options(units: Mapping[str, str] | None) -> dict[str, str]:
    """The caller's unit options as {quantity: unit text}; RecordingError for an unknown quantity name."""
    units = dict(units or {})
    for name, text in units.items():
        if name not in _BY_NAME:
            raise RecordingError(f"units given for unknown quantity {name!r}; quantities: "
                                 f"{', '.join(q.name for q in QUANTITIES)}")
        if not isinstance(text, str):
            raise RecordingError(f"the unit of {name} must be text, got {text!r}")
        if find_unit(_BY_NAME[name].dimension, text) is None:
            raise UnknownUnitError(f"unknown unit {text!r} given for {name} ({_BY_NAME[name].description}); "
                                   f"known units: {known_units(_BY_NAME[name].dimension)}")
    return units


# ---------------------------------------------------------------------------------------------------------
# The recording
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Recording:
    """One recording in SI units on a regular grid (see the module docstring for how a file becomes one).

    ``time`` (s), ``yaw_rate`` (rad/s), ``lateral_accel`` (m/s^2): float64 arrays of n >= 2 samples, NaN where a
    sample is missing; ``speed`` (m/s), ``traction_torque`` (N m), ``omega_left`` and ``omega_right`` (rad/s):
    the same, or None when the file has no such column. ``sample_time``: the interval (s); ``resampled``:
    whether the timestamps were irregular and the samples interpolated onto the grid; ``gap`` (n,) bool: the
    samples inside a gap of the original timestamps (all channels NaN); ``jitter``: the largest step's
    deviation from the median interval as a fraction of it; ``source``: where it came from; ``columns``:
    (quantity, header, unit) of each column read; ``notes``: what was assumed or done while reading.
    """

    time: np.ndarray
    yaw_rate: np.ndarray
    lateral_accel: np.ndarray
    sample_time: float
    speed: np.ndarray | None = None
    traction_torque: np.ndarray | None = None
    omega_left: np.ndarray | None = None
    omega_right: np.ndarray | None = None
    resampled: bool = False
    gap: np.ndarray | None = None
    jitter: float = 0.0
    source: str = "<memory>"
    columns: tuple[tuple[str, str, str], ...] = ()
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        time = np.asarray(self.time, dtype=np.float64)
        if time.ndim != 1 or time.size < 2:
            raise RecordingError(f"{self.source}: a recording needs at least two samples, got {time.size}")
        if not np.all(np.isfinite(time)) or not np.all(np.diff(time) > 0.0):
            raise TimestampError(f"{self.source}: time must be finite and strictly increasing")
        if not (math.isfinite(self.sample_time) and MIN_SAMPLE_TIME <= self.sample_time <= MAX_SAMPLE_TIME):
            raise TimestampError(f"{self.source}: sample interval {self.sample_time!r} s is outside (0, "
                                 f"{MAX_SAMPLE_TIME}] s")
        object.__setattr__(self, "time", time)
        for name in ("yaw_rate", "lateral_accel", *_OPTIONAL):
            values = getattr(self, name)
            if values is None:
                continue
            values = np.asarray(values, dtype=np.float64)
            if values.shape != time.shape:
                raise RecordingError(f"{self.source}: {name} has shape {values.shape}, time {time.shape}")
            object.__setattr__(self, name, np.where(np.isfinite(values), values, np.nan))
        gap = np.zeros(time.shape, dtype=bool) if self.gap is None else np.asarray(self.gap, dtype=bool)
        if gap.shape != time.shape:
            raise RecordingError(f"{self.source}: gap has shape {gap.shape}, time {time.shape}")
        object.__setattr__(self, "gap", gap)
        object.__setattr__(self, "sample_time", float(self.sample_time))

    def __len__(self) -> int:
        return int(self.time.size)

    @property
    def duration(self) -> float:
        """Time from the first sample to the last, s."""
        return float(self.time[-1] - self.time[0])

    @property
    def inertial(self) -> np.ndarray:
        """(n, 2) yaw rate (rad/s) and lateral acceleration (m/s^2), the filters' measurements."""
        return np.stack([self.yaw_rate, self.lateral_accel], axis=-1)


# ---------------------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------------------
def read_recording(path: str | Path, units: Mapping[str, str] | None = None) -> Recording:
    """Read the CSV file at ``path`` (see the module docstring); ``units`` overrides the header's units,
    e.g. ``{"yaw_rate": "deg/s"}``. Raises RecordingError (or a subclass) for anything it cannot use."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            return parse_recording(handle, units, source=str(path))
    except UnicodeDecodeError as error:
        raise RecordingError(f"{path}: not a text CSV file ({error.reason} at byte {error.start})") from None
    except OSError as error:
        raise RecordingError(f"{path}: cannot be read ({error.strerror or error})") from None


def parse_recording(lines: Iterable[str] | str, units: Mapping[str, str] | None = None,
                    source: str = "<text>") -> Recording:
    """A :class:`Recording` from CSV text (a string, or an iterable of lines such as an open file)."""
    options = check_unit_options(units)
    if isinstance(lines, str):
        lines = io.StringIO(lines, newline="")
    rows = _data_rows(lines, source)
    header, header_line = next(rows, (None, 0))
    if header is None:
        raise RecordingError(f"{source}: the file is empty (no header row)")
    notes: list[str] = []
    columns = match_columns(header, source, notes)
    factors = {name: resolve_unit(match, options.get(name), source, notes).factor for name, match in columns.items()}
    notes.extend(f"unit given for {name}, but the file has no {_BY_NAME[name].description} column"
                 for name in options if name not in columns)
    names = list(columns)
    indices = [columns[name].index for name in names]
    values, line_numbers = _read_cells(rows, header, indices, names, source)
    if len(line_numbers) < 2:
        raise RecordingError(f"{source}: {len(line_numbers)} data row(s) after the header on line {header_line}; "
                             "a recording needs at least two samples")
    with np.errstate(over="ignore"):  # a huge value in a large unit overflows to inf, then counts as missing
        channels = {name: values[:, i] * factors[name] for i, name in enumerate(names)}
    time = channels.pop("time")
    described = tuple((name, columns[name].header, _unit_name(name, columns[name], options)) for name in names)
    return _on_grid(time, channels, line_numbers, source, described, notes)


def _unit_name(name: str, match: ColumnMatch, options: Mapping[str, str]) -> str:
    text = options.get(name, match.unit_text)
    unit = find_unit(_BY_NAME[name].dimension, text) if text else None
    return (unit or UNITS[_BY_NAME[name].dimension][0][0]).name


def _data_rows(lines: Iterable[str], source: str) -> Iterator[tuple[list[str], int]]:
    """Yield (cells, line number) of every row that is not blank or a '#' comment, the header first."""
    lines = iter(lines)
    delimiter = None
    pending: list[str] = []
    for line in lines:  # the header decides the delimiter
        if line.strip() and not line.lstrip().startswith("#"):
            delimiter = "," if "," in line else ";" if ";" in line else "\t" if "\t" in line else ","
            pending.append(line)
            break
        pending.append("")  # keep the line count
    if delimiter is None:
        return

    def chained() -> Iterator[str]:
        yield from pending
        yield from lines

    reader = csv.reader(chained(), delimiter=delimiter)
    try:
        for cells in reader:
            if not cells or not any(c.strip() for c in cells) or cells[0].lstrip().startswith("#"):
                continue
            yield cells, reader.line_num
    except csv.Error as error:
        raise RecordingError(f"{source}, line {reader.line_num}: malformed CSV ({error})") from None


def _read_cells(rows: Iterable[tuple[list[str], int]], header: list[str], indices: list[int], names: list[str],
                source: str) -> tuple[np.ndarray, list[int]]:
    """The float value of each needed cell of every data row, (rows, columns), NaN for empty or non-finite
    cells; RecordingError for a row of the wrong width or a cell that is not a number."""
    values: list[list[float]] = []
    line_numbers: list[int] = []
    width = len(header)
    for cells, line in rows:
        if len(cells) != width:
            raise RecordingError(f"{source}, line {line}: {len(cells)} cells where the header has {width}")
        row = []
        for index, name in zip(indices, names):
            text = cells[index].strip()
            try:
                value = float(text) if text else math.nan
            except ValueError:
                raise RecordingError(f"{source}, line {line}: column {header[index]!r} holds {cells[index]!r}, "
                                     "not a number") from None
            if name == "time" and not math.isfinite(value):
                raise TimestampError(f"{source}, line {line}: column {header[index]!r} holds {cells[index]!r}; "
                                     "every sample needs a finite time")
            row.append(value if math.isfinite(value) else math.nan)
        values.append(row)
        line_numbers.append(line)
    return np.array(values, dtype=np.float64).reshape(len(values), len(names)), line_numbers


# ---------------------------------------------------------------------------------------------------------
# Timestamps
# ---------------------------------------------------------------------------------------------------------
def check_monotonic(time: np.ndarray, line_numbers: list[int], source: str) -> np.ndarray:
    """The time steps (s); TimestampError naming the line of the first time that goes back or repeats."""
    with np.errstate(over="ignore", invalid="ignore"):
        steps = np.diff(time)
    bad = np.flatnonzero(~(steps > 0.0))
    if bad.size:
        k = int(bad[0]) + 1
        what = "repeats" if time[k] == time[k - 1] else "goes back"
        raise TimestampError(f"{source}, line {line_numbers[k]}: time {what} ({time[k]:.9g} s after "
                             f"{time[k - 1]:.9g} s on line {line_numbers[k - 1]}); timestamps must increase")
    if not np.all(np.isfinite(steps)):
        raise TimestampError(f"{source}: time values too large to subtract")
    return steps


def sample_interval(steps: np.ndarray, source: str) -> tuple[float, float]:
    """(median interval in s, jitter: the largest |step - median| / median); TimestampError unless the
    interval lies in (0, MAX_SAMPLE_TIME]."""
    interval = float(f"{float(np.median(steps)):.12g}")  # 12 digits: 0.001, not 0.0010000000000000009
    if not (MIN_SAMPLE_TIME <= interval <= MAX_SAMPLE_TIME):
        raise TimestampError(f"{source}: sample interval {interval:g} s is outside (0, {MAX_SAMPLE_TIME:g}] s "
                             f"(the filters are designed at the recording's interval; at least "
                             f"{MIN_SAMPLE_TIME:g} s)")
    return interval, float(np.max(np.abs(steps - interval)) / interval)


def resample(time: np.ndarray, values: np.ndarray, interval: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(grid, values on it, gap mask): ``values`` (n, k) at ``time`` (n,) interpolated linearly onto
    t_0 + j ``interval``; grid times strictly inside a step longer than GAP_INTERVALS intervals are NaN and
    flagged. A value next to a NaN is NaN between the two samples, exact at its own time."""
    count = int(math.floor((time[-1] - time[0]) / interval * (1.0 + 1e-12))) + 1
    grid = time[0] + interval * np.arange(count)
    right = np.clip(np.searchsorted(time, grid, side="right"), 1, time.size - 1)
    left = right - 1
    span = time[right] - time[left]
    weight = np.clip((grid - time[left]) / span, 0.0, 1.0)[:, None]
    below, above = values[left], values[right]
    with np.errstate(invalid="ignore"):
        mixed = below + weight * (above - below)
    out = np.where(weight == 0.0, below, np.where(weight == 1.0, above, mixed))
    long_step = span > GAP_INTERVALS * interval * (1.0 + 1e-6)  # the tolerance absorbs the timestamps' rounding
    gap = long_step & (weight[:, 0] > 0.0) & (weight[:, 0] < 1.0)
    out[gap] = np.nan
    return grid, out, gap


def _on_grid(time: np.ndarray, channels: dict[str, np.ndarray], line_numbers: list[int], source: str,
             columns: tuple[tuple[str, str, str], ...], notes: list[str]) -> Recording:
    """The Recording of channels read at ``time``: kept as read if regular, else resampled (module docstring)."""
    steps = check_monotonic(time, line_numbers, source)
    interval, jitter = sample_interval(steps, source)
    resampled = jitter > JITTER_TOLERANCE
    gap = None
    if resampled:
        with np.errstate(over="ignore"):
            count = (time[-1] - time[0]) / interval + 1
        if count > MAX_GRID_GROWTH * time.size + MIN_GRID_ALLOWANCE:
            raise TimestampError(f"{source}: resampling at the median interval {interval:g} s would need "
                                 f"{count:.3g} samples for {time.size} rows (longest step {steps.max():g} s); "
                                 "split the recording at its gaps")
        names = list(channels)
        stacked = np.stack([channels[name] for name in names], axis=-1)
        time, stacked, gap = resample(time, stacked, interval)
        channels = {name: stacked[:, i] for i, name in enumerate(names)}
        longest = float(steps.max())
        notes.append(f"irregular timestamps (steps up to {jitter:.1%} off the median {interval:g} s): resampled "
                     f"onto a regular grid by linear interpolation, {int(gap.sum())} sample(s) inside "
                     f"{_gap_count(gap)} gap(s) longer than {GAP_INTERVALS:g} intervals left missing"
                     + (f" (longest step {longest:g} s)" if gap.any() else ""))
    return Recording(time=time, sample_time=interval, resampled=resampled, gap=gap, jitter=jitter, source=source,
                     columns=columns, notes=tuple(notes), **channels)


def _gap_count(gap: np.ndarray) -> int:
    return int(np.count_nonzero(gap[1:] & ~gap[:-1]) + (1 if gap.size and gap[0] else 0))
