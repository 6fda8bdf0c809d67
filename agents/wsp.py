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
* :class:`PeakOracleWSP`: the best achievable. It knows the rail as OracleWSP does and also reads the true
  traction creepage of the interval just run (``info["creepage"]`` against ``info["peak_creepage"]``): it asks
  for ``min(demand, g x peak)``, where the share ``g`` of the peak is a feedback on the true creepage that holds
  it at ``creep_target`` (1.25) peak creepages whenever the rail, not the driver, limits the force: where the
  longitudinal force is largest once the lateral creepage has taken its share (see the class).

The rules read magnitudes only (demand, creepage), so each protects in braking (BrakingControl,
``mode="braking"``) as in traction.

All four are fixed rules: they are built, not trained (train.py writes their folder so that they load like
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


def cut_and_reapply(limit: np.ndarray, applied: np.ndarray, creepage: np.ndarray, threshold: float, cut: float,
                    recovery: float, decision_interval: float) -> np.ndarray:
    """The next limit on the demand multiplier, [0, 1] (B,), of a cut-and-reapply protection: where the measured
    creepage (-, B) passes ``threshold``, ``cut`` times the lower of the limit and the multiplier applied at the
    previous decision (the limit itself for :class:`ReactiveWSP`, whose limit is its command); elsewhere the
    limit raised by ``recovery`` (1/s) x ``decision_interval`` (s), up to 1."""
    return np.where(creepage > threshold, cut * np.minimum(limit, applied),
                    np.minimum(1.0, limit + recovery * decision_interval))


class _Rule(Agent):
    task = "traction"
    needs_training = False
    #: Time between decisions the rule's rates assume, s (None: a rule without rates).
    decision_interval: float | None = None

    def __init__(self, feature_names: tuple[str, ...]) -> None:
        super().__init__(feature_names)
        missing = [name for name in _DRIVE_FEATURES if name not in self.feature_names]
        if missing:
            raise AgentError(f"{self.kind} reads the drive's features; the observation lacks {missing}")
        self._left, self._right, self._demand = (self.feature_names.index(n) for n in _DRIVE_FEATURES)

    @property
    def required_env_options(self) -> dict[str, Any]:
        """The decision interval its rates assume, where it has rates: a saved rule evaluated on an environment
        deciding at another rate would recover at another speed than it was set for."""
        options = super().required_env_options
        return options if self.decision_interval is None else {**options, "decision_interval": self.decision_interval}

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
    decision_interval: float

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
        self._limit = cut_and_reapply(self._limit, self._limit, axle, self.threshold, self.cut, self.recovery,
                                      self.decision_interval)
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


#: PeakOracleWSP's settings (see the class): the traction creepage it holds, as a multiple of the rail's peak
#: creepage; its share of the peak at an episode's start; its integral gain (share of the peak per decision and
#: per peak creepage of error); the factor on the share when the creepage runs away; the lowest share; the
#: creepage, in peak creepages, that counts as running away. Chosen on 64 validation episodes of the training
#: conditions (seeds 1,000,000-1,000,063; paper and realistic wheelsets, traction and braking), never on a
#: held-out curve. Holding 1.0 peak creepage delivered 0.938 of the best possible (paper, traction), 1.25 gave
#: 0.956-0.961 with no slip event in any of the four settings, 1.5 gave 0.959-0.965 but 4 slide events of 64
#: braking, 1.75 one slip in traction; a gain of 0.02 gave 0.953 (1.5 peak creepages), 0.05 0.960.
PEAK_CREEP_TARGET = 1.25
PEAK_START = 0.85
PEAK_GAIN = 0.05
PEAK_CUT = 0.9
PEAK_FLOOR = 0.5
PEAK_RUNAWAY = 3.0


class PeakOracleWSP(_Rule):
    """The best a protection can do: the true peak of the rail ahead, held at the creepage of the most force.

    Every decision it asks for the adhesion ``min(|demand|, g peak)`` (the multiplier ``min(1, g peak /
    |demand|)``, as :class:`OracleWSP` with ``margin = g``), with ``peak = info["upcoming_peak_adhesion"]``. The
    share ``g`` is a feedback on the truth of the interval just run, ``r = |info["creepage"]| /
    info["peak_creepage"]`` (the traction creepage, both wheels' mean, over the rail's peak creepage):

    * ``r > runaway`` (the wheel runs away past the peak): ``g <- max(floor, cut g)``;
    * otherwise, if the last command was limited by the rail (``g peak < |demand|``):
      ``g <- clip(g + gain (creep_target - r), floor, 1)``, an integral action that drives the creepage to
      ``creep_target`` peak creepages; a command limited by the driver leaves ``g`` as it is (no wind-up);
    * ``g = start`` at an episode's start.

    Why not the peak creepage itself (``creep_target = 1``)? The wheelset also creeps laterally and in yaw,
    which takes its share of the contact's adhesion (the resultant creepage saturates, not the longitudinal
    one), so the longitudinal force keeps rising past the curve's longitudinal peak creepage: holding 1.0
    delivered 0.938 of the best possible, 1.25 0.956 (validation, paper wheelset, traction). And a feed-forward
    at the whole peak (``g = 1``) slips: OracleWSP with a margin of 0.97 slipped in 48 of 64 episodes.

    What it cannot do: it acts once a decision interval (0.1 s) on the interval's mean creepage, while a wheel
    that runs away reaches the slip limit within about a tenth of a second, so it holds the creepage with a
    margin below the runaway rather than on the edge; it knows a new rail's peak before the patch starts
    (``upcoming_peak_adhesion``) but learns the new rail's lateral share only from the creepage it causes; and
    it never asks for more than the demand. It is the best achievable *with one command every 0.1 s and this
    feedback*, the mark a learned protection is measured against, not a proof that nothing does better.
    """

    kind = "peak-oracle-wsp"

    def __init__(self, feature_names: tuple[str, ...], creep_target: float = PEAK_CREEP_TARGET,
                 start: float = PEAK_START, gain: float = PEAK_GAIN, cut: float = PEAK_CUT,
                 floor: float = PEAK_FLOOR, runaway: float = PEAK_RUNAWAY) -> None:
        super().__init__(feature_names)
        if not (0 < creep_target < runaway and 0 < floor <= start <= 1 and gain >= 0 and 0 < cut <= 1):
            raise AgentError("the peak oracle needs 0 < creep_target < runaway, 0 < floor <= start <= 1, gain >= 0 "
                             f"and 0 < cut <= 1; got creep_target={creep_target!r}, runaway={runaway!r}, "
                             f"start={start!r}, floor={floor!r}, gain={gain!r}, cut={cut!r}")
        self.creep_target, self.start, self.gain = float(creep_target), float(start), float(gain)
        self.cut, self.floor, self.runaway = float(cut), float(floor), float(runaway)
        self._share = np.ones(0)
        self._limited = np.zeros(0, dtype=bool)

    def predict(self, observation: Any, *, episode_start: Any = None,
                info: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        values, single = as_batch(observation, self.n_features)
        missing = [k for k in ("upcoming_peak_adhesion", "creepage", "peak_creepage") if info is None or k not in info]
        if missing:
            raise AgentError(f"the peak oracle needs the environment's info (the truth), without {missing}")
        assert info is not None
        batch = len(values)
        start = episode_mask(episode_start, batch)
        if self._share.shape != (batch,):
            self._share, self._limited = np.full(batch, self.start), np.zeros(batch, dtype=bool)
            start = np.ones(batch, dtype=bool)
        ratio = (np.abs(np.asarray(info["creepage"], dtype=np.float64).reshape(-1))
                 / np.maximum(np.asarray(info["peak_creepage"], dtype=np.float64).reshape(-1), 1e-12))
        self._share = self.update(self._share, ratio, self._limited)
        self._share[start] = self.start
        self._limited[start] = False
        peak = np.asarray(info["upcoming_peak_adhesion"], dtype=np.float64).reshape(-1)
        demand = np.abs(values[:, self._demand]) * ADHESION_REFERENCE
        allowed = self._share * peak
        self._limited = demand > allowed
        multiplier = np.where(self._limited, allowed / np.maximum(demand, 1e-12), 1.0)
        actions = self._action(multiplier)
        return actions[0] if single else actions

    def update(self, share: np.ndarray, ratio: np.ndarray, limited: np.ndarray) -> np.ndarray:
        """The share of the peak after an interval whose creepage was ``ratio`` x the peak creepage, the last
        command having been limited by the rail where ``limited`` (the rule of the class docstring)."""
        raised = np.where(limited, np.clip(share + self.gain * (self.creep_target - ratio), self.floor, 1.0), share)
        return np.where(ratio > self.runaway, np.maximum(self.floor, self.cut * share), raised)

    def settings(self) -> dict[str, Any]:
        return {"creep_target": self.creep_target, "start": self.start, "gain": self.gain, "cut": self.cut,
                "floor": self.floor, "runaway": self.runaway}
