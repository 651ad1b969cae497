# @package _global_
# Ablation: DQN from scratch, no warm-up.
agent:
  kind: dqn
  warm_start: false
