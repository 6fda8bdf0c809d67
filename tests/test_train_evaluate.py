"""train.py and evaluate.py end to end, on tiny budgets, as a user runs them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--episodes", "4", "--validation-episodes", "2", "--timesteps", "64", "--epochs", "1",
        "--option", "episode_seconds=1.0"]


def _run(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / script), *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=600)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    for kind in ("threshold", "classifier", "ppo-wsp"):
        completed = _run("train.py", "--agent", kind, "--out", str(base / kind), *TINY)
        assert completed.returncode == 0, completed.stderr[-2000:]
    return base


def test_train_writes_a_complete_run_folder(runs):
    for name in ("agent.json", "model.pt", "train_config.json", "curve.csv", "curve.png", "metrics.json"):
        assert (runs / "classifier" / name).exists(), name


def test_train_records_the_agents_figures_on_its_validation_episodes(runs):
    """metrics.json's accuracy is the saved agent's on the run seed's validation block (agents/seeds.py): the
    same episodes, recorded again here, give the same figure to the last bit."""
    from agents import load_agent
    from agents.data import record_episodes
    from agents.evaluation import estimation_metrics, run_estimator
    from agents.seeds import validation_seed

    metrics = json.loads((runs / "threshold" / "metrics.json").read_text())
    validation = record_episodes(episodes=2, envs=2, seed=validation_seed(0, 2), episode_seconds=1.0)
    estimates, peaks = run_estimator(load_agent(runs / "threshold"), validation)
    assert metrics["validation"]["accuracy"] == estimation_metrics(estimates, peaks, validation, 4)["accuracy"]


def test_train_help_lists_every_agent():
    completed = _run("train.py", "--help")
    assert completed.returncode == 0
    for kind in ("threshold", "classifier", "ppo", "dqn", "ppo-wsp", "ppo-wsp-braking", "reactive-wsp", "seeking-wsp",
                 "oracle-wsp", "peak-oracle-wsp"):
        assert kind in completed.stdout


def test_train_rejects_an_unknown_environment_option(tmp_path):
    completed = _run("train.py", "--agent", "threshold", "--out", str(tmp_path), "--option", "windw=1")
    assert completed.returncode == 2 and "windw" in completed.stderr


def test_evaluate_runs_end_to_end_on_given_runs(runs, tmp_path):
    out = tmp_path / "evaluation"
    completed = _run("evaluate.py", "--runs", str(runs / "threshold"), str(runs / "classifier"),
                     str(runs / "ppo-wsp"), "--episodes", "3", "--seconds", "2", "--out", str(out))
    assert completed.returncode == 0, completed.stderr[-2000:]
    results = json.loads((out / "results.json").read_text())
    assert set(results["estimation"]) == {"threshold", "classifier"}
    assert set(results["traction"]) == {"ppo-wsp", "ppo-wsp+guard", "full-torque", "reactive-wsp", "seeking-wsp",
                                        "oracle-wsp", "peak-oracle-wsp"}  # the learned one also under the guard
    assert results["braking"] == {}  # no braking agent, no --braking: no braking section
    for name in ("confusion.png", "timeline.png", "traction.png", "estimation.csv", "traction.csv"):
        assert (out / name).exists(), name
    assert "| threshold |" in completed.stdout and "| reactive-wsp |" in completed.stdout


def test_evaluate_reports_regions_boundary_distance_and_calibration(runs, tmp_path):
    out = tmp_path / "evaluation"
    completed = _run("evaluate.py", "--runs", str(runs / "classifier"), "--no-baselines", "--episodes", "2",
                     "--seconds", "2", "--out", str(out))
    assert completed.returncode == 0, completed.stderr[-2000:]
    figures = json.loads((out / "results.json").read_text())["estimation"]["classifier"]
    for name in ("unsafe_by_region", "accuracy_by_region_and_condition", "accuracy_by_class", "accuracy_by_curve",
                 "accuracy_by_boundary_distance", "accuracy_by_region_and_boundary_distance"):
        assert figures[name], name
    assert len(figures["calibration"]["reliability"]) == 10


def test_evaluate_loads_a_saved_guarded_folder_after_the_registered_kinds(tmp_path):
    import evaluate
    from agents.guard import GuardedProtection, SlipGuard
    from agents.wsp import FullTorque
    from wheelrail_env.envs.config import make_config
    from wheelrail_env.envs.observation import observation_names

    names = observation_names(make_config(), drive=True)
    folder = GuardedProtection(FullTorque(names), SlipGuard(0.08)).save(tmp_path / "guarded")
    agents = evaluate.load_agents([folder], tmp_path, baselines=True)
    assert list(agents)[-1] == "guarded" and "reactive-wsp" in agents  # a wrapper kind sorts after the registry's


def test_evaluate_builds_the_baselines_for_the_model_the_agents_learned_on(tmp_path):
    """The seeking rule reads the vehicle's spin: beside agents of the paper's model it is built for the paper's
    wheelset (and must run that model), beside none for the default's."""
    import evaluate
    from agents.seeking import spin_factor
    from agents.wsp import FullTorque
    from wheelrail_env.envs.config import make_config
    from wheelrail_env.envs.observation import observation_names
    from wheelrail_env.physics.params import PAPER_WHEELSET, REALISTIC_WHEELSET

    names = observation_names(make_config(model="paper"), drive=True)
    paper = FullTorque(names)
    paper.env_model = "paper"  # as train.py records a learned agent's
    agents = {"paper-agent": paper}
    evaluate.add_baselines(agents, set(agents))
    assert agents["seeking-wsp"].spin_factor == spin_factor(PAPER_WHEELSET)
    assert agents["seeking-wsp"].required_env_options["model"] == "paper"
    alone: dict = {}
    evaluate.add_baselines(alone, set())
    assert alone["seeking-wsp"].spin_factor == spin_factor(REALISTIC_WHEELSET)
    assert alone["seeking-wsp"].required_env_options["model"] == "realistic"


