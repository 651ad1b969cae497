"""``python -m findrl.train_simulator``: train the user simulator and write its Table 1.

Composes ``conf/config.yaml`` (any group can be overridden: ``corpus=file corpus.path=...``,
``simulator.model.hidden_sizes=[64,64]``, ``task=kitchen``), builds the corpus, trains the
simulator with early stopping and writes into the run folder:

* ``simulator.pt``: the best epoch's checkpoint with its config (loads with
  ``UserSimulator.load_checkpoint``),
* ``table1.md`` and ``table1.json``: the paper's Table 1 on the held-out test trials, with the
  majority-class baseline.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig

from findrl.cli.entry import hydra_entry, task_of
from findrl.config import group, register_schemas
from findrl.corpus.source import build_corpus
from findrl.paths import CONF_DIR
from findrl.trainers import write_table1
from findrl.trainers.simulator import train_simulator
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger("findrl.train_simulator")
register_schemas()


def run(cfg: DictConfig, out_dir: Path) -> dict[str, float]:
    task = task_of(cfg)
    trials = build_corpus(task, group(cfg, "corpus"))
    trainer = train_simulator(task, trials, group(cfg, "simulator"))
    metrics, baseline = trainer.test_metrics or {}, trainer.baseline()
    trainer.save_checkpoint(out_dir / "simulator.pt")
    write_table1(metrics, out_dir / "table1.md", baseline=baseline)
    atomic_write_text(
        out_dir / "table1.json",
        json.dumps({"simulator": metrics, "majority_baseline": baseline}, indent=2),
    )
    log.info(
        "Table 1 (test): %s", ", ".join(f"simulator/test_{k}={v:.4f}" for k, v in metrics.items())
    )
    return metrics


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
@hydra_entry("findrl.train_simulator")
def main(cfg: DictConfig, out: Path) -> None:
    run(cfg, out)


if __name__ == "__main__":
    main()
