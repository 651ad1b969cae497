"""A hand-crafted hierarchical HEL policy in the spirit of HBATNs, the paper's baseline.

The paper's baseline interaction manager is the authors' Hierarchical Bipartite
Action-Transition Network (HBATN, its ref. [8968505]): a network built by hand from the
ELDERLY-AT-HOME corpus that models both parties of the Find task at once. The task is split
into subtasks — identify the target's type O_T, identify a location L that may hold it, locate
the object O — and inside each subtask the network's nodes are the two parties' actions, with
transitions from an ELD action to the HEL action that answers it (hence *bipartite*). It is
rule-based and interpretable, and it fails where its builders left out a (DA, state) pair
(the paper's §6: 14 of 455 inputs, 96.92 % accuracy).

:class:`HbatnPolicy` keeps that structure as data:

* **Hierarchy.** The subtask is the first slot of (O_T, L) that is not yet determined and
  matching (:class:`Subtask`); once both are, HEL is in *locate O*.
* **Transitions.** :data:`HBATN_RULES` is a small ordered table: each :class:`Rule` names its
  subtask, the HEL states and ELD actions it applies to, and HEL's answer with fall-backs. The
  first matching rule wins; every (state, ELD action) is covered (checked when the policy is
  built), so unlike the original no input is left without an answer.
* **Preconditions.** A rule's actions are tried in order and the first one ``action_mask``
  allows is taken; every rule ends in an action without preconditions, so the policy never
  breaks one.
* **Realisation.** Each HEL action is uttered with its typical DA (the first of the task's
  ``das``); the env realises the gesture / H-O action.

The rules were written from the Find task's logic and then checked against the simulated
ELD (``findrl`` env, error 0 and 0.25): a few choices follow what the env rewards rather than
a literal reading of the subtask story, and say so in their ``why``:

* *found* (O = 1) answers by showing the object again, not by acknowledging: in the env (and
  in the corpus) a trial ends when ELD affirms an object HEL shows, so acknowledging a found
  object only stalls.
* a rejected location (L = 2 after ELD's negation) is answered by HEL searching a location
  not looked at yet (take out and show), not by asking again: the simulated ELD often stays
  silent when asked for a location it has already given.

Left out of the original: the ELD half of the network (the user simulator plays ELD), the
learned subtask classifier of the authors' follow-up (here the subtask is a function of HEL's
state), ELD's dialogue act (rules key on ELD's action only), role switching, and nested
sub-networks below the three subtasks.

Example::

    policy = HbatnPolicy(task, env.base_env.pairs)
    policy.explain((1, 0, 0), "give_ot")
    # -> Explanation(subtask=<Subtask.identify_l: 'identify_l'>, rule='ask_l', action='request_l')
"""

from __future__ import annotations

import enum
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from findrl.task import EldAction, FindTask, HelAction, typical_pairs

_N_EA = len(EldAction)


class Subtask(enum.StrEnum):
    """The HBATN's subtasks, in the order the task goes through them."""

    identify_ot = "identify_ot"
    identify_l = "identify_l"
    locate_o = "locate_o"


@dataclass(frozen=True)
class Rule:
    """One transition: in ``subtask``, when HEL's (O_T, L, O) is in ``ot`` × ``l`` × ``o`` and
    ELD's last action is in ``eld`` (``None``: any), HEL answers with the first allowed of
    ``actions``."""

    subtask: Subtask
    name: str
    actions: tuple[HelAction, ...]
    why: str
    ot: frozenset[int] = frozenset({0, 1, 2})
    l: frozenset[int] = frozenset({0, 1, 2})
    o: frozenset[int] = frozenset({0, 1, 2})
    eld: frozenset[EldAction] | None = None

    def matches(self, ot: int, l: int, o: int, eld: EldAction) -> bool:
        return (
            ot in self.ot and l in self.l and o in self.o and (self.eld is None or eld in self.eld)
        )


def _s(*v: int) -> frozenset[int]:
    return frozenset(v)


