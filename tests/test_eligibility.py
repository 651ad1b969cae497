"""Non-eligible moves: the yes/no that answers no question (``yes_no_to_request``)."""

from __future__ import annotations

import pytest
import torch

from findrl.envs.find_env import Col
from findrl.evaluation import NonEligibleRule, evaluate_policy, non_eligible_rule
from findrl.policies import HbatnPolicy
from findrl.task import EldAction, HelAction

from .conftest import make_env

R = list(NonEligibleRule)
YES_NO = 1 + R.index(NonEligibleRule.yes_no_to_request)


@pytest.fixture
def env(study_task, study_simulator, study_opening):
    return make_env(study_task, study_simulator, study_opening, batch=64)


def _rule(env, task, rows: list[tuple[EldAction, str, HelAction, HelAction]]) -> list[int]:
    """The rule of each (ELD's last action, its DA, HEL's last action, HEL's move)."""
    state = env.reset()["state"][: len(rows)].clone()
    c = state[:, : len(Col)]
    c[:, Col.HEL_OT] = -1
    c[:, Col.HEL_LOC] = -1
    for i, (eld, da, last_hel, _) in enumerate(rows):
        c[i, Col.ELD_ACTION], c[i, Col.ELD_DA] = eld, task.da_index(da)
        c[i, Col.LAST_HEL] = last_hel
    act = torch.tensor([int(r[3]) for r in rows])
    allowed = torch.ones(len(rows), dtype=torch.bool)
    return non_eligible_rule(state, act, allowed, task).tolist()


def test_yes_or_no_to_a_request_is_flagged(study_task, env):
    rows = [
        (EldAction.give_ot, "instruct", HelAction.none, HelAction.negate),  # "get me the cup" "No"
        (
            EldAction.give_ot,
            "query_yn",
            HelAction.none,
            HelAction.affirm,
        ),  # a request as a question
        (EldAction.give_l, "instruct", HelAction.request_l, HelAction.negate),
        (EldAction.give_ot_l, "explain", HelAction.request_ot, HelAction.affirm),
        (EldAction.acknowledge, "acknowledge", HelAction.affirm, HelAction.affirm),
    ]
    assert _rule(env, study_task, rows) == [YES_NO] * len(rows)


def test_eligible_answers_stay_eligible(study_task, env):
    rows = [
        # "it's not here" after HEL's own look, even after ELD's new location or okay
        (EldAction.give_l, "instruct", HelAction.verify_l, HelAction.negate),
        (EldAction.acknowledge, "acknowledge", HelAction.verify_o, HelAction.negate),
        # answers to a verification answer are not this rule's business
        (EldAction.affirm, "reply_y", HelAction.verify_l, HelAction.affirm),
        (EldAction.negate, "reply_n", HelAction.verify_ot, HelAction.negate),
        # acting on the request, or acknowledging it
        (EldAction.give_ot, "instruct", HelAction.none, HelAction.acknowledge),
        (EldAction.give_ot, "instruct", HelAction.none, HelAction.request_l),
    ]
    assert _rule(env, study_task, rows) == [0] * len(rows)


def test_earlier_rules_keep_their_moves(study_task, env):
    """A yes/no into silence stays ``unprompted_response``: the new rule comes last."""
    rows = [(EldAction.none, "none", HelAction.none, HelAction.affirm)]
    assert _rule(env, study_task, rows) == [1 + R.index(NonEligibleRule.unprompted_response)]


class _NoFirst(torch.nn.Module):
    """HBATN, except that every episode opens with HEL's "No"."""

    def __init__(self, pair: int, then: HbatnPolicy) -> None:
        super().__init__()
        self.pair, self.then = pair, then

    def forward(self, td):
        first = td["state"][:, Col.TURN] == 0
        td = self.then(td)
        td["action"] = torch.where(first, self.pair, td["action"])
        return td


def test_evaluation_counts_the_rule(study_task, env):
    hbatn = HbatnPolicy(study_task, env.base_env.pairs)
    base = evaluate_policy(env, hbatn, 256, 20, seed=2)
    assert base.non_eligible_by_rule[NonEligibleRule.yes_no_to_request.value] == 0.0
    no_first = _NoFirst(env.base_env.pair_index("negate", "reply_n"), hbatn)
    res = evaluate_policy(env, no_first, 256, 20, seed=2)
    share = res.non_eligible_by_rule[NonEligibleRule.yes_no_to_request.value]
    # one flagged move (of avg_turns HEL moves) in each episode that opened with a request
    assert 0.5 / res.avg_turns < share <= 1.0 / res.avg_turns, (share, res.avg_turns)