def test_utilisation_relative_to_the_peak_oracle_by_hand():
    import evaluate

    results = {"peak-oracle-wsp": {"utilisation": 0.8}, "ppo-wsp": {"utilisation": 0.76}}
    evaluate.relative_to_peak_oracle(results)
    assert results["ppo-wsp"]["utilisation_vs_peak_oracle"] == pytest.approx(0.95)  # 0.76 / 0.8
    assert results["peak-oracle-wsp"]["utilisation_vs_peak_oracle"] == 1.0
    alone = {"ppo-wsp": {"utilisation": 0.76}}
    evaluate.relative_to_peak_oracle(alone)  # no peak oracle among them: nothing to compare with
    assert "utilisation_vs_peak_oracle" not in alone["ppo-wsp"]


def test_evaluate_runs_the_braking_section_for_a_braking_agent(tmp_path):
    run = tmp_path / "ppo-wsp-braking"
    completed = _run("train.py", "--agent", "ppo-wsp-braking", "--out", str(run), *TINY)
    assert completed.returncode == 0, completed.stderr[-2000:]
    out = tmp_path / "evaluation"
    completed = _run("evaluate.py", "--runs", str(run), "--episodes", "2", "--seconds", "1", "--stopping-episodes",
                     "1", "--stopping-speed", "6", "--no-guard", "--out", str(out))
    assert completed.returncode == 0, completed.stderr[-2000:]
    results = json.loads((out / "results.json").read_text())
    assert "ppo-wsp-braking" not in results["traction"]  # a braking agent drives only the braking section
    assert set(results["braking"]) == {"ppo-wsp-braking", "full-torque", "reactive-wsp", "seeking-wsp", "oracle-wsp",
                                       "peak-oracle-wsp"}  # --no-guard: no ppo-wsp-braking+guard
    peak = results["braking"]["peak-oracle-wsp"]
    assert peak["utilisation_vs_peak_oracle"] == 1.0 and peak["stopping"]["curves"]["C_H"]["stopped_share"] == 1.0
    assert results["braking"]["full-torque"]["stopped_share"] == 0.0  # it slides on C_H
    for name in ("braking.csv", "braking.png"):
        assert (out / name).exists(), name
    assert "| ppo-wsp-braking |" in completed.stdout


