# @package _global_
# Ablation sweep over reward (run with -m): python -m findrl.train -m +experiment=sweep_reward
defaults:
  - dqn_warm
hydra:
  sweeper:
    params:
      reward: paper,sparse
