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

Large files. :func:`read_recording` holds the whole file (about 30 bytes a channel and row while it reads);
:func:`iter_recording` reads it in two passes and yields it as Recording chunks of ``chunk_rows`` samples, in
memory bounded by the chunk whatever the file's length. The first pass validates every cell and keeps
running checks of the timestamps (the first time that goes back or repeats, the shortest and longest steps)
and the exact median step (:class:`StepMedian`: a table of at most :data:`MEDIAN_TABLE` entries; a file
whose steps take more distinct values than that costs one more pass over its time column, rarely two); the
second pass converts, resamples across the chunks' boundaries and yields. Both give the same numbers, bit for
bit, and refuse the same files with the same message.
"""

from __future__ import annotations

import csv
import gc
import io
import itertools
import math
import operator
import re
import zlib
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Sequence

import numpy as np

from .._files import check_regular_file
from ..errors import MissingColumnError, ParameterError, RecordingError, TimestampError, UnknownUnitError
from ..physics.params import STANDARD_GRAVITY

#: Steps within this fraction of the median interval count as regular timestamps (no resampling).
JITTER_TOLERANCE = 0.01
#: A step longer than this many median intervals is a gap: grid samples inside it are NaN, not interpolated.
GAP_INTERVALS = 3.0
#: Longest sample interval accepted, s (the filters are designed at the recording's interval).
MAX_SAMPLE_TIME = 0.1
#: Shortest, s: a train's inertial sensors sample at 100 Hz to a few kHz (MEMS IMUs at most about 8 kHz, e.g.
#: the ADIS16475's 2 kHz); faster than 20 kHz the timestamps are a unit mistake (seconds labelled as ms) or
#: rounding.
MIN_SAMPLE_TIME = 5e-5
#: Resampling may not make the recording longer than this many times its rows (plus MIN_GRID_ALLOWANCE): a
#: file with a gap of hours would otherwise fill memory with NaN.
MAX_GRID_GROWTH = 10
MIN_GRID_ALLOWANCE = 100_000
#: Samples in each chunk that :func:`iter_recording` yields, by default (the estimate of a chunk takes about
#: 1 kB a sample: some 16 MB here; larger chunks are no faster).
CHUNK_ROWS = 16_384
#: Rows of text parsed at a time (at most the chunk): a row's text cells weigh some 70 bytes each, ten times
#: its floats (4096 rows of the simulate command's 20 columns: 6 MB).
PARSE_ROWS = 4_096
#: Most entries of the table of time steps that :class:`StepMedian` keeps (16 bytes each).
MEDIAN_TABLE = 65_536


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

    def has(self, name: str) -> bool:
        """Whether the recording has the channel ``name`` (a :data:`QUANTITIES` name, e.g. "speed")."""
        return getattr(self, name, None) is not None


# ---------------------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------------------
def read_recording(path: str | Path, units: Mapping[str, str] | None = None) -> Recording:
    """Read the CSV file at ``path`` (see the module docstring); ``units`` overrides the header's units,
    e.g. ``{"yaw_rate": "deg/s"}``. Raises RecordingError (or a subclass) for anything it cannot use.

    The whole file is held while it is read; :func:`iter_recording` reads a file of any length in chunks."""
    path = Path(path)
    with _reading(path, str(path)) as handle:
        return parse_recording(handle, units, source=str(path))


def parse_recording(lines: Iterable[str] | str, units: Mapping[str, str] | None = None,
                    source: str = "<text>") -> Recording:
    """A :class:`Recording` from CSV text (a string, or an iterable of lines such as an open file)."""
    options = check_unit_options(units)
    if isinstance(lines, str):
        lines = io.StringIO(lines, newline="")
    rows = _Rows(lines, source)
    layout = _read_header(rows, options, source)
    blocks = []
    for cells, numbers in rows.blocks(PARSE_ROWS):
        blocks.append(_read_block(cells, numbers, layout))
        del cells, numbers  # not held while the next block is collected
    values = np.concatenate([v for v, _ in blocks]) if blocks else np.empty((0, len(layout.names)))
    line_numbers = np.concatenate([n for _, n in blocks]) if blocks else np.empty(0, dtype=np.int64)
    _check_rows(line_numbers.size, layout)
    channels = {name: values[:, i] for i, name in enumerate(layout.names) if name != "time"}
    return _on_grid(np.ascontiguousarray(values[:, layout.time_index]), channels, line_numbers, source,
                    layout.described, list(layout.notes))


@contextmanager
def _reading(path: Path, source: str) -> Iterator[io.TextIOBase]:
    """The file opened for reading, its decoding and reading errors as RecordingErrors; a path that is not a
    regular file (a FIFO, which would block; /dev/zero, which never ends; a folder) is refused at once."""
    check_regular_file(path, RecordingError, "recording")
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            yield handle
    except UnicodeDecodeError as error:
        raise RecordingError(f"{source}: not a text CSV file ({error.reason} at byte {error.start})") from None
    except OSError as error:
        raise RecordingError(f"{source}: cannot be read ({error.strerror or error})") from None


@dataclass(frozen=True)
class _Layout:
    """What a file's header says: the columns read (``names`` in header order, at ``indices``), the factor of
    each to SI, (quantity, header, unit) of each, and the notes on them."""

    source: str
    header: list[str]
    header_line: int
    names: tuple[str, ...]
    indices: tuple[int, ...]
    factors: np.ndarray
    described: tuple[tuple[str, str, str], ...]
    notes: tuple[str, ...]

    @property
    def time_index(self) -> int:
        return self.names.index("time")


def _read_header(rows: _Rows, options: Mapping[str, str], source: str) -> _Layout:
    header, header_line = rows.header()
    if header is None:
        raise RecordingError(f"{source}: the file is empty (no header row)")
    notes: list[str] = []
    columns = match_columns(header, source, notes)
    factors = {name: resolve_unit(match, options.get(name), source, notes).factor for name, match in columns.items()}
    notes.extend(f"unit given for {name}, but the file has no {_BY_NAME[name].description} column"
                 for name in options if name not in columns)
    names = tuple(columns)
    described = tuple((name, columns[name].header, _unit_name(name, columns[name], options)) for name in names)
    return _Layout(source, header, header_line, names, tuple(columns[name].index for name in names),
                   np.array([factors[name] for name in names], dtype=np.float64), described, tuple(notes))


def _check_rows(count: int, layout: _Layout) -> None:
    if count < 2:
        raise RecordingError(f"{layout.source}: {count} data row(s) after the header on line {layout.header_line}; "
                             "a recording needs at least two samples")


def _unit_name(name: str, match: ColumnMatch, options: Mapping[str, str]) -> str:
    text = options.get(name, match.unit_text)
    unit = find_unit(_BY_NAME[name].dimension, text) if text else None
    return (unit or UNITS[_BY_NAME[name].dimension][0][0]).name


class _Rows:
    """The rows of CSV text that are not blank or '#' comments: :meth:`header`, then :meth:`blocks` of data rows.

    The header decides the delimiter. A block is collected with the cyclic garbage collector paused: its rows
    are lists of strings, which hold no cycles, and a collection every few hundred of them would otherwise
    take half the reading time. An error met while collecting a block (malformed CSV, undecodable bytes) is
    raised after the rows before it have been handed on, so that the first bad row of a file is the one
    reported, whatever the block size."""

    def __init__(self, lines: Iterable[str], source: str) -> None:
        self.source = source
        lines = iter(lines)
        delimiter = None
        pending: list[str] = []
        for line in lines:
            if line.strip() and not line.lstrip().startswith("#"):
                delimiter = "," if "," in line else ";" if ";" in line else "\t" if "\t" in line else ","
                pending.append(line)
                break
            pending.append("")  # keep the line count
        self._reader = None if delimiter is None else csv.reader(itertools.chain(pending, lines), delimiter=delimiter)

    def header(self) -> tuple[list[str] | None, int]:
        """(cells, line number) of the header row; (None, 0) for a file without one."""
        for cells, lines in self.blocks(1):
            return cells[0], lines[0]
        return None, 0

    def blocks(self, size: int) -> Iterator[tuple[list[list[str]], list[int]]]:
        """(cells of each row, line numbers) of the next rows, ``size`` at a time (the last block shorter)."""
        reader = self._reader
        if reader is None:
            return
        while True:
            cells: list[list[str]] = []
            lines: list[int] = []
            failure: BaseException | None = None
            enabled = gc.isenabled()
            gc.disable()
            try:
                for row in reader:
                    if not row:
                        continue
                    first = row[0]
                    if not first[:1].isalnum():  # not plainly a number: maybe blank or a comment
                        first = first.lstrip()
                        if first.startswith("#") or (not first and not any(c.strip() for c in row)):
                            continue  # a comment, or a row of blank cells
                    cells.append(row)
                    lines.append(reader.line_num)
                    if len(cells) == size:
                        break
            except csv.Error as error:
                failure = RecordingError(f"{self.source}, line {reader.line_num}: malformed CSV ({error})")
            except (UnicodeDecodeError, OSError) as error:
                failure = error
            finally:
                if enabled:
                    gc.enable()
            if cells:
                yield cells, lines
            if failure is not None:
                raise failure
            if len(cells) < size:
                return


def _read_block(cells: list[list[str]], lines: list[int], layout: _Layout, time_only: bool = False
                ) -> tuple[np.ndarray, np.ndarray]:
    """(values in SI (rows, columns read: all, or the time alone), line numbers) of a block of rows.

    Column by column through ``float`` when every row is well formed; otherwise (a row of the wrong width, an
    empty or non-numeric cell, a time that is not finite) row by row through :func:`_read_cells`, which raises
    the error of the first bad row and cell, as a whole file's reading would, or reads the empty cells as NaN."""
    numbers = np.array(lines, dtype=np.int64)
    picked = [layout.time_index] if time_only else list(range(len(layout.names)))
    values: np.ndarray | None = None
    if set(map(len, cells)) == {len(layout.header)}:
        block = np.empty((len(cells), len(picked)))
        try:
            for j, k in enumerate(picked):
                block[:, j] = np.fromiter(map(float, map(operator.itemgetter(layout.indices[k]), cells)),
                                          dtype=np.float64, count=len(cells))
        except ValueError:
            pass
        else:
            if np.all(np.isfinite(block[:, picked.index(layout.time_index)])):
                values = block
    if values is None:
        values = _read_cells(zip(cells, lines), layout.header, list(layout.indices), list(layout.names),
                             layout.source)[0][:, picked]
    else:
        values[~np.isfinite(values)] = np.nan
    with np.errstate(over="ignore"):  # a huge value in a large unit overflows to inf, then counts as missing
        return values * layout.factors[picked], numbers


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
def _time_message(time: np.ndarray, line_numbers: Sequence[int] | np.ndarray, k: int, source: str) -> str:
    """What is wrong with time ``k``, which goes back or repeats."""
    what = "repeats" if time[k] == time[k - 1] else "goes back"
    return (f"{source}, line {line_numbers[k]}: time {what} ({time[k]:.9g} s after {time[k - 1]:.9g} s on line "
            f"{line_numbers[k - 1]}); timestamps must increase")


