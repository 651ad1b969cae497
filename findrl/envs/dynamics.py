"""The world's dynamics of :class:`~findrl.envs.FindEnv` (a mixin): what HEL's move does, how
ELD's answer is grounded, what HEL observes, and how an episode starts.

Every function here is a tensor operation over the batch, on the packed state
(:mod:`findrl.envs.state`); what only some rows do (look at a location, name a new one) runs on
those rows. Random draws come from the env's generator (``_rand``), in a fixed order, so that a
seeded env repeats exactly.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from tensordict import TensorDictBase

from findrl.corpus.schema import Trial
from findrl.envs.observation import observation_dim, observation_table
from findrl.envs.state import (
    ELD_COLS,
    HEL_COLS,
    LAST_COLS,
    MISHEAR,
    N_COLS,
    NEWS_COLS,
    PERCEIVE,
    REVEALED,
    STATE_BLOCKS,
    STATE_COLS,
    STATE_DTYPE,
    WORLD_COLS,
    Col,
    PackedState,
    match,
    put,
)
from findrl.modules.features import HO_CODE, Match, OtCode, PointingKind, Seen, SimulatorFeatures
from findrl.task import CLOSED_KINDS, EldAction, FindTask, HelAction, HoAction, Speaker

if TYPE_CHECKING:
    from findrl.envs.persona_user import EldAnswer, PersonaUser


@dataclass(frozen=True)
class EldOpening:
    """How ELD opens a trial: counts of (action, DA, beliefs after the move) in a corpus."""

    counts: dict[tuple[int, int, int, int, int], int]

    @classmethod
    def from_trials(cls, trials: Iterable[Trial], task: FindTask) -> EldOpening:
        c: Counter[tuple[int, int, int, int, int]] = Counter()
        for t in trials:
            m = t.moves[0]
            if m.speaker is Speaker.ELD:
                c[(int(EldAction[m.action]), task.da_index(m.da), *m.belief)] += 1
        if not c:
            raise ValueError("no trial of the corpus opens with an ELD move")
        return cls(dict(c))

    def tensors(self) -> tuple[torch.Tensor, torch.Tensor]:
        keys = sorted(self.counts)
        return (
            torch.tensor(keys, dtype=torch.long),
            torch.tensor([self.counts[k] for k in keys], dtype=torch.float),
        )


class WorldDynamics(PackedState):
    """HEL's moves, ELD's grounding, the observation and new episodes (a mixin of FindEnv:
    it needs ``cfg``, ``task``, ``user``, ``hearing``, ``_rand``, ``_rands`` and
    ``_kernel_now``)."""

    features: SimulatorFeatures
    user: PersonaUser | None
    hearing: Callable[..., tuple[torch.Tensor, ...]] | None

    # -- tables ---------------------------------------------------------------------------
    def _build_world_tables(self, task: FindTask, opening: EldOpening) -> None:
        self.n_loc, self.n_obj = len(task.locations), len(task.objects)
        self.n_da = len(task.dialogue_acts)
        self._open_keys, self._open_w = opening.tensors()
        pairs = [(a.index, task.da_index(d)) for a in task.hel_actions for d in a.das]
        #: The agent's action space: HEL's (action, DA) pairs in inventory order.
        self.pairs: list[tuple[str, str]] = list(task.hel_pairs)
        self.n_pairs = len(pairs)
        t = torch.tensor(pairs, dtype=torch.long)
        self._pair_action, self._pair_da = t[:, 0], t[:, 1]
        self.noop_pair = self.pairs.index(("none", "none")) if ("none", "none") in self.pairs else 0
        n_hel, n_act, n_da, n_obj = len(HelAction), len(EldAction), self.n_da, self.n_obj
        need_ot = torch.zeros(n_hel, dtype=torch.bool)
        need_l = torch.zeros(n_hel, dtype=torch.bool)
        pointing = torch.zeros(n_hel, dtype=torch.long)
        ho = torch.zeros(n_hel, dtype=torch.long)
        kind = {None: PointingKind.none, "location": PointingKind.location}
        kind["object"] = PointingKind.object
        for a in task.hel_actions:
            need_ot[a.index] = "ot" in a.requires
            need_l[a.index] = "l" in a.requires
            pointing[a.index] = kind[a.pointing]
            ho[a.index] = HO_CODE[a.ho]
        self._need_ot, self._need_l = need_ot[self._pair_action], need_l[self._pair_action]
        self._pointing_of, self._ho_of = pointing, ho
        eld_das = torch.zeros(n_act, n_da, dtype=torch.bool)
        eld_das[:, 0] = True  # an action the task lacks can only be silent
        for a in task.eld_actions:
            eld_das[a.index, 0] = False
            for d in a.das:
                eld_das[a.index, task.da_index(d)] = True
        self._eld_das = eld_das
        self._closed = torch.tensor([loc.kind in CLOSED_KINDS for loc in task.locations])
        kinds = [k.name for k in task.object_kinds]
        self._kind_of = torch.tensor([kinds.index(o.kind) for o in task.objects])
        # HEL's choice of object (see _look): its score by believed type, for an object not
        # shown yet and for one already shown
        exact = torch.eye(n_obj, dtype=torch.long) * 8
        same_kind = (self._kind_of.unsqueeze(1) == self._kind_of.unsqueeze(0)).long()
        self._score_fresh, self._score_shown = exact + same_kind * 4 + 2, exact
        # what each ELD action gives
        self._gives_ot = torch.zeros(n_act, dtype=torch.bool)
        self._gives_l = torch.zeros(n_act, dtype=torch.bool)
        self._gives_ot[[EldAction.give_ot, EldAction.give_ot_l]] = True
        self._gives_l[[EldAction.give_l, EldAction.give_ot_l]] = True
        # the pairs whose codes say how HEL's location stands to ELD's
        act = self._pair_action
        points_at = self._pointing_of[act] == PointingKind.location
        self._pair_uses_loc = points_at | (act == HelAction.verify_l)
        # the observation of every (HEL state, ELD action, ELD DA): a lookup, not a scatter
        self.obs_dim = observation_dim(n_da)
        self._obs_table = observation_table(n_da)
        # _mishear's wrong values: (slot O_T, L), the number of values and of wrong ones
        self._mishear_n = torch.tensor([[n_obj], [self.n_loc]])
        self._mishear_span = (self._mishear_n - 1).float()
        # the preconditions' mask for (O_T given, L given)
        given = torch.tensor([[0, 0], [0, 1], [1, 0], [1, 1]], dtype=torch.bool)
        self._mask_table = (~self._need_ot | given[:, :1]) & (~self._need_l | given[:, 1:])

    # -- observation ----------------------------------------------------------------------
    def hel_state(self, state: torch.Tensor) -> torch.Tensor:
        """HEL's (O_T, L, O) from the world: 0 undetermined, 1 matches ELD's, 2 differs."""
        return torch.stack(self._hel_state(state), -1)

    def _hel_state(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        c = state[:, :N_COLS]
        target, hl = c[:, Col.TARGET], c[:, Col.HEL_LOC]
        known = hl >= 0
        bad_l = (hl != c[:, Col.INTENDED]) | (
            self._cells(state, self._elim_at, hl.clamp_min(0)) != 0
        )
        s = (
            match(c[:, Col.HEL_OT], target),
            known.long() + (known & bad_l),
            match(c[:, Col.HEL_SHOWN], target),
        )
        if self.cfg.observation == "realistic":
            # a mismatch shows once ELD has revealed it
            s = tuple(
                x - ((x == 2) & (c[:, k] == 0)).long() for x, k in zip(s, REVEALED, strict=True)
            )
        return s

    def observe(
        self, state: torch.Tensor, heard: torch.Tensor | None = None
    ) -> dict[str, torch.Tensor]:
        """The observation entries of a state (transforms that change the state call this);
        ``heard`` (B, 2): ELD's move as HEL perceived it, observed instead of the one made."""
        c = state[:, :N_COLS]
        ot, l, o = self._hel_state(state)
        n_act, n_da = len(EldAction), self.n_da
        eld = c[:, Col.ELD_ACTION : Col.ELD_DA + 1] if heard is None else heard
        key = torch.add(o, l, alpha=3).add_(ot, alpha=9).mul_(n_act * n_da)
        key.add_(eld[:, 0], alpha=n_da).add_(eld[:, 1])
        given = torch.add(c[:, Col.L_GIVEN], c[:, Col.OT_GIVEN], alpha=2).int()
        return {
            "observation": self._obs_table.index_select(0, key),
            "hel_state": torch.stack([ot, l, o], -1),
            "eld_move": eld.long(),
            "action_mask": self._mask_table.index_select(0, given),
        }

    # -- a new episode --------------------------------------------------------------------
    def _new_episodes(self, n: int, request: TensorDictBase | None = None) -> torch.Tensor:
        """``n`` new episodes, after ELD's opening move (HEL may mishear it: ``request``, the
        reset's input, see :meth:`_ground_eld`); ELD's move as HEL heard it goes to
        ``_opening_heard``."""
        kernel = self._kernel_now(request)
        if kernel is not None:  # env.compiled (findrl.envs.kernel)
            return self._kernel_new_episodes(kernel, n, request)
        state = torch.zeros(n, self.state_dim, dtype=STATE_DTYPE)
        c, placement, _, _, _ = self._split(state)
        u_place, u_target, u_knows = self._rands(n, self.n_obj, 1, 1)
        placement.copy_(u_place * self.n_loc)  # truncates to the location index
        target = (u_target.squeeze(1) * self.n_obj).long()
        target_loc = self._cells(state, self._placement_at, target)
        knows = u_knows.squeeze(1) < self._knows_prob
        intended = torch.where(knows, target_loc, -1)
        put(state, WORLD_COLS, target, target_loc, knows, intended)
        c[:, Col.HEL_OT : Col.HEL_SHOWN + 1] = -1
        c[:, Col.LAST_LOC] = -1  # LAST_HEL: none (0)
        if self.user is not None:  # the user model's opening
            answer = self.user.open(state)
            self._opening_heard = self._ground_eld(
                state, answer.action, answer.da, answer.beliefs, None, request, answer
            )
            return state
        # ELD's opening move, drawn from the corpus' openings
        if n:
            pick = torch.multinomial(self._open_w, n, replacement=True, generator=self._rng)
        else:  # a reset of no row
            pick = torch.zeros(0, dtype=torch.long)
        opening = self._open_keys[pick]
        self._opening_heard = self._ground_eld(
            state, opening[:, 0], opening[:, 1], opening[:, 2:5].T, None, request
        )
        return state

    def _change_target(self, state: torch.Tensor, target: torch.Tensor) -> None:
        """ELD's new target where ``target >= 0``: its location, and no location is known to
        lack it yet (the eliminated block of those rows is cleared)."""
        rows = (target >= 0).nonzero().squeeze(1)
        if not rows.numel():
            return
        new = target.index_select(0, rows)
        loc = self._cells(state.index_select(0, rows), self._placement_at, new)
        state[rows, Col.TARGET] = new.to(state.dtype)
        state[rows, Col.TARGET_LOC] = loc
        state[rows, self._elim_at : self._elim_at + self.n_loc] = 0

    # -- HEL's move -----------------------------------------------------------------------
    def _hel_move(
        self, state: torch.Tensor, pair: torch.Tensor, act: torch.Tensor
    ) -> list[torch.Tensor]:
        """Apply HEL's move to the world; return the facts the simulator sees of it (see
        :meth:`_move_codes`)."""
        c = state[:, :N_COLS]
        is_vot, is_vl, is_vo = (
            act == HelAction.verify_ot,
            act == HelAction.verify_l,
            act == HelAction.verify_o,
        )
        looks = is_vl | is_vo
        # Asking again means HEL's value is undetermined (and ELD will give it again).
        hel_ot = torch.where(act == HelAction.request_ot, -1, c[:, Col.HEL_OT])
        hel_loc = torch.where(act == HelAction.request_l, -1, c[:, Col.HEL_LOC])
        hel_shown = c[:, Col.HEL_SHOWN]
        rows = looks.nonzero().squeeze(1)
        if rows.numel():
            loc_r, shown_r = self._look(state, rows, is_vo.index_select(0, rows))
            hel_loc = hel_loc.index_copy(0, rows, loc_r)
            hel_shown = hel_shown.index_copy(0, rows, shown_r)
        loc = hel_loc.clamp_min(0)
        # negate after looking: "it's not here" (HEL saw its type is not at its location)
        absent = (
            (hel_loc >= 0)
            & (self._cells(state, self._seen_at, loc) != 0)
            & (hel_ot >= 0)
            & (self._cells(state, self._placement_at, hel_ot.clamp_min(0)) != hel_loc)
        )
        neg_absent = (act == HelAction.negate) & absent
        about_loc = looks | neg_absent
        # -- what the simulator sees of this move, each fact 0 where no code depends on it --
        target, intended = c[:, Col.TARGET], c[:, Col.INTENDED]
        no_ref = intended < 0
        loc_match = (1 + no_ref) + ((hel_loc != intended) | no_ref)  # Match same/other/no_ref
        facts = [
            pair,
            loc_match * self._pair_uses_loc.index_select(0, pair),
            match(hel_ot, target) * (is_vot | is_vo),
            match(hel_shown, target) * is_vo,
            neg_absent,
            about_loc & (hel_loc == c[:, Col.TARGET_LOC]),
            is_vl & ~self._closed.index_select(0, loc.long()),  # touches an open location
            *(c[:, k] for k in STATE_COLS),
        ]
        # HEL's "not here": ELD now knows the target is not there
        self._mark(state, self._elim_at, loc, neg_absent)
        intended = torch.where(neg_absent & (intended == hel_loc), -1, intended)
        hel_loc, hel_shown = (torch.where(neg_absent, -1, x) for x in (hel_loc, hel_shown))
        put(state, HEL_COLS, intended, hel_ot, hel_loc, hel_shown)
        put(state, LAST_COLS, act, torch.where(about_loc & ~neg_absent, loc, -1))
        return facts

    def _move_codes(
        self,
        pair: torch.Tensor,
        loc_match: torch.Tensor,
        ot_match: torch.Tensor,
        shown_match: torch.Tensor,
        neg_absent: torch.Tensor,
        at_target_loc: torch.Tensor,
        touch: torch.Tensor,
        *state_cols: torch.Tensor,
    ) -> list[torch.Tensor]:
        """The simulator's feature codes (see :mod:`findrl.modules.features`) of HEL's moves,
        one tensor per block in order, from the facts :meth:`_hel_move` returns: the pair; how
        HEL's location stands to ELD's (:class:`Match`); whether HEL's O_T, and the object it
        shows, are ELD's target (0 none, 1 yes, 2 no); whether HEL said "not here"; whether
        the location the move is about holds the target; whether a verify_l touches an open
        location; and ELD's beliefs, last move and what it has given (state columns)."""
        act = self._pair_action.index_select(0, pair)
        is_vot, is_vl, is_vo = (
            act == HelAction.verify_ot,
            act == HelAction.verify_l,
            act == HelAction.verify_o,
        )
        pointing = self._pointing_of.index_select(0, act)
        # what HEL holds up (verify_ot) or shows (verify_o): 0 nothing, 1 the target, 2 other
        held = torch.where(is_vot, ot_match, shown_match)
        about_loc = is_vl | is_vo | neg_absent
        codes = {
            "hel_action": act,
            "hel_da": self._pair_da.index_select(0, pair),
            "pointing_kind": pointing,
            "pointing_match": torch.where(
                pointing == PointingKind.location, loc_match, int(Match.none)
            ),
            "ho_action": torch.where(
                touch, HO_CODE[HoAction.touch], self._ho_of.index_select(0, act)
            ),
            "ho_match": torch.where(is_vl, loc_match, held),  # held: Match none/same/other
            "hel_ot": torch.where(
                is_vot | is_vo,
                torch.where(ot_match == 1, int(OtCode.target), int(OtCode.other)),
                int(OtCode.none),
            ),
            "loc_has_target": torch.where(
                about_loc, torch.where(at_target_loc, int(Seen.yes), int(Seen.no)), int(Seen.none)
            ),
            "shown_is_target": held,  # Seen none/yes/no
            **dict(zip(STATE_BLOCKS, state_cols, strict=True)),
        }
        return [codes[n] for n in self.features.names]

    def _look(
        self, state: torch.Tensor, rows: torch.Tensor, is_vo: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """HEL's verify_l / verify_o (``is_vo``) in ``rows``: without a usable location HEL
        picks one it has not seen yet (verify_o: one that holds something) and looks there;
        verify_o takes out an object of the believed type, one not shown yet if possible.
        Ties are broken at random. Marks what HEL has seen and shown; returns the rows' new
        location and shown object."""
        sub = state.index_select(0, rows)
        c, placement, seen, elim, _ = self._split(sub)
        hel_loc = c[:, Col.HEL_LOC].long()
        eliminated = elim.gather(1, hel_loc.clamp_min(0).unsqueeze(1)).squeeze(1) != 0
        unusable = (hel_loc < 0) | eliminated
        occupied = torch.zeros_like(seen, dtype=torch.bool).scatter_(1, placement.long(), True)
        pref = (seen == 0) * 2 + (occupied & is_vo.unsqueeze(1)) * 4
        pick = (pref + self._rand(rows.numel(), self.n_loc)).argmax(1)
        hel_shown = torch.where(unusable & (pick != hel_loc), -1, c[:, Col.HEL_SHOWN])
        hel_loc = torch.where(unusable, pick, hel_loc)
        vo = is_vo.nonzero().squeeze(1)
        obj = self._take_out(sub.index_select(0, vo), hel_loc.index_select(0, vo))
        hel_shown.index_copy_(0, vo, obj.to(hel_shown.dtype))
        # the cells now seen and shown
        start = self._starts(state).index_select(0, rows)
        took = obj >= 0
        cells = [start + self._seen_at + hel_loc, (start[vo] + self._shown_at + obj)[took]]
        state.view(-1).index_fill_(0, torch.cat(cells), 1)
        return hel_loc.to(state.dtype), hel_shown

    def _take_out(self, sub: torch.Tensor, loc: torch.Tensor) -> torch.Tensor:
        """verify_o: the object HEL takes out at ``loc`` (-1: none there) for the rows ``sub``:
        one of the believed type, else of its kind, else any; not shown yet if possible."""
        c, placement, _, _, shown = self._split(sub)
        ot_c = c[:, Col.HEL_OT].long().clamp_min(0)
        score = torch.where(
            shown == 0,
            self._score_fresh.index_select(0, ot_c),
            self._score_shown.index_select(0, ot_c),
        )
        at_loc = placement == loc.unsqueeze(1)
        obj = torch.where(at_loc, score + self._rand(*at_loc.shape), -1.0).argmax(1)
        return torch.where(at_loc.any(1), obj, -1)

    def _ground_eld(
        self,
        state: torch.Tensor,
        action: torch.Tensor,
        da: torch.Tensor,
        beliefs: list[torch.Tensor],
        hel_act: torch.Tensor | None = None,
        request: TensorDictBase | None = None,
        named: EldAnswer | None = None,
    ) -> torch.Tensor | None:
        """Apply ELD's move to the world: what ELD names, rejects and accepts, and what HEL
        hears (a mishearing where the step's or reset's input ``request`` asks for it, see
        :data:`MISHEAR`; the robot's perception, see :data:`PERCEIVE`). ``named``: a user
        model's answer, which says what ELD names (the object and location HEL takes, maybe
        wrong) and the location ELD has in mind. Returns ELD's move as HEL perceived it
        (n, 2), or None where HEL hears what ELD said."""
        c = state[:, :N_COLS]
        gives_ot = self._gives_ot.index_select(0, action)
        gives_l = self._gives_l.index_select(0, action)
        gives = gives_ot | gives_l
        perceived = None
        if (
            self.hearing is not None
            and request is not None
            and request.get(PERCEIVE, None) is not None
        ):
            u = self._rand(action.shape[0], 5)
            perceived = self.hearing(action, da, u[:, :3])
        # the location ELD names: the one in mind, else a guess among the unsearched
        intended = c[:, Col.INTENDED]
        stale = (intended < 0) | (self._cells(state, self._elim_at, intended.clamp_min(0)) != 0)
        rows = (gives_l & stale).nonzero().squeeze(1)
        if rows.numel():
            _, _, seen, elim, _ = self._split(state.index_select(0, rows))
            open_ = elim == 0
            pref = open_ * 2 + (open_ & (seen == 0))
            guess = (pref + self._rand(rows.numel(), self.n_loc)).argmax(1)
            intended = intended.index_copy(0, rows, guess.to(intended.dtype))
        hel_ot = torch.where(gives_ot, c[:, Col.TARGET], c[:, Col.HEL_OT])
        hel_loc = torch.where(gives_l, intended, c[:, Col.HEL_LOC])
        if named is not None:  # a user model says what ELD names, and what it has in mind
            gives_ot, gives_l = named.ot >= 0, named.loc >= 0
            gives = gives_ot | gives_l
            intended = named.intended.to(state.dtype)
            hel_ot = torch.where(gives_ot, named.ot.to(state.dtype), c[:, Col.HEL_OT])
            hel_loc = torch.where(gives_l, named.loc.to(state.dtype), c[:, Col.HEL_LOC])
        given_ot, given_l = c[:, Col.OT_GIVEN], c[:, Col.L_GIVEN]
        # a new value is not known to be wrong yet
        rev_ot = c[:, Col.REV_OT] & ~gives_ot
        rev_l = c[:, Col.REV_L] & ~gives_l
        rev_o = c[:, Col.REV_O] & ~gives
        if hel_act is not None:
            is_vl, is_vo = hel_act == HelAction.verify_l, hel_act == HelAction.verify_o
            neg = action == EldAction.negate
            last_loc = c[:, Col.LAST_LOC]
            not_there = neg & (is_vl | is_vo) & (last_loc >= 0) & (last_loc != c[:, Col.TARGET_LOC])
            self._mark(state, self._elim_at, last_loc.clamp_min(0), not_there)
            intended = torch.where(not_there & (intended == last_loc), -1, intended)
            if perceived is not None:  # HEL knows of a mismatch from a "No" it heard as one
                neg = perceived[0] == EldAction.negate
            rev_l = rev_l | (neg & is_vl)
            wrong_ot = hel_ot != c[:, Col.TARGET]
            rev_ot = rev_ot | (neg & ((hel_act == HelAction.verify_ot) | (is_vo & wrong_ot)))
            rev_o = rev_o | (neg & is_vo)
        heard = [gives_ot & (given_ot == 0), gives_l & (given_l == 0)]
        p = None if request is None else request.get(MISHEAR, None)
        if p is not None:
            hel_ot, hel_loc = self._mishear(*heard, hel_ot, hel_loc, c[:, Col.TARGET], intended, p)
        if perceived is not None:
            hel_ot, hel_loc = self._misperceive(
                gives_ot, gives_l, perceived[2:], u[:, 3:], c, hel_ot, hel_loc, intended
            )
        hel_shown = torch.where(gives, -1, c[:, Col.HEL_SHOWN])
        given = [given_ot | gives_ot, given_l | gives_l]
        put(state, ELD_COLS, intended, hel_ot, hel_loc, hel_shown, *given, *beliefs, action, da)
        put(state, NEWS_COLS, rev_ot, rev_l, rev_o, *heard)
        if perceived is None:
            return None
        return torch.stack(perceived[:2], -1).to(c.dtype)

    def _mishear(
        self,
        heard_ot: torch.Tensor,
        heard_l: torch.Tensor,
        hel_ot: torch.Tensor,
        hel_loc: torch.Tensor,
        target: torch.Tensor,
        intended: torch.Tensor,
        p: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """HEL mishears the O_T (L) that ELD has just given for the first time (``heard_ot``,
        ``heard_l``) with probability ``p[:, 0]`` (``p[:, 1]``): its value becomes a wrong one
        (see :class:`~findrl.envs.transforms.ErrorInjection`). Returns HEL's O_T and L."""
        rows = (heard_ot | heard_l).nonzero().squeeze(1)
        if not rows.numel():
            return hel_ot, hel_loc
        p_ot, p_l = p[0].tolist()
        u = self._rand(rows.numel(), 4).T  # (slot O_T, L) x rows: the flip's, the value's
        # both slots at once, (slot, row): HEL's value, and the true one
        both = torch.stack([hel_ot, hel_loc, target, intended.to(target.dtype)])
        sub = both.index_select(1, rows)
        heard = torch.stack([heard_ot, heard_l]).index_select(1, rows)
        flip = heard & (u[:2] < torch.tensor([[p_ot], [p_l]], dtype=u.dtype))
        if self.n_obj == 1 or self.n_loc == 1:  # a slot with one value cannot be wrong
            flip &= torch.tensor([[self.n_obj > 1], [self.n_loc > 1]])
        wrong = (sub[2:] + 1 + (u[2:] * self._mishear_span).long()) % self._mishear_n
        value = torch.where(flip, wrong, sub[:2])
        out = both[:2].index_copy_(1, rows, value.to(both.dtype))
        return out[0], out[1]

    def _misperceive(
        self,
        gives_ot: torch.Tensor,
        gives_l: torch.Tensor,
        outcome: Sequence[torch.Tensor],
        u: torch.Tensor,
        c: torch.Tensor,
        hel_ot: torch.Tensor,
        hel_loc: torch.Tensor,
        intended: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The O_T and L that ELD gives, as HEL perceives them (:attr:`hearing`'s ``outcome``
        per slot): a substituted value is a wrong one, drawn uniformly (``u``) as in
        :meth:`_mishear`; a deleted one leaves HEL's value as it was (``c``, before ELD's
        move). Returns HEL's O_T and L."""
        out = []
        for gives, said, old, n, true, o, uu in (
            (gives_ot, hel_ot, c[:, Col.HEL_OT], self.n_obj, c[:, Col.TARGET], outcome[0], u[:, 0]),
            (gives_l, hel_loc, c[:, Col.HEL_LOC], self.n_loc, intended, outcome[1], u[:, 1]),
        ):
            wrong = ((true + 1 + (uu * (n - 1)).long()) % n).to(said.dtype)
            value = torch.where(o == 1, wrong, said) if n > 1 else said
            out.append(torch.where(gives & (o == 2), old, torch.where(gives, value, said)))
        return out[0], out[1]
