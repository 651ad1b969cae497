# Each input line names a WAV file, recognised offline by pocketsphinx with the task's language
# model (a NAME.txt beside NAME.wav is kept as the gold text).
defaults:
  - schema_perception
  - _self_

# Front-end options (findrl.perception.recognition.SpeechConfig): speech.dither (32),
# speech.pad_silence_s, and frequency warping (speaker normalisation, off by default):
# speech.warp_factors=[0.85,1.0] speech.warp_choice=score|consensus
# speech.warp_type=inverse_linear|piecewise_linear (one decode per factor).
speech:
  channel: wav

# Recognised words carry no case or punctuation: the DA classifier also trains on each
# sentence in that form (perception.da.speech_form; false for the written sentences alone).
da:
  speech_form: true
