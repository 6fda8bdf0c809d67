"""Scoring agents on held-out rail conditions: the figures evaluate.py prints, plots and writes.

Adhesion estimation (every agent answers the same recorded episodes, data.py):

* accuracy, and accuracy on settled decisions (at least SETTLED_SECONDS on the current rail: the residual
  window has forgotten the previous one);
* macro-F1 over the classes that occur in the truth or the estimates; the confusion matrix (rows: true class,
  columns: estimate);
* unsafe over-estimates: the share of decisions whose estimate has more grip than the rail;
* detection latency after a change of rail condition that changes the true class: the time from the first
  decision on the new rail until the estimate is right and stays right for CONFIRM_SECONDS (or to the end of
  the patch); median and 95th percentile over the changes detected, and the share detected before the
  patch ended;
* mean absolute error of the peak-adhesion estimate, for agents that regress it;
* for agents that state their uncertainty (the IMM agent): the Brier score of P(peak < 0.10), the braking
  threshold, against that of the base rate, and the share of true peaks inside the stated one-sigma band;
* accuracy per rail condition ("accuracy_by_condition", and the same per curve name with the curve's decisions
  and mean true peak, "accuracy_by_curve"), per true class ("accuracy_by_class", keyed by class index: the recall
  of each class), per operating region (REGIONS: linear, saturation, slip; "accuracy_by_region",
  "unsafe_by_region", "decisions_by_region") and per region and rail condition;
* accuracy by the rail's distance from the nearest class boundary: the relative distance
  d = min_b |peak - b| / b over the class boundaries b (ADHESION_THRESHOLDS, or the config's), of the rail's true
  peak at each decision (a speed-dependent curve's peak moves with the speed), in three bins: "within_5pct"
  (d <= 0.05), "5_to_10pct" (0.05 < d <= 0.10) and "beyond_10pct" (d > 0.10); overall and per region (the aim
  of 0.95 in saturation and slip is set on "beyond_10pct" there);
* calibration of the class probabilities of agents that state them (``class_probabilities(observation,
  info)``: the torch classifier's softmax, the IMM agent's posterior): the multi-class Brier score
  (mean over decisions of sum_k (p_k - [truth = k])^2) beside that of the base rate (the decisions' class
  shares stated everywhere), the expected calibration error of every stated probability (each decision's p_k
  for every class k, with outcome [truth = k]; CALIBRATION_BINS equal bins of stated probability:
  ECE = sum_bins (n_bin / n) |observed frequency - mean stated probability|), its reliability table, and the
  top-label ECE (the largest probability against whether its class is the truth, Guo et al. 2017).

Traction control (every agent drives the same episodes: same seeds, same tracks, rails and demands):

* adhesion utilisation: force delivered in the demanded direction over the best possible,
  sum F / sum 2 N min(|demand|, mu_peak), per decision interval;
* time beyond the peak creepage (share of the intervals whose mean traction creepage exceeds the rail's
  peak creepage) and slip events (episodes ended by a wheel's creepage passing ``slip_limit``);
* distance run (m), traction work (MJ, F v dt) and creep work (kJ, |F| |creepage| v dt: the frictional
  energy at the contacts that wears wheel and rail), per episode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from wheelrail_env.envs.config import ADHESION_REFERENCE, ADHESION_THRESHOLDS, REGIONS, EnvConfig, make_config
from wheelrail_env.envs.vector_env import TractionControlVectorEnv
from wheelrail_env.estimation.imm import AdhesionEstimate

from .base import Agent, AgentError
from .data import Episodes

#: Time on a rail after which a decision counts as settled, s (the residual window is 1 s).
SETTLED_SECONDS = 1.5
#: How long an estimate must stay right to count as a detection, s.
CONFIRM_SECONDS = 0.5
#: Bins of the relative distance of a rail's peak from the nearest class boundary: (name, upper edge).
BOUNDARY_BINS = (("within_5pct", 0.05), ("5_to_10pct", 0.10), ("beyond_10pct", float("inf")))
#: Equal-width bins of stated probability in the reliability tables.
CALIBRATION_BINS = 10


def required_options(agents: Mapping[str, Agent]) -> dict[str, Any]:
    """The environment options the episodes of every agent in ``agents`` (name -> agent) must have, merged
    (each agent's :attr:`Agent.required_env_options`: the wheelset model it learned on, the IMM's ``imm=True``):
    one recording then serves them all. AgentError naming both where two agents need different values."""
    options: dict[str, Any] = {}
    needed_by: dict[str, str] = {}
    for name, agent in agents.items():
        for option, value in agent.required_env_options.items():
            if option in options and options[option] != value:
                raise AgentError(f"agent {name!r} needs {option}={value!r} but agent {needed_by[option]!r} needs "
                                 f"{options[option]!r}; evaluate them in separate runs")
            options[option], needed_by[option] = value, name
    return options


# ---------------------------------------------------------------------------------------------------------
# Adhesion estimation
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class EstimatorRun:
    """An estimation agent's answers on recorded episodes: classes (E, T), peak estimates (E, T) if it regresses
    them, class probabilities (E, T, n_classes) if it states them."""

    classes: np.ndarray
    peaks: np.ndarray | None
    probabilities: np.ndarray | None


def run_estimation(agent: Agent, episodes: Episodes) -> EstimatorRun:
    """The agent's answers on recorded episodes, fed decision by decision with ``episode_start`` at the first
    (and ``info["model_probabilities"]`` when the episodes hold the IMM's): its class estimates, its peak
    estimates if it regresses them, and its class probabilities (asked after each decision) if it states them."""
    agent.check_features(episodes.feature_names)
    classes = np.empty((episodes.n_episodes, episodes.n_steps), dtype=np.int64)
    peaks = np.empty(classes.shape) if agent.regresses_peak else None
    stated: Callable[..., Any] | None = getattr(agent, "class_probabilities", None)
    if not callable(stated):
        stated = None
    class_probabilities: np.ndarray | None = None
    probabilities = episodes.model_probabilities
    for step in range(episodes.n_steps):
        observation = episodes.observations[:, step]
        # what an estimator may see besides the observation: the IMM's probabilities, never the truth
        info = None if probabilities is None else {"model_probabilities": probabilities[:, step]}
        classes[:, step] = agent.predict(observation, episode_start=np.full(episodes.n_episodes, step == 0),
                                         info=info)
        if peaks is not None:
            peaks[:, step] = agent.predict_peak(observation)
        if stated is not None:
            answer = np.asarray(stated(observation, info), dtype=np.float64)
            if class_probabilities is None:
                class_probabilities = np.empty((episodes.n_episodes, episodes.n_steps, answer.shape[-1]))
            class_probabilities[:, step] = answer
    return EstimatorRun(classes, peaks, class_probabilities)


def run_estimator(agent: Agent, episodes: Episodes) -> tuple[np.ndarray, np.ndarray | None]:
    """The agent's class estimates (E, T) on recorded episodes and its peak estimates (E, T) if it regresses
    them (:func:`run_estimation` without the probabilities)."""
    run = run_estimation(agent, episodes)
    return run.classes, run.peaks


def confidence_metrics(agent: Agent, episodes: Episodes, threshold: float = 0.10) -> dict[str, float] | None:
    """How well an agent's stated uncertainty holds, for agents that give a distribution of the peak (an
    ``estimate(observation, info)`` with ``probability_below``, ``peak_low``, ``peak_high``: the IMM agent),
    else None: the Brier score of P(peak < threshold) against the truth, that of the base rate (the share of
    such decisions, said everywhere: a forecast without skill), and the share of decisions whose true peak lies
    in the stated one-sigma band (0.68 if the band were a calibrated Gaussian one)."""
    estimate_of: Callable[[Any, Mapping[str, np.ndarray]], AdhesionEstimate] | None = getattr(agent, "estimate", None)
    if not callable(estimate_of) or episodes.model_probabilities is None:
        return None
    below = np.empty((episodes.n_episodes, episodes.n_steps))
    inside = np.empty(below.shape, dtype=bool)
    for step in range(episodes.n_steps):
        estimate = estimate_of(episodes.observations[:, step],
                               {"model_probabilities": episodes.model_probabilities[:, step]})
        below[:, step] = estimate.probability_below
        truth = episodes.peak_adhesion[:, step]
        inside[:, step] = (truth >= estimate.peak_low) & (truth <= estimate.peak_high)
    low = (episodes.peak_adhesion < threshold).astype(float)
    return {"braking_brier": float(np.mean((below - low) ** 2)),
            "braking_brier_base_rate": float(np.mean((low.mean() - low) ** 2)),
            "band_coverage": float(inside.mean())}


def confusion_matrix(true: np.ndarray, predicted: np.ndarray, n_classes: int) -> np.ndarray:
    """(n_classes, n_classes) counts: rows the true class, columns the estimate."""
    return np.bincount(true.reshape(-1) * n_classes + predicted.reshape(-1),
                       minlength=n_classes * n_classes).reshape(n_classes, n_classes)


def macro_f1(confusion: np.ndarray) -> float:
    """Mean F1 over the classes present in the truth or the estimates."""
    true_positive = np.diag(confusion).astype(float)
    present = (confusion.sum(axis=0) + confusion.sum(axis=1)) > 0
    f1 = 2 * true_positive / np.maximum(confusion.sum(axis=0) + confusion.sum(axis=1), 1)
    return float(f1[present].mean()) if present.any() else float("nan")


def detection_latencies(estimates: np.ndarray, episodes: Episodes) -> tuple[np.ndarray, int]:
    """(latencies of the detected class changes (s), number of class changes), see the module docstring."""
    dt = episodes.decision_interval
    confirm = max(int(round(CONFIRM_SECONDS / dt)), 1)
    latencies, changes = [], 0
    boundaries = episodes.changes()
    for e in range(episodes.n_episodes):
        starts = np.flatnonzero(boundaries[e])
        ends = np.append(starts[1:], episodes.n_steps)
        for start, end in zip(starts, ends):
            truth = episodes.adhesion_class[e, start]
            if truth == episodes.adhesion_class[e, start - 1]:
                continue  # the same class on both sides: nothing to detect
            changes += 1
            right = estimates[e, start:end] == truth
            for k in range(len(right)):
                if right[k: k + confirm].all():
                    latencies.append(k * dt)
                    break
    return np.array(latencies), changes


def boundary_distance(peak: np.ndarray | float, thresholds: tuple[float, ...] = ADHESION_THRESHOLDS
                      ) -> np.ndarray:
    """Relative distance of a peak adhesion from the nearest class boundary, min_b |peak - b| / b (-)."""
    peak = np.asarray(peak, dtype=np.float64)
    edges = np.asarray(thresholds, dtype=np.float64)
    return np.min(np.abs(peak[..., None] - edges) / edges, axis=-1)


def boundary_bin(peak: np.ndarray | float, thresholds: tuple[float, ...] = ADHESION_THRESHOLDS) -> np.ndarray:
    """The BOUNDARY_BINS name of each peak's :func:`boundary_distance` (an object array of its shape)."""
    distance = boundary_distance(peak, thresholds)
    index = np.searchsorted([edge for _, edge in BOUNDARY_BINS[:-1]], distance, side="left")
    return np.array([name for name, _ in BOUNDARY_BINS], dtype=object)[index]


