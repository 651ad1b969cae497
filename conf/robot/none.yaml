# No robot: each physical move (point, open, take out and show) is logged and recorded.
defaults:
  - schema_robot
  - _self_

backend: none
