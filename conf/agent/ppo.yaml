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
  # warm start: DAgger's logits / warm_temperature (same greedy moves, softer sampling), then
  # KL(pi || pi_warm) weighted warm_kl_coeff, decaying linearly to 0 over warm_kl_decay_episodes
  # (seed 0, error 0.25, best.pt's return: 1500 and T 1: -2.63; 400 and T 1: -1.97; 400 and
  # T 3: -1.88; 400 and T 5: -1.64; ppo_cold -1.55; findrl.trainers.ppo's docstring)
  warm_kl_coeff: 1.0
  warm_kl_decay_episodes: 400
  warm_temperature: 5.0
  # eligibility-aware training: reward - this for a non-eligible move (0: off)
  non_eligible_penalty: 0.0
  eval_every: 500
  log_every: 100
