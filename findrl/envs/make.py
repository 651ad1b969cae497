"""Builders: config dataclasses in, the framework's parts out (corpus, simulator, env).

The entry points compose a Hydra config, turn each group into its dataclass and call these;
tests and notebooks call them directly.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
from pathlib import Path

from torchrl.envs import ActionMask, Compose, TransformedEnv

from findrl.config import (
    CorpusConfig,
    CorpusSource,
    ErrorConfig,
    ErrorKind,
    PreconditionConfig,
    PreconditionMode,
    SimulatorConfig,
)
from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.corpus.io import load_trials
from findrl.corpus.schema import Trial
from findrl.envs.find_env import EldOpening, FindEnv, FindEnvConfig
from findrl.envs.perception_errors import PerceptionErrors, resolve_profile
from findrl.envs.rewards import RewardConfig
from findrl.envs.transforms import ErrorInjection, FindTransformedEnv, PreconditionPenalty
from findrl.modules.user_simulator import UserSimulator
from findrl.participants import Persona
from findrl.participants.batched import PersonaUser
from findrl.task import FindTask
from findrl.trainers.simulator_trainer import SimulatorTrainer

log = logging.getLogger(__name__)


def build_corpus(task: FindTask, cfg: CorpusConfig) -> list[Trial]:
    """The synthetic corpus of ``cfg``, or the validated trials of ``cfg.path``."""
    if cfg.source is CorpusSource.file:
        trials = load_trials(cfg.path, task)  # type: ignore[arg-type]
        log.info("corpus: %d trials from %s", len(trials), cfg.path)
        return trials
    return generate_corpus(
        task,
        SyntheticCorpusConfig(
            n_trials=cfg.n_trials, seed=cfg.seed, augment_ratio=cfg.augment_ratio
        ),
    )


def train_simulator(
    task: FindTask, trials: list[Trial], sim_cfg: SimulatorConfig
) -> SimulatorTrainer:
    trainer = SimulatorTrainer(task, trials, sim_cfg.model, sim_cfg.trainer)
    trainer.fit()
    return trainer


def cache_dir() -> Path:
    """Where trained default simulators are kept (``FINDRL_CACHE``, else ``~/.cache/findrl``)."""
    return Path(os.environ.get("FINDRL_CACHE", Path.home() / ".cache" / "findrl"))


def default_simulator(
    task: FindTask,
    corpus: CorpusConfig | None = None,
    sim_cfg: SimulatorConfig | None = None,
    trials: list[Trial] | None = None,
) -> UserSimulator:
    """A simulator trained on ``corpus`` (default: the synthetic one), cached on disk by a
    hash of the task, the corpus and the simulator configs (training is seeded, so the cache
    only saves time)."""
    corpus = corpus or CorpusConfig()
    sim_cfg = sim_cfg or SimulatorConfig()
    if sim_cfg.checkpoint:
        return UserSimulator.load_checkpoint(sim_cfg.checkpoint, task, sim_cfg.model)
    key = json.dumps(
        {
            "task": repr(dataclasses.replace(task, source="")),
            "corpus": dataclasses.asdict(corpus),
            "model": dataclasses.asdict(sim_cfg.model),
            "trainer": dataclasses.asdict(sim_cfg.trainer),
        },
        sort_keys=True,
        default=str,
    )
    path = (
        cache_dir()
        / "simulators"
        / f"{task.name}-{hashlib.sha256(key.encode()).hexdigest()[:16]}.pt"
    )
    if path.exists():
        return UserSimulator.load_checkpoint(path, task, sim_cfg.model)
    trainer = train_simulator(
        task, trials if trials is not None else build_corpus(task, corpus), sim_cfg
    )
    trainer.save_checkpoint(path)
    log.info("simulator cached at %s", path)
    return trainer.model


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
