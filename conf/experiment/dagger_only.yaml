# @package _global_
# Ablation: the DAgger-trained network without RL (the paper: poorer than with DQN).
agent:
  kind: dagger
