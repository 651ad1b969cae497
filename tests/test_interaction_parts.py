"""The interactive session's parts: HEL's tracked state, the session log, the survey, and
perception's rules (acknowledgements, context, confidence)."""

from __future__ import annotations

import pytest

from findrl.corpus.io import load_trials
from findrl.corpus.schema import Move
from findrl.interaction.log import SessionLog
from findrl.interaction.perceive import Perception, PerceptionConfig, default_calibration
from findrl.interaction.session import InputProblem
from findrl.interaction.survey import (
    GROUPS,
    QUESTIONS,
    SurveyAnswers,
    ask_survey,
    group_means,
    survey_table,
)
from findrl.interaction.tracker import TrialTracker
from findrl.perception import ActionExtractor, PointingRecognizer
from findrl.perception.da_classifier import DaClassifierConfig, DaContext
from findrl.task import Speaker

from .conftest import STUDY_PLACEMENT as PLACEMENT


@pytest.fixture
def tracker(study_task):
    return TrialTracker(study_task, PLACEMENT, seed=0)


# -- tracker --------------------------------------------------------------------------------
def test_tracker_follows_a_successful_trial(study_task, tracker):
    pairs = list(study_task.hel_pairs)
    assert tracker.state == (0, 0, 0)
    assert not tracker.action_mask(pairs)[pairs.index(("verify_o", "check"))]
    tracker.eld_move("give_ot", "instruct", ot="red_cup")
    assert tracker.state == (1, 0, 0)
    tracker.hel_move("request_l", "query_w")
    tracker.eld_move("give_l", "instruct", l="drawer")
    assert tracker.state == (1, 1, 0)
    assert tracker.action_mask(pairs).all()
    shown = tracker.hel_move("verify_o", "check")
    # the believed object is where ELD said: HEL takes out exactly that one
    assert (shown.l, shown.o, shown.ot) == ("drawer", "red_cup", "red_cup")
    assert tracker.state == (1, 1, 1)
    obs = tracker.observation(pairs)
    assert obs["observation"].shape == (1, 9 + 7 + len(study_task.dialogue_acts))
    assert obs["observation"].sum() == 5  # one-hot: 3 slots, ELD action, ELD DA


def test_hel_takes_out_the_believed_type_else_its_kind(tracker):
    tracker.eld_move("give_ot_l", "instruct", ot="green_cup", l="drawer")
    # the drawer holds red_cup and yellow_ball: no green cup, and a cup beats a ball
    assert tracker.hel_move("verify_o", "check").o == "red_cup"
    tracker.eld_move("give_ot", "instruct", ot="cup")  # a bare kind
    assert tracker.hel_move("verify_o", "check").o == "red_cup"
    tracker.eld_move("give_ot", "instruct", ot="ball")
    assert tracker.hel_move("verify_o", "check").o == "yellow_ball"


def test_negating_the_believed_object_rejects_ot(tracker):
    tracker.eld_move("give_ot_l", "instruct", ot="green_cup", l="shelf")
    shown = tracker.hel_move("verify_o", "check")
    assert shown.o == "green_cup"
    tracker.eld_move("negate", "reply_n")
    assert tracker.state == (2, 1, 2)
    assert "shelf" not in tracker.eliminated  # the location was not what was wrong
    tracker.eld_move("give_ot", "instruct", ot="red_ball")
    assert tracker.state == (1, 1, 0)


def test_negating_a_location_crosses_it_off(tracker):
    tracker.eld_move("give_ot_l", "instruct", ot="red_cup", l="shelf")
    assert tracker.hel_move("verify_l", "check").l == "shelf"
    tracker.eld_move("negate", "reply_n")
    assert tracker.state == (1, 2, 0)
    assert tracker.eliminated == {"shelf"}
    # HEL looks elsewhere next: never at a crossed-off location
    looked = tracker.hel_move("verify_o", "check")
    assert looked.l in {"drawer", "cabinet"}
    assert tracker.state[1] == 1


