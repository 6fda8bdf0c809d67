"""What an estimate run reports: low-adhesion stretches, a summary, and the ``estimate.csv`` / ``estimate.json``
files that ``python -m wheelrail_env estimate`` writes (docs/estimate.md describes every column).

A **low-adhesion stretch** is a run of consecutive samples with P(peak < threshold) above ``probability``
(0.5) lasting at least ``min_seconds`` (1 s); samples without an estimate end a stretch. Its distance is the
integral of the recorded speed over it, and is left out (None) where the speed was assumed.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._output import naming
from .estimate import FLAGS, EstimateSeries, flag_names

#: A stretch counts when P(peak < threshold) exceeds this...
STRETCH_PROBABILITY = 0.5
#: ... for at least this long, s.
STRETCH_SECONDS = 1.0


@dataclass(frozen=True)
class Stretch:
    """A low-adhesion stretch: ``start`` and ``end`` (s; end is the end of its last sample's interval),
    ``duration`` (s), ``distance`` (m, None without a recorded speed) and ``lowest_peak``, the lowest median
    peak-adhesion estimate in it."""

    start: float
    end: float
    duration: float
    distance: float | None
    lowest_peak: float

    def as_dict(self) -> dict[str, float | None]:
        return {"start_s": self.start, "end_s": self.end, "duration_s": self.duration, "distance_m": self.distance,
                "lowest_median_peak": self.lowest_peak}

    def describe(self) -> str:
        distance = "" if self.distance is None else f", {self.distance:.0f} m"
        return (f"{self.start:.1f}-{self.end:.1f} s ({self.duration:.1f} s{distance}): lowest median peak "
                f"{self.lowest_peak:.3f}")


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of every run of True in a 1-D bool array."""
    padded = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2])]


def low_adhesion_stretches(series: EstimateSeries, probability: float = STRETCH_PROBABILITY,
                           min_seconds: float = STRETCH_SECONDS) -> tuple[Stretch, ...]:
    """The low-adhesion stretches of a full-rate series (see the module docstring)."""
    with np.errstate(invalid="ignore"):
        low = series.probability_below > probability  # NaN (no estimate) is not low
    low &= ~series.flag("gap")  # a stretch is what was seen: it never runs across a gap in the recording
    assumed = series.flag("speed_assumed")
    dt = series.sample_time
    found = []
    for first, last in runs(low):
        start, end = float(series.time[first]), float(series.time[last]) + dt
        if end - start < min_seconds - 1e-9:
            continue
        span = slice(first, last + 1)
        distance = None if assumed[span].any() else float(np.sum(series.speed[span]) * dt)
        found.append(Stretch(start, end, end - start, distance, float(np.min(series.peak[span]))))
    return tuple(found)


def _share(mask: np.ndarray) -> float:
    return float(np.mean(mask)) if mask.size else 0.0


def summarise(series: EstimateSeries, stretches: tuple[Stretch, ...], redesigns: int) -> dict[str, Any]:
    """Headline figures of a full-rate series, JSON-ready. Its shares count only samples that carried
    information: an estimate predicted through a dropped (missing or out-of-range) sample is no evidence."""
    estimated = series.has_estimate & ~series.flag("dropped")
    counts = np.bincount(series.most_likely[estimated], minlength=len(series.labels))
    speed_known = ~series.flag("speed_assumed") & np.isfinite(series.speed)
    return {
        "samples": len(series),
        "sample_time_s": series.sample_time,
        "duration_s": float(series.time[-1] - series.time[0] + series.sample_time) if len(series) else 0.0,
        "speed_recorded": bool(speed_known.any()),
        "speed_assumed_m_s": float(series.speed[series.flag("speed_assumed")][0]) if series.flag(
            "speed_assumed").any() else None,
        "speed_min_m_s": float(np.min(series.speed[speed_known])) if speed_known.any() else None,
        "speed_max_m_s": float(np.max(series.speed[speed_known])) if speed_known.any() else None,
        "design_speeds_m_s": sorted({float(v) for v in np.unique(series.design_speed)}),
        "redesigns": int(redesigns),
        "estimated_share": _share(estimated),
        "flagged_share": {name: _share(series.flag(name)) for name in FLAGS},
        "most_likely_share": {label: float(c / max(1, estimated.sum())) for label, c in zip(series.labels, counts)},
        "mean_probability_below": float(np.mean(series.probability_below[estimated])) if estimated.any() else None,
        "threshold": series.threshold,
        "low_adhesion_stretches": [s.as_dict() for s in stretches],
    }


