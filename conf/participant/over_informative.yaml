# participant=over_informative: Gives O_T and L (with a pointing gesture) at once, with
# probability ``p_both``: at the opening and whenever it gives either (asked for one, or telling
# what HEL lacks).
# Parameters (defaults in findrl.participants.personas.OverInformative): knows_location_prob, p_both.
defaults:
  - schema_participant_over_informative
  - _self_
