# Ray (pip install -e '.[ray]'; it pins cloudpickle<3): python -m findrl.train -m hydra/launcher=ray ...
# The plugin's own config is also named `ray`: `defaults: [ray]` here would name this file
# itself (Hydra recurses until RecursionError), so this file is the plugin's RayLauncherConf
# written out.
_target_: hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher
ray:
  # ray.init's arguments: address null starts a local Ray instance for the sweep;
  # address=auto (or HOST:PORT) joins a running cluster (`ray start --head`).
  # object_store_memory null: the plugin otherwise sets 75 MiB, which Ray refuses when
  # joining a running cluster ("When connecting to an existing cluster, object_store_memory
  # must not be provided"); the jobs only pass their config and return value through it.
  init:
    address: null
    object_store_memory: null
  # ray.remote's arguments for each job: one CPU, as trainer.threads defaults to 1.
  remote:
    num_cpus: 1
