"""The held-out personas as virtual participants in sessions, and the user study that mixes them.

Each persona's defining session statistic (``/work/shared`` persona spec, issue 9), measured on
the gold of its inputs in full text-channel sessions with the robot's perception and a policy.
"""

from __future__ import annotations

import json
import re

import pytest
import torch
from torch import nn

from findrl.config import compose, group
from findrl.corpus.io import load_trials
from findrl.corpus.schema import Move
from findrl.execution import LoggingRobot, RobotConfig, SilentSpeech, TextGenerator
from findrl.interaction.execute import MoveExecutor
from findrl.interaction.perceive import Perception, PerceptionConfig, default_calibration
from findrl.interaction.persona_words import PHRASES
from findrl.interaction.session import GIVE_UP, InteractionConfig, InteractiveSession
from findrl.interaction.study import StudyConfig, UserStudyReport, measure_session
from findrl.interaction.virtual import ParticipantConfig, VirtualParticipant
from findrl.participants import PERSONAS, persona
from findrl.perception import ActionExtractor, PhoneticLexicon, PointingRecognizer
from findrl.perception.da_classifier import DaClassifier
from findrl.perception.phonetic import corpus_vocabulary, tokenize
from findrl.policies import load_policy
from findrl.task import Speaker


@pytest.fixture(scope="module")
def parts(study_task, study_corpus, study_da_folder):
    return (
        DaClassifier.load(study_da_folder, study_task),
        ActionExtractor(
            study_task,
            PhoneticLexicon.from_task(study_task, corpus_vocabulary(study_corpus, study_task)),
        ),
        corpus_vocabulary(study_corpus),
    )


class Constant(nn.Module):
    """A policy that always plays one HEL (action, DA) pair."""

    def __init__(self, task, action: str, da: str) -> None:
        super().__init__()
        self.index = list(task.hel_pairs).index((action, da))

    def forward(self, td):
        td.set("action", torch.full(td.batch_size, self.index, dtype=torch.long))
        return td


def play(task, parts, path, who, *, seed=0, trials=4, policy=None, **params):
    """One session of persona ``who`` (text channel); returns (participant, result, counts)."""
    classifier, extractor, vocabulary = parts
    perception = Perception(
        task,
        classifier,
        extractor,
        PointingRecognizer(task, default_calibration()),
        PerceptionConfig(seed=seed),
        vocabulary=vocabulary,
    )
    vp = VirtualParticipant(
        task, ParticipantConfig(), seed=seed, persona=persona(who, **params), name=f"p{seed:02d}"
    )
    session = InteractiveSession(
        task,
        policy if policy is not None else load_policy("hbatn", task, list(task.hel_pairs)),
        vp.wrap(perception),
        MoveExecutor(task, TextGenerator(task), SilentSpeech(), LoggingRobot(task, RobotConfig())),
        vp,
        path / "session.jsonl",
        InteractionConfig(trials=trials, survey=False, placement=vp.placement),
        seed=seed,
        on_move=vp.on_move,
    )
    result = session.run()
    logged = load_trials(path / "session.jsonl", task) if session.log.trials else []
    return vp, result, measure_session(task, logged, vp.record)


def inputs_of(task, parts, tmp_path, who, participants=4, trials=4, **kw):
    out = []
    for seed in range(participants):
        vp, _, _ = play(
            task, parts, tmp_path / f"{who}-{seed}", who, seed=seed, trials=trials, **kw
        )
        assert vp.record.persona == who
        out += vp.record.inputs
    return out


def _location_words(task) -> dict[str, set[str]]:
    return {loc.name: {loc.name.replace("_", " "), *loc.synonyms} for loc in task.locations}


def _names_a_location(task, text: str) -> bool:
    said = " " + " ".join(tokenize(text)) + " "
    return any(f" {w} " in said for ws in _location_words(task).values() for w in ws)


def _template_pattern(template: str) -> re.Pattern[str]:
    parts = re.split(r"\{[a-z_]+\}", template)
    return re.compile(".+".join(re.escape(p) for p in parts), re.IGNORECASE)