_GIVES_L = frozenset({EldAction.give_l, EldAction.give_ot_l})
_H = HelAction
_ID_OT, _ID_L, _LOC_O = Subtask.identify_ot, Subtask.identify_l, Subtask.locate_o

#: The HBATN's transitions, first match wins. States: 0 undetermined, 1 matches ELD's,
#: 2 differs from ELD's.
HBATN_RULES: tuple[Rule, ...] = (
    # -- identify O_T ------------------------------------------------------------------------
    Rule(_ID_OT, "ask_ot", (_H.request_ot,), "HEL does not know what ELD wants", ot=_s(0)),
    Rule(
        _ID_OT,
        "repair_ot",
        (_H.request_ot,),
        "HEL's O_T differs from ELD's: asking again repairs a mishearing",
        ot=_s(2),
    ),
    # -- identify L (O_T known) -------------------------------------------------------------
    Rule(
        _ID_L,
        "ask_l",
        (_H.request_l,),
        "O_T is known (the request acknowledges it); ask where to look",
        ot=_s(1),
        l=_s(0),
    ),
    Rule(
        _ID_L,
        "check_heard_l",
        (_H.verify_l, _H.request_l),
        "ELD just named a location HEL got wrong: point at / open it, ELD corrects",
        ot=_s(1),
        l=_s(2),
        eld=_GIVES_L,
    ),
    Rule(
        _ID_L,
        "search_other_l",
        (_H.verify_o, _H.request_l),
        "the location was rejected: take an object out of one not searched yet",
        ot=_s(1),
        l=_s(2),
    ),
    # -- locate O (O_T and L known) ---------------------------------------------------------
    Rule(
        _LOC_O,
        "check_l",
        (_H.verify_l, _H.verify_o, _H.request_l),
        "ELD just named the location: point at / open it",
        ot=_s(1),
        l=_s(1),
        o=_s(0),
        eld=_GIVES_L,
    ),
    Rule(
        _LOC_O,
        "show",
        (_H.verify_o, _H.request_l),
        "take an object of the type out of the location and show it",
        ot=_s(1),
        l=_s(1),
        o=_s(0),
    ),
    Rule(
        _LOC_O,
        "show_another",
        (_H.verify_o, _H.request_l),
        "the object shown is not the target: show another",
        ot=_s(1),
        l=_s(1),
        o=_s(2),
    ),
    Rule(
        _LOC_O,
        "confirm_found",
        (_H.verify_o, _H.acknowledge),
        "HEL holds the target: show it again for ELD's confirmation (ELD's yes ends the trial)",
        ot=_s(1),
        l=_s(1),
        o=_s(1),
    ),
)

#: Actions without preconditions, tried after a rule's own (so an answer always exists).
_SAFE = (HelAction.request_ot, HelAction.request_l, HelAction.none)


class Explanation(NamedTuple):
    subtask: Subtask
    rule: str
    action: str


