"""A seeded generator of realistic Find trials between two scripted humans.

Both roles are stochastic humans acting in a simulated room:

* **ELD** wants a target object; knows where it is with the task's ``knows_location_prob``,
  otherwise guesses among the locations not yet searched. ELD usually opens with the target
  type, sometimes only with a location ("can you look in the cupboard?"), describes it vaguely
  at times ("my cup"), points while naming locations, affirms, negates and corrects, and
  acknowledges what HEL says and does ("okay", "go on", "you see?": ``p_acknowledge``).
  ELD speaks every dialogue act the task allows its action, in the shares of
  :data:`~findrl.corpus.calibration.ELD_DA_SHARES` (and
  :data:`~findrl.corpus.calibration.ELD_DA_SHARES_AFTER` where HEL's previous move decides:
  "in the drawer" answers "where is it?"), not in the real corpus' counts, which lack several
  (no align, clarify or explained type; a robot meeting people must understand them all).
* **HEL** (the human helper) picks its next action from the real corpus' per-state figures
  (:mod:`findrl.corpus.calibration`), among the actions that make sense right now (it cannot
  verify a type it has not heard, negate with nothing to deny, acknowledge silence or an
  acknowledgement, ...), and acts in the world: it opens locations, takes objects out and
  shows them.

The annotation of every move, ELD's belief of HEL's knowledge of (O_T, L, O), follows from what
happened: 1 when HEL has ELD's value, 2 once ELD has seen that HEL's value is wrong (HEL
misheard the type, searches another location than ELD means, or shows another object).

Augmentation (paper §3.3) replays a trial with the same seed and *injects* a misunderstanding
at one move (HEL mishears O_T or L, or has forgotten O_T later on): the prefix is the same
trial, the rest is simulated from the corrupted state, and the moves after the injection are
marked ``augmented``. This covers the states the human data lacks.

Example::

    >>> from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
    >>> from findrl.task import load_task
    >>> cfg = SyntheticCorpusConfig(n_trials=3, seed=0, augment_ratio=0.0)
    >>> trials = generate_corpus(load_task("find_study"), cfg)
    >>> [t.success for t in trials]
    [True, True, True]
"""

from __future__ import annotations

import enum
import logging
import random
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Literal

from findrl.corpus.calibration import (
    ELD_DA_SHARES,
    ELD_DA_SHARES_AFTER,
    HEL_ACTIONS_BY_CONTEXT,
    HEL_ACTIONS_BY_STATE,
    State,
)
from findrl.corpus.grammar import UtteranceContext, UtteranceGrammar
from findrl.corpus.schema import Move, Trial, TrialSource
from findrl.task import CLOSED_KINDS, FindTask, HoAction, Speaker
from findrl.utils.progress import progress_iter

log = logging.getLogger(__name__)


class InjectionKind(enum.StrEnum):
    """Misunderstandings augmentation injects (states the human corpus lacks)."""

    mishear_ot = "mishear_ot"  # HEL takes a wrong O_T from ELD's utterance
    mishear_l = "mishear_l"  # HEL takes a wrong L from ELD's utterance
    forget_ot = "forget_ot"  # HEL has lost O_T after the start and asks again


@dataclass(frozen=True)
class Injection:
    kind: InjectionKind
    #: Index of the move at which the misunderstanding happens (an ELD give for mishear_*,
    #: a HEL move after O_T was given for forget_ot).
    at_move: int


