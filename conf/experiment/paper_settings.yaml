# @package _global_
# The paper's training settings (§4.2-4.3), to look for Fig. 3's rise-then-overfit and Fig. 4's
# forgetting: python -m findrl.train +experiment=paper_settings
#
# DAgger: N = 25 iterations of ONE episode each ("we call each iteration one Episode"), M = 25
# turns, weights of iteration 10 kept; the aggregate holds only the roll-outs' expert labels
# (the paper's "very limited amount of data"), not the corpus' HEL moves.
# DQN: optimise every C = 500 episodes, target copy every m·C (m = 4); a FIFO memory of 20,000
# transitions (the authors' notebook RL/notebooks/dqn_agent.ipynb: max_memory_size = 20000;
# the paper sees it wrap "after about episode 6000"); gamma 0.9 and epsilon 0.2 as there;
# 10,000 episodes, so that the curves run well past the wrap.
defaults:
  - dqn_warm
agent:
  dagger:
    iterations: 25
    episodes_per_iteration: 1
    max_turns: 25
    warmup_iteration: 10
    corpus_data: false
  dqn:
    schedule: paper
    episodes: 10000
    optimise_every: 500
    target_every: 4
    gamma: 0.9
    eps_start: 0.2
    eps_end: 0.2
    eval_every: 500
    log_every: 100
buffer:
  size: 20000
