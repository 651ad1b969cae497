# participant=corpus (the default): the neural user simulator answers as ELD, trained on the
# corpus (behaviour as before the personas). See findrl/participants/config.py.
defaults:
  - schema_participant_corpus
  - _self_
