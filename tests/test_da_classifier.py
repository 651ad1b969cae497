"""The DA classifier: EDA, synonym sources, training, report, save/load, pretrained path."""

from __future__ import annotations

import json
import random
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
import torch
import yaml

from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.paths import CONF_DIR
from findrl.perception.augment import (
    DEFAULT_STOP_WORDS,
    augment,
    random_deletion,
    random_insertion,
    random_swap,
    synonym_replacement,
)
from findrl.perception.da_classifier import (
    META_FILE,
    DaClassifier,
    DaClassifierConfig,
    DaClassifierLoadError,
    DaContext,
    context_token,
    train_tokenizer,
)
from findrl.perception.da_trainer import (
    DaReport,
    calibration_error,
    fit_temperature,
    negative_log_likelihood,
    score_predictions,
    sentences_from_trials,
    train_da_classifier,
)
from findrl.perception.synonyms import (
    DEFAULT_WORDNET_ROOT,
    CombinedSynonyms,
    TaskLexiconSynonyms,
    WordNetSynonyms,
    WordNetUnavailableError,
    make_synonym_source,
)
from findrl.task import Speaker, load_task, task_from_dict

SENTENCES = [
    "I need the yellow ball, please.",
    "No, not there.",
    "Could you find me the red cup in the cupboard?",
    "Find my green glass, it's in that bottom drawer.",
    "Yes, that's right.",
]
HAS_WORDNET = (Path(DEFAULT_WORDNET_ROOT) / "data.noun").is_file()


class FakeSynonyms:
    """A fixed table: the tests know which words may come in."""

    def __init__(self, table: dict[str, tuple[str, ...]]) -> None:
        self.table = table

    def synonyms(self, word: str) -> tuple[str, ...]:
        return self.table.get(word.lower(), ())


# Small and fast (a few seconds on one core): a 2-layer ALBERT, 6 epochs on 80 trials, a
# fifth of them held out for the test.
# ALBERT alone on the corpus (no phrases, no n-gram half): the ensemble has its own tests.
FAST = dict(
    epochs=6,
    n_aug=2,
    synonyms="task",
    lr=3e-3,
    patience=None,
    test_fraction=0.2,
    phrases=None,
    ngram_weight=0.0,
    # the written sentences alone (the fixtures' streams as before the option); the speech
    # forms: test_speech_forms_join_the_training_sentences
    speech_form=False,
)


@pytest.fixture(scope="module")
def task():
    return load_task("find_study")


@pytest.fixture(scope="module")
def corpus(task):
    return generate_corpus(task, SyntheticCorpusConfig(n_trials=80, seed=0))


@pytest.fixture(scope="module")
def trained(task, corpus):
    torch.set_num_threads(1)
    return train_da_classifier(task, corpus, DaClassifierConfig(**FAST))


@pytest.fixture(scope="module")
def saved(trained, tmp_path_factory):
    clf, _ = trained
    return clf.save(tmp_path_factory.mktemp("da") / "clf")


# ------------------------------------------------------------------------------------------
# EDA
# ------------------------------------------------------------------------------------------
def test_random_deletion_keeps_at_least_one_word():
    rng = random.Random(0)
    for s in SENTENCES:
        words = s.split()
        for _ in range(20):
            out = random_deletion(words, 1.0, rng)
            assert len(out) == 1 and out[0] in words
        assert random_deletion(words, 0.0, rng) == words
        out = random_deletion(words, 0.5, rng)
        assert 1 <= len(out) <= len(words)
        assert all(w in words for w in out)
    assert random_deletion(["Yes."], 1.0, rng) == ["Yes."]


def test_random_swap_keeps_the_multiset_and_moves_words():
    rng = random.Random(1)
    moved = 0
    for s in SENTENCES:
        words = s.split()
        for n in (1, 2, 5):
            out = random_swap(words, n, rng)
            assert Counter(out) == Counter(words)
            moved += out != words
    assert moved > 0
    assert random_swap(["Yes."], 3, rng) == ["Yes."]


