# participant=vague: Deictic and underspecified: with probability ``p_vague`` names only the
# kind of its target ("a cup", "that one"), so that HEL takes one of the objects of that kind at
# random (a rejected one excluded); refers to places by pointing and "over there" rather than by
# name (in the env the pointing conveys the location).
# Parameters (defaults in findrl.participants.personas.Vague): knows_location_prob, p_vague.
defaults:
  - schema_participant_vague
  - _self_
