"""The user simulator of a run (the ``simulator`` group): train one on the corpus, load a
checkpoint, or take the default one cached on disk (:func:`default_simulator`)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from dataclasses import dataclass, field

from findrl.corpus.schema import Trial
from findrl.corpus.source import CorpusConfig, build_corpus
from findrl.modules.user_simulator import UserSimulator, UserSimulatorConfig
from findrl.paths import cache_dir
from findrl.task import FindTask
from findrl.trainers.simulator_trainer import SimulatorTrainer, SimulatorTrainerConfig

log = logging.getLogger(__name__)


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
