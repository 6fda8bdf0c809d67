"""Wheel-slip protection baselines on TractionControl, the marks a learned policy has to beat.

* :class:`FullTorque`: no protection, the driver's whole demand all the time.
* :class:`ReactiveWSP`: the conventional cut-and-reapply scheme (as the drive's own protection in
  AdhesionEstimation, fleet.py, but at the agent's decision rate): when the axle's creepage measured against
  the speed reference (the mean of the two wheels' creepage features) exceeds ``threshold``, the allowed
  fraction of the demand is multiplied by ``cut``; otherwise it recovers by ``recovery`` per second.
* :class:`OracleWSP`: knows the true creep curve of the rail the next interval runs on
  (``info["upcoming_peak_adhesion"]``, which changes at a patch boundary before any sensor could tell) and
  asks for ``margin`` times its peak adhesion whenever the demand is higher: a protection that never has to
  find the peak, the mark of what knowing the rail is worth.

All three are fixed rules: they are built, not trained (train.py writes their folder so that they load like
any other agent).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from wheelrail_env.envs.config import ADHESION_REFERENCE

from .base import Agent, AgentError, as_batch, episode_mask

#: Share of the true peak adhesion the oracle asks for at most, -. Measured on 64 validation episodes (training
#: conditions): 0.97 -> 48 slip events (the lateral creepage and the yaw oscillation of the wheelset take their
#: share of the adhesion, and past the peak the falling friction runs away), 0.90 -> 2, 0.80 -> 0.
ORACLE_MARGIN = 0.85
_DRIVE_FEATURES = ("creepage_left_percent", "creepage_right_percent", "demand_ratio")


class _Rule(Agent):
    task = "traction"
    needs_training = False

    def __init__(self, feature_names: tuple[str, ...]) -> None:
        super().__init__(feature_names)
        missing = [name for name in _DRIVE_FEATURES if name not in self.feature_names]
        if missing:
            raise AgentError(f"{self.kind} reads the drive's features; the observation lacks {missing}")
        self._left, self._right, self._demand = (self.feature_names.index(n) for n in _DRIVE_FEATURES)

    @staticmethod
    def _action(multiplier: np.ndarray) -> np.ndarray:
        """Actions (B, 1) in [-1, 1] for demand multipliers in [0, 1]."""
        return (2.0 * np.clip(multiplier, 0.0, 1.0) - 1.0).astype(np.float32).reshape(-1, 1)


class FullTorque(_Rule):
    """The driver's whole demand, always (no protection)."""

    kind = "full-torque"

    def predict(self, observation: Any, *, episode_start: Any = None,
                info: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        values, single = as_batch(observation, self.n_features)
        actions = self._action(np.ones(len(values)))
        return actions[0] if single else actions


class ReactiveWSP(_Rule):
    """Cut-and-reapply protection on the measured axle creepage (see the module docstring)."""

    kind = "reactive-wsp"

    def __init__(self, feature_names: tuple[str, ...], threshold: float = 0.03, cut: float = 0.5,
                 recovery: float = 0.5, decision_interval: float = 0.1) -> None:
        super().__init__(feature_names)
        if not (threshold > 0 and 0 <= cut < 1 and recovery > 0 and decision_interval > 0):
            raise AgentError("reactive WSP needs threshold > 0, 0 <= cut < 1, recovery > 0, decision_interval > 0")
        self.threshold, self.cut, self.recovery = float(threshold), float(cut), float(recovery)
        self.decision_interval = float(decision_interval)
        self._limit = np.ones(0)

    def predict(self, observation: Any, *, episode_start: Any = None,
                info: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        values, single = as_batch(observation, self.n_features)
        start = episode_mask(episode_start, len(values))
        if self._limit.shape != (len(values),):
            self._limit = np.ones(len(values))
        self._limit[start] = 1.0
        axle = np.abs(0.5 * (values[:, self._left] + values[:, self._right])) / 100.0
        slipping = axle > self.threshold
        self._limit = np.where(slipping, self._limit * self.cut,
                               np.minimum(1.0, self._limit + self.recovery * self.decision_interval))
        actions = self._action(self._limit)
        return actions[0] if single else actions

    def settings(self) -> dict[str, Any]:
        return {"threshold": self.threshold, "cut": self.cut, "recovery": self.recovery,
                "decision_interval": self.decision_interval}


class OracleWSP(_Rule):
    """Asks for at most ``margin`` x the true peak adhesion (see the module docstring)."""

    kind = "oracle-wsp"

    def __init__(self, feature_names: tuple[str, ...], margin: float = ORACLE_MARGIN) -> None:
        super().__init__(feature_names)
        if not 0 < margin <= 1:
            raise AgentError(f"the oracle's margin must lie in (0, 1], got {margin!r}")
        self.margin = float(margin)

    def predict(self, observation: Any, *, episode_start: Any = None,
                info: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        values, single = as_batch(observation, self.n_features)
        if info is None or "upcoming_peak_adhesion" not in info:
            raise AgentError("the oracle needs the environment's info (its upcoming_peak_adhesion, the truth)")
        peak = np.asarray(info["upcoming_peak_adhesion"], dtype=np.float64).reshape(-1)
        demand = np.abs(values[:, self._demand]) * ADHESION_REFERENCE
        multiplier = np.where(demand > 0, np.minimum(1.0, self.margin * peak / np.maximum(demand, 1e-12)), 1.0)
        actions = self._action(multiplier)
        return actions[0] if single else actions

    def settings(self) -> dict[str, Any]:
        return {"margin": self.margin}
