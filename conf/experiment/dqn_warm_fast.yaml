# @package _global_
# dqn_warm without DAgger's iterations after the warm-up checkpoint: DQN starts from iteration
# agent.dagger.warmup_iteration (10) either way, and iterations 11-25 only extend dagger.csv
# (paper Fig. 3). The same warmup.pt and the same DQN run, bit for bit, in 40% of the warm-up's
# time (bench/vs_sb3.py). For Fig. 3's full 25 iterations, run dqn_warm.
defaults:
  - dqn_warm
agent:
  dagger:
    iterations: 10
