"""Extra training phrases of the DA classifier: ELD's wordings beyond the corpus grammar.

The synthetic corpus (:mod:`findrl.corpus`) is what the user simulator and the RL figures are
trained on; its grammar says each (action, DA) pair in a few frames. A person says more ("mm
okay", "not a clue", "you with me?", "i reckon it's in the closet"). These phrases are for the
DA classifier **only** (:attr:`~findrl.perception.da_classifier.DaClassifierConfig.phrases`):
they never reach the corpus, so the simulator and the RL figures do not change.

The file (``findrl/data/da_phrases.yaml`` is the shipped one, ``phrases: builtin``) is a
mapping with one key, ``groups``: a list of groups, each with

==========  =====================================================================================
action      ELD's action (a name of the task's ``eld_actions``)
da          the dialogue act, one the task allows for that action; with action ``none`` also a
            DA of the task's scheme that **no** ELD action allows (find_study: ``query_w``, a
            wh-question to the robot), so that the classifier knows every DA of the scheme;
            perception gives such a move the action ``none`` (it changes no slot)
after       HEL's previous actions the phrases are said after (names of the task's
            ``hel_actions``; ``none``: at the trial's start, or with no context)
texts       the phrases; placeholders ``{ot}`` (an object: colour and kind word, "red mug"),
            ``{kind}`` (a kind word), ``{colour}`` and ``{l}`` (a location word)
==========  =====================================================================================

Every phrase is said after every ``after`` action; a phrase with placeholders is filled
``fills`` times (seeded: :func:`expand_phrases`). A malformed file is a
:class:`~findrl.corpus.grammar_data.GrammarDataError` naming the file, line, key and value.
The phrases were written by hand apart from the hand-written test set
(``findrl/data/eld_utterances_independent.tsv``) and the dev set: a test checks that none of
their lines occurs among the expanded phrases.

Example::

    >>> from findrl.task import load_task
    >>> task = load_task("find_study")
    >>> groups = load_phrases("builtin", task)
    >>> any(g.da == "acknowledge" for g in groups)
    True
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from findrl.corpus.grammar_data import DataFile, GrammarDataError
from findrl.task import FindTask
from findrl.utils.cache import file_digest

__all__ = [
    "BUILTIN",
    "PLACEHOLDERS",
    "PhraseGroup",
    "expand_phrases",
    "load_phrases",
    "phrase_file",
    "phrases_digest",
    "unused_eld_das",
]

#: ``phrases: builtin`` names the shipped file.
BUILTIN = "builtin"
PLACEHOLDERS = ("ot", "kind", "colour", "l")
_KEYS = ("action", "da", "after", "texts")


@dataclass(frozen=True)
class PhraseGroup:
    action: str
    da: str
    after: tuple[str, ...]
    texts: tuple[str, ...]


def phrase_file(name: str) -> Path:
    """The file ``phrases`` names: the shipped one for ``builtin``, else a path.

    Raises:
        FileNotFoundError: no such file.
    """
    if name == BUILTIN:
        path = Path(str(resources.files("findrl") / "data" / "da_phrases.yaml"))
    else:
        path = Path(name).expanduser()
    if not path.is_file():
        raise FileNotFoundError(
            f"perception.da.phrases = {name!r}: no such file; expected {BUILTIN!r}, a YAML file "
            "of DA phrases, or null"
        )
    return path


def phrases_digest(name: str | None) -> str | None:
    """A hash of the phrase file's bytes (``None`` for no file): part of a cached classifier's
    key, so an edited file trains a new one."""
    if name is None:
        return None
    return file_digest([phrase_file(name)])


def load_phrases(name: str, task: FindTask) -> list[PhraseGroup]:
    """The checked groups of the phrase file ``name`` for ``task``.

    Raises:
        GrammarDataError: a malformed file (file, line, key, value and what is allowed).
        FileNotFoundError: no such file.
    """
    path = phrase_file(name)
    f = DataFile(str(path), path.read_text(encoding="utf-8"))
    (top,) = [v for k, _, v in f.mapping(f.root, "", allowed=("groups",))] or [None]
    if top is None:
        f.fail(f.root, "groups", "expected a list of groups", None)
    hel = tuple(task.hel_action_names)
    out = []
    for gi, node in enumerate(f.sequence(top, "groups")):
        key = f"groups[{gi}]"
        items = {k: v for k, _, v in f.mapping(node, key, allowed=_KEYS)}
        for k in _KEYS:
            if k not in items:
                f.fail(node, f"{key}.{k}", f"missing; a group has {', '.join(_KEYS)}", None)
        action = f.choice(items["action"], f"{key}.action", task.eld_action_names, "ELD action")
        das = tuple(task.eld_action(action).das)
        if action == "none":
            das += unused_eld_das(task)
        da = f.choice(items["da"], f"{key}.da", das, f"DA of ELD {action}")
        after = tuple(f.strings(items["after"], f"{key}.after"))
        for i, a in enumerate(after):
            if a not in hel:
                f.fail(
                    f.sequence(items["after"], f"{key}.after")[i],
                    f"{key}.after[{i}]",
                    f"not a HEL action of task '{task.name}'; allowed: {', '.join(hel)}",
                )
        text_nodes = f.sequence(items["texts"], f"{key}.texts")
        texts = []
        for i, tn in enumerate(text_nodes):
            text = f.string(tn, f"{key}.texts[{i}]")
            if not text.strip():
                f.fail(tn, f"{key}.texts[{i}]", "empty; expected a phrase")
            f.fields(tn, f"{key}.texts[{i}]", text, PLACEHOLDERS)
            texts.append(text)
        out.append(PhraseGroup(action, da, after, tuple(texts)))
    return out


def unused_eld_das(task: FindTask) -> tuple[str, ...]:
    """The DAs of the task's scheme that no ELD action allows (find_study: ``query_w``), in
    tag order, ``none`` never among them: the classifier learns them from the phrases alone,
    and perception perceives them as the action ``none``."""
    used = {d for a in task.eld_actions for d in a.das}
    return tuple(d for d in task.dialogue_acts if d not in used and d != "none")


def _fillers(task: FindTask) -> dict[str, list[str]]:
    kinds = {k.name: [k.name, *(s for s in k.synonyms if " " not in s)] for k in task.object_kinds}
    objects = [f"{o.colour} {w}" for o in task.objects for w in kinds[o.kind]]
    locations = [w for x in task.locations for w in (x.name.replace("_", " "), *x.synonyms)]
    return {
        "ot": objects,
        "kind": [w for ws in kinds.values() for w in ws],
        "colour": list(task.colours),
        "l": locations,
    }


def expand_phrases(
    groups: Sequence[PhraseGroup], task: FindTask, fills: int, seed: int
) -> list[tuple[str, str, str]]:
    """(text, DA, HEL's previous action) for every phrase after every ``after`` action; a
    phrase with placeholders is filled ``fills`` times (distinct where it can be), drawn with
    ``seed``."""
    if fills < 1:
        raise ValueError(f"perception.da.phrase_fills = {fills!r}: expected an integer >= 1")
    rng = random.Random(f"da-phrases-{seed}")
    values = _fillers(task)
    out = []
    for g in groups:
        for text in g.texts:
            slots = [s for s in PLACEHOLDERS if "{" + s + "}" in text]
            for after in g.after:
                if not slots:
                    out.append((text, g.da, after))
                    continue
                seen: set[str] = set()
                for _ in range(fills * 3):
                    filled = text.format(**{s: rng.choice(values[s]) for s in slots})
                    if filled not in seen:
                        seen.add(filled)
                        out.append((filled, g.da, after))
                    if len(seen) == fills:
                        break
    return out


__all__ += ["GrammarDataError"]
