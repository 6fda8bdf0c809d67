"""train.py --search (issue #16, "Hyper-parameter search"): the YAML space is parsed into what the file says
(hand-written expectations, no Ray); bad files are refused with a readable error before Ray starts; the
ranking of search.json follows its rule; a two-trial classifier search runs end to end under ASHA and reports
the best configuration."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from agents.search import Distribution, SearchSpace, SearchSpaceError, _rank, parse_space, prepare_search, read_space

pytest.importorskip("yaml", reason="the search space is YAML: pip install 'wheelrail[ray]'")

ROOT = Path(__file__).resolve().parents[1]
needs_ray = pytest.mark.skipif(
    __import__("importlib.util").util.find_spec("ray") is None,
    reason="the search needs ray, from the ray extra: pip install 'wheelrail[ray]'")


def test_the_ppo_wsp_example_parses_into_its_distributions():
    assert read_space(ROOT / "examples" / "search_ppo_wsp.yaml", "ppo-wsp") == SearchSpace(
        agent="ppo-wsp", samples=8, seed=0,
        hyperparameters={"learning_rate": Distribution("loguniform", (("lower", 1e-4), ("upper", 2e-3)))},
        env_options={"slip_penalty": Distribution("uniform", (("lower", 0.05), ("upper", 1.0)))},
        budget={"timesteps": 400_000}, grace_period=1, reduction_factor=2)


def test_the_classifier_example_parses_into_its_distributions():
    space = read_space(ROOT / "examples" / "search_classifier.yaml", "classifier")
    assert space.hyperparameters["hidden"] == Distribution("choice", (("categories", ([64, 64], [128, 128],
                                                                                      [256, 256])),))
    assert space.hyperparameters["weight_decay"] == Distribution("loguniform", (("lower", 1e-6), ("upper", 1e-3)))
    assert (space.budget, space.grace_period) == ({"episodes": 256, "validation_episodes": 64, "epochs": 12}, 2)


def test_the_change_penalty_example_is_a_grid_no_trial_of_which_is_stopped():
    from agents.search import sample_configs, validation_rounds

    space = read_space(ROOT / "examples" / "search_ppo_change_penalty.yaml", "ppo")
    configs = sample_configs(space)
    assert [c["env_options"]["change_penalty"] for c in configs] == [1.0, 2.0, 4.0]
    assert all(c["env_options"]["observe_previous_estimate"] and c["hyperparameters"]["gamma"] == 0.9
               for c in configs)
    assert space.grace_period > validation_rounds("ppo", space.budget, configs[0]["env_options"])


def test_arguments_by_name_and_numbers_without_a_dot_read_as_the_positional_form():
    # PyYAML reads 1e-5 (no dot) as a string; the parser takes it as the number it means
    by_name = parse_space("hyperparameters: {learning_rate: {loguniform: {upper: 1e-3, lower: 1e-5}}}", "ppo")
    positional = parse_space("hyperparameters: {learning_rate: {loguniform: [1.0e-5, 1.0e-3]}}", "ppo")
    assert by_name == positional
    assert by_name.hyperparameters["learning_rate"].kwargs == {"lower": 1e-5, "upper": 1e-3}


def test_plain_values_are_fixed_and_optional_arguments_get_tunes_defaults():
    space = parse_space("hyperparameters: {gamma: 0.8, batch_size: {qrandint: [64, 1024]}}\n"
                        "env_options: {slip_penalty: {randn: []}}", "ppo-wsp")
    assert space.hyperparameters == {"gamma": 0.8, "batch_size": Distribution("qrandint", (("lower", 64),
                                                                                          ("upper", 1024), ("q", 1)))}
    assert space.env_options == {"slip_penalty": Distribution("randn", (("mean", 0.0), ("sd", 1.0)))}


@pytest.mark.parametrize("text,kind,message", [
    ("samples: 2\nsearch_space: {}", "ppo", "unknown key(s) ['search_space']"),
    ("hyperparameters: {hidden: {choice: [[64]]}}", "ppo-wsp", "ppo-wsp has no hyper-parameter(s) ['hidden']"),
    ("hyperparameters: {learning_rate: 0.1}", "threshold", "threshold has no hyper-parameter(s) ['learning_rate']; "
                                                          "it has none"),
    ("env_options: {slip_penalt: {uniform: [0, 1]}}", "ppo-wsp", "['slip_penalt'] are not environment options"),
    ("hyperparameters: {learning_rate: {lognormal: [0, 1]}}", "ppo", "'lognormal' is not a Ray Tune distribution"),
    ("hyperparameters: {learning_rate: {loguniform: [0.0, 1.0e-3]}}", "ppo", "needs a positive lower bound"),
    ("hyperparameters: {learning_rate: {uniform: [1, 1]}}", "ppo", "needs lower < upper"),
    ("hyperparameters: {learning_rate: {uniform: [0, 1, 2]}}", "ppo", "uniform takes 2 to 2 arguments"),
    ("hyperparameters: {learning_rate: {uniform: {low: 0, upper: 1}}}", "ppo", "unknown ['low']; missing ['lower']"),
    ("hyperparameters: {learning_rate: {uniform: [0, 1], choice: [1]}}", "ppo", "a distribution is one key"),
    ("hyperparameters: {batch_size: {randint: [1.5, 9]}}", "ppo", "randint needs whole numbers"),
    ("hyperparameters: {learning_rate: {choice: []}}", "ppo", "choice takes a non-empty list"),
    ("agent: dqn\nhyperparameters: {learning_rate: 0.1}", "ppo", "a search for 'dqn', not for --agent ppo"),
    ("samples: 0\nhyperparameters: {learning_rate: 0.1}", "ppo", "samples must be a whole number of at least 1"),
    ("budget: {steps: 5}\nhyperparameters: {learning_rate: 0.1}", "ppo", "unknown budget key(s) ['steps']"),
    ("samples: 3", "ppo", "nothing to search"),
    ("hyperparameters: [learning_rate]", "ppo", "hyperparameters must be a mapping"),
    ("- 1\n- 2", "ppo", "a search file is a mapping"),
    ("hyperparameters: {learning_rate: [1, 2}", "ppo", "is not valid YAML"),
    ("!!python/object/apply:os.system [echo hi]", "ppo", "is not valid YAML"),  # safe_load: no tags that run code
])
def test_a_bad_search_file_is_a_readable_search_space_error(text, kind, message):
    with pytest.raises(SearchSpaceError) as error:
        parse_space(text, kind, "space.yaml")
    assert message in str(error.value) and str(error.value).startswith("space.yaml")


@needs_ray
def test_a_searched_reward_weight_is_validated_with_the_runs_own_weight(tmp_path):
    space = parse_space("hyperparameters: {learning_rate: {loguniform: [1.0e-4, 1.0e-3]}}\n"
                        "env_options: {slip_penalty: {grid_search: [0.1, 0.9]}}", "ppo-wsp")
    trials = prepare_search("ppo-wsp", space, tmp_path, [0, 1], {"env_options": {"episode_seconds": 1.0}})
    assert [(t["index"], t["seed"], t["env_options"]["slip_penalty"]) for t in trials] == [
        (0, 0, 0.1), (0, 1, 0.1), (1, 0, 0.9), (1, 1, 0.9)]  # a configuration per grid value, every seed
    assert {t["validation_options"]["slip_penalty"] for t in trials} == {0.25}  # ppo-wsp's own (policies.py)
    assert trials[0]["hyperparameters"] == trials[1]["hyperparameters"]  # the seeds share the configuration
    assert not (tmp_path / ".tune").exists()


def test_the_rounds_a_trial_reports_are_the_eval_callbacks_validations_in_its_budget():
    """ppo-wsp: 32 episodes side by side, rollouts of n_steps = 128 decisions each, a validation every
    eval_every // 32 callback calls, eval_every min(100k, timesteps // 2) (agents/training.py)."""
    from agents.search import validation_rounds

    # 8192 decisions: 256 calls (2 whole rollouts), a validation every 4096 // 32 = 128 calls: 2
    assert validation_rounds("ppo-wsp", {"timesteps": 8192}, {}) == 2
    # 5000: ceil(5000 / 32) = 157 calls, run to 2 whole rollouts = 256; every 2500 // 32 = 78 calls: 3
    assert validation_rounds("ppo-wsp", {"timesteps": 5000}, {}) == 3
    # n_steps 16 (a searched hyper-parameter): 157 calls run to 160; every 78: 2
    assert validation_rounds("ppo-wsp", {"timesteps": 5000}, {}, {"n_steps": 16}) == 2
    # the default budget: 1M decisions, every 100k: 31,250 calls run to 31,360 (245 rollouts); every 3125: 10
    assert validation_rounds("ppo-wsp", {}, {}) == 10
    assert validation_rounds("classifier", {"epochs": 5}, {}) == 5 and validation_rounds("threshold", {}, {}) == 1