def test_hel_not_here_eliminates_its_location(tracker):
    tracker.eld_move("give_ot_l", "instruct", ot="red_cup", l="cabinet")
    assert tracker.hel_move("verify_o", "check").o == "yellow_cup"  # same kind, not the one
    result = tracker.hel_move("negate", "state_n")
    assert result.not_here and result.l == "cabinet"
    assert tracker.state == (1, 0, 0) and "cabinet" in tracker.eliminated


def test_tracker_is_seeded(study_task):
    def run(seed):
        t = TrialTracker(study_task, PLACEMENT, seed=seed)
        t.eld_move("give_ot", "instruct", ot="white_ball")
        return [t.hel_move("verify_o", "check").l for _ in range(3)]

    assert run(3) == run(3)


def test_tracker_rejects_bad_input(study_task, tracker):
    with pytest.raises(ValueError, match="placement"):
        TrialTracker(study_task, {"red_cup": "attic"})
    with pytest.raises(ValueError, match="allowed"):
        tracker.eld_move("dance", "instruct")
    with pytest.raises(ValueError, match="needs its slot values"):
        tracker.eld_move("give_l", "instruct")


# -- session log ----------------------------------------------------------------------------
def test_session_log_is_a_valid_corpus_after_every_move(study_task, tmp_path):
    log = SessionLog(tmp_path / "session.jsonl", study_task.name, "s0")
    log.start_trial(PLACEMENT, target="red_cup")
    assert not (tmp_path / "session.jsonl").exists()  # a trial without moves is not written
    log.add(Move(Speaker.ELD, "I need the red cup", "instruct", "give_ot", (1, 0, 0), ot="red_cup"))
    trials = load_trials(tmp_path / "session.jsonl", study_task)
    assert len(trials) == 1 and len(trials[0].moves) == 1
    log.add(Move(Speaker.HEL, "Where is it?", "query_w", "request_l", (1, 0, 0)))
    log.start_trial(PLACEMENT, target="green_ball")
    # the new trial appears with its first move; the file stays valid meanwhile
    assert len(load_trials(tmp_path / "session.jsonl", study_task)) == 1
    log.add(Move(Speaker.ELD, "the green ball", "instruct", "give_ot", (1, 0, 0), ot="green_ball"))
    trials = load_trials(tmp_path / "session.jsonl", study_task)
    assert [len(t.moves) for t in trials] == [2, 1]
    assert trials[1].id == "s0-001" and trials[0].source.value == "session"


# -- survey ---------------------------------------------------------------------------------
def test_survey_has_the_papers_fifteen_questions():
    assert len(QUESTIONS) == 15
    per_group = {g: [q for q in QUESTIONS if q.group == g] for g in GROUPS}
    assert [len(v) for v in per_group.values()] == [3, 3, 3, 2, 3, 1]
    assert {q.scale for g in ("G1", "G2", "G3") for q in per_group[g]} == {7}
    assert {q.scale for g in ("G4", "G5", "G6") for q in per_group[g]} == {5}


def test_survey_reasks_invalid_answers_and_averages_groups():
    replies = iter(["", "9", "seven"] + ["7"] * 9 + ["4", "5"] + ["1", "2", "3"] + ["5"])
    told = []
    answers = ask_survey(lambda _q: next(replies), told.append)
    assert len(told) == 3  # three invalid answers to Q1, each re-asked
    means = answers.group_means()
    assert means == {"G1": 7, "G2": 7, "G3": 7, "G4": 4.5, "G5": 2.0, "G6": 5}
    other = SurveyAnswers({q.id: 1 for q in QUESTIONS})
    assert group_means([answers, other])["G4"] == pytest.approx((4 + 5 + 1 + 1) / 4)
    assert "| average Likert | 7.00 |" in survey_table([answers])


