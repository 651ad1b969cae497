"""How the held-out personas word their moves in a session (data, not the corpus grammar).

The personas (:mod:`findrl.participants.personas`) are people unlike the corpus' ELD, so the
words of those whose point is their wording (terse, vague, uncertain, impatient, literal,
wrong-then-corrects) are written here, apart from the corpus grammar
(:mod:`findrl.corpus.grammar`), which the robot's DA classifier was trained on. The personas
whose point is their behaviour (over-informative, changes-mind, gestures-only) speak through the
grammar except for their own moves (a change of mind, an over-informative correction).

:data:`PHRASES` maps a *style* (a phrase list) to ELD's action, then to a dialogue act, then to
templates; they are data, ``findrl/data/persona_words.yaml``, read and checked at import
(:func:`load_phrases`: a bad file is an error naming its line). A template's fields: ``{ot}``
the object said ("red cup", or the kind alone when the O_T is a kind), ``{kind}``,
``{colour}``, ``{l}`` ("drawer"), ``{the_l}``, ``{in_l}`` ("in the drawer", "on the shelf"),
``{target}`` (the object meant, where the move says another one: a wrong colour's
correction), ``{wrong}`` (the object wrongly said). The gold DA of a move is the key its
template was drawn from, so wording and DA agree.

Example::

    >>> import random
    >>> from findrl.task import load_task
    >>> words = PersonaWords(load_task("find_study"))
    >>> words.say("terse", "give_ot", "instruct", random.Random(0), ot="red_cup")
    'Red cup!'
"""

from __future__ import annotations

import random
import string
from collections.abc import Mapping
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from findrl.corpus.grammar_data import DIALOGUE_ACTS, DataFile
from findrl.task import CLOSED_KINDS, EldAction, FindTask, LocationKind

__all__ = ["PHRASES", "PHRASES_FILE", "STYLES", "PersonaWords", "load_phrases"]

_Templates = tuple[str, ...]

#: A template's placeholders and the slot each one speaks of.
_SLOT_OF = {
    "ot": "ot",
    "kind": "ot",
    "colour": "ot",
    "target": "ot",
    "wrong": "ot",
    "l": "l",
    "the_l": "l",
    "in_l": "l",
}

#: Where the phrase lists are (package data, like the corpus grammar's files).
PHRASES_FILE: Traversable = resources.files("findrl") / "data" / "persona_words.yaml"


def load_phrases(
    path: Traversable | Path | str = PHRASES_FILE,
) -> dict[str, dict[str, dict[str, _Templates]]]:
    """style -> ELD action -> DA -> templates, read from ``path`` and checked.

    Raises:
        GrammarDataError: naming file, line, key path and value, for malformed YAML, a duplicate
            key, an unknown ELD action, DA or placeholder, or an empty list.
    """
    src = Path(path) if isinstance(path, str) else path
    f = DataFile(str(src), src.read_text(encoding="utf-8"))
    actions = tuple(a.name for a in EldAction)
    out: dict[str, dict[str, dict[str, _Templates]]] = {}
    for style, _, acts in f.mapping(f.root, "", what="style"):
        out[style] = {}
        for action, _, das in f.mapping(acts, style, allowed=actions, what="ELD action"):
            out[style][action] = {}
            for da, _, node in f.mapping(
                das, f"{style}.{action}", allowed=DIALOGUE_ACTS, what="dialogue act"
            ):
                key = f"{style}.{action}.{da}"
                templates = []
                for i, n in enumerate(f.sequence(node, key)):
                    text = f.string(n, f"{key}[{i}]")
                    if not text.strip():
                        f.fail(n, f"{key}[{i}]", "expected a template, not an empty text", text)
                    f.fields(n, f"{key}[{i}]", text, tuple(_SLOT_OF))
                    templates.append(text)
                out[style][action][da] = tuple(templates)
    return out


#: style -> ELD action -> DA -> templates (``findrl/data/persona_words.yaml``).
PHRASES: Mapping[str, Mapping[str, Mapping[str, _Templates]]] = load_phrases()

#: The styles (phrase lists) there are.
STYLES = frozenset(PHRASES)


class PersonaWords:
    """Fills :data:`PHRASES` for one task: ``say(style, action, da, rng, ot=..., l=...)``."""

    def __init__(self, task: FindTask) -> None:
        self.task = task
        for style, actions in PHRASES.items():
            for action, das in actions.items():
                allowed = task.eld_action(action).das
                bad = sorted(set(das) - set(allowed))
                if bad:
                    raise ValueError(
                        f"persona phrases {style!r}: ELD action {action!r} with DAs {bad}; task "
                        f"{task.name!r} allows {list(allowed)}"
                    )

    def das(self, style: str, action: str) -> tuple[str, ...]:
        """The DAs ``style`` can word ``action`` with (empty: it cannot)."""
        return tuple(PHRASES.get(style, {}).get(action, {}))

    def da(self, style: str, action: str, rng: random.Random) -> str:
        """A DA for ``action`` in ``style``, drawn uniformly among those it has."""
        das = self.das(style, action)
        if not das:
            raise KeyError(f"persona phrases {style!r} cannot word ELD action {action!r}")
        return rng.choice(das)

    def say(
        self,
        style: str,
        action: str,
        da: str,
        rng: random.Random,
        *,
        ot: str | None = None,
        l: str | None = None,
        wrong: str | None = None,
    ) -> str:
        """A template of (style, action, da) that fits the slots given, filled in."""
        try:
            templates = PHRASES[style][action][da]
        except KeyError:
            raise KeyError(f"persona phrases: no {style!r} wording of ({action}, {da})") from None
        values = self._values(ot, l, wrong)
        fits = [t for t in templates if _fields(t) <= set(values)]
        if not fits:
            raise ValueError(
                f"persona phrases {style!r} ({action}, {da}): no template fits the slots "
                f"{sorted(values)}"
            )
        # templates that say every slot given come first: a correction should carry it
        full = [t for t in fits if _slots(t) >= _given(ot, l)]
        text = rng.choice(full or fits).format_map(values)
        return text[:1].upper() + text[1:]

    def _values(self, ot: str | None, l: str | None, wrong: str | None) -> dict[str, str]:
        v: dict[str, str] = {}
        if ot is not None:
            kind = self.task.kind_of(ot)
            v["kind"] = kind.replace("_", " ")
            if self.task.has("object", ot):
                obj = self.task.object(ot)
                v["colour"] = obj.colour
                v["ot"] = f"{obj.colour} {v['kind']}"
                v["target"] = v["ot"]
            else:
                v["ot"] = v["kind"]
        if wrong is not None:
            v["wrong"] = self._values(wrong, None, None)["ot"]
        if l is not None:
            word = l.replace("_", " ")
            prep = "in" if self.task.location(l).kind in _CONTAINERS else "on"
            v.update(l=word, the_l=f"the {word}", in_l=f"{prep} the {word}")
        return v


#: Locations whose things are *in* them (the others are surfaces: *on*).
_CONTAINERS = CLOSED_KINDS | {LocationKind.basket}


def _fields(template: str) -> set[str]:
    return {f for _, f, _, _ in string.Formatter().parse(template) if f}


def _slots(template: str) -> set[str]:
    return {_SLOT_OF[f] for f in _fields(template)}


def _given(ot: str | None, l: str | None) -> set[str]:
    return {s for s, v in (("ot", ot), ("l", l)) if v is not None}
