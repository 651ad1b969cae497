"""The user study with virtual participants: the participant, the measures, the entry point."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from findrl.corpus.io import load_trials
from findrl.corpus.schema import Move, Trial, TrialSource
from findrl.execution import LoggingRobot, RobotConfig, SilentSpeech, TextGenerator
from findrl.interaction.execute import MoveExecutor
from findrl.interaction.perceive import Perception, PerceptionConfig, default_calibration
from findrl.interaction.session import InteractionConfig, InteractiveSession, parse_gestures
from findrl.interaction.study import StudyConfig, UserStudyReport, judge_input, measure_session
from findrl.interaction.virtual import (
    Channel,
    GoldInput,
    HelContext,
    ParticipantConfig,
    ParticipantRecord,
    VirtualParticipant,
    acceptable_das,
)
from findrl.perception import ActionExtractor, PhoneticLexicon, PointingRecognizer
from findrl.perception.da_classifier import DaClassifier
from findrl.perception.phonetic import corpus_vocabulary, tokenize
from findrl.perception.voices import HELD_OUT, VOICE_SET, Voice
from findrl.policies import load_policy
from findrl.task import Speaker

ROOT = Path(__file__).resolve().parents[1]
SESSION = TrialSource.session


@pytest.fixture(scope="module")
def parts(study_task, study_corpus, study_da_folder):
    vocabulary = corpus_vocabulary(study_corpus, study_task)
    return (
        DaClassifier.load(study_da_folder, study_task),
        ActionExtractor(study_task, PhoneticLexicon.from_task(study_task, vocabulary)),
        corpus_vocabulary(study_corpus),
    )


def play(task, parts, tmp_path, *, seed=0, trials=4, channel="text", recognizer=None, speed=150):
    """One virtual participant's session with HBATN; returns (participant, result, log trials)."""
    classifier, extractor, vocabulary = parts
    cfg = PerceptionConfig(seed=seed)
    if recognizer is not None:
        cfg.speech = recognizer.config
    perception = Perception(
        task,
        classifier,
        extractor,
        PointingRecognizer(task, default_calibration()),
        cfg,
        vocabulary=vocabulary,
        recognizer=recognizer,
    )
    vp = VirtualParticipant(
        task, ParticipantConfig(channel=channel, speed=speed), seed=seed, wav_dir=tmp_path / "wav"
    )
    session = InteractiveSession(
        task,
        load_policy("hbatn", task, list(task.hel_pairs)),
        vp.wrap(perception),
        MoveExecutor(task, TextGenerator(task), SilentSpeech(), LoggingRobot(task, RobotConfig())),
        vp,
        tmp_path / "session.jsonl",
        InteractionConfig(trials=trials, survey=False, placement=vp.placement),
        seed=seed,
        on_move=vp.on_move,
    )
    result = session.run()
    return vp, result, load_trials(tmp_path / "session.jsonl", task)


def test_a_virtual_participant_finds_its_objects_with_hbatn(study_task, parts, tmp_path):
    vp, result, logged = play(study_task, parts, tmp_path, trials=6)
    assert len(result.trials) == 6
    assert sum(t.success for t in result.trials) >= 5, result.to_markdown()
    assert [t.target for t in result.trials] == vp.record.targets
    c = measure_session(study_task, logged, vp.record)
    assert c.trials == 6 and c.successes == sum(t.success for t in result.trials)
    assert c.inputs == len(vp.record.inputs) and c.taken_in == sum(t.turns for t in result.trials)


def test_the_same_seed_gives_the_same_session(study_task, parts, tmp_path):
    a, _, _ = play(study_task, parts, tmp_path / "a", seed=5, trials=3)
    b, _, _ = play(study_task, parts, tmp_path / "b", seed=5, trials=3)
    c, _, _ = play(study_task, parts, tmp_path / "c", seed=6, trials=3)
    text = (tmp_path / "a" / "session.jsonl").read_text()
    assert text == (tmp_path / "b" / "session.jsonl").read_text()
    assert a.record.to_dict() == b.record.to_dict()
    assert text != (tmp_path / "c" / "session.jsonl").read_text()
    assert a.record.inputs != c.record.inputs


