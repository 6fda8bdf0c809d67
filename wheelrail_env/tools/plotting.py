"""PNG figures: a simulation run, and the paper's residual figures (matplotlib, headless Agg backend)."""

from __future__ import annotations

from pathlib import Path

try:
    import matplotlib
except ModuleNotFoundError as error:  # an optional dependency: the plot extra
    raise ModuleNotFoundError('the figures need matplotlib: pip install "wheelrail[plot]", or pass --no-plot',
                              name="matplotlib") from error

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402 - the backend must be chosen first
import numpy as np  # noqa: E402

from .simulate import SimulationRecord  # noqa: E402


def plot_simulation(record: SimulationRecord, path: Path) -> None:
    """Sensor signals over time, and the operating point travelling along the creep curve."""
    time = record.time
    figure, axes = plt.subplots(3, 2, figsize=(12, 9), constrained_layout=True)
    title = (f"{record.curve.name}: traction {record.config.traction:.0%} of peak, "
             f"{record.config.speed:g} m/s start, track {record.config.track}, seed {record.config.seed}")
    figure.suptitle(title)

    panels = [
        (axes[0, 0], "yaw_rate", "yaw rate (rad/s)"),
        (axes[1, 0], "lateral_accel", "lateral acceleration (m/s$^2$)"),
    ]
    for axis, name, label in panels:
        axis.plot(time, record.measured[name][:, 0], lw=0.4, color="0.65", label="measured")
        axis.plot(time, record.signal(name), lw=0.8, color="C0", label="true")
        axis.set_ylabel(label)
        axis.legend(loc="upper right", fontsize=8)

    rolling = record.signal("speed") / record.params.wheel_radius
    axis = axes[2, 0]
    axis.plot(time, record.measured["omega_left"][:, 0] - rolling, lw=0.5, label="left wheel")
    axis.plot(time, record.measured["omega_right"][:, 0] - rolling, lw=0.5, label="right wheel")
    axis.set_ylabel("wheel speed - v/r$_o$ (rad/s)")
    axis.set_xlabel("time (s)")
    axis.legend(loc="upper left", fontsize=8)

    axis = axes[0, 1]
    axis.plot(time, record.torque / 1e3, color="C3", label="torque (kN m)")
    axis.plot(time, record.measured["tractive_force"][:, 0] / 1e3, lw=0.5, color="C2",
              label="tractive force, measured (kN)")
    axis.set_ylabel("kN m / kN")
    axis.legend(loc="lower right", fontsize=8)

    axis = axes[1, 1]
    axis.plot(time, record.signal("speed"), color="C4")
    axis.set_ylabel("forward speed (m/s)")

    axis = axes[2, 1]
    peak_creepage, peak_adhesion = record.curve.peak(record.config.speed)
    creepage = 0.5 * (record.signal("creepage_left") + record.signal("creepage_right"))
    grid = np.linspace(0.0, max(4.0 * peak_creepage, 1.2 * float(np.max(np.abs(creepage)))), 400)
    axis.plot(grid, record.curve.adhesion(grid, record.config.speed), color="k", label="creep curve")
    used = record.signal("tractive_force") / (2.0 * record.params.normal_load)
    axis.scatter(creepage[::20], used[::20], s=2, c=time[::20], cmap="viridis", label="operating point")
    axis.axvline(peak_creepage, ls=":", color="0.5")
    axis.set_xlabel("longitudinal creepage (-)")
    axis.set_ylabel("adhesion coefficient (-)")
    axis.set_title(f"peak {peak_adhesion:.3f} at creepage {peak_creepage:.4f}", fontsize=9)
    axis.legend(loc="lower right", fontsize=8)

    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_paper_figure(time: np.ndarray, residuals: np.ndarray, labels: tuple[str, ...], title: str, path: Path,
                      settle_seconds: float) -> None:
    """One of the paper's Figs. 6-9: each filter's normalised RMS residual over time."""
    figure, axis = plt.subplots(figsize=(9, 4.5), constrained_layout=True)
    for index, label in enumerate(labels):
        axis.plot(time, residuals[:, index], lw=1.0, label=label)
    axis.axvspan(0.0, settle_seconds, color="0.92", label="settling (not averaged)")
    axis.set_xlabel("time (s)")
    axis.set_ylabel("normalised RMS residual (-)")
    axis.set_ylim(bottom=0.0)
    axis.set_title(title)
    axis.legend(loc="upper right", fontsize=8, ncol=3)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_table1(table: dict[str, list[float]], labels: tuple[str, ...], path: Path) -> None:
    """Table 1 as grouped bars: mean residual of each filter for each curve."""
    names = list(table)
    values = np.array([table[name] for name in names])
    figure, axis = plt.subplots(figsize=(10, 4.5), constrained_layout=True)
    width = 0.8 / len(labels)
    for index, label in enumerate(labels):
        axis.bar(np.arange(len(names)) + (index - (len(labels) - 1) / 2) * width, values[:, index], width,
                 label=label)
    axis.set_xticks(np.arange(len(names)), names)
    axis.set_ylabel("mean normalised RMS residual (-)")
    axis.set_title("Table 1: residual of each filter at the saturation region of each curve")
    axis.legend(fontsize=8)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_episode(record, path: Path) -> None:
    """An environment episode: residuals over time on the patches' rail, peak adhesion and the action,
    traction and creepage with the operating region."""
    truth = record.truth
    time = truth["time"]
    figure, axes = plt.subplots(3, 1, figsize=(13, 9), sharex=True, constrained_layout=True)
    figure.suptitle(f"{record.env_id}, seed {record.seed}: total reward {record.rewards.sum():.1f}")
    changes = [0, *np.flatnonzero(truth["condition"][1:] != truth["condition"][:-1]) + 1]
    for axis in axes:
        for first, last in zip(changes, [*changes[1:], len(time)]):
            axis.axvspan(time[first], time[min(last, len(time) - 1)], alpha=0.08,
                         color=f"C{changes.index(first) % 10}")
    for index in range(truth["residuals"].shape[1]):
        axes[0].plot(time, truth["residuals"][:, index], lw=1.0, label=f"filter {index + 1}")
    axes[0].set_ylim(0.0, min(2.0, float(np.max(truth["residuals"])) * 1.05))
    axes[0].set_ylabel("normalised RMS residual")
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    for first in changes:
        axes[0].text(time[first], axes[0].get_ylim()[1] * 0.92, f" {truth['condition'][first]}", fontsize=8)

    axes[1].step(time, truth["peak_adhesion"], where="post", color="k", label="true peak adhesion")
    if record.actions.ndim == 1 and np.issubdtype(record.actions.dtype, np.integer):
        axes[1].step(time, truth["adhesion_class"], where="post", color="C2", lw=0.8, label="true class")
        axes[1].plot(time, record.actions, ".", ms=3, color="C1", label="action (class)")
        axes[1].set_ylabel("adhesion / class index")
    else:
        axes[1].set_ylabel("peak adhesion")
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)

    axes[2].plot(time, truth["utilisation"], color="C0", label="utilisation (adhesion used / peak)")
    axes[2].plot(time, 100.0 * np.abs(truth["creepage"]), color="C3", label="|creepage| (%)")
    slipping = truth["region"] == "slip"
    axes[2].plot(time[slipping], np.zeros(slipping.sum()), "|", color="C3", ms=8, label="slip region")
    axes[2].set_ylim(0.0, 3.0)
    axes[2].set_xlabel("time (s)")
    if axes[2].get_legend_handles_labels()[0]:
        axes[2].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    figure.savefig(path, dpi=100)
    plt.close(figure)


