"""The synthetic ELD speaks every dialogue act its actions allow, in the documented shares, and
the hand-written test and dev sets stay apart from what the classifier trains on."""

from __future__ import annotations

import csv
import random
import re
from collections import Counter

import pytest

from findrl.cli.evaluate_perception import DATA_DIR
from findrl.corpus.calibration import ELD_DA_SHARES, ELD_DA_SHARES_AFTER
from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.corpus.grammar import UtteranceGrammar
from findrl.corpus.source import CorpusConfig, build_corpus
from findrl.task import Speaker

#: Stated bound: per ELD action, the total-variation distance between the DA shares of a large
#: synthetic corpus and :data:`ELD_DA_SHARES` (sampling noise on ~200-1000 moves per action).
SHARE_TV_BOUND = 0.06


def normalise(text: str) -> str:
    """Lower case, punctuation (apostrophes too: "that's" = "thats") gone, whitespace collapsed."""
    return " ".join(re.sub(r"[^\w\s]|_", " ", text.lower().replace("'", "")).split())


def _texts(name: str) -> list[str]:
    with (DATA_DIR / name).open(encoding="utf-8", newline="") as f:
        return [row["text"] for row in csv.DictReader(f, delimiter="\t", quoting=csv.QUOTE_NONE)]


@pytest.fixture(scope="module")
def default_corpus(study_task):
    return build_corpus(study_task, CorpusConfig())


def _eld_pairs(trials) -> Counter:
    return Counter((m.action, m.da) for t in trials for m in t.moves if m.speaker is Speaker.ELD)


def test_default_corpus_has_every_eld_pair_the_task_allows(study_task, default_corpus):
    pairs = _eld_pairs(default_corpus)
    allowed = {(a.name, d) for a in study_task.eld_actions for d in a.das}
    assert allowed - set(pairs) == set()
    # enough of each for a classifier to learn from (none/none is silence: no text)
    spoken = Counter(
        m.da for t in default_corpus for m in t.moves if m.speaker is Speaker.ELD and m.text
    )
    eld_das = {d for a in study_task.eld_actions for d in a.das} - {"none"}
    assert min(spoken[d] for d in eld_das) >= 15, spoken


def test_kitchen_corpus_has_every_eld_pair_too(kitchen_task):
    trials = generate_corpus(kitchen_task, SyntheticCorpusConfig(n_trials=150, seed=0))
    allowed = {(a.name, d) for a in kitchen_task.eld_actions for d in a.das}
    assert allowed - set(_eld_pairs(trials)) == set()


def test_eld_acknowledges_hel_statements_and_actions(default_corpus):
    after = Counter()
    for t in default_corpus:
        for prev, m in zip(t.moves, t.moves[1:], strict=False):
            if m.speaker is Speaker.ELD and m.action == "acknowledge":
                after[prev.action] += 1
    assert set(after) <= {"acknowledge", "negate", "affirm", "none"}
    assert after["acknowledge"] >= 20 and after["negate"] >= 5, after


def test_eld_da_shares_follow_the_documented_table(study_task):
    trials = generate_corpus(
        study_task, SyntheticCorpusConfig(n_trials=1000, seed=3, augment_ratio=0.0)
    )
    by_action: dict[str, Counter] = {}
    for t in trials:
        for prev, m in zip([None, *t.moves], t.moves, strict=False):
            ctx = None if prev is None else (prev.action, m.action)
            if m.speaker is not Speaker.ELD or m.action == "none" or ctx in ELD_DA_SHARES_AFTER:
                continue
            by_action.setdefault(m.action, Counter())[m.da] += 1
    for action, counts in by_action.items():
        shares = ELD_DA_SHARES[action]
        total, norm = sum(counts.values()), sum(shares.values())
        tv = 0.5 * sum(
            abs(counts[d] / total - shares.get(d, 0) / norm) for d in set(counts) | set(shares)
        )
        assert tv <= SHARE_TV_BOUND, (action, tv, counts)
    # and in its context: "where is it?" is answered mostly with a wh-reply
    replies = Counter(
        m.da
        for t in trials
        for prev, m in zip(t.moves, t.moves[1:], strict=False)
        if prev.action == "request_l" and m.action == "give_l"
    )
    assert replies.most_common(1)[0][0] == "reply_w"


@pytest.mark.parametrize(
    ("short", "action", "da"),
    [("okay", "acknowledge", "acknowledge"), ("mm-hmm", "acknowledge", "acknowledge"),
     ("sure", "acknowledge", "acknowledge"), ("go on", "acknowledge", "acknowledge"),
     ("no idea", "none", "reply_w")],
)  # fmt: skip
def test_grammar_covers_the_short_forms_people_use(study_task, short, action, da):
    grammar = UtteranceGrammar(study_task)
    said = {normalise(grammar.realise("ELD", action, da, random.Random(i))) for i in range(400)}
    assert normalise(short) in said


def test_default_corpus_says_okay_as_an_acknowledgement(default_corpus):
    eld = Counter(
        (normalise(m.text), m.da)
        for t in default_corpus
        for m in t.moves
        if m.speaker is Speaker.ELD and m.text
    )
    assert eld[("okay", "acknowledge")] >= 1


HAND_WRITTEN = [
    "eld_utterances_independent.tsv",
    "eld_utterances_dev.tsv",
    "eld_utterances_fresh.tsv",
]


@pytest.mark.parametrize("name", HAND_WRITTEN)
def test_hand_written_sets_never_occur_in_the_training_corpus(default_corpus, name):
    corpus = {normalise(m.text) for t in default_corpus for m in t.moves if m.text.strip()}
    seen = [x for x in _texts(name) if normalise(x) in corpus]
    assert seen == []


def test_test_dev_and_fresh_sets_share_no_utterance():
    sets = {name: {normalise(x) for x in _texts(name)} for name in HAND_WRITTEN}
    for i, a in enumerate(HAND_WRITTEN):
        for b in HAND_WRITTEN[i + 1 :]:
            assert sets[a] & sets[b] == set(), (a, b)


def test_common_set_is_kept_apart_from_the_others():
    # the hand-written lines the training data says too ("yes", "okay") are their own set
    common = {normalise(x) for x in _texts("eld_utterances_common.tsv")}
    for name in HAND_WRITTEN:
        assert common & {normalise(x) for x in _texts(name)} == set()


def test_normalise():
    assert normalise("  Yep,  THAT'S it! ") == "yep thats it"
    assert normalise("mm-hmm.") == "mm hmm"
