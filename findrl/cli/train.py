"""``python -m findrl.train +experiment=dqn_warm`` (``findrl-train``): the whole pipeline, from
nothing, into Hydra's run folder; the phases are :class:`findrl.experiment.Experiment`'s."""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig

from findrl.cli.entry import hydra_entry
from findrl.config import register_schemas
from findrl.experiment import run
from findrl.paths import CONF_DIR

register_schemas()


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
@hydra_entry("findrl.train")  # the whole config is checked before the corpus is generated
def main(cfg: DictConfig, out: Path) -> float:
    """Returns the trained (first) policy's selection score, for Hydra sweepers."""
    results = run(cfg, out)
    return next(iter(results.values())).score


if __name__ == "__main__":
    main()