def format_summary(source: str, summary: dict[str, Any], series: EstimateSeries,
                   stretches: tuple[Stretch, ...]) -> list[str]:
    """The summary as printed lines."""
    rate = 1.0 / summary["sample_time_s"]
    if summary["speed_recorded"]:
        speed = f"speed {summary['speed_min_m_s']:.1f}-{summary['speed_max_m_s']:.1f} m/s (recorded)"
    elif summary["speed_assumed_m_s"] is not None:
        speed = f"speed assumed constant at {summary['speed_assumed_m_s']:g} m/s"
    else:
        speed = "no valid speed in the recording"
    designs = ", ".join(f"{v:g}" for v in summary["design_speeds_m_s"])
    lines = [f"{source}: {summary['samples']} samples at {rate:g} Hz ({summary['duration_s']:.1f} s); {speed}; "
             f"filters designed at {designs} m/s"]
    flagged = ", ".join(f"{name} {share:.1%}" for name, share in summary["flagged_share"].items() if share > 0.0)
    lines.append(f"estimate on {summary['estimated_share']:.1%} of the samples"
                 + (f"; flagged: {flagged}" if flagged else ""))
    shares = sorted(zip(series.labels, series.designs, summary["most_likely_share"].values()), key=lambda x: -x[2])
    named = ", ".join(f"{label} ({design}) {share:.0%}" for label, design, share in shares if share >= 0.005)
    lines.append(f"most likely model: {named or 'none (no sample has an estimate)'}")
    lines.append(f"low-adhesion stretches (P(peak < {series.threshold:.2f}) > {STRETCH_PROBABILITY:g} for at least "
                 f"{STRETCH_SECONDS:g} s): {len(stretches)}")
    lines.extend(f"  {i + 1}. {s.describe()}" for i, s in enumerate(stretches))
    return lines


# ---------------------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------------------
def _number(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def table(series: EstimateSeries) -> dict[str, list]:
    """The series as named columns of Python values (NaN as None): the layout of estimate.csv and the JSON rows."""
    columns: dict[str, list] = {
        "time_s": series.time.tolist(),
        "speed_m/s": series.speed.tolist(),
        "design_speed_m/s": series.design_speed.tolist(),
        "torque_Nm": series.traction_torque.tolist(),
    }
    for j, label in enumerate(series.labels):
        columns[f"residual_{label.replace(' ', '_')}"] = series.residuals[:, j].tolist()
    for j, label in enumerate(series.labels):
        columns[f"probability_{label.replace(' ', '_')}"] = series.probabilities[:, j].tolist()
    best = series.most_likely
    columns["most_likely"] = [series.labels[k] if k >= 0 else None for k in best]
    columns["most_likely_design"] = [series.designs[k] if k >= 0 else None for k in best]
    columns["peak_median"] = series.peak.tolist()
    columns["peak_low"] = series.peak_low.tolist()
    columns["peak_high"] = series.peak_high.tolist()
    columns[f"p_peak_below_{series.threshold:.2f}"] = series.probability_below.tolist()
    columns["flags"] = ["|".join(flag_names(f)) for f in series.flags]
    return {name: [_number(v) if isinstance(v, float) else v for v in values] for name, values in columns.items()}


def write_csv(series: EstimateSeries, path: Path) -> None:
    """estimate.csv: one row per (decimated) sample; empty cells where there is no value."""
    columns = table(series)
    with naming(path), open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(columns)
        writer.writerows(["" if v is None else v for v in row] for row in zip(*columns.values()))


def write_json(path: Path, settings: dict[str, Any], assumptions: list[str], summary: dict[str, Any],
               series: EstimateSeries, run: dict[str, Any] | None = None) -> None:
    """estimate.json: {"run", "settings", "assumptions", "summary", "rows"} (rows: the decimated series, NaN as
    null; run: the run's id and the sha256 of the other files it wrote, {"id": ..., "files": {name: hash}},
    left out where ``run`` is None)."""
    columns = table(series)
    rows = [dict(zip(columns, values)) for values in zip(*columns.values())]
    document = {"settings": settings, "assumptions": assumptions, "summary": summary, "rows": rows}
    if run is not None:
        document = {"run": run, **document}
    with naming(path):
        path.write_text(json.dumps(document, indent=1, allow_nan=False))
