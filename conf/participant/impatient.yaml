# participant=impatient: Repeats its request (names O_T again) when HEL makes no progress
# (silence, acknowledge, an affirm/negate that answers nothing), and gives up after ``patience``
# turns: the episode ends as a failure (truncated, the failure reward).
# Parameters (defaults in findrl.participants.personas.Impatient): knows_location_prob, patience.
defaults:
  - schema_participant_impatient
  - _self_
