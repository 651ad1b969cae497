# TorchRL's WandbLogger (needs `pip install wandb`): a run in RUN/wandb/, offline unless
# logger.offline=false; logger.project names the W&B project.
defaults:
  - schema_logger
  - _self_
backend: wandb
