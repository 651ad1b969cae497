"""The personas as a batched user model of :class:`~findrl.envs.FindEnv` (``FindEnv(user=...)``).

:class:`PersonaUser` answers each HEL move from the TRUE world state (the env's packed
``state``, see :class:`~findrl.envs.find_env.Col`) with what the neural simulator returns
(ELD's action, a DA the task allows for it, ELD's beliefs of HEL's O_T, L and O) plus what ELD
NAMES (the object HEL takes as O_T and the location it takes as L, which may be wrong), a
changed target and whether ELD gives up (:class:`EldAnswer`). Every part is a tensor operation
over the batch, its draws from the env's generator (a seeded env repeats exactly).

The answer is first the rational ELD's (see :mod:`findrl.participants.personas`), as one
:class:`Answer` kind a row; the persona's rules then change the kinds and what is named. A
kind fixes ELD's action and DA (:meth:`PersonaUser.bind` resolves them against the task).

Persona memory that the state lacks lives in one column the env adds after its own
(``env.state_dim`` grows by :attr:`PersonaUser.memory_cols`): wrong_then_corrects' "named the
wrong colour" flag, changes_mind's turn of change.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from findrl.envs.find_env import N_COLS, Col
from findrl.participants.personas import (
    ChangesMind,
    GesturesOnly,
    Impatient,
    LiteralMinded,
    OverInformative,
    Persona,
    Terse,
    Uncertain,
    Vague,
    WrongThenCorrects,
)
from findrl.task import EldAction, FindTask, HelAction

if TYPE_CHECKING:
    from findrl.envs.find_env import FindEnv


class Answer(enum.IntEnum):
    """What ELD does, before it is an (action, DA): the kinds of :class:`PersonaUser`."""

    silent = 0  # none: waits
    unsure = 1  # none, "I don't know" / "I'm not sure" (reply_w)
    give_ot = 2  # names O_T
    give_l = 3  # names L
    point = 4  # points at L without a word (give_l, DA none)
    give_both = 5  # names O_T and L, pointing (give_ot_l)
    affirm = 6
    negate = 7  # a bare "no"
    negate_ot = 8  # "no, the red one": negates and names O_T again
    negate_l = 9  # "no, in the cabinet": negates and names another location
    confused = 10  # "what do you mean, no?" (a clarify/query DA)
    not_yet = 11  # "I haven't told you yet": names O_T (explain)


_NAMES_OT = {Answer.give_ot, Answer.give_both, Answer.negate_ot, Answer.not_yet}
_NAMES_L = {Answer.give_l, Answer.point, Answer.give_both, Answer.negate_l}
# (ELD action, the DAs preferred for it, first that the task allows; else its typical DA)
_REALISED: dict[Answer, tuple[EldAction, tuple[str, ...]]] = {
    Answer.silent: (EldAction.none, ("none",)),
    Answer.unsure: (EldAction.none, ("reply_w",)),
    Answer.give_ot: (EldAction.give_ot, ()),
    Answer.give_l: (EldAction.give_l, ()),
    Answer.point: (EldAction.give_l, ("none",)),
    Answer.give_both: (EldAction.give_ot_l, ()),
    Answer.affirm: (EldAction.affirm, ()),
    Answer.negate: (EldAction.negate, ()),
    Answer.negate_ot: (EldAction.negate, ("instruct",)),
    Answer.negate_l: (EldAction.negate, ("instruct",)),
    Answer.confused: (EldAction.negate, ("clarify", "query_w")),
    Answer.not_yet: (EldAction.give_ot, ("explain",)),
}
_GIVES = (EldAction.give_ot, EldAction.give_l, EldAction.give_ot_l)


@dataclass
class EldAnswer:
    """ELD's answer to one HEL move in each row (what :meth:`FindEnv._ground_eld` applies).

    ``ot``/``loc``: the object / location HEL takes from ELD's words (-1: ELD names none);
    ``intended``: the location ELD has in mind after the move (-1: none); ``target``: ELD's new
    target (-1: unchanged); ``quit``: ELD gives up (the episode ends as a failure)."""

    action: torch.Tensor
    da: torch.Tensor
    beliefs: list[torch.Tensor]
    ot: torch.Tensor
    loc: torch.Tensor
    intended: torch.Tensor
    target: torch.Tensor
    quit: torch.Tensor


def _match(x: torch.Tensor, ref: torch.Tensor) -> torch.Tensor:
    """ELD's belief of a HEL value: 0 undetermined (-1), 1 ``ref``, 2 another."""
    known = x >= 0
    return known.long() + (known & (x != ref))


