# The robot's own perception errors, measured on held-out inputs (python -m findrl.calibrate_errors):
# the DA classifier's confusions, the recogniser's slot errors, pointing errors. profile: wav (the
# spoken channel: espeak-ng speech through the recogniser, the robot of the paper) | text (typed
# input) -- the profiles shipped in findrl/data/ -- or the path of a profile file.
defaults:
  - schema_error
  - _self_
kind: perception
profile: wav
p_ot: 0.0
p_l: 0.0
