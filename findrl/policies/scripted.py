"""Scripted HEL policies as TensorDict modules over :class:`~findrl.envs.FindEnv` data.

* :class:`RandomPolicy`: a uniform draw over HEL's (DA, action) pairs (or the allowed ones).
* :class:`CorpusExpertPolicy`: the corpus expert of the paper's DAgger warm-up: in each context
  (ELD's last DA, ELD's last action, HEL's state) the most frequent HEL action of the corpus'
  human helpers, uttered with its typical DA. A context with fewer than ``min_rows``
  (:data:`MIN_CONTEXT_ROWS`) corpus moves backs off to (ELD's action, HEL's state), then to the
  state alone, then to the table's overall commonest action, each level taken only where it
  holds ``min_rows`` moves. The table comes from a corpus (:meth:`ExpertTable.from_trials`) or
  the authors' published format (:meth:`ExpertTable.from_rule_data`).

  Why the back-off: a context seen a few times says little, yet one odd move there decides the
  expert in every episode that reaches it. With ELD speaking every DA its actions allow, the
  contexts split by DA and such thin ones appear: the default corpus' single move in state
  (1, 2, 2) (a verify_l after a "state_n" negation) made the expert verify a location after
  every negated verify_o, where the older corpus had none and the overall commonest action
  (verify_o) was used; the authors' 3 "negate" moves after a "check" that gives O_T in state
  (1, 0, 0) overrode the 30 "request_l" moves after ELD's other ways of giving O_T there.
  The threshold costs no imitation: on held-out corpus moves (5-fold) the expert's accuracy is
  within 1 point for thresholds 1 to 15 (authors' table 0.807 at 1, 0.798 at 8; a 300-trial
  synthetic corpus 0.651 at 1, 0.652 at 8). Of those near-ties, 8 is taken because it also
  keeps the expert above a random helper in the env at error 0.25, which 5 does not: state
  (1, 2, 1), 5 moves (3 verify_l), then decides verify_l where the showing, verify_o, succeeds.

Both read ``hel_state`` (B, 3), ``eld_move`` (B, 2) and ``action_mask`` (B, P), write
``action`` (B,), and are one ``gather`` per call: no Python loop over the batch.
"""

from __future__ import annotations

import itertools
from collections import Counter, defaultdict
from typing import ClassVar

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from findrl.corpus.expert_table import ExpertTable
from findrl.task import EldAction, FindTask, HelAction, typical_pairs

#: The fewest corpus moves a context (and each back-off level) needs to decide the expert:
#: fewer, and the next coarser level decides (see the module docstring).
MIN_CONTEXT_ROWS = 8


def expert_lookup(
    table: ExpertTable,
    task: FindTask,
    pairs: list[tuple[str, str]],
    min_rows: int = MIN_CONTEXT_ROWS,
) -> torch.Tensor:
    """A dense ``(n_da, n_eld_actions, 3, 3, 3)`` table of pair indices: per context the most
    frequent usable action (ties: the lower index), backed off as the module docstring says."""
    if type(min_rows) is not int or min_rows < 1:
        raise ValueError(f"expert min_rows = {min_rows!r}: expected an integer >= 1")
    n_da, n_ea = len(task.dialogue_acts), len(EldAction)
    first_pair = typical_pairs(pairs)
    usable = {int(a) for a in HelAction if a.name in first_pair}
    by_action_state: dict[tuple[int, ...], Counter[int]] = defaultdict(Counter)
    for ctx, c in table.counts.items():
        by_action_state[ctx[1:]].update(c)
    by_state = table.by_state()
    overall: Counter[int] = Counter()
    for c in by_state.values():
        overall.update(c)

    def best(counts: Counter[int] | None, need: int) -> int | None:
        """The commonest usable action where the counts hold ``need`` usable moves."""
        kept = {a: n for a, n in (counts or {}).items() if a in usable}
        if sum(kept.values()) < need:
            return None
        return max(sorted(kept), key=lambda a: kept[a])

    default = best(overall, 1)  # the last resort takes whatever the table has
    if default is None:
        raise ValueError("the expert table holds no action of this task's HEL inventory")
    out = torch.empty((n_da, n_ea, 3, 3, 3), dtype=torch.long)
    for s in itertools.product(range(3), repeat=3):
        state_best = best(by_state.get(s), min_rows)
        for ea in range(n_ea):
            action_best = best(by_action_state.get((ea, *s)), min_rows)
            for da in range(n_da):
                a = best(table.counts.get((da, ea, *s)), min_rows)
                for choice in (a, action_best, state_best, default):
                    if choice is not None:
                        out[(da, ea, *s)] = first_pair[HelAction(choice).name]
                        break
    return out


class CorpusExpertPolicy(TensorDictModuleBase):
    """The corpus expert (see the module docstring)."""

    in_keys: ClassVar[list[str]] = ["hel_state", "eld_move"]
    out_keys: ClassVar[list[str]] = ["action"]

    def __init__(
        self,
        table: ExpertTable,
        task: FindTask,
        pairs: list[tuple[str, str]],
        min_rows: int = MIN_CONTEXT_ROWS,
    ) -> None:
        super().__init__()
        self.register_buffer("lookup", expert_lookup(table, task, pairs, min_rows))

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