def test_survey_answers_validate_and_round_trip(tmp_path):
    good = SurveyAnswers({q.id: 3 for q in QUESTIONS})
    assert SurveyAnswers.load(good.save(tmp_path / "s.json")) == good
    with pytest.raises(ValueError, match=r"Q1 = 8: expected an integer 1\.\.7"):
        SurveyAnswers({**good.answers, "Q1": 8})
    with pytest.raises(ValueError, match="missing"):
        SurveyAnswers({"Q1": 3})


def test_survey_records_a_refusal_instead_of_crashing(tmp_path):
    # Q1 never gets a valid answer, Q2 is declined, the rest are answered
    replies = iter(["x", "\x00", "skip"] + ["4"] * (len(QUESTIONS) - 2))
    told = []
    answers = ask_survey(lambda _q: next(replies), told.append, max_tries=2)
    assert answers.declined == ["Q1", "Q2"] and told[-1] == "No answer recorded for Q1."
    assert answers.group_means()["G1"] == 4  # over the answered question of G1 only
    assert SurveyAnswers.load(answers.save(tmp_path / "s.json")) == answers
    nobody = ask_survey(lambda _q: "skip")
    assert set(nobody.group_means().values()) == {None}
    assert "| average Likert | – |" in survey_table([nobody])


# -- perception: acknowledgements, context, confidence ---------------------------------------
ACKS = ("okay", "alright", "i see", "sure", "mm-hmm")


class FixedProba:
    """Fixed DA probabilities; with ``context`` it records the HEL action it was given."""

    def __init__(self, proba, context=DaContext.none):
        self.proba, self.context, self.seen = proba, context, []

    def predict_proba(self, text, previous_hel=None):
        self.seen.append(previous_hel)
        return dict(self.proba)


def _perception(task, classifier, min_confidence=0.0):
    cfg = PerceptionConfig(da=DaClassifierConfig(min_confidence=min_confidence))
    words = {w for a in ACKS for w in a.replace("-", " ").split()} | {"mm-hmm", "yes", "yep"}
    return Perception(
        task,
        classifier,
        ActionExtractor(task, None),
        PointingRecognizer(task, default_calibration()),
        cfg,
        vocabulary=frozenset(
            words | {"that's", "it", "no", "not", "the", "put", "back", "try", "another", "bring"}
        ),
    )


def _after(task, hel_action):
    t = TrialTracker(task, PLACEMENT)
    if hel_action is not None:
        t.eld_move("give_ot_l", "instruct", ot="red_cup", l="drawer")
        t.hel_move(hel_action, task.hel_action(hel_action).das[0])
    return t


@pytest.mark.parametrize("after", [None, "request_ot", "request_l", "acknowledge", "negate"])
@pytest.mark.parametrize(
    "proba",
    [
        {"instruct": 0.9, "acknowledge": 0.05, "reply_y": 0.05},  # the confusion
        {"reply_y": 0.7, "state_y": 0.2, "acknowledge": 0.1},
        {"acknowledge": 0.8, "instruct": 0.2},
    ],
)
def test_an_acknowledgement_is_never_an_acceptance_outside_a_verification(study_task, after, proba):
    p = _perception(study_task, FixedProba(proba))
    for text in ACKS:
        heard = p.perceive(text, _after(study_task, after))
        assert heard.problem is None, text
        assert heard.action != "affirm", (text, after, heard)
        assert heard.da not in study_task.eld_action("affirm").das, (text, after, heard)
        assert (heard.action, heard.da) == ("acknowledge", "acknowledge")


