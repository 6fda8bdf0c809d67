"""What the speed scripts (bench_plant.py, bench_filter_bank.py, bench_env.py) share: the machine line and an
interleaved best-of-N measurement of ours against a reference run in the same process.

Absolute speeds differ 2-3x between machines of the same kind (and on one machine shared with other jobs), so
the scripts lead with ratios against a reference measured alongside: each round runs every side once, the
order alternating from round to round, so that contention from other processes falls on both sides alike;
each side keeps its best round.

Everything runs on one thread, BLAS included: :func:`one_blas_thread`, called before numpy loads, sets
OPENBLAS_NUM_THREADS (and OMP_ and MKL_) to 1 unless they are set already. On a 2-core machine shared with other
jobs, multi-threaded OpenBLAS makes the small matrix solves of a filter design (done at environment resets)
milliseconds instead of microseconds (measured: a 10 x 10 solve_triangular 3.8 ms against 12 us at load 4),
which swamps the comparison. Run with OPENBLAS_NUM_THREADS=2 to see that.
"""

from __future__ import annotations

import os
import platform
import sys
from collections.abc import Callable, Mapping

#: Whether numpy was still unloaded when this module was imported (so that one_blas_thread could take effect).
_BLAS_BEFORE_NUMPY = "numpy" not in sys.modules


BLAS_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread() -> None:
    """Ask for one BLAS thread (unless the environment says otherwise); has effect only before numpy loads."""
    for name in BLAS_VARIABLES:
        os.environ.setdefault(name, "1")


def blas_text() -> str:
    """What BLAS threading the measurement ran with, as far as the environment variables tell."""
    setting = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    when = "set before numpy loaded" if _BLAS_BEFORE_NUMPY else "numpy was loaded before the script set it"
    return f"OPENBLAS_NUM_THREADS={setting} ({when})"


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (with ", AVX-512" when the CPU has it), else what platform says."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            lines = cpuinfo.read().splitlines()
    except OSError:
        return platform.processor() or platform.machine()
    model = next((line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")), "")
    flags = next((line.split(":", 1)[1].split() for line in lines if line.startswith("flags")), [])
    model = model or platform.processor() or platform.machine()
    return model + (", AVX-512" if "avx512f" in flags else "")


def machine_line(extra: str = "") -> str:
    """One line naming the machine the absolute figures came from: CPU model, cores, load when it started."""
    cores = os.cpu_count() or 1
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = cores
    try:
        load = f", load average {os.getloadavg()[0]:.1f} at start (other processes share the cores)"
    except OSError:
        load = ""
    cores_text = f"{cores} cores" + ("" if usable == cores else f" ({usable} usable)")
    python = f"Python {platform.python_version()}"
    line = f"machine: {cpu_model()}, {cores_text}{load}; {platform.system()}, {python}; {blas_text()}"
    return line + (f"; {extra}" if extra else "")


def interleaved_best(sides: Mapping[str, Callable[[], float]], repeats: int) -> dict[str, float]:
    """Best rate of each side over ``repeats`` rounds; every callable runs its workload once and returns its
    rate (work per second, higher is better). Round r runs the sides in order, reversed on odd rounds."""
    names = list(sides)
    best = {name: 0.0 for name in names}
    for round_ in range(max(1, repeats)):
        for name in names if round_ % 2 == 0 else reversed(names):
            best[name] = max(best[name], sides[name]())
    return best


def ratio_text(ours: float, reference: float) -> str:
    """ours / reference as "1,234x", "12.3x" or "0.123x"."""
    ratio = ours / reference
    if ratio >= 100:
        return f"{ratio:,.0f}x"
    if ratio >= 10:
        return f"{ratio:.1f}x"
    if ratio >= 1:
        return f"{ratio:.2f}x"
    return f"{ratio:.3f}x"


def table(header: list[str], rows: list[list[str]], out=None) -> None:
    """Print a markdown table."""
    out = out or sys.stdout
    print("| " + " | ".join(header) + " |", file=out)
    print("|" + "---|" * len(header), file=out)
    for row in rows:
        print("| " + " | ".join(row) + " |", file=out, flush=True)
