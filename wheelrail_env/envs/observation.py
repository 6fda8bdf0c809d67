"""The observation both environments share: the bank's residual vector, plus what a train measures.

Features, in order (float32; bounds are those of the Box space, values are clipped into them):

==========================  ===================  ==============================================================
name                        bounds               meaning
==========================  ===================  ==============================================================
residual_1 .. residual_4    [0, ceiling]         normalised RMS residual of filters 1-4 at the decision (-)
torque_ratio                [-1, 1]              mean applied torque / (2 N r_o 0.5): as adhesion, over 0.5
creepage_left_percent       [-100, 100]          100 (r_o omega_L / v_ref - 1) from wheel speed and speed ref.
creepage_right_percent      [-100, 100]          the same for the right (driven) wheel
speed_ratio                 [0, 1]               speed reference / 100 m/s
demand_ratio (traction)     [-1, 1]              the driver's demand as adhesion, over 0.5
command (traction)          [0, 1]               the multiplier of the demand in force (the last command)
previous_class_0 .. _3      [0, 1]               one-hot class answered at the previous decision (all zero
                                                 before the first); AdhesionEstimation with
                                                 ``observe_previous_estimate=True`` only
==========================  ===================  ==============================================================

``observation="residuals"`` keeps only the residuals; ``"residuals+measured"`` (the default, see
docs/environments.md for the measurement that chose it) adds the next four. TractionControl always has all
but the previous answer, which its command already is.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ..physics.params import MAX_SPEED
from .config import ADHESION_REFERENCE, EnvConfig
from .fleet import StepSummary

RESIDUAL_NAMES = ("residual_1", "residual_2", "residual_3", "residual_4")
MEASURED_NAMES = ("torque_ratio", "creepage_left_percent", "creepage_right_percent", "speed_ratio")
DRIVE_NAMES = ("demand_ratio", "command")
_BOUNDS = {"torque_ratio": (-1.0, 1.0), "creepage_left_percent": (-100.0, 100.0),
           "creepage_right_percent": (-100.0, 100.0), "speed_ratio": (0.0, 1.0), "demand_ratio": (-1.0, 1.0),
           "command": (0.0, 1.0)}


#: Prefix of the one-hot previous-answer features (``previous_class_0`` ..).
PREVIOUS_PREFIX = "previous_class_"


def previous_names(n_classes: int) -> tuple[str, ...]:
    """Names of the one-hot previous-answer features of ``n_classes`` classes."""
    return tuple(f"{PREVIOUS_PREFIX}{k}" for k in range(n_classes))


def observation_names(config: EnvConfig, drive: bool = False) -> tuple[str, ...]:
    """Names of the observation's features for ``config``; ``drive`` adds TractionControl's two."""
    names: tuple[str, ...] = RESIDUAL_NAMES
    if drive or config.observation == "residuals+measured":
        names = names + MEASURED_NAMES
    if drive:
        return names + DRIVE_NAMES
    return names + previous_names(config.n_classes) if config.observe_previous_estimate else names


def previous_one_hot(previous: np.ndarray, n_classes: int) -> np.ndarray:
    """(B, n_classes) float32 one-hot of previous answers (B,) int; a row of -1 (no answer yet) is all zero."""
    previous = np.asarray(previous, dtype=np.int64)
    return (previous[:, None] == np.arange(n_classes)[None, :]).astype(np.float32)


def observation_bounds(config: EnvConfig, drive: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float32 bounds of one observation, from the module's table."""
    names = observation_names(config, drive)
    bounds = {**_BOUNDS, **{name: (0.0, 1.0) for name in previous_names(config.n_classes)}}
    low = np.array([0.0 if n in RESIDUAL_NAMES else bounds[n][0] for n in names], dtype=np.float32)
    high = np.array([config.residual_ceiling if n in RESIDUAL_NAMES else bounds[n][1] for n in names],
                    dtype=np.float32)
    return low, high


def observation_space(config: EnvConfig, drive: bool = False) -> spaces.Box:
    """The Box of one observation (float32, bounds of the module's table)."""
    low, high = observation_bounds(config, drive)
    return spaces.Box(low=low, high=high, dtype=np.float32)


def build_observations(summary: StepSummary, config: EnvConfig, bounds: tuple[np.ndarray, np.ndarray],
                       drive: bool = False) -> np.ndarray:
    """(B, n_features) float32 observations of every wheelset of a fleet's latest summary, clipped to
    ``bounds`` (observation_bounds)."""
    normal_load, radius = config.plant_params.normal_load, config.plant_params.wheel_radius
    columns = [summary.residuals]
    if drive or config.observation == "residuals+measured":
        columns += [(summary.torque / (2.0 * normal_load * radius * ADHESION_REFERENCE))[:, None],
                    100.0 * summary.measured_creepage, (summary.measured_speed / MAX_SPEED)[:, None]]
    if drive:
        columns += [(summary.demand / ADHESION_REFERENCE)[:, None], summary.multiplier[:, None]]
    elif config.observe_previous_estimate:
        columns.append(previous_one_hot(summary.previous_estimate, config.n_classes))
    return np.clip(np.concatenate(columns, axis=1), bounds[0], bounds[1]).astype(np.float32)
