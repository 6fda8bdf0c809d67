"""Speed of the four-filter bank against a straightforward loop of filterpy KalmanFilter objects, and of the IMM
(imm.py) against filterpy's IMMEstimator on the same four models.

Prints figures; asserts nothing. Run: ``python benchmarks/bench_filter_bank.py [--samples 2000] [--batch 256]``.
Both sides process the same nonlinear-plant record (C_C at 90 % of its peak, FRA class 4, default sensors,
1 kHz). filterpy runs predict() and update() of four KalmanFilter objects per sample; our bank also keeps the
band-limited moving-window residuals. Targets (issue #3): at least 100 x filterpy, and 10,000 x real time for
one wheelset at 1 kHz.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from filterpy.kalman import IMMEstimator as FilterpyIMM
from filterpy.kalman import KalmanFilter

from wheelrail_env.estimation.bank import FilterBank
from wheelrail_env.estimation.filters import design_bank
from wheelrail_env.estimation.imm import IMMEstimator, posterior_covariance
from wheelrail_env.tools.simulate import SimulationConfig, simulate


def record(seconds: float) -> np.ndarray:
    """Gyro and accelerometer samples (n, 2) of the nonlinear plant."""
    run = simulate(SimulationConfig(condition="C_C", seconds=seconds, seed=0))
    return np.stack([run.measured["yaw_rate"][:, 0], run.measured["lateral_accel"][:, 0]], axis=-1)


def filterpy_rate(measurements: np.ndarray) -> float:
    """Samples per second of four filterpy KalmanFilters, predict + update each sample."""
    filters = []
    for f in design_bank():
        reference = KalmanFilter(dim_x=5, dim_z=2)
        reference.F, reference.H = f.transition, f.model.C
        reference.Q, reference.R, reference.P = f.process_covariance, f.measurement_covariance, f.prior_covariance
        filters.append(reference)
    start = time.perf_counter()
    for sample in measurements:
        for reference in filters:
            reference.predict()
            reference.update(sample)
    return len(measurements) / (time.perf_counter() - start)


def bank_rate(measurements: np.ndarray, batch: int = 1, chunk: int | None = None, repeats: int = 5) -> float:
    """Best-of-``repeats`` samples per second per wheelset of our bank, ``chunk`` samples per call."""
    streams = np.repeat(measurements[:, None, :], batch, axis=1)
    bank = FilterBank(batch_size=batch)
    bank.run(streams[:10])  # compile (or load the cache) outside the timing
    chunk = chunk or len(measurements)
    best = np.inf
    for _ in range(repeats):
        bank.reset()
        start = time.perf_counter()
        for first in range(0, len(measurements), chunk):
            bank.run(streams[first:first + chunk])
        best = min(best, time.perf_counter() - start)
    return len(measurements) / best


def filterpy_imm_rate(measurements: np.ndarray) -> float:
    """Samples per second of filterpy's IMMEstimator over the bank's four models, predict + update each sample."""
    filters = []
    for f in design_bank():
        reference = KalmanFilter(dim_x=5, dim_z=2)
        reference.F, reference.H = f.transition, f.model.C
        reference.Q, reference.R, reference.P = f.process_covariance, f.measurement_covariance, posterior_covariance(f)
        filters.append(reference)
    imm = IMMEstimator(design_bank())
    reference = FilterpyIMM(filters, imm.initial_probabilities, imm.transition)
    start = time.perf_counter()
    for sample in measurements:
        reference.predict()
        reference.update(sample)
    return len(measurements) / (time.perf_counter() - start)


def imm_rate(measurements: np.ndarray, batch: int = 1, repeats: int = 5) -> float:
    """Best-of-``repeats`` samples per second of our IMM on ``batch`` wheelsets at once (each wheelset advances
    that many samples per second), the whole record in one call."""
    streams = np.repeat(measurements[:, None, :], batch, axis=1)
    imm = IMMEstimator(batch_size=batch)
    imm.run(streams[:10])  # compile (or load the cache) outside the timing
    best = np.inf
    for _ in range(repeats):
        imm.reset()
        start = time.perf_counter()
        imm.run(streams)
        best = min(best, time.perf_counter() - start)
    return len(measurements) / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=2000, help="samples of the filterpy comparison")
    parser.add_argument("--seconds", type=float, default=60.0, help="length of the real-time measurements, s")
    parser.add_argument("--batch", type=int, default=256, help="wheelsets in the batched measurement")
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores visible; numba runs "
          "the bank on one thread; four filters, 1 s window, 20 Hz band limit; best of 5")
    data = record(max(args.seconds, args.samples / 1000.0))
    same = data[:args.samples]
    ours = bank_rate(same)
    theirs = filterpy_rate(same)
    print(f"same {args.samples} samples: bank {ours:12,.0f} samples/s, filterpy loop {theirs:10,.0f} samples/s, "
          f"ratio {ours / theirs:8,.0f} x (target >= 100)")
    long = data[:int(args.seconds * 1000)]
    for chunk in (None, 1000, 100):
        rate = bank_rate(long, chunk=chunk)
        label = "one call" if chunk is None else f"{chunk} samples per call"
        print(f"one wheelset, {args.seconds:g} s record, {label:22s}: {rate / 1000:10,.0f} x real time "
              "(target >= 10,000)")
    batched = bank_rate(long[:10_000], batch=args.batch, chunk=100, repeats=3)
    print(f"batch of {args.batch}, 10 s record, 100 samples per call: {batched / 1000:10,.0f} x real time per "
          f"wheelset, {args.batch * batched / 1000:12,.0f} wheelset-seconds per second")
    ours, theirs = imm_rate(same), filterpy_imm_rate(same)
    print(f"IMM, same {args.samples} samples: ours {ours:12,.0f} samples/s, filterpy IMMEstimator {theirs:10,.0f} "
          f"samples/s, ratio {ours / theirs:8,.0f} x")
    batched = imm_rate(long[:10_000], batch=args.batch, repeats=3)
    print(f"IMM, batch of {args.batch}, 10 s record: {batched / 1000:10,.0f} x real time per wheelset, "
          f"{args.batch * batched / 1000:10,.0f} wheelset-seconds per second ({1e6 / (args.batch * batched):.2f} us "
          "per sample and wheelset)")


if __name__ == "__main__":
    main()
