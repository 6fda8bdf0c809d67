"""Train wheelrail's agents: the threshold classifier, the torch classifier, the IMM agent and stable-baselines3
policies.

Each run goes into its own folder (--out): the agent (agent.json and its model files), train_config.json,
the training curve (curve.csv, curve.png) and metrics.json with its figures on validation episodes (training
conditions, other seeds). The held-out conditions are never used here; evaluate.py scores on them.
A run folder is written whole or not at all: in a hidden sibling, swapped in when complete (an interrupted
run leaves the previous folder as it was), with run.json listing the run id and every file's sha256; a
second run on the same folder fails at once, and so does an unwritable one, before any training.

Examples:
  python train.py --agent classifier --seed 0 --out runs/classifier
  python train.py --agent ppo-wsp --timesteps 1000000 --workers 2 --out runs/ppo-wsp-long
  python train.py --agent all --out models          # what the shipped models/ folder holds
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

try:
    from agents import AGENTS
    from agents.training import train_agent
except ModuleNotFoundError as error:  # the agents extra is not installed
    if error.name not in ("torch", "stable_baselines3", "tqdm", "matplotlib"):
        raise
    sys.exit(f'error: train.py needs {error.name}, from the agents extra: pip install "wheelrail[agents]"')

#: What --agent all trains, in this order (the WSP baselines are rules; their folders are written too).
ALL = ("threshold", "classifier", "ppo", "dqn", "ppo-wsp", "full-torque", "reactive-wsp", "oracle-wsp")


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


if __name__ == "__main__":
    sys.exit(main())
