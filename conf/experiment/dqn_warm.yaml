# @package _global_
# The paper: DAgger warm-up (N = 25, M = 25, weights of iteration 10), then DQN (M = 20).
agent:
  kind: dqn
  warm_start: true
