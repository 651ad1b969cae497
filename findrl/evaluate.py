"""``python -m findrl.evaluate +policy=PATH|hbatn|expert|random``: evaluate one policy.

The environment is composed from the same config groups as training (task, corpus, simulator,
env, error, preconditions, reward), so a checkpoint is evaluated in the setting it was trained
in by repeating the training overrides; ``simulator.checkpoint=RUN/simulator.pt`` reuses a run's
simulator instead of training the (seeded, identical) one again. Writes ``evaluation.md`` and
``evaluation.json`` into the run folder, with agreement against the corpus expert and HBATN.

    python -m findrl.evaluate +policy=outputs/2026-12-14/10-00-00/best.pt
    python -m findrl.evaluate +policy=hbatn error=none
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig
from torch import nn

from findrl.config import register_schemas
from findrl.entry import hydra_entry, task_of
from findrl.evaluation import comparison_table
from findrl.paths import CONF_DIR
from findrl.policies.load import Baseline, load_policy
from findrl.train import Setup, evaluate_all, prepare
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger("findrl.evaluate")
register_schemas()


def policy_of(setup: Setup, spec: str) -> nn.Module:
    """A baseline by name, or a HEL policy checkpoint by path, for this run's setup."""
    return load_policy(
        spec,
        setup.task,
        setup.pairs,
        expert_table=setup.expert_table,
        masked=setup.masked,
        seed=int(setup.cfg.seed),
    )


def run(cfg: DictConfig, out: Path) -> dict[str, float]:
    spec = cfg.get("policy")
    if not spec:
        raise ValueError("policy is missing: pass +policy=PATH or +policy=hbatn|expert|random")
    if spec not in list(Baseline):
        # the checkpoint's header and shapes before anything is trained: a wrong file fails
        # in a second, not after the simulator
        task = task_of(cfg)
        load_policy(str(spec), task, list(task.hel_pairs))
    setup = prepare(cfg, out)
    name = spec if spec in list(Baseline) else Path(spec).stem
    result = evaluate_all(setup, {name: policy_of(setup, str(spec))}, int(cfg.seed) + 3)[name]
    atomic_write_text(out / "evaluation.md", comparison_table({name: result}) + "\n")
    atomic_write_text(out / "evaluation.json", json.dumps(result.to_dict(), indent=2))
    log.info("%s: %s", name, result.to_dict())
    return result.to_dict()


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
@hydra_entry("findrl.evaluate")
def main(cfg: DictConfig, out: Path) -> None:
    run(cfg, out)


if __name__ == "__main__":
    main()
