# Ray (pip install -e '.[ray]'; it pins cloudpickle<3): python -m findrl.train -m hydra/launcher=ray ...
defaults:
  - ray
ray:
  remote:
    num_cpus: 2