def test_the_gold_record_is_what_was_said(study_task, parts, tmp_path):
    vp, _, logged = play(study_task, parts, tmp_path, seed=2, trials=4)
    by_index = {int(t.id.rsplit("-", 1)[1]): t for t in logged}
    gestures = 0
    for g in vp.record.inputs:
        words, said = parse_gestures(g.line)
        assert words == g.text  # channel text: the line is the sentence
        assert said == ([("point", g.pointing)] if g.pointing else [])
        assert g.da in study_task.eld_action(g.action).das
        assert (g.ot is not None) == (g.action in ("give_ot", "give_ot_l") or g.ot is not None)
        gestures += g.pointing is not None
        if g.accepted:
            m = by_index[g.trial].moves[g.move]
            assert m.speaker is Speaker.ELD and m.text == g.text == g.heard["text"]
            assert (m.da, m.action, m.ot, m.l) == tuple(
                g.heard[k] for k in ("da", "action", "ot", "l")
            )
        else:
            assert g.problem and g.heard["problem"] and g.problem == g.heard["problem"]
        assert [w for w, _ in g.gestures] == ([g.pointing] if g.pointing else [])
        # HEL's move just before the input, as the session logged it
        hel = [m for m in by_index[g.trial].moves if m.speaker is Speaker.HEL]
        if g.accepted:
            before = [m for m in by_index[g.trial].moves[: g.move] if m.speaker is Speaker.HEL]
            assert g.after == (before[-1].action if before else None)
        else:
            assert g.after is None or g.after in {m.action for m in hel}
    assert gestures > 0
    saved = vp.record.save(tmp_path / "gold.json")
    assert ParticipantRecord.load(saved) == vp.record
    # the HEL moves' true situation: one context per logged HEL move
    hel = [
        (i, j)
        for i, t in by_index.items()
        for j, m in enumerate(t.moves)
        if m.speaker is Speaker.HEL
    ]
    assert [(h.trial, h.move) for h in vp.record.hel] == hel


def _eld(text, da, action, *, ot=None, l=None, pointing=None):
    return Move(Speaker.ELD, text, da, action, (0, 0, 0), ot=ot, l=l, pointing=pointing)


def _hel(action, da, *, ot=None, l=None, o=None):
    return Move(Speaker.HEL, "", da, action, (0, 0, 0), ot=ot, l=l, o=o)


def _input(
    trial,
    index,
    text,
    da,
    action,
    heard,
    *,
    ot=None,
    l=None,
    pointing=None,
    move=None,
    gestures=(),
    words=None,
):
    return GoldInput(
        trial,
        index,
        text,
        da,
        action,
        ot,
        l,
        pointing,
        text,
        accepted=move is not None,
        move=move,
        problem=None if move is not None else heard["problem"],
        heard={"ot": None, "l": None, "pointing": None, "problem": None, **heard},
        gestures=[list(x) for x in gestures],
        words_gold=words[0] if words else None,
        words_heard=words[1] if words else None,
    )


