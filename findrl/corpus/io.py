"""JSONL reading and writing of trials, streaming and validated against the task."""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from findrl.corpus.schema import Problem, Trial, check_trial, trial_from_dict
from findrl.task import FindTask
from findrl.utils.atomic import atomic_write_text


class CorpusError(ValueError):
    """A corpus line is invalid; names the file, the line number, the field and the value."""

    def __init__(self, path: str | Path, line: int, problem: Problem) -> None:
        self.path, self.line, self.problem = str(path), line, problem
        super().__init__(f"{path}:{line}: {problem}")


@dataclass(frozen=True)
class LineProblem:
    line: int
    problem: Problem

    def __str__(self) -> str:
        return f"line {self.line}: {self.problem}"


#: The longest line read (a trial of the real corpus is a few KB): a longer one is reported,
#: not parsed, so a corrupt or hostile file cannot take the reader's memory.
MAX_LINE_BYTES = 1 << 20
#: The deepest JSON nesting of a valid trial is 4 (trial, moves, move, gold); deeper is invalid.
MAX_DEPTH = 8


_TOO_DEEP = object()


def _depth(x: object, limit: int) -> int:
    """The nesting depth of a parsed JSON value, counted up to ``limit + 1``."""
    if limit < 0 or not isinstance(x, dict | list):
        return 0
    children = x.values() if isinstance(x, dict) else x
    return 1 + max((_depth(c, limit - 1) for c in children), default=0)


def _open(path: Path):
    if path.is_dir():
        raise CorpusError(path, 0, Problem("<file>", str(path), "is a folder; expected a file"))
    return path.open("rb")  # decoded line by line, so that a bad byte names its line


def _parse(path: Path, task: FindTask) -> Iterator[tuple[int, Trial | None, list[Problem]]]:
    with _open(path) as f:
        for lineno, raw_line in enumerate(f, start=1):
            if len(raw_line) > MAX_LINE_BYTES:
                size = f"{len(raw_line):,} bytes"
                yield lineno, None, [Problem("<line>", size, f"longer than {MAX_LINE_BYTES:,}")]
                continue
            try:
                line = raw_line.decode("utf-8")
            except UnicodeDecodeError as e:
                snippet = raw_line[max(0, e.start - 10) : e.start + 10]
                msg = f"not UTF-8: byte {e.start + 1} of the line ({raw_line[e.start]:#04x})"
                yield lineno, None, [Problem("<encoding>", snippet, msg)]
                continue
            if not line.strip():
                continue
            try:
                raw = json.loads(line)
            except json.JSONDecodeError as e:
                yield (
                    lineno,
                    None,
                    [Problem("<json>", line.strip()[:60], f"not valid JSON: {e.msg}")],
                )
                continue
            except RecursionError:  # nested beyond the parser's stack
                raw = _TOO_DEEP
            if raw is _TOO_DEEP or _depth(raw, MAX_DEPTH) > MAX_DEPTH:
                msg = f"JSON nested deeper than {MAX_DEPTH} levels (a trial has 4)"
                yield lineno, None, [Problem("<json>", line.strip()[:60], msg)]
                continue
            problems = check_trial(raw, task)
            yield lineno, (None if problems else trial_from_dict(raw)), problems


def read_trials(path: str | Path, task: FindTask) -> Iterator[Trial]:
    """Stream the trials of a JSONL file, validating each line against ``task``.

    Raises:
        CorpusError: at the first invalid line (file, line, field, value, what is allowed),
            and for a folder given as the file (line 0).
        FileNotFoundError: when the file does not exist.
    """
    path = Path(path)
    seen: dict[str, int] = {}
    for lineno, trial, problems in _parse(path, task):
        if problems:
            raise CorpusError(path, lineno, problems[0])
        assert trial is not None
        if trial.id in seen:
            raise CorpusError(
                path, lineno, Problem("id", trial.id, f"duplicate of line {seen[trial.id]}")
            )
        seen[trial.id] = lineno
        yield trial


def load_trials(path: str | Path, task: FindTask) -> list[Trial]:
    """All trials of a JSONL file (see :func:`read_trials`); an empty file is an error."""
    trials = list(read_trials(path, task))
    if not trials:
        raise CorpusError(path, 0, Problem("<file>", str(path), "the corpus holds no trial"))
    return trials


def validate_file(path: str | Path, task: FindTask) -> list[LineProblem]:
    """Every problem of every line of a JSONL file (empty when the file is valid)."""
    path = Path(path)
    out: list[LineProblem] = []
    seen: dict[str, int] = {}
    n = 0
    for lineno, trial, problems in _parse(path, task):
        n += 1
        out.extend(LineProblem(lineno, p) for p in problems)
        if trial is not None:
            if trial.id in seen:
                out.append(
                    LineProblem(
                        lineno, Problem("id", trial.id, f"duplicate of line {seen[trial.id]}")
                    )
                )
            seen[trial.id] = lineno
    if n == 0:
        out.append(LineProblem(0, Problem("<file>", str(path), "the corpus holds no trial")))
    return out


def dumps_trial(trial: Trial) -> str:
    return json.dumps(trial.to_dict(), ensure_ascii=False, separators=(",", ":"))


def write_trials(path: str | Path, trials: Iterable[Trial]) -> Path:
    """Write trials as JSONL atomically (a reader never sees a half-written file)."""
    path = Path(path)
    text = "".join(dumps_trial(t) + "\n" for t in trials)
    atomic_write_text(path, text)
    return path
