# HEL's agent: the paper's Q-network, DAgger warm-up, then DQN (findrl.experiment.config.AgentConfig).
# Every field's default and its meaning: AgentConfig, HelQNetworkConfig (agent.network),
# DaggerConfig (agent.dagger), DqnConfig (agent.dqn).
defaults:
  - schema_agent
  - _self_
kind: dqn
