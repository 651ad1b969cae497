# Live speech: each turn records one utterance from the default microphone (sounddevice).
defaults:
  - schema_perception
  - _self_

speech:
  channel: microphone
