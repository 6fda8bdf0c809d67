"""What the ``estimate`` command keeps of a recording estimated chunk by chunk (recording.iter_recording,
AdhesionEstimator.run_chunks), so that its memory does not grow with the recording.

:class:`EstimateOutputs` takes the estimates chunk by chunk and

* writes the rows of ``estimate.csv`` and ``estimate.json`` as they come: one every ``every`` seconds, each with
  the flags of every sample since the previous row, the rows of ``EstimateSeries.decimate`` on the whole
  series, bit for bit, in the layout of report.write_csv and report.write_json, byte for byte; the JSON rows
  wait in an unnamed temporary file until the summary, which comes first in the document, is known; both
  files are written under temporary names in the output folder and renamed when complete, so that a run that
  fails leaves no partial file;
* keeps running aggregates for the summary (report.summarise's figures: counts, shares, extremes, the design
  speeds) and the low-adhesion stretches (report.low_adhesion_stretches' rule across the chunks' boundaries);
  two figures are sums, the mean P(peak < threshold) and each stretch's distance: they are kept exactly
  (:class:`ExactSum`), so that they are the correctly rounded sums whatever the chunks, where summarise's
  ``np.sum`` of a whole series may differ from them in the last digit;
* keeps the figure's series: one sample in every ceil(n / :data:`FIGURE_POINTS`) (all of them for a shorter
  recording), with the flags of the samples since the previous one (the decimation of the rows).

Memory: one chunk's estimates and their rows, the figure's series (at most FIGURE_POINTS samples, about 3 MB),
the stretches (each at least a second long, a few hundred bytes) and a few numbers: O(chunk) + O(duration in
seconds) of small objects, whatever the number of samples.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import shutil
import tempfile
import uuid
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Callable

import numpy as np

from ..errors import ParameterError
from .estimate import FLAGS, EstimateSeries
from .report import STRETCH_PROBABILITY, STRETCH_SECONDS, Stretch, table

#: Most samples of the figure's series (plotting.TIMELINE_POINTS, which plot_estimate then draws as they are).
FIGURE_POINTS = 20_000


class ExactSum:
    """A running sum of floats kept exactly, as a few floats whose exact sum is the sum so far: its
    :attr:`value` is the correctly rounded sum of everything added (``math.fsum`` of all of it at once),
    whatever the pieces it came in. Infinite and NaN values make it infinite or NaN, as in any sum.

    Each piece is summed by bands of 32 binary orders of magnitude, the exact sum of a band being two or three
    floats (each the rounded rest of the sum, ``math.fsum``), and these join the running floats the same way."""

    def __init__(self) -> None:
        self._parts: list[float] = []
        self._special = 0.0

    def add(self, values: np.ndarray) -> None:
        values = np.asarray(values, dtype=np.float64).ravel()
        finite = np.isfinite(values)
        if not finite.all():
            self._special += float(np.sum(values[~finite]))
            values = values[finite]
        if values.size == 0:
            return
        bands = np.frexp(values)[1] >> 5
        terms = list(self._parts)
        try:
            for band in np.unique(bands):
                terms += _expansion(values[bands == band].tolist())
            self._parts = _expansion(terms)
        except OverflowError:  # beyond the largest float: the sum is infinite
            self._special += float(np.sum(values)) + math.fsum(self._parts)
            self._parts = []

    @property
    def value(self) -> float:
        """The correctly rounded sum of all values added."""
        return math.fsum(self._parts) + self._special if self._special else math.fsum(self._parts)


def _expansion(terms: list[float]) -> list[float]:
    """Floats whose exact sum is that of ``terms``, largest first: each the rounded rest of the sum."""
    parts: list[float] = []
    while True:
        part = math.fsum(terms + [-p for p in parts])
        if part == 0.0:
            return parts
        parts.append(part)


class Decimator:
    """``EstimateSeries.decimate`` across chunks: of a series given in consecutive parts, every ``step``-th
    sample from the first, each with the flags of every sample since the previous one kept."""

    def __init__(self, step: int) -> None:
        if step < 1:
            raise ParameterError(f"step must be at least 1, got {step!r}")
        self.step = int(step)
        self._next = 0  # index in the whole series of the part's first sample
        self._carry = 0  # flags of the samples after the last one kept

    def add(self, part: EstimateSeries) -> EstimateSeries | None:
        """The kept samples of the next part (None if it has none)."""
        start, n = self._next, len(part)
        self._next += n
        kept = np.arange((-start) % self.step, n, self.step)
        if kept.size == 0:
            self._carry |= int(np.bitwise_or.reduce(part.flags)) if n else 0
            return None
        flags = np.bitwise_or.reduceat(part.flags[: kept[-1] + 1], np.concatenate([[0], kept[:-1] + 1]))
        flags[0] |= self._carry
        rest = part.flags[kept[-1] + 1:]
        self._carry = int(np.bitwise_or.reduce(rest)) if rest.size else 0
        return dataclasses.replace(part.take(kept), flags=flags)


@dataclasses.dataclass
class _OpenStretch:
    """A run of low samples that reaches the end of the parts seen so far."""

    start: float
    last: float
    assumed: bool
    distance: ExactSum
    lowest: float


class StretchFinder:
    """report.low_adhesion_stretches across chunks: the runs of samples with P(peak < threshold) above
    ``probability`` lasting at least ``min_seconds``, over a series given in consecutive parts. The runs are
    found with numpy; only those long enough to count have their distance and lowest peak computed (and the
    one that runs into the next part, which may yet become long enough)."""

    def __init__(self, probability: float = STRETCH_PROBABILITY, min_seconds: float = STRETCH_SECONDS) -> None:
        self.probability = probability
        self.min_seconds = min_seconds
        self.found: list[Stretch] = []
        self._open: _OpenStretch | None = None
        self._dt = math.nan

    def add(self, part: EstimateSeries) -> None:
        n = len(part)
        if n == 0:
            return
        self._dt = dt = part.sample_time
        with np.errstate(invalid="ignore"):
            low = part.probability_below > self.probability  # NaN (no estimate) is not low
        low &= ~part.flag("gap")  # a stretch is what was seen: it never runs across a gap in the recording
        edges = np.flatnonzero(np.diff(np.concatenate([[False], low, [False]]).astype(np.int8)))
        firsts, lasts = edges[::2], edges[1::2] - 1
        if self._open is not None and (firsts.size == 0 or firsts[0] != 0):
            self._close()
        if firsts.size == 0:
            return
        if self._open is not None:  # the open run goes on from the part's first sample
            self._extend(part, 0, int(lasts[0]))
            if lasts[0] < n - 1:
                self._close()
            firsts, lasts = firsts[1:], lasts[1:]
        if firsts.size == 0:
            return
        runs_on = bool(lasts[-1] == n - 1)  # the last run may go on in the next part
        whole_firsts, whole_lasts = (firsts[:-1], lasts[:-1]) if runs_on else (firsts, lasts)
        start, end = part.time[whole_firsts], part.time[whole_lasts] + dt
        assumed = part.flag("speed_assumed")
        for k in np.flatnonzero(~(end - start < self.min_seconds - 1e-9)):
            span = slice(int(whole_firsts[k]), int(whole_lasts[k]) + 1)
            distance = None
            if not assumed[span].any():
                total = ExactSum()
                total.add(part.speed[span])
                distance = float(total.value * dt)
            self.found.append(Stretch(float(start[k]), float(end[k]), float(end[k] - start[k]), distance,
                                      float(np.min(part.peak[span]))))
        if runs_on:
            self._open = _OpenStretch(float(part.time[firsts[-1]]), 0.0, False, ExactSum(), math.inf)
            self._extend(part, int(firsts[-1]), n - 1)

    def _extend(self, part: EstimateSeries, first: int, last: int) -> None:
        stretch, span = self._open, slice(first, last + 1)
        assert stretch is not None  # only an open stretch is extended
        stretch.last = float(part.time[last])
        stretch.assumed = stretch.assumed or bool(part.flag("speed_assumed")[span].any())
        stretch.distance.add(part.speed[span])
        stretch.lowest = float(np.minimum(stretch.lowest, np.min(part.peak[span])))

    def _close(self) -> None:
        stretch, self._open = self._open, None
        assert stretch is not None  # only an open stretch is closed
        start, end = stretch.start, stretch.last + self._dt
        if end - start < self.min_seconds - 1e-9:
            return
        distance = None if stretch.assumed else float(stretch.distance.value * self._dt)
        self.found.append(Stretch(start, end, end - start, distance, stretch.lowest))

    def finish(self) -> tuple[Stretch, ...]:
        """The stretches, the last one closed at the end of the series."""
        if self._open is not None:
            self._close()
        return tuple(self.found)


class RunningSummary:
    """report.summarise's figures of a series given in consecutive parts, from running aggregates."""

    def __init__(self) -> None:
        self.samples = 0
        self.estimated = 0
        self._first: float | None = None
        self._last: float | None = None
        self._sample_time = math.nan
        self._threshold = math.nan
        self._labels: tuple[str, ...] = ()
        self._models: np.ndarray | None = None
        self._flags = dict.fromkeys(FLAGS, 0)
        self._speed_range: tuple[float, float] | None = None
        self._assumed: float | None = None
        self._designs: set[float] = set()
        self._below = ExactSum()

    def add(self, part: EstimateSeries) -> None:
        if len(part) == 0:
            return
        if self._first is None:
            self._first, self._sample_time, self._threshold = float(part.time[0]), part.sample_time, part.threshold
            self._labels, self._models = part.labels, np.zeros(len(part.labels), dtype=np.int64)
        self._last = float(part.time[-1])
        self.samples += len(part)
        estimated = part.has_estimate & ~part.flag("dropped")  # only samples that carried information count
        self.estimated += int(np.count_nonzero(estimated))
        assert self._models is not None  # made with the first part
        self._models += np.bincount(part.most_likely[estimated], minlength=len(self._labels))
        for name in FLAGS:
            self._flags[name] += int(np.count_nonzero(part.flag(name)))
        assumed = part.flag("speed_assumed")
        known = ~assumed & np.isfinite(part.speed)
        if known.any():
            low, high = float(np.min(part.speed[known])), float(np.max(part.speed[known]))
            self._speed_range = (low, high) if self._speed_range is None else \
                (min(self._speed_range[0], low), max(self._speed_range[1], high))
        if self._assumed is None and assumed.any():
            self._assumed = float(part.speed[assumed][0])
        self._designs.update(float(v) for v in np.unique(part.design_speed))
        self._below.add(part.probability_below[estimated])

    def summary(self, stretches: tuple[Stretch, ...], redesigns: int) -> dict[str, Any]:
        """The summary, JSON-ready, with the keys of report.summarise."""
        n = self.samples
        return {
            "samples": n,
            "sample_time_s": self._sample_time,
            "duration_s": float(self._last - self._first + self._sample_time)
            if n and self._last is not None and self._first is not None else 0.0,
            "speed_recorded": self._speed_range is not None,
            "speed_assumed_m_s": self._assumed,
            "speed_min_m_s": self._speed_range[0] if self._speed_range else None,
            "speed_max_m_s": self._speed_range[1] if self._speed_range else None,
            "design_speeds_m_s": sorted(self._designs),
            "redesigns": int(redesigns),
            "estimated_share": self.estimated / n if n else 0.0,
            "flagged_share": {name: count / n if n else 0.0 for name, count in self._flags.items()},
            "most_likely_share": {label: float(c / max(1, self.estimated)) for label, c in
                                  zip(self._labels, self._models if self._models is not None else [])},
            "mean_probability_below": self._below.value / self.estimated if self.estimated else None,
            "threshold": self._threshold,
            "low_adhesion_stretches": [s.as_dict() for s in stretches],
        }


