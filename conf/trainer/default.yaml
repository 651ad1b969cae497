# The run: resume, evaluation and logging (findrl.experiment.config.TrainerConfig).
defaults:
  - schema_trainer
  - _self_
resume: false
eval_episodes: 1000
eval_max_turns: 20
tensorboard: true
# threads: torch's intra-op threads; its one default (1) is TrainerConfig.threads
# results.md's cross-evaluation: all (the neural simulator and every persona) or a list
eval_participants: all
# seeds: N > 1 trains seeds seed..seed+N-1 at once on one batched env (findrl.trainers.multiseed),
# each into <run folder>/seed_<s>/ (python -m findrl.report reads them as a multirun)
seeds: 1
