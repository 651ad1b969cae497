"""A template grammar that words the moves of the synthetic Find corpus.

Each (speaker, action, dialogue act) has several paraphrase templates; a template names the
slots it speaks of (``{ot}`` "red cup", ``{in_l}`` "in the drawer", ...). On top of the chosen
template the grammar draws the disfluencies and variation of real talk: synonyms from the task
config, ellipsis ("the red one") once the kind is known, deixis ("over there") while pointing,
politeness frames, fillers and false starts. A DA classifier is trained on these texts, so
templates are shared across DAs on purpose ("the drawer?" is a check or a yes/no query).

The templates, request frames, fillers and the little lexicon the rules need are data files,
``findrl/data/grammar/*.yaml`` (read and checked by :mod:`findrl.corpus.grammar_data`; a
linguist edits them without touching this module); this module is the rules that fill them in.
``FINDRL_GRAMMAR`` points the grammar at another folder of the same files, and
:func:`grammar_digest` is the hash that caches of what is trained on the corpus put in their key.

Example::

    >>> import random
    >>> from findrl.task import load_task
    >>> g = UtteranceGrammar(load_task("find_study"))
    >>> text = g.realise("ELD", "give_ot", "instruct", random.Random(0), ot="red_cup")
    >>> g.realise("HEL", "none", "none", random.Random(0))
    ''
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from findrl.corpus.grammar_data import Combo, GrammarData, Template, grammar_digest, load_grammar
from findrl.task.spec import FindTask, Speaker

__all__ = [
    "GrammarData",
    "GrammarStyle",
    "UtteranceContext",
    "UtteranceGrammar",
    "grammar_digest",
    "load_grammar",
]


@dataclass(frozen=True)
class GrammarStyle:
    """How often each kind of variation is drawn (probabilities per utterance)."""

    filler_prob: float = 0.15
    false_start_prob: float = 0.06
    synonym_prob: float = 0.35
    ellipsis_prob: float = 0.5
    politeness_prob: float = 0.3
    #: While pointing, how often a deictic template ("over there") is used instead of a plain one.
    deixis_prob: float = 0.5
    #: On ELD's first move, how often an opener ("hi, ...") is put in front.
    opener_prob: float = 0.4


@dataclass(frozen=True)
class UtteranceContext:
    """What the dialogue so far licenses in this utterance."""

    #: The target's kind was already said in this trial (licenses ellipsis "the green one").
    kind_mentioned: bool = False
    #: The speaker points at the location while speaking (licenses "over there", "that one").
    pointing: bool = False
    #: ELD's opening move of the trial (licenses an opener "hi, ...").
    first_move: bool = False


#: Fields that need an object (with a colour), not a bare kind.
_COLOUR_FIELDS = frozenset({"colour", "a_colour"})
_SLOT_HELP = {"ot": "the object type", "l": "the location", "o": "the object shown"}


# ------------------------------------------------------------------------------------------
# Word helpers
# ------------------------------------------------------------------------------------------
def _is_plural(word: str) -> bool:
    last = word.split()[-1]
    return last.endswith("s") and not last.endswith(("ss", "us", "is"))


def _singulars(synonyms: tuple[str, ...]) -> tuple[str, ...]:
    """The canonical word (first) and the synonyms that fit a singular slot."""
    return (synonyms[0], *(s for s in synonyms[1:] if not _is_plural(s)))


def _pluralise(word: str, synonyms: tuple[str, ...]) -> str:
    for cand in (word + "s", word + "es"):
        if cand in synonyms:
            return cand
    if word.endswith(("s", "x", "ch", "sh")):
        return word + "es"
    if word.endswith("y") and word[-2:-1] not in ("a", "e", "i", "o", "u"):
        return word[:-1] + "ies"
    if word.endswith("f"):
        return word[:-1] + "ves"
    return word + "s"


def _article(phrase: str) -> str:
    return ("an " if phrase[:1] in ("a", "e", "i", "o", "u") else "a ") + phrase


def _gerund(vp: str, doubling: frozenset[str]) -> str:
    verb, _, rest = vp.partition(" ")
    if verb in doubling:
        ing = verb + verb[-1] + "ing"
    elif verb.endswith("e") and not verb.endswith("ee"):
        ing = verb[:-1] + "ing"
    else:
        ing = verb + "ing"
    return f"{ing} {rest}".strip()


def _add_before_end(text: str, addition: str) -> str:
    """Insert ``addition`` before the final punctuation mark."""
    if text and text[-1] in ".?!":
        return text[:-1] + addition + text[-1]
    return text + addition


def _sentence_case(text: str) -> str:
    """Capitalise the first letter of each sentence."""
    out = []
    cap = True
    for i, ch in enumerate(text):
        if cap and ch.isalpha():
            out.append(ch.upper())
            cap = False
            continue
        out.append(ch)
        if ch in ".?!" and text[i + 1 : i + 2] == " ":
            cap = True
    return "".join(out)


# ------------------------------------------------------------------------------------------
# The grammar
# ------------------------------------------------------------------------------------------
class _Fields:
    """Draws each template field once, on first use, so the draw order is the template's."""

    def __init__(
        self,
        grammar: UtteranceGrammar,
        speaker: str,
        subject: str | None,
        loc: str | None,
        context: UtteranceContext,
        rng: random.Random,
    ) -> None:
        self.g, self.speaker, self.subject, self.loc, self.ctx, self.rng = (
            grammar,
            speaker,
            subject,
            loc,
            context,
            rng,
        )
        self.cache: dict[str, str] = {}

    def get(self, name: str) -> str:
        if name not in self.cache:
            self.cache[name] = self._make(name)
        return self.cache[name]

    def _make(self, name: str) -> str:
        g, rng = self.g, self.rng
        if name == "kind":
            return g._word(g._kind_words[self._kind()], rng)
        if name == "kinds":
            return _pluralise(self.get("kind"), g._kind_syn[self._kind()])
        if name == "a_kind":
            return _article(self.get("kind"))
        if name == "colour":
            return g.task.object(str(self.subject)).colour
        if name == "a_colour":
            return _article(self.get("colour"))
        if name == "ot":
            if not g.task.has("object", self.subject):  # a bare kind: "my cup"
                return self.get("kind")
            ellipsis = self.ctx.kind_mentioned and rng.random() < g.style.ellipsis_prob
            return f"{self.get('colour')} {'one' if ellipsis else self.get('kind')}"
        if name == "a_ot":
            return _article(self.get("ot"))
        if name == "l":
            return g._word(g._loc_words[str(self.loc)], rng)
        if name == "the_l":
            # Pointing licenses a demonstrative: ELD "that drawer" (there), HEL "this" (here).
            det = "the"
            if self.ctx.pointing and rng.random() < 0.35:
                det = "this" if self.speaker == "HEL" else "that"
            return f"{det} {self.get('l')}"
        if name == "in_l":
            prep = self.get("prep")
            if prep == "in" and rng.random() < 0.2:
                prep = "inside"
            return f"{prep} {self.get('the_l')}"
        if name == "prep":
            return g._loc_prep[str(self.loc)]
        raise KeyError(name)

    def _kind(self) -> str:
        # The subject is an object name ("red_cup") or already a kind name ("cup").
        subj = str(self.subject)
        return self.g._kind_of.get(subj, subj)


