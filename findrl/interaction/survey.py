"""The paper's post-session survey (its appendix): 15 Likert questions in six groups.

Groups (the paper's Table of survey results, G1-G6): comfort, responsiveness and predictability
on 7-point scales; familiarity/learning, fatigue/habituation and overall quality on 5-point
scales. For fatigue a lower score is better. :func:`ask_survey` asks every question through a
prompt function and re-asks on an answer outside the scale; :func:`group_means` averages any
number of participants' answers per group, as the paper's table does.

Example::

    >>> answers = ask_survey(lambda q: "5")          # every answer "5"
    >>> group_means([answers])["G6"]
    5.0
"""

from __future__ import annotations

import json
import statistics
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from findrl.utils.atomic import atomic_write_text

__all__ = [
    "GROUPS",
    "QUESTIONS",
    "Question",
    "SurveyAnswers",
    "ask_survey",
    "group_means",
    "survey_table",
]

_SEVEN_POOR_WELL = (
    "Very Poor",
    "Poor",
    "Slightly Poor",
    "Neutral",
    "Well",
    "Slightly Well",
    "Very Well",
)
_AGREE = ("Strongly Disagree", "Disagree", "Neutral", "Agree", "Strongly Agree")


def _seven(neg: str, pos: str) -> tuple[str, ...]:
    return (
        f"Very {neg}",
        neg,
        f"Slightly {neg}",
        "Neutral",
        f"Slightly {pos}",
        pos,
        f"Very {pos}",
    )


def _five_level(word: str) -> tuple[str, ...]:
    return (
        f"Not {word} at all",
        f"Slightly {word}",
        f"Moderately {word}",
        word.capitalize(),
        f"Significantly {word}",
    )


@dataclass(frozen=True)
class Question:
    id: str
    group: str
    text: str
    #: The scale's labels, from 1 up.
    labels: tuple[str, ...]

    @property
    def scale(self) -> int:
        return len(self.labels)

    def prompt(self) -> str:
        options = ", ".join(f"{i}: {lab}" for i, lab in enumerate(self.labels, start=1))
        return f"[{self.id}] {self.text} ({options})"


#: group id -> name (the paper's §5.3).
GROUPS: Mapping[str, str] = {
    "G1": "Comfort",
    "G2": "Responsiveness",
    "G3": "Predictability",
    "G4": "Familiarity, Learning",
    "G5": "Fatigue, Habituation",
    "G6": "Overall Quality",
}

#: The 15 questions of the paper's appendix, in order, with their scales.
QUESTIONS: tuple[Question, ...] = (
    Question(
        "Q1",
        "G1",
        "How comfortable were you during the interaction?",
        _seven("Uncomfortable", "Comfortable"),
    ),
    Question(
        "Q2",
        "G1",
        "If you were to have an assistant to help you find objects from various locations, "
        "would it be acceptable to have this robot as your assistant? (under the condition "
        "that the places are reachable for the robot)",
        _seven("Unacceptable", "Acceptable"),
    ),
    Question(
        "Q3",
        "G1",
        "How well was the robot able to make the interaction natural and relaxed?",
        _SEVEN_POOR_WELL,
    ),
    Question(
        "Q4",
        "G2",
        "How well was the robot able to respond to your actions during the interaction?",
        _SEVEN_POOR_WELL,
    ),
    Question(
        "Q5",
        "G2",
        "How well was the robot able to take the initiative and move the interaction forward "
        "when the instructions weren't clear?",
        _SEVEN_POOR_WELL,
    ),
    Question(
        "Q6",
        "G2",
        "How similar was the robot's behavior to how a human assistant would behave?",
        _seven("Unsimilar", "Similar"),
    ),
    Question(
        "Q7",
        "G3",
        "How confident were you that the robot would be able to help you find the object you "
        "were looking for?",
        _seven("Unconfident", "Confident"),
    ),
    Question(
        "Q8",
        "G3",
        "How well were you able to predict how the robot would act during the interaction?",
        _SEVEN_POOR_WELL,
    ),
    Question(
        "Q9",
        "G3",
        "How well was the robot able to express what it was trying to do?",
        _SEVEN_POOR_WELL,
    ),
    Question(
        "Q10",
        "G4",
        "As you progressed through the trials, did you find it easier to interact with the robot?",
        _AGREE,
    ),
    Question(
        "Q11",
        "G4",
        "As you progressed through the trials, did you adapt your behavior?",
        _AGREE,
    ),
    Question("Q12", "G5", "How tired did you get as trials went on?", _five_level("tired")),
    Question(
        "Q13", "G5", "How frustrated did you get as trials went on?", _five_level("frustrated")
    ),
    Question("Q14", "G5", "How bored did you get as trials went on?", _five_level("bored")),
    Question(
        "Q15",
        "G6",
        "How would you rate your experience according to your expectations?",
        (
            "Significantly worse than expected",
            "Worse than expected",
            "Same as expected",
            "Better than expected",
            "Significantly better than expected",
        ),
    ),
)

