# The person types (``<point LOCATION>`` for a pointing gesture); the DA classifier, the action
# extractor and pointing recognition run as with speech.
#
# The DA classifier's options (``perception.da``, every channel; see DaClassifierConfig):
#   context: none          # the sentence alone (the paper's) | previous_hel (HEL's previous
#                          # action as a token before the sentence; retrains and re-caches)
#   calibrate: true        # temperature scaling on the validation split
#   min_confidence: 0.4    # below it the robot asks again instead of guessing (0: never);
#                          # not part of training: changing it keeps the cached classifier
#   ngram_weight: 0.9      # the ensemble: (1-w) log p_ALBERT + w log p_ngram, a sparse n-gram
#                          # logistic model (words, word pairs, character 3-5-grams, context);
#                          # 0: ALBERT alone (the paper's)
#   phrases: builtin       # extra hand-written DA training phrases for the classifier only
#                          # (findrl/data/da_phrases.yaml; never the corpus, so the simulator and
#                          # the RL figures do not change); a YAML path; null: the corpus alone
#   n_aug: 0               # EDA sentences per training sentence (the paper's: 4)
#   speech_form: false     # true: also train on each sentence as recognition writes it (lower
#                          # case, no punctuation), as perception=wav and microphone do
# The paper's classifier (ALBERT from scratch on the corpus, with EDA):
#   perception.da.ngram_weight=0 perception.da.phrases=null perception.da.n_aug=4
defaults:
  - schema_perception
  - _self_

speech:
  channel: text
