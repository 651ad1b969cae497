"""A persona's decisions in a session: what a held-out virtual participant says next.

:class:`PersonaMind` is the decision side of a :class:`~findrl.interaction.virtual.
VirtualParticipant` played as one of the personas of :mod:`findrl.participants.personas`
(the same names, parameters and semantics as the env's batched persona user). It starts from
the personas' *rational ELD* and adds each persona's rule; every decision is a :class:`Said`:
the gold move (action, DA, O_T, L, the location pointed at) and the *style* that words it
(a phrase list of :mod:`findrl.interaction.persona_words`, ``None`` for the corpus grammar,
``"gesture"`` for a bare ``<point L>``).

The rational ELD, in a session (where silence is no move, so where it would say nothing it
acknowledges):

* it opens with O_T; HEL's request of O_T -> O_T; request of L -> the location in mind, else a
  guess among the locations not seen to be without the target;
* verify O_T / O -> affirms when HEL holds up / shows the target, else negates with the
  correction (O_T again when HEL's type is wrong, another location when the type was right);
  verify L -> affirms when HEL opened the target's location (or an open one it guesses), else
  negates with another location; HEL's "not here" -> another location;
* acknowledge, wait, or an affirm / negate that answers nothing -> what HEL still lacks (O_T
  as meant, then a location not ruled out), else acknowledges.

Per persona (the spec's table): ``terse`` words everything by its short forms and never gives
both; ``over_informative`` gives O_T and L with a gesture whenever it gives either
(``p_both``); ``vague`` names the kind alone (``p_vague``, until asked which) and refers to
places by "over there" and a gesture; ``wrong_then_corrects`` first names another colour of
its kind (``p_wrong``) and corrects itself at its next move (``p_self_correct``) or when HEL
verifies; ``changes_mind`` switches its target at a turn in [``min_turn``, ``max_turn``]
(``p_change``), or earlier when shown the target; ``gestures_only`` gives locations by a bare
``<point L>`` (``p_silent``; a session has no channel for a nod, so its yes/no are words);
``uncertain`` says "I don't know" to a request of L and "not sure" to a verify L
(``p_unsure``) and guesses wrong (``p_wrong_guess``); ``impatient`` repeats its request when HEL
makes no progress and gives up after ``patience`` inputs; ``literal`` meets a yes/no that
answers nothing with confusion (``p_confused``) or a repeat of what it said, never a new
location, and a verification of what it has not said with "I haven't told you yet" (it opens
with a bare "hello" with ``p_open_silent``: a session has no silent move).
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from findrl.corpus.generator import SyntheticCorpusConfig
from findrl.corpus.schema import Move
from findrl.interaction.persona_words import PersonaWords
from findrl.participants.personas import Persona
from findrl.task import CLOSED_KINDS

if TYPE_CHECKING:
    from findrl.interaction.virtual import VirtualParticipant

__all__ = ["GESTURE", "PersonaMind", "Said"]

#: The style of a bare pointing gesture (no words).
GESTURE = "gesture"
#: How often a persona that speaks of a place also points at it (the corpus' ELD's rate).
_P_POINT = SyntheticCorpusConfig().p_point
#: Personas whose words are the corpus grammar's (their point is what they do, not how they
#: say it); the others speak in their own phrase lists.
_GRAMMAR_PERSONAS = frozenset({"over_informative", "changes_mind", "gestures_only"})
_GIVES_OT = frozenset({"give_ot", "give_ot_l"})
_GIVES_L = frozenset({"give_l", "give_ot_l"})


@dataclass(frozen=True)
class Said:
    """One decided move: its gold and how it is worded."""

    action: str
    da: str
    ot: str | None = None
    l: str | None = None
    pointing: str | None = None
    #: A phrase list of :data:`~findrl.interaction.persona_words.PHRASES`, ``GESTURE``, or
    #: ``None``: the corpus grammar words it.
    style: str | None = None
    #: The O_T said where it is not the target (a wrong colour's correction names both).
    wrong: str | None = None
    #: Name the location in words although pointing (the grammar may otherwise say "there").
    say_l: bool = False


class PersonaMind:
    """The decisions of ``persona`` playing ELD for ``vp`` (see the module docstring)."""

    def __init__(self, vp: VirtualParticipant, persona: Persona) -> None:
        self.vp, self.p, self.name = vp, persona, persona.name
        self.words = PersonaWords(vp.task)
        self.base = None if self.name in _GRAMMAR_PERSONAS else "plain"

    @property
    def rng(self) -> random.Random:
        return self.vp.rng

    # -- a trial --------------------------------------------------------------------------
    def new_trial(self) -> None:
        #: The O_T last said (None: none, or HEL asked for it again) and the live location.
        self.said_ot: str | None = None
        self.said_l: str | None = None
        self.last: Said | None = None
        self.wrong: str | None = None  # the wrong object said (wrong_then_corrects)
        self.corrected = self.named = self.asked_which = False
        self.change_at: int | None = None
        if self.name == "changes_mind" and self.rng.random() < self.p.p_change:
            self.change_at = self.rng.randint(self.p.min_turn, self.p.max_turn)
        self.changed = False

    @property
    def gives_up(self) -> bool:
        """Whether the next input is a give-up (impatient, ``patience`` inputs made)."""
        return self.name == "impatient" and self.vp._inputs >= self.p.patience

    def decide(self, hel: Move | None) -> Said:
        said = self._decide(hel)
        if said.action in _GIVES_OT:
            self.said_ot = said.ot
        if said.action in _GIVES_L or (said.action == "negate" and said.l is not None):
            self.said_l = said.l
        if said.ot is not None and said.action == "negate":
            self.said_ot = said.ot
        self.last = said
        return said

    def see(self, hel: Move) -> None:
        """What HEL's move undoes of what ELD said (the tracker forgets it too)."""
        if hel.action == "request_ot":  # after "a cup": which one?
            self.asked_which |= self.said_ot is not None and self.vp.task.has("kind", self.said_ot)
            self.said_ot = None
        elif hel.action == "request_l" or (hel.action == "negate" and hel.l is not None):
            self.said_l = None
        if self.said_l is not None and self.said_l in self.vp.eliminated:
            self.said_l = None

    # -- decisions ------------------------------------------------------------------------
    def _decide(self, hel: Move | None) -> Said:
        vp = self.vp
        if self.change_at is not None and not self.changed:
            shown = hel is not None and hel.action == "verify_o" and hel.o == vp.target
            if vp._inputs >= self.change_at or (shown and vp._inputs >= self.p.min_turn):
                return self._change_mind()
        if (
            self.wrong is not None
            and not self.corrected
            and self.last is not None
            and self.last.ot == self.wrong
            and self.rng.random() < self.p.p_self_correct
        ):
            return self._self_correct()
        if hel is None:
            if self.name == "literal" and self.rng.random() < self.p.p_open_silent:
                return self._say("acknowledge", "greeting")  # says hello, not what for
            return self._give_ot()
        a = hel.action
        if self.name == "literal" and a in ("verify_ot", "verify_l", "verify_o"):
            if not vp.ot_given:
                return self._say("give_ot", "not_told", ot=vp.target)
            if a != "verify_ot" and not vp.l_given and (loc := vp._guess()) is not None:
                return self._say("give_l", "not_told", l=loc)
        if a == "request_ot":
            if self._no_progress(hel):
                return self._repeat()
            return self._give_ot()
        if a == "request_l":
            if self._no_progress(hel):
                return self._repeat()
            if self._unsure() and not vp.knows:
                return self._say("none", "unsure")
            return self._give_l()
        if a == "verify_ot":
            return self._affirm() if hel.ot == vp.target else self._correct_ot()
        if a == "verify_l" and hel.l is not None:
            closed = vp.task.location(hel.l).kind in CLOSED_KINDS
            if hel.l == vp.target_loc or (not closed and hel.l == vp._guess()):
                return self._affirm(place=True)
            if self.name == "uncertain" and self._unsure():
                return self._say("none", "unsure")
            return self._correct_l(hel.l)
        if a == "verify_o":
            if hel.o is not None and hel.o == vp.target:
                return self._affirm()
            if hel.ot != vp.target:
                return self._correct_ot()
            return self._correct_l(hel.l)
        if a == "negate" and hel.l is not None:  # HEL's "not here"
            return self._give_l()
        if self.name == "literal" and a in ("affirm", "negate") and self._odd_answer():
            return self._literal(a)
        if self._no_progress(hel):
            return self._repeat()
        return self._lacking()

    def _no_progress(self, hel: Move) -> bool:
        """Impatient: HEL's move brought nothing (an ask for what it was told, an empty
        answer)."""
        if self.name != "impatient" or self.vp._moves == 0:
            return False
        a = hel.action
        if a == "request_ot":
            return self.said_ot == self.vp.target
        if a == "request_l":
            return self.said_l is not None
        return a in ("none", "acknowledge", "affirm") or (a == "negate" and hel.l is None)

    def _odd_answer(self) -> bool:
        """A bare yes / no after ELD's request, instruction or confusion (not after ELD's
        own yes, which HEL may acknowledge)."""
        return self.last is not None and self.last.action != "affirm"

    def _unsure(self) -> bool:
        return self.name == "uncertain" and self.rng.random() < self.p.p_unsure

    # -- moves ----------------------------------------------------------------------------
    def _say(self, action: str, style: str | None, **gold: Any) -> Said:
        """A move worded by ``style`` (its DA drawn among those the style has; the corpus'
        DA distribution where the grammar words it)."""
        da = self.vp._da(action) if style is None else self.words.da(style, action, self.rng)
        if action == "give_l" and da == "none" and gold.get("pointing") is None:
            # give L with no DA is a pointing gesture alone (the corpus' 7%): without the
            # gesture it would be silence, asked again until the trial ran out
            gold["pointing"] = gold.get("l")
        return Said(action, da, style=style, **gold)

    def _style(self) -> str | None:
        """The persona's everyday wording."""
        return "terse" if self.name == "terse" else self.base

    def _give_ot(self) -> Said:
        vp = self.vp
        if self.name == "over_informative" and self.rng.random() < self.p.p_both:
            loc = vp._guess()
            if loc is not None:
                return self._say("give_ot_l", None, ot=vp.target, l=loc, pointing=loc, say_l=True)
        if self.name == "wrong_then_corrects" and not self.named:
            self.named = True
            if self.rng.random() < self.p.p_wrong:
                self.wrong = self._other_colour()
                return self._say("give_ot", "plain", ot=self.wrong)
        if self.name == "vague":  # the kind alone, until HEL asks which one
            if not self.asked_which and self.rng.random() < self.p.p_vague:
                return self._say("give_ot", "vague_ot", ot=vp.task.kind_of(vp.target))
            return self._say(
                "give_ot", "vague_specific" if self.asked_which else "plain", ot=vp.target
            )
        self.named = True
        return self._say("give_ot", self._style(), ot=vp.target)

    def _give_l(self) -> Said:
        vp = self.vp
        loc = self._location()
        if loc is None:
            return self._say("acknowledge", self._style())
        if self.name == "over_informative" and self.rng.random() < self.p.p_both:
            return self._say("give_ot_l", None, ot=vp.target, l=loc, pointing=loc, say_l=True)
        if self.name == "gestures_only":
            if self.rng.random() < self.p.p_silent:
                return Said("give_l", "none", l=loc, pointing=loc, style=GESTURE)
            return self._say("give_l", None, l=loc, pointing=loc)
        if self.name == "vague" and self.rng.random() < self.p.p_vague:
            return self._say("give_l", "vague_l", l=loc, pointing=loc)
        if self.name == "uncertain":
            return self._say("give_l", "unsure", l=loc, pointing=self._point(loc))
        if self.name == "terse":
            return self._say("give_l", "terse", l=loc)
        return self._say("give_l", self._style(), l=loc, pointing=self._point(loc))

    def _location(self) -> str | None:
        """The location to give: in mind, or a guess (uncertain: often a wrong one)."""
        vp = self.vp
        if self.name == "uncertain" and self.rng.random() < self.p.p_wrong_guess:
            wrong = [
                x for x in vp.task.location_names if x not in vp.eliminated and x != vp.target_loc
            ]
            if wrong:
                vp.eld_loc = self.rng.choice(wrong)
                return vp.eld_loc
        return vp._guess()

    def _point(self, loc: str | None) -> str | None:
        return loc if loc is not None and self.rng.random() < _P_POINT else None

    def _affirm(self, *, place: bool = False) -> Said:
        """Yes; to a place (verify L) a plain yes, not "that's mine" (an object's)."""
        style = self._style()
        if place and style is not None and "reply_y" in self.words.das(style, "affirm"):
            return Said("affirm", "reply_y", style=style)
        return self._say("affirm", style)

    def _correct_ot(self) -> Said:
        """A negation naming the target again (HEL held up / showed another type)."""
        vp = self.vp
        if self.wrong is not None and not self.corrected:
            return self._self_correct()
        if self.name == "vague":
            return self._say("negate", "vague_specific", ot=vp.target)
        if self.name == "over_informative" and self.rng.random() < self.p.p_both:
            loc = vp._guess()
            if loc is not None:
                return self._say("negate", "over_informative", ot=vp.target, l=loc, pointing=loc)
        return self._say("negate", self._style(), ot=vp.target)

    def _correct_l(self, searched: str | None) -> Said:
        """A negation with another location (HEL looked in the wrong place)."""
        vp = self.vp
        loc = self._location()
        if loc == searched:
            loc = None
        if loc is None:
            return self._say("negate", self._style())
        if self.name == "gestures_only" and self.rng.random() < self.p.p_silent:
            return Said("give_l", "none", l=loc, pointing=loc, style=GESTURE)
        if self.name == "vague" and self.rng.random() < self.p.p_vague:
            return self._say("negate", "vague_l", l=loc, pointing=loc)
        if self.name == "over_informative" and self.rng.random() < self.p.p_both:
            return self._say("negate", "over_informative", ot=vp.target, l=loc, pointing=loc)
        style = self._style()
        da = "reply_n" if style is not None else self.vp._da("negate")
        return Said("negate", da, l=loc, pointing=self._point(loc), style=style)

    def _self_correct(self) -> Said:
        self.corrected = True
        return self._say("negate", "self_correct", ot=self.vp.target, wrong=self.wrong)

    def _other_colour(self) -> str:
        vp = self.vp
        kind = vp.task.kind_of(vp.target)
        same = [o.name for o in vp.task.objects_of_kind(kind) if o.name != vp.target]
        others = same or [o for o in vp.task.object_names if o != vp.target]
        return self.rng.choice(others)

    def _change_mind(self) -> Said:
        vp = self.vp
        self.changed = True
        new = self.rng.choice([o for o in vp.task.object_names if o != vp.target])
        vp.change_target(new)
        return self._say("give_ot", "change", ot=new)

    def _lacking(self) -> Said:
        """What HEL still lacks: O_T as meant, then a live location; else an acknowledgement."""
        if self.said_ot != self.vp.target:
            return self._give_ot()
        if self.said_l is None:
            return self._give_l()
        return self._say("acknowledge", self._style())

    def _repeat(self) -> Said:
        """Impatient: the request again (O_T, with the location if one is live)."""
        vp = self.vp
        if self.said_l is not None:
            return self._say("give_ot_l", "impatient", ot=vp.target, l=self.said_l)
        return self._say("give_ot", "impatient", ot=vp.target)

    def _literal(self, hel_action: str) -> Said:
        """A yes / no that answers nothing: confusion, or what it said, again."""
        vp = self.vp
        style = "confused_no" if hel_action == "negate" else "confused_yes"
        if self.rng.random() < self.p.p_confused:
            if self.rng.random() < 0.5:
                return self._say("negate", style)
            return self._say("give_ot", style, ot=vp.target)
        last = self.last
        assert last is not None
        if last.action == "give_ot_l" and last.ot is not None and last.l is not None:
            return self._say("give_ot_l", "repeat", ot=last.ot, l=last.l)
        if last.l is not None and last.ot is None:
            return self._say("give_l", "repeat", l=last.l)
        return self._say("give_ot", "repeat", ot=last.ot or vp.target)