def _rates(values: np.ndarray, groups: np.ndarray, order: list[Any] | None = None) -> dict[str, float]:
    """{str(group): mean of ``values`` over its elements} for each group that occurs (in ``order`` if given)."""
    present = set(groups.reshape(-1).tolist())
    keys = [g for g in order if g in present] if order is not None else sorted(present)
    return {str(g): float(values[groups == g].mean()) for g in keys}


def _nested(values: np.ndarray, outer: np.ndarray, inner: np.ndarray, inner_order: list[Any] | None = None
            ) -> dict[str, dict[str, float]]:
    """{region: {group: mean of ``values``}} over the regions (``outer``, region indices) that occur."""
    out = {}
    for index, region in enumerate(REGIONS):
        mask = outer == index
        if mask.any():
            out[region] = _rates(values[mask], inner[mask], inner_order)
    return out


def reliability_table(stated: np.ndarray, outcome: np.ndarray, bins: int = CALIBRATION_BINS) -> list[dict[str, Any]]:
    """Rows of ``bins`` equal bins of stated probability on [0, 1] (the last closed): low and high edge, the
    number of probabilities stated in it, their mean (``stated``) and the share of their events that happened
    (``observed``; NaN in an empty bin)."""
    stated = np.asarray(stated, dtype=np.float64).reshape(-1)
    outcome = np.asarray(outcome, dtype=np.float64).reshape(-1)
    index = np.minimum((stated * bins).astype(np.int64), bins - 1)
    rows = []
    for b in range(bins):
        mask = index == b
        count = int(mask.sum())
        rows.append({"low": b / bins, "high": (b + 1) / bins, "count": count,
                     "stated": float(stated[mask].mean()) if count else float("nan"),
                     "observed": float(outcome[mask].mean()) if count else float("nan")})
    return rows


