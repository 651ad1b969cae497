# participant=gestures_only: Gives locations by pointing alone, with no words (in the env:
# ``give_l`` with DA none), with probability ``p_silent``, and answers yes/no as a person
# nodding would (affirm/negate with DA none where the task allows it, else the action's typical
# DA). O_T needs words; it never gives O_T and L at once.
# Parameters (defaults in findrl.participants.personas.GesturesOnly): knows_location_prob, p_silent.
defaults:
  - schema_participant_gestures_only
  - _self_
