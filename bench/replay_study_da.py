"""Replay a user study's inputs through text perception: the dialogue acts of a study run
compared without running its dialogues again.

Each study run folder (``python -m findrl.user_study ... hydra.run.dir=DIR``) holds one
``participants/pXX/gold.json`` per participant: every input with its gold DAs, action, O_T and
L, HEL's previous action (``after``) and what the robot heard (``heard``: the recognised words,
with the "?" that question intonation added, and the perceived DA). This script writes each
run's spoken inputs as an annotated TSV of ``python -m findrl.evaluate_perception`` (``text``:
the words as recognised, ``da``: the gold DAs joined by ``|``, ``action``/``object``/
``location``: the gold, ``after``: HEL's previous action, ``pointing``: where the participant
pointed while speaking) and scores it with the text
perception that perception=wav uses (the DA classifier trained with
``perception.da.speech_form=true``, from the cache ``FINDRL_CACHE``, and the rules of
:mod:`findrl.interaction.perceive`), so a change of the classifier or the rules is measured on
the study's own words in seconds.

What the replay leaves out: the inputs not taken in (asked again) or with no recognised words
(a gesture alone: perception gives it no DA from words); the trial's state beyond HEL's
previous action (the kind of the object HEL showed); the camera noise of a gesture is drawn
again. So the replay's DA can differ from the study's; the table gives how often (``agree``:
the replayed DA is the one the study perceived, under the code the study ran).

Per run it prints: the inputs taken in, the study's wrong DAs among them (a perceived DA none
of the input's gold DAs), the spoken lines replayed, their wrong DAs in the study and in the
replay, the agreement, and the study's wrong-DA rate with the replayed lines' DAs in place of
the recorded ones (``wrong_da_replayed``: the inputs not replayed keep the study's verdict).
``--show-wrong`` lists the replay's wrong lines.

    PYTHONPATH=. python bench/replay_study_da.py out/dqn_wav_1000 out/dqn_wav_2000 \\
        [--out DIR] [--no-eval] [--show-wrong] [--override KEY=VALUE ...]

The TSVs (``DIR/RUN.tsv``, default folder ``replay/``) can also be scored alone:
``python -m findrl.evaluate_perception DIR/RUN.tsv perception.da.speech_form=true``.
"""

from __future__ import annotations

import argparse
import json
import logging
from dataclasses import dataclass
from pathlib import Path

from findrl.cli.evaluate_perception import (
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    compose_task,
    evaluate_lines,
    read_annotations,
    text_perception,
)
from findrl.utils.atomic import atomic_write_text

HEADER = (*REQUIRED_COLUMNS, *OPTIONAL_COLUMNS)
#: perception=wav trains its classifier on each sentence as recognition writes it too.
WAV_OVERRIDES = ("perception.da.speech_form=true",)


@dataclass
class StudyInput:
    """One input taken in by a study run, as its gold record has it."""

    participant: str
    text: str
    gold_das: tuple[str, ...]
    action: str
    ot: str | None
    l: str | None
    after: str | None
    #: The location the participant pointed at with the words (``<point LOCATION>``), or None.
    pointing: str | None
    study_da: str


def read_run(run: Path) -> list[StudyInput]:
    """The inputs of a study run that the robot took in (accepted, something heard).

    Raises:
        FileNotFoundError: the folder has no ``participants/*/gold.json``.
        ValueError: a record lacks a field the replay needs (naming the file and the field).
    """
    files = sorted(run.glob("participants/*/gold.json"))
    if not files:
        raise FileNotFoundError(f"{run}: no participants/*/gold.json (a user study run folder?)")
    out = []
    for f in files:
        record = json.loads(f.read_text(encoding="utf-8"))
        for i, g in enumerate(record.get("inputs", [])):
            missing = [k for k in ("accepted", "heard", "das", "action", "ot", "l") if k not in g]
            if missing:
                raise ValueError(f"{f}: inputs[{i}] has no field {missing[0]!r}")
            if not g["accepted"] or g["heard"] is None:
                continue
            out.append(
                StudyInput(
                    participant=str(record.get("participant", f.parent.name)),
                    text=" ".join(str(g["heard"].get("text") or "").split()),
                    gold_das=tuple(g["das"]),
                    action=g["action"],
                    ot=g["ot"],
                    l=g["l"],
                    after=g.get("after"),
                    pointing=g.get("pointing"),
                    study_da=str(g["heard"]["da"]),
                )
            )
    return out


def _field(value: str | None) -> str:
    return "" if value is None else value.replace("_", " ")


