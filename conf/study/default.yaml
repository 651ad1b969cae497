# The user study with virtual participants (python -m findrl.user_study): the paper had 12
# participants doing 5 to 7 trials; success is counted within interaction.max_turns (15).
defaults:
  - schema_study
  - _self_

participants: 12
trials: 6
seed: 0
own_room: true
