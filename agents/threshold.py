"""The threshold classifier: the seed paper's decision-making system (sec. 4), made concrete and calibrated.

The paper reads the adhesion level from which filter's normalised RMS residual is smallest: each filter
stands for one point of one creep curve. We keep that reading and make it a rule table. For every pair
(winner k, runner-up j) of the four residuals, ordered from smallest, the rule is

    class = high_class  if  log(r_j / r_k) >= margin  else  low_class

with (low_class, high_class, margin) calibrated, not hand-tuned, on recorded training episodes: the choice
that maximises the environment's reward over the training decisions of that cell (+1 when right, minus
``overestimate_penalty`` per class of over-estimation, minus ``underestimate_penalty`` per class under).
A confident win (a large margin) and a close call can thus name different levels. A cell seen fewer
than MIN_SAMPLES times in training falls back to its winner's best class, and a winner never seen to the
lowest class (the safe error). Only the residuals are read, as in the paper. Each rule also carries the
median peak adhesion of its training decisions, the agent's estimate of the peak. The table prints
(:meth:`describe`) and saves as JSON.
"""

from __future__ import annotations

import itertools
from typing import Any, Mapping

import numpy as np

from wheelrail_env.envs.config import ADHESION_THRESHOLDS, EnvConfig, make_config
from wheelrail_env.envs.observation import RESIDUAL_NAMES
from wheelrail_env.envs.tasks import estimation_reward

from .base import Agent, AgentError, as_batch
from .data import Episodes

#: Floor of a residual before its logarithm is taken, -.
RESIDUAL_FLOOR = 1e-6
#: Fewest training decisions a (winner, runner-up) cell needs for a rule of its own.
MIN_SAMPLES = 50