def expected_calibration_error(stated: np.ndarray, outcome: np.ndarray, bins: int = CALIBRATION_BINS) -> float:
    """sum over the bins of (n_bin / n) |observed frequency - mean stated probability| (see reliability_table)."""
    rows = reliability_table(stated, outcome, bins)
    total = sum(row["count"] for row in rows)
    return float(sum(row["count"] * abs(row["observed"] - row["stated"]) for row in rows if row["count"]) / total)


def calibration_metrics(probabilities: np.ndarray, true: np.ndarray, bins: int = CALIBRATION_BINS
                        ) -> dict[str, Any]:
    """Calibration of stated class probabilities (..., K) against the true classes (...), see the module
    docstring: brier, brier_base_rate, ece (every stated probability), top_label_ece and reliability."""
    n_classes = probabilities.shape[-1]
    p = np.asarray(probabilities, dtype=np.float64).reshape(-1, n_classes)
    y = np.asarray(true).reshape(-1)
    onehot = np.eye(n_classes)[y]
    shares = onehot.mean(axis=0)
    top = p.argmax(axis=1)
    return {"brier": float(np.mean(np.sum((p - onehot) ** 2, axis=1))),
            "brier_base_rate": float(np.mean(np.sum((shares - onehot) ** 2, axis=1))),
            "ece": expected_calibration_error(p, onehot, bins),
            "top_label_ece": expected_calibration_error(p[np.arange(len(p)), top], top == y, bins),
            "reliability": reliability_table(p, onehot, bins)}


