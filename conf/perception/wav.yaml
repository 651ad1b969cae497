# Each input line names a WAV file, recognised offline by pocketsphinx with the task's language
# model (a NAME.txt beside NAME.wav is kept as the gold text).
defaults:
  - schema_perception
  - _self_

speech:
  channel: wav