def test_the_measures_on_a_hand_made_log(study_task):
    place = {o: "drawer" for o in study_task.object_names}
    # trial 0: a wrong DA answered by a redundant request O_T, a missed gesture (asked again),
    # then the drawer, the red cup shown and accepted
    t0 = Trial(
        "find_study-p00-000", "find_study", place, "red_cup", False, source=TrialSource.session
    )
    t0.moves = [
        _eld("I need the red cup", "query_yn", "give_ot", ot="red_cup"),
        _hel("request_ot", "query_w"),
        _eld("in the drawer", "instruct", "give_l", l="drawer", pointing="drawer"),
        _hel("verify_l", "check", l="drawer"),
        _eld("yes", "reply_y", "affirm"),
        _hel("verify_o", "check", ot="red_cup", l="drawer", o="red_cup"),
        _eld("that's it", "reply_y", "affirm"),
    ]
    give_l = {"text": "in the drawer", "da": "instruct", "action": "give_l", "l": "drawer"}
    missed = {
        "text": "in the drawer",
        "da": "none",
        "action": "none",
        "problem": "Sorry, I didn't see where you pointed.",
        "problem_kind": "missed_gesture",
    }
    inputs = [
        _input(
            0,
            0,
            "I need the red cup",
            "instruct",
            "give_ot",
            ot="red_cup",
            move=0,
            heard={
                "text": "I need the red cup",
                "da": "query_yn",
                "action": "give_ot",
                "ot": "red_cup",
                "classifier_da": "instruct",  # the classifier was right; perception refitted
            },
        ),
        _input(
            0,
            1,
            "in the drawer",
            "instruct",
            "give_l",
            missed,
            l="drawer",
            pointing="drawer",
            gestures=[("drawer", None)],
        ),
        _input(
            0,
            2,
            "in the drawer",
            "instruct",
            "give_l",
            {**give_l, "pointing": "drawer"},
            l="drawer",
            pointing="drawer",
            move=2,
            gestures=[("drawer", "drawer")],
        ),
        _input(
            0,
            3,
            "yes",
            "reply_y",
            "affirm",
            {"text": "yes", "da": "reply_y", "action": "affirm"},
            move=4,
        ),
        _input(
            0,
            4,
            "that's it",
            "reply_y",
            "affirm",
            {"text": "that's it", "da": "reply_y", "action": "affirm", "classifier_da": "state_y"},
            move=6,
        ),
    ]
    # trial 1 (speech): "red cup" recognised as nonsense (asked again), then as the green cup
    t1 = Trial(
        "find_study-p00-001", "find_study", place, "red_cup", False, source=TrialSource.session
    )
    t1.moves = [
        _eld("i need the green cup", "instruct", "give_ot", ot="green_cup"),
        _hel("verify_ot", "check", ot="green_cup"),
    ]
    inputs += [
        _input(
            1,
            0,
            "I need the red cup.",
            "instruct",
            "give_ot",
            {
                "text": "bread cop",
                "da": "none",
                "action": "none",
                "problem": "Sorry, I don't know 'bread', 'cop'.",
            },
            ot="red_cup",
            words=(["give_ot", "red_cup", None], ["none", None, None]),
        ),
        _input(
            1,
            1,
            "I need the red cup.",
            "instruct",
            "give_ot",
            {
                "text": "i need the green cup",
                "da": "instruct",
                "action": "give_ot",
                "ot": "green_cup",
            },
            ot="red_cup",
            move=0,
            words=(["give_ot", "red_cup", None], ["give_ot", "green_cup", None]),
        ),
    ]
    hel = [
        HelContext(0, 1, True, False, None),
        HelContext(0, 3, True, True, "drawer"),
        HelContext(0, 5, True, True, "drawer"),
        HelContext(1, 1, True, False, None),
    ]
    record = ParticipantRecord("p00", 0, place, ["red_cup", "red_cup"], [False, False], inputs, hel)
    c = measure_session(study_task, [t0, t1], record)
    assert (c.trials, c.successes, c.inputs, c.taken_in, c.asked_again) == (2, 1, 7, 5, 2)
    assert (c.wrong_da, c.ssre, c.gestures, c.wrong_pointing) == (1, 2, 2, 1)
    assert c.wrong_classifier_da == 1  # "that's it": the classifier said state_y, gold reply_y
    # no correction among them: every input has one gold DA, the single label counts the same
    # (the plain wrong DA, "I need the red cup" perceived query_yn, is wrong either way)
    assert all(g.das == [g.da] for g in record.inputs)
    assert (c.wrong_da_single_label, c.wrong_classifier_da_single_label) == (1, 1)
    assert (c.wrong_da_correction, c.wrong_da_misheard) == (0, 0)  # typed: none misheard
    assert c.non_eligible == 3 and dict(c.rules) == {"redundant_request_ot": 1, "asked_again": 2}
    assert (c.error_free, c.error_free_non_eligible) == (3, 0)
    m = UserStudyReport("hbatn", "text", c).measures()
    assert m["avg_turns"] == 3.5 and m["success_rate"] == 0.5 and m["wrong_pointing"] == 0.5
    assert m["wrong_da"] == 1 / 5 and m["non_eligible"] == 3 / 7 and m["policy_accuracy"] == 1.0
    assert m["wrong_da_classifier"] == 1 / 5
    # a precondition broken on the truth: verify L before ELD said any location
    t1.moves[1] = _hel("verify_l", "check", l="shelf")
    c = measure_session(study_task, [t0, t1], record)
    assert dict(c.rules) == {"redundant_request_ot": 1, "asked_again": 2, "precondition": 1}
    assert (c.words, c.word_errors) == (0, 0)  # typed text: no word accuracy
    # the same record spoken: every input with words counts its recognised words against the
    # gold ones ("i need the red cup" -> "bread cop": 5 errors; -> "... green cup": 1)
    record.voice = "flite:slt@150"
    c = measure_session(study_task, [t0, t1], record)
    assert (c.words, c.word_errors) == (5 + 3 + 3 + 1 + 2 + 5 + 5, 5 + 1)
    # a correction ("no, the drawer") perceived as give L never has its negation DA, but it
    # carries its give action's instruction too: perceived instruct, it is right; the single
    # label counts it wrong, as before
    said = record.inputs[2]
    record.inputs[2] = dataclasses.replace(said, action="negate", da="reply_n")
    assert record.inputs[2].das == ["reply_n", "instruct"]
    c = measure_session(study_task, [t0, t1], record)
    assert (c.wrong_da, c.wrong_da_correction, c.wrong_da_misheard) == (1, 0, 0)
    assert (c.wrong_da_single_label, c.wrong_classifier_da_single_label) == (2, 2)
    assert c.error_free == 3  # the correction perceived as its give is still error-free
    m = UserStudyReport("hbatn", "wav", c).measures()
    assert (m["wrong_da"], m["wrong_da_single_label"]) == (1 / 5, 2 / 5)
    # ... perceived with a DA that is neither (reply_w: an answer to a wh-question) it is wrong
    wrong = dataclasses.replace(
        record.inputs[2], heard={**record.inputs[2].heard, "da": "reply_w", "classifier_da": None}
    )
    record.inputs[2] = wrong
    c = measure_session(study_task, [t0, t1], record)
    assert (c.wrong_da, c.wrong_da_correction, c.wrong_da_single_label) == (2, 1, 2)
    record.inputs[2] = said
    c = measure_session(study_task, [t0, t1], record)
    v = UserStudyReport("hbatn", "wav", c, by_voice={"flite:slt@150": c}).measures()
    assert v["word_accuracy"] == 1 - 6 / 24
    table = UserStudyReport("hbatn", "text", c).to_markdown()
    assert "| Avg. #Turns | Success Rate | Non-eligible Actions | SSREs | Wrong DAs |" in table
    assert "| paper | 6.3 | 96.00% | 9.80% | 6.40% | 15.14% | 13.64% | 98.11% |" in table
    assert "By voice" not in table
    spoken = UserStudyReport("hbatn", "wav", c, by_voice={"flite:slt@150": c})
    assert "| flite:slt@150 (held out) | 1 | 2 | 24 | 0.750 | 50.00% |" in spoken.to_markdown()
    assert spoken.to_json()["by_voice"]["flite:slt@150"]["counts"]["word_errors"] == 6


