# The person types (``<point LOCATION>`` for a pointing gesture); the DA classifier, the action
# extractor and pointing recognition run as with speech.
#
# The DA classifier's options (``perception.da``, every channel; see DaClassifierConfig):
#   context: none          # the sentence alone (the paper's) | previous_hel (HEL's previous
#                          # action as a token before the sentence; retrains and re-caches)
#   calibrate: true        # temperature scaling on the validation split
#   min_confidence: 0.4    # below it the robot asks again instead of guessing (0: never);
#                          # not part of training: changing it keeps the cached classifier
defaults:
  - schema_perception
  - _self_

speech:
  channel: text
