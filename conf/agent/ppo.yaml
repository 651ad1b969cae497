# HEL's agent: the paper's network, DAgger warm-up, then PPO (findrl.experiment.config.AgentConfig,
# findrl.trainers.ppo.PpoConfig). The network and the warm-up are DQN's (agent/dqn.yaml).
defaults:
  - dqn
  - _self_
kind: ppo
# agent.ppo's defaults are PpoConfig's (epochs 10, lr 1e-3; warm start: DAgger's logits / 5,
# then the KL penalty decays over 400 episodes; findrl.trainers.ppo's docstring)
