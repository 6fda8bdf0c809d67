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

* the axle creepage, extrapolated ``lead`` decisions ahead while it rises (``s + lead x`` its rise since the
  last decision, where it rose), above ``runaway`` (the wheel runs away past any peak):
  ``L <- max(FLOOR, min(cut x L, back x a_rail / D))``, with ``a_rail`` the rail's force measured from the
  wheelset's spin and ``D`` the demand as adhesion (below; a ``spin_factor`` of 0 cuts by ``cut x L`` alone);
* else, the knee (the creepage rose and the torque did not, or the tangent fell below ``share x k``):
  ``L <- max(FLOOR, back x L)``, a small step back below the knee;
* else ``L <- min(1, L + g(v) x rate x decision_interval x max(L, pivot))``: reach for more, in proportion to
  what it holds above the ``pivot`` share, by a fixed step below it (a pivot of 1 is a fixed step everywhere),
  and in proportion to the speed below ``reach_speed``: ``g(v) = min(1, max(v, MIN_SPEED) / reach_speed)`` with
  ``v`` the measured speed (``speed_ratio``), m/s; a ``reach_speed`` of 0 reaches alike at every speed.

Why a tangent relative to the rail's own, and not a tangent in adhesion per creepage: an absolute threshold
would carry a slope in the settings, and initial slopes run from about 6 (a soft third-body layer) to Kalker's
202 (dry, this contact); ``share x k`` is the same rule on every curve of the same shape scaled in either axis,
as long as the creepage steps stay above ``min_rise`` and the creepage below ``runaway`` (both are creepages).
Tangents are differences of signed creepages, so the speed reference's error (a creepage offset up to 0.5 %)
drops out on either side of zero; only the runaway test reads the offset, as ReactiveWSP's threshold does.

How far it reaches, and why it slows with the speed. The share a rail allows runs from 1 down to a tenth of the
demand (a brake of 0.15 on a rail of 0.02), and a step of the demand can cross a low knee in one decision after a
cut. Past the knee the torque the rail does not take spins the wheelset up, and the creepage grows at about
``r_o^2 dF / (I v)``: the wheel's rotation ``I dω/dt = T - r_o F`` (the paper's eqs. (8)-(9), with the excess
``dF`` of the drive's force over the creep force) seen through the creepage ``(r_o ω - v) / v`` of its eq.
(1), which divides by the speed ``v``. With this wheelset a step of 0.056 of adhesion past the peak adds about
2.6 % creepage in one decision at 25 m/s and about 9 % at 7 m/s: past the runaway test (5 %) before it can act
at low speed, not at high speed. So below ``reach_speed`` the reach is in proportion to the speed, which keeps
the creepage one step can add about the same at every speed.

The history of that choice, all on validation (training conditions). Stop 24's rule reached by a fixed 0.2 of
the demand at every speed; braking from 20 to 5 m/s it slid in 6 of 16 validation stopping runs on low-adhesion
training rails (held out, in all 16 on C_H). Stop 25 reached in proportion to the share above a pivot (0.7) and
stopped every run, but a control with a fixed smaller step (0.14) did as well, and from 6-8 m/s in traction
under a high demand it slipped 27 times in 64 episodes against reactive-wsp's 11: both pointed at the speed,
not the share. Stop 26's grid added ``reach_speed`` (0, off, to 30 m/s) and a low-speed validation part, and
chose a pivot of 1 (a fixed step again, 0.2 of the demand at 20 m/s and above, 0.05 at 5 m/s) with a reach
speed of 20 m/s. On the same 64 low-speed episodes it slipped 10 times against reactive-wsp's 11 (stop 25's
rule: 27), at 0.846 utilisation against 0.803 (the choice's own 128 low-speed episodes: 24 slips against 28): at
low speed it was about as safe as the conventional rule, not safer. The validation cannot tell this fixed step
from stop 25's proportional reach at the same reach speed (the next setting, with a pivot of 0.7 and a rate of
3, is 0.000002 behind in utilisation); the speed reach is what it shows to matter. It answers one mechanism of
the low-speed runaway; the next paragraph answers the other two.

