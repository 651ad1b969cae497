"""The phonetic lexicon (CMUdict neighbours of the task words) and the action extractor."""

from __future__ import annotations

import json
import random

import pytest
import yaml

from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.paths import CONF_DIR
from findrl.perception.action_extractor import ActionExtractor, Source
from findrl.perception.phonetic import (
    PHONEMES,
    PHONETIC_STOP_WORDS,
    PhoneticConfig,
    PhoneticLexicon,
    corpus_vocabulary,
    phoneme_distance,
    plural,
    pronunciations,
    task_terms,
    tokenize,
)
from findrl.task.spec import EldAction, task_from_dict

#: Everyday things people say that hold no object or location of the Find tasks, though many
#: of their words sound like one ("up"/cup, "right"/white, "all"/ball, "much"/mug, "door"/drawer).
EVERYDAY = (
    "pick it up",
    "I need it",
    "yes that's right",
    "come here please",
    "what was that?",
    "why not",
    "could you wait a moment",
    "that's all, thank you very much",
    "turn on the light",
    "I'll call you later",
    "the door is open",
    "help yourself",
    "write it down",
    "it's quite wide",
    "hello there, good morning",
    "no, not that one",
    "okay, go on then",
    "hold on a second",
    "that's the one I wanted",
    "I said no",
    "keep looking",
    "try the other one",
    "a bit to the left",
    "higher up",
    "where did you put it?",
    "sorry, I didn't catch that",
    "ready when you are",
    "up there",
    "next to the doors",
    "almost, keep going",
)


@pytest.fixture(scope="module")
def study_lex(study_task, study_corpus) -> PhoneticLexicon:
    return PhoneticLexicon.from_task(study_task, corpus_vocabulary(study_corpus, study_task))


@pytest.fixture(scope="module")
def study_bare_lex(study_task) -> PhoneticLexicon:
    """No corpus vocabulary: only the stop list keeps ordinary words out."""
    return PhoneticLexicon.from_task(study_task)


@pytest.fixture(scope="module")
def kitchen_lex(kitchen_task) -> PhoneticLexicon:
    return PhoneticLexicon.from_task(kitchen_task)


@pytest.fixture(scope="module")
def study_ex(study_task, study_lex) -> ActionExtractor:
    return ActionExtractor(study_task, study_lex)


@pytest.fixture(scope="module")
def kitchen_ex(kitchen_task, kitchen_lex) -> ActionExtractor:
    return ActionExtractor(kitchen_task, kitchen_lex)


# ------------------------------------------------------------------------------------------
# Words
# ------------------------------------------------------------------------------------------
def test_tokenize_drops_punctuation_case_false_starts_and_possessives():
    assert tokenize("Um, my re- red CUP's in the drawer, isn't it?") == [
        "um",
        "my",
        "red",
        "cup",
        "in",
        "the",
        "drawer",
        "isn't",
        "it",
    ]
    assert tokenize("The- the BOTTOM-drawer! Mm-hmm. It's there's") == [
        "the",
        "bottom",
        "drawer",
        "mm",
        "hmm",
        "it's",
        "there's",
    ]
    assert tokenize("") == []


def test_plural_and_task_terms(study_task, kitchen_task):
    assert [plural(w) for w in ("cup", "glass", "shelf", "dairy", "bottom drawer")] == [
        "cups",
        "glasses",
        "shelves",
        "dairies",
        "bottom drawers",
    ]
    terms = task_terms(study_task)
    assert terms["mug"].key == "kind:cup" and terms["glasses"].key == "kind:cup"
    assert terms["bottom drawer"].key == "location:drawer"
    assert terms["white"].key == "colour:white"
    assert "cupses" not in terms  # an already-plural synonym gets no second plural
    kterms = task_terms(kitchen_task)
    assert kterms["cup"].key == "kind:mug" and kterms["pantry cupboard"].key == "location:pantry"


