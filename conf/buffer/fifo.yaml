# The DQN memory: FIFO storage (the oldest transitions go first, as in the paper); its fields:
# findrl.trainers.dqn.BufferConfig.
defaults:
  - schema_buffer
  - _self_