def test_the_best_configuration_is_the_highest_mean_over_seeds_that_all_ran_to_the_end():
    def trial(index, seed, final, stopped=False):
        return {"trial": index, "seed": seed, "config": {"hyperparameters": {"x": index}, "env_options": {}},
                "final": None if stopped else final, "stopped": stopped}
    trials = [trial(0, 0, 0.5), trial(0, 1, 0.7),   # mean 0.6
              trial(1, 0, 0.9), trial(1, 1, 0.2),   # mean 0.55
              trial(2, 0, 0.99), trial(2, 1, 0.0, stopped=True)]  # the best seed of all, but stopped on one
    record = _rank("classifier", "validation_accuracy", 3, SearchSpace(agent="classifier"), [0, 1], trials)
    assert record["best"]["trial"] == 0 and record["best"]["score"] == pytest.approx(0.6)
    assert record["best"]["folders"] == ["trial-0/seed-0", "trial-0/seed-1"]
    assert [c["score"] for c in record["configurations"]] == [pytest.approx(0.6), pytest.approx(0.55), None]
    assert record["configurations"][2]["stopped_seeds"] == [1]


def _train(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "RAY_DEDUP_LOGS": "0"}
    return subprocess.run([sys.executable, str(ROOT / "train.py"), *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=600, env=env)


@needs_ray
def test_a_bad_search_file_is_refused_before_ray_starts(tmp_path):
    space = tmp_path / "space.yaml"
    space.write_text("hyperparameters: {learning_rate: {lognormal: [0, 1]}}\n")
    completed = _train("--agent", "classifier", "--search", str(space), "--out", str(tmp_path / "out"))
    assert completed.returncode == 2
    assert completed.stderr.strip().splitlines()[-1].startswith(f"error: {space}: hyperparameters.learning_rate: "
                                                                "'lognormal' is not a Ray Tune distribution")
    assert not (tmp_path / "out").exists() and "Ray" not in completed.stdout + completed.stderr.split("error:")[0]


@needs_ray
def test_a_configuration_the_environment_refuses_fails_before_ray_starts(tmp_path):
    space = tmp_path / "space.yaml"
    space.write_text("env_options: {slip_penalty: {uniform: [-2.0, -1.0]}}\n")
    completed = _train("--agent", "threshold", "--search", str(space), "--out", str(tmp_path / "out"))
    assert completed.returncode == 2 and "configuration 0" in completed.stderr
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def search(tmp_path_factory):
    """A two-trial search of the classifier: a learning rate too small to learn anything against a usable one,
    3 epochs of 4 one-second episodes."""
    folder = tmp_path_factory.mktemp("search")
    space = folder / "space.yaml"
    space.write_text("hyperparameters:\n  learning_rate: {grid_search: [1.0e-9, 5.0e-2]}\n"
                     "budget: {episodes: 4, validation_episodes: 2, epochs: 3}\n")
    completed = _train("--agent", "classifier", "--search", str(space), "--out", str(folder / "out"), "--option",
                       "episode_seconds=1.0")
    assert completed.returncode == 0, completed.stdout[-2000:] + completed.stderr[-3000:]
    return {"out": folder / "out", "completed": completed,
            "record": json.loads((folder / "out" / "search.json").read_text())}


@needs_ray
def test_the_search_records_every_trial_with_its_config_and_reports(search):
    trials = search["record"]["trials"]
    assert [(t["trial"], t["seed"], t["config"]["hyperparameters"]["learning_rate"]) for t in trials] == [
        (0, 0, 1e-9), (1, 0, 5e-2)]
    for t in trials:
        assert [r["training_iteration"] for r in t["reports"]] == list(range(1, t["rounds"] + 1))
        assert [r["epoch"] for r in t["reports"]] == list(range(1, t["rounds"] + 1))  # one report an epoch
    assert search["record"]["scheduler"] == {"name": "ASHA", "max_t": 3, "time_attr": "training_iteration",
                                             "grace_period": 1, "reduction_factor": 2, "can_stop_early": True}


@needs_ray
def test_a_trial_asha_stopped_has_no_run_folder_and_a_finished_one_its_whole_folder(search):
    for t in search["record"]["trials"]:
        folder = search["out"] / f"trial-{t['trial']}" / "seed-0"
        assert t["error"] is None
        if t["stopped"]:
            assert t["rounds"] < 3 and not folder.exists() and t["folder"] is None
        else:
            assert t["rounds"] == 3 and t["folder"] == f"trial-{t['trial']}/seed-0"
            record = json.loads((folder / "train_config.json").read_text())
            assert record["hyperparameters"] == t["config"]["hyperparameters"]
            assert t["validation"] == json.loads((folder / "metrics.json").read_text())["validation"]


@needs_ray
def test_the_best_configuration_is_printed_and_is_the_best_finished_trial(search):
    record = search["record"]
    finished = [t for t in record["trials"] if t["final"] is not None]
    best = max(finished, key=lambda t: t["reports"][-1]["validation_accuracy"])
    assert record["best"]["trial"] == best["trial"] and record["best"]["seeds"] == [0]
    assert f"best: trial-{best['trial']} {json.dumps(best['config'])} seeds [0]" in search["completed"].stdout


def test_a_search_asking_a_supervised_agent_for_its_previous_answer_fails_before_ray_starts(tmp_path):
    space = parse_space("env_options: {observe_previous_estimate: true}", "classifier")
    with pytest.raises(SearchSpaceError, match="observe_previous_estimate is for the RL estimators"):
        prepare_search("classifier", space, tmp_path, [0], {})
