"""Wheel-slide protection in braking (BrakingControl-v0): the learned agent and what EN 15595 judges.

* :class:`PPOBraking` (``ppo-wsp-braking``): :class:`agents.policies.PPOTraction`'s PPO, network and
  hyper-parameters on ``WheelRail/BrakingControl-v0`` (``mode="braking"``: the driver's demand is a brake, the
  wheel slides rather than slips), with the same light penalty beyond the peak (0.25), trained from initial
  speeds of ``BRAKING_SPEED_RANGE`` (6-30 m/s) rather than the environment's 15-30: a brake works down to the
  stop, and below its training speeds a policy is outside what it learned. (Trained from 15-30 m/s, a 30 s
  episode on a low-adhesion rail never brakes below about 12 m/s, and the shipped median seed slid in 15 of
  16 stopping runs on C_H, every slide at 5-8 m/s with its command rising there.)
* The stopping test. EN 15595 (Railway applications - Braking - Wheel slide protection) asks a WSP "to
  minimize the extension of the stopping distance under degraded adhesion conditions by optimizing the
  available adhesion" (its scope, CEN; the test conditions are made on track with a detergent solution, and
  CEN/TR 17315:2019 gives the calculation of the stopping distances of those tests). The standard's own test
  figures (adhesion levels, allowed extensions) are not public, and we could not check them: this test takes
  their form, not their numbers. A braking run from ``START_SPEED`` to ``STOP_SPEED`` (the environment's
  "stopped", ``min_speed``) under a constant brake demand ``BRAKE_DEMAND`` (approached at the default
  ``demand_rate``) on a rail of one low-adhesion curve (peak at most ``LOW_ADHESION``) from start to end
  (:func:`stopping_config`). Its figure is the stopping-distance extension

      extension = (distance - ideal) / ideal,

  where the ideal (:func:`ideal_stopping`) is the distance of a wheelset that delivers, at every control tick,
  the adhesion min(|demand|, mu_peak(v)) of the rail's peak at its speed: M_v dv/dt = -2 N min(|d(t)|,
  mu_peak(v)) (the plant's eq. 5), so v0^2 - v1^2 = 4 N mu_peak x / M_v for a constant peak and demand. The
  measured distance (:func:`stopping_distances`) integrates the true speed of each decision interval (trapezoids)
  to the interval in which it fell below ``STOP_SPEED``, interpolated to the crossing. A run that ends on a
  slide event (a wheel past ``slip_limit``) or at the time limit has not stopped: it counts in ``stopped_share``,
  not in the extension.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from wheelrail_env.envs.config import EnvConfig, make_config
from wheelrail_env.errors import WheelrailError
from wheelrail_env.physics.creep import CreepCurve
from wheelrail_env.physics.curve_generator import HELDOUT_DISTRIBUTION
from wheelrail_env.physics.params import WheelsetParams

from .base import Agent
from .evaluation import TractionRun, run_traction
from .policies import PolicyConfig, PPOTraction

#: Speed at which the stopping test begins to brake, m/s: the plant's nominal speed (params.py, 72 km/h).
START_SPEED = 20.0
#: Speed at which a braking train counts as stopped, m/s: the environment's default ``min_speed``.
STOP_SPEED = 5.0
#: The brake the driver asks for in the stopping test, as adhesion: the lower end of the environment's high
#: demand (0.15-0.45), three times the highest peak the test runs on, so that the rail, not the driver, limits.
BRAKE_DEMAND = 0.15
#: Highest peak adhesion of a rail the stopping test runs on (issue #17: "low-adhesion patches, 0.05 and below").
LOW_ADHESION = 0.05
#: Time limit of a stopping run, as a multiple of the ideal's stopping time.
TIME_LIMIT_FACTOR = 3.0


#: The curve generator's held-out regions, refused as validation stopping rails (``stopping_config(split="train")``)
#: whatever the base config's own held-out list: a config refuses only the curves it lists.
HELD_OUT_DISTRIBUTIONS = (HELDOUT_DISTRIBUTION,)


class StoppingError(WheelrailError, ValueError):
    """A stopping test cannot be set up as asked (no low-adhesion curve, speeds out of order)."""


#: Initial speeds of the braking agent's training (and validation) episodes, m/s: down to just above the
#: environment's ``min_speed`` (5 m/s), where a braking episode ends, so that training meets every speed of a stop.
BRAKING_SPEED_RANGE = (6.0, 30.0)


class PPOBraking(PPOTraction):
    """PPO as wheel-slide protection: scales the driver's braking demand (BrakingControl-v0)."""

    kind = "ppo-wsp-braking"
    env_id = "WheelRail/BrakingControl-v0"
    # ppo-wsp's settings and budget (1M decisions, 32 side by side), braking
    defaults = PolicyConfig(timesteps=1_000_000, n_envs=32, eval_every=100_000,
                            env_options={"slip_penalty": 0.25, "mode": "braking",
                                         "speed_range": BRAKING_SPEED_RANGE}, hyperparameters={
        "n_steps": 128, "batch_size": 1024, "n_epochs": 5, "learning_rate": 5e-4, "gamma": 0.9, "gae_lambda": 0.9,
        "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -1.5}})


def agent_mode(agent: Agent) -> str | None:
    """"traction" or "braking": the mode a learned protection was trained in (its environment options); None
    for the rules, which read only magnitudes and protect in either."""
    options = getattr(agent, "env_options", None)
    if not isinstance(options, dict):
        return None
    return str(options.get("mode", "traction"))


def low_adhesion_curves(config: EnvConfig, speed: float = START_SPEED,
                        highest: float = LOW_ADHESION) -> tuple[CreepCurve, ...]:
    """The curves of ``config``'s split whose peak adhesion at ``speed`` is at most ``highest`` (+1e-9)."""
    return tuple(c for c in config.conditions if c.peak_on_grid(speed)[1] <= highest + 1e-9)


def stopping_config(curve: CreepCurve, base: EnvConfig | None = None, speed: float = START_SPEED,
                    stop_speed: float = STOP_SPEED, demand: float = BRAKE_DEMAND,
                    seconds: float | None = None, split: str = "heldout") -> EnvConfig:
    """``base`` as a stopping test on ``curve`` alone: braking, from ``speed`` to ``stop_speed`` (m/s), one
    constant demand ``demand`` (adhesion) for the whole run, ``seconds`` long (default: TIME_LIMIT_FACTOR x the
    ideal's time, at least 10 s). With ``split`` "heldout" the curve goes in as the only held-out condition: pass
    a held-out curve (a training one is refused by the config, as everywhere). With ``split`` "train" it goes in
    as the only training condition (validation on a training rail; a curve of ``base``'s held-out list, or one
    the generator's held-out region could draw, is refused)."""
    base = make_config(base)
    if split not in ("heldout", "train"):
        raise StoppingError(f"a stopping test runs on split 'heldout' or 'train', got {split!r}")
    if split == "train" and any(d.could_draw(curve) for d in HELD_OUT_DISTRIBUTIONS):
        raise StoppingError(f"{curve.name} lies in a held-out region of the curve generator; a validation stopping "
                            "test runs on training rails")
    if not 0 < stop_speed < speed:
        raise StoppingError(f"a stopping test needs 0 < stop_speed < speed, got {stop_speed} and {speed}")
    if seconds is None:
        params = base.plant_params
        _, ideal_seconds = ideal_stopping(curve, params, speed, stop_speed, demand, base.demand_rate,
                                          base.control_interval)
        seconds = max(10.0, math.ceil(TIME_LIMIT_FACTOR * ideal_seconds))
    conditions = {"heldout_conditions" if split == "heldout" else "train_conditions": (curve,)}
    return make_config(base, mode="braking", split=split, **conditions,
                       speed_range=(speed, speed), min_speed=stop_speed, demand_mix=(0.0, 0.0, 1.0),
                       high_demand=(demand, demand), demand_phase_seconds=(seconds + 1.0, seconds + 1.0),
                       episode_seconds=float(seconds))


def ideal_stopping(curve: CreepCurve, params: WheelsetParams, speed: float, stop_speed: float, demand: float,
                   demand_rate: float, tick: float) -> tuple[float, float]:
    """(distance m, time s) from ``speed`` to ``stop_speed`` of a wheelset delivering min(demand(t),
    mu_peak(v)) at every control tick of ``tick`` s, with the demand ramped from 0 at ``demand_rate`` per
    second (scenario._demand_profile: min(rate tick (k + 1), demand) at tick k) and the peak at the speed on
    the environment's grid (CreepCurve.peak_on_grid). Constant deceleration within a tick; the crossing of
    ``stop_speed`` solved within its tick. Inf for a rail or demand that does not brake."""
    per_adhesion = 2.0 * params.normal_load / params.vehicle_mass  # m/s^2 per unit of adhesion, eq. 5
    v, x, t, k = float(speed), 0.0, 0.0, 0
    limit = 1e7 / max(tick, 1e-12)
    while v > stop_speed:
        used = min(demand_rate * tick * (k + 1), demand, curve.peak_on_grid(v)[1])
        deceleration = per_adhesion * used
        if deceleration <= 0.0 or k > limit:
            return math.inf, math.inf
        end = v - deceleration * tick
        if end <= stop_speed:
            dt = (v - stop_speed) / deceleration
            return x + (v * v - stop_speed * stop_speed) / (2.0 * deceleration), t + dt
        x += 0.5 * (v + end) * tick
        v, t, k = end, t + tick, k + 1
    return x, t


def stopping_distances(run: TractionRun, speed: float, stop_speed: float) -> tuple[np.ndarray, np.ndarray]:
    """(distance (E,) m, stopped (E,) bool) of the runs in ``run``, begun at ``speed``: the trapezoids of the
    true speed over the intervals run, the last one cut where the speed crossed ``stop_speed`` (linear within
    the interval); a run stopped only if its speed fell below ``stop_speed`` without a slide event. The
    distance of a run that did not stop is the distance it ran."""
    dt = run.decision_interval
    episodes = len(run.slip_event)
    distances = np.zeros(episodes)
    stopped = np.zeros(episodes, dtype=bool)
    for e in range(episodes):
        speeds = np.concatenate([[speed], run.speed[e, run.alive[e]]])
        below = np.flatnonzero(speeds[1:] < stop_speed)
        if below.size and not run.slip_event[e]:
            last = int(below[0])  # interval index whose end is below stop_speed
            distances[e] = float(np.sum(0.5 * (speeds[1:last + 1] + speeds[:last]) * dt))
            before, after = speeds[last], speeds[last + 1]
            share = (before - stop_speed) / (before - after)
            distances[e] += share * dt * 0.5 * (before + stop_speed)
            stopped[e] = True
        else:
            distances[e] = float(np.sum(0.5 * (speeds[1:] + speeds[:-1]) * dt))
    return distances, stopped


def stopping_extension(distance: np.ndarray | float, ideal: np.ndarray | float) -> np.ndarray:
    """(distance - ideal) / ideal, elementwise: the share by which a stopping distance exceeds the ideal."""
    distance, ideal = np.asarray(distance, dtype=np.float64), np.asarray(ideal, dtype=np.float64)
    return (distance - ideal) / ideal


def run_stopping(agent: Agent, curves: tuple[CreepCurve, ...], episodes: int, seed: int,
                 base: EnvConfig | None = None, speed: float = START_SPEED, stop_speed: float = STOP_SPEED,
                 demand: float = BRAKE_DEMAND, progress: Callable[[int], None] | None = None,
                 split: str = "heldout") -> dict[str, Any]:
    """The stopping test of ``agent`` on each curve (:func:`stopping_config` on ``split``; ``episodes`` runs
    each, seeds ``seed + i``: tracks,
    sensors and speed-reference errors differ, the rail does not), JSON-ready: per curve its peak, the ideal
    distance and time, the mean distance, ``stopped_share``, the mean ``stopping_distance_extension`` over the
    runs that stopped (None if none did) and its largest, ``slide_events``; and over all curves the mean
    extension over every stopped run, ``stopped_share`` and ``slide_events``."""
    base = make_config(base)
    per_curve, extensions, stops, slides, runs = {}, [], 0, 0, 0
    for curve in curves:
        config = stopping_config(curve, base, speed, stop_speed, demand, split=split)
        ideal, ideal_seconds = ideal_stopping(curve, config.plant_params, speed, stop_speed, demand,
                                              config.demand_rate, config.control_interval)
        run = run_traction(agent, episodes, seed, config, progress=progress)
        distance, stopped = stopping_distances(run, speed, stop_speed)
        extension = stopping_extension(distance[stopped], ideal)
        per_curve[curve.name] = {
            "peak_adhesion": float(curve.peak_on_grid(speed)[1]), "ideal_distance_m": ideal,
            "ideal_seconds": ideal_seconds, "distance_m": float(distance.mean()),
            "stopped_share": float(stopped.mean()),
            "stopping_distance_extension": float(extension.mean()) if extension.size else None,
            "largest_extension": float(extension.max()) if extension.size else None,
            "slide_events": int(run.slip_event.sum())}
        extensions.extend(extension.tolist())
        stops, slides, runs = stops + int(stopped.sum()), slides + int(run.slip_event.sum()), runs + episodes
    return {"start_speed": speed, "stop_speed": stop_speed, "demand": demand, "episodes_per_curve": episodes,
            "curves": per_curve,
            "stopping_distance_extension": float(np.mean(extensions)) if extensions else None,
            "stopped_share": stops / runs if runs else None, "slide_events": slides}


__all__ = ["BRAKE_DEMAND", "BRAKING_SPEED_RANGE", "HELD_OUT_DISTRIBUTIONS", "LOW_ADHESION", "PPOBraking",
           "START_SPEED", "STOP_SPEED", "StoppingError", "agent_mode", "ideal_stopping", "low_adhesion_curves",
           "run_stopping", "stopping_config", "stopping_distances", "stopping_extension"]