@dataclass
class SyntheticCorpusConfig:
    """How the synthetic corpus is made (the ``corpus`` config group)."""

    n_trials: int = 100
    seed: int = 0
    #: Augmented trials per human-like trial (paper §3.3); 0 turns augmentation off.
    augment_ratio: float = 0.5
    #: A trial that has not succeeded after this many moves ends (the humans give up).
    max_moves: int = 60
    # -- ELD, the person who wants the object --
    p_open_silent: float = 0.3  # opens by approaching HEL without a word: HEL asks
    p_open_with_l: float = 0.3  # opens with a location only ("can you look in the cupboard?")
    p_open_with_both: float = 0.15  # opens with type and location, when ELD has a location in mind
    p_vague: float = 0.3  # names only the kind ("my cup")
    p_point: float = 0.55  # points while giving a location
    p_correct: float = 0.6  # a negation carries a correction
    p_silent: float = 0.3  # stays silent while HEL searches on its own
    p_unsure: float = 0.25  # "I don't know" when asked for a location ELD does not know
    #: acknowledges HEL's acknowledgement, its "not here" or its affirmation ("okay", "you
    #: see?") instead of staying silent
    p_acknowledge: float = 1.0
    # -- HEL, the human helper --
    p_mishear: float = 0.08  # a human helper mishears the type (the corpus' few state-2 cases)
    p_second_da: float = 0.25  # uses its action's second dialogue act instead of the typical one
    #: "state": HEL's choice follows the real per-state figures; "context": the per-(state,
    #: ELD action) figures first (closer turn by turn, further per state).
    hel_calibration: Literal["state", "context"] = "state"
    hel_actions_by_context: Mapping[tuple[int, int, int, str], Mapping[str, int]] = field(
        default_factory=lambda: dict(HEL_ACTIONS_BY_CONTEXT)
    )
    hel_actions_by_state: Mapping[State, Mapping[str, int]] = field(
        default_factory=lambda: dict(HEL_ACTIONS_BY_STATE)
    )
    #: ELD action -> DA shares (any positive weights; DAs the task does not allow are dropped).
    eld_das_by_action: Mapping[str, Mapping[str, float]] = field(
        default_factory=lambda: dict(ELD_DA_SHARES)
    )
    #: (HEL's previous action, ELD action) -> DA shares, used instead where given.
    eld_das_after: Mapping[tuple[str, str], Mapping[str, float]] = field(
        default_factory=lambda: dict(ELD_DA_SHARES_AFTER)
    )

    def __post_init__(self) -> None:
        if self.n_trials < 1:
            raise ValueError(f"corpus.n_trials = {self.n_trials!r}: expected at least 1")
        if self.augment_ratio < 0:
            raise ValueError(f"corpus.augment_ratio = {self.augment_ratio!r}: expected >= 0")
        if self.max_moves < 4:
            raise ValueError(f"corpus.max_moves = {self.max_moves!r}: expected at least 4")
        for name in (
            "p_open_silent",
            "p_open_with_l",
            "p_open_with_both",
            "p_vague",
            "p_point",
            "p_correct",
            "p_silent",
            "p_unsure",
            "p_acknowledge",
            "p_mishear",
            "p_second_da",
        ):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"corpus.{name} = {v!r}: expected a probability in [0, 1]")


def _weighted(rng: random.Random, counts: Mapping[str, float]) -> str:
    keys = list(counts)
    return rng.choices(keys, weights=[counts[k] for k in keys])[0]


