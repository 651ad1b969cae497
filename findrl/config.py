"""Typed schemas of the Hydra config groups, registered in Hydra's ConfigStore.

Each group's YAML under ``conf/`` starts from its schema (``defaults: [schema_NAME]``), so a
misspelt key or a value outside an enum fails at compose time with the allowed names. The
dataclasses are also what the builders take: ``build_env(cfg.env, ...)``.

This module sits at the bottom of findrl's layers (it imports only :mod:`findrl.paths`): it
names each schema by path (``"findrl.trainers.dqn:DqnConfig"``, :data:`SCHEMAS`) and imports
it only when Hydra needs it (:func:`register_schemas`, :func:`schema`). The schemas live with
what they configure: :mod:`findrl.corpus.source`, :mod:`findrl.envs.make`,
:mod:`findrl.trainers.simulator`, :mod:`findrl.experiment.config`, ...

=============  ==============================================================================
group          what it chooses (its schema: :data:`SCHEMAS`)
=============  ==============================================================================
task           the room, inventories, tag set (validated by :func:`~findrl.task.task_from_dict`)
corpus         synthetic generator or a JSONL file
simulator      network sizes, training, a checkpoint
env            batch, M turns, observation, ELD sampling
error          error injection per slot, or perception's
preconditions  penalty (paper), mask, or none
reward         the reward function
agent          DQN or PPO (warm or cold), DAgger, a baseline
buffer         DQN's FIFO memory: size, sampler
trainer        resume, evaluation, logging
perception     speech channel, DA classifier, phonetic dictionary, pointing
execution      text generation, speech
robot          none (logs) or pybullet (simulated room)
interaction    trials, turns, survey
study          virtual participants' study
logger         TorchRL's logger of the curves: csv, tensorboard, wandb, mlflow
participant    who answers as ELD: the simulator, a persona, or all (cross-evaluation); one
               schema per option (:data:`OPTION_SCHEMAS`)
=============  ==============================================================================

A group whose options have different fields (``participant``: each persona its parameters) has
one schema per option, ``<group>/schema_<group>_<option>`` (:data:`OPTION_SCHEMAS`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf

from findrl.paths import CONF_DIR

if TYPE_CHECKING:
    from findrl.utils.metrics import LoggerConfig

#: group -> its schema, by path (``module:name``); the one list the ConfigStore registration
#: and the docs read. Imported only by :func:`schema` (the layers stay downward-only: this
#: module sits below everything it names).
SCHEMAS: dict[str, str] = {
    "corpus": "findrl.corpus.source:CorpusConfig",
    "simulator": "findrl.trainers.simulator:SimulatorConfig",
    "env": "findrl.envs.find_env:FindEnvConfig",
    "error": "findrl.envs.make:ErrorConfig",
    "preconditions": "findrl.envs.make:PreconditionConfig",
    "reward": "findrl.envs.rewards:RewardConfig",
    "agent": "findrl.experiment.config:AgentConfig",
    "buffer": "findrl.trainers.dqn:BufferConfig",
    "trainer": "findrl.experiment.config:TrainerConfig",
    "perception": "findrl.interaction.perceive:PerceptionConfig",
    "execution": "findrl.interaction.execute:ExecutionConfig",
    "robot": "findrl.execution.robot:RobotConfig",
    "interaction": "findrl.interaction.session:InteractionConfig",
    "study": "findrl.interaction.study:StudyConfig",
    "logger": "findrl.utils.metrics:LoggerConfig",
}

#: group -> a function returning ``{option: schema}``, by path, for groups with one schema per
#: option; the persona options' are the persona dataclasses themselves
#: (findrl.participants.PERSONAS, the one list).
OPTION_SCHEMAS: dict[str, str] = {
    "participant": "findrl.participants.config:option_schemas",
}


def resolve(path: str) -> Any:
    """The object ``module:name`` names (imports the module)."""
    module, _, name = path.partition(":")
    if not module or not name:
        raise ValueError(f"schema path {path!r}: expected 'package.module:Name'")
    return getattr(importlib.import_module(module), name)


def schema(group: str) -> type:
    """The schema (dataclass) of config group ``group``.

    Raises:
        KeyError: ``group`` has no schema; the message names the groups that have one.
    """
    try:
        path = SCHEMAS[group]
    except KeyError:
        raise KeyError(f"config group {group!r}: allowed: {', '.join(SCHEMAS)}") from None
    return resolve(path)


def option_schemas() -> dict[tuple[str, str], type]:
    """(group, option) -> schema, for the groups of :data:`OPTION_SCHEMAS`."""
    return {
        (group, option): cls
        for group, path in OPTION_SCHEMAS.items()
        for option, cls in resolve(path)().items()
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
    for name in SCHEMAS:
        cs.store(group=name, name=f"schema_{name}", node=schema(name))
    for (name, option), cls in option_schemas().items():
        cs.store(group=name, name=f"schema_{name}_{option}", node=cls)
