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
from wheelrail_env.config import REGIONS  # noqa: E402
from wheelrail_env.observation import RESIDUAL_NAMES  # noqa: E402


def collect(split: str, envs: int, episodes: int, seed: int) -> dict[str, np.ndarray]:
    """Observations (with measured signals) and truth of ``episodes`` full episodes of ``envs`` wheelsets."""
    env = AdhesionEstimationVectorEnv(envs, split=split)
    rows: dict[str, list] = {"observation": [], "label": [], "region": [], "on_patch": [], "peak": []}
    for episode in range(episodes):
        observation, info = env.reset(seed=seed + 10_000 * episode)
        for _ in range(env.config.max_steps):
            rows["observation"].append(observation)
            rows["label"].append(info["adhesion_class"])
            rows["region"].append(info["region_index"])
            rows["on_patch"].append(info["seconds_on_patch"])
            rows["peak"].append(info["peak_adhesion"])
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", type=int, default=256)
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--settled", type=float, default=1.5, help="seconds on a patch before a sample counts as "
                        "settled (the residual window is 1 s)")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    train = collect("train", args.envs, args.episodes, args.seed)
    validation = collect("train", args.envs // 2, 1, args.seed + 1_000_000)
    heldout = collect("heldout", args.envs // 2, 1, args.seed + 2_000_000)
    print(f"collected {len(train['label'])} training, {len(validation['label'])} validation and "
          f"{len(heldout['label'])} held-out samples in {time.perf_counter() - start:.1f} s")
    n_residuals = len(RESIDUAL_NAMES)
    results = {}
    for name, columns in (("residuals", slice(0, n_residuals)), ("residuals+measured", slice(None))):
        model = fit(train["observation"][:, columns], train["label"], 4, args.seed)
        results[name] = {
            "validation": report(predict(model, validation["observation"][:, columns]), validation, args.settled),
            "heldout": report(predict(model, heldout["observation"][:, columns]), heldout, args.settled),
        }
    print("| observation | set | all | settled | linear | saturation | slip | over-estimates |")
    print("|---|---|---|---|---|---|---|---|")
    for name, sets in results.items():
        for set_name, r in sets.items():
            print(f"| {name} | {set_name} | {r['all']:.3f} | {r['settled']:.3f} | {r['linear']:.3f} | "
                  f"{r['saturation']:.3f} | {r['slip']:.3f} | {r['overestimates']:.3f} |")
    shares = results["residuals"]["heldout"]
    print("held-out region shares (settled): " + ", ".join(f"{r} {shares[r + '_share']:.2f}" for r in REGIONS))
    if args.out:
        args.out.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "results": results},
                                       indent=2) + "\n")
    print(f"total {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
