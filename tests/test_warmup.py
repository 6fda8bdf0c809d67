"""Claims of the set-up's warm-up (tools/warmup.py, ``python -m wheelrail_env warmup``): after it, a short run of
evaluate.py and of each command of the CLI meets no numba kernel signature the warm-up did not already compile
or load, so the user's first run does not compile; the CLI command runs; and benchmarks/first_run.py, which
measures it, answers --help."""

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: In a fresh process: warm up, list the kernels' signatures in memory, run the workloads, list them again.
SCRIPT = textwrap.dedent("""
    import sys
    from numba.core.registry import CPUDispatcher

    def signatures():
        return {(name, attr, str(sig)) for name, module in list(sys.modules.items())
                if name.startswith("wheelrail_env") for attr, obj in list(vars(module).items())
                if isinstance(obj, CPUDispatcher) and obj.__module__ == name for sig in obj.signatures}

    from wheelrail_env.tools.warmup import warmup
    warmup()
    warm = signatures()
    out = sys.argv[1]
    import evaluate
    from wheelrail_env.tools.cli import main
    # A one-run stopping test from 6 m/s runs the same kernels as the default's 16 runs from 20 m/s, in 4 s not 110.
    assert evaluate.main(["--episodes", "2", "--seconds", "1", "--stopping-episodes", "1", "--stopping-speed", "6",
                          "--out", out + "/evaluate"]) == 0
    assert main(["simulate", "--seconds", "0.5", "--no-plot", "--csv", out + "/sim.csv", "--out", out + "/sim"]) == 0
    assert main(["estimate", out + "/sim.csv", "--no-plot", "--out", out + "/estimate"]) == 0
    assert main(["paper", "--seconds", "5", "--repeats", "1", "--no-plot", "--out", out + "/paper"]) == 0
    for env in ("WheelRail/AdhesionEstimation-v0", "WheelRail/BrakingControl-v0"):
        assert main(["episode", "--env", env, "--seconds", "0.5", "--no-plot", "--out", out + "/" + env[10:]]) == 0
    missed = sorted(signatures() - warm)
    print("MISSED", len(missed))
    for name, attr, sig in missed:
        print(f"{name}.{attr} {sig}")
""")


def test_after_the_warmup_evaluate_and_the_cli_compile_nothing(tmp_path):
    result = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], cwd=ROOT, capture_output=True,
                            text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    report = result.stdout[result.stdout.index("MISSED"):]
    assert report.startswith("MISSED 0\n"), f"kernel signatures the warm-up leaves out:\n{report}"


def test_warmup_command_runs():
    result = subprocess.run([sys.executable, "-m", "wheelrail_env", "warmup"], cwd=ROOT, capture_output=True,
                            text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.startswith("numba kernels compiled or loaded from the cache in ")


def test_first_run_benchmark_answers_help():
    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "first_run.py"), "--help"], cwd=ROOT,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and "--episodes" in result.stdout
