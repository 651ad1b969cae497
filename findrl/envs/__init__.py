"""The Find task as a batched TorchRL environment, its transforms and reward functions."""

from findrl.envs.find_env import Col, EldOpening, FindEnv, FindEnvConfig
from findrl.envs.make import ErrorConfig, ErrorKind, PreconditionConfig, PreconditionMode, build_env
from findrl.envs.perception_errors import PerceptionErrorProfile, PerceptionErrors
from findrl.envs.persona_user import EldAnswer, PersonaUser
from findrl.envs.rewards import RewardConfig
from findrl.envs.transforms import ErrorInjection, PreconditionPenalty

__all__ = [
    "Col",
    "EldAnswer",
    "EldOpening",
    "ErrorConfig",
    "ErrorInjection",
    "ErrorKind",
    "FindEnv",
    "FindEnvConfig",
    "PerceptionErrorProfile",
    "PerceptionErrors",
    "PersonaUser",
    "PreconditionConfig",
    "PreconditionMode",
    "PreconditionPenalty",
    "RewardConfig",
    "build_env",
]