def winners(residuals: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(winner, runner-up, log margin) of each row of residuals (B, F): indices of the smallest and second
    smallest residual and log(r_runner_up / r_winner) >= 0."""
    order = np.argsort(residuals, axis=1, kind="stable")
    logs = np.log(np.maximum(residuals, RESIDUAL_FLOOR))
    rows = np.arange(len(residuals))
    return order[:, 0], order[:, 1], logs[rows, order[:, 1]] - logs[rows, order[:, 0]]


def best_split(margin: np.ndarray, rewards: np.ndarray) -> tuple[int, int, float, float]:
    """(low_class, high_class, margin threshold, total reward) maximising the reward of the rule "high_class
    where margin >= threshold, else low_class" over samples with ``margin`` (n,) and per-class ``rewards``
    (n, classes). Thresholds are tried between consecutive distinct margins, and below all of them."""
    order = np.argsort(margin, kind="stable")
    margin, rewards = margin[order], rewards[order]
    below = np.vstack([np.zeros(rewards.shape[1]), np.cumsum(rewards, axis=0)])  # (n + 1, C): first i samples
    above = below[-1] - below
    # cut i puts samples [0, i) low and [i, n) high; only cuts between distinct margins are realisable
    valid = np.ones(len(margin) + 1, dtype=bool)
    valid[1:-1] = margin[1:] > margin[:-1]
    totals = below[:, :, None] + above[:, None, :]  # (n + 1, low, high)
    totals[~valid] = -np.inf
    cut, low, high = np.unravel_index(int(np.argmax(totals)), totals.shape)
    total = float(totals[cut, low, high])
    if cut == 0 or cut == len(margin):  # one class for every sample (the first maximum is cut 0, all "high")
        return int(high), int(high), 0.0, total
    return int(low), int(high), 0.5 * float(margin[cut - 1] + margin[cut]), total


def _check_rule(rule: Any, n_filters: int, n_classes: int) -> None:
    """AgentError unless ``rule`` is a rule of the table (a saved one may have been edited)."""
    numbers = ("margin", "low_peak", "high_peak")
    if not isinstance(rule, dict) or not {"winner", "runner_up", "low_class", "high_class", *numbers} <= set(rule):
        raise AgentError(f"a rule must hold winner, runner_up, low_class, high_class, margin, low_peak and "
                         f"high_peak, got {rule!r}")
    integers = [rule[key] for key in ("winner", "runner_up", "low_class", "high_class")]
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in integers) \
            or not (1 <= rule["winner"] <= n_filters and 1 <= rule["runner_up"] <= n_filters) \
            or rule["winner"] == rule["runner_up"] \
            or not (0 <= rule["low_class"] < n_classes and 0 <= rule["high_class"] < n_classes) \
            or not all(isinstance(rule[key], (int, float)) and np.isfinite(rule[key]) for key in numbers):
        raise AgentError(f"invalid rule {rule!r}: filters 1-{n_filters} (two different ones), classes "
                         f"0-{n_classes - 1}, finite margin and peaks")


class ThresholdClassifier(Agent):
    """Rule table over (winner, runner-up) residual pairs; see the module docstring."""

    kind = "threshold"
    task = "adhesion"

    def __init__(self, feature_names: tuple[str, ...], rules: list[dict[str, Any]] | None = None,
                 class_names: tuple[str, ...] | None = None, thresholds: tuple[float, ...] = ADHESION_THRESHOLDS
                 ) -> None:
        super().__init__(feature_names)
        missing = [name for name in RESIDUAL_NAMES if name not in self.feature_names]
        if missing:
            raise AgentError(f"the threshold classifier reads the residuals; features lack {missing}")
        self._columns = [self.feature_names.index(name) for name in RESIDUAL_NAMES]
        self.thresholds = tuple(thresholds)
        n_classes = len(self.thresholds) + 1
        self.class_names = tuple(class_names) if class_names else tuple(f"class {c}" for c in range(n_classes))
        self.rules = list(rules or [])
        n = len(RESIDUAL_NAMES)
        self._table = np.zeros((n, n, 3))       # low class, high class, margin
        self._peaks = np.zeros((n, n, 2))       # median peak adhesion of the low and high side
        for rule in self.rules:
            _check_rule(rule, n, n_classes)
            k, j = rule["winner"] - 1, rule["runner_up"] - 1
            self._table[k, j] = rule["low_class"], rule["high_class"], rule["margin"]
            self._peaks[k, j] = rule["low_peak"], rule["high_peak"]
        self._last_peak = np.zeros(0)

    # -- calibration ------------------------------------------------------------------------------------------
    @classmethod
    def calibrate(cls, episodes: Episodes, config: EnvConfig | None = None,
                  class_names: tuple[str, ...] | None = None, min_samples: int = MIN_SAMPLES) -> "ThresholdClassifier":
        """The rule table that maximises the reward of ``config`` (penalties, thresholds) on ``episodes``;
        a cell with fewer than ``min_samples`` training decisions takes its winner's rule."""
        config = make_config(config)
        columns = [episodes.feature_names.index(name) for name in RESIDUAL_NAMES]
        residuals = episodes.flat("observations")[:, columns].astype(np.float64)
        true = episodes.flat("adhesion_class")
        peaks = episodes.flat("peak_adhesion")
        n_classes = config.n_classes
        rewards = np.stack([estimation_reward(np.full(len(true), c), true, config) for c in range(n_classes)],
                           axis=1)
        winner, runner_up, margin = winners(residuals)
        rules = []
        for k, j in itertools.permutations(range(len(RESIDUAL_NAMES)), 2):
            cell = (winner == k) & (runner_up == j)
            if cell.sum() >= max(min_samples, 1):
                low, high, threshold, _ = best_split(margin[cell], rewards[cell])
                high_side = margin[cell] >= threshold
                sides = (peaks[cell][~high_side], peaks[cell][high_side])
                source = int(cell.sum())
            else:
                won = winner == k
                best = int(np.argmax(rewards[won].sum(axis=0))) if won.any() else 0
                low = high = best
                threshold = 0.0
                sides = (peaks[won], peaks[won]) if won.any() else (np.array([]), np.array([]))
                source = 0
            fallback = float(np.median(peaks[true == low])) if (true == low).any() else 0.0
            rules.append({
                "winner": k + 1, "runner_up": j + 1, "low_class": low, "high_class": high,
                "margin": float(threshold), "samples": source,
                "low_peak": float(np.median(sides[0])) if sides[0].size else fallback,
                "high_peak": float(np.median(sides[1])) if sides[1].size else fallback,
            })
        return cls(episodes.feature_names, rules, class_names, config.thresholds)

    # -- deciding ------------------------------------------------------------------------------------------
    def predict(self, observation: Any, *, episode_start: Any = None,
                info: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        values, single = as_batch(observation, self.n_features)
        if not self.rules:
            raise AgentError("the threshold classifier has no rules: calibrate it first")
        winner, runner_up, margin = winners(values[:, self._columns])
        low, high, threshold = self._table[winner, runner_up].T
        confident = margin >= threshold
        classes = np.where(confident, high, low).astype(np.int64)
        self._last_peak = np.where(confident, self._peaks[winner, runner_up, 1], self._peaks[winner, runner_up, 0])
        return classes[0] if single else classes

    @property
    def regresses_peak(self) -> bool:
        return True

    def predict_peak(self, observation: Any) -> np.ndarray:
        self.predict(observation)
        return self._last_peak.copy()

    def describe(self) -> str:
        lines = ["threshold classifier: the smallest residual (winner) and the next (runner-up) choose a rule;",
                 "margin = ln(r_runner_up / r_winner)"]
        for rule in self.rules:
            low, high = self.class_names[rule["low_class"]], self.class_names[rule["high_class"]]
            head = f"  filter {rule['winner']} smallest, filter {rule['runner_up']} next ({rule['samples']} samples): "
            if low == high:
                lines.append(head + f"'{low}'")
            else:
                lines.append(head + f"'{high}' if margin >= {rule['margin']:.3f} else '{low}'")
        return "\n".join(lines)

    def settings(self) -> dict[str, Any]:
        return {"rules": self.rules, "class_names": list(self.class_names), "thresholds": list(self.thresholds)}
