"""Builders of a session's parts from their config groups (perception, execution, robot).

The DA classifier and the phonetic dictionary take a while to make (a minute, a second), so
both are kept in findrl's cache (``FINDRL_CACHE``, see :mod:`findrl.utils.cache`) under a hash
of everything they are made from (configs, trials, the training code's source, findrl's
version); training is seeded, so the cache only saves time.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from pathlib import Path

from omegaconf import DictConfig
from torch import nn

from findrl.corpus.expert_table import ExpertTable
from findrl.corpus.schema import Trial
from findrl.corpus.source import CorpusConfig
from findrl.execution.robot import RobotBackend, RobotConfig, make_robot
from findrl.execution.synthesis import make_speech
from findrl.execution.text_generator import TextGenerator
from findrl.interaction.execute import ExecutionConfig, MoveExecutor
from findrl.interaction.perceive import Perception, PerceptionConfig, default_calibration
from findrl.perception.action_extractor import ActionExtractor
from findrl.perception.da_classifier import CACHE_VERSION, DaClassifier, DaClassifierConfig
from findrl.perception.phonetic import PhoneticLexicon, corpus_vocabulary
from findrl.perception.pointing import CameraCalibration, PointingRecognizer
from findrl.policies.load import load_policy
from findrl.task import FindTask
from findrl.utils.cache import cache_dir, cache_key, cache_path, load_or_build, source_digest

log = logging.getLogger(__name__)

#: The modules a trained DA classifier depends on: their source is part of its cache key.
DA_MODULES: tuple[str, ...] = (
    "findrl.perception.augment",
    "findrl.perception.da_classifier",
    "findrl.perception.da_trainer",
)

__all__ = ["build_executor", "build_perception", "cached_da_classifier", "session_policy"]


def session_policy(
    cfg: DictConfig, task: FindTask, trials: Sequence[Trial]
) -> tuple[str, nn.Module]:
    """The HEL policy ``+policy=`` names (default ``hbatn``), and its name. Masked: facing a
    person, the robot never tries a move whose precondition fails."""
    spec = str(cfg.get("policy") or "hbatn")
    policy = load_policy(
        spec,
        task,
        list(task.hel_pairs),
        expert_table=ExpertTable.from_trials(trials, task),
        masked=True,
        seed=int(cfg.seed),
    )
    return spec, policy


def cached_da_classifier(
    task: FindTask, trials: Sequence[Trial], corpus: CorpusConfig, cfg: DaClassifierConfig
) -> DaClassifier:
    """The DA classifier trained on ``trials`` (the corpus ``corpus`` names) with ``cfg``, from
    the cache when it was trained before; its report lies beside it (``.md``, ``.json``)."""
    from findrl.perception.da_trainer import train_da_classifier  # transformers: on first use

    # The trials themselves (a changed generator makes another corpus from the same config)
    # and the training code's version are part of the key; min_confidence is not (perception
    # applies it, training does not use it).
    trained_by = {k: v for k, v in cfg.to_dict().items() if k != "min_confidence"}
    folder = cache_path(
        "da_classifiers",
        {
            "task": repr(dataclasses.replace(task, source="")),
            "corpus": dataclasses.asdict(corpus),
            "da": trained_by,
            "trials": cache_key("trials", [t.to_dict() for t in trials], version=1, depends_on={}),
        },
        version=CACHE_VERSION,
        depends_on={"code": source_digest(DA_MODULES)},
        name=task.name,
    )

    def build() -> tuple[DaClassifier, object]:
        log.info("training the DA classifier (cached at %s)", folder)
        return train_da_classifier(task, trials, cfg)

    def save(trained: tuple[DaClassifier, object], tmp: Path) -> None:
        trained[0].save(tmp)

    def load(path: Path) -> tuple[DaClassifier, None]:
        return DaClassifier.load(path, task), None

    classifier, report = load_or_build(folder, load=load, build=build, save=save)
    if report is not None:  # trained just now: its report beside it
        report.to_markdown(folder.with_suffix(".md"))  # type: ignore[attr-defined]
        report.to_json(folder.with_suffix(".json"))  # type: ignore[attr-defined]
    return classifier


def build_perception(
    task: FindTask, trials: Sequence[Trial], corpus: CorpusConfig, cfg: PerceptionConfig
) -> Perception:
    """Speech recogniser (if the channel needs one), DA classifier, extractor and pointing."""
    if cfg.da_checkpoint:
        classifier = DaClassifier.load(cfg.da_checkpoint, task)
    else:
        classifier = cached_da_classifier(task, trials, corpus, cfg.da)
    vocabulary = corpus_vocabulary(trials, task)
    lexicon = None
    if cfg.phonetic_dictionary:
        lexicon = PhoneticLexicon.cached(
            task, cache_dir() / "lexicons", vocabulary=vocabulary, config=cfg.phonetic
        )
    calibration = (
        CameraCalibration.load(cfg.calibration) if cfg.calibration else default_calibration()
    )
    recognizer = None
    if cfg.speech.channel != "text":
        from findrl.perception.recognition import SpeechRecognizer  # pocketsphinx: on first use

        recognizer = SpeechRecognizer(task, trials=trials, config=cfg.speech)
    return Perception(
        task,
        classifier,
        ActionExtractor(task, lexicon),
        PointingRecognizer.from_config(task, calibration, cfg.pointing),
        cfg,
        vocabulary=corpus_vocabulary(trials),
        recognizer=recognizer,
    )


def build_executor(
    task: FindTask, cfg: ExecutionConfig, robot: RobotConfig, out: Path
) -> tuple[MoveExecutor, RobotBackend]:
    """Text generator, speech and robot; a relative ``robot.image_dir`` goes into ``out``."""
    image_dir = Path(robot.image_dir)
    if not image_dir.is_absolute():
        robot = dataclasses.replace(robot, image_dir=str(out / image_dir))
    backend = make_robot(task, robot)
    text = TextGenerator.from_config(task, cfg.text)
    return MoveExecutor(task, text, make_speech(cfg.speech), backend), backend
