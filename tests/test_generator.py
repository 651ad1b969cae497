from __future__ import annotations

import pytest

from findrl.corpus.expert_table import ExpertTable, ExpertTableError, per_state_tv, tv_distance
from findrl.corpus.generator import (
    Injection,
    InjectionKind,
    SyntheticCorpusConfig,
    generate_corpus,
    injection_points,
    simulate_trial,
)
from findrl.corpus.io import dumps_trial
from findrl.corpus.schema import check_trial
from findrl.corpus.stats import corpus_stats
from findrl.task import Speaker

from .conftest import RULE_DATA

#: Stated bound: the weighted mean, over the real table's states, of the total-variation
#: distance between the synthetic and the real per-state HEL action distributions.
PER_STATE_TV_BOUND = 0.15
#: Share of the real table's HEL moves in states the synthetic corpus never visits.
UNCOVERED_BOUND = 0.05


@pytest.fixture(scope="module")
def big_corpus(study_task):
    return generate_corpus(
        study_task, SyntheticCorpusConfig(n_trials=600, seed=0, augment_ratio=0.0)
    )


def test_same_seed_same_corpus_byte_for_byte(study_task):
    cfg = SyntheticCorpusConfig(n_trials=30, seed=7)
    a = [dumps_trial(t) for t in generate_corpus(study_task, cfg)]
    b = [dumps_trial(t) for t in generate_corpus(study_task, cfg)]
    assert a == b
    c = [
        dumps_trial(t)
        for t in generate_corpus(study_task, SyntheticCorpusConfig(n_trials=30, seed=8))
    ]
    assert a != c


def test_default_size_is_a_small_real_corpus(study_task):
    trials = generate_corpus(study_task, SyntheticCorpusConfig())
    human = [t for t in trials if not t.augmented]
    assert len(human) == 100 and 140 <= len(trials) <= 160


@pytest.mark.parametrize("task_name", ["find_study", "kitchen"])
def test_every_trial_validates_and_is_a_plausible_dialogue(request, task_name):
    task = request.getfixturevalue("study_task" if task_name == "find_study" else "kitchen_task")
    trials = generate_corpus(task, SyntheticCorpusConfig(n_trials=150, seed=1))
    for t in trials:
        assert check_trial(t.to_dict(), task) == []
        assert t.moves[0].speaker is Speaker.ELD
        # ELD and HEL alternate (ELD's move may be silent)
        assert all(
            m.speaker is (Speaker.ELD if i % 2 == 0 else Speaker.HEL) for i, m in enumerate(t.moves)
        )
    human = [t for t in trials if not t.augmented]
    assert sum(t.success for t in human) / len(human) > 0.85
    stats = corpus_stats(human)
    assert 8 < stats.moves_per_trial < 40


def test_successful_trial_ends_with_the_target_shown_and_affirmed(big_corpus):
    for t in big_corpus:
        if t.success:
            shown = [m for m in t.moves if m.action == "verify_o" and m.o == t.target]
            assert shown and shown[0].belief[2] == 1


def test_utterances_have_real_variety(big_corpus):
    stats = corpus_stats(big_corpus)
    assert len(stats.vocabulary) > 150
    assert len(stats.utterances) > 0.2 * sum(1 for t in big_corpus for m in t.moves if m.text)
    texts = [
        m.text for t in big_corpus for m in t.moves if m.action == "give_ot" and m.da == "instruct"
    ]
    assert len(set(texts)) > 0.5 * len(texts)
    # the same DA is realised differently, and different DAs share words (no giveaway token)
    assert any("mug" in x.lower() for x in texts)
    assert stats.pointing_moves > 0


def test_synthetic_helper_matches_the_real_table_per_state(big_corpus, study_task):
    if not RULE_DATA.exists():
        pytest.skip(f"{RULE_DATA} is absent")
    real = ExpertTable.from_rule_data(RULE_DATA)
    mine = ExpertTable.from_trials(big_corpus, study_task)
    tv = per_state_tv(mine, real)
    assert tv.weighted <= PER_STATE_TV_BOUND, tv.per_state
    assert tv.uncovered <= UNCOVERED_BOUND


