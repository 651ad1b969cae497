# @package _global_
# Ablation: PPO from scratch, no warm-up.
defaults:
  - override /agent: ppo
agent:
  kind: ppo
  warm_start: false
