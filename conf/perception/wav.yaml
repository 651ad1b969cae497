# Each input line names a WAV file, recognised offline by pocketsphinx with the task's language
# model (a NAME.txt beside NAME.wav is kept as the gold text).
defaults:
  - schema_perception
  - _self_

# Front-end options (findrl.perception.recognition.SpeechConfig): speech.dither (32),
# speech.pad_silence_s, frequency warping (speaker normalisation; by default
# speech.warp_factors=[0.85,1.0] speech.warp_choice=score, one decode per factor; [1.0]: off;
# speech.warp_type=inverse_linear|piecewise_linear), speech.wip (word insertion penalty, 0.3)
# and speech.pronunciation_addenda (builtin: findrl/data/pronunciation_addenda.dict; null: none).
speech:
  channel: wav

# Recognised words carry no case or punctuation: the DA classifier also trains on each
# sentence in that form (perception.da.speech_form; false for the written sentences alone).
da:
  speech_form: true

# Question intonation (findrl/perception/prosody.py): a "?" after the recognised words of a
# WAV whose pitch climbs at its end (rise_semitones from the final voiced stretch's lowest F0
# to its end), so that "shelf" said as a question reaches the DA classifier as "shelf?" (the
# classifier learned "?" from its written sentences). Tuned on the dev studies' tuning voices
# (study seeds 1000, 2000; not flite slt). espeak-ng raises its pitch for "?"; flite does not
# (its "shelf?" is byte for byte its "shelf."). The threshold perception.prosody.rise_semitones
# (3, its default) was tuned there. The microphone channel has no hook (yet).
prosody:
  question_intonation: true
