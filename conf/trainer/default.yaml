# The run: resume, evaluation and logging (findrl.experiment.config.TrainerConfig holds every
# field's default: threads, eval_participants, seeds, ...).
defaults:
  - schema_trainer
  - _self_
