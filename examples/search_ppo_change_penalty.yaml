# The learned cost on class changes (issue #17's flicker): PPO naming the class with its previous answer in the
# observation and a change penalty in the reward, over a grid of penalties and discount factors, for
#   python train.py --agent ppo --search examples/search_ppo_change_penalty.yaml --seeds 0 1 2 --out runs/search-change
# A change is worth paying for when the answers it makes right outweigh the penalty, and the discount sets how
# many answers count: gamma 0.5 weighs about 2 decisions, 0.9 about 10. The validation rounds keep ppo's
# own change penalty (1, agents.policies.CHANGE_PENALTIES), so that the trials' rewards compare; the flicker
# each penalty buys is in its trial's metrics.json (class_changes_per_minute_steady), beside its accuracy and
# latency. No trial is stopped early (grace_period beyond the 15 validation rounds): the choice is made on
# those figures (docs/agents.md, "A learned cost on changes").
agent: ppo
samples: 1
seed: 0
hyperparameters:
  gamma: 0.9
env_options:
  observe_previous_estimate: true
  change_penalty: {grid_search: [1.0, 2.0, 4.0]}
scheduler:
  grace_period: 100
  reduction_factor: 2