class UtteranceGrammar:
    """Words the moves of a Find task: ``realise(speaker, action, da, rng, ...) -> str``."""

    def __init__(
        self, task: FindTask, style: GrammarStyle = GrammarStyle(), data: GrammarData | None = None
    ) -> None:
        self.task = task
        self.style = style
        #: The templates and lexicon (default: :func:`~findrl.corpus.grammar_data.load_grammar`).
        self.data = load_grammar() if data is None else data
        ins = self.data.in_location_kinds
        self._kind_syn = {k.name: k.synonyms for k in task.object_kinds}
        self._kind_words = {k.name: _singulars(k.synonyms) for k in task.object_kinds}
        self._kind_of = {o.name: o.kind for o in task.objects}
        self._loc_words = {x.name: _singulars(x.synonyms) for x in task.locations}
        self._loc_prep = {x.name: "in" if x.kind in ins else "on" for x in task.locations}

    def covers(self, speaker: str, action: str, da: str) -> bool:
        """Whether the grammar can word this combination (``none`` DAs are always silent)."""
        return da == "none" or (str(Speaker(speaker).value), action, da) in self.data.combos

    def realise(
        self,
        speaker: Literal["ELD", "HEL"],
        action: str,
        da: str,
        rng: random.Random,
        *,
        ot: str | None = None,
        l: str | None = None,
        o: str | None = None,
        context: UtteranceContext = UtteranceContext(),
    ) -> str:
        """The text of one move; ``""`` exactly when ``da == "none"``.

        Args:
            ot: the object type spoken of: an object name ("red_cup": colour and kind) or a
                kind name ("cup": the kind only).
            l: a location name.
            o: the object HEL holds up or shows (the subject of ``verify_o`` and ``affirm``).
            context: what the dialogue so far licenses (ellipsis, deixis, an opener).

        Slots a move does not use are ignored; given ones must exist in the task.

        Raises:
            ValueError: naming speaker, action and DA, for a combination the task config does
                not allow or the grammar cannot word, a missing required slot or an unknown
                slot value.
        """
        who = self._check_combo(speaker, action, da)
        spk = str(Speaker(speaker).value)
        self._check_slots(who, ot, l, o)
        if da == "none":
            return ""
        combo = self.data.combos[spk, action, da]
        given = {"ot": ot, "l": l, "o": o}
        for req in combo.requires:
            alts = req.split("|")
            if all(given[s] is None for s in alts):
                names = " or ".join(f"'{s}' ({_SLOT_HELP[s]})" for s in alts)
                raise ValueError(f"{who}: missing required slot {names}")
        subject = next((given[s] for s in combo.subject if given[s] is not None), None)
        if combo.kind_only and subject is not None and not self.task.has("kind", subject):
            subject = None

        tpl = self._choose(who, combo, subject, l, context, rng)
        fields = _Fields(self, spk, subject, l, context, rng)
        text = tpl.text.format_map({f: fields.get(f) for f in tpl.fields})
        text = self._frame(spk, combo, tpl, text, rng)
        return self._disfluent(spk, text, context, rng)

    # -- choice -----------------------------------------------------------------------------
    def _choose(
        self,
        who: str,
        combo: Combo,
        subject: str | None,
        loc: str | None,
        context: UtteranceContext,
        rng: random.Random,
    ) -> Template:
        have = {"ot": subject is not None, "l": loc is not None}
        is_object = subject is not None and self.task.has("object", subject)

        def fits(t: Template) -> bool:
            if any(not have[s] for s in t.slots):
                return False
            return is_object or not _COLOUR_FIELDS.intersection(t.fields)

        pool = combo.templates
        if context.pointing and combo.deictic and rng.random() < self.style.deixis_prob:
            pool = combo.deictic
        fitting = [t for t in pool if fits(t)]
        if not fitting:
            raise ValueError(f"{who}: no template fits the given slots")
        # Prefer templates that speak of an optional slot the caller gave (a correction
        # "no, the green one"), but not always: a bare "no." is common too.
        required = {"ot" if r in ("ot", "o") or "|" in r else r for r in combo.requires}
        optional = [t for t in fitting if t.slots - required]
        plain = [t for t in fitting if not t.slots - required]
        if optional and plain:
            fitting = optional if rng.random() < combo.optional_weight else plain
        return fitting[rng.randrange(len(fitting))]

    def _frame(self, spk: str, combo: Combo, tpl: Template, text: str, rng: random.Random) -> str:
        """Put a request frame around an imperative, or politeness on a plain request."""
        polite = combo.polite and rng.random() < self.style.politeness_prob
        if tpl.imperative:
            frames = self.data.polite_frames if polite else self.data.plain_frames
            frame = frames[rng.randrange(len(frames))]
            lead = combo.leads[rng.randrange(len(combo.leads))] if combo.leads else ""
            return lead + frame.format(vp=text, ving=_gerund(text, self.data.doubling_verbs))
        if not polite:
            return text
        if spk == "HEL":  # "where should I look, please?" sounds odd; HEL excuses itself
            prefixes = self.data.hel_polite_prefixes
            return prefixes[rng.randrange(len(prefixes))] + text
        return _add_before_end(text, ", please") if tpl.pleasable else text

    def _disfluent(self, spk: str, text: str, context: UtteranceContext, rng: random.Random) -> str:
        """Add a false start, a filler and an opener; then sentence case."""
        st = self.style
        if rng.random() < st.false_start_prob:
            text = _false_start(text, self.data.false_starts, rng)
        if rng.random() < st.filler_prob:
            fillers = self.data.fillers
            filler = fillers[rng.randrange(len(fillers))]
            if not text.lower().startswith(filler.split(",")[0].split()[0]):
                text = filler + text
        if context.first_move and rng.random() < st.opener_prob:
            openers = self.data.openers[spk]
            text = openers[rng.randrange(len(openers))] + text
        return _sentence_case(text)

    # -- validation -------------------------------------------------------------------------
    def _check_combo(self, speaker: str, action: str, da: str) -> str:
        try:
            spk = str(Speaker(speaker).value)
        except ValueError:
            raise ValueError(
                f"speaker {speaker!r} (action {action!r}, DA {da!r}): expected 'ELD' or 'HEL'"
            ) from None
        who = f"{spk} {action}/{da}"
        table = "hel" if spk == "HEL" else "eld"
        if not self.task.has(table, action):
            names = self.task.hel_action_names if spk == "HEL" else self.task.eld_action_names
            raise ValueError(
                f"{who}: task '{self.task.name}' has no {spk} action {action!r}; "
                f"allowed: {', '.join(names)}"
            )
        allowed = self.task.action(spk, action).das
        if da not in allowed:
            raise ValueError(
                f"{who}: DA {da!r} is not allowed for {spk} {action!r} in task "
                f"'{self.task.name}'; allowed: {', '.join(allowed)}"
            )
        if not self.covers(spk, action, da):
            raise ValueError(f"{who}: the grammar has no templates for this combination")
        return who

    def _check_slots(self, who: str, ot: str | None, loc: str | None, o: str | None) -> None:
        checks: tuple[tuple[str, str | None, Callable[[str], bool], tuple[str, ...]], ...] = (
            (
                "ot",
                ot,
                lambda v: self.task.has("object", v) or self.task.has("kind", v),
                (*self.task.object_names, *(k.name for k in self.task.object_kinds)),
            ),
            ("l", loc, lambda v: self.task.has("location", v), self.task.location_names),
            ("o", o, lambda v: self.task.has("object", v), self.task.object_names),
        )
        for slot, value, ok, allowed in checks:
            if value is not None and not ok(value):
                raise ValueError(
                    f"{who}: slot '{slot}' = {value!r} is not in task '{self.task.name}'; "
                    f"allowed: {', '.join(allowed)}"
                )

    def _word(self, words: tuple[str, ...], rng: random.Random) -> str:
        # The canonical word, or (with synonym_prob) one of the config's singular synonyms.
        if len(words) > 1 and rng.random() < self.style.synonym_prob:
            return words[1 + rng.randrange(len(words) - 1)]
        return words[0]


def _false_start(text: str, swaps: tuple[tuple[str, str], ...], rng: random.Random) -> str:
    """Break off and restart: "the- the red cup", "I need my re- red cup", "can you- could"."""
    mode = rng.random()
    if mode < 0.25:
        lowered = text.lower()
        for key, start in swaps:
            if lowered.startswith(key.lower()):
                return f"{start}- {text}"
    words = text.split(" ")
    if len(words) < 3:
        return text
    # Break only after a word without punctuation: "the- the", never "no,- no".
    cuts = [
        k
        for k in range(1, min(4, len(words) - 1))
        if words[k - 1].isalpha() or words[k - 1].replace("'", "").isalpha()
    ]
    if not cuts:
        return text
    k = cuts[rng.randrange(len(cuts))]
    nxt = words[k]
    if mode < 0.55 and nxt.isalpha() and len(nxt) >= 4:
        # Cut inside the next word: "my re- red cup".
        part = nxt[: 1 + rng.randrange(2)]
        return " ".join([*words[:k], f"{part}-", *words[k:]])
    restart = 0 if mode < 0.7 else k - 1  # "I need- I need my ..." or "the- the red cup"
    return " ".join([*words[: k - 1], f"{words[k - 1]}-", *words[restart:]])
