# The paper's three preconditions: masked out (TorchRL ActionMask)
defaults:
  - schema_preconditions
  - _self_
mode: mask
