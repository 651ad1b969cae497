"""Held-out participants (personas): ELD behaviours the corpus generator does not have.

Each persona is a dataclass with its parameters, checked in ``__post_init__`` (a value out of
range raises ``ValueError("participant.<field> = <value>: expected ...")``). :data:`PERSONAS`
is the one list (name -> dataclass; the ``participant`` config group, the env's batched user
model :class:`~findrl.envs.persona_user.PersonaUser` and the sessions' virtual participant
all read it), and :func:`persona` builds one by name.

The base behaviour, the *rational ELD*, is what every persona does unless its own rule says
otherwise:

- HEL's request of O_T -> gives O_T; request of L -> gives the location it has in mind (the
  target's if it knows it, else a guess among the locations not yet shown empty);
- verify O_T / verify O -> affirms if HEL holds up / shows the target, else negates and corrects
  (names O_T again when HEL's type is wrong, another location when the type was right but the
  place wrong); verify L -> affirms if it is the target's location, else negates and names
  another location;
- HEL's "not here" (a negation after looking) -> another location;
- acknowledge, affirm, negate or silence from HEL -> gives what HEL still lacks (O_T, then L),
  else stays silent.

Example::

    >>> from findrl.participants import persona
    >>> persona("impatient", patience=5)
    Impatient(name='impatient', knows_location_prob=None, patience=5)
    >>> persona("patient")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ValueError: participant = 'patient': unknown persona; allowed: terse, over_informative, ...
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

#: The config group's key, for error messages.
GROUP = "participant"


def _check_prob(obj: Any, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= v <= 1.0:
            raise ValueError(f"{GROUP}.{name} = {v!r}: expected a probability in [0, 1]")


def _check_int(obj: Any, name: str, low: int, high: int | None = None) -> None:
    v = getattr(obj, name)
    if isinstance(v, bool) or not isinstance(v, int) or v < low or (high is not None and v > high):
        bound = f"at least {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{GROUP}.{name} = {v!r}: expected an integer {bound}")


@dataclass
class Persona:
    """What every persona shares: its name (the config option) and what ELD knows.

    ``name`` is a field (so that a composed config says which persona it is) whose default is
    the persona's own name; another value is an error. ``knows_location_prob`` is the
    probability that ELD knows where its target is (None: the task's
    ``eld.knows_location_prob``).
    """

    #: The persona's name in :data:`PERSONAS` (set by each subclass).
    NAME: ClassVar[str] = ""

    name: str = ""
    knows_location_prob: float | None = None

    def __post_init__(self) -> None:
        if self.name != self.NAME:
            raise ValueError(
                f"{GROUP}.name = {self.name!r}: expected {self.NAME!r} for {type(self).__name__}"
            )
        if self.knows_location_prob is not None:
            _check_prob(self, "knows_location_prob")

    def params(self) -> dict[str, Any]:
        """The persona's parameters (its fields but the name)."""
        return {k: v for k, v in vars(self).items() if k != "name"}


@dataclass
class Terse(Persona):
    """One or two words per utterance ("red cup", "drawer", "yes", "no"): gives O_T or L alone,
    never both at once (no ``give_ot_l``; its opening names O_T alone). At most ``max_words``
    words an utterance (sessions)."""

    NAME: ClassVar[str] = "terse"
    name: str = NAME
    max_words: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_int(self, "max_words", 1)


@dataclass
class OverInformative(Persona):
    """Gives O_T and L (with a pointing gesture) at once, with probability ``p_both``: at the
    opening and whenever it gives either (asked for one, or telling what HEL lacks)."""

    NAME: ClassVar[str] = "over_informative"
    name: str = NAME
    p_both: float = 0.9

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_prob(self, "p_both")


@dataclass
class Vague(Persona):
    """Deictic and underspecified: with probability ``p_vague`` names only the kind of its
    target ("a cup", "that one"), so that HEL takes one of the objects of that kind at random
    (a rejected one excluded); refers to places by pointing and "over there" rather than by
    name (in the env the pointing conveys the location)."""

    NAME: ClassVar[str] = "vague"
    name: str = NAME
    p_vague: float = 0.8

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_prob(self, "p_vague")