def test_synonyms_come_from_the_source_and_stop_words_stay():
    src = FakeSynonyms({"ball": ("sphere",), "no": ("nobelium",), "drawer": ("bottom drawer",)})
    rng = random.Random(0)
    assert synonym_replacement(["No,", "the", "red", "ball?"], 5, rng, src) == [
        "No,",
        "the",
        "red",
        "sphere?",
    ]
    # Without the stop list, "No" is a word like any other (its case is kept).
    assert synonym_replacement(["No,", "the", "red", "ball?"], 5, rng, src, stop_words=())[0] == (
        "Nobelium,"
    )
    assert synonym_replacement(["in", "the", "drawer."], 1, rng, src) == [
        "in",
        "the",
        "bottom",
        "drawer.",
    ]
    for _ in range(10):
        out = random_insertion(["no,", "the", "red", "ball"], 2, rng, src)
        assert Counter(out) - Counter(["no,", "the", "red", "ball"]) == Counter(sphere=2)
    # A sentence without replaceable words is left alone.
    assert random_insertion(["no", "not", "there"], 3, rng, src) == ["no", "not", "there"]
    assert "no" in DEFAULT_STOP_WORDS and "right" in DEFAULT_STOP_WORDS


def test_augment_is_seeded_distinct_and_bounded():
    src = FakeSynonyms({"ball": ("sphere", "orb"), "cup": ("mug",), "need": ("want",)})
    for s in SENTENCES:
        a = augment(s, random.Random(7), n_aug=6, synonyms=src)
        assert a == augment(s, random.Random(7), n_aug=6, synonyms=src)
        assert len(a) <= 6 and s not in a
        assert len({x.lower() for x in a}) == len(a)
    long = SENTENCES[0]
    assert augment(long, random.Random(1), 6, synonyms=src) != augment(
        long, random.Random(2), 6, synonyms=src
    )
    assert len(augment(long, random.Random(0), 6, synonyms=src)) == 6
    # Only deletion on: every output is a sub-sequence of the input.
    for out in augment(long, random.Random(0), 4, 0.0, 0.0, 0.0, 0.3):
        it = iter(long.split())
        assert all(w in it for w in out.split())
    assert augment(long, random.Random(0), 4, 0.0, 0.0, 0.0, 0.0) == []
    assert augment("   ", random.Random(0), 4, synonyms=src) == []
    with pytest.raises(ValueError, match=r"alpha_ri = 1\.5.*\[0, 1\]"):
        augment(long, random.Random(0), 4, alpha_ri=1.5)
    with pytest.raises(ValueError, match="n_aug = -1"):
        augment(long, random.Random(0), -1)


# ------------------------------------------------------------------------------------------
# Synonym sources
# ------------------------------------------------------------------------------------------
def test_task_lexicon_gives_the_room_synonyms(task):
    lex = TaskLexiconSynonyms.from_task(task)
    assert "cup" in lex.synonyms("Mug") and "mug" not in lex.synonyms("mug")
    assert {"cabinet", "closet"} <= set(lex.synonyms("cupboard"))
    assert "bottom drawer" in lex.synonyms("drawer")
    assert lex.synonyms("banana") == ()
    both = CombinedSynonyms(lex, FakeSynonyms({"cup": ("cupful", "mug")}))
    assert both.synonyms("cup")[-1] == "cupful" and both.synonyms("cup").count("mug") == 1


@pytest.mark.skipif(not HAS_WORDNET, reason=f"no WordNet database in {DEFAULT_WORDNET_ROOT}")
def test_wordnet_synonyms_read_the_system_database(task):
    wn = WordNetSynonyms()
    # What WordNet 3.0 really says: no "mug" for "cup".
    assert {"cupful", "loving cup"} <= set(wn.synonyms("cup"))
    assert "cup" not in wn.synonyms("Cup") and "mug" not in wn.synonyms("cup")
    assert wn.synonyms("cupboard") == ("closet",)
    assert "look" in wn.synonyms("looking")  # inflected forms through WordNet's morphy
    assert wn.synonyms("the") == ()
    assert not any("_" in s for w in ("cup", "find", "bring") for s in wn.synonyms(w))
    both = make_synonym_source("both", task)
    assert both.synonyms("cup")[0] == "mug" and "loving cup" in both.synonyms("cup")


def test_missing_wordnet_and_bad_choices_fail_clearly(tmp_path, task):
    with pytest.raises(WordNetUnavailableError, match=rf"{tmp_path}.*data\.noun.*wordnet-base"):
        WordNetSynonyms(tmp_path)
    with pytest.raises(ValueError, match=r"'thesaurus'.*wordnet, task, both, none"):
        make_synonym_source("thesaurus", task)
    with pytest.raises(ValueError, match="needs the task"):
        make_synonym_source("task")
    assert make_synonym_source("none").synonyms("cup") == ()


