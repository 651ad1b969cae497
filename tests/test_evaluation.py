from __future__ import annotations

import dataclasses
import functools
import json
import math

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
    participant_table,
    pool,
    selection_score,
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

    def but_return(r: EvalResult) -> EvalResult:
        ci = {k: v for k, v in r.intervals.items() if k != "return"}
        return dataclasses.replace(r, avg_return=0.0, intervals=ci)

    assert but_return(a) == but_return(b)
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


def test_intervals_hold_the_mean_and_match_the_normal_approximation(results):
    for r in results.values():
        d = r.to_dict()
        for key, mean in [
            ("success", r.success_rate),
            ("turns", r.avg_turns),
            ("return", r.avg_return),
            ("non_eligible", r.non_eligible),
            ("precondition_violations", r.precondition_violations),
            *((f"non_eligible/{k}", v) for k, v in r.non_eligible_by_rule.items()),
        ]:
            low, high = r.intervals[key]
            assert low <= mean <= high, (key, low, mean, high)
            assert (d[f"eval/{key}_ci_low"], d[f"eval/{key}_ci_high"]) == (low, high)
    # success is a mean of 0/1 over 300 episodes: the percentile bootstrap is close to
    # p ± 1.96·sqrt(p(1-p)/n) there
    r = results["random"]
    p, n = r.success_rate, r.n_episodes
    half = 1.96 * math.sqrt(p * (1 - p) / n)
    low, high = r.intervals["success"]
    assert low == pytest.approx(p - half, abs=0.015) and high == pytest.approx(p + half, abs=0.015)
    # a per-move rate is a ratio: its interval is the resampled moves over resampled HEL moves
    assert r.intervals["non_eligible"][1] - r.intervals["non_eligible"][0] > 0.01


def test_per_episode_measures_give_the_means(results):
    for r in results.values():
        ep = r.episodes
        assert ep is not None and len(ep) == r.n_episodes == 300
        assert float(ep.success.double().mean()) == r.success_rate
        assert float(ep.returns.mean()) == pytest.approx(r.avg_return)
        moves = float(ep.turns.sum())
        assert float(ep.violations.sum()) / moves == pytest.approx(r.precondition_violations)
        by_rule = ep.non_eligible.sum(0).double() / moves
        assert by_rule.tolist() == pytest.approx(list(r.non_eligible_by_rule.values()))
        rebuilt = EvalResult.from_episodes(ep, r.max_turns, r.seed)
        assert rebuilt == r


def test_pooling_is_the_stratified_concatenation(results, study_task, env):
    a = results["HBATN"]
    b = evaluate_policy(
        env,
        HbatnPolicy(study_task, env.base_env.pairs),
        300,
        20,
        seed=5,
        reference_policies=dict.fromkeys(a.agreement, HbatnPolicy(study_task, env.base_env.pairs)),
    )
    both = pool([a, b])
    assert both.n_episodes == 600 and both.episodes.strata == (300, 300)
    assert both.success_rate == pytest.approx((a.success_rate + b.success_rate) / 2)
    assert both.avg_return == pytest.approx((a.avg_return + b.avg_return) / 2)
    # twice the episodes: a narrower interval than either part's
    width = {
        k: r.intervals["return"][1] - r.intervals["return"][0]
        for k, r in [("a", a), ("both", both)]
    }
    assert width["both"] < width["a"]
    assert pool([a, b]) == both  # seeded
    with pytest.raises(ValueError, match="different reference policies"):
        pool(
            [
                a,
                results["random"],
                evaluate_policy(env, HbatnPolicy(study_task, env.base_env.pairs), 10, 20, seed=1),
            ]
        )
    with pytest.raises(ValueError, match="no results"):
        pool([])


