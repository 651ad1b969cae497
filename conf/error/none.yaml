defaults:
  - schema_error
  - _self_
p_ot: 0.0
p_l: 0.0