def test_evaluate_accepts_a_user_curve_file(runs, tmp_path):
    out = tmp_path / "curves"
    completed = _run("evaluate.py", "--runs", str(runs / "threshold"), "--no-baselines", "--episodes", "2",
                     "--seconds", "1", "--curves", str(ROOT / "examples" / "curves.json"), "--out", str(out))
    assert completed.returncode == 0, completed.stderr[-2000:]
    results = json.loads((out / "results.json").read_text())
    curves = {c["name"]: c for c in results["heldout_curves"]}
    assert results["heldout_set"] == "file"
    assert set(curves) == {"twin-disc-wet", "polach-greasy", "oxide-paste", "dry-high"}
    assert curves["oxide-paste"]["class"] == 1 and curves["dry-high"]["class"] == 3


def test_evaluate_runs_on_the_generators_held_out_region_and_says_so(runs, tmp_path):
    from wheelrail_env.physics.curve_generator import heldout_region_curves

    out = tmp_path / "region"
    completed = _run("evaluate.py", "--runs", str(runs / "threshold"), "--no-baselines", "--episodes", "2",
                     "--seconds", "1", "--heldout", "region", "--out", str(out))
    assert completed.returncode == 0, completed.stderr[-2000:]
    results = json.loads((out / "results.json").read_text())
    assert results["heldout_set"] == "region" and results["settings"]["heldout_set"] == "region"
    assert [c["name"] for c in results["heldout_curves"]] == [c.name for c in heldout_region_curves()]
    assert "generator-heldout" in results["settings"]["curves"]


def test_evaluate_refuses_two_held_out_sets_at_once(tmp_path):
    completed = _run("evaluate.py", "--curves", str(ROOT / "examples" / "curves.json"), "--heldout", "region",
                     "--out", str(tmp_path / "x"))
    assert completed.returncode == 2 and "--heldout region" in completed.stderr


def test_evaluate_rejects_a_malformed_curve_file(runs, tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps([{"name": "bad", "creep": [0.01, 0.005], "adhesion": [0.1, 0.2]}]))
    completed = _run("evaluate.py", "--runs", str(runs / "threshold"), "--curves", str(path), "--out",
                     str(tmp_path / "x"))
    assert completed.returncode == 2
    assert "bad" in completed.stderr and "increasing" in completed.stderr


def test_evaluate_rejects_a_curve_the_agents_trained_on(runs, tmp_path):
    path = tmp_path / "seen.json"
    path.write_text(json.dumps([{"name": "C_A", "model": "exponential-peak", "params": {
        "peak_adhesion": 0.4, "peak_creepage": 0.01, "fall_ratio": 0.5, "fall_rate": 10.0}}]))
    completed = _run("evaluate.py", "--runs", str(runs / "threshold"), "--curves", str(path), "--out",
                     str(tmp_path / "x"))
    assert completed.returncode == 2 and "C_A" in completed.stderr


def test_evaluate_rejects_a_folder_without_an_agent(tmp_path):
    completed = _run("evaluate.py", "--runs", str(tmp_path), "--out", str(tmp_path / "x"))
    assert completed.returncode == 2 and "agent.json" in completed.stderr


def test_evaluate_with_no_runs_takes_the_shipped_models(tmp_path):
    completed = _run("evaluate.py", "--episodes", "2", "--seconds", "1", "--stopping-episodes", "1",
                     "--stopping-speed", "6", "--out", str(tmp_path))  # a short stopping test: CI's time
    assert completed.returncode == 0, completed.stderr[-2000:]
    results = json.loads((tmp_path / "results.json").read_text())
    assert {"threshold", "classifier", "ppo", "dqn"} <= set(results["estimation"])
    assert "ppo-wsp" in results["traction"] and "ppo-wsp-braking" in results["braking"]


