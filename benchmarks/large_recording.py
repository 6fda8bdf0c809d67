"""Memory and speed of ``python -m wheelrail_env estimate`` on a large recording, before and after streaming.

Writes a synthetic recording of ``--rows`` rows (time, yaw rate, lateral acceleration, speed, torque at 1 kHz;
``--irregular`` jitters the timestamps by up to 30 % and cuts gaps, so that it is resampled, and writes them to
the nanosecond, so that the median step takes a pass of its own) into a temporary
folder, then estimates it in a fresh process per path:

* ``before``: the command as it was, the whole file at once: read_recording, AdhesionEstimator.run,
  report.summarise and write_csv / write_json of the decimated series;
* ``after``: the command as it is (cli.main), which reads the file in chunks (recording.iter_recording, two
  passes), estimates chunk by chunk and writes the rows as they come (running.EstimateOutputs).

``--before-source DIR`` runs the before path with the package of DIR instead (a ``git archive`` or worktree
of an earlier commit: its own reader and writers, as they were).

Each process reports its peak resident memory (getrusage ru_maxrss), the memory after its imports and a
warm-up on a tiny file (the compiled kernels: the part that does not depend on the file), and the wall time
of the estimate; rows/s is rows of the file over that time. Both write --no-plot (the figure costs the same
either way). Prints a markdown table; nothing is kept unless --keep.

    python benchmarks/large_recording.py                  # 2,000,000 rows
    python benchmarks/large_recording.py --rows 500000 --irregular
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEADER = "time_s,yaw_rate_rad/s,lateral_accel_m/s2,speed_m/s,torque_Nm"


def write_recording(path: Path, rows: int, irregular: bool, seed: int = 0, block: int = 200_000) -> None:
    """A synthetic recording: noisy yaw rate and lateral acceleration, a speed from 20 to 24 m/s and back
    (filters redesigned on the way), a torque; 1 kHz, or jittered with gaps (``irregular``)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    clock = 0.0
    with open(path, "w") as handle:
        handle.write(HEADER + "\n")
        for start in range(0, rows, block):
            n = min(block, rows - start)
            k = np.arange(start, start + n)
            if irregular:
                steps = 1e-3 * rng.uniform(0.7, 1.3, n)
                steps[rng.random(n) < 2e-5] += 0.05  # a gap of 50 intervals every 50,000 rows or so
                time_s = clock + np.cumsum(steps)
                clock = float(time_s[-1])
            else:
                time_s = k * 1e-3
            phase = 2.0 * np.pi * k / max(rows, 1)
            columns = np.column_stack([time_s, 2e-3 * rng.standard_normal(n), 0.05 * rng.standard_normal(n),
                                       22.0 - 2.0 * np.cos(phase) + 0.01 * rng.standard_normal(n),
                                       2000.0 + 100.0 * rng.standard_normal(n)])
            time_format = "%.9f" if irregular else "%.6f"  # ns: steps of too many values for the median's table
            np.savetxt(handle, columns, fmt=[time_format, "%.6g", "%.6g", "%.5f", "%.1f"], delimiter=",")


def _before(recording: Path, out: Path) -> None:
    """The estimate command as it was before streaming (the whole file in memory)."""
    import argparse as _argparse

    from wheelrail_env.recorded.estimate import AdhesionEstimator, EstimatorConfig
    from wheelrail_env.recorded.recording import read_recording
    from wheelrail_env.recorded.report import low_adhesion_stretches, summarise, write_csv, write_json
    from wheelrail_env.tools.cli import estimate_assumptions

    whole = read_recording(recording)
    config = EstimatorConfig(sample_time=whole.sample_time)
    estimator = AdhesionEstimator(config)
    series = estimator.run(whole)
    stretches = low_adhesion_stretches(series)
    summary = summarise(series, stretches, estimator.redesigns)
    rows = series.decimate(0.1)
    settings = {"recording": whole.source, "columns": [list(c) for c in whole.columns], "every_s": 0.1,
                "calibration": None, **estimator.settings()}
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "estimate.csv")
    write_json(out / "estimate.json", settings, estimate_assumptions(whole, config, None,
                                                                     _argparse.Namespace(speed=None)), summary, rows)


def _after(recording: Path, out: Path) -> None:
    """The estimate command as it is."""
    from wheelrail_env.tools.cli import main

    with open(os.devnull, "w") as quiet:
        stdout, sys.stdout = sys.stdout, quiet
        try:
            status = main(["estimate", str(recording), "--out", str(out), "--no-plot"])
        finally:
            sys.stdout = stdout
    if status != 0:
        raise SystemExit(f"estimate failed with status {status}")


