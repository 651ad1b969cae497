# The user simulator (ELD), paper §3.4: three dense layers (two hidden + output), dropout 0.2,
# cross-entropy summed over the heads, Adam, at most 100 epochs with early stopping on a
# validation split, counterfactual examples. Fields and defaults:
# findrl.modules.UserSimulatorConfig (model), findrl.trainers.SimulatorTrainerConfig (trainer);
# simulator.checkpoint=PATH loads a trained checkpoint instead of training.
defaults:
  - schema_simulator
  - _self_
trainer:
  seed: ${seed}
