# An interactive session (python -m findrl.interact): the paper's participants did 5 to 7 trials,
# success counted within 15 turns, then the 15-question survey.
defaults:
  - schema_interaction
  - _self_

trials: 5
max_turns: 15
survey: true
ask_target: true
participant: p00
