"""Frames of the environments' ``render_mode="rgb_array"``: residual bars, the creep curve with the operating
point, and the true against the estimated adhesion class (matplotlib, on a Figure of its own: no pyplot)."""

from __future__ import annotations

import numpy as np

from .._figure import subplots
from .fleet import WheelsetFleet

#: Frame size, pixels (width, height).
FRAME_SIZE = (960, 320)
_DPI = 80


def render_frame(fleet: WheelsetFleet, row: int, class_names: tuple[str, ...], estimate: int | None) -> np.ndarray:
    """An (height, width, 3) uint8 image of wheelset ``row``'s latest decision interval."""
    last = fleet.last
    curve = fleet.summary_curves[row]
    assert curve is not None, f"wheelset {row} has not been started"  # start() sets its summary's curve
    figure, axes = subplots(1, 3, figsize=(FRAME_SIZE[0] / _DPI, FRAME_SIZE[1] / _DPI), dpi=_DPI,
                                constrained_layout=True)
    residuals = last.residuals[row]
    labels = fleet.bank.labels
    best = int(np.argmin(residuals))
    axes[0].bar(range(len(residuals)), residuals, color=["C2" if k == best else "C0" for k in range(len(residuals))])
    axes[0].set_xticks(range(len(residuals)), [label.replace("filter ", "F") for label in labels])
    axes[0].set_ylim(0.0, max(1.0, float(residuals.max()) * 1.1))
    axes[0].set_title("residuals (normalised RMS)")

    speed = float(last.speed[row])
    peak_creepage, peak_adhesion = curve.peak_on_grid(speed)
    creepage = np.linspace(0.0, 5.0 * peak_creepage, 200)
    axes[1].plot(100.0 * creepage, curve.adhesion(creepage, speed), color="C0")
    axes[1].plot(100.0 * abs(last.creepage[row]), abs(last.adhesion_used[row]), "o", color="C3")
    axes[1].set_xlabel("creepage (%)")
    axes[1].set_ylabel("adhesion")
    axes[1].set_title(f"{curve.name} (peak {peak_adhesion:.2f}) at {speed:.1f} m/s")

    true_class = int(last.adhesion_class[row])
    positions = np.arange(len(class_names))
    axes[2].barh(positions, [1.0 if k == true_class else 0.0 for k in positions], color="C2", label="true")
    if estimate is not None:
        axes[2].barh(positions, [0.5 if k == estimate else 0.0 for k in positions], color="C1", label="estimated")
    axes[2].set_yticks(positions, class_names)
    axes[2].set_xticks([])
    axes[2].legend(loc="lower right", fontsize=8)
    axes[2].set_title(f"adhesion class, t = {last.time[row]:.1f} s")
    figure.canvas.draw()
    frame = np.asarray(figure.canvas.buffer_rgba())[:, :, :3].copy()
    return frame
