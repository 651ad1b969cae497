from __future__ import annotations

import functools
import itertools

import pytest
import torch

from findrl.corpus.expert_table import ExpertTable
from findrl.evaluation import evaluate_policy
from findrl.policies import HBATN_RULES, CorpusExpertPolicy, HbatnPolicy, RandomPolicy, Subtask
from findrl.task import EldAction, HelAction

from .conftest import make_env

#: Measured with the fixtures' simulator (100-trial corpus, seed 0), 2048 episodes, M = 20,
#: error 0.25: HBATN 0.98 (5.3 turns), corpus expert 0.64 (11.3), random 0.49 (15.8); at
#: 512 episodes (seed 0) the figures move by about ±0.02.
HBATN_SUCCESS_BOUND = 0.9


def _pairs(task) -> list[tuple[str, str]]:
    return list(task.hel_pairs)  # the env's action space, without building an env


_env = functools.partial(make_env, batch=256)


def _expected_subtask(ot: int, l: int) -> Subtask:
    if ot != 1:
        return Subtask.identify_ot
    return Subtask.identify_l if l != 1 else Subtask.locate_o


def test_every_state_has_a_rule_of_its_subtask(study_task):
    policy = HbatnPolicy(study_task, _pairs(study_task))
    names = {r.name for r in HBATN_RULES}
    for ot, l, o, ea in itertools.product(range(3), range(3), range(3), EldAction):
        ex = policy.explain((ot, l, o), ea)
        assert ex.subtask is _expected_subtask(ot, l), (ot, l, o, ea)
        assert ex.rule in names
        assert ex.action in study_task.hel_action_names


@pytest.mark.parametrize(
    ("state", "eld", "subtask", "rule", "action"),
    [
        ((0, 0, 0), "none", Subtask.identify_ot, "ask_ot", "request_ot"),
        ((2, 0, 0), "give_ot", Subtask.identify_ot, "repair_ot", "request_ot"),
        ((1, 0, 0), "give_ot", Subtask.identify_l, "ask_l", "request_l"),
        ((1, 2, 0), "give_l", Subtask.identify_l, "check_heard_l", "verify_l"),
        ((1, 2, 2), "negate", Subtask.identify_l, "search_other_l", "verify_o"),
        ((1, 1, 0), "give_l", Subtask.locate_o, "check_l", "verify_l"),
        ((1, 1, 0), "affirm", Subtask.locate_o, "show", "verify_o"),
        ((1, 1, 2), "negate", Subtask.locate_o, "show_another", "verify_o"),
        ((1, 1, 1), "none", Subtask.locate_o, "confirm_found", "verify_o"),
    ],
)
def test_explain_names_subtask_rule_and_action(study_task, state, eld, subtask, rule, action):
    ex = HbatnPolicy(study_task, _pairs(study_task)).explain(state, eld)
    assert (ex.subtask, ex.rule, ex.action) == (subtask, rule, action)


def test_actions_use_the_typical_da_and_respect_the_mask(study_task):
    pairs = _pairs(study_task)
    policy = HbatnPolicy(study_task, pairs)
    g = torch.Generator().manual_seed(0)
    B = 4096
    hel_state = torch.randint(0, 3, (B, 3), generator=g)
    eld_move = torch.stack(
        [torch.randint(0, len(EldAction), (B,), generator=g), torch.zeros(B, dtype=torch.long)], 1
    )
    mask = torch.rand(B, len(pairs), generator=g) < 0.5
    # the env never masks actions without preconditions
    free = [i for i, (a, _) in enumerate(pairs) if not study_task.hel_action(a).requires]
    mask[:, free] = True
    a = policy.actions(hel_state, eld_move, mask)
    assert mask.gather(1, a.unsqueeze(1)).all()
    for i in a.unique().tolist():
        name, da = pairs[i]
        assert da == study_task.hel_action(name).das[0]
    # without verify_*, "check the location ELD just named" falls back to asking for it
    no_verify = torch.tensor([not a.startswith("verify") for a, _ in pairs])
    assert policy.explain((1, 1, 0), "give_l", no_verify).action == "request_l"
    assert policy.explain((1, 1, 0), "give_l").action == "verify_l"


def test_rule_table_renders_one_row_per_rule(study_task):
    md = HbatnPolicy(study_task, _pairs(study_task)).to_markdown().splitlines()
    assert len(md) == 2 + len(HBATN_RULES)
    assert all(r.name in md[i + 2] for i, r in enumerate(HBATN_RULES))


@pytest.mark.parametrize("obs", ["paper", "realistic"])
def test_hbatn_never_breaks_a_precondition(study_task, study_simulator, study_opening, obs):
    env = _env(study_task, study_simulator, study_opening, obs=obs)
    policy = HbatnPolicy(study_task, env.base_env.pairs)
    td = env.rollout(25, policy, break_when_any_done=False)
    assert not td["next", "precondition_violation"].any()
    acts = env.base_env.pairs_of_action()[td["action"]]
    assert (acts != HelAction.none).all()  # HEL always answers


def test_hbatn_succeeds_at_error_025(study_task, study_simulator, study_opening, study_corpus):
    env = _env(study_task, study_simulator, study_opening, batch=512)
    pairs = env.base_env.pairs
    expert = CorpusExpertPolicy(
        ExpertTable.from_trials(study_corpus, study_task), study_task, pairs
    )
    res = {
        name: evaluate_policy(env, pol, 512, 20, seed=0)
        for name, pol in [
            ("hbatn", HbatnPolicy(study_task, pairs)),
            ("expert", expert),
            ("random", RandomPolicy(len(pairs), seed=0)),
        ]
    }
    h = res["hbatn"]
    assert h.success_rate >= HBATN_SUCCESS_BOUND
    assert h.success_rate >= res["expert"].success_rate
    assert h.success_rate > res["random"].success_rate + 0.2
    assert 2 <= h.avg_turns <= 20
    assert h.avg_turns < res["expert"].avg_turns
    assert h.precondition_violations == 0.0
