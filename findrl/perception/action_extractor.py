"""The action extractor: the objects and locations in what ELD said and pointed at, and ELD's
action by the paper's rules (§5.1).

The paper: "if it detects one of the objects in the utterance, that's labeled as Give O_T; if
it detects one of the locations in the utterance and/or in the pointing gesture, Give L; if one
of the objects and one of the locations (utterance and/or pointing), Give O_T, L."

**Words.** The text is tokenised (:func:`~findrl.perception.phonetic.tokenize`: case,
punctuation, a false start's broken-off word and a possessive "'s" go). From left to right the
longest run of words that names a task word is taken: as spoken ("bottom drawer", "cupboard",
"mugs"), then as a task word split in two ("cup board"), then as a multi-word task phrase whose
words sound like its words ("bottom drawl"), then one word that sounds like a task word
("read" -> "red", "cub" -> "cup", "drawl" -> "drawer"), which the phonetic lexicon decides
(it never maps ordinary words: "pick it up" has no cup). Words read through the lexicon are
listed in :attr:`Extraction.corrections`.

**Objects.** A colour followed by a kind, with at most one word between ("red cup", "red coffee
mug", "red little cup"), is one mention: the task's object of that colour and kind
(``red_cup``), or, when the task has no such object ("white cup" in find_study), the kind alone
with the colour kept. A bare kind ("my cup") is the kind (``cup``), as in the corpus' ``ot``.
A colour without a kind ("the green one", ELD's ellipsis, or "the green") is a colour-only
mention, resolved to an object by, in order: the last kind said earlier in the same utterance
("the cup, the green one"); the ``kind_hint`` the caller passes (the kind said earlier in the
dialogue, which the caller tracks); the only object of that colour, if there is one (find_study's
"white" is the white ball); else it stays unresolved (``object`` and ``kind`` ``None``). A
colour-only mention counts as an object mention for the action: ELD is giving O_T.

**Locations.** Every location named in the text, and the pointing target, if any. Deictic words
("there", "that one") name nothing by themselves: without a pointing gesture they give no
location (:attr:`Extraction.deictic` says they were there). When text and pointing disagree,
:attr:`Extraction.l` is the named one (speech names; pointing is the noisier channel, wrong for
13.64% of the user study's gestures).

**Action.** ``give_ot_l`` with an object and a location, ``give_ot`` with an object only,
``give_l`` with a location only (pointing alone included), else ``none``. Acknowledge, affirm
and negate are dialogue acts: the DA classifier, not the extractor, tells them.

Example::

    >>> from findrl.task import load_task
    >>> from findrl.perception.phonetic import PhoneticLexicon
    >>> task = load_task("find_study")
    >>> ex = ActionExtractor(task, PhoneticLexicon.from_task(task))
    >>> e = ex.extract("I need the read mug, it's in the draw.")
    >>> e.action.name, e.ot, e.l, [(c.heard, c.task_word) for c in e.corrections]
    ('give_ot_l', 'red_cup', 'drawer', [('read', 'red'), ('draw', 'drawer')])
    >>> ex.extract("over there", pointing="shelf").action.name
    'give_l'
"""

from __future__ import annotations

import enum
import logging
from dataclasses import dataclass

from findrl.perception.phonetic import PhoneticLexicon, TaskTerm, task_terms, tokenize
from findrl.task.spec import EldAction, FindTask

__all__ = [
    "ActionExtractor",
    "Correction",
    "Extraction",
    "LocationMention",
    "ObjectMention",
    "Source",
]

logger = logging.getLogger(__name__)

#: Words that may stand between a colour and its kind ("the red little cup").
_MAX_GAP = 1
#: The pro-form of ELD's ellipsis ("the green one").
_ONE = frozenset({"one", "ones"})
#: "there" is existential, not deictic, before these ("is there a cup", "there should be").
_EXISTENTIAL_AFTER = frozenset(
    {"is", "are", "was", "were", "should", "must", "might", "could", "will", "would", "may"}
)
_EXISTENTIAL_BEFORE = frozenset({"is", "are", "was", "were"})


class Source(enum.StrEnum):
    """Where a location mention came from."""

    text = "text"
    pointing = "pointing"


@dataclass(frozen=True)
class Correction:
    """Recognised words read as a task word through the phonetic lexicon."""

    heard: str
    task_word: str


