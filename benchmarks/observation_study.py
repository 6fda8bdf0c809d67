"""Does the measured drive signals (torque, wheel creepages, speed) help the residual vector name the adhesion
class? Collects observations from AdhesionEstimation (native vector form) on the training conditions and on
the held-out ones, fits the same small classifier (torch MLP) on each observation set, and prints held-out
accuracy overall and per operating region. Writes JSON with --out.

    python benchmarks/observation_study.py [--envs 256] [--episodes 2] [--seed 0] [--out study.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from wheelrail_env import AdhesionEstimationVectorEnv  # noqa: E402
from wheelrail_env.envs.config import REGIONS  # noqa: E402
from wheelrail_env.envs.observation import RESIDUAL_NAMES  # noqa: E402


def collect(split: str, envs: int, episodes: int, seed: int) -> dict[str, np.ndarray]:
    """Observations (with measured signals) and truth of ``episodes`` full episodes of ``envs`` wheelsets."""
    env = AdhesionEstimationVectorEnv(envs, split=split)
    rows: dict[str, list] = {"observation": [], "label": [], "region": [], "on_patch": [], "peak": [], "track": [],
                             "speed": []}
    for episode in range(episodes):
        observation, info = env.reset(seed=seed + 10_000 * episode)
        for _ in range(env.config.max_steps):
            rows["observation"].append(observation)
            rows["label"].append(info["adhesion_class"])
            rows["region"].append(info["region_index"])
            rows["on_patch"].append(info["seconds_on_patch"])
            rows["peak"].append(info["peak_adhesion"])
            rows["track"].append(info["track"])
            rows["speed"].append(info["speed"])
            observation, _, _, _, info = env.step(np.zeros(envs, dtype=np.int64))
    return {key: np.concatenate(value) for key, value in rows.items()}


def fit(features: np.ndarray, labels: np.ndarray, n_classes: int, seed: int, epochs: int = 30) -> torch.nn.Module:
    """A 2x64 MLP on standardised features, Adam, cross-entropy."""
    torch.manual_seed(seed)
    mean, std = features.mean(axis=0), features.std(axis=0) + 1e-6
    model = torch.nn.Sequential(torch.nn.Linear(features.shape[1], 64), torch.nn.ReLU(), torch.nn.Linear(64, 64),
                                torch.nn.ReLU(), torch.nn.Linear(64, n_classes))
    x = torch.tensor((features - mean) / std, dtype=torch.float32)
    y = torch.tensor(labels, dtype=torch.int64)
    optimiser = torch.optim.Adam(model.parameters(), lr=3e-3)
    generator = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        for batch in torch.randperm(len(x), generator=generator).split(512):
            optimiser.zero_grad()
            torch.nn.functional.cross_entropy(model(x[batch]), y[batch]).backward()
            optimiser.step()
    model.mean, model.std = mean, std
    return model


def predict(model: torch.nn.Module, features: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        x = torch.tensor((features - model.mean) / model.std, dtype=torch.float32)
        return model(x).argmax(dim=1).numpy()


def report(predicted: np.ndarray, data: dict[str, np.ndarray], settled: float) -> dict[str, float]:
    """Accuracy overall, after ``settled`` s on a patch, and per region (settled samples)."""
    correct = predicted == data["label"]
    keep = data["on_patch"] >= settled
    out = {"all": float(correct.mean()), "settled": float(correct[keep].mean())}
    for index, region in enumerate(REGIONS):
        mask = keep & (data["region"] == index)
        out[region] = float(correct[mask].mean()) if mask.any() else float("nan")
        out[f"{region}_share"] = float(mask.mean())
    out["overestimates"] = float((predicted > data["label"])[keep].mean())
    return out


def breakdown(predicted: np.ndarray, data: dict[str, np.ndarray], settled: float) -> dict[str, float]:
    """Settled accuracy by track class and by speed band."""
    correct = predicted == data["label"]
    keep = data["on_patch"] >= settled
    out = {}
    for track in sorted(set(data["track"])):
        mask = keep & (data["track"] == track)
        out[f"track {track}"] = float(correct[mask].mean())
    for low, high in ((0, 20), (20, 25), (25, 30), (30, 100)):
        mask = keep & (data["speed"] >= low) & (data["speed"] < high)
        if mask.any():
            out[f"speed {low}-{high} m/s"] = float(correct[mask].mean())
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", type=int, default=256)
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--settled", type=float, default=1.5, help="seconds on a patch before a sample counts as "
                        "settled (the residual window is 1 s)")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    n_residuals = len(RESIDUAL_NAMES)
    feature_sets = (("residuals", slice(0, n_residuals)), ("residuals+measured", slice(None)))
    results: dict[str, dict[str, list]] = {name: {"validation": [], "heldout": [], "breakdown": []}
                                           for name, _ in feature_sets}
    for seed in args.seeds:
        train = collect("train", args.envs, args.episodes, 1000 * seed)
        validation = collect("train", args.envs // 2, 1, 1000 * seed + 1_000_000)
        heldout = collect("heldout", args.envs // 2, 1, 1000 * seed + 2_000_000)
        print(f"seed {seed}: {len(train['label'])} training, {len(validation['label'])} validation and "
              f"{len(heldout['label'])} held-out samples ({time.perf_counter() - start:.0f} s)")
        for name, columns in feature_sets:
            model = fit(train["observation"][:, columns], train["label"], 4, seed)
            predicted = predict(model, heldout["observation"][:, columns])
            results[name]["validation"].append(
                report(predict(model, validation["observation"][:, columns]), validation, args.settled))
            results[name]["heldout"].append(report(predicted, heldout, args.settled))
            results[name]["breakdown"].append(breakdown(predicted, heldout, args.settled))
    columns = ("all", "settled", "linear", "saturation", "slip", "overestimates")
    print(f"\nmean (min-max) over seeds {args.seeds}; per-region and over-estimate figures on settled samples")
    print("| observation | set | " + " | ".join(columns) + " |")
    print("|---|---|" + "---|" * len(columns))
    for name, sets in results.items():
        for set_name in ("validation", "heldout"):
            cells = []
            for column in columns:
                values = [r[column] for r in sets[set_name]]
                cells.append(f"{np.mean(values):.3f} ({min(values):.3f}-{max(values):.3f})")
            print(f"| {name} | {set_name} | " + " | ".join(cells) + " |")
    shares = results["residuals"]["heldout"][0]
    print("held-out region shares (settled, first seed): " +
          ", ".join(f"{r} {shares[r + '_share']:.2f}" for r in REGIONS))
    for name in results:
        keys = results[name]["breakdown"][0].keys()
        print(f"{name}, held-out settled accuracy: " +
              ", ".join(f"{k} {np.mean([b[k] for b in results[name]['breakdown']]):.3f}" for k in keys))
    if args.out:
        args.out.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "results": results},
                                       indent=2) + "\n")
    print(f"total {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
