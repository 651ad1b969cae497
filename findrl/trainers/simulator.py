"""The user simulator of a run (the ``simulator`` group): train one on the corpus, load a
checkpoint, or take the default one cached on disk (:func:`default_simulator`)."""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from pathlib import Path

from findrl.corpus.grammar import grammar_digest
from findrl.corpus.schema import Trial
from findrl.corpus.source import CorpusConfig, CorpusSource, build_corpus
from findrl.modules.user_simulator import UserSimulator, UserSimulatorConfig
from findrl.task import FindTask
from findrl.trainers.simulator_trainer import SimulatorTrainer, SimulatorTrainerConfig
from findrl.utils.cache import cache_path, load_or_build, source_digest

log = logging.getLogger(__name__)

#: The format version of a cached default simulator (:func:`default_simulator`): raise it when
#: what a config trains changes in a way the source digest of :data:`SIMULATOR_MODULES` misses.
SIMULATOR_CACHE_VERSION = 1
#: The modules a trained simulator depends on: their source is part of its cache key.
SIMULATOR_MODULES: tuple[str, ...] = (
    "findrl.modules.features",
    "findrl.modules.counterfactual",
    "findrl.modules.user_simulator",
    "findrl.trainers.simulator_trainer",
    "findrl.corpus.generator",
    "findrl.corpus.grammar",
    "findrl.corpus.grammar_data",
    "findrl.corpus.source",
)


@dataclass
class SimulatorConfig:
    """The user simulator (the ``simulator`` group): train one, or load ``checkpoint``."""

    model: UserSimulatorConfig = field(default_factory=UserSimulatorConfig)
    trainer: SimulatorTrainerConfig = field(default_factory=SimulatorTrainerConfig)
    checkpoint: str | None = None


def train_simulator(
    task: FindTask, trials: list[Trial], sim_cfg: SimulatorConfig
) -> SimulatorTrainer:
    trainer = SimulatorTrainer(task, trials, sim_cfg.model, sim_cfg.trainer)
    trainer.fit()
    return trainer


def default_simulator(
    task: FindTask,
    corpus: CorpusConfig | None = None,
    sim_cfg: SimulatorConfig | None = None,
    trials: list[Trial] | None = None,
) -> UserSimulator:
    """A simulator trained on ``corpus`` (default: the synthetic one), cached on disk at
    :func:`simulator_cache_path` (training is seeded, so the cache only saves time; an
    unreadable entry is retrained: :func:`findrl.utils.cache.load_or_build`)."""
    corpus = corpus or CorpusConfig()
    sim_cfg = sim_cfg or SimulatorConfig()
    if sim_cfg.checkpoint:
        return UserSimulator.load_checkpoint(sim_cfg.checkpoint, task, sim_cfg.model)
    path = simulator_cache_path(task, corpus, sim_cfg)

    def build() -> UserSimulator:
        data = trials if trials is not None else build_corpus(task, corpus)
        return train_simulator(task, data, sim_cfg).model

    def save(model: UserSimulator, tmp: Path) -> None:
        model.save_checkpoint(tmp, task)
        log.info("simulator cached at %s", path)

    return load_or_build(
        path,
        load=lambda p: UserSimulator.load_checkpoint(p, task, sim_cfg.model),
        build=build,
        save=save,
    )


def simulator_cache_path(task: FindTask, corpus: CorpusConfig, sim_cfg: SimulatorConfig) -> Path:
    """Where :func:`default_simulator` keeps the simulator of these configs: keyed by the task,
    the corpus, the model and trainer configs, :data:`SIMULATOR_CACHE_VERSION`, findrl's
    version, the source of :data:`SIMULATOR_MODULES` and, for a synthetic corpus, the
    grammar's digest (:func:`findrl.corpus.grammar.grammar_digest`)."""
    depends_on = {"code": source_digest(SIMULATOR_MODULES)}
    if corpus.source is CorpusSource.synthetic:
        depends_on["grammar"] = grammar_digest()
    return cache_path(
        "simulators",
        {
            "task": repr(dataclasses.replace(task, source="")),
            "corpus": dataclasses.asdict(corpus),
            "model": dataclasses.asdict(sim_cfg.model),
            "trainer": dataclasses.asdict(sim_cfg.trainer),
        },
        version=SIMULATOR_CACHE_VERSION,
        depends_on=depends_on,
        name=task.name,
        suffix=".pt",
    )
