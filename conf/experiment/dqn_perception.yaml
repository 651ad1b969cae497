# @package _global_
# dqn_warm trained and judged under the robot's measured perception errors (error=perception,
# the spoken channel's profile) with the realistic observation: HEL does not see a mismatch until
# ELD objects, and hears ELD's moves as its perception stack would.
defaults:
  - dqn_warm
  - override /error: perception
  - override /observation: realistic
