"""Speed of the environments: decisions (env steps) per second and the matching real-time factor.

Prints figures; asserts nothing. Run: ``python benchmarks/bench_env.py [--steps 2000] [--envs 256]``.
Every figure is the best of ``--repeats`` runs of a random agent from a warm start (numba's cache loaded, the
filter designs of the speed grid made), resets included as episodes end. One decision is 0.1 s of simulated
time at 1 kHz (plant, sensors, drive, four-filter bank), so the real-time factor is steps/s x 0.1 per
wheelset. Targets (issue #4), on one core: 1,000 steps/s for one environment, 20,000 vectorised.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

import wheelrail_env  # noqa: F401 - registers the ids

IDS = ("WheelRail/AdhesionEstimation-v0", "WheelRail/TractionControl-v0")


def single_rate(env_id: str, steps: int, repeats: int) -> float:
    """Steps per second of one gymnasium.make'd environment (with gymnasium's default wrappers)."""
    env = gym.make(env_id)
    env.action_space.seed(0)
    env.reset(seed=0)
    for _ in range(steps):  # warm-up pass: designs of the speed grid, caches
        if any(env.step(env.action_space.sample())[2:4]):
            env.reset()
    best = np.inf
    for _ in range(repeats):
        env.reset(seed=1)
        start = time.perf_counter()
        for _ in range(steps):
            if any(env.step(env.action_space.sample())[2:4]):
                env.reset()
        best = min(best, time.perf_counter() - start)
    return steps / best


def vector_rate(env_id: str, num_envs: int, steps: int, repeats: int, mode: str | None) -> float:
    """Sub-environment steps per second of a vector environment (``mode``: "sync", or None for the native)."""
    if mode is None:
        env = gym.make_vec(env_id, num_envs=num_envs)
    else:
        env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=mode)
    env.action_space.seed(0)
    env.reset(seed=0)
    for _ in range(steps):
        env.step(env.action_space.sample())
    best = np.inf
    for _ in range(repeats):
        env.reset(seed=1)
        start = time.perf_counter()
        for _ in range(steps):
            env.step(env.action_space.sample())
        best = min(best, time.perf_counter() - start)
    env.close()
    return num_envs * steps / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="steps of the single-environment runs")
    parser.add_argument("--envs", type=int, default=256, help="wheelsets of the native vector form")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores visible; numba and the "
          f"environments run on one thread; random agent, resets included; best of {args.repeats}")
    print("| environment | form | steps/s | simulated s per s (all wheelsets) | real time, per wheelset | target |")
    print("|---|---|---|---|---|---|")
    for env_id in IDS:
        name = env_id.split("/")[1]
        rate = single_rate(env_id, args.steps, args.repeats)
        print(f"| {name} | one env (gymnasium.make) | {rate:,.0f} | {0.1 * rate:,.0f} | {0.1 * rate:,.0f} x | "
              "1,000 steps/s |")
        rate = vector_rate(env_id, 16, max(args.steps // 16, 50), args.repeats, "sync")
        print(f"| {name} | SyncVectorEnv of 16 | {rate:,.0f} | {0.1 * rate:,.0f} | {0.1 * rate / 16:,.0f} x | |")
        rate = vector_rate(env_id, args.envs, max(args.steps // 20, 50), args.repeats, None)
        print(f"| {name} | native vector of {args.envs} | {rate:,.0f} | {0.1 * rate:,.0f} | "
              f"{0.1 * rate / args.envs:,.1f} x | 20,000 steps/s |")


if __name__ == "__main__":
    main()
