# Live speech: each turn records one utterance from the default microphone (sounddevice).
defaults:
  - schema_perception
  - _self_

speech:
  channel: microphone

# Recognised words carry no case or punctuation: the DA classifier also trains on each
# sentence in that form (perception.da.speech_form; false for the written sentences alone).
da:
  speech_form: true
