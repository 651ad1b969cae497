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


def _parse(path: Path, task: FindTask) -> Iterator[tuple[int, Trial | None, list[Problem]]]:
    with path.open(encoding="utf-8") as f:
        for lineno, line in enumerate(f, start=1):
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
            problems = check_trial(raw, task)
            yield lineno, (None if problems else trial_from_dict(raw)), problems


def read_trials(path: str | Path, task: FindTask) -> Iterator[Trial]:
    """Stream the trials of a JSONL file, validating each line against ``task``.

    Raises:
        CorpusError: at the first invalid line (file, line, field, value, what is allowed).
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
