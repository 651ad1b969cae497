# The paper's three preconditions: not enforced (ablation)
defaults:
  - schema_preconditions
  - _self_
mode: none
