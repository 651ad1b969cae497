"""Behavioural tests of the utterance grammar of the synthetic corpus."""

from __future__ import annotations

import random
import re

import pytest

from findrl.corpus.grammar import GrammarStyle, UtteranceContext, UtteranceGrammar
from findrl.task import FindTask, Speaker, load_task

#: The slots each move needs to be worded; "ot|o" means either.
REQUIRED: dict[tuple[str, str], tuple[str, ...]] = {
    ("ELD", "give_ot"): ("ot",),
    ("ELD", "give_l"): ("l",),
    ("ELD", "give_ot_l"): ("ot", "l"),
    ("HEL", "verify_ot"): ("ot|o",),
    ("HEL", "verify_l"): ("l",),
    ("HEL", "verify_o"): ("o|ot",),
}
CONTEXTS = (
    UtteranceContext(),
    UtteranceContext(kind_mentioned=True, pointing=True),
    UtteranceContext(first_move=True),
)


@pytest.fixture(scope="module")
def study() -> FindTask:
    return load_task("find_study")


@pytest.fixture(scope="module")
def kitchen() -> FindTask:
    return load_task("kitchen")


@pytest.fixture(scope="module")
def grammar(study: FindTask) -> UtteranceGrammar:
    return UtteranceGrammar(study)


def combinations(task: FindTask) -> list[tuple[str, str, str]]:
    out = []
    for speaker, actions in (("ELD", task.eld_actions), ("HEL", task.hel_actions)):
        for action in actions:
            out.extend((speaker, action.name, da) for da in action.das)
    return out


def slot_sets(task: FindTask, speaker: str, action: str) -> list[dict[str, str]]:
    """All slots given, only the required ones, and a bare kind as the object type."""
    obj, other, loc = task.objects[0], task.objects[-1], task.locations[-1]
    full = {"ot": obj.name, "l": loc.name, "o": other.name}
    first = [req.split("|")[0] for req in REQUIRED.get((speaker, action), ())]
    minimal = {slot: full[slot] for slot in first}
    bare = minimal if "o" in minimal else {**minimal, "ot": obj.kind}
    return [full, minimal, bare]


def location_words(task: FindTask, loc: str) -> tuple[str, ...]:
    return task.location(loc).synonyms


def kind_words(task: FindTask, kind: str) -> tuple[str, ...]:
    return task.object_kind(kind).synonyms


def draws(grammar: UtteranceGrammar, n: int, *args: str, seed: int = 0, **kw: object) -> list[str]:
    rng = random.Random(seed)
    return [grammar.realise(*args, rng, **kw) for _ in range(n)]  # type: ignore[arg-type]


# -- coverage ---------------------------------------------------------------------------------
@pytest.mark.parametrize("task_name", ["find_study", "kitchen"])
def test_every_allowed_combination_realises(task_name: str) -> None:
    task = load_task(task_name)
    grammar = UtteranceGrammar(task)
    rng = random.Random(7)
    for speaker, action, da in combinations(task):
        assert grammar.covers(speaker, action, da)
        for slots in slot_sets(task, speaker, action):
            for context in CONTEXTS:
                for _ in range(12):
                    text = grammar.realise(speaker, action, da, rng, context=context, **slots)
                    assert (text == "") == (da == "none"), (speaker, action, da, text)
                    if text:
                        assert text[0].isupper(), text
                        assert text[-1] in ".?!", text
                        assert "{" not in text and "  " not in text, text


def test_silent_moves(grammar: UtteranceGrammar) -> None:
    rng = random.Random(0)
    assert grammar.realise("HEL", "none", "none", rng) == ""
    assert grammar.realise("ELD", "none", "none", rng) == ""
    # A pure pointing gesture: give_l without speech needs no slot.
    assert grammar.realise("ELD", "give_l", "none", rng) == ""
    assert grammar.realise("ELD", "none", "reply_w", rng) != ""


def test_speaker_enum_is_accepted(grammar: UtteranceGrammar) -> None:
    text = grammar.realise(Speaker.HEL, "request_l", "query_w", random.Random(1))  # type: ignore[arg-type]
    assert text.endswith("?")


# -- determinism ------------------------------------------------------------------------------
def test_same_seed_same_text(study: FindTask) -> None:
    a, b = UtteranceGrammar(study), UtteranceGrammar(study)
    for speaker, action, da in combinations(study):
        kw = {"ot": "green_ball", "l": "cabinet", "o": "green_ball"}
        ctx = UtteranceContext(kind_mentioned=True, pointing=True)
        assert draws(a, 20, speaker, action, da, seed=5, context=ctx, **kw) == draws(
            b, 20, speaker, action, da, seed=5, context=ctx, **kw
        )


