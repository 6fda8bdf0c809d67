"""agents/residual.py: PPO correcting the seeking rule's command decides as it did in training."""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from agents import load_agent
from agents.base import AgentError
from agents.braking import BRAKING_SPEED_RANGE
from agents.residual import (
    BRAKING_SLIDE_PENALTY,
    RESIDUAL_SCALE,
    PPOSeeking,
    PPOSeekingBraking,
    SeekingResidual,
    residual_command,
)
from agents.seeking import SeekingWSP, spin_factor
from wheelrail_env.physics.params import REALISTIC_WHEELSET

SHORT = {"episode_seconds": 1.0}


def _tiny(cls):
    hyper = dict(cls.defaults.hyperparameters)
    hyper.update(n_steps=16, batch_size=32, n_epochs=1)
    return replace(cls.defaults, timesteps=128, n_envs=4, eval_every=64, eval_episodes=2, hyperparameters=hyper,
                   env_options={**cls.defaults.env_options, **SHORT})


@pytest.fixture(scope="module", params=[PPOSeeking, PPOSeekingBraking], ids=lambda c: c.kind)
def trained(request):
    return request.param.train(seed=0, config=_tiny(request.param))[0]


def _native_stack(policy, rows=3, seed=11, **options):
    """Training's own stack, VecNormalize(VecFrameStack(SeekingResidual(VecMonitor(NativeVecEnv)))), with the
    policy's frozen statistics."""
    from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor, VecNormalize

    from wheelrail_env.envs.sb3_vec_env import NativeVecEnv
    from wheelrail_env.envs.vector_env import TractionControlVectorEnv

    native = TractionControlVectorEnv(rows, **{**policy.env_options, **options})  # braking: mode="braking" there
    wrapped = SeekingResidual(VecMonitor(NativeVecEnv(native, seed=seed)), SeekingWSP(native.feature_names))
    env = VecNormalize(VecFrameStack(wrapped, policy.history), norm_obs=True, norm_reward=False, training=False)
    env.obs_rms.mean, env.obs_rms.var = policy.obs_mean.astype(np.float64), policy.obs_var.astype(np.float64)
    env.clip_obs, env.epsilon = policy.clip, policy.epsilon
    return native, wrapped, env


def test_the_command_is_the_rules_share_corrected_by_half_the_action():
    np.testing.assert_allclose(residual_command(np.array([0.6, 0.6, 0.9, 0.1]), np.array([0.5, -1.0, 1.0, -3.0])),
                               [0.6 + RESIDUAL_SCALE * 0.5, 0.1, 1.0, 0.0])


def test_a_policy_answering_zero_commands_exactly_what_the_rule_does(trained, tmp_path):
    trained.save(tmp_path / "zero")
    policy = load_agent(tmp_path / "zero")
    with torch.no_grad():
        policy.policy.action_net.weight.zero_()
        policy.policy.action_net.bias.zero_()
    native, _, _ = _native_stack(policy)
    rule = SeekingWSP(native.feature_names)
    observation, _ = native.reset(seed=3)
    for step in range(native.config.max_steps):
        expected = rule.predict(observation, episode_start=np.full(3, step == 0))
        action = policy.predict(observation, episode_start=np.full(3, step == 0))
        np.testing.assert_allclose(action, expected, atol=1e-6)
        observation, *_ = native.step(action)


def test_deployed_it_decides_as_in_trainings_stack_across_episode_restarts(trained):
    """Closed loop in training's stack, where the wrapper runs the rule and applies the correction; the
    deployed policy, given the same observations without the rule's share, runs the rule itself and commands
    the same multiplier, step for step."""
    native, wrapped, env = _native_stack(trained)
    normalised = env.reset()
    starts = np.ones(3, dtype=bool)
    commands, restarts = set(), 0
    for _ in range(3 * native.config.max_steps):
        actions, _ = trained.policy.predict(normalised, deterministic=True)
        expected = 2.0 * residual_command(wrapped._share, actions) - 1.0
        observed = env.get_original_obs()[:, -trained.n_inputs:-1]  # the newest observation, without the share
        np.testing.assert_allclose(trained.predict(observed, episode_start=starts).reshape(-1), expected, atol=1e-6)
        commands.update(np.round(expected, 3).tolist())
        normalised, _, starts, _ = env.step(actions)
        restarts += int(starts.sum())
    assert len(commands) > 3 and restarts >= 6, "the loop must vary its commands and restart episodes"


