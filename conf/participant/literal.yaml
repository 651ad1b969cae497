# participant=literal: Reacts to odd robot moves as a person would: a "No"/"Yes" answering its
# request or instruction gets, with probability ``p_confused``, confusion ("what do you mean,
# no?", a clarify/query DA), else a repeat of what it said, never a new location; a verify
# before it has said what it wants gets "I haven't told you yet" and O_T. It opens, with
# probability ``p_open_silent``, by approaching HEL without a word (as the corpus' ELD does), so
# that HEL may act before anything was said.
# Parameters (defaults in findrl.participants.personas.LiteralMinded): knows_location_prob, p_confused, p_open_silent.
defaults:
  - schema_participant_literal
  - _self_
