"""Bad typed input in a session: never a crash, a hang or a move; Ctrl-C keeps the trial.

The fuzzed session feeds ``python -m findrl.interact +policy=hbatn`` random Unicode, invalid
UTF-8, 1 MB lines, control characters and bad gestures, interleaved with valid moves (seeded),
and checks that it ends cleanly, that its log is a valid corpus, and that every ELD move it
logged was said in one of the language lines.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from findrl.corpus.io import load_trials, validate_file
from findrl.interaction.perceive import (
    MAX_UTTERANCE_CHARS,
    Perception,
    PerceptionConfig,
    clean_line,
    default_calibration,
)
from findrl.interaction.session import (
    InputProblem,
    InteractionConfig,
    InteractiveSession,
    parse_gestures,
)
from findrl.interaction.tracker import TrialTracker
from findrl.perception import ActionExtractor, PointingRecognizer
from findrl.perception.phonetic import corpus_vocabulary, tokenize
from findrl.perception.recognition import SpeechConfig
from findrl.policies import load_policy
from findrl.task import load_task

from .conftest import STUDY_PLACEMENT as PLACEMENT

ROOT = Path(__file__).resolve().parents[1]
PLACEMENT_OVERRIDE = (
    "+interaction.placement={" + ", ".join(f"{k}: {v}" for k, v in PLACEMENT.items()) + "}"
)


class FixedClassifier:
    """Fixed DA probabilities (the tests of what is a move see no classifier noise)."""

    def __init__(self, proba):
        self.proba = proba

    def predict_proba(self, text):
        return dict(self.proba)


@pytest.fixture
def perception(study_task, study_corpus):
    return Perception(
        study_task,
        FixedClassifier({"reply_y": 0.7, "acknowledge": 0.2, "instruct": 0.1}),
        ActionExtractor(study_task, None),
        PointingRecognizer(study_task, default_calibration()),
        PerceptionConfig(),
        vocabulary=corpus_vocabulary(study_corpus),
    )


NOT_LANGUAGE = [
    "😀😀😀",
    "!!! ??? ...",
    "\u4f60\u597d\u5417",  # Chinese
    "\u043f\u0440\u0438\u0432\u0435\u0442",  # Cyrillic
    "\x00\x01\x07\x1b[2J",
    "\u200b\u200e\u202e",  # zero-width space, direction marks
    "♠♣♥♦ ★ ☃",
    "\t\t \x0b\x0c",
    "<<<>>>",
    "%s %d {} \\n",
]


@pytest.mark.parametrize("line", NOT_LANGUAGE)
def test_input_with_no_task_word_is_never_a_move(perception, study_task, line):
    heard = perception.perceive(line, TrialTracker(study_task, PLACEMENT))
    assert heard.problem is not None and heard.action == "none", heard
    assert heard.problem_kind in (
        InputProblem.unknown_words,
        InputProblem.nothing_heard,
        InputProblem.unusable,
    )


def test_control_characters_are_stripped_and_the_words_still_count(perception, study_task):
    heard = perception.perceive("the\x00 red\x1b cup\u200b", TrialTracker(study_task, PLACEMENT))
    assert (heard.action, heard.ot) == ("give_ot", "red_cup") and "\x00" not in heard.text
    assert clean_line("a\x07b\u202ec") == ("a b c", False)


def test_undecodable_input_is_asked_again(perception, study_task):
    t = TrialTracker(study_task, PLACEMENT)
    for line in ("the red cup \ufffd", "the red cup \udcff"):  # replaced byte, lone surrogate
        heard = perception.perceive(line, t)
        assert heard.problem_kind is InputProblem.unusable and "invalid UTF-8" in heard.problem


def test_a_line_over_the_limit_is_asked_again_fast(perception, study_task):
    t = TrialTracker(study_task, PLACEMENT)
    start = time.perf_counter()
    heard = perception.perceive("a" * 1_000_000, t)
    assert heard.problem_kind is InputProblem.too_long and str(MAX_UTTERANCE_CHARS) in heard.problem
    # the longest line allowed still goes through
    long_ok = ("the red cup " * 200)[:MAX_UTTERANCE_CHARS]
    assert perception.perceive(long_ok, t).action == "give_ot"
    assert time.perf_counter() - start < 5


def test_tokenize_is_linear_in_the_input():
    start = time.perf_counter()
    tokenize("a" * 200_000)  # was quadratic: 100k characters took 7.9 s
    tokenize("ab- " * 50_000)
    assert time.perf_counter() - start < 1.0
    assert tokenize("my re- red cup") == ["my", "red", "cup"]


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("<point nowhere>", "allowed: "),
        ("<point>", "<point LOCATION>"),
        ("the cup <point> there", "<point LOCATION>"),
        ("<point drawer junk %%>", "allowed: "),
        ("<wave drawer>", "<point LOCATION>"),
        ("<keypoints a b c>", "expected 6 numbers"),
    ],
)
def test_bad_gestures_are_asked_again_with_the_locations(perception, study_task, line, message):
    heard = perception.perceive(line, TrialTracker(study_task, PLACEMENT))
    assert heard.problem_kind is InputProblem.unusable and message in heard.problem
    if message != "expected 6 numbers":
        assert "drawer" in heard.problem and "cabinet" in heard.problem  # the allowed locations


def test_a_gesture_with_noise_around_it_is_the_gesture(perception, study_task):
    heard = perception.perceive("☃☃ <point drawer> ☃", TrialTracker(study_task, PLACEMENT))
    assert (heard.action, heard.text) == ("give_l", "")


class _Transcript:
    def __init__(self, text):
        self.text = text


class _EchoRecognizer:
    """Recognises a WAV file as its file name's words (the gold file is what is tested)."""

    def transcribe_wav(self, path):
        return _Transcript(Path(path).stem.replace("_", " "))

    def listen(self, seconds=None):
        raise AssertionError("not the microphone channel")