def test_the_training_observation_ends_with_the_rules_share(trained):
    native, wrapped, _ = _native_stack(trained, demand_mix=(0.0, 0.0, 1.0), high_demand=(0.4, 0.45))
    assert wrapped.observation_space.shape == (len(native.feature_names) + 1,)
    assert wrapped.observation_space.low[-1] == 0.0 and wrapped.observation_space.high[-1] == 1.0
    rule = SeekingWSP(native.feature_names)  # run beside the wrapper's on the same observations
    observations = wrapped.reset()
    expected = (rule.predict(observations[:, :-1], episode_start=np.ones(3, dtype=bool)) + 1) / 2
    np.testing.assert_allclose(observations[:, -1], expected.reshape(-1), atol=1e-6)
    rng = np.random.default_rng(0)
    shares, ended = set(), False
    for _ in range(3 * native.config.max_steps):
        wrapped.step_async(rng.uniform(-1, 1, (3, 1)).astype(np.float32))
        before = copy.deepcopy(rule)
        observations, _, dones, infos = wrapped.step_wait()
        expected = (rule.predict(observations[:, :-1], episode_start=dones) + 1) / 2
        np.testing.assert_allclose(observations[:, -1], expected.reshape(-1), atol=1e-6)
        shares.update(np.round(observations[:, -1], 3).tolist())
        last = observations[:, :-1].copy()  # each ended episode's last observation in its row
        for row in np.flatnonzero(dones):
            assert infos[row]["terminal_observation"].shape == (len(native.feature_names) + 1,)
            last[row] = infos[row]["terminal_observation"][:-1]
        if dones.any():  # ... ends with its own decision's share
            terminal_shares = (before.predict(last)[:, 0] + 1) / 2
            for row in np.flatnonzero(dones):
                assert infos[row]["terminal_observation"][-1] == pytest.approx(terminal_shares[row], abs=1e-6)
            ended = True
    assert ended and len(shares) > 2, "the rule must move its share and an episode must end"


def test_it_round_trips_through_its_folder_with_its_rule(trained, tmp_path):
    trained.save(tmp_path / "residual")
    loaded = load_agent(tmp_path / "residual")
    assert type(loaded) is type(trained) and loaded.rule.settings() == trained.rule.settings()
    observations = np.random.default_rng(0).uniform(0, 1, (3, trained.n_features)).astype(np.float32)
    np.testing.assert_array_equal(loaded.predict(observations, episode_start=True),
                                  trained.predict(observations, episode_start=True))


@pytest.mark.parametrize("base", [{"share": 2.0}, {"unknown": 1.0}, [0.35], None, {"decision_interval": 0.05},
                                  {"memory": "1" + "0" * 400}])
def test_a_tampered_rule_is_refused_on_load(trained, tmp_path, base):
    folder = trained.save(tmp_path / "residual")
    text = json.dumps({**json.loads((folder / "agent.json").read_text())})
    record = json.loads(text)
    if isinstance(base, dict) and "memory" in base:  # an integer too large for a float, as JSON can hold it
        record["settings"]["base"] = {**record["settings"]["base"], "memory": 0}
        text = json.dumps(record).replace('"memory": 0', '"memory": ' + base["memory"])
    else:
        record["settings"]["base"] = base
        text = json.dumps(record)
    (folder / "agent.json").write_text(text)
    with pytest.raises(AgentError):
        load_agent(folder)