_OWN_PATTERNS = [
    _template_pattern(t)
    for actions in PHRASES.values()
    for das in actions.values()
    for templates in das.values()
    for t in templates
]


def test_terse_says_one_or_two_words(study_task, parts, tmp_path):
    inputs = inputs_of(study_task, parts, tmp_path, "terse")
    spoken = [g for g in inputs if g.text]
    words = [len(g.text.split()) for g in spoken]
    assert sum(words) / len(words) < 3 and max(words) <= 2
    assert not any(g.action == "give_ot_l" for g in inputs)  # O_T or L alone, never both
    # short forms of its own, not the corpus grammar's paraphrases
    assert all(any(p.fullmatch(g.text) for p in _OWN_PATTERNS) for g in spoken)


def test_over_informative_gives_object_location_and_gesture_at_once(study_task, parts, tmp_path):
    inputs = inputs_of(study_task, parts, tmp_path, "over_informative", participants=6)
    # its gives: the give moves and the corrections that give something
    gives = [g for g in inputs if g.action.startswith("give") or g.ot or g.l]
    full = [
        g
        for g in gives
        if g.ot is not None
        and g.l is not None
        and g.pointing == g.l
        and _names_a_location(study_task, g.text)
    ]
    assert len(gives) >= 20 and len(full) >= 0.8 * len(gives)


def test_vague_points_and_says_over_there(study_task, parts, tmp_path):
    inputs = inputs_of(study_task, parts, tmp_path, "vague", participants=6)
    places = [g for g in inputs if g.l is not None]
    deictic = [g for g in places if g.pointing == g.l and not _names_a_location(study_task, g.text)]
    assert len(places) >= 30 and len(deictic) >= 0.7 * len(places)
    kinds = {k.name for k in study_task.object_kinds}
    first = [g for g in inputs if g.ot is not None and g.index == 0]
    assert sum(g.ot in kinds for g in first) >= 0.5 * len(first)  # "a cup": the kind alone
    assert all(any(p.fullmatch(g.text) for p in _OWN_PATTERNS) for g in inputs if g.text)


def test_gestures_only_points_without_words(study_task, parts, tmp_path):
    inputs = inputs_of(study_task, parts, tmp_path, "gestures_only", participants=6)
    # its location moves (give L, as the env counts them): a bare <point L>, no words
    places = [g for g in inputs if g.action == "give_l"]
    bare = [g for g in places if g.text == "" and g.line == f"<point {g.l}>" and g.da == "none"]
    assert len(places) >= 30 and len(bare) >= 0.9 * len(places)
    # every location it speaks of, corrections included, carries the gesture
    assert all(g.pointing == g.l for g in inputs if g.l is not None)


def test_wrong_then_corrects_names_another_colour_first(study_task, parts, tmp_path):
    firsts = corrected = 0
    for s in range(3):
        vp, result, _ = play(study_task, parts, tmp_path / str(s), "wrong_then_corrects", seed=s)
        for t, target in enumerate(vp.record.targets):
            named = [g.ot for g in vp.record.inputs if g.trial == t and g.ot is not None]
            wrong = named[0] != target
            firsts += wrong and study_task.kind_of(named[0]) == study_task.kind_of(target)
            corrected += wrong and target in named[1:]
            # the wrong one is corrected, unless the robot found the target all the same
            assert not wrong or target in named[1:] or result.trials[t].success
    assert firsts >= 0.6 * 12 and corrected >= 0.6 * firsts


def test_changes_mind_counts_success_for_the_final_target(study_task, parts, tmp_path):
    changed = successes = 0
    for s in range(3):
        vp, result, counts = play(study_task, parts, tmp_path / str(s), "changes_mind", seed=s)
        rec = vp.record
        changed += sum(a != b for a, b in zip(rec.targets, rec.final_targets, strict=True))
        successes += counts.successes
        for t, trial in enumerate(result.trials):  # the session's own check uses the old one
            if rec.final_targets[t] != rec.targets[t]:
                assert not trial.success
    assert changed >= 3 and successes >= 8


