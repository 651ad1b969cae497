# TorchRL's MLFlowLogger (needs `pip install mlflow`): experiment PROJECT-NAME in RUN/mlruns/,
# or on the server of logger.tracking_uri.
defaults:
  - schema_logger
  - _self_
backend: mlflow