def test_task_terms_reject_a_word_with_two_meanings():
    raw = yaml.safe_load((CONF_DIR / "task" / "find_study.yaml").read_text())
    raw["object_kinds"][0]["synonyms"].append("shelf")
    # the task itself refuses it now (findrl.task.spec); task_terms would too
    with pytest.raises(ValueError, match=r"'shelf': already names locations\[1\] \('shelf'\)"):
        task_from_dict(raw)


# ------------------------------------------------------------------------------------------
# The distance
# ------------------------------------------------------------------------------------------
def _reference_distance(a, b):
    """The documented weighted edit distance, written out plainly."""
    vowels = {"AA", "AE", "AH", "AO", "AW", "AY", "EH", "ER", "EY", "IH", "IY", "OW", "OY"}
    vowels |= {"UH", "UW"}
    classes = [
        vowels,
        {"P", "B", "T", "D", "K", "G"},
        {"F", "V", "TH", "DH", "S", "Z", "SH", "ZH", "CH", "JH"},
        {"M", "N", "NG"},
        {"L", "R", "W", "Y"},
        {"HH"},
    ]
    cls = {p: i for i, c in enumerate(classes) for p in c}

    def indel(s, i):
        if s[i] == "HH" or (s[i] == "R" and i > 0 and s[i - 1] in vowels):
            return 0.5
        return 1.0

    d = [[0.0] * (len(b) + 1) for _ in range(len(a) + 1)]
    for j in range(1, len(b) + 1):
        d[0][j] = d[0][j - 1] + indel(b, j - 1)
    for i in range(1, len(a) + 1):
        d[i][0] = d[i - 1][0] + indel(a, i - 1)
        for j in range(1, len(b) + 1):
            same = a[i - 1] == b[j - 1]
            sub = 0.0 if same else 0.5 if cls[a[i - 1]] == cls[b[j - 1]] else 1.0
            d[i][j] = min(
                d[i - 1][j] + indel(a, i - 1), d[i][j - 1] + indel(b, j - 1), d[i - 1][j - 1] + sub
            )
    return d[-1][-1]


def test_vectorised_distance_matches_the_plain_definition():
    rng = random.Random(0)
    for _ in range(400):
        a = [rng.choice(PHONEMES) for _ in range(rng.randint(1, 6))]
        b = list(a) if rng.random() < 0.5 else [rng.choice(PHONEMES) for _ in range(6)]
        for _ in range(rng.randint(0, 2)):
            if len(b) > 1 and rng.random() < 0.5:
                b.pop(rng.randrange(len(b)))
            else:
                b.insert(rng.randrange(len(b) + 1), rng.choice(["R", "HH", "K", "AH"]))
        assert phoneme_distance(a, b) == _reference_distance(a, b), (a, b)


def test_distance_of_real_pronunciations():
    def d(x, y):
        return min(phoneme_distance(p, q) for p in pronunciations(x) for q in pronunciations(y))

    assert d("cup", "cub") == 0.5  # P/B: both stops
    assert d("cup", "up") == 1.0  # a consonant dropped
    assert d("drawer", "draw") == 0.5  # non-rhotic: the final R after a vowel is weak
    assert d("drawer", "door") == 1.0  # the R after D is not
    assert d("red", "read") == 0.0  # a homophone
    with pytest.raises(ValueError, match="unknown phoneme 'XX'"):
        phoneme_distance(["XX"], ["K"])


# ------------------------------------------------------------------------------------------
# The lexicon
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("heard", "task_word"),
    [
        ("read", "red"),
        ("Read", "red"),
        ("cub", "cup"),
        ("cop", "cup"),
        ("draw", "drawer"),
        ("drawl", "drawer"),
        ("draws", "drawers"),
        ("shelve", "shelf"),
        ("self", "shelf"),
        ("bawl", "ball"),
        ("bowl", "ball"),
        ("grin", "green"),
        ("wipe", "white"),
        ("drawer", "drawer"),
        ("bottom drawer", "bottom drawer"),
    ],
)
def test_lookup_maps_what_cmudict_makes_close(study_lex, heard, task_word):
    assert study_lex.lookup(heard) == task_word