def _pick(candidates: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """Per row, a uniform choice among the True columns of ``candidates`` (any column where a
    row has none): a candidate's ``1 + u`` beats every other column's ``u``."""
    return (candidates.float() + u).argmax(1)


class PersonaUser:
    """A persona as FindEnv's user model (see the module docstring). Build it with the
    persona, pass it as ``FindEnv(..., user=PersonaUser(persona))``; the env calls
    :meth:`bind` once, :meth:`open` for new episodes and :meth:`respond` each step."""

    #: Extra state columns the env keeps for this user (persona memory, see the module).
    memory_cols = 1

    def __init__(self, persona: Persona) -> None:
        self.persona = persona
        self.knows_location_prob = persona.knows_location_prob
        self._env: FindEnv | None = None

    def __repr__(self) -> str:
        return f"PersonaUser({self.persona!r})"

    # -- tables ---------------------------------------------------------------------------
    def bind(self, env: FindEnv, memory_at: int) -> None:
        """Resolve each answer kind's (action, DA) against ``env``'s task; remember where the
        persona's memory column is (``memory_at``) and the env (its generator, its views)."""
        task: FindTask = env.task
        if self._env is not None and self._env is not env:
            raise ValueError("a PersonaUser answers in one env: make one for each env")
        self._env, self._memory_at = env, memory_at
        missing = [a.name for a in EldAction if not task.has("eld", a.name)]
        if missing:
            raise ValueError(
                f"task '{task.name}' lacks ELD actions {missing}: a persona needs all of "
                f"{[a.name for a in EldAction]}"
            )
        nod = isinstance(self.persona, GesturesOnly)
        action, da = [], []
        for kind in Answer:
            act, prefer = _REALISED[kind]
            if nod and kind in (Answer.affirm, Answer.negate):
                prefer = ("none",)  # a nod or a head shake, where the task has it
            allowed = task.eld_action(act.name).das
            name = next((d for d in prefer if d in allowed), allowed[0])
            action.append(int(act))
            da.append(task.da_index(name))
        self._action, self._da = torch.tensor(action), torch.tensor(da)
        self._names_ot = torch.tensor([k in _NAMES_OT for k in Answer])
        self._names_l = torch.tensor([k in _NAMES_L for k in Answer])
        kind_of = env._kind_of
        self._same_kind = kind_of.unsqueeze(1) == kind_of.unsqueeze(0)  # (object, object)
        other = ~torch.eye(env.n_obj, dtype=torch.bool)
        colour = self._same_kind & other
        # another colour of the target's kind, else any other object
        self._wrong_of = torch.where(colour.any(1, keepdim=True), colour, other)
        self._gives = torch.zeros(len(EldAction), dtype=torch.bool)
        self._gives[list(_GIVES)] = True

    # -- answers --------------------------------------------------------------------------
    def open(self, state: torch.Tensor) -> EldAnswer:
        """ELD's opening move in new episodes (``state``: the new rows, world drawn): says
        what it wants, O_T (and L for over_informative); initialises the persona's memory."""
        n = state.shape[0]
        none = torch.zeros(n, dtype=torch.long)
        return self._answer(state, none, none.bool(), opening=True)

    def respond(
        self, state: torch.Tensor, hel_action: torch.Tensor, not_here: torch.Tensor
    ) -> EldAnswer:
        """ELD's answer to HEL's move (``hel_action``, by :class:`HelAction`; ``not_here``:
        HEL's negation says its type is not where it looked), ``state`` after HEL's move."""
        return self._answer(state, hel_action, not_here, opening=False)

    def _answer(
        self, state: torch.Tensor, act: torch.Tensor, not_here: torch.Tensor, opening: bool
    ) -> EldAnswer:
        env, p = self._env, self.persona
        assert env is not None, "PersonaUser.bind was not called (pass it to FindEnv)"
        n = state.shape[0]
        c = state[:, :N_COLS].long()
        target, target_loc = c[:, Col.TARGET], c[:, Col.TARGET_LOC]
        knows, intended = c[:, Col.ELD_KNOWS] != 0, c[:, Col.INTENDED]
        hel_ot, hel_loc, hel_shown = c[:, Col.HEL_OT], c[:, Col.HEL_LOC], c[:, Col.HEL_SHOWN]
        ot_given, l_given = c[:, Col.OT_GIVEN] != 0, c[:, Col.L_GIVEN] != 0
        turn = c[:, Col.TURN] + 1  # the turn this answer ends
        memory = state[:, self._memory_at].long()
        u = env._rand(n, 6)  # the persona's coins, one column each
        u_obj, u_loc = env._rand(n, env.n_obj), env._rand(n, env.n_loc)
        vot, vl, vo = (act == a for a in (HelAction.verify_ot, HelAction.verify_l,
                                          HelAction.verify_o))  # fmt: skip
        yes_no = (act == HelAction.affirm) | ((act == HelAction.negate) & ~not_here)

        # -- the rational ELD ------------------------------------------------------------
        lacks_ot, lacks_l = ~ot_given | (hel_ot < 0), hel_loc < 0
        A = Answer
        kind = torch.where(lacks_ot, A.give_ot, torch.where(lacks_l, A.give_l, A.silent))
        kind = torch.where(act == HelAction.request_ot, A.give_ot, kind)
        kind = torch.where(act == HelAction.request_l, A.give_l, kind)
        kind = torch.where(vot, torch.where(hel_ot == target, A.affirm, A.negate_ot), kind)
        kind = torch.where(vl, torch.where(hel_loc == target_loc, A.affirm, A.negate_l), kind)
        vo_kind = torch.where(hel_ot != target, A.negate_ot, A.negate_l)
        kind = torch.where(vo, torch.where(hel_shown == target, A.affirm, vo_kind), kind)
        kind = torch.where(not_here, A.give_l, kind)
        # a location HEL has just looked at and found wrong is not named again
        exclude = torch.where((vl | vo) & (hel_loc != target_loc), hel_loc, -1)
        keep_loc = torch.zeros(n, dtype=torch.bool)  # names L as HEL has it (a repeat)
        wrong_guess = torch.zeros(n, dtype=torch.bool)  # a guess avoids the target's place
        change = torch.zeros(n, dtype=torch.bool)
        wrong_ot = torch.zeros(n, dtype=torch.bool)  # names another colour
        vague_ot = torch.zeros(n, dtype=torch.bool)  # names the kind only

        # -- the persona's rules ----------------------------------------------------------
        if isinstance(p, Terse):  # a bare "no": no correction in the same breath
            kind = torch.where((kind == A.negate_ot) | (kind == A.negate_l), A.negate, kind)
        elif isinstance(p, OverInformative):
            one = (kind == A.give_ot) | (kind == A.give_l)
            kind = torch.where(one & (u[:, 0] < p.p_both), A.give_both, kind)
        elif isinstance(p, Vague):
            vague_ot = u[:, 0] < p.p_vague
        elif isinstance(p, GesturesOnly):
            kind = torch.where((kind == A.give_l) & (u[:, 0] < p.p_silent), A.point, kind)
        elif isinstance(p, Uncertain):
            asked = (act == HelAction.request_l) & ~knows & (u[:, 0] < p.p_unsure)
            kind = torch.where(asked | (vl & (u[:, 1] < p.p_unsure)), A.unsure, kind)
            wrong_guess = ~knows & (u[:, 2] < p.p_wrong_guess)
        elif isinstance(p, Impatient):
            idle = (act == HelAction.none) | (act == HelAction.acknowledge) | yes_no
            kind = torch.where(idle, A.give_ot, kind)  # "I said: the red cup!"
        elif isinstance(p, LiteralMinded):
            after_give = yes_no & self._gives.index_select(0, c[:, Col.ELD_ACTION])
            prev = c[:, Col.ELD_ACTION]
            repeat = torch.where(
                prev == EldAction.give_ot,
                A.give_ot,
                torch.where(prev == EldAction.give_l, A.give_l, A.give_both),
            )
            kind = torch.where(
                after_give, torch.where(u[:, 0] < p.p_confused, A.confused, repeat), kind
            )
            keep_loc = after_give
            untold = (vot | vl | vo) & ~ot_given & ~l_given
            kind = torch.where(untold, A.not_yet, kind)
            if opening:  # approaches HEL without a word
                kind = torch.where(u[:, 1] < p.p_open_silent, A.silent, kind)
        elif isinstance(p, WrongThenCorrects):
            # the move after a wrong naming: "no wait, the red one" (not when HEL succeeds)
            fix = (memory == 1) & (u[:, 0] < p.p_self_correct) & (kind != A.affirm)
            kind = torch.where(fix, A.give_ot, kind)
            names = self._names_ot.index_select(0, kind)
            wrong_ot = names & ~ot_given & (u[:, 1] < p.p_wrong)
            memory = wrong_ot.long()  # remembered for the next move only
        elif isinstance(p, ChangesMind):
            if opening:
                span = p.max_turn - p.min_turn + 1
                at = p.min_turn + (u[:, 0] * span).long().clamp_max(span - 1)
                memory = torch.where(u[:, 1] < p.p_change, at, 0)
            elif env.n_obj > 1:  # with one object there is nothing else to want
                shown = vo & (hel_shown == target) & (turn >= p.min_turn)
                change = (memory > 0) & ((turn >= memory) | shown)
                kind = torch.where(change, A.give_ot, kind)
                memory = torch.where(change, 0, memory)

        # -- what ELD names ----------------------------------------------------------------
        new_target = target
        if isinstance(p, ChangesMind) and env.n_obj > 1 and bool(change.any()):
            shift = 1 + (u[:, 2] * (env.n_obj - 1)).long().clamp_max(env.n_obj - 2)
            new_target = torch.where(change, (target + shift) % env.n_obj, target)
            placement = state[:, env._placement_at : env._placement_at + env.n_obj].long()
            target_loc = placement.gather(1, new_target.unsqueeze(1)).squeeze(1)
            intended = torch.where(change, torch.where(knows, target_loc, -1), intended)
        names_ot = self._names_ot.index_select(0, kind)
        names_l = self._names_l.index_select(0, kind)
        ot = new_target
        if bool(wrong_ot.any()):
            ot = torch.where(wrong_ot, _pick(self._wrong_of.index_select(0, target), u_obj), ot)
        if bool(vague_ot.any()):
            # HEL takes one object of the kind; a correction skips the rejected one
            cand = self._same_kind.index_select(0, target)
            rejected = (kind == A.negate_ot) & (hel_ot >= 0)
            skip = _one_hot(hel_ot.clamp_min(0), env.n_obj) & rejected.unsqueeze(1)
            left = cand & ~skip
            cand = torch.where(left.any(1, keepdim=True), left, cand)
            ot = torch.where(vague_ot, _pick(cand, u_obj), ot)
        ot = torch.where(names_ot, ot, -1)
        loc = torch.full_like(hel_loc, -1)
        rows = names_l.nonzero().squeeze(1)  # the rows that name a location (a few)
        if rows.numel():
            of = (intended, target_loc, knows, exclude, wrong_guess, u_loc)
            guess = self._mind(state.index_select(0, rows), *(x.index_select(0, rows) for x in of))
            kept = hel_loc.index_select(0, rows)
            keep = keep_loc.index_select(0, rows) & (kept >= 0)
            loc.index_copy_(0, rows, torch.where(keep, kept, guess))
        intended = torch.where(names_l, loc, intended)
        success = (kind == A.affirm) & vo & (hel_shown == new_target)
        quit = torch.zeros(n, dtype=torch.bool)
        if isinstance(p, Impatient) and not opening:
            quit = (turn >= p.patience) & ~success
            kind = torch.where(quit, A.silent, kind)
            ot, loc = torch.where(quit, -1, ot), torch.where(quit, -1, loc)
        state[:, self._memory_at] = memory.to(state.dtype)
        # ELD's beliefs of what HEL now has, from the true state (ELD cannot know a mishearing)
        names = (ot >= 0) | (loc >= 0)
        beliefs = [
            _match(torch.where(ot >= 0, ot, hel_ot), new_target),
            _match(torch.where(loc >= 0, loc, hel_loc), intended),
            _match(torch.where(names, -1, hel_shown), new_target),
        ]
        return EldAnswer(
            action=self._action.index_select(0, kind),
            da=self._da.index_select(0, kind),
            beliefs=beliefs,
            ot=ot,
            loc=loc,
            intended=intended,
            target=torch.where(change, new_target, -1),
            quit=quit,
        )

    def _mind(
        self,
        state: torch.Tensor,
        intended: torch.Tensor,
        target_loc: torch.Tensor,
        knows: torch.Tensor,
        exclude: torch.Tensor,
        wrong_guess: torch.Tensor,
        u: torch.Tensor,
    ) -> torch.Tensor:
        """The location ELD names: the target's if it knows it, else the one in mind unless
        shown empty or just rejected, else a guess among the locations not shown empty,
        those HEL has not looked at first (``wrong_guess``: away from the target's)."""
        env = self._env
        _, _, seen, elim, _ = env._split(state)
        locs = torch.arange(env.n_loc)
        usable = (intended >= 0) & (intended != exclude)
        usable &= env._cells(state, env._elim_at, intended.clamp_min(0)) == 0
        score = u + 2 * (seen == 0) + 4 * (elim == 0)
        score = score - 16 * (locs == exclude.unsqueeze(1))
        score = score - 8 * ((locs == target_loc.unsqueeze(1)) & wrong_guess.unsqueeze(1))
        guess = score.argmax(1)
        return torch.where(knows, target_loc, torch.where(usable, intended, guess))


def _one_hot(idx: torch.Tensor, n: int) -> torch.Tensor:
    """Boolean one-hot rows of ``idx``."""
    return torch.nn.functional.one_hot(idx, n).bool()
