# participant=wrong_then_corrects: The first time it names its target it names, with probability
# ``p_wrong``, another colour of the same kind ("the green cup" for the red cup); at its next
# move it corrects itself with probability ``p_self_correct`` ("no wait, the red one"), and
# otherwise when HEL verifies (the rational correction).
# Parameters (defaults in findrl.participants.personas.WrongThenCorrects): knows_location_prob, p_wrong, p_self_correct.
defaults:
  - schema_participant_wrong_then_corrects
  - _self_
