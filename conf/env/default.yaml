# FindEnv (findrl.envs.FindEnv): batch of episodes, M turns (paper: 20 for DQN), ELD's sampling,
# the speed devices; every field's default: findrl.envs.find_env.FindEnvConfig.
defaults:
  - schema_env
  - _self_
