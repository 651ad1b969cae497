# HEL's agent: the paper's network, DAgger warm-up, then PPO (findrl.experiment.config.AgentConfig,
# findrl.trainers.ppo.PpoConfig). The network and the warm-up are DQN's (agent/dqn.yaml).
defaults:
  - dqn
  - _self_
kind: ppo
ppo:
  epochs: 10
  lr: 0.001
  # warm start: DAgger's logits / warm_temperature (same greedy moves, softer sampling), then
  # the KL penalty decays over warm_kl_decay_episodes (seed 0, error 0.25, best.pt's return:
  # 1500 and T 1: -2.63; 400 and T 1: -1.97; 400 and T 3: -1.88; 400 and T 5: -1.64;
  # ppo_cold -1.55; findrl.trainers.ppo's docstring)
  warm_kl_decay_episodes: 400
  warm_temperature: 5.0
