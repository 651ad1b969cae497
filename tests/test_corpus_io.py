from __future__ import annotations

import json

import pytest

from findrl.cli.corpus import main as corpus_cli
from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.corpus.io import (
    CorpusError,
    dumps_trial,
    load_trials,
    read_trials,
    validate_file,
    write_trials,
)
from findrl.corpus.schema import check_trial


@pytest.fixture(scope="module")
def trials(study_task):
    return generate_corpus(study_task, SyntheticCorpusConfig(n_trials=12, seed=3))


def test_write_read_round_trip_is_identical(tmp_path, trials, study_task):
    path = write_trials(tmp_path / "c.jsonl", trials)
    back = load_trials(path, study_task)
    assert [dumps_trial(t) for t in back] == [dumps_trial(t) for t in trials]
    assert back[0].moves[0].belief == trials[0].moves[0].belief


def _corrupt(tmp_path, trials, line_no, edit):
    lines = [t.to_dict() for t in trials]
    edit(lines[line_no - 1])
    p = tmp_path / "bad.jsonl"
    p.write_text("".join(json.dumps(x) + "\n" for x in lines))
    return p


@pytest.mark.parametrize(
    ("edit", "field", "value"),
    [
        (lambda t: t["moves"][2].update(da="shout"), "moves[2].da", "shout"),
        (lambda t: t["moves"][1].update(action="give_ot"), "moves[1].action", "give_ot"),
        (lambda t: t["moves"][0].update(belief=[0, 3, 0]), "moves[0].belief", [0, 3, 0]),
        (lambda t: t["moves"][0].update(l="attic"), "moves[0].l", "attic"),
        (lambda t: t["moves"][0].update(speaker="ROBOT"), "moves[0].speaker", "ROBOT"),
        (lambda t: t.update(target="purple_cup"), "target", "purple_cup"),
        (lambda t: t["placement"].update(red_cup="garage"), "placement.red_cup", "garage"),
        (lambda t: t.pop("moves"), "moves", None),
        (lambda t: t.update(colour="x"), "colour", "x"),
        (lambda t: t["moves"][0].update(gold={"mood": "happy"}), "moves[0].gold.mood", "happy"),
    ],
)
def test_bad_line_names_file_line_field_and_value(tmp_path, trials, study_task, edit, field, value):
    p = _corrupt(tmp_path, trials, 5, edit)
    with pytest.raises(CorpusError) as e:
        list(read_trials(p, study_task))
    assert e.value.line == 5 and e.value.problem.field == field and e.value.problem.value == value
    assert str(p) in str(e.value) and ":5:" in str(e.value) and field in str(e.value)


def test_reading_streams_until_the_bad_line(tmp_path, trials, study_task):
    p = _corrupt(tmp_path, trials, 4, lambda t: t.update(task="kitchen"))
    it = read_trials(p, study_task)
    assert [next(it).id for _ in range(3)] == [t.id for t in trials[:3]]
    with pytest.raises(CorpusError, match=":4:"):
        next(it)


def test_invalid_json_and_duplicate_ids(tmp_path, trials, study_task):
    p = tmp_path / "c.jsonl"
    p.write_text(dumps_trial(trials[0]) + "\n{not json\n" + dumps_trial(trials[0]) + "\n")
    problems = validate_file(p, study_task)
    assert [(x.line, x.problem.field) for x in problems] == [(2, "<json>"), (3, "id")]


def test_validate_reports_every_problem_and_cli_exits_nonzero(tmp_path, trials, study_task, capsys):
    lines = [t.to_dict() for t in trials]
    lines[1]["moves"][0]["da"] = "shout"
    lines[1]["moves"][1]["belief"] = [9, 9, 9]
    lines[6]["target"] = "unicorn"
    p = tmp_path / "bad.jsonl"
    p.write_text("".join(json.dumps(x) + "\n" for x in lines))
    problems = validate_file(p, study_task)
    assert [(x.line, x.problem.field) for x in problems] == [
        (2, "moves[0].da"),
        (2, "moves[1].belief"),
        (7, "target"),
    ]
    assert corpus_cli(["validate", str(p)]) == 1
    out = capsys.readouterr().out
    assert "3 problem(s)" in out and "line 7" in out and "unicorn" in out
    good = write_trials(tmp_path / "good.jsonl", trials)
    assert corpus_cli(["validate", str(good)]) == 0


def test_empty_file_is_an_error(tmp_path, study_task):
    p = tmp_path / "empty.jsonl"
    p.write_text("\n")
    with pytest.raises(CorpusError, match="no trial"):
        load_trials(p, study_task)


def test_write_is_atomic(tmp_path, trials, study_task):
    p = write_trials(tmp_path / "c.jsonl", trials[:2])

    def exploding():
        yield trials[0]
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError):
        write_trials(p, exploding())
    assert len(load_trials(p, study_task)) == 2  # the old file is intact
    assert sorted(x.name for x in tmp_path.iterdir()) == ["c.jsonl"]  # no temp file left


