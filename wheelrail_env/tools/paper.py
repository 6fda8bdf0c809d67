"""The seed paper's results regenerated: Figures 6-9 and Table 1, from the nonlinear plant on a synthesised track.

Every run is the nonlinear wheelset (plant.py) on a track synthesised from ``track``'s spectrum, seen by
the default sensors with their noise, under a traction torque ramped over ``ramp_seconds`` to a fixed
fraction of the curve's peak adhesion and then held. The bank of the paper's four filters (filters.py)
watches the gyro and the accelerometer; residuals are averaged after ``settle_seconds`` (ramp, filter
start-up and the first full window). Each curve is run ``repeats`` times on independent tracks and noise,
all seeded from ``seed``.

* Saturation region: ``saturation_ratio`` (0.9) of the peak, the design ratio of filters 1-3.
* Linear region: ``linear_ratio`` (0.1) of the peak of C_A.

The wheelset accelerates the vehicle as eq. 5 says (60 t per axle: 90 % of C_A's peak gives 0.7 m/s^2, so a
12 s run ends near 28 m/s) while the filters stay designed at the initial ``speed``; the pattern of Table 1
holds all the same. ``hold_speed=True`` gives the constant-speed study instead (the mass the wheelset
accelerates is made 1e12 kg).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .._output import naming
from ..errors import ParameterError
from ..estimation.bank import FilterBank
from ..estimation.filters import SATURATION_RATIO, BankSetup, design_bank, paper_designs
from ..estimation.residuals import DEFAULT_BAND_LIMIT
from ..physics.conditions import PAPER_CURVES, creep_curve
from ..physics.creep import CreepCurve
from ..physics.params import WheelsetParams
from ..physics.plant import WheelsetPlant
from ..physics.sensors import Sensors, SensorSpec
from ..physics.track import alignment_spectrum, synthesise
from .simulate import ramped_torque

#: Mass (kg) standing in for "the speed is held": the wheelset's effort changes the speed by < 1e-7 m/s.
HELD_SPEED_VEHICLE_MASS = 1e12

#: The paper's Table 1 (filter 4 as printed: a range where the paper gives one).
PAPER_TABLE1: dict[str, tuple[str, str, str, str]] = {
    "C_A": ("0.08", "0.2", "0.95", "0.2-0.3"),
    "C_E": ("0.09", "0.2", "0.95", "0.25-0.35"),
    "C_F": ("0.12", "0.25", "0.9", "0.15-0.25"),
    "C_B": ("0.08", "0.2", "0.9", "0.2-0.4"),
    "C_G": ("0.22", "0.15", "0.8", "0.25-0.55"),
    "C_C": ("0.25", "0.1", "0.8", "0.2-0.6"),
    "C_D": ("0.32", "0.12", "0.8", "0.6-0.65"),
    "C_H": ("0.5", "0.4", "0.12", "0.72"),
}

#: The four runs of Figures 6-9: (key of figures.json, curve, region, figure number).
FIGURE_RUNS = (
    ("C_A_saturation", "C_A", "saturation", 6),
    ("C_C_saturation", "C_C", "saturation", 7),
    ("C_D_saturation", "C_D", "saturation", 8),
    ("C_A_linear", "C_A", "linear", 9),
)

#: Every file :func:`write_outputs` may write (the command line replaces a folder holding only these).
OUTPUT_NAMES = ("table1.json", "figures.json", "table1_filter3_C_H.json", "table1_filter3_C_D.json", "summary.json",
                "table1.md", *(f"fig{number}_{key}.png" for key, _, _, number in FIGURE_RUNS), "table1.png")


@dataclass(frozen=True)
class PaperConfig:
    """Everything the reproduction depends on; the defaults are the ones the published figures use."""

    seed: int = 0
    """Seed of every track and every sensor's noise."""
    seconds: float = 12.0
    """Length of each run, s."""
    settle_seconds: float = 4.0
    """Start of the averaging interval, s (after ramp, filter start-up and one full window)."""
    ramp_seconds: float = 1.0
    """Torque ramp, s."""
    repeats: int = 3
    """Independent runs (track and noise) per curve; Table 1 averages them."""
    speed: float = 20.0
    """Initial forward speed, m/s, and the filters' design speed."""
    track: str = "fra4"
    """Alignment spectrum of the track, and of the filters' process noise."""
    saturation_ratio: float = SATURATION_RATIO
    """Traction as a fraction of peak adhesion in the saturation-region runs."""
    linear_ratio: float = 0.1
    """Traction as a fraction of peak adhesion in the linear-region run of C_A."""
    filter3: str = "C_D"
    """Design curve of filter 3 (C_D, per the paper's text and Fig. 8; C_H per its Table 1)."""
    window: float = 1.0
    """Moving window of the residuals, s."""
    band_limit: float | None = DEFAULT_BAND_LIMIT
    """Band limit of the residuals, Hz (None: raw innovations)."""
    hold_speed: bool = False
    """Hold the forward speed constant (a constant-speed study) instead of letting the traction accelerate."""
    time_step: float = 1e-3
    """Plant step and sensor sample interval, s."""

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"seed must be a non-negative integer, got {self.seed!r}")
        if not (0.0 <= self.ramp_seconds < self.settle_seconds < self.seconds):
            raise ParameterError("need 0 <= ramp_seconds < settle_seconds < seconds, got "
                                 f"{self.ramp_seconds}, {self.settle_seconds}, {self.seconds}")
        if isinstance(self.repeats, bool) or not isinstance(self.repeats, int) or self.repeats < 1:
            raise ParameterError(f"repeats must be a positive integer, got {self.repeats!r}")
        for name in ("saturation_ratio", "linear_ratio"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ParameterError(f"{name} must lie in [0, 1), got {getattr(self, name)!r}")
        creep_curve(self.filter3)


@dataclass(frozen=True, eq=False)
class PaperResult:
    """Table 1 (curve -> four mean residuals), the figure runs' mean residuals and time histories."""

    config: PaperConfig
    labels: tuple[str, ...]
    table1: dict[str, list[float]]
    figures: dict[str, list[float]]
    time: np.ndarray
    histories: dict[str, np.ndarray]  # figure key -> residuals (n, F) of the first repeat
    alternative_table1: dict[str, list[float]]  # the same runs seen by the bank with the other filter 3

    def best_filter(self, key: str) -> int:
        """1-based number of the filter with the smallest mean residual for a Table 1 curve or figure key."""
        values = self.table1[key] if key in self.table1 else self.figures[key]
        return int(np.argmin(values)) + 1


def _runs(config: PaperConfig) -> list[tuple[str, str, float]]:
    """(key, curve, traction ratio) of every distinct run: each Table 1 curve at saturation, C_A linear."""
    runs = [(f"{name}_saturation", name, config.saturation_ratio) for name in PAPER_CURVES]
    return runs + [("C_A_linear", "C_A", config.linear_ratio)]


def simulate_measurements(config: PaperConfig, curves: list[CreepCurve], ratios: list[float],
                          params: WheelsetParams) -> np.ndarray:
    """Gyro and accelerometer samples (n, B, 2) of a batch of runs, one per (curve, ratio), all seeded."""
    batch = len(curves)
    seeds = np.random.SeedSequence(config.seed).spawn(2 * batch)
    length = config.speed * config.seconds + 200.0
    tracks = [synthesise(alignment_spectrum(config.track), length=length, rng=np.random.default_rng(seeds[b]),
                         name=config.track) for b in range(batch)]
    plant = WheelsetPlant(params, curves, tracks, time_step=config.time_step)
    n_steps = int(round(config.seconds / config.time_step))
    time = config.time_step * np.arange(n_steps)
    torque = np.stack([ramped_torque(time, ratio, config.ramp_seconds, params, curve, config.speed)
                       for curve, ratio in zip(curves, ratios)], axis=1)
    truth = plant.step(torque, n_steps)
    measured = np.empty((n_steps, batch, 2))
    for b in range(batch):  # one generator per run, so that a run's noise does not depend on the batch
        sensors = Sensors(SensorSpec(), rng=np.random.default_rng(seeds[batch + b]))
        single = type(truth)(truth.time, truth.signals[:, b:b + 1])
        channels = sensors.measure(single, config.time_step)
        measured[:, b, 0] = channels["yaw_rate"][:, 0]
        measured[:, b, 1] = channels["lateral_accel"][:, 0]
    return measured


def reproduce(config: PaperConfig = PaperConfig()) -> PaperResult:
    """Run every curve of Table 1 at saturation and C_A in its linear region; return tables and histories."""
    params = WheelsetParams(speed=config.speed)
    if config.hold_speed:
        params = params.replace(vehicle_mass=HELD_SPEED_VEHICLE_MASS)
    runs = _runs(config) * config.repeats
    curves = [creep_curve(curve) for _, curve, _ in runs]
    measured = simulate_measurements(config, curves, [ratio for _, _, ratio in runs], params)
    setup = BankSetup(params=WheelsetParams(speed=config.speed), speed=config.speed,
                      sample_time=config.time_step, track=config.track)
    alternative = "C_H" if config.filter3 != "C_H" else "C_D"
    # filters are independent, so one bank holds both choices of filter 3: columns 0-3, and 4 for the other
    designs = (*paper_designs(config.filter3), paper_designs(alternative)[2])
    bank = FilterBank(design_bank(designs, setup), batch_size=len(runs), window=config.window,
                      band_limit=config.band_limit)
    residuals = bank.run(measured).residuals
    settled = residuals[int(round(config.settle_seconds / config.time_step)):]
    per_run = settled.mean(axis=0).reshape(config.repeats, -1, bank.n_filters).mean(axis=0)  # (runs, 5)
    chosen, other = [0, 1, 2, 3], [0, 1, 4, 3]
    keys = [key for key, _, _ in _runs(config)]
    table1 = {name: per_run[keys.index(f"{name}_saturation"), chosen].tolist() for name in PAPER_CURVES}
    figures = {key: per_run[keys.index(key), chosen].tolist() for key, _, _, _ in FIGURE_RUNS}
    alternative_table1 = {name: per_run[keys.index(f"{name}_saturation"), other].tolist() for name in PAPER_CURVES}
    histories = {key: residuals[:, keys.index(key)][:, chosen] for key, _, _, _ in FIGURE_RUNS}
    labels = bank.labels[:4]
    time = config.time_step * np.arange(measured.shape[0])
    return PaperResult(config, labels, table1, figures, time, histories, alternative_table1)


def table1_markdown(result: PaperResult) -> str:
    """Table 1 as markdown: our residuals beside the paper's, and the filter with the smallest residual."""
    lines = ["| curve | peak mu | filter 1 | filter 2 | filter 3 | filter 4 | best | paper (1 / 2 / 3 / 4) |",
             "|---|---|---|---|---|---|---|---|"]
    for name, values in result.table1.items():
        peak = creep_curve(name).peak_adhesion(result.config.speed)
        cells = " | ".join(f"{v:.3f}" for v in values)
        lines.append(f"| {name} | {peak:.2f} | {cells} | {result.best_filter(name)} | "
                     f"{' / '.join(PAPER_TABLE1[name])} |")
    return "\n".join(lines)


def write_outputs(result: PaperResult, out: Path, plots: bool = True) -> list[Path]:
    """table1.json, figures.json, table1.md, summary.json and (``plots``) fig6-9.png, table1.png in ``out``
    (plain writes into the folder: ``python -m wheelrail_env paper`` gives it a fresh temporary folder that it
    swaps in whole, :func:`wheelrail_env._output.output_folder`)."""
    out.mkdir(parents=True, exist_ok=True)
    written = []

    def dump(name: str, payload: object) -> None:
        path = out / name
        with naming(path):
            path.write_text(json.dumps(payload, indent=2) + "\n")
        written.append(path)

    dump("table1.json", result.table1)
    dump("figures.json", result.figures)
    alternative = "C_H" if result.config.filter3 != "C_H" else "C_D"
    dump(f"table1_filter3_{alternative}.json", result.alternative_table1)
    best = {key: result.best_filter(key) for key in [*result.table1, *result.figures]}
    dump("summary.json", {"config": asdict(result.config), "labels": list(result.labels), "best_filter": best})
    markdown = out / "table1.md"
    with naming(markdown):
        markdown.write_text(table1_markdown(result) + "\n")
    written.append(markdown)
    if plots:
        from .plotting import plot_paper_figure, plot_table1  # matplotlib only when figures are wanted

        for key, curve, region, number in FIGURE_RUNS:
            path = out / f"fig{number}_{key}.png"
            with naming(path):
                plot_paper_figure(result.time, result.histories[key], result.labels,
                                  f"Fig. {number}: residuals at the {region} region of {curve}", path,
                                  result.config.settle_seconds)
            written.append(path)
        path = out / "table1.png"
        with naming(path):
            plot_table1(result.table1, result.labels, path)
        written.append(path)
    return written
