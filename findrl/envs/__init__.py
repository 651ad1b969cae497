"""The Find task as a batched TorchRL environment, its transforms and reward functions."""

from findrl.envs.find_env import Col, EldOpening, FindEnv, FindEnvConfig
from findrl.envs.perception_errors import PerceptionErrorProfile, PerceptionErrors
from findrl.envs.rewards import RewardConfig
from findrl.envs.transforms import ErrorInjection, PreconditionPenalty

__all__ = [
    "Col",
    "EldOpening",
    "ErrorInjection",
    "FindEnv",
    "FindEnvConfig",
    "PerceptionErrorProfile",
    "PerceptionErrors",
    "PreconditionPenalty",
    "RewardConfig",
]