@pytest.mark.parametrize(
    "word",
    # stop list; "write" sounds exactly like the stop word "right"; "doors" is a stop word's
    # plural; "ack" would drop a word-initial R, which is not weak; "bottom" is a phrase's word
    ["up", "right", "write", "all", "what", "why", "door", "doors", "said", "ack", "bottom", "zz"],
)
def test_lookup_leaves_ordinary_words_alone(study_bare_lex, word):
    assert study_bare_lex.lookup(word) is None


def test_kitchen_lookups(kitchen_lex):
    assert kitchen_lex.lookup("blew") == "blue"
    assert kitchen_lex.lookup("spin") == "spoon"
    assert kitchen_lex.lookup("much") is None  # "thanks very much" is not a mug
    assert kitchen_lex.lookup("this") is None  # nor is "this" a dish
    assert kitchen_lex.lookup_phrase(["tip", "drawer"]) == "top drawer"
    assert kitchen_lex.lookup_phrase(["pantry", "cupboard"]) == "pantry cupboard"


def test_similar_lists_stay_within_the_threshold_and_outside_the_excluded(
    study_task, study_corpus, study_lex, kitchen_lex
):
    cfg = PhoneticConfig()
    vocab = corpus_vocabulary(study_corpus, study_task)
    for lex, excluded in (
        (study_lex, PHONETIC_STOP_WORDS | vocab),
        (kitchen_lex, PHONETIC_STOP_WORDS),
    ):
        n_similar = 0
        for term in lex.terms:
            for w in lex.similar(term):
                n_similar += 1
                assert w not in excluded, (term, w)
                pairs = [(p, q) for p in pronunciations(term) for q in pronunciations(w)]
                within = [phoneme_distance(p, q) for p, q in pairs]
                ok = [d <= cfg.limit(len(p)) for d, (p, _) in zip(within, pairs, strict=True)]
                assert any(ok), (term, w)
                assert lex.distance(w) == min(within), (term, w)
        assert n_similar > 150  # a real dictionary, not a handful of words
    assert study_lex.similar("drawer")[:2] == ("draw", "drawl")
    with pytest.raises(KeyError, match=r"'sofa' is not a task word.*allowed: red, green"):
        study_lex.similar("sofa")


def test_a_word_equally_close_to_two_meanings_is_left_out(study_lex):
    # "reck" is one substitution from "red" (D/K) and from "rack" (EH/AE)
    assert "reck" in study_lex.ambiguous
    assert study_lex.lookup("reck") is None


def test_vocabulary_and_extra_stop_words_are_never_mapped(study_task, study_bare_lex):
    assert study_bare_lex.lookup("grin") == "green"
    assert study_bare_lex.lookup("wipe") == "white"
    lex = PhoneticLexicon.from_task(
        study_task, vocabulary={"grin"}, config=PhoneticConfig(extra_stop_words=("wipe",))
    )
    assert lex.lookup("grin") is None and lex.lookup("wipe") is None
    assert lex.lookup("green") == "green"  # task words always stand for themselves


def test_a_tighter_threshold_maps_fewer_words(study_task, study_bare_lex):
    strict = PhoneticLexicon.from_task(study_task, config=PhoneticConfig(min_cost=0.0))
    assert 0 < len(strict) < len(study_bare_lex)
    assert strict.lookup("read") == "red"  # homophones survive a zero threshold
    assert strict.lookup("cub") is None


def test_lookup_phrase(study_lex):
    assert study_lex.lookup_phrase(["bottom", "drawl"]) == "bottom drawer"
    assert study_lex.lookup_phrase(["cup", "board"]) == "cupboard"
    assert study_lex.lookup_phrase(["book", "shelf"]) == "bookshelf"
    assert study_lex.lookup_phrase(["bottom", "drawer"]) == "bottom drawer"
    assert study_lex.lookup_phrase(["read"]) == "red"
    assert study_lex.lookup_phrase(["the", "drawer"]) is None
    assert study_lex.lookup_phrase(["bottom"]) is None


