# participant=terse: One or two words per utterance ("red cup", "drawer", "yes", "no"): gives
# O_T or L alone, never both at once (no ``give_ot_l``; its opening names O_T alone). At most
# ``max_words`` words an utterance (sessions).
# Parameters (defaults in findrl.participants.personas.Terse): knows_location_prob, max_words.
defaults:
  - schema_participant_terse
  - _self_