@pytest.mark.parametrize("after", ["verify_o", "verify_l", "verify_ot"])
def test_yes_after_a_verification_is_an_acceptance(study_task, after):
    p = _perception(study_task, FixedProba({"reply_y": 0.6, "state_y": 0.3, "acknowledge": 0.1}))
    for text in ("yes", "yep that's it", "yup"):
        heard = p.perceive(text, _after(study_task, after))
        assert (heard.action, heard.da) == ("affirm", "reply_y")
    # an instruction that says no still rejects; an acknowledgement stays one
    p = _perception(study_task, FixedProba({"instruct": 0.9, "reply_y": 0.1}))
    assert p.perceive("no not that", _after(study_task, after)).action == "negate"
    assert p.perceive("put it back", _after(study_task, after)).action == "negate"
    assert p.perceive("try another", _after(study_task, after)).action == "negate"
    assert p.perceive("bring it here", _after(study_task, after)).action == "affirm"
    # ELD answers the verification: "okay" to "is this it?" is a yes
    p = _perception(study_task, FixedProba({"acknowledge": 0.5, "reply_n": 0.3, "reply_y": 0.2}))
    heard = p.perceive("okay", _after(study_task, after))
    assert (heard.action, heard.da) == ("affirm", "reply_y")
    assert heard.confidence == pytest.approx(0.7)


@pytest.mark.parametrize("after", ["verify_o", "verify_l", "verify_ot"])
@pytest.mark.parametrize("text", ["no thanks", "i don't think that's it", "not really", "nooo"])
def test_words_that_say_no_are_never_an_acceptance(study_task, after, text):
    # the classifier takes them for a yes: the words still keep them from accepting
    p = _perception(study_task, FixedProba({"reply_y": 0.6, "state_y": 0.2, "reply_n": 0.2}))
    heard = p.perceive(text, _after(study_task, after))
    assert (heard.action, heard.da) == ("negate", "reply_n"), heard
    # with a yes-word too the DA decides
    assert p.perceive(f"yes, {text}", _after(study_task, after)).action == "affirm"
    # an acknowledgement that says no answers the verification: a no
    p = _perception(study_task, FixedProba({"acknowledge": 0.7, "reply_n": 0.2, "state_n": 0.1}))
    heard = p.perceive(text, _after(study_task, after))
    assert (heard.action, heard.da) == ("negate", "reply_n"), heard
    assert heard.confidence == pytest.approx(0.9)


@pytest.mark.parametrize("after", ["request_l", "request_ot"])
@pytest.mark.parametrize("text", ["not sure", "no idea at all", "no"])
def test_a_no_to_a_request_for_a_value_is_no_negation(study_task, after, text):
    # "where is it?" "not sure": nothing to negate; the answer "I don't know" (none, reply_w),
    # the negation's own DAs' probability counted for reply_w
    proba = {"reply_n": 0.5, "state_n": 0.2, "instruct": 0.1, "reply_w": 0.1, "acknowledge": 0.1}
    heard = _perception(study_task, FixedProba(proba)).perceive(text, _after(study_task, after))
    assert heard.problem is None and (heard.action, heard.da) == ("none", "reply_w"), heard
    assert heard.confidence == pytest.approx(0.8 / 0.9)  # instruct: no action left to own it
    # the same words still negate a verification, and elsewhere
    for hel in ("verify_l", "verify_o", "verify_ot", "negate", None):
        heard = _perception(study_task, FixedProba(proba)).perceive(text, _after(study_task, hel))
        assert (heard.action, heard.da) == ("negate", "reply_n"), (hel, heard)


@pytest.mark.parametrize("after", [None, "verify_o", "request_l", "acknowledge"])
def test_a_wh_question_to_the_robot_is_recognised_as_action_none(study_task, after):
    # no ELD action of find_study allows query_w: perception still perceives it, as action none
    proba = {"query_w": 0.7, "query_yn": 0.2, "none": 0.1}
    heard = _perception(study_task, FixedProba(proba)).perceive(
        "where did you look", _after(study_task, after)
    )
    assert heard.problem is None and (heard.action, heard.da) == ("none", "query_w"), heard
    assert heard.confidence == pytest.approx(0.7 / 0.8)  # among the slot-less DAs (not query_yn)
    t = _after(study_task, after)
    t.eld_move(heard.action, heard.da)  # the tracker and the observation take it
    assert t.observation(list(study_task.hel_pairs))["observation"].sum() == 5


