# Slurm through submitit (pip install -e '.[slurm]'): python -m findrl.train -m hydra/launcher=slurm ...
defaults:
  - submitit_slurm
timeout_min: 60
cpus_per_task: 2
mem_gb: 8
nodes: 1
tasks_per_node: 1