class _TrialSimulation:
    """One trial between a scripted ELD and a scripted HEL."""

    def __init__(
        self,
        task: FindTask,
        cfg: SyntheticCorpusConfig,
        grammar: UtteranceGrammar,
        trial_id: str,
        rng: random.Random,
        injection: Injection | None,
    ) -> None:
        self.task, self.cfg, self.grammar, self.rng = task, cfg, grammar, rng
        self.injection = injection
        self.trial_id = trial_id
        locs = task.location_names
        self.placement = {o: rng.choice(locs) for o in task.object_names}
        self.target = rng.choice(task.object_names)
        self.target_loc = self.placement[self.target]
        self.eld_knows = rng.random() < task.eld_knows_location_prob
        self.moves: list[Move] = []
        # ELD's side
        self.eliminated: set[str] = set()  # locations ELD knows do not hold the target
        self.eld_loc: str | None = self.target_loc if self.eld_knows else None
        self.ot_given = self.l_given = False
        self.kind_mentioned = False
        self.found = False
        # HEL's side
        self.hel_ot: str | None = None  # object name, or a kind when ELD was vague
        self.hel_l: str | None = None
        self.hel_o: str | None = None
        self.seen: set[str] = set()  # locations whose contents HEL has seen
        self.confirmed_l: str | None = None  # HEL verified it and ELD affirmed: no need again
        # ELD's belief of HEL's knowledge, the annotation
        self.belief = [0, 0, 0]
        self._reveal: str | None = None  # the HEL action that reveals an injected error

    # -- helpers --------------------------------------------------------------------------
    def _matches_target(self, ot: str | None) -> bool:
        return ot == self.target or ot == self.task.object(self.target).kind

    def _eld_guess(self) -> str | None:
        """ELD's location in mind: the true one if known, else a guess among the unsearched."""
        if self.eld_loc is not None and self.eld_loc not in self.eliminated:
            return self.eld_loc
        candidates = [x for x in self.task.location_names if x not in self.eliminated]
        self.eld_loc = self.rng.choice(candidates) if candidates else None
        return self.eld_loc

    def _say(
        self,
        speaker: Speaker,
        action: str,
        da: str,
        *,
        ot: str | None = None,
        l: str | None = None,
        o: str | None = None,
        pointing: str | None = None,
        ho: tuple[HoAction, str] | None = None,
    ) -> Move:
        text = self.grammar.realise(
            speaker.value,
            action,
            da,
            self.rng,
            ot=ot,
            l=l,
            o=o,
            context=UtteranceContext(
                kind_mentioned=self.kind_mentioned,
                pointing=pointing is not None,
                first_move=not self.moves,
            ),
        )
        if ot is not None:
            self.kind_mentioned = True
        injected = self.injection is not None and len(self.moves) >= self.injection.at_move
        move = Move(
            speaker=speaker,
            text=text,
            da=da,
            action=action,
            belief=(0, 0, 0),
            ot=ot,
            l=l,
            o=o,
            pointing=pointing,
            ho_action=ho[0] if ho else None,
            ho_target=ho[1] if ho else None,
            augmented=injected,
        )
        self.moves.append(move)
        return move

    def _close(self, move: Move) -> None:
        move.belief = tuple(self.belief)  # type: ignore[assignment]

    def _eld_da(self, action: str) -> str:
        allowed = self.task.eld_action(action).das
        after = self.moves[-1].action if self.moves else None
        shares = self.cfg.eld_das_after.get((after, action)) if after is not None else None
        if shares is None:
            shares = self.cfg.eld_das_by_action.get(action, {})
        counts = {d: c for d, c in shares.items() if d in allowed and c > 0}
        return _weighted(self.rng, counts) if counts else allowed[0]

    def eld_acknowledge_or_wait(self) -> None:
        """ELD acknowledges what HEL just said or did, or stays silent."""
        if self.task.has("eld", "acknowledge") and self.rng.random() < self.cfg.p_acknowledge:
            self.eld_simple("acknowledge")
        else:
            self.eld_none()

    def _hel_da(self, action: str) -> str:
        das = self.task.hel_action(action).das
        return das[1] if len(das) > 1 and self.rng.random() < self.cfg.p_second_da else das[0]

    def _injected_now(self, kind: InjectionKind, said: bool = True) -> bool:
        """Whether the injection is at the move just said (or, with said=False, the next)."""
        inj = self.injection
        index = len(self.moves) - 1 if said else len(self.moves)
        return inj is not None and inj.kind is kind and index == inj.at_move

    # -- ELD ------------------------------------------------------------------------------
    def _eld_description(self) -> str:
        vague = self.rng.random() < self.cfg.p_vague and not self.ot_given
        return self.task.object(self.target).kind if vague else self.target

    def _hear_ot(self, ot: str) -> None:
        """HEL hears a type: a human helper rarely mishears; an injection always does."""
        self.ot_given = True
        heard = ot
        injected = self._injected_now(InjectionKind.mishear_ot)
        wrong = injected or self.rng.random() < self.cfg.p_mishear
        if injected:
            self._reveal = "verify_ot"  # the injected error shows at once: HEL checks its type
        if wrong:
            others = [o for o in self.task.object_names if not self._matches_target(o)]
            heard = self.rng.choice(others) if others else ot
        self.hel_ot = heard
        # A bare kind is not ELD's O_T (ELD means one object): 2. A misheard type looks
        # understood to ELD until HEL shows otherwise: 1.
        self.belief[0] = 2 if self.task.has("kind", heard) else 1
        self.belief[2] = 0
        self.hel_o = None

    def _hear_l(self, loc: str) -> None:
        self.l_given = True
        heard = loc
        if self._injected_now(InjectionKind.mishear_l):
            others = [x for x in self.task.location_names if x != loc]
            heard = self.rng.choice(others) if others else loc
        self.hel_l = heard
        self.belief[1] = 1
        self.belief[2] = 0
        self.hel_o = None
        if heard != loc:
            self._reveal = "verify_l"  # HEL goes to the wrong place

    def eld_give_ot(self, with_l: bool) -> None:
        ot = self._eld_description()
        loc = self._eld_guess() if with_l else None
        if loc is None:
            with_l = False
        action = "give_ot_l" if with_l else "give_ot"
        point = loc if with_l and self.rng.random() < self.cfg.p_point else None
        move = self._say(Speaker.ELD, action, self._eld_da(action), ot=ot, l=loc, pointing=point)
        self._hear_ot(ot)
        if with_l:
            self._hear_l(loc)  # type: ignore[arg-type]
        self._close(move)

    def eld_give_l(self) -> None:
        loc = self._eld_guess()
        if loc is None:
            self.eld_none()
            return
        point = loc if self.rng.random() < self.cfg.p_point else None
        da = self._eld_da("give_l")
        if da == "none" and point is None:
            point = loc  # a silent location move is a pure pointing gesture
        move = self._say(Speaker.ELD, "give_l", da, l=loc, pointing=point)
        self._hear_l(loc)
        self._close(move)

    def eld_simple(self, action: str, *, ot: str | None = None, l: str | None = None) -> None:
        move = self._say(
            Speaker.ELD,
            action,
            self._eld_da(action),
            ot=ot,
            l=l,
            pointing=l if l and self.rng.random() < self.cfg.p_point else None,
        )
        if ot is not None:
            self._hear_ot(ot)
        if l is not None:
            self._hear_l(l)
        self._close(move)

    def eld_none(self, unsure: bool = False) -> None:
        da = "reply_w" if unsure and self.task.has("da", "reply_w") else "none"
        self._close(self._say(Speaker.ELD, "none", da))

    def eld_open(self) -> None:
        if self.rng.random() < self.cfg.p_open_silent:
            self.eld_none()
        elif self.rng.random() < self.cfg.p_open_with_l:
            self.eld_give_l()
        else:
            both = self.rng.random() < self.cfg.p_open_with_both and self._eld_guess() is not None
            self.eld_give_ot(with_l=both)

    def eld_respond(self, hel_action: str) -> None:
        cfg, rng = self.cfg, self.rng
        if hel_action == "request_ot":
            self.eld_give_ot(with_l=rng.random() < cfg.p_open_with_both)
        elif hel_action == "request_l":
            if not self.eld_knows and rng.random() < cfg.p_unsure:
                self.eld_none(unsure=True)
            else:
                self.eld_give_l()
        elif hel_action == "verify_ot":
            shown = self.hel_ot
            if shown == self.target:
                self.belief[0] = 1
                self.eld_simple("affirm")
            else:
                self.belief[0] = 2
                self._eld_negate(correct_ot=True)
        elif hel_action == "verify_l":
            self._eld_after_location()
        elif hel_action == "verify_o":
            if self.hel_o == self.target:
                if rng.random() < cfg.p_silent / 2:
                    self.eld_none()  # has not looked yet: HEL shows it again
                else:
                    self.found = True
                    self.eld_simple("affirm")
            elif rng.random() < cfg.p_silent:
                self.eld_none()
            else:
                self._eld_negate(
                    correct_ot=not self._matches_target(self.hel_ot) or self.hel_ot != self.target
                )
        elif hel_action == "negate":
            # HEL reported the object is not where it looked: ELD offers another place, or
            # takes it in ("oh, okay") and lets HEL go on.
            if rng.random() < cfg.p_silent:
                self.eld_acknowledge_or_wait()
            else:
                self.eld_give_l()
        elif hel_action == "acknowledge":
            if not self.l_given and self._eld_guess() is not None and rng.random() < 0.5:
                self.eld_give_l()
            else:
                self.eld_acknowledge_or_wait()
        elif hel_action == "affirm":
            self.eld_acknowledge_or_wait()
        else:  # HEL waits: so does ELD
            self.eld_none()

    def _eld_after_location(self) -> None:
        """ELD reacts to HEL pointing at / opening ``hel_l``."""
        assert self.hel_l is not None
        here = self.hel_l == self.target_loc
        if self.task.location(self.hel_l).kind in CLOSED_KINDS or here:
            # HEL opened it: ELD sees whether the target is there.
            if here:
                self.belief[1] = 1
                self.confirmed_l = self.hel_l
                self.eld_simple("affirm")
                return
            self.eliminated.add(self.hel_l)
            self.belief[1] = 2
        elif self.hel_l == self._eld_guess():
            self.belief[1] = 1
            self.confirmed_l = self.hel_l
            self.eld_simple("affirm")
            return
        else:
            self.belief[1] = 2
        if self.rng.random() < self.cfg.p_silent:
            self.eld_none()
            return
        loc = self._eld_guess() if self.rng.random() < self.cfg.p_correct else None
        self._eld_negate(l=loc)

    def _eld_negate(self, *, correct_ot: bool = False, l: str | None = None) -> None:
        ot = None
        if correct_ot and self.rng.random() < self.cfg.p_correct:
            ot = self.target  # "no, the red one"
        move = self._say(
            Speaker.ELD,
            "negate",
            self._eld_da("negate"),
            ot=ot,
            l=l,
            pointing=l if l and self.rng.random() < self.cfg.p_point else None,
        )
        if ot is not None:
            self.hel_ot = ot
            self.belief[0] = 1
            self.belief[2] = 0
            self.hel_o = None
        if l is not None:
            self._hear_l(l)
        self._close(move)

    # -- HEL ------------------------------------------------------------------------------
    def _hel_knows_absent(self) -> bool:
        """HEL has looked into its location and the wanted type is not there."""
        if self.hel_l is None or self.hel_l not in self.seen or self.hel_ot is None:
            return False
        here = [o for o, loc in self.placement.items() if loc == self.hel_l]
        return not any(o == self.hel_ot or self.task.object(o).kind == self.hel_ot for o in here)

    def _hel_feasible(self, action: str) -> bool:
        last = self.moves[-1]
        if action == "verify_ot":
            return self.hel_ot is not None
        if action == "verify_l":
            # a human helper does not check again a place ELD has just confirmed
            return self.hel_l is None or self.hel_l != self.confirmed_l
        if action == "verify_o":
            return self.hel_ot is not None and self._verify_o_location(pick=False) is not None
        if action == "acknowledge":
            # something to acknowledge; never an acknowledgement ("okay" - "okay" - ...)
            return last.action not in ("none", "acknowledge")
        if action == "affirm":
            return last.da in ("query_yn", "check")
        if action == "negate":
            searched = len(self.moves) > 1 and self.moves[-2].action in ("verify_l", "verify_o")
            return self._hel_knows_absent() or searched or last.da in ("query_yn", "check")
        return self.task.has("hel", action)

    def _hel_pick_location(self) -> str:
        unseen = [x for x in self.task.location_names if x not in self.seen]
        return self.rng.choice(unseen or list(self.task.location_names))

    def _verify_o_location(self, pick: bool) -> str | None:
        """Where HEL takes an object out: its location, else a new one that holds something."""
        occupied = set(self.placement.values())
        if self.hel_l is not None and self.hel_l in occupied and not self._hel_knows_absent():
            return self.hel_l
        pool = [x for x in self.task.location_names if x in occupied and x != self.hel_l]
        unseen = [x for x in pool if x not in self.seen]
        pool = unseen or pool
        if not pool:
            return None
        return self.rng.choice(pool) if pick else pool[0]

    def _hel_fallback(self) -> str:
        """A plain helper's rule for states the real table does not list."""
        ot, l, o = self.belief
        if ot == 0:
            return "request_ot"
        if ot == 2:
            return "verify_ot" if self.hel_ot is not None else "request_ot"
        if l == 0:
            return "request_l" if self.rng.random() < 0.6 else "verify_l"
        if l == 2 or o == 0 or o == 2:
            return "verify_o" if self._hel_feasible("verify_o") and l != 2 else "verify_l"
        return "acknowledge"

    def hel_choose(self) -> str:
        if self._injected_now(InjectionKind.forget_ot, said=False):
            return "request_ot"
        if self._reveal is not None:
            action, self._reveal = self._reveal, None
            return action
        state = tuple(self.belief)
        tables = [self.cfg.hel_actions_by_state.get(state, {})]  # type: ignore[call-overload]
        if self.cfg.hel_calibration == "context":
            ctx = (*state, self.moves[-1].action)
            tables.insert(0, self.cfg.hel_actions_by_context.get(ctx, {}))  # type: ignore[arg-type]
        for counts in tables:
            feasible = {a: c for a, c in counts.items() if self._hel_feasible(a)}
            if feasible:
                return _weighted(self.rng, feasible)
        return self._hel_fallback()

    def hel_act(self, action: str) -> None:
        da = self._hel_da(action)
        if action == "request_ot":
            if self.ot_given:  # HEL asks again: ELD now believes HEL does not know O_T
                self.hel_ot = None
                self.belief[0] = 0
            self._close(self._say(Speaker.HEL, action, da))
        elif action == "request_l":
            self._close(self._say(Speaker.HEL, action, da))
        elif action == "verify_ot":
            assert self.hel_ot is not None
            held = self._an_object_like(self.hel_ot)
            self._close(
                self._say(
                    Speaker.HEL, action, da, ot=self.hel_ot, o=held, ho=(HoAction.hold_up, held)
                )
            )
        elif action == "verify_l":
            if self.hel_l is None or self.hel_l in self.eliminated or self._hel_knows_absent():
                self.hel_l = self._hel_pick_location()
                self.hel_o = None
                self.belief[2] = 0
            loc = self.hel_l
            assert loc is not None
            ho = HoAction.open if self.task.location(loc).kind in CLOSED_KINDS else HoAction.touch
            self.seen.add(loc)
            self.belief[1] = 1 if loc == self._eld_guess() else 2
            self._close(self._say(Speaker.HEL, action, da, l=loc, pointing=loc, ho=(ho, loc)))
        elif action == "verify_o":
            loc = self._verify_o_location(pick=True)
            assert loc is not None and self.hel_ot is not None
            if loc != self.hel_l:
                self.hel_l, self.hel_o = loc, None
            self.seen.add(loc)
            obj = self._take_out(loc)
            self.hel_o = obj
            if obj == self.target:
                self.belief[2] = 1
            elif self.hel_ot != self.target:
                # what HEL shows reveals that its type is not ELD's: the O_T slot is wrong
                self.belief[0], self.belief[2] = 2, 0
            else:
                self.belief[2] = 2  # the right type in mind, another object in hand
            self._close(
                self._say(
                    Speaker.HEL,
                    action,
                    da,
                    ot=self.hel_ot,
                    l=loc,
                    o=obj,
                    ho=(HoAction.take_out_show, obj),
                )
            )
        elif action == "negate":
            if self._hel_knows_absent() and self.hel_l is not None:
                self.eliminated.add(self.hel_l)
                self._close(self._say(Speaker.HEL, action, da, l=self.hel_l))
                self.hel_l, self.hel_o = None, None
                self.belief[1] = self.belief[2] = 0
                self.moves[-1].belief = tuple(self.belief)  # type: ignore[assignment]
            else:
                self._close(self._say(Speaker.HEL, action, da))
        else:  # acknowledge, affirm, none
            self._close(self._say(Speaker.HEL, action, da))

    def _an_object_like(self, ot: str) -> str:
        if self.task.has("object", ot):
            return ot
        return self.rng.choice([o.name for o in self.task.objects_of_kind(ot)])

    def _take_out(self, loc: str) -> str:
        """The object HEL takes out of ``loc``: one of the wanted type if there is one."""
        here = [o for o, x in self.placement.items() if x == loc]
        shown = {m.o for m in self.moves if m.action == "verify_o" and m.l == loc}
        assert self.hel_ot is not None
        kind = (
            self.task.object(self.hel_ot).kind
            if self.task.has("object", self.hel_ot)
            else self.hel_ot
        )
        exact = [o for o in here if o == self.hel_ot]
        same_kind = [o for o in here if self.task.object(o).kind == kind]
        for pool in (
            exact,
            [o for o in same_kind if o not in shown],
            same_kind,
            [o for o in here if o not in shown],
            here,
        ):
            if pool:
                return self.rng.choice(pool)
        raise AssertionError("verify_o on an empty location is not feasible")

    # -- the trial ------------------------------------------------------------------------
    def run(self) -> Trial:
        self.eld_open()
        while len(self.moves) < self.cfg.max_moves:
            action = self.hel_choose()
            self.hel_act(action)
            if self.found:
                break
            self.eld_respond(action)
            if self.found:
                # HEL closes the trial: hands the object over or acknowledges.
                self.hel_act(self.hel_choose())
                break
        return Trial(
            id=self.trial_id,
            task=self.task.name,
            placement=dict(self.placement),
            target=self.target,
            eld_knows_location=self.eld_knows,
            moves=self.moves,
            source=TrialSource.synthetic,
            augmented=self.injection is not None,
        )


