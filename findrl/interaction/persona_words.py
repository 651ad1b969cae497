"""How the held-out personas word their moves in a session (data, not the corpus grammar).

The personas (:mod:`findrl.participants.personas`) are people unlike the corpus' ELD, so the
words of those whose point is their wording (terse, vague, uncertain, impatient, literal,
wrong-then-corrects) are written here, apart from the corpus grammar
(:mod:`findrl.corpus.grammar`), which the robot's DA classifier was trained on. The personas
whose point is their behaviour (over-informative, changes-mind, gestures-only) speak through the
grammar except for their own moves (a change of mind, an over-informative correction).

:data:`PHRASES` maps a *style* (a phrase list) to ELD's action, then to a dialogue act, then to
templates. A template's fields: ``{ot}`` the object said ("red cup", or the kind alone when the
O_T is a kind), ``{kind}``, ``{colour}``, ``{l}`` ("drawer"), ``{the_l}``, ``{in_l}`` ("in the
drawer", "on the shelf"), ``{target}`` (the object meant, where the move says another one: a
wrong colour's correction). The gold DA of a move is the key its template was drawn from, so
wording and DA agree.

Example::

    >>> import random
    >>> from findrl.task import load_task
    >>> words = PersonaWords(load_task("find_study"))
    >>> words.say("terse", "give_ot", "instruct", random.Random(0), ot="red_cup")
    'Red cup.'
"""

from __future__ import annotations

import random
import string
from collections.abc import Mapping

from findrl.task import CLOSED_KINDS, FindTask, LocationKind

__all__ = ["PHRASES", "STYLES", "PersonaWords"]

_Templates = tuple[str, ...]