def test_drawn_out_and_english_words_are_not_unknown_words(study_task):
    p = _perception(study_task, FixedProba({"reply_n": 0.8, "acknowledge": 0.2}))
    t = _after(study_task, "verify_o")
    assert p.perceive("nooo", t).problem is None  # "no", drawn out
    assert p.perceive("negative", t).problem is None  # an English word: the classifier reads it
    heard = p.perceive("blorf zzyzx", t)
    assert heard.problem_kind is InputProblem.unknown_words
    assert p.perceive("s d", t).problem_kind is InputProblem.unknown_words  # letters: no words


# -- a give action's DA: a reply to a wh-question, a correction --------------------------------
#: The classifier's confusion on a correction: a reply to a wh-question, then explain.
CORRECTION_PROBA = {
    "reply_w": 0.4,
    "explain": 0.25,
    "reply_n": 0.2,
    "instruct": 0.1,
    "query_yn": 0.05,
}


@pytest.mark.parametrize("after", ["verify_o", "verify_l", "verify_ot"])
@pytest.mark.parametrize(
    "text",
    ["no, try the drawer", "no, drawer", "not there, it's in the drawer", "nooo, the drawer"],
)
def test_a_correction_is_perceived_as_an_instruction(study_task, after, text):
    from findrl.interaction.virtual import acceptable_das

    p = _perception(study_task, FixedProba(CORRECTION_PROBA))
    heard = p.perceive(text, _after(study_task, after))
    assert (heard.action, heard.l, heard.da) == ("give_l", "drawer", "instruct"), heard
    # the user study's gold for it (a negation naming L) holds that DA
    assert heard.da in acceptable_das("reply_n", "negate", None, "drawer", text)
    assert heard.classifier_da == "reply_w"  # the classifier's own DA is kept beside it
    # a question among the correction's DAs, where the classifier finds one likelier
    p = _perception(study_task, FixedProba({"reply_w": 0.5, "query_yn": 0.3, "instruct": 0.2}))
    assert p.perceive(text, _after(study_task, after)).da == "query_yn"


@pytest.mark.parametrize("after", ["verify_o", "verify_ot", "request_l", "acknowledge", None])
def test_words_that_correct_make_a_give_action_a_correction(study_task, after):
    # "hang on, I meant the red cup": a correction wherever it is said, as the gold has it
    from findrl.interaction.virtual import acceptable_das

    p = _perception(study_task, FixedProba({"explain": 0.5, "check": 0.3, "instruct": 0.2}))
    for text in ("hang on i meant the red cup", "sorry i mean the red cup", "actually the red cup"):
        heard = p.perceive(text, _after(study_task, after))
        assert (heard.action, heard.ot, heard.da) == ("give_ot", "red_cup", "instruct"), heard
        assert heard.da in acceptable_das("clarify", "negate", "red_cup", None, text)
    # with a word that says yes ("i mean the red cup, yes?") or none that corrects, the
    # classifier's DA
    for text in (
        "i mean the red cup yes",
        "the red cup",
        "you mean the red cup",
        "the red cup you know which one i mean",
    ):
        heard = p.perceive(text, _after(study_task, after))
        assert heard.da == "explain", (text, heard)


@pytest.mark.parametrize("after", [None, "request_l", "request_ot", "acknowledge", "verify_o"])
def test_words_heard_as_a_question_are_a_question(study_task, after):
    # "green cup?" (a typed "?", or the "?" of the recogniser's question intonation): the
    # classifier's likeliest question DA, never an instruction, explanation or reply
    proba = {"instruct": 0.5, "reply_w": 0.2, "explain": 0.1, "query_yn": 0.15, "check": 0.05}
    p = _perception(study_task, FixedProba(proba))
    for text, action in (("green cup?", "give_ot"), ("the drawer?", "give_l")):
        heard = p.perceive(text, _after(study_task, after))
        assert (heard.action, heard.da) == (action, "query_yn"), (text, heard)
        assert heard.classifier_da == "instruct"
        # said flat, the classifier's DA among the action's
        assert p.perceive(text.rstrip("?"), _after(study_task, after)).da == "instruct"
    p = _perception(study_task, FixedProba({"instruct": 0.6, "check": 0.3, "query_yn": 0.1}))
    assert p.perceive("the red cup?", _after(study_task, after)).da == "check"
    # a question that corrects is a yes/no question
    if after == "verify_o":
        assert p.perceive("no, the red cup?", _after(study_task, after)).da == "query_yn"


