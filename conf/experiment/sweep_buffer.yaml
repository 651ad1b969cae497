# @package _global_
# Ablation sweep over buffer.size (run with -m): python -m findrl.train -m +experiment=sweep_buffer
defaults:
  - dqn_warm
hydra:
  sweeper:
    params:
      buffer.size: 5000,50000