def _rows_text(columns: dict[str, list], first: bool) -> str:
    """The rows of ``columns`` (report.table) as they stand in estimate.json's "rows" list (indent 1, so each
    row at depth 2), with the separator before them."""
    rows = [dict(zip(columns, values)) for values in zip(*columns.values())]
    text = json.dumps(rows, indent=1, allow_nan=False)  # "[\n {\n  ...\n }\n]": rows at depth 1
    return ("\n" if first else ",\n") + " " + text[2:-2].replace("\n", "\n ")


class EstimateOutputs:
    """estimate.csv and estimate.json in ``out``, written as the estimates of a recording of ``samples``
    samples come in chunks (:meth:`add`, in order), with the summary, stretches and figure's series kept on
    the way (:meth:`finish`), and the JSON document completed by :meth:`write`. A context manager: leaving it
    before write (an error) removes what was begun; the folder's earlier files are replaced only by complete
    ones. See the module docstring for what is kept."""

    def __init__(self, out: Path, every: float, samples: int, csv_name: str = "estimate.csv",
                 json_name: str = "estimate.json") -> None:
        if not (math.isfinite(every) and every >= 0.0):
            raise ParameterError(f"every must be a number of seconds >= 0, got {every!r}")
        self.out = Path(out)
        self.every = every
        self.samples = samples
        self.csv_path, self.json_path = self.out / csv_name, self.out / json_name
        self.rows = 0
        self._rows: Decimator | None = None
        self._figure = Decimator(max(1, math.ceil(samples / FIGURE_POINTS)))
        self._figure_size = math.ceil(samples / self._figure.step)  # filled in place: no copy at the end
        self._figure_series: EstimateSeries | None = None
        self._figure_filled = 0
        self._summary = RunningSummary()
        self._stretches = StretchFinder()
        self._csv: IO[str] | None = None
        self._csv_writer: Any = None
        self._json_rows: IO[str] | None = None
        self._temporary: list[Path] = []
        self._finished: tuple[dict[str, Any], tuple[Stretch, ...], EstimateSeries] | None = None

    def __enter__(self) -> "EstimateOutputs":
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()

    def _temporary_file(self, name: str) -> IO[str]:
        """A new file beside ``name`` in the output folder (opened as open() would: the usual permissions)."""
        path = self.out / f".{name}.{os.getpid()}.{uuid.uuid4().hex[:12]}.part"
        handle = open(path, "x", newline="", encoding="utf-8")
        self._temporary.append(path)
        return handle

    def add(self, part: EstimateSeries) -> None:
        """The estimates of the next chunk."""
        if self._finished is not None:
            raise ParameterError("the outputs are finished; no more estimates can be added")
        if len(part) == 0:
            return
        if self._rows is None:
            self._rows = Decimator(max(1, int(round(self.every / part.sample_time))))
            self._csv = self._temporary_file(self.csv_path.name)
            self._csv_writer = csv.writer(self._csv)
            self._json_rows = tempfile.TemporaryFile("w+", encoding="utf-8", dir=self.out)  # no name: none left
        self._summary.add(part)
        self._stretches.add(part)
        figure = self._figure.add(part)
        if figure is not None:
            self._keep_figure(figure)
        rows = self._rows.add(part)
        if rows is not None:
            columns = table(rows)
            if self.rows == 0:
                self._csv_writer.writerow(columns)
            self._csv_writer.writerows(["" if v is None else v for v in row] for row in zip(*columns.values()))
            assert self._json_rows is not None  # opened with the CSV
            self._json_rows.write(_rows_text(columns, first=self.rows == 0))
            self.rows += len(rows)

    def _keep_figure(self, kept: EstimateSeries) -> None:
        start, end = self._figure_filled, self._figure_filled + len(kept)
        if self._figure_series is None:
            empty: dict[str, Any] = {name: np.empty((self._figure_size,) + values.shape[1:], dtype=values.dtype)
                                     for name, values in kept._arrays().items()}
            self._figure_series = dataclasses.replace(kept, **empty)
        if end > self._figure_size:
            raise ParameterError(f"more estimates than the {self.samples} samples announced")
        for name, values in kept._arrays().items():
            getattr(self._figure_series, name)[start:end] = values
        self._figure_filled = end

    def finish(self, redesigns: int) -> tuple[dict[str, Any], tuple[Stretch, ...], EstimateSeries]:
        """(summary, low-adhesion stretches, the figure's series) once every chunk has been added."""
        if self._finished is None:
            if self._figure_series is None:
                raise ParameterError("no estimates were added")
            stretches = self._stretches.finish()
            figure = self._figure_series.take(slice(0, self._figure_filled))
            self._figure_series = figure
            self._finished = (self._summary.summary(stretches, redesigns), stretches, figure)
        return self._finished

    def write(self, settings: dict[str, Any], assumptions: list[str],
              run: Callable[[], dict[str, Any]] | None = None) -> list[Path]:
        """Complete estimate.csv, put it in place, then complete estimate.json ({"run", "settings",
        "assumptions", "summary", "rows"}, as report.write_json lays it out; ``run()``, called once the CSV is
        in place, gives its "run" entry, left out where ``run`` is None) and put it in place; the paths."""
        if self._finished is None:
            raise ParameterError("finish() comes before write()")
        assert self._csv is not None and self._json_rows is not None  # add() opened both
        summary = self._finished[0]
        self._csv.close()
        csv_part = self._temporary.pop(0)
        os.replace(csv_part, self.csv_path)
        fields: dict[str, Any] = {"settings": settings, "assumptions": assumptions, "summary": summary}
        if run is not None:
            fields = {"run": run(), **fields}
        head = json.dumps(fields, indent=1, allow_nan=False)
        document = self._temporary_file(self.json_path.name)
        with document:
            document.write(head[:-2] + ',\n "rows": [')
            self._json_rows.seek(0)
            shutil.copyfileobj(self._json_rows, document)
            document.write("\n ]\n}" if self.rows else "]\n}")
        json_part = self._temporary.pop(0)
        os.replace(json_part, self.json_path)
        self.close()
        return [self.csv_path, self.json_path]

    def close(self) -> None:
        """Drop the temporary files (those not yet put in place)."""
        for handle in (self._csv, self._json_rows):
            if handle is not None and not handle.closed:
                handle.close()
        for path in self._temporary:
            path.unlink(missing_ok=True)
        self._temporary = []
