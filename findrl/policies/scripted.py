"""Scripted HEL policies as TensorDict modules over :class:`~findrl.envs.FindEnv` data.

* :class:`RandomPolicy`: a uniform draw over HEL's (DA, action) pairs (or the allowed ones).
* :class:`CorpusExpertPolicy`: the corpus expert of the paper's DAgger warm-up: in each context
  (ELD's last DA, ELD's last action, HEL's state) the most frequent HEL action of the corpus'
  human helpers, uttered with its typical DA. A context the corpus never shows falls back to
  the most frequent action for the state alone, then to the table's overall commonest action.
  The table comes from a corpus (:meth:`ExpertTable.from_trials`) or the authors' published
  format (:meth:`ExpertTable.from_rule_data`).

Both read ``hel_state`` (B, 3), ``eld_move`` (B, 2) and ``action_mask`` (B, P), write
``action`` (B,), and are one ``gather`` per call: no Python loop over the batch.
"""

from __future__ import annotations

from typing import ClassVar

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from findrl.corpus.expert_table import ExpertTable
from findrl.task import EldAction, FindTask, HelAction, typical_pairs


def expert_lookup(table: ExpertTable, task: FindTask, pairs: list[tuple[str, str]]) -> torch.Tensor:
    """A dense ``(n_da, n_eld_actions, 3, 3, 3)`` table of pair indices, fallbacks filled in."""
    n_da, n_ea = len(task.dialogue_acts), len(EldAction)
    first_pair = typical_pairs(pairs)
    by_state = table.by_state()
    overall: dict[int, int] = {}
    for c in by_state.values():
        for a, n in c.items():
            overall[a] = overall.get(a, 0) + n

    def best(counts: dict[int, int]) -> int | None:
        usable = {a: n for a, n in counts.items() if HelAction(a).name in first_pair}
        if not usable:
            return None
        return max(sorted(usable), key=lambda a: usable[a])

    default = best(overall)
    if default is None:
        raise ValueError("the expert table holds no action of this task's HEL inventory")
    out = torch.full((n_da, n_ea, 3, 3, 3), -1, dtype=torch.long)
    for ot in range(3):
        for l in range(3):
            for o in range(3):
                state_best = best(dict(by_state.get((ot, l, o), {})))
                a = default if state_best is None else state_best
                out[:, :, ot, l, o] = first_pair[HelAction(a).name]
    for (da, ea, ot, l, o), counts in table.counts.items():
        if 0 <= da < n_da and 0 <= ea < n_ea:
            a = best(dict(counts))
            if a is not None:
                out[da, ea, ot, l, o] = first_pair[HelAction(a).name]
    return out


class CorpusExpertPolicy(TensorDictModuleBase):
    """The corpus expert (see the module docstring)."""

    in_keys: ClassVar[list[str]] = ["hel_state", "eld_move"]
    out_keys: ClassVar[list[str]] = ["action"]

    def __init__(self, table: ExpertTable, task: FindTask, pairs: list[tuple[str, str]]) -> None:
        super().__init__()
        self.register_buffer("lookup", expert_lookup(table, task, pairs))

    def actions(self, hel_state: torch.Tensor, eld_move: torch.Tensor) -> torch.Tensor:
        s = hel_state
        return self.lookup[eld_move[..., 1], eld_move[..., 0], s[..., 0], s[..., 1], s[..., 2]]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set(
            "action", self.actions(tensordict.get("hel_state"), tensordict.get("eld_move"))
        )
        return tensordict


class RandomPolicy(TensorDictModuleBase):
    """Uniform over HEL's pairs; ``masked`` restricts the draw to the allowed ones."""

    in_keys: ClassVar[list[str]] = ["action_mask"]
    out_keys: ClassVar[list[str]] = ["action"]

    def __init__(self, n_pairs: int, masked: bool = False, seed: int = 0) -> None:
        super().__init__()
        self.n_pairs, self.masked = n_pairs, masked
        self.generator = torch.Generator().manual_seed(seed)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        B = tensordict.batch_size
        if not self.masked:  # one draw a row, not one a pair and an argmax (~25x cheaper)
            action = torch.randint(self.n_pairs, B, generator=self.generator)
        else:
            # an allowed pair's u + 1 beats every other pair's u: the argmax is uniform over
            # the allowed pairs (an add, cheaper than a where)
            u = torch.rand(*B, self.n_pairs, generator=self.generator)
            action = u.add_(tensordict.get("action_mask")).argmax(-1)
        tensordict.set("action", action)
        return tensordict
