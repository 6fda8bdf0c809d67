"""Speed of the nonlinear plant: simulated seconds per wall second, one wheelset and a batch.

Prints figures; asserts nothing. Run: ``python benchmarks/bench_plant.py [--seconds 20] [--batch 256]``.
The environments need at least 200x real time for one wheelset and 5,000 wheelset-seconds per second for a
batch, on one core, at the default 1 ms step (issue #2).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from wheelrail_env import WheelsetParams, WheelsetPlant, creep_curve
from wheelrail_env.physics.track import fra_alignment, synthesise


def measure(batch: int, seconds: float, chunk_steps: int, condition: str, speed: float = 20.0,
            repeats: int = 5) -> float:
    """Best-of-``repeats`` wheelset-seconds simulated per wall second, stepping ``chunk_steps`` at a time."""
    params = WheelsetParams(speed=speed)
    tracks = [synthesise(fra_alignment(4), length=2000.0, seed=s) for s in range(min(batch, 8))]
    tracks = [tracks[b % len(tracks)] for b in range(batch)]
    torque = 0.8 * 2 * params.normal_load * params.wheel_radius * creep_curve(condition).peak_adhesion(params.speed)
    plant = WheelsetPlant(params, condition, tracks, batch_size=batch)
    plant.step(torque, 10)  # compile (or load the cache) outside the timing
    n_chunks = max(1, int(round(seconds / (plant.time_step * chunk_steps))))
    best = np.inf
    for _ in range(repeats):
        plant.reset()
        start = time.perf_counter()
        for _ in range(n_chunks):
            plant.step(torque, chunk_steps)
        best = min(best, time.perf_counter() - start)
    return batch * n_chunks * chunk_steps * plant.time_step / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per single measurement")
    parser.add_argument("--batch", type=int, default=256, help="wheelsets in the batched measurement")
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores visible; "
          "numba runs the plant on one thread; 1 ms step, traction at 80 % of peak, FRA class 4 track, "
          "best of 5")
    for chunk in (100, 1000):
        single = measure(1, args.seconds, chunk, "C_A")
        print(f"one wheelset, C_A, 20 m/s, {chunk:4d} steps per call: {single:8.0f} x real time (target >= 200)")
    batch_seconds = max(args.seconds / 20, 0.5)
    for condition, speed in (("C_A", 20.0), ("C_C", 20.0), ("polach-dry", 20.0), ("C_A", 5.0)):
        batched = measure(args.batch, batch_seconds, 100, condition, speed)
        print(f"batch of {args.batch}, {condition:10s} at {speed:4.0f} m/s, 100 steps per call: {batched:8.0f} "
              "wheelset-seconds per second (target >= 5,000)")


if __name__ == "__main__":
    main()