def check_monotonic(time: np.ndarray, line_numbers: Sequence[int] | np.ndarray, source: str) -> np.ndarray:
    """The time steps (s); TimestampError naming the line of the first time that goes back or repeats."""
    with np.errstate(over="ignore", invalid="ignore"):
        steps = np.diff(time)
    bad = np.flatnonzero(~(steps > 0.0))
    if bad.size:
        raise TimestampError(_time_message(time, line_numbers, int(bad[0]) + 1, source))
    if not np.all(np.isfinite(steps)):
        raise TimestampError(f"{source}: time values too large to subtract")
    return steps


def _rounded_interval(median: float, source: str) -> float:
    """The sample interval of a median step: 12 digits (0.001, not 0.0010000000000000009), in range."""
    interval = float(f"{median:.12g}")
    if not (MIN_SAMPLE_TIME <= interval <= MAX_SAMPLE_TIME):
        hint = " (timestamps in s labelled as ms?)" if interval < MIN_SAMPLE_TIME else ""
        raise TimestampError(f"{source}: sample interval {interval:g} s is outside [{MIN_SAMPLE_TIME:g}, "
                             f"{MAX_SAMPLE_TIME:g}] s, the sample rates of a train's inertial sensors{hint}")
    return interval


def sample_interval(steps: np.ndarray, source: str) -> tuple[float, float]:
    """(median interval in s, jitter: the largest |step - median| / median); TimestampError unless the
    interval lies in (0, MAX_SAMPLE_TIME]."""
    interval = _rounded_interval(float(np.median(steps)), source)
    return interval, float(np.max(np.abs(steps - interval)) / interval)