def test_tables_show_intervals_and_rank_by_the_selection_score(results):
    table = comparison_table(results)
    row = table.splitlines()[2]
    r = results["HBATN"]
    lo, hi = r.intervals["success"]
    assert f"{100 * r.success_rate:.1f}% [{100 * lo:.1f}%, {100 * hi:.1f}%]" in row
    lines = participant_table(results).splitlines()
    assert "Rank" in lines[0] and "NE: precondition" in lines[0]
    n_cols = lines[0].count("|")
    assert all(line.count("|") == n_cols for line in lines)
    ranks = {line.split("|")[1].strip(): int(line.split("|")[2]) for line in lines[2:]}
    # rank 1 is the best score; (on the simulator without blind spots the corpus expert's
    # repeated violations score below random)
    assert ranks["HBATN"] == 1
    assert sorted(ranks, key=ranks.get) == sorted(results, key=lambda k: -results[k].score)
    assert r.score == selection_score(r.to_dict()) > results["random"].score
    with pytest.raises(KeyError, match="eval/avg_return"):
        selection_score({"eval/success_rate": 1.0})


def test_cross_evaluation_writes_a_table_per_participant_and_a_pooled_one(
    tmp_path, study_task, study_corpus, study_simulator, study_opening
):
    from findrl.config import compose
    from findrl.experiment import POOLED, Experiment
    from findrl.participants import persona

    cfg = compose(["trainer.eval_episodes=120", "trainer.eval_participants=[corpus,terse]"])
    pairs = list(study_task.hel_pairs)
    table = ExpertTable.from_trials(study_corpus, study_task)
    exp = Experiment(
        cfg, tmp_path, study_task, study_corpus, study_simulator, study_opening, table, pairs
    )

    def policies():
        return {"hbatn": HbatnPolicy(study_task, pairs), "random": RandomPolicy(len(pairs), seed=4)}

    who = {"corpus": None, "terse": persona("terse"), "impatient": persona("impatient")}
    cross = exp.cross_evaluate(policies(), 3, who)
    assert list(cross) == ["corpus", "terse", "impatient", POOLED]
    # the same seeded episodes whatever else was evaluated before (random's generator too)
    alone = exp.cross_evaluate(policies(), 3, {"impatient": who["impatient"]})
    assert alone["impatient"] == cross["impatient"]
    pooled = cross[POOLED]["random"]
    assert pooled.n_episodes == 240 and pooled.episodes.strata == (120, 120)
    assert pooled == pool([cross["terse"]["random"], cross["impatient"]["random"]])
    exp.write_results(cross["corpus"], {"evaluation": 1.0}, cross)
    md = (tmp_path / "results.md").read_text()
    assert "mean return − 1 × non-eligible moves per episode" in md
    assert "### corpus (the neural user simulator, trained on the corpus): the training" in md
    assert "### terse (persona: max_words=2): held out (not seen in training)" in md
    assert "### pooled over the 2 held-out participants (terse, impatient;" in md
    assert md.count("| Policy | Rank | Score | Success |") == 4
    data = json.loads((tmp_path / "results.json").read_text())
    assert list(data["participants"]) == ["corpus", "terse", "impatient", POOLED]
    assert data["participants"]["terse"]["hbatn"] == cross["terse"]["hbatn"].to_dict()
    assert data["results"] == data["participants"]["corpus"]
    assert data["config"]["seed"] == 0 and data["config_unresolved"]["corpus"]["seed"] == "${seed}"


def test_eval_participants_option():
    from findrl.config import compose, group
    from findrl.experiment import eval_participants, training_participant
    from findrl.participants import PERSONAS

    every = eval_participants(compose([]))
    assert list(every) == ["corpus", *PERSONAS] and every["corpus"] is None
    # the training persona comes first, with its configured parameters
    cfg = compose(["participant=terse", "participant.max_words=3", "trainer.eval_participants=all"])
    chosen = eval_participants(cfg)
    assert list(chosen)[:2] == ["terse", "corpus"] and chosen["terse"].max_words == 3
    two = eval_participants(compose(["trainer.eval_participants=[corpus,impatient]"]))
    assert list(two) == ["corpus", "impatient"]
    with pytest.raises(ValueError, match=r"trainer\.eval_participants = \['corpus', 'nobody'\]"):
        group(compose(["trainer.eval_participants=[corpus,nobody]"]), "trainer")
    with pytest.raises(ValueError, match="training runs against one participant"):
        training_participant(compose(["participant=all"]))
