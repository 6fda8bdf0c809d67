"""An adhesion-seeking wheel-slip protection: it finds the knee of the rail's creep curve from what the drive
measures, with nothing about the rail in its settings.

The conventional protection (:class:`agents.wsp.ReactiveWSP`) waits for the wheel to slip past a fixed creepage
(3 %) and halves the command; a learned protection (ppo-wsp) learns where the training rails peak and keeps
below that, which on a rail of another shape (a soft third-body layer whose peak lies at 3-5 % creepage) leaves
much of the grip unused (issue #17: 0.742 of the best possible on the generator's held-out region against the
conventional rule's 0.802). An adhesion-optimising drive instead tracks the slope of its own operating point on
the creep curve (the adhesion-optimising or creep control of modern traction drives: Spiryagin, Lee and Yoo,
Mech. Syst. Signal Process. 22 (2008) 709-720, an observer of the optimal adhesive force; Tian, Daniel, Liu and
Meehan, Computers in Railways XIV (2014), a creep controller on Polach's model): while more torque still buys
more force the wheel is on the rising side, and where the slope collapses it is at the knee.

:class:`SeekingWSP` does that once a decision interval (0.1 s) on two measured quantities:

* the adhesion in use ``a = d x torque_ratio x ADHESION_REFERENCE`` (torque / (2 N r_o), what the drive applies;
  in the quasi-steady state of a 0.1 s interval it equals the creep force, the wheel's inertia aside);
* the axle creepage ``s = d x`` the mean of the two wheels' measured creepages (``creepage_*_percent``, against
  the speed reference, as ReactiveWSP reads them),

both signed in the demand's direction ``d = sign(demand_ratio)`` (+1 in traction, -1 in braking; where the
demand is zero, the last nonzero direction, +1 at an episode's start).

Between two decisions where the creepage rose by more than ``min_rise`` it forms the measured tangent
``da / ds`` of the torque-creepage curve, and keeps a reference tangent ``k``: the largest tangent measured
recently (forgotten with time constant ``memory`` seconds, so a new rail sets its own). Then, for the allowed
share ``L`` of the demand (1 at an episode's start):

* the axle creepage above ``runaway`` (the wheel runs away past any peak): ``L <- max(FLOOR, cut x L)``;
* else, the knee (the creepage rose and the torque did not, or the tangent fell below ``share x k``):
  ``L <- max(FLOOR, back x L)``, a small step back below the knee;
* else ``L <- min(1, L + rate x decision_interval x max(L, pivot))``: reach for more, in proportion to what it
  holds above the ``pivot`` share, by a fixed step below it (a pivot of 1 is a fixed step everywhere).

Why a tangent relative to the rail's own, and not a tangent in adhesion per creepage: an absolute threshold
would carry a slope in the settings, and initial slopes run from about 6 (a soft third-body layer) to Kalker's
202 (dry, this contact); ``share x k`` is the same rule on every curve of the same shape scaled in either axis,
as long as the creepage steps stay above ``min_rise`` and the creepage below ``runaway`` (both are creepages).
Tangents are differences of signed creepages, so the speed reference's error (a creepage offset up to 0.5 %)
drops out on either side of zero; only the runaway test reads the offset, as ReactiveWSP's threshold does.

Why the reach is proportional: the share a rail allows runs from 1 down to a tenth of the demand (a brake of
0.15 on a rail of 0.02), and a fixed step of the demand crosses a low knee in one decision after a cut. With a
fixed step of 0.2 of the demand a decision (stop 24's settings), braking from 20 m/s to 5 m/s slid in 6 of 16
validation stopping runs on low-adhesion training rails (held out, in all 16 on C_H): at low speed a given
wheel-speed error is a larger creepage, and the wheel runs away before a tangent is measured. Above the pivot a
decision reaches by ``rate x decision_interval`` of what it holds (20 % with the chosen settings); below it, by a
fixed ``rate x decision_interval x pivot`` of the demand (0.14), smaller than stop 24's 0.2 but, at the shares a
low rail allows (0.15-0.35), 40-90 % of what it holds. A pure proportion (no pivot) climbs back from a cut too
slowly: validation utilisation fell by 0.06-0.08 (128 episodes per mode). The grid did not hold a fixed step of
0.14 everywhere (a pivot of 1 at a rate of 1.4). Run after the choice, on the same validation episodes and
stopping runs, that control gave 0.8918 with 10 events and stopped every run (extension 0.167): on validation the
smaller step, not the proportion above the pivot, is what brakes to a stop. The choice stands by its rule.

Signed in the demand's direction, it protects in braking as in traction. It knows nothing about the rail but what
the drive measures; its settings (below) were chosen on training-condition validation episodes by
``benchmarks/seeking_wsp.py``, never on a held-out curve. (That choice's stopping test, on training draws, was
added after stop 24's rule failed C_H's stopping runs, so the held-out stopping figures no longer test this
design blind.)

What it cannot do: a step from a high-grip rail to a very low one (0.37 to 0.023 in one validation episode)
runs the wheel away within two decisions, before any tangent is measured, so it relies on the runaway cut as
ReactiveWSP does; and it must cross the knee to find it, so it sits on the knee's both sides in turn. At low
speed it slips more than the conventional rule: from 6-8 m/s under a high demand (64 validation episodes of the
training conditions) it slipped 27 times against reactive-wsp's 11 (the peak oracle 7), at 0.842 utilisation
against 0.803; from 15-30 m/s, 1 against 2. Its settings were chosen on episodes from 15-30 m/s (the
environment's default).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from wheelrail_env.envs.config import ADHESION_REFERENCE

from .base import Agent, AgentError, as_batch, episode_mask, finite_number
from .wsp import _Rule

#: SeekingWSP's settings (see the module docstring), chosen by ``python benchmarks/seeking_wsp.py`` on 256
#: validation episodes of the training conditions per task (seeds from 10,100,000), traction and braking, and on
#: 16 validation stopping runs on low-adhesion training rails, by the rule fixed before it ran: among settings
#: with no more slip and slide events (summed over both tasks) than the conventional protection on the same
#: episodes (reactive-wsp: 0.8408 / 5 traction, 0.8428 / 12 braking), the highest mean utilisation whose stopping
#: runs all stop. Chosen, of 48 settings (the pivot below with them): traction 0.8913 / 1 event, braking 0.8901 /
#: 10; every stopping run stopped, extension 0.167 against reactive-wsp's 0.205 (2-core AMD EPYC, 444 s on Ray).
#: The two settings above it by utilisation have a pivot of 1 (a fixed step) and slid in 6 of the 16 stopping
#: runs. Its share (0.7) is the grid's largest; a rate of 4 adds 30-120 events.
SEEK_SHARE = 0.7
SEEK_BACK = 0.9
SEEK_RATE = 2.0
SEEK_RUNAWAY = 0.05
SEEK_CUT = 0.25
SEEK_MEMORY = 3.0
#: Least rise of the axle creepage between two decisions that gives a tangent, -: 0.05 % (an assumption: well
#: above the measured creepage's decision-to-decision jitter on a steady command, a tenth of the smallest
#: training rail's peak creepage).
SEEK_MIN_RISE = 0.0005
#: Least allowed share of the demand, -: keeps the proportional reach from stalling after repeated cuts (an
#: assumption, below the least share any training condition asks for: a peak of 0.02 under a demand of 0.45).
SEEK_FLOOR = 0.01
#: The share below which the reach is a fixed step (see the module docstring), -: chosen with the settings above.
SEEK_PIVOT = 0.7


def check_saved_settings(settings: Mapping[str, Any], where: str) -> None:
    """Raise AgentError for saved settings without a ``pivot``: they come from the rule of stop 24, which read
    creepage magnitudes and reached by a fixed step; this rule, given the same numbers, commands otherwise, so
    loading them would not reproduce what was saved or trained."""
    if "pivot" not in settings:
        raise AgentError(f"{where}: seeking-wsp settings without a 'pivot' were saved by an earlier rule (creepage "
                         "magnitudes, a fixed reach) that this version does not reproduce; save it again (train.py "
                         "--agent seeking-wsp) or retrain the policy on this rule")


class SeekingWSP(_Rule):
    """Adhesion-seeking protection on the measured torque-creepage tangent (see the module docstring)."""

    kind = "seeking-wsp"
    decision_interval: float

    def __init__(self, feature_names: tuple[str, ...], share: float = SEEK_SHARE, back: float = SEEK_BACK,
                 rate: float = SEEK_RATE, runaway: float = SEEK_RUNAWAY, cut: float = SEEK_CUT,
                 memory: float = SEEK_MEMORY, min_rise: float = SEEK_MIN_RISE, pivot: float = SEEK_PIVOT,
                 decision_interval: float = 0.1) -> None:
        super().__init__(feature_names)
        values = {"share": share, "back": back, "rate": rate, "runaway": runaway, "cut": cut, "memory": memory,
                  "min_rise": min_rise, "pivot": pivot, "decision_interval": decision_interval}
        for name, value in values.items():
            if not finite_number(value):
                raise AgentError(f"the seeking protection's {name} must be a finite number, got {value!r}")
        if not (0 < share < 1 and 0 < back < 1 and 0 < cut < 1 and rate > 0 and runaway > 0 and memory > 0
                and min_rise > 0 and 0 < pivot <= 1 and decision_interval > 0):
            raise AgentError("the seeking protection needs 0 < share < 1, 0 < back < 1, 0 < cut < 1, 0 < pivot <= 1 "
                             "and rate, "
                             f"runaway, memory, min_rise, decision_interval > 0; got {values}")
        self.share, self.back, self.rate, self.runaway = float(share), float(back), float(rate), float(runaway)
        self.cut, self.memory, self.min_rise, self.pivot = float(cut), float(memory), float(min_rise), float(pivot)
        self.decision_interval = float(decision_interval)
        self._torque = self.feature_names.index("torque_ratio") if "torque_ratio" in self.feature_names else None
        if self._torque is None:
            raise AgentError(f"{self.kind} reads the drive's torque_ratio; the observation lacks it")
        self._reset(0)

    @classmethod
    def _from_record(cls, folder: Path, feature_names: tuple[str, ...], settings: dict[str, Any],
                     files: Mapping[str, bytes]) -> Agent:
        """Refuses a folder saved without a pivot (:func:`check_saved_settings`)."""
        check_saved_settings(settings, str(folder))
        return cls(feature_names, **settings)

    def _reset(self, batch: int) -> None:
        self._limit = np.ones(batch)        # allowed share of the demand, -
        self._torque_ratio = np.zeros(batch)  # the drive's torque ratio at the previous decision, -
        self._creepage = np.zeros(batch)    # axle creepage at the previous decision, as measured, -
        self._direction = np.ones(batch)    # the demand's last nonzero direction, +1 traction, -1 braking
        self._reference = np.zeros(batch)   # the rail's recent largest tangent, adhesion per unit creepage

    def predict(self, observation: Any, *, episode_start: Any = None,
                info: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        values, single = as_batch(observation, self.n_features)
        batch = len(values)
        start = episode_mask(episode_start, batch)
        if self._limit.shape != (batch,):  # another batch: every row starts afresh
            self._reset(batch)
            start = np.ones(batch, dtype=bool)
        torque_ratio = values[:, self._torque].astype(np.float64)
        creepage = 0.5 * (values[:, self._left] + values[:, self._right]).astype(np.float64) / 100.0
        demand = values[:, self._demand].astype(np.float64)
        self._direction[start] = 1.0
        self._direction = np.where(demand != 0, np.sign(demand), self._direction)
        d = self._direction  # differences of this decision's and the last, signed in the demand's direction
        self._limit, self._reference = self.update(
            self._limit, self._reference, d * (torque_ratio - self._torque_ratio) * ADHESION_REFERENCE,
            d * (creepage - self._creepage), d * creepage)
        self._limit[start], self._reference[start] = 1.0, 0.0
        self._torque_ratio, self._creepage = torque_ratio, creepage
        actions = self._action(self._limit)
        return actions[0] if single else actions

    def update(self, limit: np.ndarray, reference: np.ndarray, rise_adhesion: np.ndarray,
               rise_creepage: np.ndarray, creepage: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The next allowed share of the demand and reference tangent (B,) after a decision whose adhesion in use
        and axle creepage rose by ``rise_adhesion`` and ``rise_creepage`` (-) to an axle creepage ``creepage``
        (-), all signed in the demand's direction: the rule of the module docstring."""
        rising = rise_creepage > self.min_rise
        tangent = rise_adhesion / np.where(rising, rise_creepage, 1.0)
        reference = reference * math.exp(-self.decision_interval / self.memory)
        knee = rising & ((rise_adhesion <= 0) | (tangent < self.share * reference))
        reference = np.where(rising & (rise_adhesion > 0), np.maximum(reference, tangent), reference)
        raised = np.minimum(1.0, limit + self.rate * self.decision_interval * np.maximum(limit, self.pivot))
        runaway = creepage > self.runaway
        lowered = np.maximum(SEEK_FLOOR, np.where(runaway, self.cut, self.back) * limit)
        limit = np.where(runaway | knee, lowered, raised)
        return limit, reference

    def settings(self) -> dict[str, Any]:
        return {"share": self.share, "back": self.back, "rate": self.rate, "runaway": self.runaway, "cut": self.cut,
                "memory": self.memory, "min_rise": self.min_rise, "pivot": self.pivot,
                "decision_interval": self.decision_interval}