def _check_growth(first: float, last: float, rows: int, interval: float, longest: float, source: str) -> int:
    """The number of grid samples from ``first`` to ``last`` s; TimestampError if it is more than
    MAX_GRID_GROWTH times the rows (plus MIN_GRID_ALLOWANCE)."""
    with np.errstate(over="ignore"):
        count = (np.float64(last) - np.float64(first)) / interval + 1
    if count > MAX_GRID_GROWTH * rows + MIN_GRID_ALLOWANCE:
        raise TimestampError(f"{source}: resampling at the median interval {interval:g} s would need "
                             f"{count:.3g} samples for {rows} rows (longest step {longest:g} s); "
                             "split the recording at its gaps")
    return int(math.floor((np.float64(last) - np.float64(first)) / interval * (1.0 + 1e-12))) + 1


def resample(time: np.ndarray, values: np.ndarray, interval: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(grid, values on it, gap mask): ``values`` (n, k) at ``time`` (n,) interpolated linearly onto
    t_0 + j ``interval``; grid times strictly inside a step longer than GAP_INTERVALS intervals are NaN and
    flagged. A value next to a NaN is NaN between the two samples, exact at its own time."""
    count = int(math.floor((time[-1] - time[0]) / interval * (1.0 + 1e-12))) + 1
    grid = time[0] + interval * np.arange(count)
    out, gap = _interpolate(time, values, grid, interval)
    return grid, out, gap


def _interpolate(time: np.ndarray, values: np.ndarray, grid: np.ndarray, interval: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(values at the grid times, gap mask), each grid time from the two samples around it (resample). Exact
    on any run of samples that starts at or before the first grid time and goes past the last (or ends the
    recording): the numbers do not depend on where a long recording is cut."""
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
    return out, gap


def _resample_note(jitter: float, interval: float, gap_samples: int, gaps: int, longest: float) -> str:
    return (f"irregular timestamps (steps up to {jitter:.1%} off the median {interval:g} s): resampled onto a "
            f"regular grid by linear interpolation, {gap_samples} sample(s) inside {gaps} gap(s) longer than "
            f"{GAP_INTERVALS:g} intervals left missing" + (f" (longest step {longest:g} s)" if gap_samples else ""))


def _on_grid(time: np.ndarray, channels: dict[str, np.ndarray], line_numbers: Sequence[int] | np.ndarray, source: str,
             columns: tuple[tuple[str, str, str], ...], notes: list[str]) -> Recording:
    """The Recording of channels read at ``time``: kept as read if regular, else resampled (module docstring)."""
    steps = check_monotonic(time, line_numbers, source)
    interval, jitter = sample_interval(steps, source)
    resampled = jitter > JITTER_TOLERANCE
    gap = None
    if resampled:
        _check_growth(time[0], time[-1], time.size, interval, float(steps.max()), source)
        names = list(channels)
        stacked = np.stack([channels[name] for name in names], axis=-1)
        time, stacked, gap = resample(time, stacked, interval)
        channels = {name: stacked[:, i] for i, name in enumerate(names)}
        notes.append(_resample_note(jitter, interval, int(gap.sum()), _gap_count(gap), float(steps.max())))
    return Recording(time=time, sample_time=interval, resampled=resampled, gap=gap, jitter=jitter, source=source,
                     columns=columns, notes=tuple(notes), **channels)


def _gap_count(gap: np.ndarray) -> int:
    return int(np.count_nonzero(gap[1:] & ~gap[:-1]) + (1 if gap.size and gap[0] else 0))


# ---------------------------------------------------------------------------------------------------------
# Large files: two passes, chunk by chunk
# ---------------------------------------------------------------------------------------------------------
#: The float64 bit pattern of +inf: positive finite floats have smaller patterns, in the order of their values.
_KEY_END = 0x7FF0000000000000


class StepMedian:
    """The exact median of positive finite numbers (time steps) seen in one or more passes, in bounded memory:
    what ``np.median`` of all of them gives, bit for bit.

    Each pass feeds every number, in any order and pieces (:meth:`add`), and ends with :meth:`finish_pass`,
    which returns the median or None when it needs another pass. A pass counts the numbers in a table keyed by
    their float64 bit patterns (which sort as the values do); when the table would hold more than ``capacity``
    entries, neighbouring keys are merged into bins twice as wide, as often as needed. If the pass ends with
    single values the median is read off the table; otherwise the next pass looks only inside the one or two
    bins that hold the middle ranks, about ``capacity`` / 2 times narrower (``capacity``: by default
    :data:`MEDIAN_TABLE`). Numbers that are not positive and finite are left out (the caller refuses such steps).
    """

    def __init__(self, capacity: int | None = None) -> None:
        capacity = MEDIAN_TABLE if capacity is None else capacity
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 8:
            raise ParameterError(f"capacity must be an integer >= 8, got {capacity!r}")
        self.capacity = capacity
        self.passes = 0
        self._lo, self._hi = 0, _KEY_END  # the keys still in question, [lo, hi)
        self._begin()

    def _begin(self) -> None:
        self._shift = 0
        self._bins = np.empty(0, dtype=np.uint64)
        self._counts = np.empty(0, dtype=np.int64)
        self._below = 0

    def add(self, values: np.ndarray) -> None:
        """Count ``values`` (float64) in this pass."""
        values = np.asarray(values, dtype=np.float64).ravel()
        keys = values[(values > 0.0) & (values < math.inf)].view(np.uint64)
        lo, hi = np.uint64(self._lo), np.uint64(self._hi)
        if self._lo:
            self._below += int(np.count_nonzero(keys < lo))
            keys = keys[keys >= lo]
        if self._hi < _KEY_END:
            keys = keys[keys < hi]
        if keys.size == 0:
            return
        bins, counts = np.unique((keys - lo) >> np.uint64(self._shift), return_counts=True)
        if self._bins.size:
            bins, counts = _merged(np.concatenate([self._bins, bins]), np.concatenate([self._counts, counts]))
        while bins.size > self.capacity:
            self._shift += 1
            bins, counts = _merged(bins >> np.uint64(1), counts)
        self._bins, self._counts = bins, counts

    def finish_pass(self, count: int) -> float | None:
        """End a pass over all ``count`` numbers: their median, or None if another pass is needed."""
        self.passes += 1
        ranks = ((count - 1) // 2, count // 2)
        cumulative = np.cumsum(self._counts) + self._below
        where = [int(np.searchsorted(cumulative, rank, side="right")) for rank in ranks]
        if count < 1 or where[1] >= self._bins.size:
            raise RecordingError(f"{count} numbers announced, {int(cumulative[-1]) if cumulative.size else 0} "
                                 "counted: the numbers changed between passes")
        if self._shift == 0:
            keys = np.array([self._lo + int(self._bins[w]) for w in where], dtype=np.uint64).view(np.float64)
            return float(keys[0]) if ranks[0] == ranks[1] else float((keys[0] + keys[1]) / 2.0)
        lo = self._lo
        self._lo = lo + (int(self._bins[where[0]]) << self._shift)
        self._hi = min(self._hi, lo + ((int(self._bins[where[1]]) + 1) << self._shift))
        self._begin()
        return None


def _merged(bins: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distinct bins, summed counts) of bins and their counts."""
    order = np.argsort(bins, kind="stable")
    bins, counts = bins[order], counts[order]
    starts = np.flatnonzero(np.concatenate([[True], bins[1:] != bins[:-1]]))
    return bins[starts], np.add.reduceat(counts, starts)


class _TimeScan:
    """What check_monotonic and sample_interval find on the whole time column, gathered block by block: the
    first time that goes back or repeats, whether a step overflows, the shortest and longest steps, the median
    step (a StepMedian), the first and last times, the rows, and a checksum of the times."""

    def __init__(self, source: str, median: StepMedian | None = None) -> None:
        self.source = source
        self.median = median
        self.count = 0
        self.first = self.last = 0.0
        self.last_line = 0
        self.shortest, self.longest = math.inf, -math.inf
        self.error: TimestampError | None = None
        self.overflow = False
        self.checksum = 0

    def add(self, time: np.ndarray, lines: np.ndarray | None = None) -> None:
        if time.size == 0:
            return
        if self.count:
            joined = np.concatenate([[self.last], time])
            joined_lines = None if lines is None else np.concatenate([[self.last_line], lines])
        else:
            joined, joined_lines = time, lines
            self.first = float(time[0])
        with np.errstate(over="ignore", invalid="ignore"):
            steps = np.diff(joined)
        if steps.size and lines is not None and joined_lines is not None:
            if self.error is None:
                bad = np.flatnonzero(~(steps > 0.0))
                if bad.size:
                    self.error = TimestampError(_time_message(joined, joined_lines, int(bad[0]) + 1, self.source))
            self.overflow = self.overflow or not bool(np.all(np.isfinite(steps)))
            if self.error is None and not self.overflow:
                self.shortest = min(self.shortest, float(steps.min()))
                self.longest = max(self.longest, float(steps.max()))
        if steps.size and self.median is not None:
            self.median.add(steps)
        self.checksum = zlib.crc32(np.ascontiguousarray(time).tobytes(), self.checksum)
        self.count += time.size
        self.last = float(time[-1])
        self.last_line = 0 if lines is None else int(lines[-1])

    def check(self) -> None:
        """The error check_monotonic would raise on the whole column, if any."""
        if self.error is not None:
            raise self.error
        if self.overflow:
            raise TimestampError(f"{self.source}: time values too large to subtract")


def iter_recording(path: str | Path, units: Mapping[str, str] | None = None,
                   chunk_rows: int | None = None) -> "RecordingStream":
    """The CSV file at ``path`` read in chunks: a :class:`RecordingStream` whose iteration yields Recordings of
    ``chunk_rows`` samples (default :data:`CHUNK_ROWS`; the last chunk has from 2 to ``chunk_rows`` + 1),
    the same samples, bit for bit, as :func:`read_recording`'s, with memory bounded by the chunk whatever the
    file's length.

    This call makes the first pass over the file: it validates every cell and the timestamps and finds the
    median interval (exact, see :class:`StepMedian`), so that it refuses a file exactly as read_recording does,
    with the same error; each iteration makes another pass, which converts, resamples and yields."""
    if isinstance(chunk_rows, bool) or not isinstance(chunk_rows, (int, np.integer, type(None))) or \
            (chunk_rows is not None and chunk_rows < 2):
        raise ParameterError(f"chunk_rows must be an integer >= 2, got {chunk_rows!r}")
    chunk_rows = CHUNK_ROWS if chunk_rows is None else int(chunk_rows)
    path = Path(path)
    source = str(path)
    parse_rows = max(2, min(PARSE_ROWS, chunk_rows))
    with _reading(path, source) as handle:
        options = check_unit_options(units)
        rows = _Rows(handle, source)
        layout = _read_header(rows, options, source)
        scan = _TimeScan(source, StepMedian())
        for cells, numbers in rows.blocks(parse_rows):
            values, lines = _read_block(cells, numbers, layout)
            del cells, numbers  # not held while the next block is collected
            scan.add(values[:, layout.time_index], lines)
    _check_rows(scan.count, layout)
    scan.check()
    assert scan.median is not None  # made above with its table
    median = scan.median.finish_pass(scan.count - 1)
    while median is None:  # steps of more distinct values than the table holds: narrow the median down
        again = _TimeScan(source, scan.median)
        for cells, numbers in _passes(path, layout, parse_rows):
            time = _read_block(cells, numbers, layout, time_only=True)[0][:, 0]
            del cells, numbers
            again.add(time)
        if (again.count, again.checksum) != (scan.count, scan.checksum):
            raise RecordingError(f"{source}: the file changed while it was read")
        median = scan.median.finish_pass(scan.count - 1)
    interval = _rounded_interval(median, source)
    jitter = float(max(abs(scan.longest - interval), abs(scan.shortest - interval)) / interval)
    resampled = jitter > JITTER_TOLERANCE
    length = _check_growth(scan.first, scan.last, scan.count, interval, scan.longest, source) if resampled \
        else scan.count
    return RecordingStream(path, layout, scan, interval, jitter, resampled, length, chunk_rows, parse_rows)


def _passes(path: Path, layout: _Layout, parse_rows: int) -> Iterator[tuple[list[list[str]], list[int]]]:
    """The data rows of another pass over the file, in blocks; RecordingError if its header changed."""
    with _reading(path, layout.source) as handle:
        rows = _Rows(handle, layout.source)
        if rows.header() != (layout.header, layout.header_line):
            raise RecordingError(f"{layout.source}: the file changed while it was read")
        yield from rows.blocks(parse_rows)


class RecordingStream:
    """A recording file read chunk by chunk (:func:`iter_recording`): what its first pass found, and its
    samples when iterated, as :class:`Recording` chunks in order (each iteration reads the file again).

    ``source``, ``columns``, ``sample_time``, ``resampled`` and ``jitter`` are those of the Recording that
    read_recording would give; ``len()`` is its number of samples, ``rows`` the data rows of the file,
    ``chunk_rows`` the samples of each chunk and ``passes`` the passes over the file made so far. A chunk's
    ``gap`` flags its samples inside gaps; its ``notes`` are empty: the stream's ``notes`` are the recording's,
    complete once the last chunk has been read (the note on resampling counts the gaps).
    """

    def __init__(self, path: Path, layout: _Layout, scan: _TimeScan, sample_time: float, jitter: float,
                 resampled: bool, length: int, chunk_rows: int, parse_rows: int) -> None:
        self.path = path
        self.source = layout.source
        self.columns = layout.described
        self.sample_time = sample_time
        self.jitter = jitter
        self.resampled = resampled
        self.rows = scan.count
        self.chunk_rows = chunk_rows
        self.passes = 1 + (scan.median.passes - 1 if scan.median else 0)
        self._layout = layout
        self._scan = scan
        self._length = length
        self._parse_rows = parse_rows
        self._notes = tuple(layout.notes)

    def __len__(self) -> int:
        return self._length

    @property
    def channels(self) -> tuple[str, ...]:
        """The channels read besides the time, in the header's order."""
        return tuple(name for name in self._layout.names if name != "time")

    def has(self, name: str) -> bool:
        """Whether the recording has the channel ``name`` (a :data:`QUANTITIES` name, e.g. "speed")."""
        return name in self.channels

    @property
    def notes(self) -> tuple[str, ...]:
        """What was assumed or done while reading (complete once the last chunk has been read)."""
        return self._notes

    @property
    def duration(self) -> float:
        """Time from the first sample to the last, s."""
        first = self._scan.first
        last = first + self.sample_time * (self._length - 1) if self.resampled else self._scan.last
        return float(last - first)

    def __iter__(self) -> Iterator[Recording]:
        return self._chunks()

    def _chunks(self) -> Iterator[Recording]:
        layout, scan = self._layout, self._scan
        names = self.channels
        others = [i for i, name in enumerate(layout.names) if name != "time"]
        tally = _TimeScan(self.source)
        gaps = [0, 0, False]  # gap samples, gaps, whether the last sample was in one

        def read() -> Iterator[tuple[np.ndarray, np.ndarray]]:
            for cells, numbers in _passes(self.path, layout, self._parse_rows):
                values = _read_block(cells, numbers, layout)[0]
                del cells, numbers  # not held while the next block is collected
                tally.add(values[:, layout.time_index])
                yield values[:, layout.time_index], values[:, others]
            if (tally.count, tally.checksum) != (scan.count, scan.checksum):
                raise RecordingError(f"{self.source}: the file changed while it was read")

        def counted(pieces: Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]
                    ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
            for time, values, gap in pieces:
                gaps[0] += int(np.count_nonzero(gap))
                gaps[1] += int(np.count_nonzero(gap[1:] & ~gap[:-1])) + int(bool(gap[0]) and not gaps[2])
                gaps[2] = bool(gap[-1])
                yield time, values, gap

        if self.resampled:
            pieces = counted(_resampled(read(), scan.first, self._length, self.sample_time, self.chunk_rows))
        else:
            pieces = ((time, values, np.zeros(time.size, dtype=bool)) for time, values in read())
        for time, values, gap in _rechunk(pieces, self._length, self.chunk_rows, self.source):
            channels: dict[str, Any] = {name: values[:, i] for i, name in enumerate(names)}
            yield Recording(time=time, sample_time=self.sample_time, resampled=self.resampled,
                            gap=gap if self.resampled else None, jitter=self.jitter, source=self.source,
                            columns=self.columns, **channels)
        if self.resampled:
            self._notes = tuple(layout.notes) + (_resample_note(self.jitter, self.sample_time, gaps[0], gaps[1],
                                                                scan.longest),)


def _resampled(pieces: Iterator[tuple[np.ndarray, np.ndarray]], first: float, count: int, interval: float,
               block: int) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(grid times, values, gap mask) in blocks of at most ``block`` samples of the grid t_0 + j ``interval``,
    j < ``count``, from the (time, values) pieces of the whole recording in order: what resample gives on the
    whole, bit for bit. The buffer holds the samples from the one before the next grid time on (two at least)."""
    times = np.empty(0)
    values: np.ndarray | None = None
    done = 0

    def emit(final: bool) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        nonlocal times, values, done
        assert values is not None  # emit runs once a piece has been read
        while done < count:
            grid = first + interval * np.arange(done, min(count, done + block))
            size = grid.size
            if not final:  # only grid times before the last sample read: the sample after each is known
                grid = grid[: int(np.searchsorted(grid, times[-1], side="left"))]
                if grid.size == 0:
                    return
            out, gap = _interpolate(times, values, grid, interval)
            yield grid, out, gap
            done += grid.size
            keep = min(int(np.searchsorted(times, grid[-1], side="right")) - 1, times.size - 2)
            times, values = times[keep:], values[keep:]
            if grid.size < size:
                return

    for time, piece in pieces:
        times = np.concatenate([times, time])
        values = piece if values is None else np.concatenate([values, piece])
        yield from emit(final=False)
    yield from emit(final=True)


def _rechunk(pieces: Iterator[tuple[np.ndarray, ...]], total: int, size: int, source: str
             ) -> Iterator[tuple[np.ndarray, ...]]:
    """The pieces' samples (``total`` in all) in chunks of ``size``, the last of from 2 to size + 1 samples."""
    pending: list[tuple[np.ndarray, ...]] = []
    held = done = 0

    def wanted() -> int:
        left = total - done
        return left if left <= size + 1 else size

    for piece in pieces:
        pending.append(piece)
        held += piece[0].size
        while done < total and held >= wanted():
            n = wanted()
            joined = tuple(np.concatenate([p[i] for p in pending]) for i in range(len(piece)))
            yield tuple(a[:n].copy() for a in joined)
            pending = [tuple(a[n:] for a in joined)]
            held -= n
            done += n
    if done != total or held:
        raise RecordingError(f"{source}: the file changed while it was read")
