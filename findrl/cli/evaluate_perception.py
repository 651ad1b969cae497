"""``python -m findrl.evaluate_perception FILE.tsv [--out PATH] [--speech-form] [overrides]``: the
robot's text perception scored on anyone's annotated ELD utterances.

Each line of the file is one utterance the robot hears as typed text; the session's perception
(:class:`~findrl.interaction.perceive.Perception`: the DA classifier, trained or taken from the
cache as a session does, and the action extractor) perceives it alone, as ELD's move right
after HEL's ``after`` action when the line gives one (the classifier reads it with
``perception.da.context=previous_hel``; the perception's own rules, such as "only a
verification can be affirmed", read it always). The overrides are Hydra's, as for
``python -m findrl.interact`` (``task=kitchen``, ``perception.da.context=previous_hel``,
``perception.da_checkpoint=DIR``, ``corpus.seed=1``, ...).

**The file** (tab-separated, UTF-8, a header line first; column order free, ``after`` and
``pointing`` optional; blank lines and lines starting with ``#`` are skipped):

=========  ======================================================================================
text       what ELD says
da         the dialogue act; several separated by ``|`` when any of them is right (the first
           is the main one, the row of the confusion table)
action     ELD's action (a name of the task's ``eld_actions``)
object     the O_T the move gives: a full object name (``red cup``), a kind or a kind's synonym
           (``mug``), a colour, or empty
location   the location the move gives (a name or a synonym), or empty
after      HEL's previous action (a name of the task's ``hel_actions``), or empty
pointing   a location ELD points at while saying the words (a name or a synonym: perception
           sees the line's words with ``<point LOCATION>``, as a session does), or empty
=========  ======================================================================================

A malformed file, an unknown tag, action, object word or location is an error naming the file,
the line and the field (exit status 2). An (action, DA) pair the task does not allow is only
warned about: it still scores, and perception (which keeps to the task's pairs) gets it wrong.

**The scores.** A move the robot cannot act on (it asks again) counts as perceived (none,
none) and as a re-prompt. ``da_accuracy``: the perceived DA is one of the line's tags;
``per_da``: the same per main tag, with the confusion of main tag against perceived DA;
``action_accuracy``; ``object_accuracy`` and ``location_accuracy`` over all lines (an empty
gold field is right when perception gives nothing); an object is right when the perceived O_T
is the gold object (a colour alone: the task's only object of that colour, if there is one,
else any object of that colour); ``intent_accuracy``: DA, action, O_T and L all right;
``reprompt_rate``. The JSON (``--out``, default ``FILE-STEM.perception.json`` in the current
folder) has them all and every line's perception; the last line printed is
``da_accuracy=0.xxx intent_accuracy=0.xxx``.

**``--speech-form``** scores the lines as speech recognition writes them (lower case, no
punctuation, as :func:`findrl.perception.language_model.words` hears them: "Cabinet?" is read
as ``cabinet``), the annotations unchanged; the default output is then
``FILE-STEM.speech.perception.json``.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import sys
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from findrl.paths import DATA_DIR
from findrl.task import FindTask
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger("findrl.evaluate_perception")


__all__ = [
    "DATA_DIR",
    "AnnotatedUtterance",
    "AnnotationError",
    "PerceivedLine",
    "PerceptionReport",
    "evaluate_lines",
    "main",
    "read_annotations",
]

REQUIRED_COLUMNS = ("text", "da", "action", "object", "location")
OPTIONAL_COLUMNS = ("after", "pointing")


class AnnotationError(ValueError):
    """A bad annotation file: ``FILE:LINE: field 'NAME' = VALUE: problem``."""

    def __init__(self, path: str | Path, line: int, field_name: str, value: Any, problem: str):
        self.path, self.line, self.field, self.value = str(path), line, field_name, value
        super().__init__(f"{path}:{line}: field '{field_name}' = {value!r}: {problem}")


@dataclass(frozen=True)
class AnnotatedUtterance:
    """One line of the file, its values checked against the task."""

    line: int
    text: str
    das: tuple[str, ...]
    action: str
    #: The gold object as written (``red cup``, ``mug``, ``red``) and as task values: the
    #: object names it may be (one for a full name, all of a colour for a bare colour).
    object_text: str
    object_values: tuple[str, ...]
    #: A bare kind's name (``cup`` for ``mug``), else None.
    object_kind: str | None
    location: str | None
    after: str | None
    #: The location ELD points at with the words (a location name), or None.
    pointing: str | None = None

    @property
    def main_da(self) -> str:
        return self.das[0]


@dataclass
class PerceivedLine:
    """What perception made of one line, and which parts are right."""

    line: int
    text: str
    gold_da: list[str]
    gold_action: str
    gold_object: str
    gold_location: str | None
    after: str | None
    da: str
    action: str
    ot: str | None
    l: str | None
    reprompt: bool
    problem: str | None
    da_ok: bool
    action_ok: bool
    object_ok: bool
    location_ok: bool
    pointing: str | None = None

    @property
    def intent_ok(self) -> bool:
        return self.da_ok and self.action_ok and self.object_ok and self.location_ok


@dataclass
class PerceptionReport:
    """The scores of one file (see the module docstring)."""

    file: str
    n: int
    da_accuracy: float
    action_accuracy: float
    object_accuracy: float
    location_accuracy: float
    intent_accuracy: float
    reprompt_rate: float
    #: main tag -> {"n", "accuracy"} (accuracy: the perceived DA is one of the line's tags).
    per_da: dict[str, dict[str, float]]
    #: main tag -> perceived DA -> count.
    confusion: dict[str, dict[str, int]]
    #: gold action -> {"n", "accuracy"}.
    per_action: dict[str, dict[str, float]]
    settings: dict[str, Any] = field(default_factory=dict)
    lines: list[dict[str, Any]] = field(default_factory=list)

    def metrics(self) -> dict[str, float]:
        """The headline figures, namespaced."""
        return {
            f"perception/{k}": getattr(self, k)
            for k in (
                "da_accuracy",
                "action_accuracy",
                "object_accuracy",
                "location_accuracy",
                "intent_accuracy",
                "reprompt_rate",
            )
        }

    def to_json(self, path: str | Path) -> None:
        atomic_write_text(path, json.dumps(asdict(self), indent=2) + "\n")

    def to_text(self) -> str:
        out = [f"{self.file}: {self.n} utterances"]
        out += [f"  {k:<28} {v:.3f}" for k, v in self.metrics().items()]
        out.append("")
        out.append(f"  {'DA (main tag)':<14} {'n':>4} {'accuracy':>9}   perceived as")
        for da, s in self.per_da.items():
            seen = ", ".join(
                f"{p} {c}" for p, c in sorted(self.confusion[da].items(), key=lambda x: -x[1])
            )
            out.append(f"  {da:<14} {int(s['n']):>4} {s['accuracy']:>9.3f}   {seen}")
        out.append("")
        out.append(f"  {'action':<14} {'n':>4} {'accuracy':>9}")
        for a, s in self.per_action.items():
            out.append(f"  {a:<14} {int(s['n']):>4} {s['accuracy']:>9.3f}")
        return "\n".join(out)


# ------------------------------------------------------------------------------------------
# Reading
# ------------------------------------------------------------------------------------------
def _synonym_table(task: FindTask) -> tuple[dict[str, str], dict[str, str]]:
    """Lower-case word -> kind name, word -> location name (names and synonyms)."""
    kinds = {k.name: k.name for k in task.object_kinds}
    for k in task.object_kinds:
        kinds.update({s.lower(): k.name for s in k.synonyms})
    locations = {x.name.replace("_", " "): x.name for x in task.locations}
    for x in task.locations:
        locations.update({s.lower(): x.name for s in x.synonyms})
    return kinds, locations


def _gold_object(
    task: FindTask, kinds: dict[str, str], raw: str
) -> tuple[tuple[str, ...], str | None] | str:
    """(object values, kind) for a gold object, or the problem with it."""
    words = raw.lower().replace("_", " ").split()
    if not words:
        return (), None
    colours = set(task.colours)
    colour = words[0] if words[0] in colours else None
    rest = " ".join(words[1:] if colour else words)
    if colour and not rest:
        return tuple(o.name for o in task.objects if o.colour == colour), None
    kind = kinds.get(rest)
    if kind is None:
        allowed = f"a colour ({', '.join(task.colours)}) and/or a kind ({', '.join(sorted(kinds))})"
        return f"not an object of task '{task.name}'; expected {allowed}"
    if colour is None:
        return (), kind
    names = [o.name for o in task.objects if o.colour == colour and o.kind == kind]
    if not names:
        return f"task '{task.name}' has no {colour} {kind}; objects: {', '.join(task.object_names)}"
    return tuple(names), None


def read_annotations(path: str | Path, task: FindTask) -> list[AnnotatedUtterance]:
    """The checked lines of an annotation TSV (see the module docstring).

    Raises:
        AnnotationError: naming the file, the line (1-based, the header is line 1) and the
            field: a missing column, a wrong number of fields, an empty text or DA, an unknown
            DA tag, ELD action, object, location or HEL action.
        OSError: the file cannot be read.
    """
    path = Path(path)
    kinds, locations = _synonym_table(task)
    with path.open(encoding="utf-8", newline="") as f:
        rows = list(csv.reader(f, delimiter="\t", quoting=csv.QUOTE_NONE))
    numbered = [
        (i, r)
        for i, r in enumerate(rows, start=1)
        if any(c.strip() for c in r) and not r[0].lstrip().startswith("#")
    ]
    if not numbered:
        raise AnnotationError(path, 1, "header", "", "the file is empty; expected a header line")
    header_line, header = numbered[0]
    header = [h.strip() for h in header]
    for name in REQUIRED_COLUMNS:
        if name not in header:
            raise AnnotationError(
                path,
                header_line,
                "header",
                "\t".join(header),
                f"no column {name!r}; expected the columns "
                f"{', '.join(REQUIRED_COLUMNS)} (and optionally {', '.join(OPTIONAL_COLUMNS)})",
            )
    unknown = [h for h in header if h not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS]
    if unknown:
        raise AnnotationError(
            path,
            header_line,
            "header",
            unknown[0],
            f"unknown column; allowed: {', '.join(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)}",
        )
    out = []
    for line, row in numbered[1:]:
        while len(row) < len(header) and header[len(row)] in OPTIONAL_COLUMNS:
            row = [*row, ""]  # empty optional last fields whose tabs an editor dropped
        if len(row) != len(header):
            raise AnnotationError(
                path,
                line,
                "line",
                "\t".join(row),
                f"{len(row)} tab-separated fields; expected {len(header)} ({', '.join(header)})",
            )
        rec = {h: v.strip() for h, v in zip(header, row, strict=True)}
        out.append(_check_row(path, line, rec, task, kinds, locations))
    if not out:
        raise AnnotationError(path, header_line, "line", "", "no utterance after the header")
    return out


def _check_row(
    path: Path,
    line: int,
    rec: dict[str, str],
    task: FindTask,
    kinds: dict[str, str],
    locations: dict[str, str],
) -> AnnotatedUtterance:
    def fail(name: str, problem: str) -> AnnotationError:
        return AnnotationError(path, line, name, rec.get(name, ""), problem)

    if not rec["text"]:
        raise fail("text", "empty; expected what ELD says")
    das = tuple(d.strip() for d in rec["da"].split("|"))
    if not rec["da"] or not all(das):
        raise fail("da", "expected a tag, or several separated by '|'")
    for d in das:
        if not task.has("da", d):
            raise AnnotationError(
                path,
                line,
                "da",
                d,
                f"not a dialogue act of task '{task.name}'; "
                f"allowed: {', '.join(task.dialogue_acts)}",
            )
    action = rec["action"]
    if not task.has("eld", action):
        raise fail(
            "action",
            f"not an ELD action of task '{task.name}'; allowed: {', '.join(task.eld_action_names)}",
        )
    obj = _gold_object(task, kinds, rec["object"])
    if isinstance(obj, str):
        raise fail("object", obj)
    place: dict[str, str | None] = {"location": None, "pointing": None}
    for name in place:
        if rec.get(name):
            place[name] = locations.get(" ".join(rec[name].lower().replace("_", " ").split()))
            if place[name] is None:
                raise fail(
                    name,
                    f"not a location of task '{task.name}'; allowed: "
                    f"{', '.join(sorted(locations))}" + (" or empty" if name == "pointing" else ""),
                )
    loc = place["location"]
    after = rec.get("after") or None
    if after is not None and not task.has("hel", after):
        raise fail(
            "after",
            f"not a HEL action of task '{task.name}'; allowed: "
            f"{', '.join(task.hel_action_names)} or empty",
        )
    allowed = task.eld_action(action).das
    if not any(d in allowed for d in das):
        log.warning(
            "%s:%d: ELD %s is never %s in task '%s' (allowed: %s)",
            path, line, action, "/".join(das), task.name, ", ".join(allowed),
        )  # fmt: skip
    return AnnotatedUtterance(
        line=line,
        text=rec["text"],
        das=das,
        action=action,
        object_text=rec["object"],
        object_values=obj[0],
        object_kind=obj[1],
        location=loc,
        after=after,
        pointing=place["pointing"],
    )


# ------------------------------------------------------------------------------------------
# Scoring
# ------------------------------------------------------------------------------------------
def _object_ok(u: AnnotatedUtterance, ot: str | None) -> bool:
    if not u.object_values and u.object_kind is None:
        return ot is None
    if u.object_kind is not None:
        return ot == u.object_kind
    return ot in u.object_values


def evaluate_lines(
    task: FindTask, perception: Any, items: Sequence[AnnotatedUtterance], file: str = ""
) -> PerceptionReport:
    """Perceive every line alone (after HEL's ``after``, with its ``pointing``) and score it.

    ``perception`` is a :class:`~findrl.interaction.perceive.Perception` (or anything with its
    ``perceive(line, tracker)``).

    Raises:
        ValueError: no lines.
    """
    from findrl.interaction.tracker import HelMoveResult, TrialTracker

    if not items:
        raise ValueError("evaluate_lines: no annotated utterances")
    done: list[PerceivedLine] = []
    for u in items:
        tracker = TrialTracker(task, placement={})
        if u.after is not None:
            da = task.hel_action(u.after).das[0]
            tracker.last_hel = HelMoveResult(action=u.after, da=da, ot=None, l=None, o=None)
        # The words alone (a "<" would read as a gesture), and the line's pointing gesture.
        line = u.text.replace("<", " ")
        if u.pointing is not None:
            line += f" <point {u.pointing}>"
        heard = perception.perceive(line, tracker)
        reprompt = heard.problem is not None
        da, action = ("none", "none") if reprompt else (heard.da, heard.action)
        ot = None if reprompt else heard.ot
        loc = None if reprompt else heard.l
        done.append(
            PerceivedLine(
                line=u.line,
                text=u.text,
                gold_da=list(u.das),
                gold_action=u.action,
                gold_object=u.object_text,
                gold_location=u.location,
                after=u.after,
                da=da,
                action=action,
                ot=ot,
                l=loc,
                reprompt=reprompt,
                problem=heard.problem,
                da_ok=da in u.das,
                action_ok=action == u.action,
                object_ok=_object_ok(u, ot),
                location_ok=loc == u.location,
                pointing=u.pointing,
            )
        )
    n = len(done)

    def share(flags: Sequence[bool]) -> float:
        return sum(flags) / len(flags)

    per_da: dict[str, dict[str, float]] = {}
    confusion: dict[str, dict[str, int]] = {}
    for d in [d for d in task.dialogue_acts if any(u.main_da == d for u in items)]:
        rows = [p for p, u in zip(done, items, strict=True) if u.main_da == d]
        per_da[d] = {"n": len(rows), "accuracy": share([p.da_ok for p in rows])}
        confusion[d] = dict(Counter(p.da for p in rows))
    per_action = {}
    for a in [a for a in task.eld_action_names if any(u.action == a for u in items)]:
        rows = [p for p in done if p.gold_action == a]
        per_action[a] = {"n": len(rows), "accuracy": share([p.action_ok for p in rows])}
    return PerceptionReport(
        file=file,
        n=n,
        da_accuracy=share([p.da_ok for p in done]),
        action_accuracy=share([p.action_ok for p in done]),
        object_accuracy=share([p.object_ok for p in done]),
        location_accuracy=share([p.location_ok for p in done]),
        intent_accuracy=share([p.intent_ok for p in done]),
        reprompt_rate=share([p.reprompt for p in done]),
        per_da=per_da,
        confusion=confusion,
        per_action=per_action,
        lines=[{**asdict(p), "intent_ok": p.intent_ok} for p in done],
    )


# ------------------------------------------------------------------------------------------
# The command
# ------------------------------------------------------------------------------------------
def as_speech(items: Sequence[AnnotatedUtterance]) -> list[AnnotatedUtterance]:
    """The lines as speech recognition writes them: each text in its speech form (lower
    case, punctuation gone; :func:`~findrl.perception.language_model.speech_form`), the
    annotations kept."""
    from findrl.perception.language_model import speech_form

    return [replace(u, text=speech_form(u.text)) for u in items]


def compose_task(overrides: Sequence[str]) -> tuple[Any, FindTask]:
    """The composed config of ``overrides`` and its task."""
    from findrl.config import compose
    from findrl.task import task_from_dict

    cfg = compose(list(overrides))
    return cfg, task_from_dict(OmegaConf.to_container(cfg.task, resolve=True), source="task")


def text_perception(cfg: Any, task: FindTask) -> Any:
    """The session's perception of typed text, built from the composed config ``cfg`` (its
    classifier trained, or loaded from the cache, on the configured corpus)."""
    from findrl.config import group
    from findrl.corpus.source import build_corpus
    from findrl.interaction.assemble import build_perception

    perception_cfg = group(cfg, "perception")
    if str(perception_cfg.speech.channel) != "text":
        raise ValueError(
            f"perception.speech.channel = {perception_cfg.speech.channel!r}: the file holds "
            "typed text; expected 'text' (perception=text)"
        )
    corpus = group(cfg, "corpus")
    return build_perception(task, build_corpus(task, corpus), corpus, perception_cfg)


def run(
    file: str | Path,
    overrides: Sequence[str],
    out: str | Path | None,
    speech_form: bool = False,
) -> PerceptionReport:
    """Build the session's perception from the composed config, read ``file``, score it, and
    write the JSON report to ``out`` (default ``FILE-STEM.perception.json``, or
    ``FILE-STEM.speech.perception.json`` with ``speech_form``). ``speech_form``: score the
    lines as a recogniser would write them (:func:`as_speech`) instead of as typed."""
    cfg, task = compose_task(overrides)
    items = read_annotations(file, task)  # before the classifier: a bad file fails at once
    if speech_form:
        items = as_speech(items)
    perception = text_perception(cfg, task)
    report = evaluate_lines(task, perception, items, file=str(file))
    report.settings = {
        "task": task.name,
        "overrides": list(overrides),
        "speech_form": speech_form,
        "perception": OmegaConf.to_container(cfg.perception, resolve=True),
        "corpus": OmegaConf.to_container(cfg.corpus, resolve=True),
    }
    form = ".speech" if speech_form else ""
    report.to_json(out or f"{Path(file).stem}{form}.perception.json")
    return report


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m findrl.evaluate_perception",
        description="Score the robot's text perception on an annotated TSV of ELD utterances.",
    )
    parser.add_argument(
        "file", help="the TSV (text, da, action, object, location[, after, pointing])"
    )
    parser.add_argument("overrides", nargs="*", help="Hydra overrides (task=..., perception...)")
    parser.add_argument("--out", help="the JSON report (default: FILE-STEM.perception.json)")
    parser.add_argument(
        "--speech-form",
        action="store_true",
        help="score each text as speech recognition writes it: lower case, punctuation gone",
    )
    args = parser.parse_intermixed_args(argv)  # --out before, between or after the overrides
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        report = run(args.file, args.overrides, args.out, speech_form=args.speech_form)
    except UnicodeDecodeError as e:  # a ValueError without the file's name
        sys.stderr.write(f"error: {args.file}: not UTF-8 text ({e.reason} at byte {e.start})\n")
        return 2
    except (AnnotationError, OSError, ValueError, HydraException, OmegaConfBaseException) as e:
        sys.stderr.write(f"error: {e}\n")
        return 2
    sys.stdout.write(report.to_text() + "\n")
    last = f"da_accuracy={report.da_accuracy:.3f} intent_accuracy={report.intent_accuracy:.3f}"
    sys.stdout.write(last + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
