# Success only (ablation).
defaults:
  - schema_reward
  - _self_
step: 0.0
success: 1.0
failure: 0.0