def spoken(inputs: list[StudyInput]) -> list[StudyInput]:
    """The inputs with recognised words (a gesture alone has none; a TSV line cannot start
    with "#", a comment)."""
    return [u for u in inputs if u.text and not u.text.startswith("#")]


def write_tsv(inputs: list[StudyInput], path: Path) -> int:
    """The spoken inputs (those with recognised words) as an annotated TSV; the line count."""
    rows = ["\t".join(HEADER)]
    for u in spoken(inputs):
        rows.append(
            "\t".join(
                [
                    u.text,
                    "|".join(u.gold_das),
                    u.action,
                    _field(u.ot),
                    _field(u.l),
                    u.after or "",
                    u.pointing or "",
                ]
            )
        )
    atomic_write_text(path, "\n".join(rows) + "\n")
    return len(rows) - 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="user study run folders")
    parser.add_argument("--out", type=Path, default=Path("replay"), help="folder of the TSVs")
    parser.add_argument("--no-eval", action="store_true", help="only write the TSVs")
    parser.add_argument("--show-wrong", action="store_true", help="list the replay's wrong DAs")
    parser.add_argument(
        "--override",
        action="append",
        default=[],
        help="a Hydra override of the perception (after perception.da.speech_form=true)",
    )
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    args.out.mkdir(parents=True, exist_ok=True)
    runs = []
    for run in args.runs:
        inputs = read_run(run)
        tsv = args.out / f"{run.name}.tsv"
        n = write_tsv(inputs, tsv)
        print(f"{tsv}: {n} spoken inputs of {len(inputs)} taken in")
        runs.append((run, inputs, tsv))
    if args.no_eval:
        return
    cfg, task = compose_task([*WAV_OVERRIDES, *args.override])
    perception = text_perception(cfg, task)
    print(f"overrides: {' '.join([*WAV_OVERRIDES, *args.override])}")
    head = (
        f"| {'run':<16} | taken in | wrong DA (study) | replayed | wrong (study) | "
        "wrong (replay) |  agree | wrong_da_replayed |"
    )
    print(head)
    print("|" + "|".join("-" * (len(c) + 0) for c in head.split("|")[1:-1]) + "|")
    totals = [0, 0, 0, 0, 0, 0, 0]
    wrong_lines = []
    for run, inputs, tsv in runs:
        said = spoken(inputs)
        if not said:  # nothing to replay (read_annotations would find no lines)
            print(f"| {run.name:<16} | {len(inputs):>8} | no spoken inputs: skipped")
            continue
        report = evaluate_lines(task, perception, read_annotations(tsv, task), file=str(tsv))
        study_wrong = sum(u.study_da not in u.gold_das for u in inputs)
        spoken_wrong = sum(u.study_da not in u.gold_das for u in said)
        replay_wrong = sum(not p["da_ok"] for p in report.lines)
        agree = sum(p["da"] == u.study_da for p, u in zip(report.lines, said, strict=True))
        replayed_rate = (study_wrong - spoken_wrong + replay_wrong) / len(inputs)
        print(
            f"| {run.name:<16} | {len(inputs):>8} | {study_wrong:>4} "
            f"{study_wrong / len(inputs):>7.2%}    | {len(said):>8} | {spoken_wrong:>13} | "
            f"{replay_wrong:>14} | "
            f"{agree / len(said):>6.1%} | {replayed_rate:>17.2%} |"
        )
        for i, v in enumerate(
            (len(inputs), study_wrong, len(said), spoken_wrong, replay_wrong, agree)
        ):
            totals[i] += v
        totals[6] += study_wrong - spoken_wrong + replay_wrong
        for p, u in zip(report.lines, said, strict=True):
            if not p["da_ok"]:
                wrong_lines.append((run.name, u, p))
    n, sw, ns, spw, rw, ag, rr = totals
    if ns == 0:
        return
    print(
        f"| {'all':<16} | {n:>8} | {sw:>4} {sw / n:>7.2%}    | {ns:>8} | {spw:>13} | {rw:>14} | "
        f"{ag / ns:>6.1%} | {rr / n:>17.2%} |"
    )
    if args.show_wrong:
        print("\nthe replay's wrong DAs: run, participant, after, words -> perceived (gold; study)")
        for name, u, p in wrong_lines:
            print(
                f"{name} {u.participant} {u.after or '-'}: {u.text!r} -> {p['da']}/{p['action']} "
                f"(gold {'|'.join(u.gold_das)}/{u.action}; study {u.study_da})"
            )


if __name__ == "__main__":
    main()