def test_save_load_round_trip_and_cache(study_task, study_lex, tmp_path, monkeypatch):
    path = study_lex.save(tmp_path / "lex.json")
    back = PhoneticLexicon.load(path)
    assert back == study_lex
    assert all(back.similar(t) == study_lex.similar(t) for t in study_lex.terms)
    assert back.lookup("drawl") == "drawer" and back.lookup_phrase(["bottom", "drawl"])

    first = PhoneticLexicon.cached(study_task, tmp_path / "cache", vocabulary={"grin"})
    assert len(list((tmp_path / "cache").glob("phonetic-find_study-*.json"))) == 1

    def no_build(*args, **kwargs):
        raise AssertionError("the cached lexicon was rebuilt")

    monkeypatch.setattr(PhoneticLexicon, "_build", classmethod(no_build))
    again = PhoneticLexicon.cached(study_task, tmp_path / "cache", vocabulary={"grin"})
    assert again == first and again.lookup("grin") is None
    with pytest.raises(AssertionError, match="rebuilt"):  # another vocabulary: another key
        PhoneticLexicon.cached(study_task, tmp_path / "cache", vocabulary={"wipe"})


def test_load_rejects_bad_files(study_lex, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match=r"bad\.json: not a saved phonetic lexicon"):
        PhoneticLexicon.load(bad)
    raw = study_lex.to_dict()
    raw["format"] = 99
    with pytest.raises(ValueError, match=r"x\.json: field 'format' = 99: expected 1"):
        PhoneticLexicon.from_dict(raw, source="x.json")
    raw = study_lex.to_dict()
    del raw["similar"]
    with pytest.raises(ValueError, match="field 'similar' = None: required key is missing"):
        PhoneticLexicon.from_dict(raw)
    raw = study_lex.to_dict()
    raw["similar"]["red"] = {"cub": 0.5}  # "cub" already stands for "cup"
    bad.write_text(json.dumps(raw))
    with pytest.raises(ValueError, match=r"bad\.json: .*'cub' stands for both"):
        PhoneticLexicon.load(bad)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"cost_per_phoneme": -0.1}, r"phonetic\.cost_per_phoneme = -0\.1: expected a number"),
        ({"min_cost": 5}, r"phonetic\.min_cost = 5: expected a number in \[0, 3\]"),
        ({"extra_stop_words": "up"}, r"extra_stop_words = 'up': expected a list"),
        ({"extra_stop_words": ("Up",)}, r"extra_stop_words\[0\] = 'Up': expected a non-empty"),
    ],
)
def test_phonetic_config_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PhoneticConfig(**kwargs)


# ------------------------------------------------------------------------------------------
# The extractor: the paper's rules
# ------------------------------------------------------------------------------------------
def test_the_papers_three_rules_on_clean_text(study_ex):
    e = study_ex.extract("I need my red cup.")
    assert (e.action, e.ot, e.l, e.corrections) == (EldAction.give_ot, "red_cup", None, ())
    e = study_ex.extract("It's in the drawer.")
    assert (e.action, e.ot, e.l) == (EldAction.give_l, None, "drawer")
    assert e.locations[0].source is Source.text
    e = study_ex.extract("The red cup is in the drawer.")
    assert (e.action, e.ot, e.l) == (EldAction.give_ot_l, "red_cup", "drawer")
    e = study_ex.extract("Yes, that's it.")
    assert (e.action, e.objects, e.locations) == (EldAction.none, (), ())


