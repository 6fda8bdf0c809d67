"""Estimates a driver or a wheel-slip protection can act on: flicker on a steady rail, and decision rules that
hold the class still without delaying the detection of a real change.

**The flicker figure.** :func:`class_changes_per_minute_steady` counts the changes of the estimated class
between consecutive decisions that are both *steady* (at least :data:`agents.evaluation.SETTLED_SECONDS` on
the current rail, so that the residual window has forgotten the previous one) and on the same patch, and
divides by the steady time (steady decisions times the decision interval) in minutes. On a steady rail the
true class does not change, so every change counted is a flicker.

**Rules** (frozen dataclasses, saved as plain JSON) turn an agent's stream of class estimates into a held
class, one decision at a time, for any estimation agent:

* :class:`DwellRule` (hysteresis by dwell): the held class moves to a new class once the agent has named it
  ``up`` consecutive decisions (a class of more grip) or ``down`` (less grip: the safe direction, which can be
  faster);
* :class:`PosteriorRule`: a forward filter (a hidden Markov model over the true class) fed by the agent's
  estimate through a likelihood P(estimate | true class) calibrated on training-condition validation
  episodes (a confusion matrix, one per band of the measured adhesion in use, the observation's
  ``torque_ratio``: a coasting wheelset's estimates are less telling than a loaded one's), with a switching
  probability per decision from the class changes per second of the training rails, and a decision rule on
  the posterior that is asymmetric: the held class is kept while P(true class below it) <= ``alpha_down``
  and P(true class above it) <= ``alpha_up``; otherwise the answer becomes the highest class c with
  P(true < c) <= ``alpha_down``. A small ``alpha_down`` lets the rule *say so*: where the estimates do not
  tell the classes apart (the linear region) the posterior stays broad and the answer is the safe one, the
  lowest-grip class still plausible, rather than a guess high;
* :class:`agents.cautious.RiskRule`: no memory, a decision on the agent's own stated class probabilities (the
  highest class whose probability of over-stating the grip is at most ``risk``), for agents that state them.

:class:`StableEstimator` wraps any estimation agent with a rule and is itself an :class:`agents.base.Agent`:
saved as a folder whose agent.json (kind ``"stable"``) holds the rule, with the wrapped agent saved whole in
its ``inner`` sub-folder (loaded with every check of :func:`agents.load_agent`); nothing but JSON and the
inner agent's checked files is read. :func:`calibrate_posterior` and :func:`choose_rule` fit and choose a
rule's parameters on recorded validation episodes of the *training* conditions only: nothing here reads a
held-out curve.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Mapping, Sequence, Union

import numpy as np

from .base import INNER_FOLDER, Agent, AgentError, Wrapper, as_batch, episode_mask
from .cautious import RiskRule, highest_class_within
from .data import Episodes
from .evaluation import class_changes_per_minute_steady, detection_latencies

#: Observed feature whose magnitude bands the posterior rule's likelihood: the adhesion in use over 0.5.
BAND_FEATURE = "torque_ratio"
#: Pseudo-count added to every cell of a calibrated confusion matrix (Laplace smoothing), decisions.
PSEUDO_COUNT = 1.0


# ---------------------------------------------------------------------------------------------------------
# The flicker figure
# ---------------------------------------------------------------------------------------------------------
def stability_figures(estimates: np.ndarray, episodes: Episodes) -> dict[str, float]:
    """Flicker, detection latency (median, p95, share detected), accuracy and unsafe over-estimates of
    ``estimates`` (E, T) on ``episodes``: the figures a rule is judged on."""
    latencies, changes = detection_latencies(estimates, episodes)
    true = episodes.adhesion_class
    return {
        "class_changes_per_minute_steady": class_changes_per_minute_steady(estimates, episodes),
        "latency_median_s": float(np.median(latencies)) if len(latencies) else float("nan"),
        "latency_p95_s": float(np.percentile(latencies, 95)) if len(latencies) else float("nan"),
        "detected_share": float(len(latencies) / changes) if changes else float("nan"),
        "accuracy": float((estimates == true).mean()),
        "unsafe_overestimate_rate": float((estimates > true).mean()),
    }


# ---------------------------------------------------------------------------------------------------------
# Rules
# ---------------------------------------------------------------------------------------------------------
def _integer(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise AgentError(f"{name} must be an integer of at least {low}, got {value!r}")
    return int(value)


def _probability(name: str, value: Any, open_low: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or not ((0.0 < value) if open_low else (0.0 <= value)) or value > 1.0:
        raise AgentError(f"{name} must be a number in {'(' if open_low else '['}0, 1], got {value!r}")
    return float(value)


@dataclass(frozen=True)
class DwellRule:
    """Hysteresis by dwell: the held class becomes a new class once the agent has named that class ``up``
    consecutive decisions (if it has more grip than the held one) or ``down`` (less grip). ``up = down = 1``
    passes the agent's estimates through unchanged."""

    up: int = 1
    down: int = 1
    kind: ClassVar[str] = "dwell"
    label: ClassVar[str] = "stable"

    def __post_init__(self) -> None:
        object.__setattr__(self, "up", _integer("DwellRule.up", self.up, 1))
        object.__setattr__(self, "down", _integer("DwellRule.down", self.down, 1))

    def new_state(self, batch: int) -> dict[str, np.ndarray]:
        """The per-row memory of a batch of ``batch`` streams."""
        return {"held": np.zeros(batch, np.int64), "candidate": np.zeros(batch, np.int64),
                "count": np.zeros(batch, np.int64)}

    def step(self, state: dict[str, np.ndarray], estimate: np.ndarray, observation: np.ndarray,
             start: np.ndarray) -> np.ndarray:
        """The held class (B,) after the agent's ``estimate`` (B,); rows with ``start`` begin anew (their
        first answer is the agent's). ``observation`` is not read."""
        held, candidate, count = state["held"], state["candidate"], state["count"]
        count[:] = np.where(estimate == candidate, count + 1, 1)
        candidate[:] = estimate
        needed = np.where(candidate > held, self.up, self.down)
        switch = (candidate != held) & (count >= needed)
        held[:] = np.where(switch | start, estimate, held)
        count[start] = 1
        return held.copy()

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "up": self.up, "down": self.down}


