# Error injection (paper: 25% of first utterances of O_T and L are misheard).
defaults:
  - schema_error
  - _self_
p_ot: 0.25
p_l: 0.25
