# The paper's reward: -1 per HEL move, -2 for the move that reaches M without success, +2 on success.
defaults:
  - schema_reward
  - _self_
step: -1.0
success: 2.0
failure: -2.0
