# FindEnv (findrl.envs.FindEnv): batch of episodes, M turns (paper: 20 for DQN), ELD's sampling.
defaults:
  - schema_env
  - _self_
batch_size: 64
max_turns: 20
simulator_mode: sample