How deep it cuts, and how early (stop 27). The speed reach left two mechanisms of the low-speed runaway. The
measured creepage is a mean over the last decision, so it lags the wheel: a trace showed 4.8 % measured while the
wheel ran at 12 %. And a cut to a fixed share can leave a command several times a low rail's force past its peak
(a cut to 0.25 left 3.6 times it), so the wheel runs on. The rule now answers both from what the drive measures:

* ``lead``: the runaway test reads the creepage extrapolated ``lead`` decisions ahead while it rises, ``s +
  lead x max(ds, 0)``, so a wheel that is spinning up is caught a decision earlier (and one that is slowing back
  is not released before its creepage is under the test);
* ``spin_factor`` (s^2/m, :func:`spin_factor` of the vehicle's own wheelset, ``(I_L + I_R) / (2 N r_o^2)``: a
  property of the vehicle, never of the rail): the rail's force is the drive's adhesion in use less what spun
  the wheelset up (:meth:`SeekingWSP.rail_adhesion`, ``a - spin_factor x (v ds/dt + (1 + s) dv/dt)``, the
  paper's eqs. (8)-(9) summed over both wheels and seen through its eq. (1); the observer of the adhesive force
  of Spiryagin, Lee and Yoo 2008; the drive's reports are interval means, so ``a`` is taken over the two
  intervals the differences span), and a runaway cuts to no more than ``back`` of it, so the torque falls below
  what the rail gave and the wheel decelerates back. On low-speed training episodes, past 3 % creepage, it is
  within 0.001 of the plant's own creep force on average, where the drive's adhesion in use is 0.02 off
  (tested, traction and braking).

Stop 27's grid (72 settings, validation only) found the lead to take the most slips away (at stop 26's settings a
lead of one decision takes the low-speed slips from 24 to 12, the events of the three parts from 32 to 18) and the
measured force to set the depth that a shallower nominal cut leaves: with a cut of 0.5 it takes 12-41 % of the
events away (with a cut of 0.25, deeper than the force's cap on most runaways, at most 4 %). The rule chose a cut
of 0.5 capped by the rail's force, a lead of a decision, a pivot of 0.7 and a reach speed of 15 m/s: more
utilisation (0.897 against 0.879) at 35 validation events against stop 26's 32 and the conventional rule's 45.

A hold while the wheel climbs back (stop 28; off by default). Braking from 20 to 5 m/s under 0.15 on a validation
rail whose force falls by a third past its peak (an exponential curve, peak 0.039 at 0.58 % creepage), the rule sat
at 3.2-6.2 % creepage (its 10th to 90th percentiles; median 4.8 %) for the whole stop, at 0.65 of the peak's force,
and stopped 57 % longer than the ideal (the conventional rule 42 %): after each runaway cut the next decision's
reach (0.14 of the demand at 15 m/s and above, 0.021 of adhesion, in proportion to the speed below) raised the
torque above the rail's force at the creepage it had reached, before the wheel had climbed back past the peak.
``hold_rise`` holds the share instead of reaching while a wheel cut on a runaway still recovers (its creepage
falling at every decision since) and the rail's measured force rises by more than ``hold_rise`` a decision
(:meth:`SeekingWSP.holds`): the falling side of the curve, climbing back to its peak. Where the force stays level
as the creepage falls (a curve that falls little past its peak), it reaches as before. On the choice's 16
validation stopping runs a hold_rise of 0.001 stops 12.3 % longer than the ideal against 15.9 % (that rail 38 %
against 57 %), every run stopped (``python benchmarks/stopping_trace.py``). But on the validation episodes from the
environment's 15-30 m/s the hold delivers 0.007-0.010 less (the held share waits below the peak while the wheel
settles), and stop 28's grid (32 settings: the hold 0 to 0.002, with cuts, pivots and leads around stop 27's
choice) chose stop 27's settings again, without the hold: the choice reads the utilisation and asks only that every
stopping run stop.

