# Each input line names a WAV file, recognised offline by pocketsphinx with the task's language
# model (a NAME.txt beside NAME.wav is kept as the gold text).
defaults:
  - schema_perception
  - _self_

speech:
  channel: wav

# Recognised words carry no case or punctuation: the DA classifier also trains on each
# sentence in that form (perception.da.speech_form; false for the written sentences alone).
da:
  speech_form: true
