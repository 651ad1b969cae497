"""The corpus expert's move filter (findrl.policies.scripted): preconditions, eligibility, no
repeat of a move ELD answered with nothing new, and what it does in the env."""

from __future__ import annotations

import torch

from findrl.corpus.expert_table import ExpertTable
from findrl.evaluation import evaluate_policy
from findrl.policies import CorpusExpertPolicy, RandomPolicy, expert_ranking
from findrl.task import EldAction, HelAction

from .conftest import make_env


def _table(study_task, rows):
    """rows: (da name, EldAction, state, HelAction, count)."""
    ctxs, acts = [], []
    for da, ea, s, a, n in rows:
        ctxs += [(study_task.da_index(da), int(ea), *s)] * n
        acts += [int(a)] * n
    return ExpertTable.from_rows(ctxs, acts)


def test_ranking_lists_every_usable_action_once_in_backoff_order(study_task):
    pairs = list(study_task.hel_pairs)
    t = _table(
        study_task,
        [
            ("none", EldAction.none, (2, 0, 0), HelAction.verify_o, 20),
            ("none", EldAction.none, (2, 0, 0), HelAction.request_l, 5),
            ("none", EldAction.none, (0, 0, 0), HelAction.request_ot, 30),
        ],
    )
    rank = expert_ranking(t, study_task, pairs)
    row = rank[study_task.da_index("none"), int(EldAction.none), 2, 0, 0].tolist()
    names = [pairs[i][0] for i in row]
    assert names[:3] == ["verify_o", "request_l", "request_ot"]  # context, then overall
    assert len(set(names)) == len(names)  # each action once


def test_filter_masks_preconditions_yes_no_to_requests_and_answered_repeats(study_task):
    pairs = list(study_task.hel_pairs)
    t = _table(
        study_task,
        [
            ("none", EldAction.none, (2, 0, 0), HelAction.verify_o, 20),
            ("none", EldAction.none, (2, 0, 0), HelAction.request_l, 5),
            ("instruct", EldAction.give_ot, (1, 0, 0), HelAction.negate, 20),
            ("instruct", EldAction.give_ot, (1, 0, 0), HelAction.request_l, 10),
            ("reply_y", EldAction.affirm, (1, 2, 0), HelAction.verify_l, 20),
            ("reply_y", EldAction.affirm, (1, 2, 0), HelAction.verify_o, 10),
            ("reply_n", EldAction.negate, (1, 2, 0), HelAction.verify_l, 20),
        ],
    )
    expert = CorpusExpertPolicy(t, study_task, pairs)
    raw = CorpusExpertPolicy(t, study_task, pairs, filtered=False)

    def name(policy, da, ea, s, mask=None, last=None):
        pair = policy.actions(
            torch.tensor([s]),
            torch.tensor([[int(ea), study_task.da_index(da)]]),
            mask,
            None if last is None else torch.tensor([int(last)]),
        )
        return pairs[int(pair)][0]

    no_verify_o = torch.tensor([[a != "verify_o" for a, _ in pairs]])
    # a precondition-breaking first choice: the next allowed one
    assert name(raw, "none", EldAction.none, (2, 0, 0), no_verify_o) == "verify_o"
    assert name(expert, "none", EldAction.none, (2, 0, 0), no_verify_o) == "request_l"
    # a yes/no answer to a request is never the expert's move
    assert name(raw, "instruct", EldAction.give_ot, (1, 0, 0)) == "negate"
    assert name(expert, "instruct", EldAction.give_ot, (1, 0, 0), last=HelAction.none) == (
        "request_l"
    )
    # a move ELD just affirmed is not asked again; after a "no" it may be (a new location)
    assert name(expert, "reply_y", EldAction.affirm, (1, 2, 0), last=HelAction.verify_l) == (
        "verify_o"
    )
    assert name(expert, "reply_n", EldAction.negate, (1, 2, 0), last=HelAction.verify_l) == (
        "verify_l"
    )
    # nothing allowed passes the filter: the first allowed move, never a masked one
    only = torch.tensor([[a == "verify_o" for a, _ in pairs]])
    assert name(expert, "instruct", EldAction.give_ot, (1, 0, 0), only) == "verify_o"


def test_filtered_expert_is_a_sensible_teacher_in_the_env(
    study_task, study_simulator, study_opening, study_corpus
):
    """Error 0.25, penalty preconditions, 512 seeded episodes: the filtered expert breaks no
    precondition, never opens with a yes/no, and beats both the raw table and random on return
    and success (measured: see the thresholds' comment)."""
    env = make_env(study_task, study_simulator, study_opening, batch=512, max_turns=20)
    table = ExpertTable.from_trials(study_corpus, study_task)
    pairs = env.base_env.pairs
    res = {}
    for name, pol in (
        ("expert", CorpusExpertPolicy(table, study_task, pairs)),
        ("raw", CorpusExpertPolicy(table, study_task, pairs, filtered=False)),
        ("random", RandomPolicy(len(pairs), seed=0)),
    ):
        res[name] = evaluate_policy(env, pol, 512, 20, seed=5, n_resamples=0)
    e, raw, rnd = res["expert"], res["raw"], res["random"]
    assert e.to_dict()["eval/precondition_violations"] == 0.0
    assert e.to_dict()["eval/non_eligible/yes_no_to_request"] == 0.0
    assert e.avg_return > max(raw.avg_return, rnd.avg_return) + 20
    assert e.success_rate > max(raw.success_rate, rnd.success_rate)
    # the first move
    env.set_seed(5)
    td = CorpusExpertPolicy(table, study_task, pairs)(env.reset())
    first = env.base_env.pairs_of_action()[td["action"]]
    assert not ((first == HelAction.affirm) | (first == HelAction.negate)).any()
