# The user simulator (ELD), paper §3.4: three dense layers (two hidden + output), dropout 0.2,
# cross-entropy summed over the heads, Adam, at most 100 epochs with early stopping on a
# validation split. Fields: findrl.modules.UserSimulatorConfig (model) and
# findrl.trainers.SimulatorTrainerConfig (trainer).
defaults:
  - schema_simulator
  - _self_
model:
  hidden_sizes: [128, 128]
  dropout: 0.2
trainer:
  lr: 0.001
  batch_size: 64
  max_epochs: 100
  patience: 10
  # Fractions of *source* trials (augmented variants stay with their source).
  val_fraction: 0.1
  test_fraction: 0.1
  seed: ${seed}
  # Counterfactual examples (findrl/corpus/counterfactual.py): HEL moves the corpus never
  # shows in a context (a yes/no to a request, a response to silence) with a person's answer
  # (nothing new); together they weigh counterfactual_weight times the real training examples.
  counterfactual: true
  counterfactual_weight: 2.0
# A trained checkpoint to load instead of training (simulator.checkpoint=PATH).
checkpoint: null