# ------------------------------------------------------------------------------------------
# Config
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"synonyms": "thesaurus"}, r"synonyms = 'thesaurus'.*wordnet, task, both, none"),
        ({"speakers": ["BOB"]}, r"speakers = \['BOB'\].*ELD, HEL"),
        ({"speakers": "ELD"}, r"speakers = 'ELD'.*a list"),
        ({"test_fraction": 0.0}, r"test_fraction = 0\.0"),
        ({"val_fraction": 0.5, "test_fraction": 0.5}, "must leave trials"),
        ({"hidden_size": 130}, r"hidden_size = 130.*num_attention_heads = 4"),
        ({"epochs": 0}, r"epochs = 0.*>= 1"),
        ({"p_rd": 2.0}, r"p_rd = 2\.0.*\[0, 1\]"),
        ({"model_name_or_path": " "}, "model_name_or_path"),
        ({"context": "history"}, r"context = 'history': allowed: none, previous_hel"),
        ({"min_confidence": 1.0}, r"min_confidence = 1\.0: expected a probability in \[0, 1\)"),
        ({"calibrate": "yes"}, r"calibrate = 'yes': expected true or false"),
        ({"speech_form": 1}, r"speech_form = 1: expected true or false"),
        ({"class_balance": -0.5}, r"class_balance = -0\.5: expected a rate in \[0, 1\]"),
        ({"context_dropout": 1.5}, r"context_dropout = 1\.5: expected a rate in \[0, 1\]"),
        ({"ngram_weight": 1.5}, r"ngram_weight = 1\.5: expected a rate in \[0, 1\]"),
        ({"ngram_l2": -1}, r"ngram_l2 = -1: expected a number >= 0"),
        ({"ngram_steps": 0}, r"ngram_steps = 0: expected an integer >= 1"),
        ({"phrases": " "}, r"phrases = ' ': expected 'builtin', a YAML file or null"),
        ({"phrase_fills": 0}, r"phrase_fills = 0: expected an integer >= 1"),
    ],
)
def test_config_rejects_bad_values(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        DaClassifierConfig(**kwargs)


def test_config_round_trips_through_a_dict():
    cfg = DaClassifierConfig(speakers=["HEL", "ELD"], synonyms="wordnet")
    assert cfg.speakers == (Speaker.HEL, Speaker.ELD)
    assert DaClassifierConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    assert len(cfg.to_dict()["phrases_digest"]) == 16  # a cached classifier's key follows the file
    assert DaClassifierConfig(phrases=None).to_dict()["phrases_digest"] is None
    with pytest.raises(ValueError, match=r"perception\.da\.epoch: unknown key; allowed: .*epochs"):
        DaClassifierConfig.from_dict({"epoch": 3})


# ------------------------------------------------------------------------------------------
# Data
# ------------------------------------------------------------------------------------------
def test_sentences_are_the_chosen_speakers_spoken_moves(task, corpus):
    eld = sentences_from_trials(task, corpus, DaClassifierConfig())
    both = sentences_from_trials(task, corpus, DaClassifierConfig(speakers=["ELD", "HEL"]))
    assert eld and all(corpus[s.trial].moves[s.move].speaker is Speaker.ELD for s in eld)
    assert len(both) > len(eld) and all(s.text.strip() and s.da != "none" for s in both)
    # Of an augmented trial only the moves after the injection (the rest repeat its source).
    aug = [s for s in eld if corpus[s.trial].augmented]
    assert aug and all(corpus[s.trial].moves[s.move].augmented for s in aug)
    plain = sentences_from_trials(task, corpus, DaClassifierConfig(use_augmented_trials=False))
    assert len(plain) == len(eld) - len(aug)

    bad = [corpus[0]]
    bad[0] = type(corpus[0])(**{**corpus[0].__dict__, "moves": list(corpus[0].moves)})
    first = bad[0].moves[0]
    bad[0].moves[0] = type(first)(**{**first.__dict__, "da": "greet"})
    with pytest.raises(ValueError, match=r"moves\[0\]\.da' = 'greet'.*allowed: none, instruct"):
        sentences_from_trials(task, bad, DaClassifierConfig())


def test_score_predictions_counts_right():
    labels = ["none", "a", "b", "c"]
    acc, per_da, confusion, used = score_predictions(
        labels, ["a", "a", "b", "b"], ["a", "b", "b", "c"]
    )
    assert acc == 0.5 and used == ["a", "b", "c"]
    assert confusion == [[1, 1, 0], [0, 1, 1], [0, 0, 0]]
    assert per_da["a"].precision == 1.0 and per_da["a"].recall == 0.5
    assert per_da["b"].precision == 0.5 and per_da["b"].support == 2
    assert per_da["c"].precision == 0.0 and per_da["c"].recall is None
    with pytest.raises(ValueError, match="same length"):
        score_predictions(labels, ["a"], [])


# ------------------------------------------------------------------------------------------
# Training and the report
# ------------------------------------------------------------------------------------------
def test_training_beats_the_majority_baseline(trained):
    _, report = trained
    assert report.test_accuracy >= report.majority_accuracy + 0.25
    assert report.test_accuracy >= 0.65
    s = report.sizes
    assert s["sentences_augmented"] > s["sentences_train"]  # n_aug=2 per distinct sentence
    assert sum(map(sum, report.confusion)) == s["sentences_test"]
    assert sum(sc.support for sc in report.per_da.values()) == s["sentences_test"]
    assert report.epochs_run == 6 and 1 <= report.best_epoch <= 6
    assert report.val_accuracy == max(h["val_accuracy"] for h in report.history)
    assert all(h["sentences_per_s"] > 0 for h in report.history)


def test_report_writes_json_and_markdown(trained, tmp_path):
    _, report = trained
    text = report.to_json(tmp_path / "r.json")
    assert json.loads(text)["test_accuracy"] == report.test_accuracy
    assert DaReport.read_json(tmp_path / "r.json") == report
    md = report.to_markdown(tmp_path / "r.md")
    assert (tmp_path / "r.md").read_text() == md
    assert f"Test accuracy **{100 * report.test_accuracy:.1f}%**" in md
    assert "| reply_y |" in md and "gold \\ predicted" in md
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "r.md"]  # no temp files


