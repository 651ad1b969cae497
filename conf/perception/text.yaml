# The person types (``<point LOCATION>`` for a pointing gesture); the DA classifier, the action
# extractor and pointing recognition run as with speech.
defaults:
  - schema_perception
  - _self_

speech:
  channel: text