def steady_decisions(episodes: Episodes) -> np.ndarray:
    """(E, T) bool: decisions at least SETTLED_SECONDS on their rail."""
    return episodes.seconds_on_patch >= SETTLED_SECONDS - 1e-9


def steady_pairs(episodes: Episodes) -> np.ndarray:
    """(E, T) bool: decision k and decision k - 1 are both steady and on the same patch (no boundary between
    them: the same rail condition and a time on the patch that grew); False at k = 0."""
    steady = steady_decisions(episodes)
    out = np.zeros(steady.shape, dtype=bool)
    out[:, 1:] = (steady[:, 1:] & steady[:, :-1] & ~episodes.changes()[:, 1:]
                  & (episodes.seconds_on_patch[:, 1:] > episodes.seconds_on_patch[:, :-1]))
    return out


def class_changes_per_minute_steady(estimates: np.ndarray, episodes: Episodes) -> float:
    """Changes of the estimated class per minute of steady rail (see the module docstring): the number of
    steady pairs whose two estimates differ, over (steady decisions x decision interval / 60 s); NaN when no
    decision is steady."""
    estimates = np.asarray(estimates)
    if estimates.shape != episodes.adhesion_class.shape:
        raise AgentError(f"estimates must have the episodes' shape {episodes.adhesion_class.shape}, got "
                         f"{estimates.shape}")
    minutes = steady_decisions(episodes).sum() * episodes.decision_interval / 60.0
    if minutes == 0:
        return float("nan")
    changed = np.zeros(estimates.shape, dtype=bool)
    changed[:, 1:] = estimates[:, 1:] != estimates[:, :-1]
    return float((changed & steady_pairs(episodes)).sum() / minutes)


