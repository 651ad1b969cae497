"""The robot's side of one interactive trial: what HEL believes, and the observation it acts on.

In :class:`~findrl.envs.FindEnv` the world knows ELD's target, so HEL's state (0 undetermined,
1 matches ELD's, 2 differs) can be computed. A robot facing a person cannot know whether it
misheard until the person objects: :class:`TrialTracker` keeps the *realistic* observation of
DESIGN §1 (the env's ``observation=realistic``): a slot is 1 once HEL has a value for it and 2
once ELD has rejected that value (negated HEL's verification), until ELD gives a new one.

The tracker also plays HEL's part of the world the way the env does: where HEL looks when it
has no usable location (a location not searched yet), which object it takes out (one of the
believed type, else of its kind, else any), and what HEL's "not here" eliminates. What a
negation rejects is read from the move it answers (the env reads it from the hidden target):

* after ``verify_l``: the location (L = 2; it is crossed off),
* after ``verify_o``: the object shown (O = 2); if it was exactly the believed O_T, that O_T
  was wrong (O_T = 2), otherwise the believed O_T is not at this location (crossed off).

Example::

    t = TrialTracker(task, placement={"red_cup": "drawer", ...}, seed=0)
    t.eld_move("give_ot", "instruct", ot="red_cup")
    t.state
    # -> (1, 0, 0)
    t.hel_move("verify_o")   # no location yet: HEL looks somewhere not searched
    # -> HelMoveResult(action='verify_o', l='shelf', o='green_ball', ...)
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass, field

import torch

from findrl.envs.observation import encode_observation
from findrl.task import EldAction, FindTask, HelAction

__all__ = ["HelMoveResult", "TrialTracker"]

_GIVES_OT = frozenset({"give_ot", "give_ot_l"})
_GIVES_L = frozenset({"give_l", "give_ot_l"})


@dataclass(frozen=True)
class HelMoveResult:
    """What one HEL move did in the world (the execution module acts it out)."""

    action: str
    da: str
    #: The object type HEL speaks of (an object or a bare kind name), if any.
    ot: str | None
    #: The location the move concerns (points at / opens / takes out of), if any.
    l: str | None
    #: The object HEL took out and shows (``verify_o``), if any.
    o: str | None
    #: HEL's "not here": the believed object is not at the location HEL searched.
    not_here: bool = False


@dataclass
class TrialTracker:
    """HEL's beliefs during one trial, from perceived ELD moves and HEL's own moves."""

    task: FindTask
    #: object -> location, as the robot finds them when it looks (the simulated room's).
    placement: Mapping[str, str]
    seed: int = 0
    hel_ot: str | None = None
    hel_loc: str | None = None
    hel_shown: str | None = None
    rejected: list[bool] = field(default_factory=lambda: [False, False, False])
    ot_given: bool = False
    l_given: bool = False
    eld_action: str = "none"
    eld_da: str = "none"
    searched: set[str] = field(default_factory=set)
    eliminated: set[str] = field(default_factory=set)
    shown: set[str] = field(default_factory=set)
    last_hel: HelMoveResult | None = None

    def __post_init__(self) -> None:
        for obj, loc in self.placement.items():
            if not self.task.has("object", obj) or not self.task.has("location", loc):
                raise ValueError(
                    f"placement[{obj!r}] = {loc!r}: objects must be one of "
                    f"{self.task.object_names} and locations one of {self.task.location_names}"
                )
        self._rng = random.Random(self.seed)

    # -- what HEL observes ------------------------------------------------------------------
    @property
    def state(self) -> tuple[int, int, int]:
        """HEL's (O_T, L, O): 0 undetermined, 1 has a value, 2 ELD rejected the value."""
        values = (self.hel_ot, self.hel_loc, self.hel_shown)
        return tuple(  # type: ignore[return-value]
            0 if v is None else 2 if rej else 1
            for v, rej in zip(values, self.rejected, strict=True)
        )

    def action_mask(self, pairs: list[tuple[str, str]]) -> torch.Tensor:
        """The paper's preconditions over HEL's (action, DA) pairs: O_T / L uttered by ELD."""
        given = {"ot": self.ot_given, "l": self.l_given}
        return torch.tensor(
            [all(given[r] for r in self.task.hel_action(a).requires) for a, _ in pairs]
        )

    def observation(self, pairs: list[tuple[str, str]]) -> dict[str, torch.Tensor]:
        """The policy's inputs, batch of one: the env's observation keys."""
        hel_state = torch.tensor([self.state])
        ea = torch.tensor([int(EldAction[self.eld_action])])
        da = torch.tensor([self.task.da_index(self.eld_da)])
        return {
            "observation": encode_observation(hel_state, ea, da, len(self.task.dialogue_acts)),
            "hel_state": hel_state,
            "eld_move": torch.stack([ea, da], -1),
            "action_mask": self.action_mask(pairs).unsqueeze(0),
        }

    # -- moves ------------------------------------------------------------------------------
    def eld_move(
        self, action: str, da: str, *, ot: str | None = None, l: str | None = None
    ) -> None:
        """Apply ELD's (perceived) move: what it gives, rejects or accepts."""
        if action not in self.task.eld_action_names:
            raise ValueError(f"ELD action {action!r}: allowed {self.task.eld_action_names}")
        gives_ot, gives_l = action in _GIVES_OT, action in _GIVES_L
        if (gives_ot and ot is None) or (gives_l and l is None):
            raise ValueError(f"ELD action {action!r} needs its slot values (ot={ot!r}, l={l!r})")
        last = self.last_hel
        if action == "negate" and last is not None:
            self._rejects(last)
        if gives_ot:
            self.hel_ot, self.rejected[0], self.ot_given = ot, False, True
        if gives_l:
            assert l is not None
            self.hel_loc, self.rejected[1], self.l_given = l, False, True
            self.eliminated.discard(l)  # ELD insists: look there again
        if gives_ot or gives_l:
            self.hel_shown, self.rejected[2] = None, False
        self.eld_action, self.eld_da = action, da

    def _rejects(self, last: HelMoveResult) -> None:
        if last.action == "verify_ot":
            self.rejected[0] = True
        elif last.action == "verify_l" and last.l is not None:
            self.rejected[1] = True
            self.eliminated.add(last.l)
        elif last.action == "verify_o" and last.o is not None:
            self.rejected[2] = True
            if last.o == self.hel_ot:  # the believed object itself is not the one
                self.rejected[0] = True
            elif last.l is not None:  # the believed object is not at this location
                self.eliminated.add(last.l)
        elif last.action == "verify_o" and last.l is not None:  # HEL found the place empty
            self.eliminated.add(last.l)

    def hel_move(self, action: str, da: str) -> HelMoveResult:
        """Apply HEL's move to the world (as the env does) and return what it did."""
        act = HelAction[action]
        if act is HelAction.request_ot:
            self.hel_ot = None
        elif act is HelAction.request_l:
            self.hel_loc = None
        loc, obj, not_here = None, None, False
        if act in (HelAction.verify_l, HelAction.verify_o):
            loc = self._usable_location()
            if loc != self.hel_loc:  # a new location is not known to be wrong yet
                self.rejected[1] = False
            self.hel_loc = loc
            self.searched.add(loc)
            if act is HelAction.verify_o:
                obj = self._take_out(loc)
                self.hel_shown, self.rejected[2] = obj, False
                if obj is not None:
                    self.shown.add(obj)
        elif act is HelAction.negate and self._believed_absent():
            # "it's not here": HEL has looked at its location and the object is not there
            loc, not_here = self.hel_loc, True
            assert loc is not None
            self.eliminated.add(loc)
            self.hel_loc, self.hel_shown = None, None
        spoken_ot = self.hel_ot if act in (HelAction.verify_ot, HelAction.verify_o) else None
        result = HelMoveResult(action, da, spoken_ot, loc, obj, not_here)
        self.last_hel = result
        return result

    def _usable_location(self) -> str:
        loc = self.hel_loc
        if loc is not None and loc not in self.eliminated:
            return loc
        names = self.task.location_names
        fresh = [x for x in names if x not in self.searched and x not in self.eliminated]
        open_ = [x for x in names if x not in self.eliminated]
        return self._rng.choice(fresh or open_ or list(names))

    def _take_out(self, loc: str) -> str | None:
        here = [o for o, at in sorted(self.placement.items()) if at == loc]
        if not here:
            return None
        ot = self.hel_ot
        kind = self.task.kind_of(ot) if ot is not None else None

        def score(o: str) -> tuple[int, int, float]:
            exact = int(o == ot)
            same_kind = int(kind is not None and self.task.object(o).kind == kind)
            return (exact, same_kind, float(o not in self.shown) + self._rng.random())

        return max(here, key=score)

    def _believed_absent(self) -> bool:
        loc, ot = self.hel_loc, self.hel_ot
        if loc is None or ot is None or loc not in self.searched:
            return False
        here = [o for o, at in self.placement.items() if at == loc]
        if self.task.has("object", ot):
            return ot not in here
        return not any(self.task.object(o).kind == ot for o in here)