@dataclass(frozen=True)
class ObjectMention:
    """One mention of the target's description.

    ``object`` is a task object name when colour and kind pick one out; ``kind`` the kind
    (said, or resolved for a colour-only mention); ``colour`` the colour said, if any.
    """

    object: str | None
    kind: str | None
    colour: str | None
    #: The recognised words of the mention ("read", "mug"; "green", "one").
    words: tuple[str, ...]
    #: A colour said without a kind (ELD's ellipsis "the green one").
    colour_only: bool = False
    #: Some word of it was read through the phonetic lexicon.
    corrected: bool = False

    @property
    def value(self) -> str | None:
        """The corpus' ``ot`` value: the object name, else the kind name, else ``None``."""
        return self.object or self.kind


@dataclass(frozen=True)
class LocationMention:
    location: str
    source: Source
    #: The recognised words (empty for pointing).
    words: tuple[str, ...] = ()
    corrected: bool = False


@dataclass(frozen=True)
class Extraction:
    """What one ELD move gives: its mentions, the corrections and the paper's action."""

    text: str
    tokens: tuple[str, ...]
    objects: tuple[ObjectMention, ...]
    locations: tuple[LocationMention, ...]
    corrections: tuple[Correction, ...]
    #: The text has a deictic expression ("over there", "that one", "here").
    deictic: bool
    action: EldAction

    @property
    def ot(self) -> str | None:
        """The O_T value given: the last mention that names an object or kind (a correction
        comes last: "not the red one, the green cup"), else ``None``."""
        for m in reversed(self.objects):
            if m.value is not None:
                return m.value
        return None

    @property
    def l(self) -> str | None:  # noqa: E743 (``l`` is the paper's and the corpus' name)
        """The location given: the last one named in the text, else the pointing target."""
        text = [m.location for m in self.locations if m.source is Source.text]
        if text:
            return text[-1]
        pointed = [m.location for m in self.locations if m.source is Source.pointing]
        return pointed[0] if pointed else None

    @property
    def pointing(self) -> str | None:
        return next((m.location for m in self.locations if m.source is Source.pointing), None)


@dataclass(frozen=True)
class _Hit:
    term: TaskTerm
    start: int
    end: int  # exclusive
    words: tuple[str, ...]
    corrected: bool