Signed in the demand's direction, it protects in braking as in traction. It knows nothing about the rail but what
the drive measures; its settings (below) were chosen on training-condition validation episodes by
``benchmarks/seeking_wsp.py``, never on a held-out curve. (That choice's stopping test, on training draws, was
added after stop 24's rule failed C_H's stopping runs, so the held-out stopping figures no longer test this
design blind.)

What it cannot do: a step from a high-grip rail to a very low one (0.37 to 0.023 in one validation episode)
runs the wheel away within two decisions, before any tangent is measured, so it relies on the runaway cut as
ReactiveWSP does; and it must cross the knee to find it, so it sits on the knee's both sides in turn.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from wheelrail_env.envs.config import ADHESION_REFERENCE, EnvConfig
from wheelrail_env.physics.params import MAX_SPEED, MIN_SPEED, WheelsetParams, wheelset_params

from .base import Agent, AgentError, as_batch, episode_mask, finite_number
from .wsp import _Rule

#: SeekingWSP's settings (see the module docstring), chosen by ``python benchmarks/seeking_wsp.py`` (stop 27) on
#: validation episodes of the training conditions (seeds from 10,100,000): 256 traction and 256 braking from
#: 15-30 m/s, 128 traction from 6-8 m/s under a high demand; and on 16 validation stopping runs on low-adhesion
#: training rails, by the rule fixed before it ran (stop 26's): among settings with no more slip and slide events
#: (summed over the three parts) than the conventional protection on the same episodes (reactive-wsp: 0.8408 / 5
#: traction, 0.8428 / 12 braking, 0.8132 / 28 low-speed), the highest mean utilisation whose stopping runs all stop.
#: Chosen, of 72 settings: traction 0.9070 / 4 events, braking 0.9064 / 10, low-speed 0.8759 / 21 (35 events
#: against 45, within the conventional rule's in every part; mean utilisation 0.8965); every stopping run stopped,
#: extension 0.159 against reactive-wsp's 0.205 (2-core AMD EPYC, 769 s on Ray). Stop 26's settings (cut 0.25,
#: pivot 1, reach speed 20 m/s, neither the spin nor a lead) gave 0.8923 / 2, 0.8918 / 6 and 0.8539 / 24 (32
#: events, 0.8793). (A first run, with the observer out of step by half a decision and a lead that also read a
#: falling creepage ahead, chose the same settings: docs/agents.md, "It cuts to the rail's measured force".) Stop
#: 28's grid (32 settings: cut 0.25/0.5, pivot 0.4/0.7, lead 0.5/1, hold_rise 0/0.0005/0.001/0.002, the rest as
#: chosen; 369 s on Ray) chose the same settings, with no hold: every hold delivered 0.004-0.009 less mean
#: utilisation than the same settings without it (0.006-0.008 at the chosen cut, pivot and lead).
SEEK_SHARE = 0.7
SEEK_BACK = 0.9
SEEK_RATE = 2.0
SEEK_RUNAWAY = 0.05
SEEK_CUT = 0.5
SEEK_MEMORY = 3.0
#: Least rise of the axle creepage between two decisions that gives a tangent, -: 0.05 % (an assumption: well
#: above the measured creepage's decision-to-decision jitter on a steady command, a tenth of the smallest
#: training rail's peak creepage).
SEEK_MIN_RISE = 0.0005
#: Least allowed share of the demand, -: keeps the proportional reach from stalling after repeated cuts (an
#: assumption, below the least share any training condition asks for: a peak of 0.02 under a demand of 0.45).
SEEK_FLOOR = 0.01
#: The share below which the reach is a fixed step (see the module docstring), -: chosen with the settings above
#: (1: a fixed step at every share).
SEEK_PIVOT = 0.7
#: The speed below which the reach is in proportion to the speed (see the module docstring), m/s: chosen with the
#: settings above; 0 reaches alike at every speed (stop 25's rule: settings saved without it load as 0).
SEEK_REACH_SPEED = 15.0
#: The runaway test's look-ahead, in decisions (see the module docstring), -: chosen with the settings above; 0
#: tests the creepage as measured (stop 26's rule: settings saved without it load as 0).
SEEK_LEAD = 1.0
#: Whether the runaway cut reads the rail's force measured from the wheelset's spin (see the module docstring),
#: chosen with the settings above: the rule's ``spin_factor`` is then :func:`spin_factor` of the vehicle's
#: wheelset (:func:`vehicle_spin_factor`), 0 otherwise (stop 26's rule: settings saved without it load as 0).
SEEK_OBSERVE_RAIL = True
#: Least rise of the rail's measured force (adhesion, -) from one decision to the next that holds the command while
#: a wheel recovers from a runaway (stop 28; 0: never held).
SEEK_HOLD_RISE = 0.0


