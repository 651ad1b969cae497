# @package _global_
# The hand-crafted HBATN-style baseline (nothing is trained; evaluated against the others).
agent:
  kind: hbatn