def test_predict_handles_silence_and_agrees_across_calls(trained, task, corpus):
    clf, _ = trained
    texts = [s.text for s in sentences_from_trials(task, corpus, clf.config)][:40]
    batch = clf.predict_batch(texts)
    assert batch == [clf.predict(t) for t in texts]
    for t in texts[:5]:
        proba = clf.predict_proba(t)
        assert list(proba) == list(task.dialogue_acts)
        assert abs(sum(proba.values()) - 1.0) < 1e-5
        assert max(proba, key=proba.get) == clf.predict(t)
    # A move without speech has DA "none" (the corpus' convention).
    assert clf.predict("") == "none" and clf.predict(" \n") == "none"
    assert clf.predict_proba("")["none"] == 1.0
    assert clf.predict_batch(["", texts[0]]) == ["none", batch[0]]
    with pytest.raises(ValueError, match=r"texts\[1\] = '  '.*predict\(\) answers 'none'"):
        clf.logits([texts[0], "  "])
    with pytest.raises(TypeError, match=r"texts\[0\] = 3: expected a string"):
        clf.predict(3)  # type: ignore[arg-type]


def test_save_load_round_trip_is_identical(trained, saved, task, corpus):
    clf, _ = trained
    meta = json.loads((saved / META_FILE).read_text())
    assert meta["labels"] == list(task.dialogue_acts)
    assert all((saved / f).is_file() for f in meta["files"])
    back = DaClassifier.load(saved, task)
    texts = [s.text for s in sentences_from_trials(task, corpus, clf.config)]
    assert back.predict_batch(texts) == clf.predict_batch(texts)
    assert torch.equal(back.logits(texts), clf.logits(texts))
    assert back.config == clf.config and back.labels == clf.labels
    # Saving again replaces the folder and leaves no temporary folders beside it.
    back.save(saved)
    assert sorted(p.name for p in saved.parent.iterdir()) == ["clf"]
    assert torch.equal(DaClassifier.load(saved).logits(texts[:8]), clf.logits(texts[:8]))