def test_uncertain_does_not_know(study_task, parts, tmp_path):
    inputs = inputs_of(study_task, parts, tmp_path, "uncertain")
    unsure = [g for g in inputs if g.action == "none" and g.da == "reply_w"]
    assert len(unsure) >= 5 and all(g.l is None for g in unsure)
    assert all(any(p.fullmatch(g.text) for p in _OWN_PATTERNS) for g in inputs if g.text)


@pytest.mark.parametrize("patience", [5, 8])
def test_impatient_gives_up_when_the_robot_makes_no_progress(study_task, parts, tmp_path, patience):
    ack = Constant(study_task, "acknowledge", "acknowledge")
    vp, result, counts = play(
        study_task, parts, tmp_path, "impatient", trials=3, policy=ack, patience=patience
    )
    assert [t.ended for t in result.trials] == ["gave_up"] * 3
    assert vp.record.gave_up == [0, 1, 2]
    assert counts.gave_up == 3 and counts.successes == 0 and counts.trials == 3
    for t in range(3):
        said = [g for g in vp.record.inputs if g.trial == t]
        assert len(said) == patience  # gave up after `patience` inputs
        # it repeats its request: every input names its target
        assert all(g.ot == vp.record.targets[t] for g in said)
    report = UserStudyReport("acknowledge", "text", counts, by_persona={"impatient": counts})
    assert report.measures()["gave_up"] == 1.0
    assert "| impatient | 1 | 3 |" in report.to_markdown()


def test_give_up_ends_the_trial_not_the_session(study_task, parts, tmp_path):
    from findrl.interaction.session import lines_io

    classifier, extractor, vocabulary = parts
    perception = Perception(
        study_task,
        classifier,
        extractor,
        PointingRecognizer(study_task, default_calibration()),
        PerceptionConfig(),
        vocabulary=vocabulary,
    )
    session = InteractiveSession(
        study_task,
        load_policy("hbatn", study_task, list(study_task.hel_pairs)),
        perception,
        MoveExecutor(
            study_task,
            TextGenerator(study_task),
            SilentSpeech(),
            LoggingRobot(study_task, RobotConfig()),
        ),
        lines_io(["red_cup", "I need the red cup", "  Give   UP ", "green_ball", "quit"]),
        tmp_path / "s.jsonl",
        InteractionConfig(trials=3, survey=False),
    )
    result = session.run()
    assert [t.ended for t in result.trials] == ["gave_up", "quit"]
    assert result.trials[0].turns == 1 and not result.trials[0].success
    assert GIVE_UP == "give up"


def test_literal_meets_a_no_to_its_request_with_confusion(study_task, parts, tmp_path):
    no = Constant(study_task, "negate", "reply_n")
    answers, given = [], set()
    for s in range(3):
        vp, _, _ = play(study_task, parts, tmp_path / str(s), "literal", seed=s, policy=no)
        for t in range(len(vp.record.targets)):
            said = [g for g in vp.record.inputs if g.trial == t and g.accepted]
            given = {g.l for g in said[:1] if g.l is not None}
            for g in said[1:]:  # each answers HEL's bare "no"
                assert g.l is None or g.l in given, g  # never a new location
                answers.append(g)
    confused = [g for g in answers if g.da == "clarify" or g.da in ("explain", "query_yn")]
    assert len(answers) >= 30 and len(confused) >= 0.55 * len(answers)
    assert all(g.action in ("negate", "give_ot", "give_ot_l", "give_l") for g in answers)


def test_literal_says_it_has_not_told_yet(study_task):
    vp = VirtualParticipant(study_task, seed=1, persona=persona("literal"))
    target = vp.ask("Trial 1: which object will you look for? (red_cup, ...) ")
    vp.on_move(Move(Speaker.HEL, "is it this?", "check", "verify_ot", (0, 0, 0), ot="green_cup"))
    line = vp.ask("ELD> ")
    g = vp.record.inputs[-1]
    assert "haven't" in line.lower() and (g.action, g.ot) == ("give_ot", target)