def estimation_metrics(estimates: np.ndarray, peaks: np.ndarray | None, episodes: Episodes,
                       n_classes: int, *, probabilities: np.ndarray | None = None,
                       thresholds: tuple[float, ...] = ADHESION_THRESHOLDS) -> dict[str, Any]:
    """Every estimation figure of the module docstring, JSON-ready; "calibration" when ``probabilities``
    (E, T, n_classes) are given; ``thresholds`` are the class boundaries of the boundary-distance bins."""
    true = episodes.adhesion_class
    correct = estimates == true
    unsafe = estimates > true
    settled = episodes.seconds_on_patch >= SETTLED_SECONDS
    confusion = confusion_matrix(true, estimates, n_classes)
    latencies, changes = detection_latencies(estimates, episodes)
    by_condition = _rates(correct, episodes.condition)
    regions = episodes.region_index
    distance = boundary_bin(episodes.peak_adhesion, thresholds)
    bins = [name for name, _ in BOUNDARY_BINS]
    curves = {}
    for name in by_condition:
        mask = episodes.condition == name
        curves[name] = {"accuracy": by_condition[name], "decisions": int(mask.sum()),
                        "peak_adhesion": float(episodes.peak_adhesion[mask].mean())}
    region_names = np.array(REGIONS, dtype=object)[regions]
    extra: dict[str, Any] = {
        "accuracy_by_curve": curves,
        "accuracy_by_class": _rates(correct, true),
        "decisions_by_region": {r: int((region_names == r).sum()) for r in REGIONS if (region_names == r).any()},
        "accuracy_by_region": _rates(correct, region_names, list(REGIONS)),
        "unsafe_by_region": _rates(unsafe, region_names, list(REGIONS)),
        "accuracy_by_region_and_condition": _nested(correct, regions, episodes.condition),
        "accuracy_by_boundary_distance": _rates(correct, distance, bins),
        "accuracy_by_region_and_boundary_distance": _nested(correct, regions, distance, bins),
    }
    if probabilities is not None:
        extra["calibration"] = calibration_metrics(probabilities, true)
    return {
        "decisions": int(true.size),
        "accuracy": float(correct.mean()),
        "settled_accuracy": float(correct[settled].mean()) if settled.any() else float("nan"),
        "macro_f1": macro_f1(confusion),
        "unsafe_overestimate_rate": float(unsafe.mean()),
        "confusion_matrix": confusion.tolist(),
        "class_changes": changes,
        "detected_share": float(len(latencies) / changes) if changes else float("nan"),
        "latency_median_s": float(np.median(latencies)) if len(latencies) else float("nan"),
        "latency_p95_s": float(np.percentile(latencies, 95)) if len(latencies) else float("nan"),
        "peak_mae": float(np.abs(peaks - episodes.peak_adhesion).mean()) if peaks is not None else None,
        "accuracy_by_condition": by_condition,
        "class_changes_per_minute_steady": class_changes_per_minute_steady(estimates, episodes),
        **extra,
    }


# ---------------------------------------------------------------------------------------------------------
# Traction control
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class TractionRun:
    """What an agent did on each interval (E, T) of the episodes it drove; ``alive`` marks the intervals
    run before the episode ended."""

    alive: np.ndarray
    delivered: np.ndarray     # adhesion delivered in the demanded direction, F / 2N, -
    possible: np.ndarray      # best possible, min(|demand|, mu_peak), -
    beyond_peak: np.ndarray   # bool, |creepage| > peak creepage
    creepage: np.ndarray      # mean traction creepage, -
    speed: np.ndarray         # m/s at the interval's end
    peak_adhesion: np.ndarray
    multiplier: np.ndarray    # the command applied, -
    slip_event: np.ndarray    # (E,) bool, the episode ended on a slip/slide event
    condition: np.ndarray     # (E, T) object
    decision_interval: float