def test_a_trained_agent_records_the_wheelset_model_it_learned_on(runs):
    """agent.json names the model (the default, "realistic"), so evaluate.py runs its episodes on it."""
    from agents import load_agent

    record = json.loads((runs / "classifier" / "agent.json").read_text())
    assert record["env_model"] == "realistic"
    assert load_agent(runs / "classifier").required_env_options == {"model": "realistic"}


def test_evaluate_refuses_agents_trained_on_different_models(runs, tmp_path):
    paper = tmp_path / "paper-threshold"
    trained = _run("train.py", "--agent", "threshold", "--out", str(paper), *TINY, "--option", "model=paper")
    assert trained.returncode == 0, trained.stderr[-2000:]
    completed = _run("evaluate.py", "--runs", str(paper), str(runs / "classifier"), "--no-baselines",
                     "--episodes", "2", "--seconds", "1", "--out", str(tmp_path / "evaluation"))
    assert completed.returncode == 2
    assert "model=" in completed.stderr and "'paper'" in completed.stderr and "'realistic'" in completed.stderr


def test_a_policy_trained_on_its_previous_answer_is_validated_on_the_common_observation(tmp_path):
    """ppo with a change penalty trains through train_agent; its validation episodes are recorded without the
    previous-answer features, which the saved policy feeds back itself."""
    from agents import load_agent
    from agents.training import train_agent

    options = {"episode_seconds": 1.0, "observe_previous_estimate": True, "change_penalty": 0.5}
    metrics = train_agent("ppo", tmp_path / "ppo", timesteps=64, validation_episodes=2, env_options=options)
    agent = load_agent(tmp_path / "ppo")
    assert agent.feedback == 4 and not any(name.startswith("previous_class") for name in agent.feature_names)
    assert metrics["validation"]["decisions"] == 256 * 10  # VALIDATION_EPISODES of 10 decisions, answered


def test_a_supervised_agent_refuses_the_previous_answer_option_before_any_work(tmp_path):
    from agents.base import AgentError
    from agents.training import train_agent

    with pytest.raises(AgentError, match="observe_previous_estimate is for the RL estimators"):
        train_agent("classifier", tmp_path / "cls", env_options={"observe_previous_estimate": True})
    assert not (tmp_path / "cls").exists()


def test_a_continuous_estimate_refuses_the_previous_answer_option(tmp_path):
    from agents.base import AgentError
    from agents.training import train_agent

    with pytest.raises(AgentError, match="action_type='discrete'"):
        train_agent("ppo", tmp_path / "ppo", env_options={"observe_previous_estimate": True,
                                                           "action_type": "continuous"})


def test_evaluate_starts_every_episode_from_the_given_speeds_under_a_high_demand(runs, tmp_path):
    """--speeds 6 8 --demand high: a start from low speed; one second at 6-8 m/s covers 6-8 m."""
    out = tmp_path / "low"
    completed = _run("evaluate.py", "--runs", str(runs / "ppo-wsp"), "--no-baselines", "--no-guard", "--episodes",
                     "2", "--seconds", "1", "--speeds", "6", "8", "--demand", "high", "--out", str(out))
    assert completed.returncode == 0, completed.stderr[-2000:]
    results = json.loads((out / "results.json").read_text())
    assert results["settings"]["speed_range"] == [6.0, 8.0] and results["settings"]["demand_mix"] == [0, 0, 1]
    assert 5.0 < results["traction"]["ppo-wsp"]["distance_m"] < 8.5


@pytest.mark.parametrize("speeds", [("3", "8"), ("8", "6"), ("6", "nan")])
def test_evaluate_refuses_speeds_below_an_episodes_least_speed_or_reversed(tmp_path, speeds):
    completed = _run("evaluate.py", "--speeds", *speeds, "--out", str(tmp_path / "x"))
    assert completed.returncode == 2 and "--speeds LOW HIGH needs" in completed.stderr
    assert not (tmp_path / "x").exists()