@dataclass(frozen=True)
class PosteriorRule:
    """Forward filter over the true class with an asymmetric decision rule (see the module docstring).

    ``likelihood[b][c][e]`` = P(agent says e | true class c) in band b of |torque_ratio|: bands split at
    ``band_edges`` (ascending; band b holds band_edges[b-1] <= |torque_ratio| < band_edges[b]).
    ``prior`` is the share of each class on the training rails: the start of the posterior and where a
    switch leads. Between decisions the rail changes with probability 1 - exp(-switch_rate dt) (switch_rate
    in class changes per second of the training rails), to a class drawn from ``prior``. The likelihood is
    raised to ``weight`` (below 1: the agent's consecutive estimates are not independent evidence)."""

    likelihood: tuple[tuple[tuple[float, ...], ...], ...]
    band_edges: tuple[float, ...]
    prior: tuple[float, ...]
    switch_rate: float
    decision_interval: float = 0.1
    weight: float = 1.0
    alpha_down: float = 0.5
    alpha_up: float = 0.5
    band_feature: str = BAND_FEATURE
    kind: ClassVar[str] = "posterior"
    label: ClassVar[str] = "stable"
    _arrays: dict[str, np.ndarray] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            likelihood = np.asarray(self.likelihood, dtype=np.float64)
            edges = np.asarray(self.band_edges, dtype=np.float64).reshape(-1)
            prior = np.asarray(self.prior, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise AgentError("PosteriorRule: likelihood, band_edges and prior must be numbers") from None
        n = len(prior)
        if likelihood.ndim != 3 or likelihood.shape[1:] != (n, n) or likelihood.shape[0] != len(edges) + 1:
            raise AgentError(f"PosteriorRule: likelihood must have shape (bands, {n}, {n}) with one band more than "
                             f"band_edges ({len(edges)}), got {likelihood.shape}")
        if not (np.all(np.isfinite(likelihood)) and np.all(likelihood > 0)
                and np.allclose(likelihood.sum(axis=2), 1.0, atol=1e-6)):
            raise AgentError("PosteriorRule: every likelihood row must be positive and sum to 1")
        if n < 2 or not (np.all(np.isfinite(prior)) and np.all(prior > 0) and abs(prior.sum() - 1.0) < 1e-6):
            raise AgentError("PosteriorRule: prior must hold at least two positive shares summing to 1")
        if not (np.all(np.isfinite(edges)) and np.all(np.diff(edges) > 0) and np.all(edges > 0)):
            raise AgentError("PosteriorRule: band_edges must be positive and ascending")
        for name in ("switch_rate", "decision_interval", "weight"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value <= 0:
                raise AgentError(f"PosteriorRule: {name} must be a positive number, got {value!r}")
        _probability("PosteriorRule.alpha_down", self.alpha_down, open_low=False)
        _probability("PosteriorRule.alpha_up", self.alpha_up, open_low=False)
        if not isinstance(self.band_feature, str):
            raise AgentError("PosteriorRule: band_feature must be a feature name")
        object.__setattr__(self, "likelihood", tuple(tuple(tuple(float(v) for v in row) for row in band)
                                                     for band in likelihood))
        object.__setattr__(self, "band_edges", tuple(float(v) for v in edges))
        object.__setattr__(self, "prior", tuple(float(v) for v in prior))
        self._arrays.update(likelihood=likelihood ** float(self.weight), edges=edges, prior=prior)

    @property
    def n_classes(self) -> int:
        return len(self.prior)

    @property
    def switch_probability(self) -> float:
        """Probability that the rail changes between two decisions, 1 - exp(-switch_rate dt)."""
        return 1.0 - math.exp(-self.switch_rate * self.decision_interval)

    def new_state(self, batch: int) -> dict[str, np.ndarray]:
        return {"held": np.zeros(batch, np.int64),
                "posterior": np.tile(self._arrays["prior"], (batch, 1))}

    def bands(self, observation: np.ndarray, feature_names: Sequence[str]) -> np.ndarray:
        """(B,) band index of each observation's |band_feature|."""
        if self.band_feature not in feature_names:
            raise AgentError(f"the posterior rule bands on {self.band_feature!r}, which the agent does not observe")
        column = list(feature_names).index(self.band_feature)
        return np.searchsorted(self._arrays["edges"], np.abs(observation[:, column]), side="right")

    def update(self, posterior: np.ndarray, estimate: np.ndarray, band: np.ndarray, start: np.ndarray) -> np.ndarray:
        """The posterior (B, C) after one decision: predicted through the switching model (or reset to the
        prior on rows that ``start``), times the (tempered) likelihood of ``estimate`` in ``band``."""
        prior = self._arrays["prior"]
        h = self.switch_probability
        predicted = np.where(start[:, None], prior[None, :], (1.0 - h) * posterior + h * prior[None, :])
        updated = predicted * self._arrays["likelihood"][band, :, estimate]
        return updated / updated.sum(axis=1, keepdims=True)

    def decide(self, posterior: np.ndarray, held: np.ndarray, start: np.ndarray) -> np.ndarray:
        """The held class (B,) under the asymmetric rule, from the posterior (B, C)."""
        below = np.cumsum(posterior, axis=1) - posterior          # P(true < c)
        above = 1.0 - np.cumsum(posterior, axis=1)                # P(true > c)
        rows = np.arange(len(held))
        keep = (below[rows, held] <= self.alpha_down + 1e-12) & (above[rows, held] <= self.alpha_up + 1e-12) & ~start
        safe = highest_class_within(posterior, self.alpha_down)
        return np.where(keep, held, safe).astype(np.int64)

    def step_with(self, state: dict[str, np.ndarray], estimate: np.ndarray, band: np.ndarray,
                  start: np.ndarray) -> np.ndarray:
        state["posterior"][:] = self.update(state["posterior"], estimate, band, start)
        state["held"][:] = self.decide(state["posterior"], state["held"], start)
        return state["held"].copy()

    def to_json(self) -> dict[str, Any]:
        record = {key: value for key, value in asdict(self).items() if not key.startswith("_")}
        record["likelihood"] = [[list(row) for row in band] for band in self.likelihood]
        record["band_edges"] = list(self.band_edges)
        record["prior"] = list(self.prior)
        return {"kind": self.kind, **record}


Rule = Union[DwellRule, PosteriorRule, RiskRule]
RULES: dict[str, type] = {DwellRule.kind: DwellRule, PosteriorRule.kind: PosteriorRule, RiskRule.kind: RiskRule}


def rule_from_json(record: Any) -> Rule:
    """The rule a :meth:`to_json` record describes; AgentError on anything else (an unknown kind or key, a
    value out of range)."""
    if not isinstance(record, dict) or record.get("kind") not in RULES:
        raise AgentError(f"a stability rule is an object with kind one of {sorted(RULES)}, got {record!r:.200}")
    settings = {k: v for k, v in record.items() if k != "kind"}
    try:
        return RULES[record["kind"]](**settings)
    except TypeError as error:
        raise AgentError(f"invalid {record['kind']} rule: {error}") from None


def apply_rule(rule: Rule, estimates: np.ndarray, episodes: Episodes,
               probabilities: np.ndarray | None = None) -> np.ndarray:
    """The held classes (E, T) a rule makes of an agent's estimates (E, T) on recorded ``episodes``, decision
    by decision as :class:`StableEstimator` makes them in use (the same arithmetic, batched over episodes).
    A :class:`RiskRule` reads the agent's stated ``probabilities`` (E, T, C) instead of its estimates."""
    if isinstance(rule, RiskRule):
        if probabilities is None:
            raise AgentError("a risk rule decides on the agent's class probabilities; pass them")
        return rule.decide(probabilities, estimates)
    state = rule.new_state(episodes.n_episodes)
    out = np.empty(estimates.shape, dtype=np.int64)
    bands = None
    if isinstance(rule, PosteriorRule):
        bands = np.stack([rule.bands(episodes.observations[:, k], episodes.feature_names)
                          for k in range(episodes.n_steps)], axis=1)
    for k in range(episodes.n_steps):
        start = np.full(episodes.n_episodes, k == 0)
        if isinstance(rule, PosteriorRule):
            assert bands is not None
            out[:, k] = rule.step_with(state, estimates[:, k], bands[:, k], start)
        else:
            out[:, k] = rule.step(state, estimates[:, k], episodes.observations[:, k], start)
    return out


# ---------------------------------------------------------------------------------------------------------
# The wrapper
# ---------------------------------------------------------------------------------------------------------
class StableEstimator(Wrapper):
    """Any estimation agent with a stability rule over its answers (see the module docstring)."""

    kind = "stable"
    task = "adhesion"
    setting = "rule"

    def __init__(self, agent: Agent, rule: Rule) -> None:
        if agent.task != "adhesion":
            raise AgentError(f"a stability rule holds an adhesion class; {agent.kind!r} answers {agent.task!r}")
        if isinstance(rule, PosteriorRule) and rule.band_feature not in agent.feature_names:
            raise AgentError(f"the posterior rule bands on {rule.band_feature!r}, which {agent.kind!r} does not "
                             "observe")
        if isinstance(rule, RiskRule) and not callable(getattr(agent, "class_probabilities", None)):
            raise AgentError(f"a risk rule decides on stated class probabilities, which {agent.kind!r} does not "
                             "state")
        super().__init__(agent.feature_names)
        self.agent = agent
        self.rule = rule
        self._state: dict[str, np.ndarray] = rule.new_state(0)

    @property
    def regresses_peak(self) -> bool:
        return self.agent.regresses_peak

    def predict(self, observation: Any, *, episode_start: Any = None,
                info: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        values, single = as_batch(observation, self.n_features)
        start = episode_mask(episode_start, len(values))
        estimate = np.atleast_1d(np.asarray(self.agent.predict(values, episode_start=start, info=info), np.int64))
        if len(self._state["held"]) != len(values):
            self._state = self.rule.new_state(len(values))
            start = np.ones(len(values), dtype=bool)
        if isinstance(self.rule, RiskRule):
            stated = self.agent.class_probabilities(values, info)  # type: ignore[attr-defined]
            held = self.rule.decide(stated, estimate)
        elif isinstance(self.rule, PosteriorRule):
            held = self.rule.step_with(self._state, estimate, self.rule.bands(values, self.feature_names), start)
        else:
            held = self.rule.step(self._state, estimate, values, start)
        return held[0] if single else held

    def predict_peak(self, observation: Any) -> np.ndarray:
        """The wrapped agent's peak estimate (the rule holds the class only)."""
        return self.agent.predict_peak(observation)

    def describe(self) -> str:
        if isinstance(self.rule, DwellRule):
            rule = f"dwell {self.rule.up} decisions up, {self.rule.down} down"
        elif isinstance(self.rule, RiskRule):
            return (f"{self.agent.describe()}; cautious: the highest class whose stated probability of "
                    f"over-stating the grip is at most {self.rule.risk:g}")
        else:
            rule = (f"posterior (switch rate {self.rule.switch_rate:.3f}/s, weight {self.rule.weight:g}, "
                    f"alpha down {self.rule.alpha_down:g}, up {self.rule.alpha_up:g})")
        return f"{self.agent.describe()}; held by a {rule}"

    def settings(self) -> dict[str, Any]:
        return {"rule": self.rule.to_json(), "inner": INNER_FOLDER}

    @classmethod
    def _from_record(cls, folder: Path, feature_names: tuple[str, ...], settings: dict[str, Any],
                     files: Mapping[str, bytes]) -> "Agent":
        inner = cls._load_inner(folder, settings)
        agent = cls(inner, rule_from_json(settings["rule"]))
        agent.check_features(feature_names)
        return agent


# ---------------------------------------------------------------------------------------------------------
# Calibration and choice, on training-condition validation episodes
# ---------------------------------------------------------------------------------------------------------
def switch_rate(episodes: Episodes) -> float:
    """Changes of the true class per second of ``episodes`` (training rails): what the posterior's switching
    model assumes."""
    changes = (episodes.adhesion_class[:, 1:] != episodes.adhesion_class[:, :-1]).sum()
    seconds = episodes.n_episodes * (episodes.n_steps - 1) * episodes.decision_interval
    return float(max(changes, 1) / seconds)


def band_edges_of(episodes: Episodes, bands: int, feature: str = BAND_FEATURE) -> tuple[float, ...]:
    """Edges splitting |feature| of ``episodes`` into ``bands`` bands of equal count (quantiles)."""
    column = episodes.feature_names.index(feature)
    values = np.abs(episodes.observations[:, :, column]).reshape(-1)
    edges = np.quantile(values, np.arange(1, bands) / bands) if bands > 1 else np.array([])
    edges = np.unique(edges[edges > 0])
    return tuple(float(e) for e in edges)


def calibrate_posterior(estimates: np.ndarray, episodes: Episodes, n_classes: int, bands: int = 3,
                        **decision: Any) -> PosteriorRule:
    """The posterior rule of an agent from its estimates (E, T) on training-condition validation
    ``episodes``: the confusion matrix per band of |torque_ratio| (rows normalised, PSEUDO_COUNT added to each
    cell), the class shares as prior, the true class's changes per second as switching rate; ``decision``
    sets weight, alpha_down and alpha_up."""
    edges = band_edges_of(episodes, bands)
    column = episodes.feature_names.index(BAND_FEATURE)
    band = np.searchsorted(np.asarray(edges), np.abs(episodes.observations[:, :, column]), side="right")
    true = episodes.adhesion_class
    likelihood = np.empty((len(edges) + 1, n_classes, n_classes))
    for b in range(len(edges) + 1):
        inside = band == b
        counted = np.bincount(true[inside] * n_classes + estimates[inside], minlength=n_classes ** 2)
        counts = counted.reshape(n_classes, n_classes) + PSEUDO_COUNT
        likelihood[b] = counts / counts.sum(axis=1, keepdims=True)
    shares = np.bincount(true.reshape(-1), minlength=n_classes) + PSEUDO_COUNT
    nested = tuple(tuple(tuple(float(v) for v in row) for row in band_matrix) for band_matrix in likelihood)
    return PosteriorRule(likelihood=nested, band_edges=edges, prior=tuple(float(v) for v in shares / shares.sum()),
                         switch_rate=switch_rate(episodes), decision_interval=episodes.decision_interval,
                         **decision)


#: The aims a chosen rule must meet on validation (issue #17): changes per minute on a steady rail, latency.
MAX_CHANGES_PER_MINUTE = 1.0
MAX_LATENCY_MEDIAN_S = 0.3
MAX_LATENCY_P95_S = 1.5


def admissible(figures: Mapping[str, float], raw: Mapping[str, float],
               flicker_aim: float | None = MAX_CHANGES_PER_MINUTE) -> bool:
    """Whether a rule's validation figures meet the aims: flicker at most ``flicker_aim`` changes per minute
    (None: no flicker aim), and each latency figure within its aim or, where the raw agent already misses it,
    no worse than the raw agent's."""
    return ((flicker_aim is None or figures["class_changes_per_minute_steady"] <= flicker_aim)
            and figures["latency_median_s"] <= max(MAX_LATENCY_MEDIAN_S, raw["latency_median_s"]) + 1e-9
            and figures["latency_p95_s"] <= max(MAX_LATENCY_P95_S, raw["latency_p95_s"]) + 1e-9)


def score(figures: Mapping[str, float], unsafe_weight: float) -> float:
    """What the choice maximises: accuracy minus ``unsafe_weight`` times the unsafe over-estimate rate."""
    return figures["accuracy"] - unsafe_weight * figures["unsafe_overestimate_rate"]


DWELL_GRID = {"up": (1, 2, 3, 4, 6, 8, 11, 15), "down": (1, 2, 3, 4, 6, 8, 11, 15)}
POSTERIOR_GRID = {"bands": (1, 3, 6), "weight": (0.1, 0.2, 0.35, 0.5, 1.0, 2.0),
                  "alpha_down": (0.05, 0.1, 0.2, 0.3, 0.5), "alpha_up": (0.5, 0.7, 0.9, 0.99)}


@dataclass(frozen=True)
class Choice:
    """A rule chosen on validation episodes, its figures there and the raw agent's, and how it was chosen."""

    rule: Rule
    validation: dict[str, float]
    raw_validation: dict[str, float]
    met_aims: bool
    """True when the rule meets every aim of :func:`admissible` (then it is the best :func:`score` of those
    that do). False when none does: the rule is then the least flicker among the candidates whose latency is
    admissible or, where none is, the candidate of the shortest median latency (then least flicker)."""
    candidates: int
    frontier: list[dict[str, Any]]
    """Every candidate's parameters and validation figures (the trade-off the choice was made on)."""


def _candidates(kind: str, estimates: np.ndarray, episodes: Episodes, n_classes: int,
                grid: Mapping[str, Sequence[Any]], calibration: tuple[np.ndarray, Episodes]
                ) -> list[tuple[Rule, dict[str, Any], dict[str, float]]]:
    names = list(grid)
    calibrated: dict[int, PosteriorRule] = {}
    out: list[tuple[Rule, dict[str, Any], dict[str, float]]] = []
    for values in itertools.product(*(grid[name] for name in names)):
        parameters = dict(zip(names, values))
        rule: Rule
        if kind == DwellRule.kind:
            rule = DwellRule(**parameters)
        else:
            decision = dict(parameters)
            bands = int(decision.pop("bands", 3))
            if bands not in calibrated:
                calibrated[bands] = calibrate_posterior(*calibration, n_classes, bands)
            base = {k: v for k, v in calibrated[bands].to_json().items() if k != "kind"}
            rule = PosteriorRule(**{**base, **decision})
        out.append((rule, parameters, stability_figures(apply_rule(rule, estimates, episodes), episodes)))
    return out


def choose_rule(kind: str, estimates: np.ndarray, episodes: Episodes, n_classes: int, unsafe_weight: float = 1.0,
                grid: Mapping[str, Sequence[Any]] | None = None,
                flicker_aim: float | None = MAX_CHANGES_PER_MINUTE,
                calibration: tuple[np.ndarray, Episodes] | None = None) -> Choice:
    """The rule of ``kind`` ("dwell" or "posterior") with the best :func:`score` among those
    :func:`admissible` on ``episodes`` (training-condition validation episodes: never held-out ones), from a
    grid of its parameters (DWELL_GRID, POSTERIOR_GRID by default; the posterior's "bands" is the number of
    torque-ratio bands it is calibrated with); see :class:`Choice` for the choice when none is admissible.
    ``flicker_aim=None`` leaves the flicker out of the aims: the best score whose latency is admissible (the
    "say so" rule of benchmarks/stability.py, chosen with a large ``unsafe_weight``). ``calibration``
    (estimates, episodes) calibrates the posterior's likelihood on other training-condition episodes than
    those the choice is made on (by default the same ones)."""
    if kind not in (DwellRule.kind, PosteriorRule.kind):
        hint = " (a risk rule is chosen by agents.cautious.choose_risk)" if kind == RiskRule.kind else ""
        raise AgentError(f"unknown rule kind {kind!r}; choose one of {[DwellRule.kind, PosteriorRule.kind]}{hint}")
    grid = dict(grid or (DWELL_GRID if kind == DwellRule.kind else POSTERIOR_GRID))
    raw = stability_figures(estimates, episodes)
    scored = _candidates(kind, estimates, episodes, n_classes, grid, calibration or (estimates, episodes))
    frontier = [{**parameters, **figures} for _, parameters, figures in scored]
    good = [item for item in scored if admissible(item[2], raw, flicker_aim)]
    if good:
        rule, _, figures = max(good, key=lambda item: score(item[2], unsafe_weight))
        return Choice(rule, figures, raw, True, len(scored), frontier)
    timely = [item for item in scored if admissible({**item[2], "class_changes_per_minute_steady": 0.0}, raw)]
    if timely:
        rule, _, figures = min(timely, key=lambda item: (item[2]["class_changes_per_minute_steady"],
                                                          -score(item[2], unsafe_weight)))
    else:
        rule, _, figures = min(scored, key=lambda item: (item[2]["latency_median_s"],
                                                          item[2]["class_changes_per_minute_steady"]))
    return Choice(rule, figures, raw, False, len(scored), frontier)


# ---------------------------------------------------------------------------------------------------------
# Rules files (benchmarks/stability.py writes one; evaluate.py --stability reads it)
# ---------------------------------------------------------------------------------------------------------
def read_rules(path: str | Path) -> dict[str, Rule]:
    """{agent kind: rule} of a rules file: strict JSON ``{"rules": {kind: rule record}, ...}``; AgentError
    naming the file on anything else."""
    from .base import _refuse_constant

    path = Path(path)
    try:
        record = json.loads(path.read_text(), parse_constant=_refuse_constant)
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as error:
        raise AgentError(f"cannot read the stability rules {path}: {error}") from None
    if not isinstance(record, dict) or not isinstance(record.get("rules"), dict):
        raise AgentError(f"{path} must hold an object with \"rules\": {{agent kind: rule}}")
    rules = {}
    for kind, rule in record["rules"].items():
        try:
            rules[str(kind)] = rule_from_json(rule)
        except AgentError as error:
            raise AgentError(f"{path}, rule of {kind!r}: {error}") from None
    return rules


def with_rules(agents: Mapping[str, Agent], rules: Mapping[str, Rule]) -> dict[str, Agent]:
    """``agents`` with, after each estimation agent whose kind has a rule, that agent held by its rule, named
    "NAME+stable" (a dwell or posterior rule) or "NAME+cautious" (a risk rule)."""
    out: dict[str, Agent] = {}
    for name, agent in agents.items():
        out[name] = agent
        if agent.task == "adhesion" and agent.kind in rules:
            rule = rules[agent.kind]
            held = f"{name}+{rule.label}"
            if held in agents or held in out:
                raise AgentError(f"two rules would both make {held!r}: give each agent kind one rule of a label "
                                 "(stable: dwell or posterior; cautious: risk)")
            out[held] = StableEstimator(agent, rule)
    return out