@pytest.mark.parametrize("after", [None, "request_l", "acknowledge"])
def test_an_indirect_request_heard_as_a_question_is_query_yn_not_check(study_task, after):
    # "can you bring me the red cup?": the gold takes instruct or query_yn
    # (acceptable_das), never check, so the question rule leaves it query_yn alone
    from findrl.interaction.virtual import acceptable_das

    p = _perception(study_task, FixedProba({"instruct": 0.55, "check": 0.25, "query_yn": 0.2}))
    for text, action, ot, l in (
        ("could you look on the shelf?", "give_l", None, "shelf"),
        ("hey, can you bring me the red cup?", "give_ot", "red_cup", None),
    ):
        heard = p.perceive(text, _after(study_task, after))
        assert (heard.action, heard.da) == (action, "query_yn"), (text, heard)
        assert heard.da in acceptable_das("instruct", action, ot, l, text)
    # a plain question keeps check
    assert p.perceive("the red cup?", _after(study_task, after)).da == "check"


@pytest.mark.parametrize("text", ["green cup?!", 'green cup?"', "green cup? ", "green cup ?)"])
def test_a_question_mark_before_closing_punctuation_is_still_a_question(study_task, text):
    p = _perception(study_task, FixedProba({"instruct": 0.6, "query_yn": 0.3, "check": 0.1}))
    assert p.perceive(text, _after(study_task, None)).da == "query_yn"
    assert p.perceive("green cup? no, red", _after(study_task, None)).da == "instruct"


@pytest.mark.parametrize("after", ["verify_o", "verify_l", "acknowledge", "negate", None])
def test_a_reply_to_a_wh_question_only_answers_a_request(study_task, after):
    # "drawer" after a verification, an acknowledgement or at the start answers no wh-question
    p = _perception(study_task, FixedProba({"reply_w": 0.6, "instruct": 0.3, "explain": 0.1}))
    heard = p.perceive("drawer", _after(study_task, after))
    assert (heard.action, heard.l, heard.da) == ("give_l", "drawer", "instruct"), heard


@pytest.mark.parametrize("after", ["request_l", "request_ot"])
def test_after_a_request_a_give_keeps_the_classifiers_da(study_task, after):
    # right after HEL asked for a value: "drawer" is a reply to its wh-question, and words that
    # say no after a request correct nothing HEL showed ("not the drawer, the shelf")
    p = _perception(study_task, FixedProba({"reply_w": 0.6, "instruct": 0.3, "explain": 0.1}))
    assert p.perceive("drawer", _after(study_task, after)).da == "reply_w"
    assert p.perceive("not sure, maybe the drawer", _after(study_task, after)).da == "reply_w"
    # a give action without reply_w (give_ot_l) keeps its own likeliest DA, after a
    # verification too
    p = _perception(study_task, FixedProba({"explain": 0.6, "instruct": 0.4}))
    for hel in (after, "verify_o"):
        heard = p.perceive("the red cup is in the drawer", _after(study_task, hel))
        assert (heard.action, heard.da) == ("give_ot_l", "explain"), (hel, heard)


