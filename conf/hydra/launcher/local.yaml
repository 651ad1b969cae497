# Local parallel runs (joblib): python -m findrl.train -m hydra/launcher=local ...
defaults:
  - joblib
n_jobs: 2