def test_a_saved_rule_without_its_settings_is_refused(trained, tmp_path):
    folder = trained.save(tmp_path / "residual")
    record = json.loads((folder / "agent.json").read_text())
    del record["settings"]["base"]
    (folder / "agent.json").write_text(json.dumps(record))
    with pytest.raises(AgentError, match="base"):
        load_agent(folder)


def test_a_rule_saved_by_the_earlier_seeking_rule_is_refused(trained, tmp_path):
    """A base without a pivot: the policy was trained on stop 24's rule, which this one does not reproduce."""
    folder = trained.save(tmp_path / "residual")
    record = json.loads((folder / "agent.json").read_text())
    del record["settings"]["base"]["pivot"]
    (folder / "agent.json").write_text(json.dumps(record))
    with pytest.raises(AgentError, match="pivot"):
        load_agent(folder)


def test_a_rule_saved_without_a_reach_speed_corrects_the_rule_it_was_trained_on(trained, tmp_path):
    """A base without a reach_speed (stop 25's rule, which ppo-wsp-seeking was trained on) reaches alike at
    every speed, as in training, not by today's default."""
    folder = trained.save(tmp_path / "residual")
    record = json.loads((folder / "agent.json").read_text())
    del record["settings"]["base"]["reach_speed"]
    (folder / "agent.json").write_text(json.dumps(record))
    assert trained.rule.reach_speed > 0 and load_agent(folder).rule.reach_speed == 0.0


def test_the_shipped_correction_runs_the_rule_it_was_trained_on():
    """models/ppo-wsp-seeking corrects stop 25's rule (a pivot of 0.7, no reach speed, neither a lead nor the
    spin), not today's default."""
    shipped = load_agent(Path(__file__).resolve().parents[2] / "models" / "ppo-wsp-seeking")
    assert shipped.rule.pivot == 0.7 and shipped.rule.reach_speed == 0.0
    assert shipped.rule.spin_factor == 0.0 and shipped.rule.lead == 0.0


def test_the_shipped_braking_correction_runs_stop_27s_rule_and_its_slide_penalty():
    """models/ppo-wsp-braking-seeking (stop 28) corrects stop 27's rule (a lead of 1, the vehicle's spin, no hold),
    trained with a slide penalty of 30 (the environment's default is 10) from 6-30 m/s."""
    folder = Path(__file__).resolve().parents[2] / "models" / "ppo-wsp-braking-seeking"
    shipped = load_agent(folder)
    assert shipped.rule.lead == 1.0 and shipped.rule.spin_factor == spin_factor(REALISTIC_WHEELSET)
    assert shipped.rule.hold_rise == 0.0 and shipped.rule.cut == 0.5 and shipped.rule.reach_speed == 15.0
    assert "hold_rise" not in json.loads((folder / "agent.json").read_text())["settings"]["base"]
    assert shipped.env_options["termination_penalty"] == BRAKING_SLIDE_PENALTY == 30
    assert shipped.env_options["speed_range"] == list(BRAKING_SPEED_RANGE)


def test_the_braking_correction_trains_with_its_slide_penalty_by_default():
    assert PPOSeekingBraking.defaults.env_options["termination_penalty"] == BRAKING_SLIDE_PENALTY
    assert PPOSeeking.defaults.env_options.get("termination_penalty") is None  # traction: the environment's


def test_it_asks_for_the_decision_interval_of_its_rule(trained):
    assert trained.required_env_options["decision_interval"] == trained.rule.decision_interval == 0.1


def test_each_residual_trains_and_decides_in_its_mode(trained):
    mode = "braking" if type(trained) is PPOSeekingBraking else "traction"
    assert trained.env_options.get("mode", "traction") == mode
    assert trained.env_id == ("WheelRail/BrakingControl-v0" if mode == "braking" else "WheelRail/TractionControl-v0")
    native, _, _ = _native_stack(trained)
    assert native.config.mode == mode