@dataclass
class WrongThenCorrects(Persona):
    """The first time it names its target it names, with probability ``p_wrong``, another
    colour of the same kind ("the green cup" for the red cup); at its next move it corrects
    itself with probability ``p_self_correct`` ("no wait, the red one"), and otherwise when HEL
    verifies (the rational correction)."""

    NAME: ClassVar[str] = "wrong_then_corrects"
    name: str = NAME
    p_wrong: float = 0.8
    p_self_correct: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_prob(self, "p_wrong", "p_self_correct")


@dataclass
class ChangesMind(Persona):
    """With probability ``p_change`` an episode's ELD switches its target to another object
    ("actually, I'd rather have the ball") at a turn drawn uniformly in [``min_turn``,
    ``max_turn``], or earlier, from ``min_turn`` on, when HEL shows it the target (seeing it,
    it wants something else). Success counts only for the final target."""

    NAME: ClassVar[str] = "changes_mind"
    name: str = NAME
    p_change: float = 0.5
    min_turn: int = 2
    max_turn: int = 5

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_prob(self, "p_change")
        _check_int(self, "min_turn", 1)
        _check_int(self, "max_turn", self.min_turn)


@dataclass
class GesturesOnly(Persona):
    """Gives locations by pointing alone, with no words (in the env: ``give_l`` with DA none),
    with probability ``p_silent``, and answers yes/no as a person nodding would (affirm/negate
    with DA none where the task allows it, else the action's typical DA). O_T needs words; it
    never gives O_T and L at once."""

    NAME: ClassVar[str] = "gestures_only"
    name: str = NAME
    p_silent: float = 0.9

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_prob(self, "p_silent")


@dataclass
class Uncertain(Persona):
    """Often does not know: asked for the location, says "I don't know" (no location) with
    probability ``p_unsure`` unless it knows where the target is; a location it guesses is,
    with probability ``p_wrong_guess``, one where the target is not; to HEL's verify L it says
    "I'm not sure" (no answer) with probability ``p_unsure``. It does not know where things
    are unless told otherwise (``knows_location_prob`` defaults to 0)."""

    NAME: ClassVar[str] = "uncertain"
    name: str = NAME
    knows_location_prob: float | None = 0.0
    p_unsure: float = 0.5
    p_wrong_guess: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_prob(self, "p_unsure", "p_wrong_guess")


@dataclass
class Impatient(Persona):
    """Repeats its request (names O_T again) when HEL makes no progress (silence, acknowledge,
    an affirm/negate that answers nothing), and gives up after ``patience`` turns: the episode
    ends as a failure (truncated, the failure reward)."""

    NAME: ClassVar[str] = "impatient"
    name: str = NAME
    patience: int = 8

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_int(self, "patience", 1)


@dataclass
class LiteralMinded(Persona):
    """Reacts to odd robot moves as a person would: a "No"/"Yes" answering its request or
    instruction gets, with probability ``p_confused``, confusion ("what do you mean, no?", a
    clarify/query DA), else a repeat of what it said, never a new location; a verify before
    it has said what it wants gets "I haven't told you yet" and O_T. It opens, with
    probability ``p_open_silent``, by approaching HEL without a word (as the corpus' ELD
    does), so that HEL may act before anything was said."""

    NAME: ClassVar[str] = "literal"
    name: str = NAME
    p_confused: float = 0.7
    p_open_silent: float = 0.3

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_prob(self, "p_confused", "p_open_silent")


#: name -> dataclass: the one list of personas (config options, env users, virtual participants).
PERSONAS: dict[str, type[Persona]] = {
    cls.NAME: cls
    for cls in (
        Terse,
        OverInformative,
        Vague,
        WrongThenCorrects,
        ChangesMind,
        GesturesOnly,
        Uncertain,
        Impatient,
        LiteralMinded,
    )
}


def persona(name: str, /, **params: Any) -> Persona:
    """The persona ``name`` with ``params`` (its parameters' checks apply)."""
    cls = PERSONAS.get(name)
    if cls is None:
        raise ValueError(f"{GROUP} = {name!r}: unknown persona; allowed: {', '.join(PERSONAS)}")
    if "name" in params and params["name"] != name:
        raise ValueError(f"{GROUP}.name = {params['name']!r}: expected {name!r}")
    return cls(**{k: v for k, v in params.items() if k != "name"})
