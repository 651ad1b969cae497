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

The move filter. The table alone is no teacher: in the env at error 0.25 it scored a mean
return of -156 (random: -83; success 0.49 vs 0.47) and 0-24 % success against the held-out
personas, for two reasons, both of a deterministic policy meeting a context the corpus does
not show. (1) *Precondition loops*: in states (2, 0, 0) and (0, 2, 0) after ELD's silence the
back-off lands on the overall commonest action, verify_o, which the preconditions forbid
there; a broken precondition has no effect, so the same context comes back and the expert
pays -Z every turn until M (2,796 of its 1,000 episodes' violations). (2) *Answered loops*:
after a verify_l of a location that is not the object's (L = 2) the simulated ELD may say
"yes"; the corpus never shows (reply_y, affirm, (1, 2, 0)), the state's commonest move is
verify_l again, ELD says "yes" again, and so on for 4,153 moves. So the expert takes, per
context, the first move of its ranking (:func:`expert_ranking`: the back-off levels' moves in
order, every usable move once) that

* ``action_mask`` allows (HBATN's rule: never break a precondition);
* is eligible on what HEL observes (:mod:`findrl.envs.eligibility`'s rules 4-6: no
  acknowledge/affirm/negate to an empty ELD move, no wait when ELD acted, no yes/no to a
  request or an acknowledgement; a negate right after HEL's own look reports a finding);
* does not repeat HEL's previous move (``state``'s LAST_HEL) when ELD answered it with nothing
  new (silence, a "yes", an acknowledgement): asking again gets the same answer.

If no move passes, the first allowed one is taken. The raw table stays available as
``filtered=False`` (and :func:`expert_lookup`). At error 0.25 on the default find_study run
the filtered expert scores success 0.93, return -6.1 (HBATN 1.00, -1.5), and 0.89 / -4.4
pooled over the held-out personas (raw table 0.06 / -34.9).

Both read ``hel_state`` (B, 3), ``eld_move`` (B, 2) and ``action_mask`` (B, P) (the expert
also ``state``'s LAST_HEL column), write ``action`` (B,), and are a few ``gather``s per call:
no Python loop over the batch.
"""

from __future__ import annotations

import itertools
from collections import Counter, defaultdict
from collections.abc import Mapping
from typing import ClassVar

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from findrl.corpus.expert_table import ExpertTable
from findrl.envs.find_env import Col
from findrl.task import EldAction, FindTask, HelAction, typical_pairs

#: The fewest corpus moves a context (and each back-off level) needs to decide the expert:
#: fewer, and the next coarser level decides (see the module docstring).
MIN_CONTEXT_ROWS = 8


def expert_ranking(
    table: ExpertTable,
    task: FindTask,
    pairs: list[tuple[str, str]],
    min_rows: int = MIN_CONTEXT_ROWS,
) -> torch.Tensor:
    """A dense ``(n_da, n_eld_actions, 3, 3, 3, K)`` table of pair indices: per context every
    usable HEL action (K of them) once, in the expert's order of preference.

    The order is the back-off's: the context's own actions by count where it holds ``min_rows``
    moves, then those of (ELD's action, HEL's state), then those of the state (each level only
    where it holds ``min_rows`` moves), then the table's overall order, then the actions the
    table never shows (by index); ties go to the lower index. Column 0 is the unmasked choice
    of :func:`expert_lookup`; the policy takes the first column its move filter allows.
    """
    if type(min_rows) is not int or min_rows < 1:
        raise ValueError(f"expert min_rows = {min_rows!r}: expected an integer >= 1")
    n_da, n_ea = len(task.dialogue_acts), len(EldAction)
    first_pair = typical_pairs(pairs)
    usable = sorted(int(a) for a in HelAction if a.name in first_pair)
    by_action_state: dict[tuple[int, ...], Counter[int]] = defaultdict(Counter)
    for ctx, c in table.counts.items():
        by_action_state[ctx[1:]].update(c)
    by_state = table.by_state()
    overall: Counter[int] = Counter()
    for c in by_state.values():
        overall.update(c)

    def ranked(counts: Mapping[int, int] | None, need: int) -> list[int]:
        """The usable actions of ``counts`` by count, where they hold ``need`` moves."""
        kept = {a: n for a, n in (counts or {}).items() if a in usable and n > 0}
        if sum(kept.values()) < need:
            return []
        return sorted(kept, key=lambda a: (-kept[a], a))

    tail = ranked(overall, 1)
    if not tail:
        raise ValueError("the expert table holds no action of this task's HEL inventory")
    tail += [a for a in usable if a not in tail]
    out = torch.empty((n_da, n_ea, 3, 3, 3, len(usable)), dtype=torch.long)
    for s in itertools.product(range(3), repeat=3):
        state_rank = ranked(by_state.get(s), min_rows)
        for ea in range(n_ea):
            action_rank = ranked(by_action_state.get((ea, *s)), min_rows)
            for da in range(n_da):
                order: list[int] = []
                for level in (ranked(table.counts.get((da, ea, *s)), min_rows), action_rank,
                              state_rank, tail):  # fmt: skip
                    order += [a for a in level if a not in order]
                out[(da, ea, *s)] = torch.tensor([first_pair[HelAction(a).name] for a in order])
    return out


def expert_lookup(
    table: ExpertTable,
    task: FindTask,
    pairs: list[tuple[str, str]],
    min_rows: int = MIN_CONTEXT_ROWS,
) -> torch.Tensor:
    """A dense ``(n_da, n_eld_actions, 3, 3, 3)`` table of pair indices: per context the most
    frequent usable action (ties: the lower index), backed off as the module docstring says,
    before any move filter (the first column of :func:`expert_ranking`)."""
    return expert_ranking(table, task, pairs, min_rows)[..., 0].contiguous()


def _isin(x: torch.Tensor, values: tuple[int, ...]) -> torch.Tensor:
    return torch.isin(x, torch.tensor(values, dtype=x.dtype))


#: ELD's moves that ask HEL no yes/no question (as :mod:`findrl.envs.eligibility`).
_NOT_QUESTIONS = (EldAction.give_ot, EldAction.give_l, EldAction.give_ot_l, EldAction.acknowledge)
#: ELD's answers that bring nothing new to HEL's last move: asking it again gets the same.
_NO_NEWS = (EldAction.none, EldAction.affirm, EldAction.acknowledge)
_RESPONSES = (HelAction.acknowledge, HelAction.affirm, HelAction.negate)
_LOOKS = (HelAction.verify_l, HelAction.verify_o)


class CorpusExpertPolicy(TensorDictModuleBase):
    """The corpus expert (see the module docstring).

    ``filtered`` (the default) takes, per context, the first action of
    :func:`expert_ranking` that passes the move filter; ``filtered=False`` is the raw table
    (column 0: the expert before the filter, kept for the measurements that compare them).
    """

    in_keys: ClassVar[list[str]] = ["hel_state", "eld_move", "action_mask", "state"]
    out_keys: ClassVar[list[str]] = ["action"]

    def __init__(
        self,
        table: ExpertTable,
        task: FindTask,
        pairs: list[tuple[str, str]],
        min_rows: int = MIN_CONTEXT_ROWS,
        filtered: bool = True,
    ) -> None:
        super().__init__()
        self.filtered = filtered
        rank = expert_ranking(table, task, pairs, min_rows)
        self.register_buffer("ranking", rank)
        self.register_buffer("lookup", rank[..., 0].contiguous())
        pair_action = torch.tensor([int(HelAction[a]) for a, _ in pairs], dtype=torch.long)
        self.register_buffer("pair_action", pair_action)
        self.silent_da = task.da_index("none") if "none" in task.dialogue_acts else -1

    def _ctx(self, table: torch.Tensor, hel_state: torch.Tensor, eld_move: torch.Tensor):
        s = hel_state
        return table[eld_move[..., 1], eld_move[..., 0], s[..., 0], s[..., 1], s[..., 2]]

    def actions(
        self,
        hel_state: torch.Tensor,
        eld_move: torch.Tensor,
        action_mask: torch.Tensor | None = None,
        last_hel: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """The expert's pair per row. With ``action_mask`` (B, P) and/or ``last_hel`` (B,)
        (HEL's previous action), the move filter of the module docstring applies."""
        if not self.filtered or (action_mask is None and last_hel is None):
            return self._ctx(self.lookup, hel_state, eld_move)
        rank = self._ctx(self.ranking, hel_state, eld_move)  # (B, K) pair indices
        act = self.pair_action[rank]  # (B, K) HEL actions
        eld_act, eld_da = eld_move[..., 0:1], eld_move[..., 1:2]
        allowed = (
            torch.ones_like(rank, dtype=torch.bool)
            if action_mask is None
            else action_mask.gather(-1, rank)
        )
        silent = (eld_act == EldAction.none) & (eld_da == self.silent_da)
        if last_hel is None:
            looked = torch.zeros_like(eld_act, dtype=torch.bool)
        else:
            looked = _isin(last_hel.long().unsqueeze(-1), tuple(int(a) for a in _LOOKS))
        report = (act == HelAction.negate) & looked  # "it's not here" after HEL's own look
        yes_no = (act == HelAction.affirm) | (act == HelAction.negate)
        bad = (
            (_isin(act, tuple(int(a) for a in _RESPONSES)) & silent & ~report)
            | ((act == HelAction.none) & (eld_act != EldAction.none))
            | (yes_no & _isin(eld_act, tuple(int(e) for e in _NOT_QUESTIONS)) & ~report)
        )
        if last_hel is not None:
            no_news = _isin(eld_act, tuple(int(e) for e in _NO_NEWS))
            bad |= (act == last_hel.long().unsqueeze(-1)) & no_news
        # first column passing the filter, else the first allowed, else column 0
        score = allowed.long() + 2 * (allowed & ~bad).long()
        return rank.gather(-1, score.argmax(-1, keepdim=True)).squeeze(-1)

    def label(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The expert's pair for every row of an env tensordict (DAgger's labels)."""
        state = tensordict.get("state", None)
        last = None if state is None else state[..., Col.LAST_HEL]
        return self.actions(
            tensordict.get("hel_state"),
            tensordict.get("eld_move"),
            tensordict.get("action_mask", None),
            last,
        )

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set("action", self.label(tensordict))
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