def test_check_trial_accepts_every_generated_trial(trials, study_task):
    assert all(check_trial(t.to_dict(), study_task) == [] for t in trials)


def _first_eld_give(t):
    return next(m for m in t["moves"] if m["speaker"] == "ELD" and m["action"] == "give_ot")


def _first_hel(t, action):
    return next(m for m in t["moves"] if m["speaker"] == "HEL" and m["action"] == action)


@pytest.mark.parametrize(
    ("edit", "field", "message"),
    [
        # names that are not strings (a list or an object where a name belongs)
        (lambda t: t.update(target=["red_cup"]), "target", "expected a name"),
        (lambda t: t["placement"].update(red_cup=["drawer"]), "placement.red_cup", "a name"),
        (lambda t: t["moves"][0].update(da={"tag": "instruct"}), "moves[0].da", "a name"),
        (lambda t: t["moves"][0].update(action=["give_ot"]), "moves[0].action", "a name"),
        (lambda t: t["moves"][0].update(speaker=["ELD"]), "moves[0].speaker", "a name"),
        (lambda t: t["moves"][0].update(gold={"da": ["x"]}), "moves[0].gold.da", "a string"),
        # a DA that its action does not allow; a give or verify without its slot
        (lambda t: _first_eld_give(t).update(da="reply_y"), None, "not a dialogue act of ELD"),
        (lambda t: _first_hel(t, "verify_o").update(da="instruct"), None, "of HEL verify_o"),
        (lambda t: _first_eld_give(t).update(ot=None), None, "ELD give_ot needs its 'ot'"),
        (lambda t: _first_hel(t, "verify_l").update(l=None), None, "verify_l needs its 'l'"),
    ],
)
def test_type_and_task_errors_are_problems_not_exceptions(
    tmp_path, trials, study_task, edit, field, message
):
    p = _corrupt(tmp_path, trials, 3, edit)
    problems = validate_file(p, study_task)
    assert len(problems) == 1 and problems[0].line == 3, problems
    assert message in problems[0].problem.message
    if field is not None:
        assert problems[0].problem.field == field


def test_bad_bytes_long_lines_deep_nesting_and_folders_name_the_line(tmp_path, trials, study_task):
    good = [dumps_trial(t).encode() + b"\n" for t in trials[:3]]
    cases = {
        "latin1": b'{"id": "caf\xe9"}\n',
        "binary": b"\x00\x8a\xff\xfe garbage\n",
        "deep": b"[" * 100_000 + b"]" * 100_000 + b"\n",
        "deep9": json.dumps({"a": [[[[[[[[[1]]]]]]]]]}).encode() + b"\n",
        "long": b'"' + b"a" * (2 << 20) + b'"\n',
    }
    expected = {
        "latin1": "not UTF-8: byte 12 of the line (0xe9)",
        "binary": "not UTF-8",
        "deep": "nested deeper than 8 levels",
        "deep9": "nested deeper than 8 levels",
        "long": "longer than 1,048,576",
    }
    for name, bad in cases.items():
        p = tmp_path / f"{name}.jsonl"
        p.write_bytes(good[0] + bad + good[1])
        problems = validate_file(p, study_task)
        assert [lp.line for lp in problems] == [2], (name, problems)
        assert expected[name] in problems[0].problem.message, (name, problems)
        with pytest.raises(CorpusError, match=rf"{name}\.jsonl:2: "):
            load_trials(p, study_task)
    with pytest.raises(CorpusError, match="is a folder; expected a file"):
        load_trials(tmp_path, study_task)
    assert corpus_cli(["validate", str(tmp_path)]) == 2


def test_a_session_log_holds_elds_wh_question_as_action_none(trials, study_task):
    # perception perceives a wh-question to the robot ("where did you look?": query_w, a DA no
    # ELD action allows) as ELD's action none: a session log holds it and loads again
    from findrl.perception.da_phrases import unused_eld_das

    assert unused_eld_das(study_task) == ("query_w",)
    t = trials[0].to_dict()
    moves = t["moves"]
    hel = next(i for i, m in enumerate(moves) if m["speaker"] == "HEL")
    asked = {**moves[hel - 1], "text": "where did you look", "da": "query_w", "action": "none"}
    asked.update(ot=None, l=None, o=None, pointing=None, ho_action=None, ho_target=None)
    asked.pop("gold", None)
    t["moves"] = [*moves[:hel], asked, *moves[hel:]]
    assert check_trial({**t, "source": "session"}, study_task) == []
    # anywhere else (a corpus) the move is not one of ELD none's, nor in a session another
    # action's
    for raw in ({**t, "source": "synthetic"}, {**t, "source": "human"}):
        (problem,) = check_trial(raw, study_task)
        assert problem.field == f"moves[{hel}].da" and "of ELD none" in problem.message
    other = {**asked, "action": "acknowledge"}
    raw = {**t, "source": "session", "moves": [*moves[:hel], other, *moves[hel:]]}
    (problem,) = check_trial(raw, study_task)
    assert "of ELD acknowledge" in problem.message
