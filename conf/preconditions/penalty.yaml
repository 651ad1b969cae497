# The paper's three preconditions: a breaking move gets -Z (preconditions.z, 50) and has no
# other effect
defaults:
  - schema_preconditions
  - _self_
mode: penalty
