# HEL's agent: the paper's Q-network, DAgger warm-up, then DQN (findrl.experiment.config.AgentConfig).
defaults:
  - schema_agent
  - _self_
kind: dqn
warm_start: true
network:
  hidden_sizes: [64, 64]
  dropout: 0.1
  # The paper's ReLU after the output layer (off: the Q-values here are mostly negative).
  output_relu: false
dagger:
  iterations: 25          # N
  episodes_per_iteration: 16
  max_turns: 25           # M for DAgger
  beta_decay: 0.5
  epochs: 10
  batch_size: 64
  lr: 0.001
  warmup_iteration: 10    # the paper's warm-up checkpoint
  corpus_data: true
dqn:
  episodes: 3000
  schedule: online        # online | paper
  # paper schedule: optimise every C episodes, copy to the target every m*C episodes
  optimise_every: 500     # C (episodes)
  target_every: 4         # m
  updates_per_optimisation: 500
  # online schedule: updates per env step (64 transitions), target copy every N updates
  updates_per_step: 4
  target_update_interval: 250
  learning_starts: 1000
  lr: 0.001
  gamma: 0.9
  double_dqn: true
  max_grad_norm: 10.0
  eps_start: 1.0
  eps_end: 0.02
  eps_decay_episodes: 1500
  # warm start: DAgger's logits read as Q = scale * logit + offset (soft-Q; keeps the argmax)
  warm_q_scale: 0.1
  warm_q_offset: -5.0
  eval_every: 500
  log_every: 100
  # how an update runs TorchRL's DQNLoss: fused (plain tensors, ~2x faster) | torchrl (its
  # tensordict path); the same parameters bit for bit (findrl/trainers/dqn_update.py)
  update: fused
