# @package env
# The paper's observation: HEL's state (2 = mismatch, known at once: an oracle), ELD's action and DA.
observation: paper
