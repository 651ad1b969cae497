from __future__ import annotations

import dataclasses
import functools

import pytest
import torch

from findrl.corpus.expert_table import ExpertTable
from findrl.envs import Col
from findrl.evaluation import (
    EvalResult,
    NonEligibleRule,
    comparison_table,
    evaluate_policy,
    non_eligible_rule,
)
from findrl.policies import CorpusExpertPolicy, HbatnPolicy, RandomPolicy
from findrl.task import EldAction, HelAction

from .conftest import make_env

_env = functools.partial(make_env, batch=256)


@pytest.fixture(scope="module")
def env(study_task, study_simulator, study_opening):
    return _env(study_task, study_simulator, study_opening)


@pytest.fixture(scope="module")
def expert(study_task, study_corpus, env):
    table = ExpertTable.from_trials(study_corpus, study_task)
    return CorpusExpertPolicy(table, study_task, env.base_env.pairs)


@pytest.fixture(scope="module")
def results(study_task, env, expert) -> dict[str, EvalResult]:
    """HBATN, the corpus expert and random at error 0.25, each compared to both references."""
    pairs = env.base_env.pairs

    def refs():
        return {"corpus": expert, "HBATN": HbatnPolicy(study_task, pairs)}

    return {
        name: evaluate_policy(env, pol, 300, 20, seed=0, reference_policies=refs())
        for name, pol in [
            ("HBATN", HbatnPolicy(study_task, pairs)),
            ("corpus expert", expert),
            ("random", RandomPolicy(len(pairs), seed=0)),
        ]
    }


def test_same_seed_same_result_other_seed_differs(study_task, env, expert):
    hbatn = HbatnPolicy(study_task, env.base_env.pairs)
    a, b, c = (
        evaluate_policy(env, hbatn, 200, 20, seed=s, reference_policies={"corpus": expert})
        for s in (7, 7, 8)
    )
    assert a == b
    assert a != c


def test_agreement_with_itself_is_one(results):
    assert results["HBATN"].agreement["HBATN"] == 1.0
    assert results["corpus expert"].agreement["corpus"] == 1.0
    assert results["random"].agreement["HBATN"] < 0.5


def test_random_has_more_non_eligible_moves_than_hbatn(results):
    h, r = results["HBATN"], results["random"]
    assert h.non_eligible < 0.01 < r.non_eligible
    assert r.non_eligible == pytest.approx(sum(r.non_eligible_by_rule.values()))
    assert r.non_eligible_by_rule["precondition"] == pytest.approx(r.precondition_violations)


def test_counts_and_conventions(results):
    for r in results.values():
        assert r.n_episodes == 300
        assert r.avg_moves == pytest.approx(2 * r.avg_turns + 1)
        assert 1 <= r.avg_turns <= 20
        assert 0.0 <= r.success_rate <= 1.0
        assert (r.success_rate * 300) == pytest.approx(round(r.success_rate * 300))
        d = r.to_dict()
        assert all(k.startswith("eval/") for k in d)
        assert d["eval/success_rate"] == r.success_rate
        assert {"eval/agreement/corpus", "eval/non_eligible/ignored_move"} <= d.keys()


def test_comparison_table_has_one_row_per_policy(results):
    lines = comparison_table(results).splitlines()
    assert len(lines) == 2 + len(results)
    n_cols = lines[0].count("|")
    assert all(line.count("|") == n_cols for line in lines)
    assert "Int. Man. Acc. vs corpus" in lines[0] and "Success Rate" in lines[0]
    for name, line in zip(results, lines[2:], strict=True):
        assert line.startswith(f"| {name} |")
    assert results["HBATN"].to_markdown("HBATN").count("|") == n_cols


def test_episodes_not_a_multiple_of_the_batch(study_task, env):
    r = evaluate_policy(env, HbatnPolicy(study_task, env.base_env.pairs), 300, 20, seed=1)
    assert r.n_episodes == 300 and r.agreement == {}


def test_cutting_at_max_turns_matches_the_env_limit(
    study_task, study_simulator, study_opening, expert
):
    """Cutting episodes after 5 turns is the env's own M = 5 (up to the failure reward)."""
    short = _env(study_task, study_simulator, study_opening, max_turns=5)
    long = _env(study_task, study_simulator, study_opening, max_turns=20)
    a = evaluate_policy(short, expert, 256, 5, seed=2)
    b = evaluate_policy(long, expert, 256, 5, seed=2)
    assert dataclasses.replace(a, avg_return=0.0) == dataclasses.replace(b, avg_return=0.0)
    assert a.avg_turns <= 5 and a.success_rate < 1.0


def test_non_eligible_rules(study_task, env):
    base = env.base_env
    td = env.reset()
    state = td["state"][:6].clone()
    c = state[:, : len(Col)]
    c[:, Col.HEL_OT] = c[:, Col.TARGET]  # HEL has O_T right
    c[:, Col.HEL_LOC] = -1
    c[:, Col.ELD_ACTION], c[:, Col.ELD_DA] = EldAction.none, study_task.da_index("none")
    c[:, Col.LAST_HEL] = HelAction.request_l
    c[4, Col.LAST_HEL] = HelAction.verify_o
    c[5, Col.ELD_ACTION], c[5, Col.ELD_DA] = EldAction.give_l, study_task.da_index("instruct")
    act = torch.tensor(
        [
            HelAction.verify_o,  # masked below
            HelAction.request_ot,  # O_T already right
            HelAction.request_l,  # HEL has no location: eligible
            HelAction.acknowledge,  # ELD said nothing
            HelAction.negate,  # "it's not here" after HEL's own verify_o: eligible
            HelAction.none,  # ignores ELD's location
        ]
    )
    allowed = torch.tensor([False, True, True, True, True, True])
    rule = non_eligible_rule(state, act, allowed, base.task)
    R = list(NonEligibleRule)
    expected = [
        1 + R.index(NonEligibleRule.precondition),
        1 + R.index(NonEligibleRule.redundant_request_ot),
        0,
        1 + R.index(NonEligibleRule.unprompted_response),
        0,
        1 + R.index(NonEligibleRule.ignored_move),
    ]
    assert rule.tolist() == expected
