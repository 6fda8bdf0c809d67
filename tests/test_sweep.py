"""train.py --seeds end to end under a local Ray (issue #16): a two-trial sweep of a tiny agent writes every
seed's run folder and summary.json; a sweep interrupted after its first trial (run with one seed, then the
command with two) finishes without redoing it; a trial that fails is reported, not silently missing; the
summary's interval is the one an independent bootstrap gives; evaluate.py --runs SWEEP reports over seeds."""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray", reason="the sweep needs ray, from the ray extra: pip install 'wheelrail[ray]'")

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--episodes", "4", "--validation-episodes", "2", "--option", "episode_seconds=1.0"]


def _run(script: str, *args: str) -> subprocess.CompletedProcess:
    env = {"OPENBLAS_NUM_THREADS": "1", "RAY_DEDUP_LOGS": "0"}
    return subprocess.run([sys.executable, str(ROOT / script), *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=600, env={**os.environ, **env})


def _sweep(out: Path, *seeds: int, kind: str = "threshold") -> subprocess.CompletedProcess:
    return _run("train.py", "--agent", kind, "--seeds", *map(str, seeds), "--out", str(out), *TINY)


def _run_id(folder: Path) -> str:
    return json.loads((folder / "run.json").read_text())["run_id"]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """A sweep of two seeds, run as if interrupted after its first trial: seed 0 alone, then seeds 0 and 1."""
    out = tmp_path_factory.mktemp("sweep") / "threshold-sweep"
    first = _sweep(out, 0)
    assert first.returncode == 0, first.stderr[-3000:]
    first_id = _run_id(out / "threshold" / "seed-0")
    second = _sweep(out, 0, 1)
    assert second.returncode == 0, second.stderr[-3000:]
    return {"out": out, "first": first, "second": second, "first_id": first_id}


def test_a_two_trial_sweep_writes_each_seeds_run_folder_under_ray(sweep):
    for seed in (0, 1):
        folder = sweep["out"] / "threshold" / f"seed-{seed}"
        assert json.loads((folder / "train_config.json").read_text())["seed"] == seed
        assert (folder / "agent.json").is_file() and (folder / "metrics.json").is_file()
    assert any((sweep["out"] / ".tune").iterdir()), "Tune's records go in DIR/.tune"


def test_the_resumed_sweep_skips_the_complete_seed_and_trains_only_the_missing_one(sweep):
    assert _run_id(sweep["out"] / "threshold" / "seed-0") == sweep["first_id"]
    assert "skipped 1 complete run(s): threshold/seed-0" in sweep["second"].stdout
    assert "trained threshold/seed-1" in sweep["second"].stdout
    assert "trained threshold/seed-0" not in sweep["second"].stdout


def test_the_trials_compile_no_numba_kernel_with_the_warm_cache(sweep):
    for line in (sweep["first"].stdout + sweep["second"].stdout).splitlines():
        if line.startswith("trained "):
            assert "(0 numba kernels compiled)" in line, line


def test_the_summary_gives_each_validation_figure_over_both_seeds(sweep):
    summary = json.loads((sweep["out"] / "summary.json").read_text())
    record = summary["agents"]["threshold"]
    assert record["seeds"] == [0, 1] and record["missing"] == []
    accuracy = record["figures"]["accuracy"]
    values = [json.loads((sweep["out"] / "threshold" / f"seed-{s}" / "metrics.json").read_text())["validation"]
              ["accuracy"] for s in (0, 1)]
    assert accuracy["per_seed"] == {"0": values[0], "1": values[1]}
    assert accuracy["mean"] == pytest.approx(np.mean(values))
    assert "| threshold | accuracy | 2 |" in sweep["second"].stdout


def test_the_summarys_interval_is_an_independent_bootstraps(sweep):
    """The percentile bootstrap written out here (resample the seeds with replacement, 10,000 times, with
    summary.json's generator), against the mean interval summary.json gives."""
    figure = json.loads((sweep["out"] / "summary.json").read_text())["agents"]["threshold"]["figures"]["peak_mae"]
    values = np.array([figure["per_seed"]["0"], figure["per_seed"]["1"]])
    draws = np.random.default_rng(0).integers(0, 2, size=(10_000, 2))
    means = [sum(values[i] for i in row) / 2 for row in draws]
    assert figure["mean_interval"] == pytest.approx(list(np.percentile(means, [2.5, 97.5])), abs=1e-12)
    # and the ends are what two seeds allow: both drawn from the lower, and both from the higher
    assert figure["mean_interval"] == pytest.approx([values.min(), values.max()])


def test_a_failing_trial_is_reported_and_the_summary_names_the_missing_seed(tmp_path):
    out = tmp_path / "sweep"
    (out / "threshold").mkdir(parents=True)
    with open(out / "threshold" / ".seed-1.lock", "w") as lock:  # another run holds seed 1's folder
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        completed = _sweep(out, 0, 1)
    assert completed.returncode == 1, completed.stdout[-2000:] + completed.stderr[-2000:]
    assert "FAILED threshold/seed-1" in completed.stderr
    summary = json.loads((out / "summary.json").read_text())["agents"]["threshold"]
    assert summary["seeds"] == [0] and summary["missing"] == [1]


def test_a_sweep_with_other_settings_than_its_complete_runs_is_refused(sweep):
    completed = _run("train.py", "--agent", "threshold", "--seeds", "0", "--out", str(sweep["out"]),
                     "--episodes", "5", "--validation-episodes", "2", "--option", "episode_seconds=1.0")
    assert completed.returncode == 2 and "was trained with" in completed.stderr


def test_evaluate_on_a_sweep_reports_each_figure_over_the_seeds(sweep, tmp_path):
    out = tmp_path / "evaluation"
    completed = _run("evaluate.py", "--runs", str(sweep["out"]), "--no-baselines", "--episodes", "2", "--seconds",
                     "1", "--out", str(out))
    assert completed.returncode == 0, completed.stderr[-2000:]
    results = json.loads((out / "results.json").read_text())
    assert set(results["estimation"]) == {"threshold/seed-0", "threshold/seed-1"}
    accuracy = results["over_seeds"]["estimation"]["threshold"]["accuracy"]
    per_seed = [results["estimation"][f"threshold/seed-{s}"]["accuracy"] for s in (0, 1)]
    assert accuracy["per_seed"] == {"0": per_seed[0], "1": per_seed[1]}
    assert accuracy["mean"] == pytest.approx(np.mean(per_seed))
    assert "| threshold | accuracy | 2 |" in completed.stdout


def test_a_seed_folder_holding_foreign_files_fails_before_any_trial(tmp_path):
    (tmp_path / "threshold" / "seed-0").mkdir(parents=True)
    (tmp_path / "threshold" / "seed-0" / "notes.txt").write_text("mine")
    completed = _sweep(tmp_path, 0)
    assert completed.returncode == 2 and "notes.txt" in completed.stderr
    assert not (tmp_path / ".tune").exists()  # Tune never started


def test_a_sweep_asking_a_supervised_agent_for_its_previous_answer_fails_before_ray_starts(tmp_path):
    from agents.base import AgentError
    from agents.sweep import run_sweep

    with pytest.raises(AgentError, match="observe_previous_estimate is for the RL estimators"):
        run_sweep(["threshold"], [0], tmp_path / "sweep", train={"env_options": {"observe_previous_estimate": True}})
    assert not (tmp_path / "sweep").exists()


def _residual_folder(folder: Path, base: dict) -> Path:
    """A complete run folder's records as a residual policy of the seeking rule ``base`` leaves them."""
    from agents.sweep import expected_budget
    from wheelrail_env.envs.config import make_config
    from wheelrail_env.envs.observation import observation_names

    folder.mkdir()
    (folder / "train_config.json").write_text(json.dumps({"budget": expected_budget({}), "env_options": {}}))
    names = list(observation_names(make_config(), drive=True))
    (folder / "agent.json").write_text(json.dumps({"feature_names": names, "settings": {"base": base}}))
    return folder


def test_a_residual_of_another_seeking_rule_is_refused_not_mixed_in(tmp_path):
    """A sweep resumed after the rule changed would skip the old seeds as complete and train the new ones on
    today's rule: one summary over two rules."""
    from agents.seeking import SeekingWSP
    from agents.sweep import SweepError, _check_settings
    from wheelrail_env.envs.config import make_config
    from wheelrail_env.envs.observation import observation_names

    today = SeekingWSP(observation_names(make_config(), drive=True)).settings()
    _check_settings(_residual_folder(tmp_path / "today", today), {})  # the same rule: accepted
    earlier = {k: v for k, v in today.items() if k != "reach_speed"}  # stop 25's record: no reach speed
    with pytest.raises(SweepError, match="seeking rule"):
        _check_settings(_residual_folder(tmp_path / "earlier", earlier), {})


def _policy_folder(folder: Path, kind: str, given: dict, used: dict) -> Path:
    """A complete run folder's records as a policy of ``kind`` leaves them: the options given on the command line
    (train_config.json) and those it trained on (agent.json)."""
    from agents.sweep import expected_budget

    folder.mkdir()
    (folder / "train_config.json").write_text(json.dumps({"budget": expected_budget({}), "env_options": given}))
    (folder / "agent.json").write_text(json.dumps({"kind": kind, "settings": {"env_options": used}}))
    return folder


def test_a_policy_trained_before_its_default_changed_is_refused_not_mixed_in(tmp_path):
    """ppo-wsp-braking-seeking's slide penalty became 30 in stop 28: a seed trained on the environment's 10 with no
    option given is not the training a sweep without options runs now."""
    from agents.residual import PPOSeekingBraking
    from agents.sweep import SweepError, _check_settings
    from agents.training import jsonable

    before = {k: v for k, v in jsonable(PPOSeekingBraking.defaults.env_options).items() if k != "termination_penalty"}
    with pytest.raises(SweepError, match="was trained with"):
        _check_settings(_policy_folder(tmp_path / "before", "ppo-wsp-braking-seeking", {}, before), {})
    # the same seed asked for with the penalty it had, given as an option: the same training, accepted
    _check_settings(tmp_path / "before", {"env_options": {"termination_penalty": 10.0}})


def test_a_policy_given_todays_default_as_an_option_is_the_same_training(tmp_path):
    from agents.residual import PPOSeekingBraking
    from agents.sweep import _check_settings
    from agents.training import jsonable

    used = jsonable(PPOSeekingBraking.defaults.env_options)
    _check_settings(_policy_folder(tmp_path / "given", "ppo-wsp-braking-seeking", {"termination_penalty": 30},
                                   used), {})


def test_a_policy_folder_recording_options_this_version_cannot_build_is_named(tmp_path):
    from agents.sweep import SweepError, _check_settings

    folder = _policy_folder(tmp_path / "old", "ppo-wsp-braking-seeking", {}, {"windw": 1.0})
    with pytest.raises(SweepError, match="old.*cannot build"):
        _check_settings(folder, {})
