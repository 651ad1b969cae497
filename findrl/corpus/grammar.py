"""A template grammar that words the moves of the synthetic Find corpus.

Each (speaker, action, dialogue act) has several paraphrase templates; a template names the
slots it speaks of (``{ot}`` "red cup", ``{in_l}`` "in the drawer", ...). On top of the chosen
template the grammar draws the disfluencies and variation of real talk: synonyms from the task
config, ellipsis ("the red one") once the kind is known, deixis ("over there") while pointing,
politeness frames, fillers and false starts. A DA classifier is trained on these texts, so
templates are shared across DAs on purpose ("the drawer?" is a check or a yes/no query).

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
import string
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal

from findrl.task.spec import FindTask, LocationKind, Speaker

__all__ = ["GrammarStyle", "UtteranceContext", "UtteranceGrammar"]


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


# ------------------------------------------------------------------------------------------
# Templates
# ------------------------------------------------------------------------------------------
#: Template fields and the slot each one speaks of ("ot" is the subject object or kind).
_FIELD_SLOT: Mapping[str, str] = {
    "ot": "ot",
    "a_ot": "ot",
    "kind": "ot",
    "a_kind": "ot",
    "kinds": "ot",
    "colour": "ot",
    "a_colour": "ot",
    "l": "l",
    "the_l": "l",
    "in_l": "l",
    "prep": "l",
}
#: Fields that need an object (with a colour), not a bare kind.
_COLOUR_FIELDS = frozenset({"colour", "a_colour"})


@dataclass(frozen=True)
class _Tpl:
    """One template; ``imperative`` ones are verb phrases that get a request frame."""

    text: str
    imperative: bool
    #: A plain statement that takes ", please" in a request ("I need my red cup, please.").
    pleasable: bool
    fields: tuple[str, ...]

    @property
    def slots(self) -> frozenset[str]:
        return frozenset(_FIELD_SLOT[f] for f in self.fields)


def _tpl(raw: str) -> _Tpl:
    # A leading "!" marks an imperative verb phrase ("!get me the {ot}"), a leading "+" a
    # statement that may take "please"; questions always may.
    imperative, pleasable = raw.startswith("!"), raw.startswith("+") or raw.endswith("?")
    text = raw[1:] if raw[:1] in ("!", "+") else raw
    fields = tuple(f for _, f, _, _ in string.Formatter().parse(text) if f)
    unknown = [f for f in fields if f not in _FIELD_SLOT]
    if unknown:
        raise ValueError(f"grammar template {raw!r}: unknown field {unknown[0]!r}")
    return _Tpl(text, imperative, pleasable, fields)


@dataclass(frozen=True)
class _Combo:
    """The templates of one (speaker, action, DA) and how they are used."""

    templates: tuple[_Tpl, ...]
    #: Used instead of ``templates`` (with ``deixis_prob``) while the speaker points.
    deictic: tuple[_Tpl, ...] = ()
    #: Required slots; "ot|o" means either one (the first given becomes the subject).
    requires: tuple[str, ...] = ()
    #: Which given slot is the subject the ot-fields speak of, in order of preference.
    subject: tuple[str, ...] = ("ot",)
    #: The subject counts only as a kind: HEL asking "which cup?" knows the kind, not the
    #: object (a full object name is then ignored: there is nothing left to ask).
    kind_only: bool = False
    #: Prefixes for imperatives ("yes, " + "give it to me").
    leads: tuple[str, ...] = ()
    #: A request: politeness ("please", "could you ...?") may be drawn.
    polite: bool = False
    #: Probability of a template that speaks of a given optional slot, when there are some.
    optional_weight: float = 0.7


def _c(
    *templates: str,
    deictic: tuple[str, ...] = (),
    requires: tuple[str, ...] = (),
    subject: tuple[str, ...] = ("ot",),
    kind_only: bool = False,
    leads: tuple[str, ...] = (),
    polite: bool = False,
    optional_weight: float = 0.7,
) -> _Combo:
    return _Combo(
        templates=tuple(_tpl(t) for t in templates),
        deictic=tuple(_tpl(t) for t in deictic),
        requires=requires,
        subject=subject,
        kind_only=kind_only,
        leads=leads,
        polite=polite,
        optional_weight=optional_weight,
    )


_ELD_ACK = _c(
    "okay.",
    "mm-hmm.",
    "alright.",
    "sure.",
    "right.",
    "okay, good.",
    "yes, okay.",
    "fine.",
    "uh-huh.",
    "good.",
    "okay then.",
    "alright then.",
    "I see.",
    "okay, yes.",
    # the short forms people use to let the helper go on
    "go on.",
    "go ahead.",
    "okay, go on.",
    "carry on.",
    "yes, go on.",
    "mm.",
    "okay, thank you.",
    "thank you.",
    "lovely.",
    "right, good.",
    "oh, I see.",
    "ah, okay.",
    "alright, go ahead.",
    "okay, fine.",
    "hmm, okay.",
    "that's fine.",
    "good, go on.",
    "fair enough.",
    "oh dear, okay.",
    "never mind, go on.",
)
_ELD_ALIGN = _c(
    "okay?",
    "you see?",
    "you know?",
    "alright?",
    "got it?",
    "understand?",
    "right?",
    "is that clear?",
    "are you with me?",
    "you follow?",
    "okay, yes?",
    "you see what I mean?",
    "do you follow me?",
    "make sense?",
    "with me so far?",
    "clear?",
    "you get it?",
    "can you hear me alright?",
    "are you paying attention?",
    "have you got that?",
    "does that help?",
    "can you see where I mean?",
)
_HEL_ACK = _c(
    "okay.",
    "alright, let me look.",
    "got it.",
    "sure.",
    "okay, I'll have a look.",
    "right.",
    "understood.",
    "alright.",
    "okay, let me check.",
    "sure thing.",
    "will do.",
    "okay, one moment.",
    "mm-hmm.",
    "okay, let me see.",
    "okay, the {ot}.",
    "got it, your {ot}.",
    "alright, {a_ot}, let me look.",
    "okay, I'll find your {ot}.",
    "okay, {the_l}.",
    "alright, I'll check {the_l}.",
    "okay, let me look {in_l}.",
    "sure, {the_l} then.",
    optional_weight=0.4,
)
_HEL_ALIGN = _c(
    "okay?",
    "alright?",
    "is that okay?",
    "let me check, okay?",
    "one moment, okay?",
    "ready?",
    "shall I?",
    "are you watching?",
    "you see?",
    "look here, okay?",
    "can you see this?",
    "okay, I'm looking, alright?",
)

#: Request frames around an imperative verb phrase ``{vp}`` ("{ving}": its gerund form).
_PLAIN_FRAMES = ("{vp}.", "{vp}.", "{vp}.", "{vp}!", "just {vp}.", "can you {vp}?")
_POLITE_FRAMES = (
    "please {vp}.",
    "{vp}, please.",
    "could you {vp}?",
    "could you {vp}, please?",
    "would you {vp}?",
    "would you mind {ving}?",
    "can you {vp}, please?",
    "if you could {vp}, that would be lovely.",
    "do you mind {ving}?",
    "would you be so kind as to {vp}?",
)
_FILLERS = (
    "um, ",
    "uh, ",
    "well, ",
    "so ",
    "okay so ",
    "hmm, ",
    "erm, ",
    "oh, ",
    "ah, ",
    "uhm, ",
    "so, um, ",
)
_HEL_OPENERS = ("hi, ", "hello, ", "hi there, ", "hello there, ", "okay, ")
_ELD_OPENERS = (
    "hi, ",
    "hello, ",
    "excuse me, ",
    "hey, ",
    "hi there, ",
    "oh good, you're here. ",
    "can you help me? ",
    "hello there, ",
    "ah, there you are. ",
)
_HEL_POLITE_PREFIXES = ("sorry, ", "excuse me, ", "so, ")
#: Repairs for a false start: the speaker begins with the key, breaks off, says the value.
_SWAPS = (
    ("could you ", "can you"),
    ("can you ", "could you"),
    ("would you ", "could you"),
    ("I need ", "I want"),
    ("I want ", "I need"),
    ("the ", "my"),
    ("my ", "the"),
    ("where ", "what"),
    ("what ", "where"),
    ("is this ", "is it"),
    ("look ", "check"),
    ("it's ", "it was"),
    ("I'm looking ", "I'm after"),
)

_YES_LEADS = ("yes, ", "yeah, ", "that's it, ", "good, ", "yes yes, ", "perfect, ", "")
_NO_LEADS = ("no, ", "no no, ", "not that one, ", "nope, ", "that's not it, ", "")

_COMBOS: dict[tuple[str, str, str], _Combo] = {
    # -- ELD: the object type -------------------------------------------------------------
    ("ELD", "give_ot", "instruct"): _c(
        "+I need my {ot}.",
        "+I need the {ot}.",
        "+I want my {ot}.",
        "+I'd like the {ot}.",
        "I could use my {ot}.",
        "I'm looking for my {ot}.",
        "I'm looking for {a_ot}.",
        "+I want {a_ot}.",
        "+my {ot}.",
        "+the {ot}.",
        "the {ot} is what I need.",
        "it's my {ot} I want.",
        "+I'd like my {ot} now.",
        "+I need {a_ot}.",
        "I'm after my {ot}.",
        "!get me the {ot}",
        "!get me my {ot}",
        "!find my {ot}",
        "!bring me the {ot}",
        "!fetch my {ot} for me",
        "!look for my {ot}",
        "!grab me the {ot}",
        "!help me find my {ot}",
        "!find me {a_ot}",
        requires=("ot",),
        polite=True,
    ),
    ("ELD", "give_ot", "query_yn"): _c(
        "could you find me the {ot}?",
        "can you get my {ot}?",
        "can you find my {ot}?",
        "have you seen my {ot}?",
        "do you see my {ot} anywhere?",
        "can you help me find my {ot}?",
        "would you look for my {ot}?",
        "could you get me {a_ot}?",
        "is there {a_ot} somewhere?",
        "do you know where my {ot} is?",
        "can you bring me the {ot}?",
        "have you got my {ot}?",
        "could you look for the {ot}?",
        "the {ot}?",
        "any chance you could find my {ot}?",
        requires=("ot",),
        polite=True,
    ),
    ("ELD", "give_ot", "check"): _c(
        "it's the {ot}, you know?",
        "the {ot}, right?",
        "my {ot}, you know the one?",
        "you know my {ot}?",
        "you remember my {ot}?",
        "the {ot}, okay?",
        "I mean the {ot}, yes?",
        "it's {a_ot}, you see?",
        "the {ot}?",
        "my {ot}, you know which one I mean?",
        "you know, the {ot}?",
        "it's my {ot}, isn't it?",
        requires=("ot",),
    ),
    ("ELD", "give_ot", "explain"): _c(
        "I'm looking for the {ot}, the one I always use.",
        "I've lost my {ot} somewhere.",
        "I can't find my {ot} anywhere.",
        "I'm looking for my {ot}, I had it this morning.",
        "my {ot} has gone missing.",
        "I had my {ot} yesterday and now it's gone.",
        "my grandson gave me {a_ot} and now I can't find it.",
        "I use my {ot} every day, so I need it.",
        "I want the {ot} because the other is dirty.",
        "it's {a_ot}, I've had it for years.",
        "the {ot} is my favourite.",
        "I keep all my {kinds} together, but the {colour} one is missing.",
        "I'm trying to find my {ot}, it was a present.",
        "the {ot} is mine, the others belong to my daughter.",
        requires=("ot",),
    ),
    # -- ELD: the location ----------------------------------------------------------------
    ("ELD", "give_l", "instruct"): _c(
        "it's {in_l}.",
        "it should be {in_l}.",
        "it's probably {in_l}.",
        "{in_l}.",
        "I think it's {in_l}.",
        "I put it {in_l}.",
        "you'll find it {in_l}.",
        "it must be {in_l}.",
        "{the_l}.",
        "!look {in_l}",
        "!try {the_l}",
        "!check {the_l}",
        "!have a look {in_l}",
        "!go to {the_l}",
        "!look {in_l} first",
        deictic=(
            "it's over there.",
            "over there.",
            "{prep} that one.",
            "there.",
            "over there, {in_l}.",
            "it's {prep} that one there.",
            "that one over there.",
            "it's {in_l}, over there.",
            "somewhere over there.",
            "right there.",
            "there, {the_l}.",
            "!look over there",
            "!try that one",
            "!check that one there",
        ),
        requires=("l",),
        polite=True,
    ),
    ("ELD", "give_l", "query_yn"): _c(
        "could it be {in_l}?",
        "maybe {in_l}?",
        "is it {in_l}?",
        "have you tried {the_l}?",
        "did you look {in_l}?",
        "what about {the_l}?",
        "{the_l}?",
        "might it be {in_l}?",
        "could you check {the_l}?",
        "have you looked {in_l}?",
        "is it not {in_l}?",
        deictic=(
            "could it be over there?",
            "maybe {prep} that one?",
            "what about that one over there?",
            "is it over there?",
            "that one there?",
        ),
        requires=("l",),
    ),
    ("ELD", "give_l", "check"): _c(
        "{the_l}, right?",
        "it's {in_l}, isn't it?",
        "{in_l}, right?",
        "you know {the_l}?",
        "{the_l}, yes?",
        "{in_l}, you see?",
        "{the_l}?",
        "you know, {in_l}?",
        "it's {in_l}, you know?",
        "you see {the_l}?",
        deictic=("that one there, right?", "over there, you see?", "{prep} that one, you know?"),
        requires=("l",),
    ),
    ("ELD", "give_l", "reply_w"): _c(
        "{in_l} I think.",
        "{in_l}.",
        "probably {in_l}.",
        "I'd say {in_l}.",
        "it's {in_l}.",
        "{the_l}, I think.",
        "maybe {in_l}.",
        "I believe it's {in_l}.",
        "{in_l}, most likely.",
        "try {the_l}.",
        "{in_l}, I'm fairly sure.",
        deictic=(
            "over there I think.",
            "{prep} that one.",
            "there, I think.",
            "over there, {in_l}.",
        ),
        requires=("l",),
    ),
    ("ELD", "give_l", "explain"): _c(
        "I usually keep it {in_l}.",
        "I always put it {in_l}.",
        "last time I saw it, it was {in_l}.",
        "I think I left it {in_l} yesterday.",
        "we keep things like that {in_l}.",
        "it normally goes {in_l}.",
        "I think my daughter put it {in_l}.",
        "I remember putting it {in_l}.",
        "that sort of thing usually ends up {in_l}.",
        "it lives {in_l}, usually.",
        deictic=("I usually keep it over there, {in_l}.", "it normally goes over there."),
        requires=("l",),
    ),
    # -- ELD: both in one move ------------------------------------------------------------
    ("ELD", "give_ot_l", "instruct"): _c(
        "the {ot}, it's {in_l}.",
        "{in_l} there should be {a_ot}.",
        "+I need the {ot} from {the_l}.",
        "my {ot} is {in_l}.",
        "there's {a_ot} {in_l}, I want that.",
        "I'm looking for my {ot}, it's probably {in_l}.",
        "I want the {ot}, it should be {in_l}.",
        "+the {ot} {in_l}.",
        "I'd like my {ot}, I think it's {in_l}.",
        "!get me the {ot} from {the_l}",
        "!look {in_l} for my {ot}",
        "!check {the_l} for the {ot}",
        "!bring me my {ot}, it's {in_l}",
        "!find my {ot}, it's {in_l}",
        deictic=(
            "the {ot}, over there.",
            "my {ot} is over there.",
            "I want the {ot} from that one there.",
            "there's {a_ot} over there, {in_l}.",
            "the {ot}, it's {prep} that one.",
            "!get me the {ot} from over there",
        ),
        requires=("ot", "l"),
        polite=True,
    ),
    ("ELD", "give_ot_l", "query_yn"): _c(
        "could you get me the {ot} from {the_l}?",
        "is my {ot} {in_l}?",
        "can you see {a_ot} {in_l}?",
        "is there {a_ot} {in_l}?",
        "maybe the {ot} is {in_l}?",
        "could the {ot} be {in_l}?",
        "can you check {the_l} for my {ot}?",
        "did you look for the {ot} {in_l}?",
        "have you seen my {ot} {in_l}?",
        deictic=("is my {ot} over there?", "could the {ot} be {prep} that one?"),
        requires=("ot", "l"),
        polite=True,
    ),
    ("ELD", "give_ot_l", "explain"): _c(
        "I keep my {ot} {in_l}.",
        "the {ot} is usually {in_l}.",
        "I always put my {ot} {in_l}.",
        "I'm looking for the {ot}, I usually keep it {in_l}.",
        "I left my {ot} {in_l} this morning.",
        "I keep all my {kinds} {in_l}, so the {colour} one should be there too.",
        "my {ot} normally lives {in_l}.",
        "last time I had my {ot}, I put it {in_l}.",
        deictic=("I keep my {ot} over there, {in_l}.",),
        requires=("ot", "l"),
    ),
    # -- ELD: feedback --------------------------------------------------------------------
    ("ELD", "acknowledge", "acknowledge"): _ELD_ACK,
    ("ELD", "acknowledge", "align"): _ELD_ALIGN,
    ("ELD", "affirm", "reply_y"): _c(
        "yes.",
        "yeah.",
        "yep, that's it.",
        "yes, that's right.",
        "mm-hmm, yes.",
        "that's right.",
        "correct.",
        "yes, exactly.",
        "yeah, that one.",
        "uh-huh.",
        "yes!",
        "yes, the {ot}.",
        "yeah, my {ot}.",
        "yes, {in_l}.",
        "yes, {the_l}.",
        optional_weight=0.35,
    ),
    ("ELD", "affirm", "state_y"): _c(
        "that's the one.",
        "that's it!",
        "there it is.",
        "oh, there it is!",
        "you found it!",
        "that's exactly what I wanted.",
        "that's mine.",
        "lovely, that's the one.",
        "yes, that's it.",
        "that's the one I meant.",
        "yes, that's my {ot}!",
        "that's it, that's my {ot}.",
        "there's my {ot}!",
        "oh, my {ot}, lovely.",
        optional_weight=0.4,
    ),
    ("ELD", "affirm", "instruct"): _c(
        "!give it to me",
        "!bring it here",
        "!hand it over",
        "!pass it to me",
        "!bring it over here",
        "!give me that one",
        "!bring that one over",
        "+yes, I'll take that one.",
        "+I'll have that one.",
        "!bring me the {ot}",
        leads=_YES_LEADS,
        polite=True,
        optional_weight=0.2,
    ),
    ("ELD", "negate", "state_n"): _c(
        "that's not it.",
        "not that one.",
        "that's not the one.",
        "no, that's not mine.",
        "that's the wrong one.",
        "it's not that one.",
        "that's not what I'm looking for.",
        "no, that's not it.",
        "that isn't it.",
        "that's not my {ot}.",
        "that's not it, I want the {ot}.",
        # a location on ELD's negation is the correction: where to look instead
        "not there, it's {in_l}.",
        "that's the wrong place, try {the_l}.",
        optional_weight=0.4,
    ),
    ("ELD", "negate", "reply_n"): _c(
        "no.",
        "nope.",
        "no, not there.",
        "no, sorry.",
        "not really.",
        "no, it isn't.",
        "no, I don't think so.",
        "nah.",
        "no no.",
        "no, not that.",
        "no, the {ot}.",
        "no, I want the {ot}.",
        "no, my {ot}.",
        "no, I meant {the_l}.",
        "no, {in_l}.",
        "no, try {the_l}.",
        optional_weight=0.6,
    ),
    ("ELD", "negate", "instruct"): _c(
        "!put it back",
        "!look somewhere else",
        "!try another place",
        "!put that back",
        "!try somewhere else",
        "!look again",
        "keep looking.",
        "!try {the_l}",
        "!look {in_l}",
        "!get me the {ot}",
        "!look for the {ot}",
        "!check {the_l}",
        leads=_NO_LEADS,
        polite=True,
    ),
    ("ELD", "negate", "clarify"): _c(
        "no, that's not what I meant.",
        "I said the other one.",
        "no, the other one, I mean.",
        "that's not what I said.",
        "sorry, I meant a different one.",
        "not quite, the other one.",
        "no, I meant something else.",
        "no, that's not the one I mean.",
        "no, I was talking about the other one.",
        "you've got the wrong idea, I meant another one.",
        "no, not what I asked for, the other one.",
        "no no, I said the {ot}.",
        "I meant the {ot}.",
        "not that, the {ot}.",
        "sorry, I meant the {ot}.",
        "I mean the {ot}, not that one.",
        "I said {the_l}.",
        "no, I meant {the_l}.",
        "I said {in_l}, not there.",
    ),
    ("ELD", "none", "reply_w"): _c(
        "I don't know.",
        "hmm, I'm not sure.",
        "I can't remember.",
        "no idea.",
        "I'm not sure where it is.",
        "I don't remember where I put it.",
        "who knows.",
        "hmm, let me think.",
        "I really don't know.",
        "maybe somewhere around here?",
        "I've no idea, sorry.",
        "goodness, I can't recall.",
        "not sure.",
        "I haven't a clue.",
        "I wish I knew.",
        "no idea at all.",
        "I've forgotten.",
        "couldn't tell you.",
        "sorry, I don't know where.",
    ),
    # -- HEL: requests --------------------------------------------------------------------
    ("HEL", "request_ot", "query_w"): _c(
        "what are you looking for?",
        "what can I get you?",
        "what do you need?",
        "what would you like?",
        "what should I find?",
        "which object do you want?",
        "what is it you need?",
        "what can I help you find?",
        "what are we looking for?",
        "what shall I get for you?",
        "which {kind}?",
        "which {kind} do you mean?",
        "what colour is the {kind}?",
        "which {kind} do you want?",
        polite=True,
        optional_weight=0.3,
        kind_only=True,
    ),
    ("HEL", "request_ot", "query_yn"): _c(
        "do you need something?",
        "can I help you?",
        "are you looking for something?",
        "is there something you need?",
        "can I get you anything?",
        "do you want me to find something?",
        "should I look for something?",
        "would you like something?",
        "can I help you find something?",
        "do you know what colour the {kind} is?",
        "do you want a particular {kind}?",
        polite=True,
        optional_weight=0.3,
        kind_only=True,
    ),
    ("HEL", "request_ot", "instruct"): _c(
        "!tell me what you need",
        "!let me know what you're looking for",
        "!describe it to me",
        "!tell me what to look for",
        "!say what you want",
        "!show me what you need",
        "I need to know what you're looking for.",
        "!tell me which {kind} you want",
        "!describe the {kind} for me",
        polite=True,
        optional_weight=0.3,
        kind_only=True,
    ),
    ("HEL", "request_l", "query_w"): _c(
        "where should I look?",
        "where do you keep it?",
        "any idea where it is?",
        "where is it?",
        "where might it be?",
        "where did you leave it?",
        "where should I start?",
        "where do you think it is?",
        "where would it be?",
        "where do you usually put it?",
        "where is your {ot}?",
        "where do you keep the {ot}?",
        "where might the {ot} be?",
        "where did you last see your {ot}?",
        polite=True,
        optional_weight=0.4,
    ),
    ("HEL", "request_l", "query_yn"): _c(
        "do you know where it is?",
        "can you tell me where it is?",
        "do you remember where you put it?",
        "any idea where it might be?",
        "have you seen it anywhere?",
        "is it in this room?",
        "do you know where to look?",
        "should I look somewhere in particular?",
        "do you know where the {ot} is?",
        "do you remember where you left the {ot}?",
        polite=True,
        optional_weight=0.4,
    ),
    ("HEL", "request_l", "instruct"): _c(
        "!tell me where to look",
        "!show me where it is",
        "!point me to where it might be",
        "!tell me where it is",
        "!point to where it is",
        "!give me a hint where to look",
        "I need to know where to look.",
        "!tell me where the {ot} is",
        "!show me where you keep the {ot}",
        polite=True,
        optional_weight=0.4,
    ),
    # -- HEL: verifications ---------------------------------------------------------------
    ("HEL", "verify_ot", "check"): _c(
        "this kind of {kind}?",
        "{a_kind} like this one?",
        "you mean {a_colour} one like this?",
        "like this?",
        "something like this?",
        "{a_ot}, like this one?",
        "{a_kind} like this?",
        "this kind of thing?",
        "is it like this one?",
        "you mean {a_ot} like this?",
        "{a_colour} one like this?",
        "the {ot}, like this?",
        "{a_ot}?",
        requires=("ot|o",),
        subject=("ot", "o"),
    ),
    ("HEL", "verify_ot", "query_yn"): _c(
        "is it {a_kind} like this?",
        "are you looking for something like this?",
        "do you mean {a_colour} one like this?",
        "is this the kind of {kind} you mean?",
        "do you want {a_ot} like this one?",
        "is your {ot} like this one?",
        "does it look like this?",
        "is it this kind of {kind}?",
        "something like this, {a_ot}?",
        "is it {a_ot}?",
        requires=("ot|o",),
        subject=("ot", "o"),
    ),
    ("HEL", "verify_l", "check"): _c(
        "in here?",
        "this {l}?",
        "should I look {in_l}?",
        "{the_l}?",
        "{in_l}?",
        "you mean {the_l}?",
        "{prep} this {l}?",
        "here, {in_l}?",
        "this one, {the_l}?",
        "{the_l}, you said?",
        "{in_l}, right?",
        deictic=(
            "over here?",
            "here?",
            "this one?",
            "{prep} this one?",
            "this one here?",
            "over here, {in_l}?",
            "you mean this one?",
            "here, {the_l}?",
        ),
        requires=("l",),
    ),
    ("HEL", "verify_l", "query_yn"): _c(
        "is it {in_l}?",
        "should I check {the_l}?",
        "do you want me to look {in_l}?",
        "could it be {in_l}?",
        "shall I look at {the_l}?",
        "do you mean {the_l}?",
        "is it here?",
        "should I try {the_l}?",
        "you think it's {in_l}?",
        "is it {in_l}, then?",
        deictic=(
            "is it over here?",
            "should I look here?",
            "this one here?",
            "do you mean this one?",
        ),
        requires=("l",),
    ),
    ("HEL", "verify_o", "check"): _c(
        "is this it?",
        "this {ot}?",
        "this one?",
        "is this the one you want?",
        "this one here?",
        "you mean this {kind}?",
        "the {ot}, this one?",
        "this?",
        "is this the {ot}?",
        "this one, from {the_l}?",
        "I found this {ot} {in_l}, is this it?",
        requires=("o|ot",),
        subject=("o", "ot"),
        optional_weight=0.3,
    ),
    ("HEL", "verify_o", "query_yn"): _c(
        "is this your {ot}?",
        "is this the one you're looking for?",
        "do you want this one?",
        "is this what you need?",
        "is this it?",
        "is this the right {kind}?",
        "do you mean this {ot}?",
        "is it this one?",
        "is this your {kind}?",
        "I found this {in_l}, is it yours?",
        "is this the {ot} from {the_l}?",
        requires=("o|ot",),
        subject=("o", "ot"),
        optional_weight=0.3,
    ),
    # -- HEL: feedback --------------------------------------------------------------------
    ("HEL", "acknowledge", "acknowledge"): _HEL_ACK,
    ("HEL", "acknowledge", "align"): _HEL_ALIGN,
    ("HEL", "affirm", "reply_y"): _c(
        "yes.",
        "yeah.",
        "yes, I have it.",
        "yes, I do.",
        "yep.",
        "yes, that's right.",
        "mm-hmm.",
        "sure.",
        "yes, it's here.",
        "yes, there's {a_ot} {in_l}.",
        "yes, I have the {ot}.",
        "yes, {in_l}.",
        subject=("o", "ot"),
        optional_weight=0.3,
    ),
    ("HEL", "affirm", "state_y"): _c(
        "yes, I have it.",
        "found it!",
        "here it is.",
        "I've got it.",
        "there it is.",
        "I see it.",
        "here you go.",
        "got it!",
        "oh, here it is.",
        "I found the {ot}!",
        "here's your {ot}.",
        "there's {a_ot} {in_l}.",
        "I found it {in_l}.",
        "here's the {ot}, it was {in_l}.",
        subject=("o", "ot"),
        optional_weight=0.4,
    ),
    ("HEL", "negate", "reply_n"): _c(
        "no.",
        "nope.",
        "no, sorry.",
        "no, I don't.",
        "not really.",
        "no, it isn't.",
        "no, I don't think so.",
        "no, not yet.",
        "no, not {in_l}.",
        "no, there's no {ot} here.",
        subject=("ot", "o"),
        optional_weight=0.3,
    ),
    ("HEL", "negate", "state_n"): _c(
        "no, it's not in here.",
        "it's not here.",
        "I don't see it.",
        "nothing in here.",
        "it's empty.",
        "no luck.",
        "hmm, not here.",
        "I can't see it anywhere.",
        "I don't see it {in_l}.",
        "it's not {in_l}.",
        "there's nothing {in_l}.",
        "{the_l} is empty.",
        "I can't find {a_ot} here.",
        "no {ot} {in_l}, sorry.",
        "I don't see your {ot}.",
        subject=("ot", "o"),
        optional_weight=0.5,
    ),
}

#: Location kinds whose things are *in* them (the others are surfaces: *on*).
_CONTAINERS = frozenset(
    {LocationKind.drawer, LocationKind.cabinet, LocationKind.fridge, LocationKind.basket}
)
_DOUBLED = frozenset({"get", "put", "let", "grab", "stop", "shut"})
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


def _gerund(vp: str) -> str:
    verb, _, rest = vp.partition(" ")
    if verb in _DOUBLED:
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

    def __init__(self, task: FindTask, style: GrammarStyle = GrammarStyle()) -> None:
        self.task = task
        self.style = style
        self._kind_syn = {k.name: k.synonyms for k in task.object_kinds}
        self._kind_words = {k.name: _singulars(k.synonyms) for k in task.object_kinds}
        self._kind_of = {o.name: o.kind for o in task.objects}
        self._loc_words = {x.name: _singulars(x.synonyms) for x in task.locations}
        self._loc_prep = {x.name: "in" if x.kind in _CONTAINERS else "on" for x in task.locations}

    def covers(self, speaker: str, action: str, da: str) -> bool:
        """Whether the grammar can word this combination (``none`` DAs are always silent)."""
        return da == "none" or (str(Speaker(speaker).value), action, da) in _COMBOS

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
        combo = _COMBOS[(spk, action, da)]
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
        combo: _Combo,
        subject: str | None,
        loc: str | None,
        context: UtteranceContext,
        rng: random.Random,
    ) -> _Tpl:
        have = {"ot": subject is not None, "l": loc is not None}
        is_object = subject is not None and self.task.has("object", subject)

        def fits(t: _Tpl) -> bool:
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

    def _frame(self, spk: str, combo: _Combo, tpl: _Tpl, text: str, rng: random.Random) -> str:
        """Put a request frame around an imperative, or politeness on a plain request."""
        polite = combo.polite and rng.random() < self.style.politeness_prob
        if tpl.imperative:
            frames = _POLITE_FRAMES if polite else _PLAIN_FRAMES
            frame = frames[rng.randrange(len(frames))]
            lead = combo.leads[rng.randrange(len(combo.leads))] if combo.leads else ""
            return lead + frame.format(vp=text, ving=_gerund(text))
        if not polite:
            return text
        if spk == "HEL":  # "where should I look, please?" sounds odd; HEL excuses itself
            return _HEL_POLITE_PREFIXES[rng.randrange(len(_HEL_POLITE_PREFIXES))] + text
        return _add_before_end(text, ", please") if tpl.pleasable else text

    def _disfluent(self, spk: str, text: str, context: UtteranceContext, rng: random.Random) -> str:
        """Add a false start, a filler and an opener; then sentence case."""
        st = self.style
        if rng.random() < st.false_start_prob:
            text = _false_start(text, rng)
        if rng.random() < st.filler_prob:
            filler = _FILLERS[rng.randrange(len(_FILLERS))]
            if not text.lower().startswith(filler.split(",")[0].split()[0]):
                text = filler + text
        if context.first_move and rng.random() < st.opener_prob:
            openers = _HEL_OPENERS if spk == "HEL" else _ELD_OPENERS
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


def _false_start(text: str, rng: random.Random) -> str:
    """Break off and restart: "the- the red cup", "I need my re- red cup", "can you- could"."""
    mode = rng.random()
    if mode < 0.25:
        lowered = text.lower()
        for key, start in _SWAPS:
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
