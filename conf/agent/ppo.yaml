# HEL's agent: the paper's network, DAgger warm-up, then PPO (findrl.experiment.config.AgentConfig,
# findrl.trainers.ppo.PpoConfig). The network and the warm-up are DQN's (agent/dqn.yaml).
defaults:
  - dqn
  - _self_
kind: ppo
ppo:
  epochs: 10
  lr: 0.001
