"""``python -m findrl.evaluate +policy=PATH|hbatn|expert|random``: evaluate one policy.

The environment is composed from the same config groups as training (task, corpus, simulator,
env, error, preconditions, reward), so a checkpoint is evaluated in the setting it was trained
in by repeating the training overrides; ``simulator.checkpoint=RUN/simulator.pt`` reuses a run's
simulator instead of training the (seeded, identical) one again.

The policy is judged beside HBATN, the corpus expert and a random policy, on the same seeded
episodes, first on the neural user simulator (``corpus``, the participant policies are trained
on), then on each participant of the ``participant`` group (``participant=all``: every
persona) and pooled over those held-out participants; every measure has its 95% bootstrap
interval and the policies are ranked by :func:`~findrl.evaluation.selection_score`. Writes
``evaluation.md`` and ``evaluation.json`` (the layout of a run's ``results.json``) into the
run folder, with agreement against the corpus expert and HBATN.

    python -m findrl.evaluate +policy=outputs/2026-12-14/10-00-00/best.pt
    python -m findrl.evaluate +policy=outputs/2026-12-14/10-00-00/best.pt participant=all
    python -m findrl.evaluate +policy=hbatn error=none
"""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig
from torch import nn

from findrl.cli.entry import hydra_entry, task_of
from findrl.config import register_schemas
from findrl.experiment import Experiment
from findrl.participants import Persona, participants_of
from findrl.participants.config import CORPUS
from findrl.paths import CONF_DIR
from findrl.policies.load import Baseline, load_policy
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger("findrl.evaluate")
register_schemas()


def policy_of(setup: Experiment, spec: str) -> nn.Module:
    """A baseline by name, or a HEL policy checkpoint by path, for this run's setup."""
    return load_policy(
        spec,
        setup.task,
        setup.pairs,
        expert_table=setup.expert_table,
        masked=setup.masked,
        seed=int(setup.cfg.seed),
    )


def participants(cfg: DictConfig) -> dict[str, Persona | None]:
    """``corpus`` (the neural simulator) first, then the ``participant`` group's."""
    return {CORPUS: None, **participants_of(cfg)}


def run(cfg: DictConfig, out: Path) -> dict[str, float]:
    """Evaluate ``cfg.policy`` and the baselines; returns the policy's measures on ``corpus``."""
    spec = cfg.get("policy")
    if not spec:
        raise ValueError("policy is missing: pass +policy=PATH or +policy=hbatn|expert|random")
    if spec not in list(Baseline):
        # the checkpoint's header and shapes before anything is trained: a wrong file fails
        # in a second, not after the simulator
        task = task_of(cfg)
        load_policy(str(spec), task, list(task.hel_pairs))
    setup = Experiment.prepare(cfg, out, participant=(CORPUS, None))
    name = spec if spec in list(Baseline) else Path(spec).stem
    policies = {name: policy_of(setup, str(spec))}
    for b in Baseline:
        policies.setdefault(b.value, policy_of(setup, b.value))
    cross = setup.cross_evaluate(policies, int(cfg.seed) + 3, participants(cfg))
    results = cross[CORPUS]
    title = f"findrl evaluation of {spec}"
    atomic_write_text(out / "evaluation.md", setup.results_markdown(results, cross, title))
    atomic_write_text(out / "evaluation.json", setup.results_json(results, cross))
    log.info("%s: %s", name, results[name].to_dict())
    return results[name].to_dict()


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
@hydra_entry("findrl.evaluate")
def main(cfg: DictConfig, out: Path) -> None:
    run(cfg, out)


if __name__ == "__main__":
    main()
