# An interactive session (python -m findrl.interact): the paper's participants did 5 to 7 trials,
# success counted within 15 turns, then the 15-question survey (the defaults of
# findrl.interaction.session.InteractionConfig).
defaults:
  - schema_interaction
  - _self_
