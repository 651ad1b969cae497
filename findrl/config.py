"""Typed schemas of the Hydra config groups, registered in Hydra's ConfigStore.

Each group's YAML under ``conf/`` starts from its schema (``defaults: [schema_NAME]``), so a
misspelt key or a value outside an enum fails at compose time with the allowed names. The
dataclasses are also what the builders take: ``build_env(cfg.env, ...)``.

=============  =====================================  ===========================================
group          schema                                 what it chooses
=============  =====================================  ===========================================
task           (validated by :func:`task_from_dict`)  the room, inventories, tag set
corpus         :class:`CorpusConfig`                  synthetic generator or a JSONL file
simulator      :class:`SimulatorConfig`               network sizes, training, a checkpoint
env            :class:`~findrl.envs.FindEnvConfig`    batch, M turns, observation, ELD sampling
error          :class:`ErrorConfig`                   error injection per slot, or perception's
preconditions  :class:`PreconditionConfig`            penalty (paper), mask, or none
reward         :class:`~findrl.envs.RewardConfig`     the reward function
agent          :class:`AgentConfig`                   DQN or PPO (warm or cold), DAgger, a baseline
buffer         :class:`~findrl.trainers.dqn.BufferConfig`  DQN's FIFO memory: size, sampler
trainer        :class:`TrainerConfig`                 resume, evaluation, logging
perception     :class:`~findrl.interaction.perceive.PerceptionConfig`  speech channel, DA
                                                      classifier, phonetic dictionary, pointing
execution      :class:`~findrl.interaction.execute.ExecutionConfig`  text generation, speech
robot          :class:`~findrl.execution.RobotConfig`  none (logs) or pybullet (simulated room)
interaction    :class:`~findrl.interaction.session.InteractionConfig`  trials, turns, survey
study          :class:`~findrl.evaluation.user_study.StudyConfig`  virtual participants' study
logger         :class:`~findrl.utils.metrics.LoggerConfig`  TorchRL's logger of the curves: csv,
                                                      tensorboard, wandb, mlflow
participant    one per option (:data:`OPTION_SCHEMAS`)  who answers as ELD: the simulator, a
                                                      persona, or all (cross-evaluation)
=============  =====================================  ===========================================

A group whose options have different fields (``participant``: each persona its parameters) has
one schema per option, ``<group>/schema_<group>_<option>`` (:data:`OPTION_SCHEMAS`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from findrl.envs.find_env import FindEnvConfig
from findrl.envs.perception_errors import BUILTIN_CHANNELS
from findrl.envs.rewards import RewardConfig
from findrl.evaluation.user_study import StudyConfig
from findrl.execution.robot import RobotConfig
from findrl.interaction.execute import ExecutionConfig
from findrl.interaction.perceive import PerceptionConfig
from findrl.interaction.session import InteractionConfig
from findrl.modules.qnet import HelQNetworkConfig
from findrl.modules.user_simulator import UserSimulatorConfig
from findrl.participants.config import option_schemas as participant_schemas
from findrl.paths import CONF_DIR
from findrl.trainers.dagger import DaggerConfig
from findrl.trainers.dqn import BufferConfig, DqnConfig
from findrl.trainers.ppo import PpoConfig
from findrl.trainers.simulator_trainer import SimulatorTrainerConfig
from findrl.utils.metrics import LoggerConfig


class CorpusSource(enum.StrEnum):
    synthetic = "synthetic"  # findrl's generator (findrl.corpus.generator)
    file = "file"  # a validated JSONL corpus (e.g. real annotated data)


@dataclass
class CorpusConfig:
    """Where the corpus comes from (the ``corpus`` group)."""

    source: CorpusSource = CorpusSource.synthetic
    #: The JSONL file, for ``source: file``.
    path: str | None = None
    n_trials: int = 100
    seed: int = 0
    #: Augmented trials per trial (paper §3.3), for the synthetic corpus.
    augment_ratio: float = 0.5

    def __post_init__(self) -> None:
        self.source = CorpusSource(self.source)
        if self.source is CorpusSource.file and not self.path:
            raise ValueError("corpus.path = None: 'source: file' needs the path of a JSONL corpus")


@dataclass
class SimulatorConfig:
    """The user simulator (the ``simulator`` group): train one, or load ``checkpoint``."""

    model: UserSimulatorConfig = field(default_factory=UserSimulatorConfig)
    trainer: SimulatorTrainerConfig = field(default_factory=SimulatorTrainerConfig)
    checkpoint: str | None = None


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


class AgentKind(enum.StrEnum):
    dqn = "dqn"  # DAgger warm-up (unless warm_start is false), then DQN
    dagger = "dagger"  # DAgger only
    ppo = "ppo"  # DAgger warm-up (unless warm_start is false), then PPO
    hbatn = "hbatn"  # the hand-crafted HBATN-style baseline (nothing to train)
    expert = "expert"  # the corpus expert (nothing to train)


@dataclass
class AgentConfig:
    """HEL's agent (the ``agent`` group)."""

    kind: AgentKind = AgentKind.dqn
    #: Initialise DQN (or PPO) from the DAgger warm-up checkpoint (false: the cold ablation).
    warm_start: bool = True
    network: HelQNetworkConfig = field(default_factory=HelQNetworkConfig)
    dagger: DaggerConfig = field(default_factory=DaggerConfig)
    dqn: DqnConfig = field(default_factory=DqnConfig)
    ppo: PpoConfig = field(default_factory=PpoConfig)

    def __post_init__(self) -> None:
        self.kind = AgentKind(self.kind)


