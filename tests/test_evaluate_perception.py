"""``python -m findrl.evaluate_perception``: reading annotated TSVs and scoring perception."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from findrl.cli.evaluate_perception import (
    DATA_DIR,
    AnnotationError,
    as_speech,
    evaluate_lines,
    main,
    read_annotations,
)
from findrl.interaction.session import Heard, InputProblem

HEADER = "text\tda\taction\tobject\tlocation\tafter\n"
GOOD = (
    HEADER + "get me the red mug\tinstruct\tgive_ot\tred cup\t\t\n"
    "it's in the cupboard\treply_w|explain\tgive_l\t\tcupboard\trequest_l\n"
    "okay\tacknowledge\tacknowledge\t\t\tacknowledge\n"
    "yes\treply_y\taffirm\t\t\tverify_o\n"
    "# a comment line\n"
    "\n"
    "the white one\tinstruct\tgive_ot\twhite\t\trequest_ot\n"
    "hmm\tnone\tnone\t\t\t\n"
)


class ScriptedPerception:
    """Answers each text with a fixed Heard and records the HEL action it was perceived after."""

    def __init__(self, answers: dict[str, Heard]) -> None:
        self.answers = answers
        self.after: dict[str, str | None] = {}

    def perceive(self, line, tracker):
        self.after[line] = None if tracker.last_hel is None else tracker.last_hel.action
        return self.answers[line]


def _write(tmp_path: Path, text: str, name: str = "u.tsv") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_good_file_reads_with_synonyms_and_context(tmp_path, study_task):
    items = read_annotations(_write(tmp_path, GOOD), study_task)
    assert [u.line for u in items] == [2, 3, 4, 5, 8, 9]  # comments and blanks skipped
    assert items[0].object_values == ("red_cup",) and items[0].object_kind is None
    assert items[1].location == "cabinet" and items[1].das == ("reply_w", "explain")
    assert items[1].after == "request_l" and items[0].after is None
    assert items[4].object_values == ("white_ball",)  # the only white object


def test_scores_every_part_of_the_intent(tmp_path, study_task):
    items = read_annotations(_write(tmp_path, GOOD), study_task)
    perception = ScriptedPerception(
        {
            "get me the red mug": Heard("", "instruct", "give_ot", ot="red_cup"),
            # DA right (the second tag), location wrong
            "it's in the cupboard": Heard("", "explain", "give_l", l="shelf"),
            # the headline bug: an acknowledgement heard as an acceptance
            "okay": Heard("", "reply_y", "affirm"),
            "yes": Heard("", "reply_y", "affirm"),
            "the white one": Heard("", "instruct", "give_ot", ot="white_ball"),
            # a re-prompt counts as (none, none)
            "hmm": Heard(
                "", "none", "none", problem="Sorry?", problem_kind=InputProblem.unknown_words
            ),
        }
    )
    r = evaluate_lines(study_task, perception, items, file="u.tsv")
    assert perception.after == {
        "get me the red mug": None,
        "it's in the cupboard": "request_l",
        "okay": "acknowledge",
        "yes": "verify_o",
        "the white one": "request_ot",
        "hmm": None,
    }
    assert r.n == 6
    assert r.da_accuracy == pytest.approx(5 / 6)
    assert r.action_accuracy == pytest.approx(5 / 6)
    assert r.object_accuracy == 1.0
    assert r.location_accuracy == pytest.approx(5 / 6)
    assert r.intent_accuracy == pytest.approx(4 / 6)
    assert r.reprompt_rate == pytest.approx(1 / 6)
    assert r.per_da["acknowledge"] == {"n": 1, "accuracy": 0.0}
    assert r.confusion["acknowledge"] == {"reply_y": 1}
    assert r.per_da["reply_w"] == {"n": 1, "accuracy": 1.0}
    assert r.per_action["acknowledge"]["accuracy"] == 0.0
    out = tmp_path / "r.json"
    r.to_json(out)
    assert json.loads(out.read_text())["intent_accuracy"] == pytest.approx(4 / 6)


def test_wrong_object_kind_or_colour_is_wrong(tmp_path, study_task):
    text = HEADER + "a cup\tinstruct\tgive_ot\tmug\t\t\nthe red one\tinstruct\tgive_ot\tred\t\t\n"
    items = read_annotations(_write(tmp_path, text), study_task)
    p = ScriptedPerception(
        {
            "a cup": Heard("", "instruct", "give_ot", ot="red_cup"),  # more than was said
            "the red one": Heard("", "instruct", "give_ot", ot="green_ball"),
        }
    )
    r = evaluate_lines(study_task, p, items)
    assert r.object_accuracy == 0.0
    p.answers = {
        "a cup": Heard("", "instruct", "give_ot", ot="cup"),
        "the red one": Heard("", "instruct", "give_ot", ot="red_ball"),  # red: cup or ball
    }
    assert evaluate_lines(study_task, p, items).object_accuracy == 1.0


@pytest.mark.parametrize(
    ("body", "line", "message"),
    [
        ("okay\tacknowledge\tacknowledge\t\n", 2, r"field 'line' = .*4 tab-separated fields; "
         r"expected 6"),
        ("okay\tacknowledgement\tacknowledge\t\t\t\n", 2,
         r"field 'da' = 'acknowledgement': not a dialogue act .* allowed: none, instruct"),
        ("yes\treply_y|yes\taffirm\t\t\t\n", 2, r"field 'da' = 'yes': not a dialogue act"),
        ("yes\t\taffirm\t\t\t\n", 2, r"field 'da' = '': expected a tag"),
        ("\treply_y\taffirm\t\t\t\n", 2, r"field 'text' = '': empty"),
        ("ok\treply_y\taccept\t\t\t\n", 2,
         r"field 'action' = 'accept': not an ELD action .* allowed: none, give_ot"),
        ("yes\treply_y\taffirm\t\t\t\nthe kettle\tinstruct\tgive_ot\tkettle\t\t\n", 3,
         r"field 'object' = 'kettle': not an object of task 'find_study'"),
        ("a white cup\tinstruct\tgive_ot\twhite cup\t\t\n", 2, r"has no white cup"),
        ("try the attic\tinstruct\tgive_l\t\tattic\t\n", 2,
         r"field 'location' = 'attic': not a location .* allowed: .*cupboard"),
        ("yes\treply_y\taffirm\t\t\tverify\n", 2,
         r"field 'after' = 'verify': not a HEL action .* verify_ot"),
    ],
)  # fmt: skip
def test_bad_line_names_file_line_and_field(tmp_path, study_task, body, line, message):
    p = _write(tmp_path, HEADER + body)
    with pytest.raises(AnnotationError, match=message) as e:
        read_annotations(p, study_task)
    assert str(e.value).startswith(f"{p}:{line}: ")
    assert e.value.line == line


def test_bad_header_and_empty_file(tmp_path, study_task):
    with pytest.raises(AnnotationError, match=r":1: field 'header' = .*no column 'location'"):
        read_annotations(_write(tmp_path, "text\tda\taction\tobject\nok\tack\tack\t\n"), study_task)
    with pytest.raises(AnnotationError, match=r"field 'header' = 'speaker': unknown column"):
        read_annotations(_write(tmp_path, HEADER.strip() + "\tspeaker\n"), study_task)
    with pytest.raises(AnnotationError, match=r":1: .*the file is empty"):
        read_annotations(_write(tmp_path, "\n# nothing\n"), study_task)
    with pytest.raises(AnnotationError, match="no utterance after the header"):
        read_annotations(_write(tmp_path, HEADER), study_task)


def test_an_empty_last_after_may_lose_its_tab(tmp_path, study_task):
    p = _write(tmp_path, HEADER + "okay\tacknowledge\tacknowledge\t\t\n")
    items = read_annotations(p, study_task)
    assert items[0].after is None


def test_pointing_column_adds_the_gesture_to_the_words(tmp_path, study_task):
    text = (
        "text\tda\taction\tobject\tlocation\tafter\tpointing\n"
        "over there?\tquery_yn\tgive_l\t\tcabinet\trequest_l\tcupboard\n"
        "a <b> okay\tacknowledge\tacknowledge\t\t\t\n"  # both optional fields' tabs dropped
    )
    items = read_annotations(_write(tmp_path, text), study_task)
    assert [(u.pointing, u.after) for u in items] == [("cabinet", "request_l"), (None, None)]
    p = ScriptedPerception(
        {
            "over there? <point cabinet>": Heard("", "query_yn", "give_l", l="cabinet"),
            "a  b> okay": Heard("", "acknowledge", "acknowledge"),  # a "<" in the words: no gesture
        }
    )
    r = evaluate_lines(study_task, p, items)
    assert r.intent_accuracy == 1.0 and r.lines[0]["pointing"] == "cabinet"
    bad = _write(
        tmp_path, "text\tda\taction\tobject\tlocation\tpointing\nok\tnone\tnone\t\t\tattic\n"
    )
    with pytest.raises(AnnotationError, match=r":2: field 'pointing' = 'attic': not a location"):
        read_annotations(bad, study_task)


def test_pair_outside_the_task_is_a_warning_not_an_error(tmp_path, study_task, caplog):
    p = _write(tmp_path, HEADER + "where did you look?\tquery_w\tnone\t\t\t\n")
    items = read_annotations(p, study_task)
    assert items[0].das == ("query_w",)
    assert "ELD none is never query_w" in caplog.text


def test_command_exits_2_with_the_message_and_no_traceback(tmp_path, capsys):
    p = _write(tmp_path, HEADER + "okay\tack\tacknowledge\t\t\t\n")
    assert main([str(p), "--out", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and f"{p}:2: field 'da' = 'ack'" in err
    assert "Traceback" not in err and not (tmp_path / "r.json").exists()
    assert main([str(tmp_path / "missing.tsv")]) == 2
    assert "missing.tsv" in capsys.readouterr().err
    # --out may come before, between or after the Hydra overrides
    for argv in (["--out", "r.json", str(p), "seed=1"], [str(p), "seed=1", "--out", "r.json"]):
        assert main(argv) == 2  # the bad tag, not argparse
        assert f"{p}:2: field 'da' = 'ack'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "name", ["eld_utterances_independent.tsv", "eld_utterances_dev.tsv", "eld_utterances_fresh.tsv"]
)
def test_shipped_sets_read_and_cover_every_eld_da(study_task, name):
    items = read_annotations(DATA_DIR / name, study_task)
    main_tags = {u.main_da for u in items}
    eld_das = {d for a in study_task.eld_actions for d in a.das}
    assert eld_das <= main_tags
    assert {u.action for u in items} == set(study_task.eld_action_names)
    if name == "eld_utterances_independent.tsv":
        assert len(items) >= 240
        counts = {d: sum(u.main_da == d for u in items) for d in eld_das}
        assert min(counts.values()) >= 10, counts
    if name == "eld_utterances_fresh.tsv":  # every DA of the scheme, query_w too
        assert len(items) >= 120
        assert main_tags == set(study_task.dialogue_acts)


def test_speech_form_scores_the_lines_as_recognition_writes_them(tmp_path, study_task):
    body = (
        HEADER + "You're getting the RED cup, right?\tcheck\tgive_ot\tred cup\t\t\n"
        "Okay.\tacknowledge\tacknowledge\t\t\tacknowledge\n"
    )
    items = read_annotations(_write(tmp_path, body), study_task)
    heard = as_speech(items)
    assert [u.text for u in heard] == ["you're getting the red cup right", "okay"]
    assert [(u.line, u.das, u.action, u.object_values, u.after) for u in heard] == [
        (u.line, u.das, u.action, u.object_values, u.after) for u in items
    ]
    perception = ScriptedPerception(
        {
            "you're getting the red cup right": Heard("", "check", "give_ot", ot="red_cup"),
            "okay": Heard("", "acknowledge", "acknowledge"),
        }
    )
    r = evaluate_lines(study_task, perception, heard)
    assert r.da_accuracy == 1.0 and r.intent_accuracy == 1.0
    assert [line["text"] for line in r.lines] == ["you're getting the red cup right", "okay"]


def test_command_passes_speech_form(tmp_path, monkeypatch, capsys):
    import findrl.cli.evaluate_perception as ep

    seen = {}

    def fake_run(file, overrides, out, speech_form=False):
        seen.update(file=file, overrides=list(overrides), speech_form=speech_form)
        raise ValueError("stop here")

    monkeypatch.setattr(ep, "run", fake_run)
    assert main(["x.tsv", "--speech-form", "task=find_study"]) == 2
    assert seen == {"file": "x.tsv", "overrides": ["task=find_study"], "speech_form": True}
    assert main(["x.tsv"]) == 2 and seen["speech_form"] is False
    assert "stop here" in capsys.readouterr().err