def test_load_fails_clearly(saved, task, tmp_path):
    import shutil

    with pytest.raises(FileNotFoundError, match="does not exist"):
        DaClassifier.load(tmp_path / "nothing")
    broken = tmp_path / "broken"
    shutil.copytree(saved, broken)
    (broken / "model.safetensors").unlink()
    with pytest.raises(FileNotFoundError, match=r"lacks model\.safetensors; a saved classifier"):
        DaClassifier.load(broken)
    shutil.copytree(saved, tmp_path / "nometa")
    (tmp_path / "nometa" / META_FILE).unlink()
    with pytest.raises(FileNotFoundError, match=rf"lacks {META_FILE}"):
        DaClassifier.load(tmp_path / "nometa")

    raw = yaml.safe_load((CONF_DIR / "task" / "find_study.yaml").read_text())
    raw["dialogue_acts"] = [*raw["dialogue_acts"], "greet"]
    other = task_from_dict(raw, source="other.yaml")
    with pytest.raises(DaClassifierLoadError, match=r"field 'labels'.*dialogue acts are .*greet"):
        DaClassifier.load(saved, other)

    shutil.copytree(saved, tmp_path / "relabel")
    meta_path = tmp_path / "relabel" / META_FILE
    meta = json.loads(meta_path.read_text())
    meta["labels"] = list(reversed(meta["labels"]))
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(DaClassifierLoadError, match=r"field 'id2label'.*differ"):
        DaClassifier.load(tmp_path / "relabel")
    meta_path.write_text("{not json")
    with pytest.raises(DaClassifierLoadError, match=r"field '<json>'.*not valid JSON"):
        DaClassifier.load(tmp_path / "relabel")


@pytest.mark.parametrize("context", ["none", "previous_hel"])
def test_seeded_training_repeats_exactly(task, context):
    trials = generate_corpus(task, SyntheticCorpusConfig(n_trials=20, seed=3))
    cfg = dict(FAST, epochs=1, n_aug=1, num_hidden_layers=1, context=context)

    def train(seed: int) -> DaClassifier:
        return train_da_classifier(task, trials, DaClassifierConfig(**cfg, seed=seed))[0]

    a, b, c = train(0), train(0), train(1)
    assert a.tokenizer.get_vocab() == b.tokenizer.get_vocab()
    wa, wb, wc = (x.model.state_dict() for x in (a, b, c))
    assert wa.keys() == wb.keys()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert not all(torch.equal(wa[k], wc[k]) for k in wa if wa[k].shape == wc[k].shape)
    assert a.temperature == b.temperature


# ------------------------------------------------------------------------------------------
# Context and calibration
# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def with_context(task, corpus):
    torch.set_num_threads(1)
    cfg = dict(FAST, n_aug=0, num_hidden_layers=1, context="previous_hel")
    return train_da_classifier(task, corpus, DaClassifierConfig(**cfg))


def test_sentences_carry_hels_previous_action(task, corpus):
    sentences = sentences_from_trials(task, corpus, DaClassifierConfig())
    for s in sentences[:200]:
        before = [m for m in corpus[s.trial].moves[: s.move] if m.speaker is Speaker.HEL]
        assert s.previous_hel == (before[-1].action if before else "none")
    after = Counter(s.previous_hel for s in sentences)
    assert after["none"] and after["verify_o"] and after["request_l"]