_BY_ID = {q.id: q for q in QUESTIONS}


@dataclass(frozen=True)
class SurveyAnswers:
    """One participant's answers: question id -> Likert value, or ``None`` where the
    participant declined to answer (said so, or gave no valid answer in the tries allowed)."""

    answers: Mapping[str, int | None]

    def __post_init__(self) -> None:
        missing = [q.id for q in QUESTIONS if q.id not in self.answers]
        unknown = [k for k in self.answers if k not in _BY_ID]
        if missing or unknown:
            raise ValueError(
                f"survey answers: missing {missing or 'none'}, unknown {unknown or 'none'}; "
                f"expected exactly {[q.id for q in QUESTIONS]}"
            )
        for qid, v in self.answers.items():
            q = _BY_ID[qid]
            if v is None:
                continue
            if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= q.scale:
                raise ValueError(f"survey answer {qid} = {v!r}: expected an integer 1..{q.scale}")

    def group_means(self) -> dict[str, float | None]:
        return group_means([self])

    @property
    def declined(self) -> list[str]:
        """The questions left unanswered."""
        return [qid for qid, v in self.answers.items() if v is None]

    def to_dict(self) -> dict[str, object]:
        return {"answers": dict(self.answers), "group_means": self.group_means()}

    def save(self, path: str | Path) -> Path:
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> SurveyAnswers:
        raw = json.loads(Path(path).read_text(encoding="utf-8"))
        if not isinstance(raw, dict) or not isinstance(raw.get("answers"), dict):
            raise ValueError(f"{path}: expected a JSON object with an 'answers' object")
        return cls(dict(raw["answers"]))


#: Typed answers that decline a question (recorded as ``None``, not asked again).
DECLINE = ("skip", "pass", "-", "no answer", "decline", "refuse")


def parse_answer(question: Question, text: str) -> int | None:
    """The Likert value of a typed answer, or None if it is not a number on the scale."""
    try:
        value = int(text.strip())
    except ValueError:
        return None
    return value if 1 <= value <= question.scale else None


def ask_survey(
    ask: Callable[[str], str],
    tell: Callable[[str], None] = lambda _: None,
    questions: Sequence[Question] = QUESTIONS,
    max_tries: int = 5,
) -> SurveyAnswers:
    """Ask every question with ``ask(prompt) -> answer``, re-asking on an invalid answer.

    An answer in :data:`DECLINE` (``skip``, ...) declines the question; after ``max_tries``
    invalid answers the question counts as declined too (``None``), so a participant who
    cannot or will not answer never ends the session.

    Raises:
        EOFError: from ``ask`` when the input ends (the caller keeps what was logged).
    """
    answers: dict[str, int | None] = {}
    for q in questions:
        answers[q.id] = None
        for _ in range(max_tries):
            text = ask(q.prompt())
            if text.strip().lower() in DECLINE:
                break
            value = parse_answer(q, text)
            if value is not None:
                answers[q.id] = value
                break
            tell(f"Please answer with a number from 1 to {q.scale}, or 'skip'.")
        else:
            tell(f"No answer recorded for {q.id}.")
    return SurveyAnswers(answers)


def group_means(participants: Iterable[SurveyAnswers]) -> dict[str, float | None]:
    """Mean Likert value per group over all participants' answers to its questions (declined
    questions left out; ``None`` for a group nobody answered)."""
    values: dict[str, list[int]] = {g: [] for g in GROUPS}
    n = 0
    for p in participants:
        n += 1
        for q in QUESTIONS:
            if (v := p.answers[q.id]) is not None:
                values[q.group].append(v)
    if n == 0:
        raise ValueError("group_means: no participants")
    return {g: statistics.fmean(v) if v else None for g, v in values.items()}


def survey_table(participants: Sequence[SurveyAnswers]) -> str:
    """The paper's survey table (average Likert per group) as markdown."""
    means = group_means(participants)
    head = "| | " + " | ".join(GROUPS) + " |"
    names = "| group | " + " | ".join(GROUPS.values()) + " |"
    sep = "|---" * (len(GROUPS) + 1) + "|"
    row = (
        "| average Likert | "
        + " | ".join("–" if means[g] is None else f"{means[g]:.2f}" for g in GROUPS)
        + " |"
    )
    return "\n".join([head, sep, names, row, "", f"participants: {len(participants)}"])
