# TorchRL's CSVLogger: logs/NAME/scalars/KEY.csv in the run folder (findrl.utils.metrics).
defaults:
  - schema_logger
  - _self_
backend: csv