def test_the_context_option_changes_the_input_and_round_trips(
    trained, with_context, task, corpus, tmp_path
):
    plain, _ = trained
    clf, report = with_context
    assert clf.context is DaContext.previous_hel and plain.context is DaContext.none
    assert clf.context_actions == task.hel_action_names
    # the sentence alone for the paper's classifier; the context token before it otherwise
    assert plain.model_input("yes", "verify_o") == "yes"
    assert clf.model_input("yes", "verify_o") == "[after_verify_o] yes"
    assert clf.model_input("yes", None) == f"{context_token('none')} yes"
    ids = clf.tokenizer(clf.model_input("Yes", "verify_o"))["input_ids"]
    token_id = clf.tokenizer.convert_tokens_to_ids("[after_verify_o]")
    assert ids[1] == token_id and token_id != clf.tokenizer.unk_token_id
    assert all(context_token(a) not in plain.tokenizer.get_vocab() for a in task.hel_action_names)
    # the same words after different HEL moves are different inputs
    z = clf.logits(["yes", "yes", "the red cup"], ["verify_o", "request_ot", "request_ot"])
    assert not torch.equal(z[0], z[1])
    with pytest.raises(ValueError, match=r"previous_hel = 'dance'.*allowed: none, request_ot"):
        clf.predict("yes", "dance")
    with pytest.raises(ValueError, match="one per text"):
        clf.predict_batch(["yes", "no"], ["verify_o"])
    # the held-out report reads each sentence with its context
    assert report.test_accuracy >= report.majority_accuracy + 0.25
    back = DaClassifier.load(clf.save(tmp_path / "ctx"), task)
    assert back.config.context is DaContext.previous_hel
    assert back.context_actions == clf.context_actions and back.temperature == clf.temperature
    sents = sentences_from_trials(task, corpus, clf.config)[:40]
    texts, prev = [s.text for s in sents], [s.previous_hel for s in sents]
    assert torch.equal(back.logits(texts, prev), clf.logits(texts, prev))
    assert back.predict_batch(texts, prev) == clf.predict_batch(texts, prev)


def test_temperature_scaling_fits_an_overconfident_model():
    """Logits 4 times too sharp: the fitted T is about 4, and on a fresh sample of the same
    model the NLL and the ECE fall."""
    g = torch.Generator().manual_seed(0)

    def sample(n: int) -> tuple[torch.Tensor, torch.Tensor]:
        true = torch.randn(n, 5, generator=g) * 1.5
        y = torch.multinomial(torch.softmax(true, -1), 1, generator=g).squeeze(1)
        return true * 4.0, y

    fit_z, fit_y = sample(3000)
    t = fit_temperature(fit_z, fit_y)
    assert 3.5 < t < 4.5
    z, y = sample(3000)
    before, after = torch.softmax(z, -1), torch.softmax(z / t, -1)
    assert negative_log_likelihood(after, y) < negative_log_likelihood(before, y) - 0.1
    assert calibration_error(after, y) < 0.03 < 0.1 < calibration_error(before, y)
    with pytest.raises(ValueError, match=r"logits \(3, 5\) and targets \(2,\)"):
        fit_temperature(z[:3], y[:2])


def test_training_calibrates_on_the_validation_split(trained, task, corpus):
    clf, report = trained
    c = report.calibration
    assert c is not None and c.temperature == clf.temperature != 1.0
    # fitted there: never worse on the validation split; better on the held-out test split
    assert c.val_nll_after <= c.val_nll_before
    assert c.test_nll_after < c.test_nll_before and c.test_ece_after < c.test_ece_before
    t = "Is it in the drawer?"
    expected = torch.softmax(clf.logits([t])[0] / clf.temperature, -1)
    assert torch.allclose(torch.tensor(list(clf.predict_proba(t).values())), expected)
    assert "Temperature scaling: T = " in report.to_markdown()
    uncalibrated = train_da_classifier(
        task, corpus, DaClassifierConfig(**dict(FAST, epochs=1), calibrate=False)
    )
    assert uncalibrated[0].temperature == 1.0 and uncalibrated[1].calibration is None


def test_fine_tunes_a_local_pretrained_albert(task, corpus, tmp_path):
    from transformers import AlbertConfig, AlbertModel

    texts = [s.text for s in sentences_from_trials(task, corpus, DaClassifierConfig())]
    tokenizer = train_tokenizer(texts, vocab_size=500, max_length=48)
    torch.manual_seed(0)
    base = AlbertModel(
        AlbertConfig(
            vocab_size=len(tokenizer),
            embedding_size=32,
            hidden_size=64,
            num_hidden_layers=1,
            num_attention_heads=2,
            intermediate_size=128,
            max_position_embeddings=64,
            pad_token_id=tokenizer.pad_token_id,
        )
    )
    folder = tmp_path / "tiny-albert"
    base.save_pretrained(folder)
    tokenizer.save_pretrained(folder)

    cfg = DaClassifierConfig(**dict(FAST, epochs=6), model_name_or_path=str(folder))
    fresh = DaClassifier.create(cfg, task.dialogue_acts)
    assert fresh.model.config.num_labels == len(task.dialogue_acts)
    assert torch.equal(  # the pretrained weights were loaded, not drawn anew
        fresh.model.albert.embeddings.word_embeddings.weight,
        base.embeddings.word_embeddings.weight,
    )
    clf, report = train_da_classifier(task, corpus, cfg)
    assert clf.model.config.hidden_size == 64  # the pretrained model's size, not the config's
    assert report.test_accuracy > report.majority_accuracy
    back = DaClassifier.load(clf.save(tmp_path / "tuned"), task)
    assert torch.equal(back.logits(texts[:16]), clf.logits(texts[:16]))

    with pytest.raises(FileNotFoundError, match=r"model_name_or_path = '.*nowhere'.*local"):
        DaClassifier.create(
            DaClassifierConfig(model_name_or_path=str(tmp_path / "nowhere")), task.dialogue_acts
        )


