# @package _global_
# Ablation sweep over preconditions (run with -m): python -m findrl.train -m +experiment=sweep_preconditions
defaults:
  - dqn_warm
hydra:
  sweeper:
    params:
      preconditions: penalty,mask