def _child(mode: str, recording: Path, out: Path, warmup: Path) -> dict:
    """Run one path in this (fresh) process and measure it."""
    work = _before if mode == "before" else _after
    work(warmup, out / "warmup")  # imports and compiled kernels: memory that does not depend on the file
    baseline = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    start = time.perf_counter()
    work(recording, out / mode)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    import wheelrail_env

    return {"mode": mode, "seconds": seconds, "peak_rss_mib": peak, "baseline_rss_mib": baseline,
            "package": str(Path(wheelrail_env.__file__).parent)}


def _measure(mode: str, recording: Path, out: Path, warmup: Path, source: Path = ROOT) -> dict:
    environment = {**os.environ, "PYTHONPATH": str(source), "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                   "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    result = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child", mode, "--csv", str(recording),
                             "--out", str(out), "--warmup", str(warmup)], env=environment, capture_output=True,
                            text=True, check=False)
    if result.returncode != 0:
        raise SystemExit(f"{mode} failed:\n{result.stderr}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="Writes only into a temporary "
                                     "folder (removed unless --keep).")
    parser.add_argument("--rows", type=int, default=2_000_000, help="rows of the synthetic recording (default 2M)")
    parser.add_argument("--irregular", action="store_true",
                        help="jittered timestamps with gaps, to the ns (resampled; the median takes a third pass)")
    parser.add_argument("--modes", default="before,after", help="which paths to run (default before,after)")
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder and say where")
    parser.add_argument("--before-source", type=Path, metavar="DIR",
                        help="run the before path with the wheelrail_env package found in DIR (e.g. a git archive "
                             "of an earlier commit) instead of this tree's")
    parser.add_argument("--child", choices=("before", "after"), help=argparse.SUPPRESS)
    parser.add_argument("--csv", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--warmup", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(_child(args.child, args.csv, args.out, args.warmup)))
        return 0
    if args.rows < 2000:
        parser.error("--rows must be at least 2000")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    if not modes or set(modes) - {"before", "after"}:
        parser.error("--modes takes before, after or both, comma-separated")
    folder = Path(tempfile.mkdtemp(prefix="large-recording-"))
    try:
        recording, warmup = folder / "recording.csv", folder / "warmup.csv"
        start = time.perf_counter()
        write_recording(recording, args.rows, args.irregular)
        write_recording(warmup, 2000, args.irregular, seed=1)
        size = recording.stat().st_size / 2**20
        if args.before_source:
            print(f"before: the package in {args.before_source}")
        print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores (shared), "
              f"Python {platform.python_version()}; recording: {args.rows:,} rows, {size:.0f} MiB"
              f"{', irregular timestamps' if args.irregular else ''} (written in {time.perf_counter() - start:.0f} s)")
        print()
        print("| path | seconds | rows/s | peak RSS (MiB) | after warm-up (MiB) | grown by the file (MiB) |")
        print("|---|---|---|---|---|---|")
        results = {}
        for mode in modes:
            source = args.before_source.resolve() if mode == "before" and args.before_source else ROOT
            r = _measure(mode, recording, folder / "out", warmup, source)
            results[mode] = r
            if args.before_source and mode == "before" and not r["package"].startswith(str(source)):
                raise SystemExit(f"the before path imported {r['package']}, not the package in {source}")
            print(f"| {mode} | {r['seconds']:.1f} | {args.rows / r['seconds']:,.0f} | {r['peak_rss_mib']:.0f} | "
                  f"{r['baseline_rss_mib']:.0f} | {r['peak_rss_mib'] - r['baseline_rss_mib']:.0f} |", flush=True)
        if {"before", "after"} <= set(results):
            before, after = results["before"], results["after"]
            grown = [r["peak_rss_mib"] - r["baseline_rss_mib"] for r in (before, after)]
            print(f"\nafter / before: {after['seconds'] / before['seconds']:.2f} x the time, "
                  f"{after['peak_rss_mib'] / before['peak_rss_mib']:.2f} x the peak memory; the whole-file path "
                  f"grew by {grown[0] * 2**20 / args.rows:.0f} bytes a row")
        if args.keep:
            print(f"\nkept {folder}")
    finally:
        if not args.keep:
            import shutil

            shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