@dataclass
class TrainerConfig:
    """The run (the ``trainer`` group): resume, evaluation, logging."""

    #: Continue an interrupted run from the checkpoints in its run folder.
    resume: bool = False
    #: Episodes of the final evaluation (and of each periodic one).
    eval_episodes: int = 1000
    #: The success criterion of the evaluation: within this many turns (the paper: 20).
    eval_max_turns: int = 20
    tensorboard: bool = True
    #: torch's intra-op threads. 1, the one default (conf/trainer/default.yaml leaves it to
    #: this): the networks are small, and 2 threads collapse when anything else uses the
    #: cores (on 2 busy cores, +experiment=hbatn: 137 s with 1 thread, 858 s with 2; the
    #: simulator's training 15 s against 474 s; identical results).
    threads: int = 1
    #: The participants results.md evaluates every policy on (training stays on the
    #: ``participant`` group's): ``all`` (the neural simulator ``corpus`` and every persona),
    #: or a list of names (``[corpus, terse]``).
    eval_participants: Any = "all"
    #: Seeds trained at once in one process (seed, seed+1, ...; findrl.trainers.multiseed):
    #: 1, a single run; N > 1, N seeds of the DQN stage on one batched env, one folder each.
    seeds: int = 1

    def __post_init__(self) -> None:
        for name in ("eval_episodes", "eval_max_turns", "threads", "seeds"):
            if getattr(self, name) < 1:
                raise ValueError(f"trainer.{name} = {getattr(self, name)!r}: expected >= 1")
        from findrl.participants import PERSONAS  # a light module; late for import order

        allowed = ["all", "corpus", *PERSONAS]
        names = self.eval_participants
        if isinstance(names, str):
            names = [names]
        if (
            not isinstance(names, list | tuple)
            or not names
            or any(n not in allowed for n in names)
            or ("all" in names and len(names) > 1)
        ):
            raise ValueError(
                f"trainer.eval_participants = {self.eval_participants!r}: expected 'all' or a "
                f"non-empty list of names among {', '.join(allowed[1:])}"
            )


#: group -> schema; the one list the ConfigStore registration and the docs read.
SCHEMAS: dict[str, type] = {
    "corpus": CorpusConfig,
    "simulator": SimulatorConfig,
    "env": FindEnvConfig,
    "error": ErrorConfig,
    "preconditions": PreconditionConfig,
    "reward": RewardConfig,
    "agent": AgentConfig,
    "buffer": BufferConfig,
    "trainer": TrainerConfig,
    "perception": PerceptionConfig,
    "execution": ExecutionConfig,
    "robot": RobotConfig,
    "interaction": InteractionConfig,
    "study": StudyConfig,
    "logger": LoggerConfig,
}


#: (group, option) -> schema, for groups with one schema per option; the persona options' are
#: the persona dataclasses themselves (findrl.participants.PERSONAS, the one list).
OPTION_SCHEMAS: dict[tuple[str, str], type] = {
    ("participant", option): schema for option, schema in participant_schemas().items()
}


def compose(overrides: list[str] | None = None, config_name: str = "config") -> DictConfig:
    """Compose the config from ``conf/`` outside a Hydra app (tests, notebooks)."""
    register_schemas()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return hydra_compose(config_name=config_name, overrides=overrides or [])


def logger_of(cfg: DictConfig) -> LoggerConfig | None:
    """The ``logger`` group's config; none where the config has no such group (older runs)."""
    return group(cfg, "logger") if "logger" in cfg else None


def group(cfg: DictConfig, name: str) -> Any:
    """The dataclass of config group ``name`` (its ``__post_init__`` checks the values)."""
    return OmegaConf.to_object(cfg[name])


def register_schemas() -> None:
    """Register each group's schema as ``<group>/schema_<group>`` (idempotent)."""
    cs = ConfigStore.instance()
    for group, schema in SCHEMAS.items():
        cs.store(group=group, name=f"schema_{group}", node=schema)
    for (group, option), schema in OPTION_SCHEMAS.items():
        cs.store(group=group, name=f"schema_{group}_{option}", node=schema)
