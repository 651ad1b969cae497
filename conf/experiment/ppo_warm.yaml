# @package _global_
# PPO with the paper's warm start: the policy starts as DAgger's (its logits), held near it by
# a decaying KL penalty (findrl.trainers.ppo).
defaults:
  - override /agent: ppo
agent:
  kind: ppo
  warm_start: true
