"""Where the corpus comes from (the ``corpus`` group): findrl's synthetic generator or a
validated JSONL file; :func:`build_corpus` gives its trials."""

from __future__ import annotations

import enum
import logging
from dataclasses import dataclass

from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.corpus.io import load_trials
from findrl.corpus.schema import Trial
from findrl.task import FindTask

log = logging.getLogger(__name__)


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
