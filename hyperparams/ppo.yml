# RL Zoo (rl_zoo3) hyper-parameters of PPO for the four WheelRail ids: the settings of this project's own PPO
# agents (agents/policies.py: models/ppo and models/ppo-wsp, docs/agents.md), in RL Zoo's format.
#
#   python -m rl_zoo3.train --algo ppo --env WheelRail/AdhesionEstimation-v0 --gym-packages wheelrail_env \
#       -conf hyperparams/ppo.yml
#
# n_timesteps is the budget of the project's agents: 300k decisions for the adhesion ids (models/ppo reached a
# validation accuracy of 0.844 with it on the paper model), 1M for traction and braking (models/ppo-wsp: 0.879 of the deliverable
# force, no slip event). RL Zoo steps single environments (DummyVecEnv of n_envs), not the native vector form:
# measured on this project's 2-core Xeon, one torch thread, PPO updates included, it trains at about 900
# decisions per CPU-second on AdhesionEstimation and 1,400 on TractionControl, so the budgets take about
# 6 min and 12 min of one core (train.py, on the native form, needs 66 s and 104 s). -n overrides the budget
# (tests/clients/test_rl_zoo.py runs -n 256: one rollout of 16 x 128 decisions, one update).
#
# The policy sees the last 4 observations (frame_stack, the project's history of 0.4 s), standardised with
# running statistics (normalize: observations only). Episodes are the default config's 30 s (300 decisions);
# --env-kwargs episode_seconds:10.0 (any EnvConfig field) changes that; it replaces the env_kwargs below, so
# repeat slip_penalty:0.25 for traction and braking, and observe_previous_estimate:True change_penalty:1.0 for
# AdhesionEstimation (its learned cost on class changes).

WheelRail/AdhesionEstimation-v0: &adhesion
  n_envs: 16
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  frame_stack: 4
  n_steps: 128
  batch_size: 512
  n_epochs: 5
  learning_rate: !!float 3e-4
  gamma: 0.5  # an estimate does not change what comes next: a long horizon only adds variance
  gae_lambda: 0.9
  ent_coef: 0.01
  policy_kwargs: "dict(net_arch=[128, 128])"
  # the project's learned cost on class changes (agents.policies.CHANGE_PENALTIES["ppo"]): the previous answer in the
  # observation and a penalty of 1 on each change (docs/agents.md, "A learned cost on changes")
  env_kwargs:
    observe_previous_estimate: true
    change_penalty: 1.0

# The continuous variant (estimate the peak adhesion): the same network, a narrow initial exploration and no
# entropy bonus. Not trained by the project: a starting point.
WheelRail/AdhesionRegression-v0:
  <<: *adhesion
  env_kwargs: {}  # the change cost is the class estimators'
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.5)"

WheelRail/TractionControl-v0: &traction
  n_envs: 32
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  frame_stack: 4
  n_steps: 128
  batch_size: 1024
  n_epochs: 5
  learning_rate: !!float 5e-4
  gamma: 0.9
  gae_lambda: 0.9
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.5)"
  # models/ppo-wsp trains with a quarter of the default slip penalty: with the full one PPO kept clear of the
  # peak and delivered less than the reactive rule (docs/agents.md). Evaluation uses it too unless
  # --eval-env-kwargs says otherwise.
  env_kwargs:
    slip_penalty: 0.25

# Braking (wheel-slide protection): the traction settings, as the project's ppo-wsp-braking agent trains
# (agents/braking.py: the same PPO, network, budget and slip_penalty 0.25 on BrakingControl-v0).
WheelRail/BrakingControl-v0:
  <<: *traction
