"""Cautious answers from stated class probabilities: an agent that says so where it cannot tell the rails apart,
rather than guessing high (issue #17, "let the agents say so").

An over-estimate of the grip is the dangerous error (a driver or a wheel-slip protection asks for more than the
rail gives); an under-estimate costs performance only. An agent that states class probabilities p(c) (the
torch classifier's softmax, the IMM's posterior over the classes) can bound the first directly.

:class:`RiskRule` answers the highest class c whose probability of over-stating the grip,

    P(true class < c) = sum_{k < c} p(k),

is at most ``risk``, and never more than the agent's own answer: the cautious answer is
min(agent's class, that class). Class 0 always qualifies (nothing lies below it), so the rule only ever lowers
an answer, and lowering keeps P(true class < answer) within ``risk``. (The min matters for a risk of 1/C or more,
where the highest qualifying class can lie above the arg-max, and for agents whose answer is not the arg-max:
the IMM's is a cost-weighted Bayes decision.) Where the probability sits on one class the agent's answer stands;
where it is spread over several (the linear region, where the wheelset shows only the curve's local slope) the
answer is the lowest-grip class still plausible. With calibrated probabilities the expected share of
over-estimates is at most ``risk``.

:func:`choose_risk` picks ``risk`` on recorded validation episodes of the *training* conditions only: the
largest value of :data:`RISK_GRID` whose over-estimate rate is within ``aim`` (issue #17: 1 %) in every
operating region (linear, saturation, slip). Nothing here reads a held-out curve.

A RiskRule is one of the rules of :mod:`agents.stability`: :class:`agents.stability.StableEstimator` wraps an
agent with it (saved as JSON, evaluated by ``evaluate.py --stability FILE`` as ``NAME+cautious``), and
``benchmarks/cautious.py`` chooses it and reports it on both held-out sets.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Sequence

import numpy as np

from .base import AgentError, finite_number
from .data import Episodes
from .observability import region_figures

#: The unsafe over-estimate rate a chosen risk must keep in every operating region on validation (issue #17).
MAX_UNSAFE_RATE = 0.01
#: Candidate values of RiskRule.risk, ascending (the choice is the largest that meets the aim).
RISK_GRID = (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5)


def highest_class_within(probabilities: np.ndarray, risk: float) -> np.ndarray:
    """(...,) the highest class c whose probability of over-stating the grip, P(true < c) = sum_{k<c} p(k) under
    class probabilities (..., C), is at most ``risk`` (class 0 always qualifies)."""
    below = np.cumsum(probabilities, axis=-1) - probabilities
    return ((below <= risk + 1e-12).sum(axis=-1) - 1).astype(np.int64)


@dataclass(frozen=True)
class RiskRule:
    """Answer the highest class c with P(true class < c) <= ``risk`` under the agent's stated probabilities."""

    risk: float = MAX_UNSAFE_RATE
    kind: ClassVar[str] = "risk"
    label: ClassVar[str] = "cautious"
    """The suffix of a wrapped agent's name in evaluate.py's tables."""

    def __post_init__(self) -> None:
        value = self.risk
        if not finite_number(value) or not 0.0 < value < 1.0:
            raise AgentError(f"RiskRule.risk must be a number in (0, 1), got {value!r}")
        object.__setattr__(self, "risk", float(value))

    def new_state(self, batch: int) -> dict[str, np.ndarray]:
        """The per-row memory of a batch of ``batch`` streams (the rule has none but the batch size)."""
        return {"held": np.zeros(batch, np.int64)}

    def decide(self, probabilities: np.ndarray, estimates: np.ndarray | None = None) -> np.ndarray:
        """The cautious class (...,) from class probabilities (..., C): the highest c with
        sum_{k<c} p(k) <= risk, and at most the agent's own ``estimates`` (...,) where given."""
        p = np.asarray(probabilities, dtype=np.float64)
        if p.ndim < 1 or p.shape[-1] < 2 or not np.all(np.isfinite(p)) or np.any(p < 0) \
                or not np.allclose(p.sum(axis=-1), 1.0, atol=1e-6):
            raise AgentError(f"RiskRule needs class probabilities (..., classes): finite, non-negative, each row "
                             f"summing to 1; got an array of shape {p.shape}")
        cautious = highest_class_within(p, self.risk)
        if estimates is None:
            return cautious
        estimates = np.asarray(estimates)
        if estimates.shape != cautious.shape:
            raise AgentError(f"RiskRule: estimates of shape {estimates.shape} for probabilities of shape {p.shape}")
        return np.minimum(cautious, estimates.astype(np.int64))

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "risk": self.risk}


@dataclass(frozen=True)
class RiskChoice:
    """A risk chosen on validation episodes, with its figures there and every candidate's."""

    rule: RiskRule
    validation: dict[str, Any]
    """:func:`agents.observability.region_figures` of the chosen rule on the validation episodes."""
    met_aim: bool
    """True when the chosen risk keeps every region's over-estimate rate within the aim on validation; False
    when no candidate does (the rule is then the smallest risk of the grid)."""
    candidates: list[dict[str, Any]]


def worst_region_unsafe(figures: dict[str, Any]) -> float:
    """The largest over-estimate rate over the operating regions that hold decisions."""
    rates = [rate for rate in figures["unsafe_by_region"].values() if rate is not None]
    return max(rates) if rates else 0.0


def choose_risk(probabilities: np.ndarray, estimates: np.ndarray, episodes: Episodes,
                aim: float = MAX_UNSAFE_RATE, grid: Sequence[float] = RISK_GRID) -> RiskChoice:
    """The largest ``risk`` of ``grid`` whose cautious answers (to ``probabilities`` (E, T, C) and ``estimates``
    (E, T), the agent's stated class probabilities and its classes on training-condition validation ``episodes``,
    never held-out ones) over-estimate the class on at most ``aim`` of the decisions of every operating region;
    see :class:`RiskChoice`."""
    if not grid:
        raise AgentError("choose_risk needs at least one candidate risk")
    if isinstance(aim, bool) or not isinstance(aim, (int, float)) or not 0.0 <= aim < 1.0:
        raise AgentError(f"choose_risk: aim must be a rate in [0, 1), got {aim!r}")
    shape = episodes.adhesion_class.shape
    if np.shape(probabilities)[:-1] != shape or np.shape(estimates) != shape:
        raise AgentError(f"choose_risk: probabilities {np.shape(probabilities)} and estimates {np.shape(estimates)} "
                         f"must cover the episodes' decisions {shape}")
    candidates = []
    for risk in sorted(float(r) for r in grid):
        rule = RiskRule(risk)
        figures = region_figures(rule.decide(probabilities, estimates), episodes)
        candidates.append((rule, figures, worst_region_unsafe(figures) <= aim + 1e-12))
    good = [item for item in candidates if item[2]]
    rule, figures, met = good[-1] if good else candidates[0]
    table = [{"risk": r.risk, "worst_region_unsafe": worst_region_unsafe(f), **f} for r, f, _ in candidates]
    return RiskChoice(rule, figures, met, table)
