"""One way to name a HEL policy: a baseline by name or a Q-network checkpoint by path.

Used by ``python -m findrl.evaluate +policy=...`` and ``python -m findrl.interact
+policy=...``::

    policy = load_policy("hbatn", task, list(task.hel_pairs))
    policy = load_policy("outputs/2026-12-14/10-00-00/best.pt", task, pairs, masked=True)
"""

from __future__ import annotations

import enum
from pathlib import Path

from torch import nn

from findrl.corpus.expert_table import ExpertTable
from findrl.envs.observation import observation_dim
from findrl.modules.qnet import load_qnet
from findrl.policies.actor import make_actor
from findrl.policies.hbatn import HbatnPolicy
from findrl.policies.scripted import CorpusExpertPolicy, RandomPolicy
from findrl.task import FindTask

__all__ = ["Baseline", "load_policy"]


class Baseline(enum.StrEnum):
    """The policies that need no checkpoint."""

    hbatn = "hbatn"  # the hand-crafted HBATN-style baseline
    expert = "expert"  # the corpus expert (needs the corpus' expert table)
    random = "random"


def load_policy(
    spec: str,
    task: FindTask,
    pairs: list[tuple[str, str]],
    *,
    expert_table: ExpertTable | None = None,
    masked: bool = False,
    seed: int = 0,
) -> nn.Module:
    """A baseline (:class:`Baseline`) by name, or a HEL Q-network checkpoint by path.

    ``masked``: the policy chooses only among the moves ``action_mask`` allows.

    Raises:
        FileNotFoundError: ``spec`` is neither a baseline nor an existing file.
        ValueError: the checkpoint does not fit the task (see :func:`load_qnet`), or
            ``expert`` without an expert table.
    """
    if spec == Baseline.hbatn:
        return HbatnPolicy(task, pairs)
    if spec == Baseline.expert:
        if expert_table is None:
            raise ValueError("policy = 'expert' needs the corpus' expert table")
        return CorpusExpertPolicy(expert_table, task, pairs)
    if spec == Baseline.random:
        return RandomPolicy(len(pairs), masked=masked, seed=seed)
    path = Path(spec)
    if not path.exists():
        raise FileNotFoundError(
            f"policy = {spec!r}: neither a baseline ({', '.join(b.value for b in Baseline)}) "
            "nor an existing checkpoint file"
        )
    net, _ = load_qnet(path, pairs, task.name, observation_dim(len(task.dialogue_acts)))
    return make_actor(net.eval(), len(pairs), masked)
