"""``python -m findrl.train_da_classifier``: train the robot's DA classifier and report it.

Composes ``conf/config.yaml`` (``corpus=file corpus.path=...`` for real data,
``perception.da.model_name_or_path=DIR`` to fine-tune a local pretrained ALBERT,
``perception.da.n_aug=0`` without augmentation, ...), trains on the corpus' ELD utterances and
writes into the run folder:

* ``da_classifier/``: the classifier (``DaClassifier.load``; pass it to ``python -m
  findrl.interact perception.da_checkpoint=RUN/da_classifier``),
* ``da_classifier.md`` and ``.json``: accuracy on the held-out 10 % of the trials (the paper:
  88.41 % on real data), per-DA precision and recall, the confusion matrix, the majority
  baseline.
"""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig

from findrl.cli.entry import hydra_entry, task_of
from findrl.config import group, register_schemas
from findrl.corpus.source import build_corpus
from findrl.paths import CONF_DIR
from findrl.perception.da_trainer import DaReport, train_da_classifier

log = logging.getLogger("findrl.train_da_classifier")
register_schemas()


def run(cfg: DictConfig, out_dir: Path) -> DaReport:
    task = task_of(cfg)
    trials = build_corpus(task, group(cfg, "corpus"))
    classifier, report = train_da_classifier(task, trials, group(cfg, "perception").da)
    classifier.save(out_dir / "da_classifier")
    report.to_markdown(out_dir / "da_classifier.md")
    report.to_json(out_dir / "da_classifier.json")
    log.info(
        "DA classifier: da/test_accuracy=%.4f (majority %.4f)",
        report.test_accuracy,
        report.majority_accuracy,
    )
    return report


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
@hydra_entry("findrl.train_da_classifier")
def main(cfg: DictConfig, out: Path) -> None:
    run(cfg, out)


if __name__ == "__main__":
    main()