def test_an_unreadable_gold_file_is_ignored_with_a_warning(study_task, tmp_path, caplog):
    p = Perception(
        study_task,
        FixedClassifier({"instruct": 1.0}),
        ActionExtractor(study_task, None),
        PointingRecognizer(study_task, default_calibration()),
        PerceptionConfig(speech=SpeechConfig(channel="wav")),
        vocabulary=frozenset({"the", "red", "cup"}),
        recognizer=_EchoRecognizer(),
    )
    (tmp_path / "the_red_cup.txt").mkdir()  # a directory where the gold text would be
    (tmp_path / "red_cup.txt").write_bytes(b"\xff\xfe not utf-8 \xc3")
    t = TrialTracker(study_task, PLACEMENT)
    for name in ("the_red_cup.wav", "red_cup.wav"):
        heard = p.perceive(str(tmp_path / name), t)
        assert (heard.action, heard.ot, heard.gold_text) == ("give_ot", "red_cup", None)
    assert caplog.text.count("not readable, ignored") == 2


class _InterruptingIO:
    """Scripted lines, then Ctrl-C at the next question."""

    def __init__(self, lines):
        self.lines = list(lines)

    def ask(self, prompt):
        if not self.lines:
            raise KeyboardInterrupt
        return self.lines.pop(0)

    def tell(self, text):
        pass


def test_ctrl_c_mid_trial_keeps_the_trial_in_the_result(perception, study_task, tmp_path):
    from findrl.execution import LoggingRobot, RobotConfig, SilentSpeech, TextGenerator
    from findrl.interaction.execute import MoveExecutor

    s = InteractiveSession(
        study_task,
        load_policy("hbatn", study_task, list(study_task.hel_pairs)),
        perception,
        MoveExecutor(
            study_task,
            TextGenerator(study_task),
            SilentSpeech(),
            LoggingRobot(study_task, RobotConfig()),
        ),
        _InterruptingIO(["red_cup", "😀", "I need the red cup"]),
        tmp_path / "session.jsonl",
        InteractionConfig(trials=2, survey=False, placement=PLACEMENT),
    )
    with pytest.raises(KeyboardInterrupt):
        s.run()
    [trial] = s.result().trials
    assert (trial.ended, trial.success, trial.turns, trial.moves) == ("interrupted", False, 1, 2)
    assert s.result().to_dict()["session/trials"] == 1


# -- the entry point through stdin ------------------------------------------------------------
VALID = [
    "hi, I need the red cup",
    "it's in the drawer <point drawer>",
    "the red cup",
    "yes",
    "no, not that one",
    "I'm looking for a cup",
    "<point cabinet>",
    "in the cabinet",
    "okay",
    "yes that's it",
]
_JUNK_CHARS = "☃★♠😀🙂\u4f60\u597d\u043f\u0440\u05d0\u0627\u3042~!@#$%^&*()[]{}|;:,.?/\\`'\"= "


