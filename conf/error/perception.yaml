# The robot's own perception errors, measured on held-out inputs (python -m findrl.calibrate_errors):
# the DA classifier's confusions, the recogniser's slot errors, pointing errors. profile: text | wav
# (the profiles shipped in findrl/data/) or the path of a profile file.
defaults:
  - schema_error
  - _self_
kind: perception
profile: text
p_ot: 0.0
p_l: 0.0