def test_rule_data_reader_reads_the_published_format():
    if not RULE_DATA.exists():
        pytest.skip(f"{RULE_DATA} is absent")
    real = ExpertTable.from_rule_data(RULE_DATA)
    assert real.total() == 1455
    by_state = real.by_state()
    assert by_state[(1, 1, 2)][5] == 223  # verify object, as the data README lists
    assert real.most_frequent((1, 1, 0, 0, 0)) is None or isinstance(
        real.most_frequent((1, 1, 0, 0, 0)), int
    )


def test_rule_data_reader_rejects_bad_rows(tmp_path):
    p = tmp_path / "rules.json"
    p.write_text(
        '[{"eld_da": 1, "eld_action": 1, "ot": 1, "l": 0, "o": 0, "hel_action": 6},'
        ' {"eld_da": 1, "eld_action": 1, "ot": 5, "l": 0, "o": 0, "hel_action": 6}]'
    )
    with pytest.raises(ExpertTableError, match=r"row 1: field 'ot' = 5"):
        ExpertTable.from_rule_data(p)
    p.write_text('[{"eld_da": 1}]')
    with pytest.raises(ExpertTableError, match="row 0: field 'eld_action' is missing"):
        ExpertTable.from_rule_data(p)


def test_tv_distance():
    assert tv_distance({1: 1, 2: 1}, {1: 2, 2: 2}) == 0
    assert tv_distance({1: 1}, {2: 5}) == 1
    assert tv_distance({1: 3, 2: 1}, {1: 1, 2: 1}) == pytest.approx(0.25)


# -- augmentation ---------------------------------------------------------------------------
def _first_with(trials, kind):
    for t in trials:
        for inj in injection_points(t):
            if inj.kind is kind:
                return t, inj
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", list(InjectionKind))
def test_augmented_trial_keeps_the_prefix_and_reaches_missing_states(study_task, big_corpus, kind):
    cfg = SyntheticCorpusConfig(n_trials=600, seed=0, augment_ratio=0.0)
    trial, inj = _first_with(big_corpus, kind)
    index = int(trial.id.rsplit("-", 1)[1])
    aug = simulate_trial(study_task, cfg, index, inj)
    assert aug.augmented and aug.id != trial.id
    assert check_trial(aug.to_dict(), study_task) == []
    prefix = inj.at_move
    assert [m.to_dict() for m in aug.moves[:prefix]] == [m.to_dict() for m in trial.moves[:prefix]]
    assert not any(m.augmented for m in aug.moves[:prefix])
    assert all(m.augmented for m in aug.moves[prefix:])
    after = [m.belief for m in aug.moves[prefix:]]
    if kind is InjectionKind.mishear_l:
        assert any(b[1] == 2 for b in after)  # ELD believes HEL has a wrong L
    elif kind is InjectionKind.forget_ot:
        assert aug.moves[prefix].action == "request_ot" and aug.moves[prefix].belief[0] == 0
    else:
        assert any(b[0] == 2 for b in after)  # ELD believes HEL has a wrong O_T


def test_augmentation_covers_states_the_human_trials_lack(study_task):
    cfg = SyntheticCorpusConfig(n_trials=200, seed=2, augment_ratio=1.0)
    trials = generate_corpus(study_task, cfg)
    human = {m.belief for t in trials if not t.augmented for m in t.moves}
    augmented = {m.belief for t in trials if t.augmented for m in t.moves}
    assert augmented - human  # new states
    n_aug = sum(t.augmented for t in trials)
    assert n_aug == 200


def test_injection_at_a_non_give_move_changes_nothing_before_it(study_task):
    cfg = SyntheticCorpusConfig(n_trials=1, seed=0)
    base = simulate_trial(study_task, cfg, 0)
    late = simulate_trial(study_task, cfg, 0, Injection(InjectionKind.mishear_ot, 10_000))
    assert [m.to_dict() for m in late.moves] == [m.to_dict() for m in base.moves]


def test_bad_generator_config_names_the_field():
    with pytest.raises(ValueError, match=r"corpus.p_point = 1.5"):
        SyntheticCorpusConfig(p_point=1.5)
    with pytest.raises(ValueError, match="n_trials"):
        SyntheticCorpusConfig(n_trials=0)