def fuzz_lines(n: int, seed: int) -> tuple[list[bytes], set[str]]:
    """``n`` seeded input lines (bytes, one per line) and the set of the language lines'
    texts (the only texts an ELD move may have)."""
    rng = random.Random(seed)
    out: list[bytes] = [b"red_cup"]  # the target
    language: set[str] = set()
    for i in range(n):
        kind = rng.choice(["valid", "valid", "unicode", "bytes", "huge", "control", "gesture"])
        if kind == "valid":
            line = rng.choice(VALID)
            language.add(parse_gestures(line)[0])  # the words, as the log keeps them
            out.append(line.encode())
        elif kind == "unicode":
            k = rng.randint(1, 40)
            out.append("".join(rng.choice(_JUNK_CHARS) for _ in range(k)).encode())
        elif kind == "bytes":
            raw = bytes(rng.randrange(0x80, 0x100) for _ in range(rng.randint(1, 12)))
            out.append(b"the red cup " + raw if rng.random() < 0.5 else raw)
        elif kind == "huge":
            word = rng.choice([b"a", b"cup", b"\xe2\x98\x83", b"the red cup "])
            out.append(word * (1_000_000 // len(word)))
        elif kind == "control":
            ctl = "".join(chr(rng.choice([0, 1, 7, 8, 11, 12, 27, 127])) for _ in range(6))
            out.append((ctl + rng.choice(["", "☃", "[2J"])).encode())
        else:
            out.append(
                rng.choice(
                    [b"<point nowhere>", b"<point>", b"<point %%% >", b"<keypoints x>", b"<wave>"]
                )
            )
        if i % 97 == 96:
            out.append(b"give up")  # a new trial starts: it asks for the target
            out.append(b"red_cup")
    return out, language


def run_fuzzed_session(tmp_path: Path, da_folder: Path, n: int, seed: int, timeout: float):
    lines, language = fuzz_lines(n, seed)
    run_dir = tmp_path / "run"
    env = {**os.environ, "FINDRL_CACHE": str(tmp_path / "cache"), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "findrl.interact",
            "+policy=hbatn",
            "execution=silent",
            f"perception.da_checkpoint={da_folder}",
            f"hydra.run.dir={run_dir}",
            "interaction.trials=50",
            "interaction.max_reprompts=1000",
            "interaction.survey=false",
            PLACEMENT_OVERRIDE,
        ],
        input=b"\n".join(lines) + b"\n",
        capture_output=True,
        env=env,
        cwd=ROOT,
        timeout=timeout,
    )
    stderr = proc.stderr.decode("utf-8", "replace")
    assert proc.returncode == 0, stderr[-3000:]
    assert "Traceback" not in stderr
    log = run_dir / "session.jsonl"
    task = load_task("find_study")
    assert validate_file(log, task) == []
    eld = [m for t in load_trials(log, task) for m in t.moves if m.speaker.value == "ELD"]
    assert eld, "no ELD move at all"
    wrong = [m.text for m in eld if m.text and m.text not in language]
    assert wrong == [], wrong[:5]
    summary = json.loads((run_dir / "session.json").read_text())
    return summary, len(eld)


def test_a_fuzzed_session_of_60_lines(study_da_folder, tmp_path):
    summary, moves = run_fuzzed_session(tmp_path, study_da_folder, 60, seed=1, timeout=240)
    assert summary["session/reprompts"] > 10 and moves > 5


@pytest.mark.slow
def test_a_fuzzed_session_of_500_lines(study_da_folder, tmp_path):
    summary, moves = run_fuzzed_session(tmp_path, study_da_folder, 500, seed=0, timeout=600)
    assert summary["session/reprompts"] > 100 and moves > 50


def _interact(run_dir, da_folder):
    return [
        sys.executable,
        "-m",
        "findrl.interact",
        "+policy=hbatn",
        "execution=silent",
        f"perception.da_checkpoint={da_folder}",
        f"hydra.run.dir={run_dir}",
        "interaction.survey=false",
        PLACEMENT_OVERRIDE,
    ]


def test_ctrl_c_exits_130_and_the_summary_has_the_trial(study_da_folder, tmp_path):
    env = {**os.environ, "FINDRL_CACHE": str(tmp_path / "cache"), "PYTHONUNBUFFERED": "1"}
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(
        _interact(run_dir, study_da_folder),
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
    deadline, seen = time.monotonic() + 240, ""
    while "HEL:" not in seen and time.monotonic() < deadline:
        seen += proc.stdout.readline()
    assert "HEL:" in seen, seen[-2000:]
    time.sleep(0.5)  # waiting for the person's next move
    proc.send_signal(signal.SIGINT)
    rest, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, rest[-2000:]
    assert "Traceback" not in rest and "findrl.interact: interrupted" in rest
    summary = json.loads((run_dir / "session.json").read_text())
    assert summary["session/trials"] == 1
    assert [t["ended"] for t in summary["trials"]] == ["interrupted"]


def test_ctrl_c_during_start_up_has_no_traceback(study_da_folder, tmp_path):
    env = {**os.environ, "FINDRL_CACHE": str(tmp_path / "cache"), "PYTHONUNBUFFERED": "1"}
    for when in ("imports", "perception"):  # while importing; while building perception
        proc = subprocess.Popen(
            _interact(tmp_path / f"run-{when}", study_da_folder),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            env=env,
            cwd=ROOT,
        )
        assert proc.stdout is not None
        if when == "imports":
            time.sleep(5)
        else:
            line = proc.stdout.readline()
            assert b"HEL policy" in line, line
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=120)
        text = out.decode("utf-8", "replace")
        assert proc.returncode == 130, text[-2000:]
        assert "Traceback" not in text and "findrl.interact: interrupted" in text, text[-2000:]