def run_traction(agent: Agent, episodes: int, seed: int, config: EnvConfig | None = None,
                 progress: Callable[[int], None] | None = None) -> TractionRun:
    """Drive ``episodes`` TractionControl episodes of ``config`` (seeds ``seed + i``) with the agent, one step of
    all episodes at a time; ``progress(1)`` after each step."""
    config = make_config(config)
    env = TractionControlVectorEnv(episodes, config=config)
    agent.check_features(env.feature_names)
    steps = config.max_steps
    shape = (episodes, steps)
    record = {name: np.zeros(shape) for name in ("delivered", "possible", "creepage", "speed", "peak_adhesion",
                                                 "multiplier")}
    alive = np.zeros(shape, dtype=bool)
    beyond = np.zeros(shape, dtype=bool)
    condition = np.full(shape, "", dtype=object)
    slip = np.zeros(episodes, dtype=bool)
    running = np.ones(episodes, dtype=bool)
    direction = 1.0 if config.mode == "traction" else -1.0
    demand_column = env.feature_names.index("demand_ratio")
    observation, info = env.reset(seed=seed)
    for step in range(steps):
        action = agent.predict(observation, episode_start=np.full(episodes, step == 0), info=info)
        demand = np.abs(observation[:, demand_column]) * ADHESION_REFERENCE
        observation, _, terminated, truncated, info = env.step(action)
        alive[:, step] = running
        record["delivered"][:, step] = direction * info["adhesion_used"]
        record["possible"][:, step] = np.minimum(demand, info["peak_adhesion"])
        record["creepage"][:, step] = info["creepage"]
        record["speed"][:, step] = info["speed"]
        record["peak_adhesion"][:, step] = info["peak_adhesion"]
        record["multiplier"][:, step] = (np.clip(np.asarray(action).reshape(-1), -1, 1) + 1) / 2
        beyond[:, step] = np.abs(info["creepage"]) > info["peak_creepage"]
        condition[:, step] = info["condition"]
        slip |= running & terminated
        running &= ~(terminated | truncated)
        if progress:
            progress(1)
        if not running.any():
            break
    return TractionRun(alive=alive, beyond_peak=beyond, slip_event=slip, condition=condition,
                       decision_interval=config.decision_interval, **record)


def traction_metrics(run: TractionRun, config: EnvConfig | None = None) -> dict[str, Any]:
    """Every traction figure of the module docstring, JSON-ready (per-episode figures are means)."""
    config = make_config(config)
    alive, dt = run.alive, run.decision_interval
    force = 2.0 * config.plant_params.normal_load * run.delivered          # N, in the demanded direction
    distance = run.speed * dt
    by_condition = {}
    for c in sorted(set(run.condition[alive].tolist())):
        mask = alive & (run.condition == c)
        by_condition[str(c)] = float(run.delivered[mask].sum() / max(run.possible[mask].sum(), 1e-12))
    return {
        "episodes": int(len(run.slip_event)),
        "simulated_seconds": float(alive.sum() * dt),
        "utilisation": float(run.delivered[alive].sum() / max(run.possible[alive].sum(), 1e-12)),
        "beyond_peak_share": float(run.beyond_peak[alive].mean()),
        "slip_events": int(run.slip_event.sum()),
        "slip_events_per_hour": float(run.slip_event.sum() / max(alive.sum() * dt / 3600.0, 1e-12)),
        "mean_command": float(run.multiplier[alive].mean()),
        "distance_m": float((distance * alive).sum() / len(alive)),
        "traction_work_MJ": float((force * distance * alive).sum() / len(alive) / 1e6),
        "creep_work_kJ": float((np.abs(force * run.creepage) * distance * alive).sum() / len(alive) / 1e3),
        "utilisation_by_condition": by_condition,
    }