class HbatnPolicy(TensorDictModuleBase):
    """The hierarchical hand-crafted policy (see the module docstring).

    Reads ``hel_state`` (B, 3), ``eld_move`` (B, 2) and, if present, ``action_mask`` (B, P);
    writes ``action`` (B,). The rules are compiled once into a ``(3, 3, 3, n_eld, R)`` table of
    candidate pairs; a call is one gather plus a first-allowed pick, no loop over the batch.
    """

    in_keys: ClassVar[list[str]] = ["hel_state", "eld_move", "action_mask"]
    out_keys: ClassVar[list[str]] = ["action"]

    def __init__(
        self,
        task: FindTask,
        pairs: Sequence[tuple[str, str]],
        rules: Sequence[Rule] = HBATN_RULES,
    ) -> None:
        super().__init__()
        self.task, self.pairs, self.rules = task, list(pairs), tuple(rules)
        # each HEL action's pair: the action with its typical DA (the task's first)
        self._pair_of = {HelAction[a]: i for a, i in typical_pairs(self.pairs).items()}
        if not any(a in self._pair_of for a in _SAFE):
            raise ValueError(f"task '{task.name}' has none of {[a.name for a in _SAFE]}")
        rule_idx = torch.full((3, 3, 3, _N_EA), -1, dtype=torch.long)
        cands: list[list[int]] = [self._candidates(r) for r in self.rules]
        width = max(len(c) for c in cands)
        # pad by repeating the last (precondition-free) candidate
        cand_t = torch.tensor([c + c[-1:] * (width - len(c)) for c in cands], dtype=torch.long)
        for ot, l, o, ea in itertools.product(range(3), range(3), range(3), EldAction):
            hit = next((i for i, r in enumerate(self.rules) if r.matches(ot, l, o, ea)), None)
            if hit is None:
                raise ValueError(
                    f"no HBATN rule covers state ({ot}, {l}, {o}) after ELD's {ea.name}"
                )
            rule_idx[ot, l, o, ea] = hit
        self.register_buffer("rule_lookup", rule_idx)
        self.register_buffer("candidates", cand_t)

    def _candidates(self, rule: Rule) -> list[int]:
        """The rule's actions that exist in the task, then the safe ones, as pair indices."""
        out: list[int] = []
        for a in (*rule.actions, *_SAFE):
            p = self._pair_of.get(a)
            if p is not None and p not in out:
                out.append(p)
        return out

    # -- batched ------------------------------------------------------------------------------
    def rule_index(self, hel_state: torch.Tensor, eld_move: torch.Tensor) -> torch.Tensor:
        """Index into :attr:`rules` of the transition taken for each row, (B,)."""
        s = hel_state
        return self.rule_lookup[s[..., 0], s[..., 1], s[..., 2], eld_move[..., 0]]

    def actions(
        self,
        hel_state: torch.Tensor,
        eld_move: torch.Tensor,
        action_mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """HEL's pair for each row: the rule's first candidate the mask allows."""
        cand = self.candidates[self.rule_index(hel_state, eld_move)]  # (..., R)
        if action_mask is None:
            return cand[..., 0]
        ok = action_mask.gather(-1, cand)
        # the last candidate needs no precondition: use it if nothing else is allowed
        ok[..., -1] = True
        first = ok.long().argmax(-1, keepdim=True)
        return cand.gather(-1, first).squeeze(-1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set(
            "action",
            self.actions(
                tensordict.get("hel_state"),
                tensordict.get("eld_move"),
                tensordict.get("action_mask", None),
            ),
        )
        return tensordict

    # -- inspection ---------------------------------------------------------------------------
    def explain(
        self,
        hel_state: Sequence[int] | torch.Tensor,
        eld_action: EldAction | int | str,
        action_mask: torch.Tensor | None = None,
    ) -> Explanation:
        """The subtask, rule and HEL action (name) for one state and ELD action."""
        ea = EldAction[eld_action] if isinstance(eld_action, str) else EldAction(int(eld_action))
        s = torch.as_tensor(hel_state, dtype=torch.long).reshape(3)
        i = int(self.rule_lookup[s[0], s[1], s[2], ea])
        mask = None if action_mask is None else action_mask.reshape(1, -1)
        pair = int(self.actions(s.unsqueeze(0), torch.tensor([[int(ea), 0]]), mask)[0])
        return Explanation(self.rules[i].subtask, self.rules[i].name, self.pairs[pair][0])

    def to_markdown(self) -> str:
        """The transition table as markdown (subtask, rule, when, HEL answer, why)."""

        def fmt(v: frozenset[int]) -> str:
            return "any" if v == frozenset({0, 1, 2}) else "/".join(map(str, sorted(v)))

        lines = [
            "| Subtask | Rule | O_T | L | O | ELD action | HEL answer | Why |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in self.rules:
            eld = "any" if r.eld is None else "/".join(sorted(a.name for a in r.eld))
            acts = " › ".join(a.name for a in r.actions)
            lines.append(
                f"| {r.subtask.value} | {r.name} | {fmt(r.ot)} | {fmt(r.l)} | {fmt(r.o)} "
                f"| {eld} | {acts} | {r.why} |"
            )
        return "\n".join(lines)
