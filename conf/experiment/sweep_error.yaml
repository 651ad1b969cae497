# @package _global_
# Ablation sweep over error (run with -m): python -m findrl.train -m +experiment=sweep_error
defaults:
  - dqn_warm
hydra:
  sweeper:
    params:
      error: none,paper
