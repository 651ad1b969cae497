# @package _global_
# dqn_warm_quick trained twice as long (6,000 DQN episodes): the same stream, evaluations and
# time to 0.96 up to episode 3,000 (nothing before depends on the budget); more evaluated
# policies for best.pt, for the final return (bench/vs_sb3.py).
defaults:
  - dqn_warm_quick
agent:
  dqn:
    episodes: 6000