def test_the_study_mixes_voices_with_the_held_out_one():
    study = StudyConfig()
    assert (study.participants, study.trials) == (12, 6)
    voices = [Voice.parse(study.voice_of(i)) for i in range(study.participants)]
    assert {(v.engine, v.name) for v in voices} == {(v.engine, v.name) for v in VOICE_SET}
    assert (HELD_OUT.engine, HELD_OUT.name) in {(v.engine, v.name) for v in voices}
    assert {v.rate for v in voices} == {175}  # no @rate: Voice.parse's default, overridden below
    assert len({study.persona_of(i) for i in range(study.participants)}) == len(study.personas)
    assert StudyConfig(voices=["en-us"]).voice_of(7) == "en-us"
    with pytest.raises(ValueError, match=r"study\.voices\[1\] = 'flite:nobody'.*allowed: kal"):
        StudyConfig(voices=["en-us", "flite:nobody"])
    with pytest.raises(ValueError, match=r"study\.voices = \[\]: expected at least one"):
        StudyConfig(voices=[])


def test_the_entry_point_writes_the_table(study_da_folder, tmp_path):
    run_dir = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "findrl.user_study",
            "+policy=hbatn",
            f"perception.da_checkpoint={study_da_folder}",
            "study.participants=2",
            "study.trials=2",
            f"hydra.run.dir={run_dir}",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
        env={**os.environ, "FINDRL_CACHE": str(tmp_path / "cache")},
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    table = (run_dir / "user_study.md").read_text()
    assert "| hbatn (text) |" in table and "RL Policy Acc." in table
    d = json.loads((run_dir / "user_study.json").read_text())
    assert d["counts"]["participants"] == 2 and d["counts"]["trials"] == 4
    assert 0.0 <= d["measures"]["success_rate"] <= 1.0
    for p in ("p00", "p01"):
        folder = run_dir / "participants" / p
        assert (folder / "session.jsonl").exists() and (folder / "gold.json").exists()
    with pytest.raises(ValueError, match=r"study\.participant\.channel = 'phone'"):
        ParticipantConfig(channel="phone")


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_ssres_are_counted_from_real_recognition(study_task, study_corpus, parts, tmp_path):
    from findrl.perception.recognition import SpeechConfig, SpeechRecognizer

    rec = SpeechRecognizer(study_task, trials=study_corpus, config=SpeechConfig(channel="wav"))
    rates = []
    for speed in (150, 450):  # espeak-ng's words per minute: fast speech is misrecognised
        vp, _, logged = play(
            study_task,
            parts,
            tmp_path / str(speed),
            seed=1,
            trials=2,
            channel=Channel.wav,
            recognizer=rec,
            speed=speed,
        )
        spoken = [g for g in vp.record.inputs if g.text]
        for g in spoken:  # each spoken input went through a WAV file, its gold text beside it
            wav = Path(g.line.split(" <")[0])
            assert wav.suffix == ".wav" and wav.with_suffix(".txt").read_text().strip() == g.text
        c = measure_session(study_task, logged, vp.record)
        flagged = [g for g in vp.record.inputs if judge_input(g).ssre]
        assert len(flagged) == c.ssre
        for g in flagged:  # recognition changed the words and lost what the move gives
            assert tokenize(g.heard["text"]) != tokenize(g.text)
            assert not g.accepted or g.words_heard != g.words_gold
        for g in spoken:  # a recognition that keeps the move's task words is no SSRE
            if g.accepted and g.words_gold == g.words_heard:
                assert not judge_input(g).ssre
        rates.append(c.ssre / c.inputs)
    assert any(tokenize(g.heard["text"]) != tokenize(g.text) for g in spoken)
    assert rates[1] > rates[0]