def _trial_rng(seed: int, index: int) -> random.Random:
    # string seeds are hashed with SHA-512: stable across runs, processes and platforms
    return random.Random(f"findrl-corpus-{seed}-{index}")


def simulate_trial(
    task: FindTask,
    cfg: SyntheticCorpusConfig,
    index: int,
    injection: Injection | None = None,
    grammar: UtteranceGrammar | None = None,
) -> Trial:
    """The ``index``-th trial of the corpus of ``cfg.seed``, optionally with an injection."""
    suffix = "" if injection is None else f"-aug-{injection.kind.value}-{injection.at_move}"
    sim = _TrialSimulation(
        task,
        cfg,
        grammar or UtteranceGrammar(task),
        f"{task.name}-{cfg.seed}-{index:05d}{suffix}",
        _trial_rng(cfg.seed, index),
        injection,
    )
    return sim.run()


def injection_points(trial: Trial) -> list[Injection]:
    """Where a misunderstanding can be injected into ``trial``."""
    out: list[Injection] = []
    ot_given = False
    for i, m in enumerate(trial.moves):
        if m.speaker is Speaker.ELD and m.action in ("give_ot", "give_ot_l"):
            out.append(Injection(InjectionKind.mishear_ot, i))
            ot_given = True
        if m.speaker is Speaker.ELD and m.action in ("give_l", "give_ot_l"):
            out.append(Injection(InjectionKind.mishear_l, i))
        if m.speaker is Speaker.HEL and ot_given and i > 1:
            out.append(Injection(InjectionKind.forget_ot, i))
    return out


def iter_corpus(task: FindTask, cfg: SyntheticCorpusConfig) -> Iterator[Trial]:
    """Stream the corpus: human-like trials, each followed by its augmented variants."""
    grammar = UtteranceGrammar(task)
    aug_rng = random.Random(f"findrl-augment-{cfg.seed}")
    owed = 0.0
    for i in progress_iter(range(cfg.n_trials), "corpus", "trial"):
        trial = simulate_trial(task, cfg, i, grammar=grammar)
        yield trial
        owed += cfg.augment_ratio
        points = injection_points(trial)
        while owed >= 1.0 and points:
            owed -= 1.0
            inj = points.pop(aug_rng.randrange(len(points)))
            yield simulate_trial(task, cfg, i, inj, grammar=grammar)


def generate_corpus(task: FindTask, cfg: SyntheticCorpusConfig) -> list[Trial]:
    """The whole synthetic corpus for ``cfg`` (same seed, same corpus, byte for byte)."""
    trials = list(iter_corpus(task, cfg))
    log.info(
        "generated %d trials (%d augmented) for task %s, seed %d",
        len(trials),
        sum(t.augmented for t in trials),
        task.name,
        cfg.seed,
    )
    return trials