def test_pointing_gives_a_location(study_ex):
    e = study_ex.extract("", pointing="shelf")
    assert (e.action, e.l, e.pointing) == (EldAction.give_l, "shelf", "shelf")
    assert e.locations[0].source is Source.pointing
    e = study_ex.extract("That one over there.", pointing="cabinet")
    assert (e.action, e.l, e.deictic) == (EldAction.give_l, "cabinet", True)
    e = study_ex.extract("My green ball, over there.", pointing="drawer")
    assert (e.action, e.ot, e.l) == (EldAction.give_ot_l, "green_ball", "drawer")
    # speech names the place; the noisier pointing is kept but does not override it
    e = study_ex.extract("In the cabinet.", pointing="shelf")
    assert (e.l, [m.source for m in e.locations]) == ("cabinet", [Source.text, Source.pointing])


def test_deictic_words_without_pointing_give_no_location(study_ex):
    for text in ("It's over there.", "That one.", "Right there.", "Look here"):
        e = study_ex.extract(text)
        assert (e.action, e.locations, e.deictic) == (EldAction.none, (), True), text
    assert not study_ex.extract("Is there a cup somewhere?").deictic  # existential "there"
    assert not study_ex.extract("There's my cup").deictic


def test_bad_pointing_or_kind_hint_raise(study_ex):
    with pytest.raises(ValueError, match=r"pointing = 'sofa'.*allowed: drawer, shelf, cabinet"):
        study_ex.extract("there", pointing="sofa")
    with pytest.raises(ValueError, match=r"kind_hint = 'mug'.*allowed: ball, cup"):
        study_ex.extract("the green one", kind_hint="mug")


def test_a_lexicon_of_another_task_is_refused(study_task, kitchen_lex):
    with pytest.raises(ValueError, match=r"lexicon: built for other task words.*'ballie'"):
        ActionExtractor(study_task, kitchen_lex)


# ------------------------------------------------------------------------------------------
# Recognition errors and misfires
# ------------------------------------------------------------------------------------------
def test_misrecognised_words_are_corrected(study_ex):
    cases = {
        "the read mug": ("red_cup", None, [("read", "red")]),
        "in the draw": (None, "drawer", [("draw", "drawer")]),
        "try the drawl": (None, "drawer", [("drawl", "drawer")]),
        "the cub please": ("cup", None, [("cub", "cup")]),
        "look on the shelve": (None, "shelf", [("shelve", "shelf")]),
        "the yellow cop": ("yellow_cup", None, [("cop", "cup")]),
        "the grin bowl": ("green_ball", None, [("grin", "green"), ("bowl", "ball")]),
        "in the bottom drawl": (None, "drawer", [("bottom drawl", "bottom drawer")]),
        "in the cup board": (None, "cabinet", [("cup board", "cupboard")]),
    }
    for text, (ot, loc, corrections) in cases.items():
        e = study_ex.extract(text)
        got = (e.ot, e.l, [(c.heard, c.task_word) for c in e.corrections])
        assert got == (ot, loc, corrections), text
        assert all(m.corrected for m in (*e.objects, *e.locations))


@pytest.mark.parametrize("text", EVERYDAY)
def test_everyday_speech_has_no_objects_or_locations(study_task, study_bare_lex, kitchen_ex, text):
    for ex in (ActionExtractor(study_task, study_bare_lex), kitchen_ex):
        e = ex.extract(text)
        assert (e.action, e.objects, e.locations, e.corrections) == (EldAction.none, (), (), ())


def test_without_a_lexicon_only_spoken_words_count(study_task):
    ex = ActionExtractor(study_task, None)
    assert ex.extract("the read mug").ot == "cup"  # "mug" is a synonym; "read" is nothing
    assert ex.extract("in the draw").action is EldAction.none
    assert ex.extract("in the cup board").l == "cabinet"  # a word split in two is still spoken


