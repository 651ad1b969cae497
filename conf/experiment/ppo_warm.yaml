# @package _global_
# PPO with the paper's warm start: the policy starts as DAgger's (its logits, softened by
# agent.ppo.warm_temperature: the same greedy moves), held near it by a KL penalty that decays
# over agent.ppo.warm_kl_decay_episodes (findrl.trainers.ppo).
defaults:
  - override /agent: ppo
agent:
  kind: ppo
  warm_start: true
