"""PNG figures of training and evaluation (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from wheelrail_env._figure import subplots

from .data import Episodes
from .evaluation import TractionRun


def plot_curve(curve: list[dict[str, float]], path: Path) -> None:
    """Each column of a training curve against its first column."""
    x_name = next(iter(curve[0]))
    columns = [k for k in curve[0] if k != x_name]
    figure, axes = subplots(len(columns), 1, figsize=(7, 2.2 * len(columns)), sharex=True,
                                constrained_layout=True, squeeze=False)
    x = [row[x_name] for row in curve]
    for axis, column in zip(axes[:, 0], columns):
        axis.plot(x, [row[column] for row in curve], "o-", ms=3)
        axis.set_ylabel(column.replace("_", " "), fontsize=8)
        axis.grid(alpha=0.3)
    axes[-1, 0].set_xlabel(x_name.replace("_", " "))
    figure.savefig(path, dpi=100)


def plot_confusions(results: dict[str, dict[str, Any]], class_names: tuple[str, ...], path: Path) -> None:
    """Row-normalised confusion matrices, one panel per estimation agent."""
    names = list(results)
    figure, axes = subplots(1, len(names), figsize=(3.6 * len(names), 3.6), constrained_layout=True,
                                squeeze=False)
    for axis, name in zip(axes[0], names):
        counts = np.asarray(results[name]["confusion_matrix"], dtype=float)
        shares = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1)
        axis.imshow(shares, vmin=0, vmax=1, cmap="Blues")
        for (i, j), value in np.ndenumerate(shares):
            if counts[i].sum():
                axis.text(j, i, f"{value:.2f}", ha="center", va="center", fontsize=8,
                          color="white" if value > 0.5 else "black")
        axis.set_xticks(range(len(class_names)), class_names, rotation=45, ha="right", fontsize=7)
        axis.set_yticks(range(len(class_names)), class_names, fontsize=7)
        axis.set_title(f"{name}: accuracy {results[name]['accuracy']:.3f}", fontsize=9)
        axis.set_xlabel("estimate", fontsize=8)
    axes[0, 0].set_ylabel("true class (rows sum to 1)", fontsize=8)
    figure.savefig(path, dpi=110)


def pick_episode(episodes: Episodes) -> int:
    """The recorded episode with the most changes of true class (the most telling timeline)."""
    changes = (np.diff(episodes.adhesion_class, axis=1) != 0).sum(axis=1)
    return int(np.argmax(changes))


def plot_timeline(episodes: Episodes, episode: int, estimates: dict[str, np.ndarray],
                  peaks: dict[str, np.ndarray | None], class_names: tuple[str, ...], path: Path) -> None:
    """One held-out episode: true and estimated class (top), true and estimated peak adhesion (bottom)."""
    time = episodes.time[episode]
    figure, (top, bottom) = subplots(2, 1, figsize=(11, 6), sharex=True, constrained_layout=True)
    top.step(time, episodes.adhesion_class[episode], where="post", color="black", lw=2.5, label="true class")
    for index, (name, values) in enumerate(estimates.items()):
        offset = 0.08 * (index - (len(estimates) - 1) / 2)
        top.step(time, values[episode] + offset, where="post", lw=1, label=name)
    top.set_yticks(range(len(class_names)), class_names, fontsize=8)
    top.legend(fontsize=7, ncol=len(estimates) + 1, loc="upper right")
    top.set_title("held-out episode: adhesion class, true and estimated", fontsize=10)
    bottom.step(time, episodes.peak_adhesion[episode], where="post", color="black", lw=2.5, label="true peak")
    for name, peak in peaks.items():
        if peak is not None:
            bottom.plot(time, peak[episode], lw=1, label=f"{name} estimate")
    changes = np.flatnonzero(episodes.changes()[episode])
    for start in changes:
        for axis in (top, bottom):
            axis.axvline(time[start], color="grey", lw=0.6, ls=":")
        bottom.text(time[start], 0.0, episodes.condition[episode, start],
                    fontsize=7, rotation=90, va="bottom")
    bottom.text(time[0], 0.0, episodes.condition[episode, 0], fontsize=7, rotation=90, va="bottom")
    bottom.set_ylabel("peak adhesion (-)")
    bottom.set_xlabel("time (s)")
    bottom.legend(fontsize=7, loc="upper right")
    figure.savefig(path, dpi=110)


def plot_traction(runs: dict[str, TractionRun], results: dict[str, dict[str, Any]], path: Path,
                  episode: int = 0) -> None:
    """Left: utilisation and slip events per agent. Right: force delivered against the best possible over one
    episode, every agent on the same episode."""
    figure, (bars, lines) = subplots(1, 2, figsize=(13, 4.5), constrained_layout=True,
                                         gridspec_kw={"width_ratios": [1, 2]})
    names = list(runs)
    utilisation = [results[n]["utilisation"] for n in names]
    bars.bar(names, utilisation, color=[f"C{i}" for i in range(len(names))])
    for i, name in enumerate(names):
        bars.text(i, utilisation[i], f"{utilisation[i]:.2f}\n{results[name]['slip_events']} slips", ha="center",
                  va="bottom", fontsize=7)
    bars.set_ylabel("adhesion utilisation (delivered / best possible)")
    bars.set_ylim(0, max(1.1, max(utilisation) * 1.2))
    bars.tick_params(axis="x", labelrotation=30, labelsize=8)
    longest = max(runs.values(), key=lambda run: run.alive[episode].sum())  # the reference line runs longest
    time = np.arange(longest.alive.shape[1]) * longest.decision_interval
    kept = longest.alive[episode]
    lines.plot(time[kept], longest.possible[episode][kept], color="black", lw=2.5,
               label="best possible min(demand, peak)")
    for i, (name, run) in enumerate(runs.items()):
        alive = run.alive[episode]
        lines.plot(time[alive], run.delivered[episode][alive], lw=1, color=f"C{i}", label=name)
    lines.set_xlabel("time (s)")
    lines.set_ylabel("adhesion delivered F / 2N (-)")
    lines.set_title(f"held-out traction episode {episode}", fontsize=10)
    lines.legend(fontsize=7)
    figure.savefig(path, dpi=110)