def spin_factor(params: WheelsetParams) -> float:
    """``(I_L + I_R) / (2 N r_o^2)``, s^2/m: the adhesion the drive spends on spinning the wheelset up per unit of
    the wheel's tangential acceleration ``r_o dω/dt`` (m/s^2), from the spin inertias, the normal load per wheel
    and the rolling radius of ``params`` (the paper's eqs. (8)-(9) summed over both wheels, over ``2 N r_o``):
    0.0068 s^2/m for the paper's wheelset, 0.0087 for the realistic one."""
    inertia = params.wheel_inertia_left + params.wheel_inertia_right
    return inertia / (2.0 * params.normal_load * params.wheel_radius ** 2)


def vehicle_spin_factor(params: WheelsetParams) -> float:
    """The chosen rule's ``spin_factor`` on a vehicle of wheelset ``params``, s^2/m: :func:`spin_factor` where the
    rule reads the rail's force (SEEK_OBSERVE_RAIL), 0 where it does not."""
    return spin_factor(params) if SEEK_OBSERVE_RAIL else 0.0


#: The chosen rule's spin factor on the environment's default wheelset (the realistic model's, where it was chosen),
#: s^2/m: SeekingWSP's default; :func:`agents.training.build_baseline` gives each environment's vehicle its own.
SEEK_SPIN_FACTOR = vehicle_spin_factor(wheelset_params(EnvConfig.model))