#: style -> ELD action -> DA -> templates.
PHRASES: Mapping[str, Mapping[str, Mapping[str, _Templates]]] = {
    # Everyday wording of the rational ELD, for the personas that do not use the grammar.
    "plain": {
        "give_ot": {
            "instruct": (
                "I'm after the {ot}.",
                "the {ot}, please.",
                "I'd like the {ot}.",
                "I want my {ot}, please.",
                "it's the {ot} I need.",
                "fetch the {ot} for me, please.",
                "I'm trying to find the {ot}.",
            ),
            "query_yn": (
                "can you find the {ot} for me?",
                "would you get me the {ot}?",
                "could you look for my {ot}?",
            ),
            "explain": (
                "I need the {ot} for my tea.",
                "I've mislaid the {ot}.",
            ),
        },
        "give_l": {
            "instruct": (
                "try {the_l}.",
                "have a look {in_l}.",
                "look {in_l}, please.",
                "I'd look {in_l}.",
                "it'll be {in_l}.",
            ),
            "query_yn": ("is it {in_l}?", "how about {the_l}?", "did you check {the_l}?"),
            "explain": ("I often leave things {in_l}.", "things like that go {in_l}."),
        },
        "give_ot_l": {
            "instruct": (
                "the {ot}, look {in_l}.",
                "I want the {ot}, try {the_l}.",
                "the {ot} should be {in_l}.",
            ),
            "query_yn": ("is the {ot} {in_l}?", "could you check {the_l} for the {ot}?"),
        },
        "affirm": {
            "reply_y": ("yes, please.", "yes, that's right.", "yes.", "yeah, that's it."),
            "state_y": ("that's the one I want.", "that's it, thank you.", "that's mine."),
        },
        "negate": {
            "reply_n": (
                "no.",
                "no, that's not right.",
                "no, sorry.",
                "no, I want the {ot}.",
                "no, the {ot}.",
                "no, try {the_l}.",
                "no, look {in_l}.",
            ),
            "state_n": ("that's not the one.", "that's not what I want.", "not that one."),
        },
        "acknowledge": {
            "acknowledge": ("okay.", "alright.", "fine.", "okay, thank you.", "sure, go ahead."),
        },
        "none": {"reply_w": ("I don't know.", "no idea.")},
    },
    # One or two words an utterance.
    "terse": {
        "give_ot": {"instruct": ("{ot}.", "{ot}!", "{colour} {kind}."), "query_yn": ("{ot}?",)},
        "give_l": {"instruct": ("{l}.", "the {l}.", "{l}!"), "query_yn": ("{l}?",)},
        "affirm": {"reply_y": ("yes.", "yep.", "yeah.", "right."), "state_y": ("that's it.",)},
        "negate": {
            "reply_n": ("no.", "nope.", "no, {colour}.", "no, {l}.", "{l}."),
            "state_n": ("not that.", "wrong one."),
        },
        "acknowledge": {"acknowledge": ("okay.", "ok.", "mm.", "sure.", "fine.")},
        "none": {"reply_w": ("dunno.", "no idea.", "not sure.")},
    },
    # The kind without its colour.
    "vague_ot": {
        "give_ot": {
            "instruct": (
                "a {kind}.",
                "I want a {kind}.",
                "the {kind}, you know.",
                "my {kind}, please.",
                "I need a {kind}, the one I always use.",
                "get me that {kind}.",
            ),
            "query_yn": ("can you find a {kind} for me?", "have you got a {kind}?"),
        },
    },
    # The object said in full after a vague mention, when asked.
    "vague_specific": {
        "give_ot": {
            "instruct": ("oh, the {colour} {kind}.", "the {colour} {kind}, sorry.", "the {ot}.")
        },
        "negate": {"reply_n": ("no, the {colour} {kind}.", "not that, the {ot}.")},
    },
    # A place by pointing and a deictic word, never its name.
    "vague_l": {
        "give_l": {
            "instruct": (
                "over there.",
                "there.",
                "it's over there.",
                "somewhere over there.",
                "that one.",
                "there, that one.",
                "look there.",
            ),
            "query_yn": ("over there?", "that one?"),
        },
        "negate": {"reply_n": ("no, over there.", "no, that one.", "not there, there.")},
    },
    # Hedged, unsure answers.
    "unsure": {
        "none": {
            "reply_w": (
                "I don't know.",
                "not sure.",
                "hmm, I really couldn't say.",
                "I've forgotten, sorry.",
                "no idea, I'm afraid.",
                "I'm not sure, to be honest.",
                "hmm, I can't tell.",
            )
        },
        "give_l": {
            "reply_w": (
                "{in_l}, I think, but I'm not sure.",
                "perhaps {the_l}? I don't really know.",
                "{the_l}, maybe.",
            ),
            "query_yn": ("maybe {in_l}?", "could be {in_l}?", "{the_l}, perhaps?"),
        },
    },
    # Repeating the request, annoyed.
    "impatient": {
        "give_ot": {
            "instruct": (
                "I said the {ot}!",
                "the {ot}, I told you already.",
                "come on, the {ot}!",
                "how many times, the {ot}!",
                "the {ot}! Please hurry up.",
            ),
        },
        "give_l": {
            "instruct": ("I told you, {in_l}!", "{in_l}! Go on.", "just look {in_l}, will you?")
        },
        "give_ot_l": {
            "instruct": (
                "the {ot}! {in_l}!",
                "look, the {ot}, {in_l}. Hurry up.",
                "I told you: the {ot}, {in_l}.",
            ),
        },
    },
    # Confusion at a "yes" / "no" that answers nothing (negate: clarify, no slots).
    "confused_no": {
        "negate": {
            "clarify": (
                "what do you mean, no?",
                "no what? I haven't asked you anything.",
                "no? what's that supposed to mean?",
                "sorry, no to what?",
            )
        },
        "give_ot": {
            "query_yn": ("what do you mean, no? Can you find the {ot}?",),
            "explain": ("no? I asked you for the {ot}.", "why no? I only want the {ot}."),
        },
    },
    "confused_yes": {
        "negate": {
            "clarify": (
                "yes what?",
                "what do you mean, yes?",
                "yes? I didn't ask you anything.",
                "sorry, yes to what?",
            )
        },
        "give_ot": {
            "query_yn": ("yes what? Will you find the {ot}?",),
            "explain": ("yes? I asked you for the {ot}.",),
        },
    },
    # The literal person repeating its request as it was.
    "repeat": {
        "give_ot": {"instruct": ("I said the {ot}.", "the {ot}, like I said.")},
        "give_l": {"instruct": ("I said {in_l}.", "{in_l}, like I said.")},
        "give_ot_l": {"instruct": ("I said the {ot}, {in_l}.",)},
    },
    # Coming up to the robot without saying what for.
    "greeting": {"acknowledge": {"acknowledge": ("hello.", "hi.", "hello there.", "hi, hello.")}},
    # A verification of something not said yet.
    "not_told": {
        "give_ot": {
            "explain": (
                "I haven't told you yet. I want the {ot}.",
                "how would you know? I haven't said. It's the {ot}.",
                "wait, I haven't told you what yet. The {ot}.",
            )
        },
        "give_l": {
            "explain": (
                "I haven't told you where yet. Try {the_l}.",
                "I haven't said where. Look {in_l}.",
            )
        },
    },
    # A correction of its own wrong colour.
    "self_correct": {
        "negate": {
            "clarify": (
                "no wait, the {colour} one.",
                "sorry, I mean the {ot}.",
                "hang on, I meant the {ot}.",
                "wait, I got that wrong: it's the {ot}.",
                "oh no, not the {wrong}, the {ot}.",
                "oh, that's my mistake, I meant the {ot}.",
            )
        },
    },
    # A change of mind.
    "change": {
        "give_ot": {
            "instruct": (
                "actually, I'd rather have the {ot}.",
                "oh, wait, I've changed my mind: the {ot} instead.",
                "on second thought, I want the {ot}.",
            ),
            "query_yn": ("forget that one, can you get me the {ot}?",),
        },
    },
    # Everything at once, in a correction.
    "over_informative": {
        "negate": {
            "reply_n": (
                "no, I want the {ot}, it's {in_l}.",
                "no, the {ot}, and it should be {in_l}.",
                "no, it's the {ot} I want, try {the_l}.",
            )
        },
    },
}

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


def _fields(template: str) -> set[str]:
    return {f for _, f, _, _ in string.Formatter().parse(template) if f}


def _slots(template: str) -> set[str]:
    return {_SLOT_OF[f] for f in _fields(template)}


def _given(ot: str | None, l: str | None) -> set[str]:
    return {s for s, v in (("ot", ot), ("l", l)) if v is not None}