def test_package_import_does_not_load_transformers():
    code = (
        "import sys, findrl.perception as p\n"
        "from findrl.perception import DaClassifierConfig, augment\n"
        "assert 'transformers' not in sys.modules and 'nltk' not in sys.modules\n"
        "assert set(p.__all__) == set(p._EXPORTS)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.slow
def test_default_corpus_reaches_high_accuracy(task):
    """The paper's setting at the default synthetic corpus (100 trials, seed 0)."""
    torch.set_num_threads(1)
    trials = generate_corpus(task, SyntheticCorpusConfig(n_trials=100, seed=0))
    _, report = train_da_classifier(task, trials, DaClassifierConfig())
    assert report.test_accuracy >= 0.8
    assert report.test_accuracy >= report.majority_accuracy + 0.4


# ------------------------------------------------------------------------------------------
# The ensemble: n-gram model and phrases
# ------------------------------------------------------------------------------------------
def test_ngram_features_read_words_characters_and_context():
    from findrl.perception.ngram import features, split_context

    f = features("Is it in the cabnet?", "verify_l")
    assert {"w:is", "first:is", "last:cabnet", "has:?", "c3:^ca", "ctx:verify_l"} <= set(f)
    assert "ctx:verify_l|first:is" in f
    assert not any(x.startswith("ctx:") for x in features("is it in the cabnet?"))
    assert split_context("[after_verify_o] yes") == ("yes", "verify_o")
    assert split_context("yes") == ("yes", None)


def test_ngram_model_learns_is_deterministic_and_round_trips(tmp_path):
    from findrl.perception.ngram import NgramDaModel

    texts = ["yes", "yeah sure", "no", "nope not that", "[after_verify_o] okay", "okay"]
    y = [0, 0, 1, 1, 0, 2]
    a = NgramDaModel.fit(texts, y, 3, steps=100)
    b = NgramDaModel.fit(texts, y, 3, steps=100)
    assert torch.equal(a.weight, b.weight)
    assert a.logits(["yess", "nope"]).argmax(-1).tolist() == [0, 1]
    assert a.logits(["[after_verify_o] okay", "okay"]).argmax(-1).tolist() == [0, 2]
    a.save(tmp_path / "m.pt")
    c = NgramDaModel.load(tmp_path / "m.pt")
    assert torch.equal(c.logits(texts), a.logits(texts))
    torch.save({"weight": a.weight}, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match=r"bad\.pt: expected an n-gram model"):
        NgramDaModel.load(tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="3 inputs and 2 targets"):
        NgramDaModel.fit(texts[:3], y[:2], 3)


@pytest.fixture(scope="module")
def ensemble(task, corpus, tmp_path_factory):
    torch.set_num_threads(1)
    phrases = tmp_path_factory.mktemp("phrases") / "p.yaml"
    phrases.write_text(
        "groups:\n"
        "  - {action: acknowledge, da: acknowledge, after: [acknowledge, negate],\n"
        "     texts: [mm okay, ah alright, gotcha]}\n"
        "  - {action: negate, da: clarify, after: [verify_o], texts: ['no, a different {kind}']}\n"
    )
    cfg = dict(FAST, epochs=2, n_aug=0, num_hidden_layers=1, ngram_weight=0.9)
    cfg["phrases"] = str(phrases)
    return train_da_classifier(task, corpus, DaClassifierConfig(**cfg))


def test_the_ensemble_mixes_albert_and_ngram_and_round_trips(ensemble, task, tmp_path):
    from findrl.perception.da_classifier import NGRAM_FILE

    clf, report = ensemble
    assert clf.ngram is not None
    assert report.sizes["sentences_train"] > 0
    texts = ["yes", "no, a different mug", "gotcha"]
    inputs = clf._inputs(texts, None)
    mixed = 0.1 * clf.albert_logits(inputs).log_softmax(-1) + 0.9 * clf.ngram.logits(
        inputs
    ).log_softmax(-1)
    assert torch.allclose(clf.logits(texts), mixed, atol=1e-5)
    folder = clf.save(tmp_path / "ens")
    assert (folder / NGRAM_FILE).is_file()
    back = DaClassifier.load(folder, task)
    assert torch.allclose(back.proba(texts), clf.proba(texts))
    (folder / NGRAM_FILE).write_bytes(b"junk")
    with pytest.raises(DaClassifierLoadError, match=NGRAM_FILE):
        DaClassifier.load(folder, task)
    (folder / NGRAM_FILE).unlink()
    with pytest.raises(FileNotFoundError, match=NGRAM_FILE):
        DaClassifier.load(folder, task)


def test_phrases_are_training_sentences_of_the_classifier_only(task, corpus, ensemble):
    from findrl.perception.da_trainer import training_data

    clf, _ = ensemble
    data = training_data(task, corpus, clf.config)
    said = {(s.text, s.da, s.previous_hel) for s in data.phrases}
    assert ("gotcha", "acknowledge", "negate") in said
    assert any(t.startswith("no, a different ") and d == "clarify" for t, d, _ in said)
    assert len(data.phrases) == 3 * 2 + 3  # each after each context; the kind filled 3 times
    assert all(s.trial == -1 for s in data.phrases)
    # perception does not take the phrases' words for unknown words
    assert {"gotcha", "alright", "different"} <= clf.known_words
    assert "gotcha" not in {w for t in corpus for m in t.moves for w in m.text.lower().split()}
    assert len(data.texts) == len(data.train) + len(data.phrases)
    plain = training_data(task, corpus, DaClassifierConfig(**FAST))
    assert plain.phrases == [] and plain.train == data.train  # the split is the same


def test_a_format_2_folder_loads_as_albert_alone(saved, task, tmp_path):
    import shutil

    old = tmp_path / "old"
    shutil.copytree(saved, old)
    meta = json.loads((old / META_FILE).read_text())
    meta["format"] = 2
    for k in (
        "ngram_weight",
        "ngram_l2",
        "ngram_steps",
        "phrases",
        "phrase_fills",
        "phrases_digest",
    ):
        meta["config"].pop(k)
    (old / META_FILE).write_text(json.dumps(meta))
    clf = DaClassifier.load(old, task)
    assert clf.ngram is None and clf.config.ngram_weight == 0 and clf.config.phrases is None


def test_speech_forms_join_the_training_sentences(task, corpus):
    """Each training sentence also as the recogniser writes it (lower case, no punctuation),
    with its DA and context; off, the training data is the written sentences alone."""
    from findrl.perception.da_trainer import training_data
    from findrl.perception.language_model import speech_form

    assert speech_form("Cabinet?") == "cabinet"
    assert speech_form("Is it the RED cup, then?") == "is it the red cup then"
    assert speech_form("?!") == ""
    on = training_data(task, corpus, DaClassifierConfig(**dict(FAST, n_aug=1, speech_form=True)))
    off = training_data(task, corpus, DaClassifierConfig(**dict(FAST, n_aug=1, speech_form=False)))
    assert off.speech == [] and len(off.texts) == len(off.train) + len(off.extra)
    assert on.train == off.train and on.extra == off.extra  # same split and EDA stream
    n = len(off.texts)
    assert on.texts[:n] == off.texts and torch.equal(on.targets[:n], off.targets)
    assert len(on.texts) == n + len(on.speech) and on.speech
    written = [(s.text, s.da, s.previous_hel) for s in on.train] + on.extra
    expected = [(speech_form(t), d, p) for t, d, p in written if speech_form(t) not in ("", t)]
    assert on.speech == expected
    assert all(t == t.lower() and "?" not in t and "," not in t for t, _, _ in on.speech)
    # a question keeps its DA without its "?"
    assert any(t.endswith("?") and (speech_form(t), d, p) in on.speech for t, d, p in written)
    assert [task.da_index(d) for _, d, _ in on.speech] == on.targets[n:].tolist()
