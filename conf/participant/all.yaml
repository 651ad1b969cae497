# participant=all: cross-evaluation on every persona (default parameters) and the neural
# simulator ("corpus"). Narrow it with e.g. participant.personas=[terse,impatient] or
# participant.include_corpus=false. See findrl/participants/config.py.
defaults:
  - schema_participant_all
  - _self_
