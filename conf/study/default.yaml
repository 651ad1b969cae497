# The user study with virtual participants (python -m findrl.user_study): the paper had 12
# participants doing 5 to 7 trials; success is counted within interaction.max_turns (15).
# study.personas (default: corpus and every held-out persona of findrl.participants.personas)
# says who plays: participant i is the i-th mod their number; study.personas=[corpus] is the
# corpus' ELD alone. Fields and defaults: findrl.interaction.study.StudyConfig.
defaults:
  - schema_study
  - _self_
