"""The DA classifier's extra training phrases (findrl/data/da_phrases.yaml)."""

from __future__ import annotations

import csv

import pytest

from findrl.corpus.grammar_data import GrammarDataError
from findrl.paths import DATA_DIR
from findrl.perception.da_phrases import (
    expand_phrases,
    load_phrases,
    phrase_file,
    phrases_digest,
    unused_eld_das,
)
from tests.test_corpus_coverage import HAND_WRITTEN, normalise


def _texts(name: str) -> list[str]:
    with (DATA_DIR / name).open(encoding="utf-8", newline="") as f:
        return [row["text"] for row in csv.DictReader(f, delimiter="\t", quoting=csv.QUOTE_NONE)]


@pytest.fixture(scope="module")
def phrases(study_task):
    groups = load_phrases("builtin", study_task)
    return groups, expand_phrases(groups, study_task, 3, 0)


def test_every_pair_is_allowed_and_every_slotless_da_is_covered(study_task, phrases):
    groups, expanded = phrases
    unused = unused_eld_das(study_task)
    assert unused == ("query_w",)  # find_study's ELD actions never allow a wh-question
    for g in groups:
        # a DA no ELD action allows goes with action none
        assert g.da in study_task.eld_action(g.action).das or (
            g.action == "none" and g.da in unused
        )
        assert set(g.after) <= set(study_task.hel_action_names)
    pairs = {(g.action, g.da) for g in groups}
    assert {("none", d) for d in unused} <= pairs  # the classifier learns every DA
    for action in ("acknowledge", "affirm", "negate", "none"):
        for da in study_task.eld_action(action).das:
            assert (action, da) in pairs
    assert len(expanded) > 1000
    assert all("{" not in t for t, _, _ in expanded)


@pytest.mark.parametrize("name", HAND_WRITTEN)
def test_hand_written_sets_never_occur_among_the_phrases(study_task, phrases, name):
    # every filling of every placeholder, not only the drawn ones
    groups, _ = phrases
    expanded = {normalise(t) for t, _, _ in expand_phrases(groups, study_task, 200, 0)}
    assert [x for x in _texts(name) if normalise(x) in expanded] == []


def test_expansion_is_seeded(study_task, phrases):
    groups, expanded = phrases
    assert expand_phrases(groups, study_task, 3, 0) == expanded
    assert expand_phrases(groups, study_task, 3, 1) != expanded


def test_bad_files_name_file_line_and_key(study_task, tmp_path):
    bad = tmp_path / "p.yaml"
    bad.write_text(
        "groups:\n  - action: affirm\n    da: query_w\n    after: [verify_o]\n    texts: [yes]\n"
    )
    with pytest.raises(GrammarDataError, match=r"p.yaml:3: groups\[0\].da = 'query_w'.*reply_y"):
        load_phrases(str(bad), study_task)
    bad.write_text(
        "groups:\n  - action: affirm\n    da: reply_y\n    after: [verify_x]\n    texts: [yes]\n"
    )
    with pytest.raises(GrammarDataError, match=r"p.yaml:4: groups\[0\].after\[0\].*verify_o"):
        load_phrases(str(bad), study_task)
    bad.write_text(
        "groups:\n  - action: give_l\n    da: instruct\n    after: [none]\n"
        "    texts: ['try the {place}']\n"
    )
    with pytest.raises(GrammarDataError, match=r"p.yaml:5: .*unknown placeholder \{place\}"):
        load_phrases(str(bad), study_task)
    bad.write_text("groups:\n  - action: give_l\n    da: instruct\n    texts: [x]\n")
    with pytest.raises(GrammarDataError, match=r"groups\[0\].after.*missing"):
        load_phrases(str(bad), study_task)
    with pytest.raises(FileNotFoundError, match=r"perception\.da\.phrases = 'nowhere\.yaml'"):
        phrase_file("nowhere.yaml")


def test_digest_follows_the_file(tmp_path):
    p = tmp_path / "p.yaml"
    p.write_text("groups: []\n")
    d = phrases_digest(str(p))
    p.write_text("groups: [] # edited\n")
    assert phrases_digest(str(p)) != d
    assert phrases_digest(None) is None
