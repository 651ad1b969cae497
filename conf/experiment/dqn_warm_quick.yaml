# @package _global_
# dqn_warm tuned for time to 0.96 success (bench/vs_sb3.py), not the paper's schedule:
# - DAgger: 3 iterations (not 25, warm-up checkpoint 10), each retrained by a fixed 100
#   minibatch steps (agent.dagger.steps_per_iteration) instead of 10 epochs over the whole
#   growing aggregate (the paper's re-fit costs 10x the aggregate's size every iteration:
#   3,300 steps for 10 iterations). The warm-up policy: about 0.82-0.87 success (seed 0-2).
# - DQN: exploration from eps 0.1 (not 1.0) down to 0.02 over 300 episodes, so the replay
#   memory fills with the warm policy's own short episodes instead of 20-turn random ones.
# - Evaluated at its start (the warm-up policy, agent.dqn.eval_at_start) and every 50
#   episodes (not 500): the time to target is read at the first evaluation that reaches
#   it, so coarse spacing inflated it.
# Measured by bench/vs_sb3.py (seeds 0-2, one torch thread, loaded 2-core machine): 0.96 after
# 3.7/3.5/3.2 CPU s (dqn_warm_fast: 16.6/15.4/14.3; SB3 DQN 24.0/36.1/42.1; SB3 PPO
# 57.9/67.6/60.4), final return -1.23/-1.49/-1.34 (SB3 DQN mean -1.44, SB3 PPO -1.40).
# The warm start does not survive DQN's first updates (success falls to about 0 within
# 100 episodes, then DQN relearns in about 1.5 CPU s); dqn_warm keeps the paper's stream.
defaults:
  - dqn_warm
agent:
  dagger:
    iterations: 3
    warmup_iteration: 3
    steps_per_iteration: 100
  dqn:
    eps_start: 0.1
    eps_decay_episodes: 300
    eval_every: 50
    eval_at_start: true