def test_acceptable_das_of_corrections_and_plain_moves(tmp_path):
    # a negation with a correction carries its negation's DA and its give action's
    both = ["reply_n", "instruct"]
    assert acceptable_das("reply_n", "negate", None, "shelf", "No, shelf.") == both
    said = "Hang on, I meant the red cup."
    assert acceptable_das("clarify", "negate", "red_cup", None, said) == ["clarify", "instruct"]
    assert acceptable_das("state_n", "negate", None, "shelf", "Not there, is it on the shelf?") == [
        "state_n",
        "query_yn",
    ]
    assert acceptable_das("instruct", "negate", None, "shelf", "Look elsewhere, the shelf.") == [
        "instruct"
    ]
    # a bare negation, a give, a gesture alone: the gold DA alone
    assert acceptable_das("reply_n", "negate", None, None, "No.") == ["reply_n"]
    assert acceptable_das("instruct", "give_l", None, "shelf", "Try the shelf.") == ["instruct"]
    assert acceptable_das("reply_n", "negate", None, "shelf", "") == ["reply_n"]
    # the record keeps the primary DA in ``da`` and writes the set; loading derives it again
    g = GoldInput(0, 0, "No, shelf.", "reply_n", "negate", None, "shelf", None, "No, shelf.")
    rec = ParticipantRecord("p00", 0, {"red_cup": "shelf"}, ["red_cup"], [True], [g], [])
    path = rec.save(tmp_path / "gold.json")
    d = json.loads(path.read_text())
    assert (d["inputs"][0]["da"], d["inputs"][0]["das"]) == ("reply_n", ["reply_n", "instruct"])
    back = ParticipantRecord.load(path)
    assert back.inputs[0].das == ["reply_n", "instruct"] and back.inputs[0].da == "reply_n"


