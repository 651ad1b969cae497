"""The bad-input suite: every entry point, every kind of input, a clear error and nothing else.

Each case is one bad input to one entry point (a config override, a corpus file, a task YAML,
a checkpoint, a WAV file, an annotation TSV, a corpus CLI argument). Its outcome is one of:

* ``clear``: the documented exit code (2 for findrl's bad-input errors; 1 for an error Hydra
  finds while composing, with Hydra's own one-line message, and for ``corpus validate``'s
  report of a bad file), a message naming the key or file and the value, no traceback;
* ``traceback``: a traceback on stderr, or an exception out of ``main``;
* ``silent``: exit code 0, or still running after :data:`CASE_LIMIT_S` (the bad input was
  accepted and work started);
* ``partial``: files left in the working directory.

The test asserts ``clear`` for each. ``FINDRL_BAD_INPUT_OUTCOMES=FILE`` appends every case's
outcome to FILE as a JSON line (the before/after table of the robustness report).
Most cases run in-process (``main()`` with ``sys.argv`` monkeypatched, as in test_entry.py);
the Hydra apps' repeats of the same override across apps are in the slow suite.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import struct
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

#: Seconds a case may run before it counts as accepted (work started on the bad input).
CASE_LIMIT_S = float(os.environ.get("FINDRL_BAD_INPUT_LIMIT_S", "60"))

HYDRA_APPS = (
    "train_simulator",
    "train",
    "evaluate",
    "user_study",
    "interact",
    "train_da_classifier",
)


@dataclass(frozen=True)
class Case:
    entry: str  # a module under findrl (a Hydra app, evaluate_perception, corpus)
    args: tuple[str, ...]  # argv after the program; "{in}" is the folder of the input files
    message: tuple[str, ...]  # all in stderr
    code: int = 2
    slow: bool = False

    @property
    def id(self) -> str:
        return f"{self.entry}:{' '.join(self.args)}"[:90]


# -- the input files (made once per test in tmp/in) ----------------------------------------------


def _wav(channels=1, rate=16000, width=2, frames=1600, fmt=1) -> bytes:
    data = b"\x00" * (frames * channels * width)
    fmt_chunk = struct.pack(
        "<HHIIHH", fmt, channels, rate, rate * channels * width, channels * width, width * 8
    )
    return (
        b"RIFF"
        + struct.pack("<I", 36 + len(data))
        + b"WAVE"
        + b"fmt "
        + struct.pack("<I", 16)
        + fmt_chunk
        + b"data"
        + struct.pack("<I", len(data))
        + data
    )


def _inputs(folder: Path) -> None:
    from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
    from findrl.corpus.io import write_trials
    from findrl.task import load_task

    folder.mkdir(parents=True, exist_ok=True)
    task = load_task("find_study")
    write_trials(
        folder / "ok.jsonl", generate_corpus(task, SyntheticCorpusConfig(n_trials=2, seed=0))
    )
    good = (folder / "ok.jsonl").read_text().splitlines()[0]
    rec = json.loads(good)
    files: dict[str, bytes | str] = {
        "notjson.jsonl": "this is not json\n",
        "list.jsonl": "[1, 2, 3]\n",
        "empty.jsonl": "",
        "badutf8.jsonl": b"\xff\xfe\x00garbage\n",
        "truncated.jsonl": good[: len(good) // 2] + "\n",
        "unknown_da.jsonl": json.dumps(_with_move(rec, da="shout")) + "\n",
        "unknown_action.jsonl": json.dumps(_with_move(rec, action="teleport")) + "\n",
        "unknown_location.jsonl": json.dumps({**rec, "placement": {"red_cup": "attic"}}) + "\n",
        "bad_speaker.jsonl": json.dumps(_with_move(rec, speaker="ROBOT")) + "\n",
        "bad_state.jsonl": json.dumps(_with_move(rec, state="yes")) + "\n",
        "missing_field.jsonl": json.dumps({k: v for k, v in rec.items() if k != "moves"}) + "\n",
        "second_line_bad.jsonl": good + "\n{\n",
        # checkpoints
        "text.pt": "not a checkpoint\n",
        "empty.pt": b"",
        "random.pt": bytes(range(256)) * 8,
        # task YAMLs
        "notyaml.yaml": "rooms: [unclosed\n",
        "list.yaml": "- 1\n- 2\n",
        "empty.yaml": "",
        "badkind.yaml": (Path(__file__).parents[1] / "conf/task/find_study.yaml")
        .read_text()
        .replace("kind: drawer", "kind: spaceship", 1),
        # WAV files
        "text.wav": "not audio",
        "empty.wav": b"",
        "header_only.wav": _wav()[: 44 - 8],
        "short_fmt.wav": b"RIFF"
        + struct.pack("<I", 16)
        + b"WAVEfmt "
        + struct.pack("<I", 4)
        + b"\1\0\1\0",
        "no_fmt.wav": b"RIFF" + struct.pack("<I", 12) + b"WAVEdata" + struct.pack("<I", 0),
        "no_data.wav": _wav(frames=0),
        "bits24.wav": _wav(width=3),
        "width1.wav": _wav(width=1),
        "float.wav": _wav(fmt=3, width=4),
        "huge_size.wav": _wav()[:40] + struct.pack("<I", 2**31) + b"\x00" * 32,
        # annotation TSVs
        "empty.tsv": "",
        "ok.tsv": _TSV + "the red cup\tinstruct\tgive_ot\tred_cup\t\n",
        "noheader.tsv": "the red cup\tinstruct\tgive_ot\tred_cup\t\n",
        "badcolumn.tsv": "text\tda\taction\tobject\tlocation\tmood\n"
        "the cup\tinstruct\tgive_ot\tcup\t\t\n",
        "fields.tsv": _TSV + "the cup\tinstruct\n",
        "unknown_da.tsv": _TSV + "the cup\tshout\tgive_ot\tcup\t\n",
        "unknown_action.tsv": _TSV + "the cup\tinstruct\tfly\tcup\t\n",
        "unknown_object.tsv": _TSV + "the cup\tinstruct\tgive_ot\tbanana\t\n",
        "unknown_location.tsv": _TSV + "there\tinstruct\tgive_l\t\tattic\n",
        "empty_text.tsv": _TSV + "\tinstruct\tgive_ot\tcup\t\n",
        "header_only.tsv": _TSV + "",
        "badutf8.tsv": _TSV.encode() + b"\xff\xfe\tinstruct\tgive_ot\tcup\t\n",
        "bad_after.tsv": "text\tda\taction\tobject\tlocation\tafter\n"
        "yes\treply_y\taffirm\t\t\tdance\n",
    }
    for name, content in files.items():
        (folder / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    (folder / "dir.jsonl").mkdir()
    (folder / "dir.pt").mkdir()
    (folder / "dir.tsv").mkdir()
    (folder / "dir.yaml").mkdir()


_TSV = "text\tda\taction\tobject\tlocation\n"  # the annotation TSV's header


def _with_move(rec: dict, **change) -> dict:
    moves = [dict(m) for m in rec["moves"]]
    moves[0].update(change)
    return {**rec, "moves": moves}


# -- the table ---------------------------------------------------------------------------------
#: Overrides every Hydra app checks before any work (validate_config), with the message.
COMMON_OVERRIDES: list[tuple[tuple[str, ...], tuple[str, ...], int]] = [
    (("error.p_ot=2",), ("error.p_ot = 2.0", "expected a probability"), 2),
    (("seed=-3",), ("seed = -3", "expected an integer >= 0"), 2),
    (("seed=abc",), ("seed = 'abc'",), 2),
    (("buffer.batch_size=100000",), ("buffer.batch_size = 100000", "buffer.size"), 2),
    (("env.max_turns=0",), ("env.max_turns = 0",), 2),
    (("agent.dqn.gamma=1.5",), ("agent.dqn.gamma = 1.5",), 2),
    (("task.locations.0.kind=spaceship",), ("find_study.yaml", "locations[0].kind"), 2),
    (("corpus=file",), ("corpus.path = None",), 2),
    (("corpus=file", "corpus.path=/no/such.jsonl"), ("/no/such.jsonl", "No such file"), 2),
    (("corpus=file", "corpus.path={in}/notjson.jsonl"), ("notjson.jsonl:1",), 2),
    (("corpus=file", "corpus.path={in}/dir.jsonl"), ("dir.jsonl",), 2),
    (("corpus=file", "corpus.path={in}/unknown_da.jsonl"), ("unknown_da.jsonl:1", "shout"), 2),
    (("interaction.trials=0",), ("interaction.trials = 0",), 2),
    (("perception.da.min_confidence=2",), ("perception.da.min_confidence = 2",), 2),
    # Hydra's compose errors: exit 1 and Hydra's one-line message (no traceback)
    (("task=nosuch",), ("Could not find 'task/nosuch'",), 1),
    (("nosuchkey=1",), ("Could not override 'nosuchkey'",), 1),
    (("error=bogus",), ("Could not find 'error/bogus'",), 1),
    (("buffer.size=big",), ("buffer.size", "big"), 1),
]

#: The fast suite runs every common override on train_simulator; the other apps' repeats of
#: them are slow (the same validate_config, another main).
FAST_APPS = ("train_simulator",)

POLICY_CASES: list[tuple[tuple[str, ...], tuple[str, ...]]] = [
    (("+policy=/no/such.pt",), ("/no/such.pt", "neither a baseline")),
    (("+policy={in}/text.pt",), ("text.pt",)),
    (("+policy={in}/empty.pt",), ("empty.pt",)),
    (("+policy={in}/random.pt",), ("random.pt",)),
    (("+policy={in}/dir.pt",), ("dir.pt",)),
    (("+policy=hbatnn",), ("'hbatnn'", "neither a baseline")),
]

CORPUS_CLI: list[Case] = [
    Case("corpus", ("validate", "/no/such.jsonl"), ("/no/such.jsonl",)),
    Case("corpus", ("validate", "{in}/dir.jsonl"), ("dir.jsonl",)),
    *[
        Case("corpus", ("validate", f"{{in}}/{name}"), (f"{name}:line {line}",), code=1)
        for name, line in (
            ("notjson.jsonl", 1),
            ("list.jsonl", 1),
            ("badutf8.jsonl", 1),
            ("truncated.jsonl", 1),
            ("unknown_da.jsonl", 1),
            ("unknown_action.jsonl", 1),
            ("unknown_location.jsonl", 1),
            ("bad_speaker.jsonl", 1),
            ("bad_state.jsonl", 1),
            ("missing_field.jsonl", 1),
            ("second_line_bad.jsonl", 2),
        )
    ],
    Case("corpus", ("validate", "{in}/empty.jsonl"), ("empty.jsonl", "no trial"), code=1),
    Case("corpus", ("stats", "{in}/notjson.jsonl"), ("notjson.jsonl:1",), code=1),
    Case("corpus", ("stats", "{in}/unknown_da.jsonl"), ("unknown_da.jsonl:1", "shout"), code=1),
    Case("corpus", ("validate", "{in}/ok.jsonl", "--task", "nosuch"), ("'nosuch'", "known:")),
    Case("corpus", ("generate", "--trials", "0", "--out", "{in}/o.jsonl"), ("n_trials = 0",)),
    Case("corpus", ("generate", "--trials", "-5", "--out", "{in}/o.jsonl"), ("n_trials = -5",)),
    Case("corpus", ("generate", "--seed", "-1", "--out", "{in}/o.jsonl"), ("--seed = -1",)),
    Case("corpus", ("generate", "--augment", "-1", "--out", "{in}/o.jsonl"), ("augment_ratio",)),
    Case("corpus", ("generate", "--trials", "x", "--out", "{in}/o.jsonl"), ("--trials", "'x'")),
    Case("corpus", ("generate", "--out", "{in}/dir.jsonl"), ("dir.jsonl",)),
    Case("corpus", ("generate", "--out", "/proc/findrl.jsonl"), ("/proc",)),
    Case("corpus", ("frobnicate",), ("invalid choice", "'frobnicate'")),
    *[
        Case("corpus", ("generate", "--task", f"{{in}}/{name}", "--out", "{in}/o.jsonl"), (name,))
        for name in ("notyaml.yaml", "list.yaml", "empty.yaml", "badkind.yaml", "dir.yaml")
    ],
    Case(
        "corpus",
        ("generate", "--task", "/no/such.yaml", "--out", "{in}/o.jsonl"),
        ("/no/such.yaml",),
    ),
]

PERCEPTION_CLI: list[Case] = [
    *[
        Case("evaluate_perception", (f"{{in}}/{name}",), (name, *extra))
        for name, extra in (
            ("empty.tsv", ("empty",)),
            ("noheader.tsv", ("column",)),
            ("badcolumn.tsv", ("mood",)),
            ("fields.tsv", (":2",)),
            ("unknown_da.tsv", (":2", "shout")),
            ("unknown_action.tsv", (":2", "fly")),
            ("unknown_object.tsv", (":2", "banana")),
            ("unknown_location.tsv", (":2", "attic")),
            ("empty_text.tsv", (":2",)),
            ("header_only.tsv", ("no utterance",)),
            ("badutf8.tsv", ("UTF-8",)),
            ("bad_after.tsv", (":2", "dance")),
            ("dir.tsv", ()),
        )
    ],
    Case("evaluate_perception", ("/no/such.tsv",), ("/no/such.tsv",)),
    Case(
        "evaluate_perception",
        ("{in}/ok.tsv", "perception=wav"),
        ("perception.speech.channel", "'text'"),
    ),
    Case("evaluate_perception", ("{in}/ok.tsv", "task=nosuch"), ("task/nosuch",)),
    Case("evaluate_perception", ("{in}/ok.tsv", "nosuchkey=1"), ("nosuchkey",)),
    Case(
        "evaluate_perception",
        ("{in}/ok.tsv", "perception.da.min_confidence=3"),
        ("min_confidence",),
    ),
]

WAV_CASES = [
    ("text.wav", "RIFF"),
    ("empty.wav", "empty.wav"),
    ("header_only.wav", "header_only.wav"),
    ("short_fmt.wav", "'fmt ' chunk"),
    ("no_fmt.wav", "no_fmt.wav"),
    ("no_data.wav", "no audio"),
    ("bits24.wav", "24-bit"),
    ("width1.wav", "width1.wav"),
    ("float.wav", "float.wav"),
    ("huge_size.wav", "huge_size.wav"),
    ("dir.wav", "dir.wav"),
    ("no_such.wav", "no_such.wav"),
]


def all_cases() -> list[Case]:
    cases = []
    for app in HYDRA_APPS:
        for args, message, code in COMMON_OVERRIDES:
            if app == "evaluate":  # it needs a policy before it reads anything else
                args = ("+policy=hbatn", *args)
            cases.append(Case(app, args, message, code, slow=app not in FAST_APPS))
    for app in ("evaluate", "interact", "user_study"):
        for args, message in POLICY_CASES:
            cases.append(Case(app, args, message, slow=app != "evaluate"))
    cases += [
        Case("evaluate", (), ("policy is missing",)),
        Case("user_study", ("+policy=hbatn", "study.participants=0"), ("study.participants",)),
        Case("user_study", ("+policy=hbatn", "participant=nosuch"), ("participant/nosuch",), 1),
        Case("interact", ("+policy=hbatn", "robot=nosuch"), ("robot/nosuch",), 1),
        Case("interact", ("+policy=hbatn", "perception.da_checkpoint={in}/dir.pt"), ("dir.pt",)),
        Case("interact", ("+policy=hbatn", "interaction.participant=a b"), ("participant",)),
    ]
    return cases + CORPUS_CLI + PERCEPTION_CLI


CASES = all_cases()


def _params(cases):
    return [pytest.param(c, id=c.id, marks=[pytest.mark.slow] if c.slow else []) for c in cases]


# -- running a case ----------------------------------------------------------------------------
class _TooLong(Exception):
    pass


@contextlib.contextmanager
def _limit(seconds: float):
    def on_alarm(signum, frame):
        raise _TooLong

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def run_case(case: Case, folder: Path, work: Path, monkeypatch, capsys):
    """The outcome (clear / traceback / silent / partial / wrong), exit code, stderr and the
    files left behind."""
    import importlib

    args = [a.replace("{in}", str(folder)) for a in case.args]
    module = importlib.import_module(f"findrl.cli.{case.entry}")
    handlers = logging.getLogger().handlers[:]  # Hydra's, in-process, point into the run folder
    monkeypatch.chdir(work)
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    monkeypatch.delenv("FINDRL_DEBUG", raising=False)
    before = set(folder.iterdir())
    code: int | None
    crashed = ""
    try:
        with _limit(CASE_LIMIT_S):
            if case.entry in HYDRA_APPS:
                monkeypatch.setattr(sys, "argv", [f"findrl.{case.entry}", *args])
                module.main()
                code = 0
            else:
                code = module.main(args)
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except _TooLong:
        code = None
    except BaseException as e:  # an exception out of main is the outcome
        code, crashed = -1, f"{type(e).__name__}: {e}"
    root = logging.getLogger()
    for h in root.handlers[:]:
        if h not in handlers:
            root.removeHandler(h)
            h.close()
    captured = capsys.readouterr()
    err = captured.err + crashed
    said = err + captured.out  # corpus validate reports a bad file's problems on stdout
    new_files = [p for p in work.rglob("*")] + [p for p in folder.iterdir() if p not in before]
    if code == -1 or "Traceback" in err:
        outcome = "traceback"
    elif code in (0, None):
        outcome = "silent"
    elif new_files:
        outcome = "partial"
    elif code == case.code and all(m in said for m in case.message) and said.strip():
        outcome = "clear"
    else:
        outcome = "wrong"  # an error, but not the documented code or message
    for p in new_files:  # the next case starts clean
        if p.is_dir():
            import shutil

            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
    record = os.environ.get("FINDRL_BAD_INPUT_OUTCOMES")
    if record:
        with open(record, "a") as f:
            f.write(json.dumps({"entry": case.entry, "id": case.id, "outcome": outcome}) + "\n")
    return outcome, code if code is not None else -2, err, [str(p) for p in new_files]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("bad") / "in"
    _inputs(folder)
    return folder


@pytest.mark.parametrize("case", _params(CASES))
def test_bad_input_is_a_clear_error(case, inputs, tmp_path, monkeypatch, capsys):
    work = tmp_path / "work"
    work.mkdir()
    outcome, code, err, left = run_case(case, inputs, work, monkeypatch, capsys)
    assert outcome == "clear", (outcome, code, err[-1500:], left)
    if "HYDRA_FULL_ERROR" not in err and "Available options" not in err:
        # one message, not a log (Hydra lists the options; a YAML error shows the spot)
        assert len(err.strip().splitlines()) <= 10


def test_the_suite_has_at_least_120_cases():
    assert len(CASES) + len(WAV_CASES) >= 120
    assert {c.entry for c in CASES} >= {*HYDRA_APPS, "corpus", "evaluate_perception"}


# -- WAV files: the session's wav channel asks again, naming the file -----------------------------
@pytest.fixture(scope="module")
def wav_perception(study_task, study_corpus):
    from findrl.interaction.perceive import Perception, PerceptionConfig, default_calibration
    from findrl.perception import ActionExtractor, PointingRecognizer
    from findrl.perception.phonetic import corpus_vocabulary
    from findrl.perception.recognition import SpeechConfig, SpeechRecognizer

    class _Fixed:
        def predict_proba(self, text):
            return {"instruct": 1.0}

    cfg = PerceptionConfig(speech=SpeechConfig(channel="wav"))
    return Perception(
        study_task,
        _Fixed(),
        ActionExtractor(study_task, None),
        PointingRecognizer(study_task, default_calibration()),
        cfg,
        vocabulary=corpus_vocabulary(study_corpus),
        recognizer=SpeechRecognizer(study_task, trials=study_corpus, config=cfg.speech),
    )


@pytest.mark.parametrize(("name", "message"), WAV_CASES)
def test_a_bad_wav_file_is_asked_again_naming_it(wav_perception, study_task, inputs, name, message):
    from findrl.interaction.session import InputProblem
    from findrl.interaction.tracker import TrialTracker

    from .conftest import STUDY_PLACEMENT

    (inputs / "dir.wav").mkdir(exist_ok=True)
    heard = wav_perception.perceive(str(inputs / name), TrialTracker(study_task, STUDY_PLACEMENT))
    outcome = (
        "clear"
        if heard.problem_kind is InputProblem.unusable and message in (heard.problem or "")
        else ("silent" if heard.problem is None else "wrong")
    )
    record = os.environ.get("FINDRL_BAD_INPUT_OUTCOMES")
    if record:
        with open(record, "a") as f:
            f.write(
                json.dumps({"entry": "interact perception=wav", "id": name, "outcome": outcome})
                + "\n"
            )
    assert outcome == "clear", heard
