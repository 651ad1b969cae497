"""Non-eligible HEL moves: moves that do not make sense given what ELD has said and done.

The paper (§5.3) calls a HEL move *non-eligible* when it "is not consistent with the human's
previous moves", e.g. "Did you say inside the cabinet?" before ELD has said anything about a
location. In simulation the world is known, so the judgement is made on the true state (not on
what HEL observes), and a move is non-eligible when the first of these rules holds
(:class:`NonEligibleRule`, checked in this order; a move counts once, under its first rule):

1. ``precondition`` — it breaks one of the paper's preconditions (verify O_T before ELD uttered
   O_T, verify L before ELD uttered L, verify O before both): the ``action_mask`` forbids it.
2. ``redundant_request_ot`` — request O_T while HEL holds ELD's O_T right (ELD has given it
   and HEL heard it correctly).
3. ``redundant_request_l`` — request L while HEL holds the location ELD has in mind.
4. ``unprompted_response`` — acknowledge, affirm or negate when ELD's last move was empty (no
   action, no DA): there is nothing to respond to. HEL's negate right after its own verify L /
   verify O is eligible: it reports what HEL found ("it's not here").
5. ``ignored_move`` — wait (HEL's ``none``) although ELD's last move was a task action: the
   robot does not answer the human (the paper's *non-understanding*).
6. ``yes_no_to_request`` — affirm or negate when ELD's last move asked no yes/no question of
   HEL: it was a request or an instruction (it gave O_T and/or L, however worded: "can you get
   me the red cup?" asks for a cup, not for a "yes") or an acknowledgement. The same exception
   as rule 4: HEL's negate right after its own verify L / verify O reports what HEL found. This
   is the move learned policies used to exploit the user simulator's blind spot (ELD answered
   a "No" to its request with a location), see :mod:`findrl.modules.counterfactual`; it comes
   last, so the rules before it count exactly what they counted without it.

Re-asking after a mishearing (HEL's value differs from ELD's) is eligible: it is a repair.
"""

from __future__ import annotations

import enum

import torch

from findrl.envs.find_env import N_COLS, Col
from findrl.task import EldAction, FindTask, HelAction


class NonEligibleRule(enum.StrEnum):
    """Why a HEL move is non-eligible (the order is the order of the checks)."""

    precondition = "precondition"
    redundant_request_ot = "redundant_request_ot"
    redundant_request_l = "redundant_request_l"
    unprompted_response = "unprompted_response"
    ignored_move = "ignored_move"
    yes_no_to_request = "yes_no_to_request"


_RESPONSES = (HelAction.acknowledge, HelAction.affirm, HelAction.negate)
#: ELD's moves that ask HEL no yes/no question: requests and instructions, acknowledgements.
_NOT_QUESTIONS = (EldAction.give_ot, EldAction.give_l, EldAction.give_ot_l, EldAction.acknowledge)


def non_eligible_rule(
    state: torch.Tensor,
    hel_action: torch.Tensor,
    allowed: torch.Tensor,
    task: FindTask,
) -> torch.Tensor:
    """For each row, 1 + the index in :class:`NonEligibleRule` of the first rule the move
    breaks, or 0 if it is eligible.

    ``state`` is the env's ``state`` before the move (B, K), ``hel_action`` the move's
    :class:`~findrl.task.HelAction` index (B,), ``allowed`` whether ``action_mask`` allowed the
    chosen pair (B,).
    """
    c = state[..., :N_COLS]
    a = hel_action
    eld_act, eld_da = c[..., Col.ELD_ACTION], c[..., Col.ELD_DA]
    silent_da = task.da_index("none") if "none" in task.dialogue_acts else -1
    eld_silent = (eld_act == EldAction.none) & (eld_da == silent_da)
    hel_ot, hel_loc = c[..., Col.HEL_OT], c[..., Col.HEL_LOC]
    looked = (c[..., Col.LAST_HEL] == HelAction.verify_l) | (
        c[..., Col.LAST_HEL] == HelAction.verify_o
    )
    is_resp = torch.zeros_like(a, dtype=torch.bool)
    for r in _RESPONSES:
        is_resp |= a == r
    yes_no = (a == HelAction.affirm) | (a == HelAction.negate)
    no_question = torch.zeros_like(eld_act, dtype=torch.bool)
    for e in _NOT_QUESTIONS:
        no_question |= eld_act == e
    checks = (
        ~allowed,
        (a == HelAction.request_ot) & (hel_ot >= 0) & (hel_ot == c[..., Col.TARGET]),
        (a == HelAction.request_l) & (hel_loc >= 0) & (hel_loc == c[..., Col.INTENDED]),
        is_resp & eld_silent & ~((a == HelAction.negate) & looked),
        (a == HelAction.none) & (eld_act != EldAction.none),
        yes_no & no_question & ~((a == HelAction.negate) & looked),
    )
    out = torch.zeros_like(a)
    # later rules first, so the first rule that holds is the one left
    for i in reversed(range(len(checks))):
        out = torch.where(checks[i], i + 1, out)
    return out
