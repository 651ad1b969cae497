# HEL's sentences are shown and logged, not spoken.
defaults:
  - schema_execution
  - _self_

speech:
  backend: silent
