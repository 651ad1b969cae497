# findrl's root config: one entry per config group (see findrl/config.py for the schemas).
defaults:
  - task: find_study
  - corpus: synthetic
  - simulator: default
  - env: default
  - observation: paper
  - error: paper
  - preconditions: penalty
  - reward: paper
  - agent: dqn
  - buffer: fifo
  - trainer: default
  # TorchRL's logger of the training curves: csv, tensorboard, wandb, mlflow (findrl.utils.metrics)
  - logger: csv
  # the robot side (python -m findrl.interact)
  - perception: text
  - execution: default
  - robot: none
  - interaction: default
  - study: default
  # who answers as ELD: the neural simulator (corpus), a persona, or all (findrl.participants)
  - participant: corpus
  - _self_

# The run's seed: every random source (corpus, simulator training, env, agent) derives from it.
seed: 0

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
