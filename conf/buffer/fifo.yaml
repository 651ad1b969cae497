# The DQN memory: FIFO storage (the oldest transitions go first, as in the paper).
defaults:
  - schema_buffer
  - _self_
size: 50000
sampler: uniform   # uniform | without_replacement
batch_size: 128
