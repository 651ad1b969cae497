# TorchRL's TensorboardLogger: tensorboard/NAME/ in the run folder (`tensorboard --logdir RUN`).
defaults:
  - schema_logger
  - _self_
backend: tensorboard
