# HEL's agent: the paper's network, DAgger warm-up, then PPO (findrl.experiment.config.AgentConfig,
# findrl.trainers.ppo.PpoConfig). The network and the warm-up are DQN's (agent/dqn.yaml).
defaults:
  - dqn
  - _self_
kind: ppo
ppo:
  episodes: 3000          # the budget in finished episodes, as agent.dqn.episodes
  rollout_steps: 32       # moves per env per collected batch (env.batch_size x 32 moves)
  epochs: 10
  minibatch_size: 256
  lr: 0.001
  gamma: 0.9              # DQN's
  gae_lambda: 0.95
  clip_epsilon: 0.2
  entropy_coeff: 0.01
  critic_coeff: 0.5
  max_grad_norm: 0.5
  normalize_advantage: true
  value_hidden_sizes: [64, 64]
  # warm start: KL(pi || pi_DAgger) weighted warm_kl_coeff, decaying linearly to 0
  warm_kl_coeff: 1.0
  warm_kl_decay_episodes: 1500
  eval_every: 500
  log_every: 100
