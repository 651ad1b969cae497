"""FindEnv with its transforms (:func:`build_env`), and the schemas of the transforms' config
groups: ``error`` (:class:`ErrorConfig`) and ``preconditions`` (:class:`PreconditionConfig`).

The entry points compose a Hydra config, turn each group into its dataclass and call this;
tests and notebooks call it directly.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path

from torchrl.envs import ActionMask, Compose, TransformedEnv

from findrl.envs.find_env import EldOpening, FindEnv, FindEnvConfig
from findrl.envs.perception_errors import BUILTIN_CHANNELS, PerceptionErrors, resolve_profile
from findrl.envs.persona_user import PersonaUser
from findrl.envs.rewards import RewardConfig
from findrl.envs.transforms import ErrorInjection, FindTransformedEnv, PreconditionPenalty
from findrl.modules.user_simulator import UserSimulator
from findrl.participants import Persona
from findrl.task import FindTask


class ErrorKind(enum.StrEnum):
    flip = "flip"  # the paper: a slot's first utterance misheard with probability p
    perception = "perception"  # the robot's measured perception errors (a profile)


@dataclass
class ErrorConfig:
    """Error injection (paper: 0.25 on O_T and L; 0 turns it off), or, with ``kind:
    perception``, the errors of the robot's perception measured in a profile
    (:mod:`findrl.envs.perception_errors`)."""

    p_ot: float = 0.25
    p_l: float = 0.25
    kind: ErrorKind = ErrorKind.flip
    #: ``kind: perception``: ``text`` / ``wav`` (the profiles shipped in the package) or the
    #: path of a profile file (``python -m findrl.calibrate_errors out=PATH``).
    profile: str = "text"

    def __post_init__(self) -> None:
        for name in ("p_ot", "p_l"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"error.{name} = {v!r}: expected a probability in [0, 1]")
        try:
            self.kind = ErrorKind(self.kind)
        except ValueError:
            allowed = ", ".join(k.value for k in ErrorKind)
            raise ValueError(f"error.kind = {self.kind!r}: allowed: {allowed}") from None
        builtin = self.profile in BUILTIN_CHANNELS
        if self.kind is ErrorKind.perception and not builtin and not Path(self.profile).is_file():
            raise ValueError(
                f"error.profile = {self.profile!r}: expected {' or '.join(BUILTIN_CHANNELS)} "
                "(the shipped profiles) or the path of an existing profile file"
            )


class PreconditionMode(enum.StrEnum):
    penalty = "penalty"  # the paper: reward -Z, the move has no other effect
    mask = "mask"  # TorchRL ActionMask: a breaking move cannot be chosen
    none = "none"  # no preconditions (ablation)


@dataclass
class PreconditionConfig:
    mode: PreconditionMode = PreconditionMode.penalty
    z: float = 50.0

    def __post_init__(self) -> None:
        self.mode = PreconditionMode(self.mode)
        if self.z < 0:
            raise ValueError(f"preconditions.z = {self.z!r}: expected >= 0")


def build_env(
    task: FindTask,
    simulator: UserSimulator,
    opening: EldOpening,
    env_cfg: FindEnvConfig,
    error: ErrorConfig | None = None,
    preconditions: PreconditionConfig | None = None,
    reward: RewardConfig | None = None,
    seed: int = 0,
    participant: Persona | None = None,
) -> TransformedEnv:
    """FindEnv with its transforms: error injection (or the perception errors of
    ``error.profile``), then the preconditions' penalty or mask. ``participant``: a persona
    that answers as ELD instead of the simulator (None: the simulator, trained on the
    corpus)."""
    error = error or ErrorConfig()
    preconditions = preconditions or PreconditionConfig()
    user = None if participant is None else PersonaUser(participant)
    base = FindEnv(env_cfg, simulator, task, opening, reward=reward, seed=seed, user=user)
    if error.kind is ErrorKind.perception:
        transforms = [PerceptionErrors(resolve_profile(error.profile, task))]
    else:
        transforms = [ErrorInjection(p_ot=error.p_ot, p_l=error.p_l)]
    if preconditions.mode is PreconditionMode.penalty:
        transforms.append(PreconditionPenalty(preconditions.z))
    elif preconditions.mode is PreconditionMode.mask:
        transforms.append(ActionMask())
    return FindTransformedEnv(base, Compose(*transforms))