def test_only_the_given_rng_is_used(grammar: UtteranceGrammar) -> None:
    state = random.getstate()
    random.seed(123)
    first = draws(grammar, 50, "ELD", "give_ot_l", "instruct", ot="red_cup", l="drawer")
    random.seed(999)
    second = draws(grammar, 50, "ELD", "give_ot_l", "instruct", ot="red_cup", l="drawer")
    assert first == second
    random.seed(999)
    before = random.getstate()
    draws(grammar, 20, "HEL", "verify_o", "check", o="red_cup")
    assert random.getstate() == before
    random.setstate(state)


# -- variety ----------------------------------------------------------------------------------
def test_many_distinct_paraphrases(grammar: UtteranceGrammar) -> None:
    texts = draws(grammar, 500, "ELD", "give_ot", "instruct", ot="red_cup")
    assert len(set(texts)) >= 20
    assert all("red" in t.lower() for t in texts)


@pytest.mark.parametrize(
    ("speaker", "action", "da", "slots"),
    [
        ("ELD", "give_l", "instruct", {"l": "shelf"}),
        ("ELD", "give_ot_l", "instruct", {"ot": "white_ball", "l": "cabinet"}),
        ("HEL", "request_ot", "query_w", {}),
        ("HEL", "verify_o", "check", {"o": "red_cup"}),
        ("ELD", "negate", "reply_n", {"ot": "green_cup"}),
    ],
)
def test_frequent_moves_vary(
    grammar: UtteranceGrammar, speaker: str, action: str, da: str, slots: dict[str, str]
) -> None:
    assert len(set(draws(grammar, 300, speaker, action, da, **slots))) >= 10


def test_templates_are_shared_across_das(grammar: UtteranceGrammar) -> None:
    # Real dialogue is ambiguous: the same words can be a check or a yes/no query.
    check = set(draws(grammar, 400, "ELD", "give_l", "check", l="drawer"))
    query = set(draws(grammar, 400, "ELD", "give_l", "query_yn", l="drawer"))
    assert check & query


# -- synonyms, ellipsis, deixis ---------------------------------------------------------------
def test_synonyms_from_the_config(grammar: UtteranceGrammar) -> None:
    ot_texts = " ".join(draws(grammar, 300, "ELD", "give_ot", "instruct", ot="red_cup")).lower()
    assert "mug" in ot_texts
    assert "cups" not in ot_texts and "mugs" not in ot_texts  # plurals never fill a singular
    l_texts = " ".join(draws(grammar, 300, "ELD", "give_l", "instruct", l="cabinet")).lower()
    assert "cupboard" in l_texts
    assert "cabinets" not in l_texts


def test_no_synonyms_when_switched_off(study: FindTask) -> None:
    g = UtteranceGrammar(study, GrammarStyle(synonym_prob=0.0))
    texts = " ".join(draws(g, 300, "ELD", "give_ot_l", "instruct", ot="red_cup", l="cabinet"))
    assert "mug" not in texts and "glass" not in texts and "cupboard" not in texts


def test_surfaces_take_on(grammar: UtteranceGrammar) -> None:
    texts = " ".join(draws(grammar, 300, "ELD", "give_l", "instruct", l="shelf")).lower()
    assert re.search(r"\bon (the|that) (shelf|bookshelf|rack)\b", texts)
    assert not re.search(r"\b(in|inside) (the|that) (shelf|bookshelf|rack)\b", texts)


def elliptic(text: str, colour: str, kinds: tuple[str, ...]) -> bool:
    """'the red one' with no word for the kind anywhere in the utterance."""
    low = text.lower()
    return f"{colour} one" in low and not any(k in low for k in kinds)


def test_ellipsis_only_when_the_kind_is_known(study: FindTask, grammar: UtteranceGrammar) -> None:
    kinds = kind_words(study, "cup")
    for da in ("instruct", "query_yn", "check", "explain"):
        plain = draws(grammar, 200, "ELD", "give_ot", da, ot="red_cup")
        assert not any(elliptic(t, "red", kinds) for t in plain), da
    known = UtteranceContext(kind_mentioned=True)
    texts = draws(grammar, 200, "ELD", "give_ot", "instruct", ot="red_cup", context=known)
    assert sum(elliptic(t, "red", kinds) for t in texts) >= 20
    corrections = draws(grammar, 200, "ELD", "negate", "reply_n", ot="green_cup", context=known)
    assert any(elliptic(t, "green", kinds) for t in corrections)


def test_deixis_with_pointing(study: FindTask, grammar: UtteranceGrammar) -> None:
    words = location_words(study, "drawer")
    pointing = UtteranceContext(pointing=True)
    texts = [
        t.lower()
        for t in draws(grammar, 300, "ELD", "give_l", "instruct", l="drawer", context=pointing)
    ]
    assert sum("there" in t for t in texts) >= 30
    assert any(not any(w in t for w in words) for t in texts)  # "over there" alone
    assert any(any(w in t for w in words) for t in texts)
    plain = [t.lower() for t in draws(grammar, 300, "ELD", "give_l", "instruct", l="drawer")]
    assert all(any(w in t for w in words) for t in plain)
    assert not any("over there" in t for t in plain)