def test_a_persona_session_is_seeded(study_task, parts, tmp_path):
    for who in ("vague", "impatient"):
        a, _, _ = play(study_task, parts, tmp_path / f"{who}a", who, seed=5, trials=3)
        b, _, _ = play(study_task, parts, tmp_path / f"{who}b", who, seed=5, trials=3)
        c, _, _ = play(study_task, parts, tmp_path / f"{who}c", who, seed=6, trials=3)
        log = (tmp_path / f"{who}a" / "session.jsonl").read_text()
        assert log == (tmp_path / f"{who}b" / "session.jsonl").read_text()
        assert a.record.to_dict() == b.record.to_dict()
        assert a.record.inputs != c.record.inputs


def test_every_persona_plays_a_session_with_the_gold_kept(study_task, parts, tmp_path):
    for who in PERSONAS:
        vp, result, counts = play(study_task, parts, tmp_path / who, who, trials=2)
        assert len(result.trials) == 2 and counts.inputs == len(vp.record.inputs)
        for g in vp.record.inputs:
            assert g.da in study_task.eld_action(g.action).das, (who, g)
            assert g.heard is not None and (g.pointing is None or f"<point {g.pointing}>" in g.line)


def test_the_study_mixes_personas_by_default(study_da_folder, tmp_path):
    from findrl.cli.user_study import run

    study = StudyConfig()
    assert study.personas == ["corpus", *PERSONAS]
    assert [study.persona_of(i) for i in (0, 1, len(PERSONAS) + 1)] == [
        "corpus",
        next(iter(PERSONAS)),
        "corpus",
    ]
    cfg = compose(
        [
            "+policy=hbatn",
            f"perception.da_checkpoint={study_da_folder}",
            "study.participants=4",
            "study.trials=2",
        ]
    )
    report = run(cfg, tmp_path)
    names = ["corpus", *list(PERSONAS)[:3]]
    assert list(report.by_persona) == names
    assert all(report.by_persona[n].trials == 2 for n in names)
    assert report.counts.trials == 8
    d = json.loads((tmp_path / "user_study.json").read_text())
    assert list(d["by_persona"]) == names and d["counts"]["trials"] == 8
    table = (tmp_path / "user_study.md").read_text()
    for n in (*names, "pooled"):
        assert f"| {n} |" in table
    gold = json.loads((tmp_path / "participants" / "p01" / "gold.json").read_text())
    assert gold["persona"] == names[1]


def test_the_study_of_the_corpus_participant_alone(study_task):
    study = group(compose(["study.personas=[corpus]"]), "study")
    assert study.personas == ["corpus"] and study.persona_of(7) == "corpus"


def test_an_unknown_persona_is_an_error_naming_it():
    with pytest.raises(ValueError, match=r"study\.personas\[1\] = 'patient': unknown .*terse"):
        group(compose(["study.personas=[corpus,patient]"]), "study")
    with pytest.raises(ValueError, match=r"study\.personas = \[\]"):
        StudyConfig(personas=[])


def test_a_give_l_drawn_without_a_da_is_a_gesture_not_silence(study_task, monkeypatch):
    # the corpus' give L has DA none 7% of the time: a pointing gesture alone; a persona
    # that drew it without pointing fell silent, asked again until the trial ran out
    who = persona("changes_mind")
    vp = VirtualParticipant(study_task, ParticipantConfig(), seed=0, persona=who)
    monkeypatch.setattr(vp, "_da", lambda action: "none")
    said = vp.mind._say("give_l", None, l="shelf", pointing=None)
    assert (said.action, said.da, said.l, said.pointing) == ("give_l", "none", "shelf", "shelf")
    # a worded give L keeps the gesture it drew (here none)
    monkeypatch.setattr(vp, "_da", lambda action: "instruct")
    said = vp.mind._say("give_l", None, l="shelf", pointing=None)
    assert (said.da, said.pointing) == ("instruct", None)
