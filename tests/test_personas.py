"""Personas (held-out participants): parameter checks, the env's batched user model, and each
persona's defining statistic (PERSONAS.md)."""

from __future__ import annotations

import pytest

from findrl.participants import PERSONAS, persona

# -- the dataclasses ------------------------------------------------------------------------


def test_registry_has_the_nine_personas_by_their_config_names():
    assert list(PERSONAS) == [
        "terse",
        "over_informative",
        "vague",
        "wrong_then_corrects",
        "changes_mind",
        "gestures_only",
        "uncertain",
        "impatient",
        "literal",
    ]
    for name, cls in PERSONAS.items():
        p = cls()
        assert p.name == name == cls.NAME
        assert "name" not in p.params() and "knows_location_prob" in p.params()


def test_persona_builds_by_name_with_parameters():
    p = persona("impatient", patience=5)
    assert p.patience == 5 and p.name == "impatient"
    assert persona("changes_mind", min_turn=3, max_turn=3).max_turn == 3
    assert persona("uncertain").knows_location_prob == 0.0
    assert persona("terse", knows_location_prob=0.5).knows_location_prob == 0.5


def test_unknown_persona_names_the_allowed_ones():
    with pytest.raises(
        ValueError,
        match=r"participant = 'patient': unknown persona; allowed: "
        r"terse, over_informative, .*literal",
    ):
        persona("patient")


@pytest.mark.parametrize(
    ("name", "params", "message"),
    [
        ("terse", {"max_words": 0}, r"participant.max_words = 0: expected an integer at least 1"),
        ("over_informative", {"p_both": 1.5}, r"participant.p_both = 1.5: expected a probability"),
        ("vague", {"p_vague": -0.1}, r"participant.p_vague = -0.1: expected a probability"),
        ("wrong_then_corrects", {"p_self_correct": 2}, r"participant.p_self_correct = 2: "),
        ("changes_mind", {"min_turn": 0}, r"participant.min_turn = 0: expected an integer"),
        (
            "changes_mind",
            {"min_turn": 4, "max_turn": 3},
            r"participant.max_turn = 3: expected an integer at least 4",
        ),
        ("gestures_only", {"p_silent": "a"}, r"participant.p_silent = 'a': expected a prob"),
        ("uncertain", {"p_wrong_guess": 1.01}, r"participant.p_wrong_guess = 1.01"),
        ("impatient", {"patience": 0}, r"participant.patience = 0: expected an integer at least 1"),
        ("impatient", {"patience": 2.5}, r"participant.patience = 2.5: expected an integer"),
        ("literal", {"p_confused": True}, r"participant.p_confused = True: expected a prob"),
        ("terse", {"knows_location_prob": 3.0}, r"participant.knows_location_prob = 3.0"),
        ("terse", {"name": "vague"}, r"participant.name = 'vague': expected 'terse'"),
    ],
)
def test_parameter_out_of_range_is_an_error_naming_key_value_and_range(name, params, message):
    with pytest.raises(ValueError, match=message):
        persona(name, **params)


def test_a_persona_class_rejects_another_name():
    with pytest.raises(ValueError, match=r"participant.name = 'terse': expected 'vague'"):
        PERSONAS["vague"](name="terse")
