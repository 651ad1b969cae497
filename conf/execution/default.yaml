# HEL's sentences in the corpus' phrasing, spoken with pyttsx3 / espeak-ng (where no audio
# output works, speech is logged instead).
defaults:
  - schema_execution
  - _self_

speech:
  backend: pyttsx3
