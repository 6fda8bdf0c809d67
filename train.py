"""Train wheelrail's agents: the threshold classifier, the torch classifier, the IMM agent and stable-baselines3
policies.

Each run goes into its own folder (--out): the agent (agent.json and its model files), train_config.json,
the training curve (curve.csv, curve.png) and metrics.json with its figures on validation episodes (training
conditions, other seeds). The held-out conditions are never used here; evaluate.py scores on them.
A run folder is written whole or not at all: in a hidden sibling, swapped in when complete (an interrupted
run leaves the previous folder as it was), with run.json listing the run id and every file's sha256; a
second run on the same folder fails at once, and so does an unwritable one, before any training.

With --seeds, a sweep instead: one Ray Tune trial per (agent, seed) (the ray extra), on a local Ray started for
the run (one CPU a trial) or on a cluster (--address), each writing the run folder above into OUT/AGENT/seed-N;
complete run folders are skipped, so rerunning the command (or --resume) finishes an interrupted sweep; then
OUT/summary.json and a table give every validation figure's mean, interquartile mean and 95 % bootstrap
interval over the seeds (docs/scale.md).

Examples:
  python train.py --agent classifier --seed 0 --out runs/classifier
  python train.py --agent ppo-wsp --timesteps 1000000 --workers 2 --out runs/ppo-wsp-long
  python train.py --agent ppo-wsp-braking --out runs/ppo-wsp-braking   # wheel-slide protection, braking
  python train.py --agent all --out models          # what the shipped models/ folder holds
  python train.py --agent threshold --seeds 0 1 2 3 4 --out runs/sweep
  python train.py --agent all --seeds 0 1 2 3 4 --out /shared/sweep --address auto
  python train.py --agent ppo-wsp --search examples/search_ppo_wsp.yaml --out runs/search-ppo-wsp
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

try:
    from agents import AGENTS
    from agents.training import RUN_FILES, train_agent
except ModuleNotFoundError as error:  # the agents extra is not installed
    if error.name not in ("torch", "stable_baselines3", "tqdm", "matplotlib"):
        raise
    sys.exit(f'error: train.py needs {error.name}, from the agents extra: pip install "wheelrail[agents]"')
from wheelrail_env._output import check_output
from wheelrail_env.errors import WheelrailError

#: What --agent all trains, in this order (the WSP baselines are rules; their folders are written too).
ALL = ("threshold", "classifier", "ppo", "dqn", "ppo-wsp", "ppo-wsp-braking", "ppo-wsp-seeking",
       "ppo-wsp-braking-seeking", "full-torque", "reactive-wsp", "seeking-wsp", "oracle-wsp", "peak-oracle-wsp")


def _positive(text: str) -> int:
    """A count of at least 1 (episodes, decisions, epochs, workers), for argparse."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _option(text: str) -> tuple[str, object]:
    """KEY=VALUE with VALUE read as JSON where it parses (numbers, lists, true/false), else as a string."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"options are KEY=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 2)[2],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--agent", required=True, choices=sorted(AGENTS) + ["all"], help="agent kind to train")
    parser.add_argument("--seed", type=int, default=0, help="seed of every random source (default 0)")
    parser.add_argument("--seeds", type=int, nargs="+", metavar="N",
                        help="a sweep over these seeds as Ray Tune trials, into OUT/AGENT/seed-N (needs --out)")
    parser.add_argument("--search", type=Path, metavar="FILE.yaml",
                        help="a hyper-parameter search of the Ray Tune space in FILE.yaml under ASHA, into "
                             "OUT/trial-K/seed-N and OUT/search.json (needs --out; --seeds: each configuration's "
                             "seeds, default 0)")
    parser.add_argument("--address", help="sweep on the Ray cluster at ray://HOST:PORT or 'auto' (default: a "
                                          "local Ray started for the run)")
    parser.add_argument("--cpus-per-trial", type=float, default=1.0, help="CPUs a sweep trial takes (default 1)")
    parser.add_argument("--resume", action="store_true",
                        help="sweep: finish the sweep in --out (what rerunning the command does; this flag also "
                             "checks that --out holds one)")
    parser.add_argument("--out", type=Path, help="run folder (default runs/AGENT-seedN; with --agent all, one "
                                                 "subfolder per agent)")
    parser.add_argument("--workers", type=_positive, default=1,
                        help="worker processes: recording episodes (threshold, classifier, imm) or stable-baselines3 "
                             "SubprocVecEnv environments (RL; 1 = the native vector env in this process)")
    parser.add_argument("--episodes", type=_positive,
                        help="training episodes of the calibrated and supervised agents (default 1024)")
    parser.add_argument("--validation-episodes", type=_positive, help="validation episodes (default 256)")
    parser.add_argument("--timesteps", type=_positive, help="training decisions of the RL agents (default: per agent, "
                                                      "see docs/agents.md)")
    parser.add_argument("--epochs", type=_positive, help="epochs of the torch classifier (default 12)")
    parser.add_argument("--option", type=_option, action="append", default=[], metavar="KEY=VALUE",
                        help="environment option (an EnvConfig field), repeatable, e.g. --option window=0.5")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    kinds = ALL if args.agent == "all" else (args.agent,)
    if args.search is not None:
        return _search(args)
    if args.seeds is not None or args.resume or args.address:
        return _sweep(args, kinds)
    base = args.out or Path("runs" if args.agent == "all" else f"runs/{args.agent}-seed{args.seed}")
    options = dict(args.option)
    folders = {kind: base / kind if args.agent == "all" else base for kind in kinds}
    try:
        for out in folders.values():  # every destination, before minutes of training go into the first
            check_output(out, "train", RUN_FILES)
    except WheelrailError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    for kind, out in folders.items():
        started = time.perf_counter()
        try:
            metrics = train_agent(kind, out, seed=args.seed, workers=args.workers, episodes=args.episodes,
                                  validation_episodes=args.validation_episodes, timesteps=args.timesteps,
                                  epochs=args.epochs, env_options=options)
        except WheelrailError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print(f"interrupted: {out} was left as it was", file=sys.stderr)
            return 130
        figures = metrics["validation"]
        headline = (f"accuracy {figures['accuracy']:.3f}" if "accuracy" in figures
                    else f"utilisation {figures['utilisation']:.3f}, {figures['slip_events']} slip events")
        print(f"{kind}: validation {headline}; {time.perf_counter() - started:.0f} s; wrote {out}")
    return 0


def _sweep(args: argparse.Namespace, kinds: tuple[str, ...]) -> int:
    """train.py --seeds: the sweep (agents/sweep.py)."""
    from agents.sweep import RAY_MISSING, SUMMARY, run_sweep, summary_table

    if args.seeds is None or args.out is None:
        print("error: a sweep needs --seeds and --out (--address and --resume are sweep options)", file=sys.stderr)
        return 2
    if args.workers != 1:
        print("error: a sweep runs each trial with one worker; leave --workers out", file=sys.stderr)
        return 2
    try:
        import ray  # noqa: F401
    except ModuleNotFoundError:
        print(RAY_MISSING, file=sys.stderr)
        return 1
    train = {"episodes": args.episodes, "validation_episodes": args.validation_episodes,
             "timesteps": args.timesteps, "epochs": args.epochs, "env_options": dict(args.option)}
    try:
        result = run_sweep(kinds, args.seeds, args.out, train=train, address=args.address,
                           cpus_per_trial=args.cpus_per_trial, resume_only=args.resume)
    except WheelrailError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted: the complete run folders in {args.out} are kept; rerun the command to finish the sweep",
              file=sys.stderr)
        return 130
    finally:
        if "ray" in sys.modules and sys.modules["ray"].is_initialized():
            sys.modules["ray"].shutdown()
    name = " ".join(f"{kind}/seed-{seed}" for kind, seed in result.skipped)
    if result.skipped:
        print(f"skipped {len(result.skipped)} complete run(s): {name}")
    for kind, seed in result.trained:
        trial = result.trials.get((kind, seed))
        where = (f" on {trial['node']} in {trial['time_total_s']:.0f} s ({trial['compiled_kernels']} numba kernels "
                 "compiled)") if trial else ""
        print(f"trained {kind}/seed-{seed}{where}")
    for (kind, seed), error in result.failed.items():
        print(f"FAILED {kind}/seed-{seed}: {error}", file=sys.stderr)
    for kind, seed in result.not_run:
        print(f"NOT RUN {kind}/seed-{seed} (interrupted): rerun the command to finish the sweep", file=sys.stderr)
    print("\n" + summary_table(result.summary))
    print(f"\n{result.seconds:.0f} s; wrote {args.out / SUMMARY}")
    return 0 if result.ok else 1


def _search(args: argparse.Namespace) -> int:
    """train.py --search: the hyper-parameter search (agents/search.py)."""
    from agents.search import SEARCH, read_space, run_search, search_table
    from agents.sweep import RAY_MISSING

    if args.agent == "all" or args.out is None or args.resume or args.workers != 1:
        print("error: a search needs one --agent and --out (not --resume; each trial runs with one worker)",
              file=sys.stderr)
        return 2
    try:
        import ray  # noqa: F401
        import yaml  # noqa: F401
    except ModuleNotFoundError:
        print(RAY_MISSING.replace("--seeds", "--search"), file=sys.stderr)
        return 1
    try:
        space = read_space(args.search, args.agent)  # a bad file fails here, before Ray starts
    except WheelrailError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    train = {"episodes": args.episodes, "validation_episodes": args.validation_episodes,
             "timesteps": args.timesteps, "epochs": args.epochs, "env_options": dict(args.option)}
    try:
        result = run_search(args.agent, space, args.out, args.seeds, train=train, address=args.address,
                            cpus_per_trial=args.cpus_per_trial)
    except WheelrailError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted: the complete trial folders in {args.out} are kept", file=sys.stderr)
        return 130
    finally:
        if "ray" in sys.modules and sys.modules["ray"].is_initialized():
            sys.modules["ray"].shutdown()
    record = result.record
    for trial in record["trials"]:
        if trial["error"] or trial["final"] is None:
            state = "FAILED: " + (trial["error"] or "no run folder")
        else:
            state = f"{record['metric']} {trial['final']:.4g} after {trial['rounds']} round(s)"
        if trial["stopped"]:
            state = f"stopped by ASHA after {trial['rounds']} round(s)"
        print(f"trial-{trial['trial']}/seed-{trial['seed']}: {state}", file=sys.stderr if trial["error"] else None)
    print("\n" + search_table(record))
    best = record["best"]
    if best is None:
        print("\nno configuration ran to the end on every seed", file=sys.stderr)
    else:
        print(f"\nbest: trial-{best['trial']} {json.dumps(best['config'])} seeds {best['seeds']}: "
              f"{record['metric']} {best['score']:.4g} (per seed {json.dumps(best['per_seed'])})")
    print(f"{result.seconds:.0f} s; wrote {args.out / SEARCH}")
    return 0 if best is not None and not result.failed else 1


if __name__ == "__main__":
    sys.exit(main())
