"""Interactive sessions: a person (scripted here) as ELD, perception and execution in the loop."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from findrl.corpus.io import load_trials
from findrl.execution import LoggingRobot, RobotConfig, SilentSpeech, TextGenerator
from findrl.interaction.execute import MoveExecutor
from findrl.interaction.perceive import Perception, PerceptionConfig, default_calibration
from findrl.interaction.session import Heard, InteractionConfig, InteractiveSession, lines_io
from findrl.interaction.survey import QUESTIONS
from findrl.interaction.tracker import TrialTracker
from findrl.modules.qnet import HelQNetwork, save_qnet
from findrl.perception import ActionExtractor, PhoneticLexicon, PointingRecognizer
from findrl.perception.da_classifier import DaClassifier
from findrl.perception.phonetic import corpus_vocabulary
from findrl.policies import load_policy
from findrl.task import Speaker

from .conftest import STUDY_PLACEMENT as PLACEMENT

ROOT = Path(__file__).resolve().parents[1]
PLACEMENT_OVERRIDE = (
    "+interaction.placement={" + ", ".join(f"{k}: {v}" for k, v in PLACEMENT.items()) + "}"
)
#: One successful trial with HBATN as HEL in the fixed room: the robot asks again after the
#: empty line and the unknown words, the person points at the drawer, accepts the red cup.
SCRIPT = [
    "red_cup",  # the target (for the log and the success check; the policy never sees it)
    "",
    "blorf zzyzx",
    "hi, I need the red cup",
    "it's in the drawer <point drawer>",
    "yes",
    "yes that's it",
]
SURVEY = ["6", "5", "6", "7", "5", "6", "6", "7", "5", "4", "3", "1", "2", "1", "4"]


@pytest.fixture(scope="module")
def perception(study_task, study_corpus, study_da_folder):
    vocabulary = corpus_vocabulary(study_corpus, study_task)
    return Perception(
        study_task,
        DaClassifier.load(study_da_folder, study_task),
        ActionExtractor(study_task, PhoneticLexicon.from_task(study_task, vocabulary)),
        PointingRecognizer(study_task, default_calibration()),
        PerceptionConfig(),
        vocabulary=corpus_vocabulary(study_corpus),
    )


def session(task, perception, lines, tmp_path, policy=None, **cfg):
    robot = LoggingRobot(task, RobotConfig())
    out: list[str] = []
    s = InteractiveSession(
        task,
        policy or load_policy("hbatn", task, list(task.hel_pairs)),
        perception,
        MoveExecutor(task, TextGenerator(task), SilentSpeech(), robot),
        lines_io(lines, out.append),
        tmp_path / "session.jsonl",
        InteractionConfig(**{"trials": 1, "survey": False, "placement": PLACEMENT, **cfg}),
    )
    return s, s.run(), out, robot


def test_a_scripted_trial_succeeds_and_every_move_is_logged(study_task, perception, tmp_path):
    _, result, out, robot = session(study_task, perception, SCRIPT + SURVEY, tmp_path, survey=True)
    [trial] = result.trials
    assert trial.success and trial.ended == "success" and trial.target == "red_cup"
    assert trial.reprompts == 2  # the empty line and the unknown words: asked again
    assert any("didn't catch that" in line for line in out)
    assert any("don't know 'blorf'" in line for line in out)
    # the perceived intent vector is shown for every ELD move that was acted on
    intents = [line for line in out if "perceived intent" in line]
    assert len(intents) == 4
    assert "state (O_T, L, O) = (1, 0, 0), DA = instruct, action = give_ot" in intents[0]
    assert "action = give_l" in intents[1] and "pointing drawer" in intents[1]
    # the log is a valid corpus: every move, both speakers alternating, in the corpus schema
    [logged] = load_trials(tmp_path / "session.jsonl", study_task)
    assert logged.success and logged.target == "red_cup" and logged.placement == PLACEMENT
    assert [m.speaker.value for m in logged.moves] == ["ELD", "HEL"] * 3 + ["ELD"]
    assert logged.moves[0].ot == "red_cup" and logged.moves[2].l == "drawer"
    shown = [m for m in logged.moves if m.action == "verify_o"]
    assert shown and shown[-1].o == "red_cup" and shown[-1].ho_action.value == "take_out_show"
    assert ("take_out_show", "red_cup") in [(a.motion.value, a.target) for a in robot.performed]
    # the survey's group means are the answers' means per group
    means = result.survey.group_means()
    assert means["G1"] == pytest.approx(17 / 3) and means["G5"] == pytest.approx(4 / 3)
    assert result.to_dict()["session/success_rate"] == 1.0


def test_the_log_is_valid_after_every_move(study_task, perception, tmp_path):
    sizes = []

    def on_move(_move):
        sizes.append(len(load_trials(tmp_path / "session.jsonl", study_task)[0].moves))

    robot = LoggingRobot(study_task, RobotConfig())
    InteractiveSession(
        study_task,
        load_policy("hbatn", study_task, list(study_task.hel_pairs)),
        perception,
        MoveExecutor(study_task, TextGenerator(study_task), SilentSpeech(), robot),
        lines_io(SCRIPT),
        tmp_path / "session.jsonl",
        InteractionConfig(trials=1, survey=False, placement=PLACEMENT),
        on_move=on_move,
    ).run()
    assert sizes == list(range(1, 8))


def test_input_ending_mid_trial_keeps_the_moves(study_task, perception, tmp_path):
    _, result, out, _ = session(study_task, perception, SCRIPT[:4], tmp_path, trials=2)
    assert result.trials == [] and any("input ended" in line for line in out)
    [logged] = load_trials(tmp_path / "session.jsonl", study_task)
    assert len(logged.moves) == 2  # ELD's request and HEL's answer


def test_quit_ends_the_session(study_task, perception, tmp_path):
    _, result, _, _ = session(study_task, perception, ["red_cup", "quit"], tmp_path, trials=3)
    assert [t.ended for t in result.trials] == ["quit"] and result.survey is None


def test_a_checkpoint_policy_plays_hel_within_its_preconditions(study_task, perception, tmp_path):
    from findrl.envs.observation import observation_dim

    pairs = list(study_task.hel_pairs)
    net = HelQNetwork(observation_dim(len(study_task.dialogue_acts)), len(pairs))
    path = save_qnet(tmp_path / "policy.pt", net, pairs, study_task.name)
    policy = load_policy(str(path), study_task, pairs, masked=True)
    lines = ["green_ball"] + ["the green ball"] * 6
    _, result, _, _ = session(study_task, perception, lines, tmp_path, policy=policy, max_turns=6)
    [logged] = load_trials(tmp_path / "session.jsonl", study_task)
    hel = [m for m in logged.moves if m.speaker.value == "HEL"]
    assert result.trials[0].turns == 6 and len(hel) == 6
    # ELD gave only O_T: no move may need L (the mask keeps the untrained net within them)
    assert all(m.action not in ("verify_l", "verify_o") for m in hel)


# -- perception's rules ---------------------------------------------------------------------
class FixedClassifier:
    """Fixed DA probabilities: the tests of the combination rules see no classifier noise."""

    def __init__(self, proba):
        self.proba = proba

    def predict_proba(self, text):
        return dict(self.proba)


@pytest.fixture
def rules(study_task):
    def make(proba):
        return Perception(
            study_task,
            FixedClassifier(proba),
            ActionExtractor(study_task, None),
            PointingRecognizer(study_task, default_calibration()),
            PerceptionConfig(),
            vocabulary=frozenset({"no", "yes", "that", "one", "it", "not", "is", "the"}),
        )

    return make


def test_perception_combines_extraction_and_dialogue_act(study_task, rules):
    t = TrialTracker(study_task, PLACEMENT)
    # a give action keeps its action; its DA is the likeliest of those the task allows for it
    heard = rules({"reply_y": 0.6, "instruct": 0.3, "explain": 0.1}).perceive("the red cup", t)
    assert (heard.action, heard.da, heard.ot) == ("give_ot", "instruct", "red_cup")
    # a DA shared by affirm and negate goes to negate when the words say no
    p = rules({"instruct": 0.9, "reply_y": 0.1})
    assert p.perceive("no not that one", t).action == "negate"
    assert p.perceive("that one", t).action != "affirm"  # nothing shown yet to accept
    shown = TrialTracker(study_task, PLACEMENT)
    shown.eld_move("give_ot", "instruct", ot="red_cup")
    shown.hel_move("verify_ot", "check")
    assert p.perceive("that one", shown).action == "affirm"
    # pointing alone: give L without a DA
    heard = p.perceive("<point cabinet>", t)
    assert (heard.action, heard.da, heard.l, heard.text) == ("give_l", "none", "cabinet", "")
    # a colour that several objects share, with no kind to attach it to: the first of them
    # (HEL verifies it) rather than asking again; a kind said after it picks the object
    heard = p.perceive("the green one", t)
    assert heard.problem is None and (heard.action, heard.ot) == ("give_ot", "green_cup")
    assert p.perceive("the green one, the ball", t).ot == "green_ball"
    assert p.perceive("not the green one, the ball", t).ot == "ball"
    assert p.perceive("the white one", t).ot == "white_ball"  # the only white object
    t.eld_move("give_ot", "instruct", ot="ball")
    assert p.perceive("the green one", t).ot == "green_ball"  # the kind HEL believes
    t.eld_move("give_ot", "instruct", ot="cup")
    heard = p.perceive("the green one", t)
    assert (heard.action, heard.ot) == ("give_ot", "green_cup")


def test_bad_gestures_and_audio_make_the_robot_ask_again(study_task, rules, tmp_path):
    t = TrialTracker(study_task, PLACEMENT)
    p = rules({"instruct": 1.0})
    assert "not a location" in p.perceive("there <point attic>", t).problem
    assert "expected 6 numbers" in p.perceive("<keypoints 1 2>", t).problem
    # a gesture at nothing: no pointing, nothing heard
    assert "see where you pointed" in p.perceive("<keypoints 0 0 1 0 -5 1>", t).problem


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_the_wav_channel_recognises_speech_and_keeps_the_gold_text(
    study_task, study_corpus, tmp_path
):
    from findrl.perception.recognition import SpeechConfig, SpeechRecognizer

    wav = tmp_path / "turn1.wav"
    subprocess.run(["espeak-ng", "-w", str(wav), "I need the red cup"], check=True)
    wav.with_suffix(".txt").write_text("I need the red cup\n")
    (tmp_path / "noise.wav").write_text("not audio")
    cfg = PerceptionConfig(speech=SpeechConfig(channel="wav"))
    p = Perception(
        study_task,
        FixedClassifier({"instruct": 1.0}),
        ActionExtractor(study_task, None),
        PointingRecognizer(study_task, default_calibration()),
        cfg,
        vocabulary=corpus_vocabulary(study_corpus),
        recognizer=SpeechRecognizer(study_task, trials=study_corpus, config=cfg.speech),
    )
    t = TrialTracker(study_task, PLACEMENT)
    heard = p.perceive(str(wav), t)
    assert (heard.action, heard.ot) == ("give_ot", "red_cup"), heard.text
    assert heard.gold_text == "I need the red cup"
    assert "couldn't take that in" in p.perceive(str(tmp_path / "noise.wav"), t).problem


# -- the entry point, driven through stdin ----------------------------------------------------
def interact_cmd(run_dir, da_folder, *extra):
    return [
        sys.executable,
        "-m",
        "findrl.interact",
        "+policy=hbatn",
        "execution=silent",
        f"perception.da_checkpoint={da_folder}",
        f"hydra.run.dir={run_dir}",
        PLACEMENT_OVERRIDE,
        *extra,
    ]


def test_interact_runs_a_whole_session_through_stdin(study_da_folder, tmp_path):
    env = {**os.environ, "FINDRL_CACHE": str(tmp_path / "cache")}
    run_dir = tmp_path / "run"
    proc = subprocess.run(
        interact_cmd(run_dir, study_da_folder, "robot=pybullet", "interaction.trials=1"),
        input="\n".join(SCRIPT + SURVEY) + "\n",
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Here you go!" in proc.stdout and proc.stdout.count("perceived intent") == 4
    summary = json.loads((run_dir / "session.json").read_text())
    assert summary["session/success_rate"] == 1.0 and summary["session/reprompts"] == 2
    assert summary["session/pointing_errors"] == 0.0
    survey = json.loads((run_dir / "survey.json").read_text())
    assert survey["answers"] == {q.id: int(a) for q, a in zip(QUESTIONS, SURVEY, strict=True)}
    assert "| average Likert |" in (run_dir / "session.md").read_text()
    [png] = (run_dir / "robot_images").glob("*red_cup*.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ctrl_c_loses_no_move(study_da_folder, tmp_path):
    env = {**os.environ, "FINDRL_CACHE": str(tmp_path / "cache"), "PYTHONUNBUFFERED": "1"}
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(
        interact_cmd(run_dir, study_da_folder),
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        cwd=ROOT,
    )
    assert proc.stdin is not None and proc.stdout is not None
    proc.stdin.write("red_cup\nhi, I need the red cup\n")
    proc.stdin.flush()
    deadline = time.monotonic() + 240
    seen = ""
    while "HEL:" not in seen and time.monotonic() < deadline:
        seen += proc.stdout.readline()
    assert "HEL:" in seen, seen[-2000:]
    time.sleep(0.5)  # now waiting for the person's next move
    proc.send_signal(signal.SIGINT)
    rest, _ = proc.communicate(timeout=60)
    assert "interrupted" in rest
    [logged] = load_trials(run_dir / "session.jsonl", _task())
    assert [m.speaker.value for m in logged.moves] == ["ELD", "HEL"]
    assert (run_dir / "session.md").exists()


def _task():
    from findrl.task import load_task

    return load_task("find_study")


def test_train_da_classifier_entry_point_writes_a_loadable_classifier(study_task, tmp_path):
    from findrl.cli import train_da_classifier
    from findrl.config import compose

    cfg = compose(
        ["corpus.n_trials=60", "perception.da.epochs=3", "perception.da.n_aug=1",
         "perception.da.synonyms=task", "perception.da.phrases=null"]
    )  # fmt: skip
    report = train_da_classifier.run(cfg, tmp_path)
    assert report.test_accuracy > report.majority_accuracy
    clf = DaClassifier.load(tmp_path / "da_classifier", study_task)
    assert clf.predict("yes") in study_task.dialogue_acts
    assert "accuracy" in (tmp_path / "da_classifier.md").read_text().lower()


def test_a_trial_the_robot_cannot_understand_stops_and_the_next_begins(
    study_task, perception, tmp_path
):
    lines = ["red_cup", *["blorf"] * 3, "green_ball", "quit"]
    _, result, out, _ = session(study_task, perception, lines, tmp_path, trials=2, max_reprompts=2)
    assert [t.ended for t in result.trials] == ["not_understood", "quit"]
    assert result.trials[0].reprompts == 3 and not result.trials[0].success
    assert any("Let's stop this trial" in line for line in out)


def test_a_search_that_finds_nothing_is_not_worded_as_a_find(study_task):
    from findrl.interaction.tracker import HelMoveResult

    robot = LoggingRobot(study_task, RobotConfig())
    robot.reset({o: "drawer" for o in study_task.object_names})  # the shelf is empty
    executor = MoveExecutor(study_task, TextGenerator(study_task), SilentSpeech(), robot)
    found = HelMoveResult("verify_o", "check", "red_cup", "drawer", "red_cup")
    empty = HelMoveResult("verify_o", "check", "red_cup", "shelf", None)
    generator = TextGenerator(study_task)
    found_text, _ = executor.execute(found)
    empty_text, _ = executor.execute(empty)
    nothing = {generator.generate("state_n", "negate", ot="red_cup", l="shelf") for _ in range(40)}
    assert empty_text in nothing and found_text not in nothing


class _FillerFirst:
    """The real perception, except that the first line is heard as a filler: words, no DA."""

    def __init__(self, inner):
        self.inner, self.first = inner, True

    def perceive(self, line, tracker):
        if self.first:
            self.first = False
            return Heard("erm let me think", "none", "none", gold_text="Erm, let me think.")
        return self.inner.perceive(line, tracker)


def test_words_heard_without_a_dialogue_act_are_logged_as_a_silent_move(
    study_task, perception, tmp_path
):
    # a filler the classifier calls DA none is ELD's "none" move; the log stays a valid corpus
    # (a move with speech needs a DA), with the words said as the move's gold text
    robot = LoggingRobot(study_task, RobotConfig())
    lines = ["red_cup", "erm, let me think", *SCRIPT[3:]]
    InteractiveSession(
        study_task,
        load_policy("hbatn", study_task, list(study_task.hel_pairs)),
        _FillerFirst(perception),
        MoveExecutor(study_task, TextGenerator(study_task), SilentSpeech(), robot),
        lines_io(lines),
        tmp_path / "session.jsonl",
        InteractionConfig(trials=1, survey=False, placement=PLACEMENT),
    ).run()
    [logged] = load_trials(tmp_path / "session.jsonl", study_task)
    first = logged.moves[0]
    assert (first.text, first.da, first.action) == ("", "none", "none")
    assert first.gold == {"text": "Erm, let me think."}
    eld = [m for m in logged.moves if m.speaker is Speaker.ELD]
    assert eld[1].ot == "red_cup" and eld[1].gold is None  # the next move as before
    assert logged.success