# ------------------------------------------------------------------------------------------
# Names, plurals, ellipsis
# ------------------------------------------------------------------------------------------
def test_multi_word_names_plurals_and_case(study_ex, kitchen_ex):
    assert study_ex.extract("BOTTOM DRAWER!").l == "drawer"
    assert study_ex.extract("Somewhere in the cabinets?").l == "cabinet"
    assert study_ex.extract("one of the yellow balls").ot == "yellow_ball"
    assert study_ex.extract("my mugs").ot == "cup"
    e = kitchen_ex.extract("The white coffee mug, in the pantry cupboard.")
    assert (e.ot, e.l, [m.location for m in e.locations]) == ("white_mug", "pantry", ["pantry"])
    assert kitchen_ex.extract("on the kitchen counter").l == "counter"
    assert kitchen_ex.extract("a dish plate").ot == "plate"  # not "dish", the bowl
    assert kitchen_ex.extract("the red little cup").ot == "red_mug"  # one word between


def test_colour_only_mentions(study_ex):
    e = study_ex.extract("the green one")  # green cup or green ball: unresolved
    (m,) = e.objects
    assert (m.colour_only, m.colour, m.object, m.kind, m.words) == (
        True,
        "green",
        None,
        None,
        ("green", "one"),
    )
    assert (e.action, e.ot) == (EldAction.give_ot, None)
    assert study_ex.extract("the green one", kind_hint="cup").ot == "green_cup"
    assert study_ex.extract("the cup, the green one").objects[-1].object == "green_cup"
    assert study_ex.extract("the white one").ot == "white_ball"  # the only white object
    assert study_ex.extract("no, not the red one, the green one", kind_hint="ball").ot == (
        "green_ball"
    )
    m = study_ex.extract("a white cup").objects[0]  # find_study has no white cup
    assert (m.object, m.kind, m.colour, m.value) == (None, "cup", "white", "cup")


# ------------------------------------------------------------------------------------------
# On the corpus
# ------------------------------------------------------------------------------------------
def _eld_gives(trials):
    for trial in trials:
        for i, m in enumerate(trial.moves):
            if m.speaker.value == "ELD" and m.action in ("give_ot", "give_l", "give_ot_l"):
                yield trial, i, m


def _kind_before(ex, trial, i):
    """The last kind said before move ``i`` (the caller's hint for "the green one")."""
    hint = None
    for m in trial.moves[:i]:
        for o in ex.extract(m.text).objects:
            hint = o.kind or hint
    return hint


def _score(ex, trials, text_of=lambda m: m.text):
    n = ok = 0
    for trial, i, m in _eld_gives(trials):
        e = ex.extract(text_of(m), m.pointing, kind_hint=_kind_before(ex, trial, i))
        n += 1
        ok += e.action.name == m.action and (m.ot is None or e.ot == m.ot) and e.l == m.l
    return ok / n, n


@pytest.fixture(scope="module")
def held_out(study_task):
    return generate_corpus(study_task, SyntheticCorpusConfig(n_trials=40, seed=7))


def test_corpus_moves_are_extracted_and_never_corrected(study_task, study_bare_lex, held_out):
    ex = ActionExtractor(study_task, study_bare_lex)
    acc, n = _score(ex, held_out)
    assert n > 100 and acc >= 0.98
    # clean transcripts: the stop list alone keeps the lexicon from firing on corpus language
    for trial in held_out:
        for m in trial.moves:
            assert ex.extract(m.text).corrections == (), m.text


def test_the_lexicon_absorbs_simulated_recognition_errors(study_task, study_lex, held_out):
    rng = random.Random(0)
    terms = task_terms(study_task)
    confusions = {t: study_lex.similar(t) for t in terms if " " not in t and study_lex.similar(t)}

    def misheard(m):
        # every task word with sound-alikes is replaced by one of them, as a recogniser might
        words = m.text.split()
        out = []
        for w in words:
            core = w.strip(".,?!").lower()
            if core in confusions:
                w = w.lower().replace(core, rng.choice(confusions[core]))
            out.append(w)
        return " ".join(out)

    with_lex, _ = _score(ActionExtractor(study_task, study_lex), held_out, misheard)
    rng.seed(0)
    without, _ = _score(ActionExtractor(study_task, None), held_out, misheard)
    assert with_lex >= 0.9, with_lex
    assert without < with_lex - 0.4, (without, with_lex)