class ActionExtractor:
    """Objects, locations and ELD's action from an utterance and an optional pointing target.

    Args:
        task: the task whose words are looked for.
        lexicon: the phonetic lexicon built for ``task``
            (:meth:`PhoneticLexicon.from_task`); ``None`` matches words only as spoken.

    Raises:
        ValueError: the lexicon was built for other task words.
    """

    def __init__(self, task: FindTask, lexicon: PhoneticLexicon | None) -> None:
        self.task = task
        self.lexicon = lexicon
        self._terms = task_terms(task)
        if lexicon is not None and set(lexicon.terms) != set(self._terms):
            missing = sorted(set(self._terms) - set(lexicon.terms))
            extra = sorted(set(lexicon.terms) - set(self._terms))
            raise ValueError(
                f"lexicon: built for other task words than task '{task.name}' "
                f"(missing {missing}, extra {extra}); build it with "
                "PhoneticLexicon.from_task(task)"
            )
        self._max_words = max(len(t.split()) for t in self._terms)
        self._objects = {(o.colour, o.kind): o.name for o in task.objects}
        self._by_colour: dict[str, list[str]] = {}
        for o in task.objects:
            self._by_colour.setdefault(o.colour, []).append(o.name)
        self._kind_names = {k.name for k in task.object_kinds}

    def extract(
        self, text: str, pointing: str | None = None, *, kind_hint: str | None = None
    ) -> Extraction:
        """The mentions in ``text`` and ``pointing`` and the paper's ELD action.

        Args:
            text: the recognised utterance ("" for a silent move).
            pointing: the location the pointing recogniser found, if any.
            kind_hint: the object kind said earlier in the dialogue (resolves "the green one").

        Raises:
            ValueError: ``pointing`` is not a location of the task, or ``kind_hint`` not a kind
                (the message lists the allowed names).
        """
        if pointing is not None and not self.task.has("location", pointing):
            raise ValueError(
                f"pointing = {pointing!r}: not a location of task '{self.task.name}'; "
                f"allowed: {', '.join(self.task.location_names)} or None"
            )
        if kind_hint is not None and kind_hint not in self._kind_names:
            raise ValueError(
                f"kind_hint = {kind_hint!r}: not an object kind of task '{self.task.name}'; "
                f"allowed: {', '.join(sorted(self._kind_names))} or None"
            )
        tokens = tuple(tokenize(text))
        hits = self._spot(tokens)
        objects = self._objects_of(hits, tokens, kind_hint)
        locations = [
            LocationMention(h.term.value, Source.text, h.words, h.corrected)
            for h in hits
            if h.term.concept == "location"
        ]
        if pointing is not None:
            locations.append(LocationMention(pointing, Source.pointing))
        corrections = tuple(Correction(" ".join(h.words), h.term.word) for h in hits if h.corrected)
        if objects and locations:
            action = EldAction.give_ot_l
        elif objects:
            action = EldAction.give_ot
        elif locations:
            action = EldAction.give_l
        else:
            action = EldAction.none
        return Extraction(
            text=text,
            tokens=tokens,
            objects=tuple(objects),
            locations=tuple(locations),
            corrections=corrections,
            deictic=_deictic(tokens),
            action=action,
        )

    # -- spotting ---------------------------------------------------------------------------
    def _spot(self, tokens: tuple[str, ...]) -> list[_Hit]:
        hits: list[_Hit] = []
        i = 0
        while i < len(tokens):
            hit = self._match_at(tokens, i)
            if hit is None:
                i += 1
                continue
            hits.append(hit)
            i = hit.end
        return hits

    def _match_at(self, tokens: tuple[str, ...], i: int) -> _Hit | None:
        lex = self.lexicon
        for n in range(min(self._max_words, len(tokens) - i), 0, -1):
            window = tokens[i : i + n]
            phrase = " ".join(window)
            if phrase in self._terms:
                return _Hit(self._terms[phrase], i, i + n, window, False)
            if n == 2 and "".join(window) in self._terms:  # a word split in two: "cup board"
                return _Hit(self._terms["".join(window)], i, i + n, window, True)
            if n == 1 or lex is None:
                continue
            found = lex.lookup_phrase(window)
            if found is not None:
                return _Hit(self._terms[found], i, i + n, window, True)
        if lex is not None:
            found = lex.lookup(tokens[i])
            if found is not None:
                return _Hit(self._terms[found], i, i + 1, (tokens[i],), True)
        return None

    # -- objects ----------------------------------------------------------------------------
    def _objects_of(
        self, hits: list[_Hit], tokens: tuple[str, ...], kind_hint: str | None
    ) -> list[ObjectMention]:
        out: list[ObjectMention] = []
        last_kind: str | None = None
        k = 0
        while k < len(hits):
            h = hits[k]
            if h.term.concept == "kind":
                out.append(ObjectMention(None, h.term.value, None, h.words, False, h.corrected))
                last_kind = h.term.value
                k += 1
                continue
            if h.term.concept != "colour":
                k += 1
                continue
            colour = h.term.value
            nxt = hits[k + 1] if k + 1 < len(hits) else None
            if nxt is not None and nxt.term.concept == "kind" and nxt.start - h.end <= _MAX_GAP:
                kind = nxt.term.value
                words = tokens[h.start : nxt.end]
                out.append(
                    ObjectMention(
                        self._objects.get((colour, kind)),
                        kind,
                        colour,
                        words,
                        False,
                        h.corrected or nxt.corrected,
                    )
                )
                last_kind = kind
                k += 2
                continue
            words = h.words
            if h.end < len(tokens) and tokens[h.end] in _ONE:
                words = (*words, tokens[h.end])
            out.append(self._colour_only(colour, words, h.corrected, last_kind or kind_hint))
            k += 1
        return out

    def _colour_only(
        self, colour: str, words: tuple[str, ...], corrected: bool, kind: str | None
    ) -> ObjectMention:
        name = self._objects.get((colour, kind)) if kind is not None else None
        if name is None and len(self._by_colour.get(colour, ())) == 1:
            name = self._by_colour[colour][0]
        resolved = self.task.object(name).kind if name is not None else None
        return ObjectMention(name, resolved, colour, words, True, corrected)


def _deictic(tokens: tuple[str, ...]) -> bool:
    for i, tok in enumerate(tokens):
        if tok == "here":
            return True
        if tok == "there":
            before = tokens[i - 1] if i > 0 else ""
            after = tokens[i + 1] if i + 1 < len(tokens) else ""
            if after not in _EXISTENTIAL_AFTER and before not in _EXISTENTIAL_BEFORE:
                return True
        after = tokens[i + 1] if i + 1 < len(tokens) else ""
        if tok in ("that", "this", "those", "these") and after in _ONE:
            return True
    return False
