# participant=changes_mind: With probability ``p_change`` an episode's ELD switches its target
# to another object ("actually, I'd rather have the ball") at a turn drawn uniformly in
# [``min_turn``, ``max_turn``], or earlier, from ``min_turn`` on, when HEL shows it the target
# (seeing it, it wants something else). Success counts only for the final target.
# Parameters (defaults in findrl.participants.personas.ChangesMind): knows_location_prob, p_change, min_turn, max_turn.
defaults:
  - schema_participant_changes_mind
  - _self_