def test_hel_deixis_is_proximal(grammar: UtteranceGrammar) -> None:
    pointing = UtteranceContext(pointing=True)
    texts = " ".join(draws(grammar, 300, "HEL", "verify_l", "check", l="drawer", context=pointing))
    assert "here" in texts.lower()
    assert "over there" not in texts.lower()


def test_verify_o_speaks_of_the_object_shown(grammar: UtteranceGrammar) -> None:
    texts = " ".join(draws(grammar, 300, "HEL", "verify_o", "check", ot="red_cup", o="green_cup"))
    assert "green" in texts.lower()
    assert "red" not in texts.lower()


# -- style knobs ------------------------------------------------------------------------------
def test_style_probabilities(study: FindTask) -> None:
    calm = UtteranceGrammar(
        study, GrammarStyle(filler_prob=0.0, false_start_prob=0.0, politeness_prob=0.0)
    )
    calm_texts = draws(calm, 300, "ELD", "give_ot", "instruct", ot="red_ball")
    assert not any("-" in t or "please" in t.lower() for t in calm_texts)
    assert not any(t.lower().startswith(("um,", "uh,", "erm,")) for t in calm_texts)

    chatty = UtteranceGrammar(
        study, GrammarStyle(filler_prob=1.0, false_start_prob=1.0, politeness_prob=1.0)
    )
    texts = draws(chatty, 300, "ELD", "give_ot", "instruct", ot="red_ball")
    assert sum("- " in t for t in texts) >= 200  # false starts: "the- the red ball"
    assert sum(bool(re.search(r"please|could you|would you", t.lower())) for t in texts) >= 150
    fillers = ("um", "uh", "well", "so", "okay so", "hmm", "erm", "oh", "ah")
    assert sum(t.lower().startswith(fillers) for t in texts) >= 250


def test_openers_on_the_first_move(grammar: UtteranceGrammar) -> None:
    first = UtteranceContext(first_move=True)
    texts = draws(grammar, 200, "ELD", "give_ot", "instruct", ot="red_cup", context=first)
    assert any(t.lower().startswith(("hi", "hello", "excuse me", "hey")) for t in texts)
    later = draws(grammar, 200, "ELD", "give_ot", "instruct", ot="red_cup")
    assert not any(t.lower().startswith(("hi,", "hello", "hey,")) for t in later)


# -- errors -----------------------------------------------------------------------------------
def test_missing_required_slot(grammar: UtteranceGrammar) -> None:
    rng = random.Random(0)
    with pytest.raises(ValueError, match=r"ELD give_ot/instruct.*'ot'"):
        grammar.realise("ELD", "give_ot", "instruct", rng)
    with pytest.raises(ValueError, match=r"ELD give_ot_l/explain.*'l'"):
        grammar.realise("ELD", "give_ot_l", "explain", rng, ot="red_cup")
    with pytest.raises(ValueError, match=r"HEL verify_l/check.*'l'"):
        grammar.realise("HEL", "verify_l", "check", rng, ot="red_cup")
    with pytest.raises(ValueError, match=r"HEL verify_o/check.*'o'"):
        grammar.realise("HEL", "verify_o", "check", rng, l="drawer")


def test_unknown_combinations(grammar: UtteranceGrammar) -> None:
    rng = random.Random(0)
    with pytest.raises(ValueError, match=r"ELD give_ot/reply_y.*not allowed"):
        grammar.realise("ELD", "give_ot", "reply_y", rng, ot="red_cup")
    with pytest.raises(ValueError, match=r"HEL give_ot/instruct.*no HEL action"):
        grammar.realise("HEL", "give_ot", "instruct", rng, ot="red_cup")
    with pytest.raises(ValueError, match=r"speaker 'ROBOT'"):
        grammar.realise("ROBOT", "none", "none", rng)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"slot 'l' = 'garage'"):
        grammar.realise("ELD", "give_l", "instruct", rng, l="garage")
    with pytest.raises(ValueError, match=r"slot 'ot' = 'blue_cup'"):
        grammar.realise("ELD", "give_ot", "instruct", rng, ot="blue_cup")
    with pytest.raises(ValueError, match=r"slot 'o' = 'cup'"):
        grammar.realise("HEL", "verify_o", "check", rng, o="cup")


def test_kitchen_words(kitchen: FindTask) -> None:
    g = UtteranceGrammar(kitchen)
    texts = " ".join(draws(g, 300, "ELD", "give_ot_l", "instruct", ot="white_bowl", l="fridge"))
    assert "white" in texts and "fridge" in texts
    assert re.search(r"\b(in|inside) the (fridge|refrigerator|icebox)\b", texts.lower())