def test_a_location_after_hel_asked_where_is_right_as_instruct_and_reply_w(tmp_path):
    # the corpus' usual DA there is reply_w; the personas' word lists say instruct
    after = "request_l"
    assert acceptable_das("instruct", "give_l", None, "shelf", "Shelf.", after=after) == [
        "instruct",
        "reply_w",
    ]
    assert acceptable_das("reply_w", "give_l", None, "shelf", "Shelf.", after=after) == [
        "reply_w",
        "instruct",
    ]
    # another DA, another action or another question: the gold alone
    assert acceptable_das("query_yn", "give_l", None, "shelf", "Shelf?", after=after) == [
        "query_yn"
    ]
    assert acceptable_das("instruct", "give_ot", "red_cup", None, "Red cup.", after=after) == [
        "instruct"
    ]
    assert acceptable_das("instruct", "give_l", None, "shelf", "Shelf.", after="request_ot") == [
        "instruct",
        "reply_w",
    ]
    for other in (None, "verify_l", "verify_o", "negate"):
        assert acceptable_das("instruct", "give_l", None, "shelf", "Shelf.", after=other) == [
            "instruct"
        ]
    # the record keeps HEL's previous action; a record written before it loads as None
    g = GoldInput(0, 1, "Shelf.", "instruct", "give_l", None, "shelf", None, "Shelf.", after=after)
    rec = ParticipantRecord("p00", 0, {"red_cup": "shelf"}, ["red_cup"], [True], [g], [])
    back = ParticipantRecord.load(rec.save(tmp_path / "gold.json"))
    assert back.inputs[0].after == after and back.inputs[0].das == ["instruct", "reply_w"]
    d = json.loads((tmp_path / "gold.json").read_text())
    del d["inputs"][0]["after"]
    (tmp_path / "old.json").write_text(json.dumps(d))
    assert ParticipantRecord.load(tmp_path / "old.json").inputs[0].das == ["instruct"]


def test_an_indirect_request_is_right_as_instruct_and_as_query_yn():
    # a request worded as a question about the hearer: query_yn in form (the corpus'
    # convention), instruct in function (the personas'); either gold DA takes the other
    for said in (
        "Can you bring me the red cup?",
        "Hey, hmm, could you get me the red cup?",
        "Do you mind fetching the red cup?",
        "Have you got my red cup, please?",
    ):
        assert acceptable_das("instruct", "give_ot", "red_cup", None, said) == [
            "instruct",
            "query_yn",
        ], said
        assert acceptable_das("query_yn", "give_ot", "red_cup", None, said) == [
            "query_yn",
            "instruct",
        ], said
    # after "where should I look?" it answers the question too
    assert acceptable_das(
        "instruct", "give_l", None, "shelf", "Could you look on the shelf?", after="request_l"
    ) == ["instruct", "reply_w", "query_yn"]
    # a yes/no question about the world, a plain instruction, a slot-less move: unchanged
    assert acceptable_das("query_yn", "give_l", None, "shelf", "Could it be on the shelf?") == [
        "query_yn"
    ]
    assert acceptable_das("instruct", "give_ot", "red_cup", None, "Bring me the red cup.") == [
        "instruct"
    ]
    assert acceptable_das("reply_y", "affirm", None, None, "Can you believe it? Yes.") == [
        "reply_y"
    ]
