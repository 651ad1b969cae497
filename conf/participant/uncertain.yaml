# participant=uncertain: Often does not know: asked for the location, says "I don't know" (no
# location) with probability ``p_unsure`` unless it knows where the target is; a location it
# guesses is, with probability ``p_wrong_guess``, one where the target is not; to HEL's verify L
# it says "I'm not sure" (no answer) with probability ``p_unsure``. It does not know where
# things are unless told otherwise (``knows_location_prob`` defaults to 0).
# Parameters (defaults in findrl.participants.personas.Uncertain): knows_location_prob, p_unsure, p_wrong_guess.
defaults:
  - schema_participant_uncertain
  - _self_