#: Most points a timeline draws; longer series are decimated for the figure only.
TIMELINE_POINTS = 20_000


def _shade(axis, time: np.ndarray, mask: np.ndarray, color: str, label: str | None) -> None:
    """Shade the stretches where ``mask`` holds, one artist however many stretches there are."""
    if mask.any():
        axis.fill_between(time, 0.0, 1.0, where=mask, step="mid", transform=axis.get_xaxis_transform(),
                          color=color, alpha=0.35, lw=0.0, label=label)


def plot_estimate(series, stretches, path: Path, title: str) -> None:
    """An estimate timeline (estimate.EstimateSeries): the IMM's model probabilities stacked, the peak-adhesion
    median with its one-sigma band and the threshold, and P(peak < threshold); samples without an estimate
    shaded grey, gaps and dropped samples orange, low-adhesion stretches red."""
    duration = float(series.time[-1] - series.time[0]) if len(series) > 1 else 0.0
    if len(series) > TIMELINE_POINTS:
        series = series.decimate(duration / TIMELINE_POINTS)
    time = series.time
    figure, axes = plt.subplots(3, 1, figsize=(12, 8.5), sharex=True, constrained_layout=True)
    figure.suptitle(title)
    no_estimate = ~series.has_estimate
    missing = series.flag("gap") | series.flag("dropped")
    low = np.zeros(len(series), dtype=bool)
    for stretch in stretches:
        low |= (time >= stretch.start) & (time < stretch.end)
    for index, axis in enumerate(axes):
        _shade(axis, time, series.flag("warming_up") & ~no_estimate, "0.88",
               "warming up (window filling)" if index == 0 else None)
        _shade(axis, time, no_estimate, "0.6", "no estimate (standstill, no speed)" if index == 0 else None)
        _shade(axis, time, missing, "C1", "gap / dropped samples" if index == 0 else None)
    _shade(axes[2], time, low, "C3", "low-adhesion stretch")

    probabilities = np.nan_to_num(series.probabilities)
    labels = [f"{label}: {design}" for label, design in zip(series.labels, series.designs)]
    axes[0].stackplot(time, probabilities.T, labels=labels, alpha=0.85)
    axes[0].set_ylim(0.0, 1.0)
    axes[0].set_ylabel("model probability (IMM)")
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)

    axes[1].fill_between(time, series.peak_low, series.peak_high, color="C0", alpha=0.3, lw=0.0,
                         label="one-sigma band")
    axes[1].plot(time, series.peak, color="C0", lw=1.0, label="median")
    axes[1].axhline(series.threshold, color="C3", ls="--", lw=1.0, label=f"{series.threshold:.2f}")
    if np.any(np.isfinite(series.peak)):
        axes[1].set_yscale("log")
    axes[1].set_ylabel("peak adhesion estimate (-)")
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)

    axes[2].plot(time, series.probability_below, color="C3", lw=1.0)
    axes[2].axhline(0.5, color="0.4", ls=":", lw=0.8)
    axes[2].set_ylim(0.0, 1.0)
    axes[2].set_ylabel(f"P(peak < {series.threshold:.2f})")
    axes[2].set_xlabel("time (s)")
    if axes[2].get_legend_handles_labels()[0]:
        axes[2].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    figure.savefig(path, dpi=100)
    plt.close(figure)