def test_the_give_rules_leave_a_task_without_those_das_alone(study_task):
    # a rule that would leave a give action none of its DAs is not applied
    import dataclasses

    def with_give_l(das):
        give_l = dataclasses.replace(study_task.eld_action("give_l"), das=das)
        return dataclasses.replace(
            study_task,
            eld_actions=tuple(give_l if a.name == "give_l" else a for a in study_task.eld_actions),
        )

    fixed = FixedProba({"reply_w": 0.6, "explain": 0.3, "instruct": 0.1})
    task = with_give_l(("reply_w",))  # no other DA: reply_w even after a verification
    assert _perception(task, fixed).perceive("no, drawer", _after(task, "verify_o")).da == "reply_w"
    task = with_give_l(("reply_w", "explain"))  # no DA of a correction: the others decide
    assert _perception(task, fixed).perceive("no, drawer", _after(task, "verify_o")).da == "explain"


def test_the_trained_classifier_keeps_the_rule(study_task, study_da_folder):
    from findrl.perception.da_classifier import DaClassifier

    clf = DaClassifier.load(study_da_folder, study_task)
    p = _perception(study_task, clf)
    for after in (None, "request_ot"):
        for text in ACKS:
            assert p.perceive(text, _after(study_task, after)).action != "affirm", (text, after)
    for text in ("yes", "yep that's it"):
        assert p.perceive(text, _after(study_task, "verify_o")).action == "affirm", text


def test_below_min_confidence_the_robot_asks_again(study_task):
    proba = {"reply_y": 0.45, "reply_n": 0.35, "state_y": 0.2}
    t = _after(study_task, "verify_o")
    heard = _perception(study_task, FixedProba(proba), min_confidence=0.5).perceive("yes", t)
    assert heard.problem_kind is InputProblem.unsure and "not sure" in heard.problem
    assert (heard.action, heard.da) == ("none", "none")
    assert heard.confidence == pytest.approx(0.45)
    heard = _perception(study_task, FixedProba(proba), min_confidence=0.4).perceive("yes", t)
    assert heard.problem is None and heard.action == "affirm"
    assert heard.confidence == pytest.approx(0.45)
    # the confidence is the DA's share among the DAs chosen from: outside a verification the
    # affirmations are out of the choice
    heard = _perception(study_task, FixedProba(proba)).perceive("yes", _after(study_task, None))
    assert heard.da == "reply_n" and heard.confidence == pytest.approx(1.0)
    # a give action is not asked again: its slot was found
    unsure = _perception(study_task, FixedProba(proba), min_confidence=0.9)
    heard = unsure.perceive("the red cup", _after(study_task, None))
    assert heard.problem is None and heard.action == "give_ot" and heard.confidence is None


def test_perception_gives_a_context_classifier_hels_previous_action(study_task):
    fixed = FixedProba({"acknowledge": 1.0}, context=DaContext.previous_hel)
    p = _perception(study_task, fixed)
    p.perceive("okay", _after(study_task, None))
    p.perceive("okay", _after(study_task, "verify_l"))
    assert fixed.seen == [None, "verify_l"]
    plain = FixedProba({"acknowledge": 1.0})
    _perception(study_task, plain).perceive("okay", _after(study_task, "verify_l"))
    assert plain.seen == [None]  # the sentence alone


def test_a_correction_keeps_the_classifiers_own_da(study_task):
    # "no, the shelf" after verify L names a location: perceived as give L, whose DAs have no
    # negation; the classifier's own most probable DA (reply_n) is kept beside it
    proba = {"reply_n": 0.6, "instruct": 0.3, "reply_w": 0.1}
    p = _perception(study_task, FixedProba(proba))
    heard = p.perceive("no the shelf", _after(study_task, "verify_l"))
    assert (heard.action, heard.l) == ("give_l", "shelf")
    assert heard.da in study_task.eld_action("give_l").das and heard.da != "reply_n"
    assert heard.classifier_da == "reply_n"
    # where the DA decides the move, the two agree unless perception refits it
    heard = p.perceive("no not that", _after(study_task, "verify_l"))
    assert (heard.action, heard.da, heard.classifier_da) == ("negate", "reply_n", "reply_n")
    # a gesture alone classifies no words
    assert p.perceive("<point drawer>", _after(study_task, None)).classifier_da is None
