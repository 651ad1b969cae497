# @package _global_
# Ablation sweep over observation (run with -m): python -m findrl.train -m +experiment=sweep_observation
defaults:
  - dqn_warm
hydra:
  sweeper:
    params:
      observation: paper,realistic