def saved_settings(settings: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The keyword arguments that reproduce a saved rule's ``settings``: a ``reach_speed`` of 0 where they have
    none (stop 25's rule reached alike at every speed), a ``spin_factor`` and a ``lead`` of 0 where they have
    none (stop 26's rule cut by ``cut`` alone, on the creepage as measured), a ``hold_rise`` of 0 where they have
    none (stop 27's rule reached again at the next decision after a runaway cut). Raise AgentError for settings without
    a ``pivot``: they come from the rule of stop 24, which read creepage magnitudes and reached by a fixed step;
    this rule, given the same numbers, commands otherwise, so loading them would not reproduce what was saved or
    trained."""
    if "pivot" not in settings:
        raise AgentError(f"{where}: seeking-wsp settings without a 'pivot' were saved by an earlier rule (creepage "
                         "magnitudes, a fixed reach) that this version does not reproduce; save it again (train.py "
                         "--agent seeking-wsp) or retrain the policy on this rule")
    return {"reach_speed": 0.0, "spin_factor": 0.0, "lead": 0.0, "hold_rise": 0.0, **settings}


class SeekingWSP(_Rule):
    """Adhesion-seeking protection on the measured torque-creepage tangent (see the module docstring)."""

    kind = "seeking-wsp"
    decision_interval: float

    def __init__(self, feature_names: tuple[str, ...], share: float = SEEK_SHARE, back: float = SEEK_BACK,
                 rate: float = SEEK_RATE, runaway: float = SEEK_RUNAWAY, cut: float = SEEK_CUT,
                 memory: float = SEEK_MEMORY, min_rise: float = SEEK_MIN_RISE, pivot: float = SEEK_PIVOT,
                 reach_speed: float = SEEK_REACH_SPEED, spin_factor: float = SEEK_SPIN_FACTOR,
                 lead: float = SEEK_LEAD, hold_rise: float = SEEK_HOLD_RISE,
                 decision_interval: float = 0.1) -> None:
        super().__init__(feature_names)
        values = {"share": share, "back": back, "rate": rate, "runaway": runaway, "cut": cut, "memory": memory,
                  "min_rise": min_rise, "pivot": pivot, "reach_speed": reach_speed, "spin_factor": spin_factor,
                  "lead": lead, "hold_rise": hold_rise, "decision_interval": decision_interval}
        for name, value in values.items():
            if not finite_number(value):
                raise AgentError(f"the seeking protection's {name} must be a finite number, got {value!r}")
        if not (0 < share < 1 and 0 < back < 1 and 0 < cut < 1 and rate > 0 and runaway > 0 and memory > 0
                and min_rise > 0 and 0 < pivot <= 1 and reach_speed >= 0 and 0 <= spin_factor < 1
                and 0 <= lead <= 2 and 0 <= hold_rise < 1 and decision_interval > 0):
            raise AgentError("the seeking protection needs 0 < share < 1, 0 < back < 1, 0 < cut < 1, 0 < pivot <= 1, "
                             "reach_speed >= 0, 0 <= spin_factor < 1 (s^2/m), 0 <= lead <= 2, 0 <= hold_rise < 1 "
                             "and rate, "
                             f"runaway, memory, min_rise, decision_interval > 0; got {values}")
        self.share, self.back, self.rate, self.runaway = float(share), float(back), float(rate), float(runaway)
        self.cut, self.memory, self.min_rise, self.pivot = float(cut), float(memory), float(min_rise), float(pivot)
        self.reach_speed, self.decision_interval = float(reach_speed), float(decision_interval)
        self.spin_factor, self.lead, self.hold_rise = float(spin_factor), float(lead), float(hold_rise)
        if self.hold_rise > 0 and self.spin_factor == 0:
            raise AgentError(f"{self.kind} with a hold_rise reads the rail's force measured from the wheelset's spin; "
                             "it needs a spin_factor above 0")
        self._speed = self.feature_names.index("speed_ratio") if "speed_ratio" in self.feature_names else None
        if self._speed is None and (self.reach_speed > 0 or self.spin_factor > 0):
            raise AgentError(f"{self.kind} with a reach_speed or a spin_factor reads the measured speed_ratio; the "
                             "observation lacks it")
        self._torque = self.feature_names.index("torque_ratio") if "torque_ratio" in self.feature_names else None
        if self._torque is None:
            raise AgentError(f"{self.kind} reads the drive's torque_ratio; the observation lacks it")
        self._reset(0)

    @classmethod
    def _from_record(cls, folder: Path, feature_names: tuple[str, ...], settings: dict[str, Any],
                     files: Mapping[str, bytes]) -> Agent:
        """The rule as saved (:func:`saved_settings`: a folder without a pivot is refused)."""
        return cls(feature_names, **saved_settings(settings, str(folder)))

    def _reset(self, batch: int) -> None:
        self._limit = np.ones(batch)        # allowed share of the demand, -
        self._torque_ratio = np.zeros(batch)  # the drive's torque ratio at the previous decision, -
        self._creepage = np.zeros(batch)    # axle creepage at the previous decision, as measured, -
        self._direction = np.ones(batch)    # the demand's last nonzero direction, +1 traction, -1 braking
        self._reference = np.zeros(batch)   # the rail's recent largest tangent, adhesion per unit creepage
        self._speed_before = np.zeros(batch)  # measured speed at the previous decision, m/s
        self._rail_before = np.zeros(batch)  # the rail's measured force at the previous decision, - (signed as d)
        self._recovering = np.zeros(batch, dtype=bool)  # cut on a runaway, the creepage falling ever since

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
        speed = (values[:, self._speed].astype(np.float64) * MAX_SPEED if self._speed is not None
                 else np.full(batch, np.inf))
        self._direction[start] = 1.0
        self._direction = np.where(demand != 0, np.sign(demand), self._direction)
        d = self._direction  # differences of this decision's and the last, signed in the demand's direction
        rise_creepage = creepage - self._creepage
        rail, hold = None, None
        if self.spin_factor > 0:  # over the two intervals that the differences of interval means span
            rail = d * self.rail_adhesion(0.5 * (torque_ratio + self._torque_ratio) * ADHESION_REFERENCE, creepage,
                                          rise_creepage, speed, speed - self._speed_before)
            if self.hold_rise > 0:  # the hold's state, kept only where it is read
                hold = self.holds(self._recovering, d * rise_creepage, rail - self._rail_before)
                self._rail_before = rail
                self._recovering = self.runs_away(d * creepage, d * rise_creepage) | (
                    self._recovering & (d * rise_creepage < -self.min_rise))
        self._limit, self._reference = self.update(
            self._limit, self._reference, d * (torque_ratio - self._torque_ratio) * ADHESION_REFERENCE,
            d * rise_creepage, d * creepage, speed, rail=rail, demand=d * demand * ADHESION_REFERENCE, hold=hold)
        self._limit[start], self._reference[start], self._recovering[start] = 1.0, 0.0, False
        self._torque_ratio, self._creepage, self._speed_before = torque_ratio, creepage, speed
        actions = self._action(self._limit)
        return actions[0] if single else actions

    def rail_adhesion(self, adhesion: np.ndarray, creepage: np.ndarray, rise_creepage: np.ndarray,
                      speed: np.ndarray, rise_speed: np.ndarray) -> np.ndarray:
        """The rail's creep force over ``2 N`` (-, signed as the drive's) measured from the drive's adhesion in use
        ``adhesion`` (torque / (2 N r_o), -) less what spun the wheelset up: ``spin_factor x r_o dω/dt``, with
        ``r_o ω = v (1 + s)`` (the wheel speed through the measured creepage's definition, the paper's eq. (1))
        differentiated over one decision, ``r_o dω/dt = v ds/dt + (1 + s) dv/dt``, from the axle creepage
        ``creepage`` and the measured speed ``speed`` (m/s) and their rises since the last decision (the
        wheelset's spin, eqs. (8)-(9) summed over both wheels; the observer of the adhesive force of Spiryagin,
        Lee and Yoo 2008).

        The creepage, speed and torque the drive reports are means over a decision interval, so the rise of two
        such means is the acceleration over the two intervals it spans, centred on the boundary between them:
        ``adhesion`` must be the drive's adhesion in use over the same two intervals (the mean of the two
        interval means, as :meth:`predict` passes it). Then the estimate is the rail's force over those two
        intervals; the last interval's adhesion alone would put half the last torque step into it (an error of
        0.015 against 0.0008 past 3 % creepage on low-speed training episodes)."""
        spin_up = speed * rise_creepage + (1.0 + creepage) * rise_speed
        return adhesion - self.spin_factor * spin_up / self.decision_interval

    def runs_away(self, creepage: np.ndarray, rise_creepage: np.ndarray) -> np.ndarray:
        """(B,) bool: the runaway test on the axle creepage ``creepage`` (-) that rose by ``rise_creepage`` (-)
        since the last decision, both signed in the demand's direction: ``creepage + lead x max(rise, 0)`` above
        ``runaway`` (read ahead only while the creepage rises)."""
        return creepage + self.lead * np.maximum(rise_creepage, 0.0) > self.runaway

    def holds(self, recovering: np.ndarray, rise_creepage: np.ndarray, rise_rail: np.ndarray) -> np.ndarray:
        """(B,) bool: whether the command is held rather than raised (stop 28). A wheel cut on a runaway
        (``recovering``: cut on a runaway, the creepage falling at every decision since) whose creepage still
        falls (``rise_creepage`` below ``-min_rise``, -) while the rail's measured force rises by more than
        ``hold_rise`` (``rise_rail``, -, both signed in the demand's direction) is on the falling side of the
        creep curve, climbing back to its peak: more torque now would stop the climb (the torque a cut leaves
        is below the force at the creepage it cut at, but above the force one decision's reach later). Where
        the force stays level as the creepage falls, past the peak of a curve that falls little, the rule
        reaches as before."""
        return recovering & (rise_creepage < -self.min_rise) & (rise_rail > self.hold_rise)

    def update(self, limit: np.ndarray, reference: np.ndarray, rise_adhesion: np.ndarray,
               rise_creepage: np.ndarray, creepage: np.ndarray,
               speed: np.ndarray | float = math.inf, *, rail: np.ndarray | None = None,
               demand: np.ndarray | None = None, hold: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The next allowed share of the demand and reference tangent (B,) after a decision whose adhesion in use
        and axle creepage rose by ``rise_adhesion`` and ``rise_creepage`` (-) to an axle creepage ``creepage``
        (-), all signed in the demand's direction, at a measured speed ``speed`` (m/s): the rule of the module
        docstring. ``rail`` (:meth:`rail_adhesion`) and ``demand`` (the demand as adhesion, -), both signed in
        the demand's direction, deepen the runaway cut to ``back`` of the rail's measured force (None: the cut
        alone); where ``hold`` (:meth:`holds`; None: nowhere), the share stays where it would have been raised."""
        rising = rise_creepage > self.min_rise
        tangent = rise_adhesion / np.where(rising, rise_creepage, 1.0)
        reference = reference * math.exp(-self.decision_interval / self.memory)
        knee = rising & ((rise_adhesion <= 0) | (tangent < self.share * reference))
        reference = np.where(rising & (rise_adhesion > 0), np.maximum(reference, tangent), reference)
        raised = np.minimum(1.0, limit + self.reach_scale(speed) * self.rate * self.decision_interval
                            * np.maximum(limit, self.pivot))
        runaway = self.runs_away(creepage, rise_creepage)
        if hold is not None:
            raised = np.where(hold, limit, raised)
        cut = self.cut * limit
        if rail is not None and demand is not None:
            asked = demand > 1e-9  # the rail's share of the demand, where there is a demand
            cut = np.where(asked, np.minimum(cut, self.back * rail / np.where(asked, demand, 1.0)), cut)
        lowered = np.maximum(SEEK_FLOOR, np.where(runaway, cut, self.back * limit))
        limit = np.where(runaway | knee, lowered, raised)
        return limit, reference

    def reach_scale(self, speed: np.ndarray | float) -> np.ndarray:
        """g(v) of the module docstring, -: the reach's share at measured speed ``speed`` (m/s), in proportion
        to the speed below ``reach_speed`` (held at MIN_SPEED's below the plant's lowest speed), 1 above it or
        where ``reach_speed`` is 0."""
        if self.reach_speed == 0:
            return np.ones_like(np.asarray(speed, dtype=np.float64))
        return np.minimum(1.0, np.maximum(speed, MIN_SPEED) / self.reach_speed)

    def settings(self) -> dict[str, Any]:
        return {"share": self.share, "back": self.back, "rate": self.rate, "runaway": self.runaway, "cut": self.cut,
                "memory": self.memory, "min_rise": self.min_rise, "pivot": self.pivot,
                "reach_speed": self.reach_speed, "spin_factor": self.spin_factor, "lead": self.lead,
                "hold_rise": self.hold_rise,
                "decision_interval": self.decision_interval}

    def describe(self) -> str:
        return f"{super().describe()}; settings {self.settings()}"
