"""FindEnv: the Find task as a batched TorchRL environment around the neural user simulator.

One step is one *turn*: HEL's move (a (dialogue act, action) pair, the agent's action) is
applied to the world, the user simulator answers as ELD, ELD's action is grounded in the world
(which location ELD names, what HEL finds when it opens a location or takes an object out),
and HEL's state is updated. Every part is a tensor operation over the batch; there is no Python
loop over episodes. Episodes start with ELD's opening move, drawn from the corpus' openings.

The whole episode state lives in the tensordict (``"state"``, one long tensor per episode), as
in TorchRL's stateless envs: transforms such as :class:`~findrl.envs.transforms.ErrorInjection`
can change what HEL heard, partial resets keep the rows that are not reset, and a rollout can
be replayed from any state.

Spec tree (``B`` the batch size, ``P`` the number of (DA, action) pairs, ``K`` the state width)::

    observation_spec: Composite(
        observation: Unbounded(B, obs_dim, float32)   # HEL's state one-hot, ELD action, ELD DA
        hel_state:   Bounded(B, 3, int64, 0..2)       # (O_T, L, O) as HEL observes it
        eld_move:    Unbounded(B, 2, int64)           # ELD's last (action, DA) indices
        action_mask: Binary(B, P, bool)               # the paper's preconditions
        state:       Unbounded(B, K, int64))          # the world (see :class:`Col`)
    action_spec: Categorical(P, shape=(B,))
    reward_spec: Unbounded(B, 1)
    done_spec: done, terminated (success), truncated (M turns), each (B, 1) bool

Example::

    >>> env = FindEnv(FindEnvConfig(batch_size=4), simulator, task, opening)
    >>> td = env.rollout(30, break_when_any_done=False)
    >>> td["next", "reward"].shape
    torch.Size([4, 30, 1])
"""

from __future__ import annotations

import enum
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from findrl.corpus.schema import Trial
from findrl.envs.rewards import RewardConfig
from findrl.modules.features import HO_CODE, Match, OtCode, PointingKind, Seen, SimulatorFeatures
from findrl.modules.user_simulator import UserSimulator
from findrl.task import CLOSED_KINDS, EldAction, FindTask, HelAction, HoAction, Speaker


class Col(enum.IntEnum):
    """Columns of the ``state`` tensor (after them: placement, seen, eliminated, shown)."""

    TARGET = 0  # ELD's target object
    TARGET_LOC = 1  # where it is
    ELD_KNOWS = 2  # ELD knows where it is
    INTENDED = 3  # the location ELD has in mind (-1: none)
    HEL_OT = 4  # the object HEL believes ELD wants (-1: not determined)
    HEL_LOC = 5  # the location HEL has in focus (-1: not determined)
    HEL_SHOWN = 6  # the object HEL holds up / shows (-1: none)
    OT_GIVEN = 7  # ELD has uttered O_T
    L_GIVEN = 8  # ELD has uttered L
    B_OT = 9  # the simulator's beliefs (its own output, fed back)
    B_L = 10
    B_O = 11
    ELD_ACTION = 12  # ELD's last action and DA
    ELD_DA = 13
    TURN = 14
    REV_OT = 15  # ELD has revealed that HEL's value is wrong (realistic observation)
    REV_L = 16
    REV_O = 17
    OT_HEARD = 18  # ELD uttered O_T / L for the first time in this move (error injection)
    L_HEARD = 19
    LAST_HEL = 20  # HEL's last action and the location it concerned
    LAST_LOC = 21


N_COLS = len(Col)


class ObservationKind(enum.StrEnum):
    """What HEL observes (the ``observation`` config group)."""

    paper = "paper"  # its true state: 2 marks a mismatch at once (an oracle)
    realistic = "realistic"  # a mismatch shows only once ELD has revealed it by negating


class SimulatorMode(enum.StrEnum):
    argmax = "argmax"  # ELD's most likely response
    sample = "sample"  # a draw from the simulator's softmax


@dataclass
class FindEnvConfig:
    """The ``env`` config group."""

    batch_size: int = 64
    #: An episode that has not succeeded after this many turns is truncated (paper: M = 20).
    max_turns: int = 20
    observation: ObservationKind = ObservationKind.paper
    simulator_mode: SimulatorMode = SimulatorMode.sample

    def __post_init__(self) -> None:
        if self.batch_size < 1:
            raise ValueError(f"env.batch_size = {self.batch_size!r}: expected at least 1")
        if self.max_turns < 1:
            raise ValueError(f"env.max_turns = {self.max_turns!r}: expected at least 1")
        for name, kind in (("observation", ObservationKind), ("simulator_mode", SimulatorMode)):
            value = getattr(self, name)
            try:
                setattr(self, name, kind(value))
            except ValueError:
                allowed = ", ".join(k.value for k in kind)
                raise ValueError(f"env.{name} = {value!r}: allowed: {allowed}") from None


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


class FindEnv(EnvBase):
    """The Find task, batched; see the module docstring for the spec tree."""

    batch_locked = True

    def __init__(
        self,
        cfg: FindEnvConfig,
        simulator: UserSimulator,
        task: FindTask,
        opening: EldOpening,
        reward: RewardConfig | None = None,
        seed: int | None = None,
    ) -> None:
        super().__init__(batch_size=torch.Size([cfg.batch_size]))
        self.cfg, self.task = cfg, task
        self.reward_cfg = reward or RewardConfig()
        self.simulator = simulator.eval()
        self.n_da = len(task.dialogue_acts)
        self.features = SimulatorFeatures(task)
        if self.features.dim != simulator.features.dim:
            raise ValueError(
                f"simulator expects {simulator.features.dim} features; task "
                f"'{task.name}' gives {self.features.dim}"
            )
        self._rng = torch.Generator()
        self._rng.manual_seed(0 if seed is None else seed)
        self.n_loc, self.n_obj = len(task.locations), len(task.objects)
        self.n_da = len(task.dialogue_acts)
        self._build_tables(task)
        self._open_keys, self._open_w = opening.tensors()
        self.obs_dim = 9 + len(EldAction) + self.n_da
        self.state_dim = N_COLS + 2 * self.n_obj + 2 * self.n_loc
        B = cfg.batch_size
        self.observation_spec = Composite(
            observation=Unbounded((B, self.obs_dim), dtype=torch.float32),
            hel_state=Bounded(0, 2, (B, 3), dtype=torch.int64),
            eld_move=Unbounded((B, 2), dtype=torch.int64),
            action_mask=Binary(n=self.n_pairs, shape=(B, self.n_pairs), dtype=torch.bool),
            state=Unbounded((B, self.state_dim), dtype=torch.int64),
            shape=(B,),
        )
        self.action_spec = Categorical(self.n_pairs, shape=(B,), dtype=torch.int64)
        self.reward_spec = Unbounded((B, 1), dtype=torch.float32)
        self.done_spec = Composite(
            done=Categorical(2, (B, 1), dtype=torch.bool),
            terminated=Categorical(2, (B, 1), dtype=torch.bool),
            truncated=Categorical(2, (B, 1), dtype=torch.bool),
            shape=(B,),
        )

    # -- static tables --------------------------------------------------------------------
    def _build_tables(self, task: FindTask) -> None:
        pairs = [(a.index, task.da_index(d)) for a in task.hel_actions for d in a.das]
        #: The agent's action space: HEL's (action, DA) pairs in inventory order.
        self.pairs: list[tuple[str, str]] = [(a.name, d) for a in task.hel_actions for d in a.das]
        self.n_pairs = len(pairs)
        t = torch.tensor(pairs, dtype=torch.long)
        self._pair_action, self._pair_da = t[:, 0], t[:, 1]
        self.noop_pair = self.pairs.index(("none", "none")) if ("none", "none") in self.pairs else 0
        n_hel = len(HelAction)
        need_ot = torch.zeros(n_hel, dtype=torch.bool)
        need_l = torch.zeros(n_hel, dtype=torch.bool)
        pointing = torch.zeros(n_hel, dtype=torch.long)
        ho = torch.zeros(n_hel, dtype=torch.long)
        for a in task.hel_actions:
            need_ot[a.index] = "ot" in a.requires
            need_l[a.index] = "l" in a.requires
            pointing[a.index] = {
                None: PointingKind.none,
                "location": PointingKind.location,
                "object": PointingKind.object,
            }[a.pointing]
            ho[a.index] = HO_CODE[a.ho]
        self._need_ot, self._need_l = need_ot[self._pair_action], need_l[self._pair_action]
        self._pointing_of, self._ho_of = pointing, ho
        eld_das = torch.zeros(len(EldAction), self.n_da, dtype=torch.bool)
        eld_das[:, 0] = True  # an action the task lacks can only be silent
        for a in task.eld_actions:
            eld_das[a.index, 0] = False
            for d in a.das:
                eld_das[a.index, task.da_index(d)] = True
        self._eld_das = eld_das
        self._closed = torch.tensor([loc.kind in CLOSED_KINDS for loc in task.locations])
        kinds = [k.name for k in task.object_kinds]
        self._kind_of = torch.tensor([kinds.index(o.kind) for o in task.objects])

    # -- views into the packed state ------------------------------------------------------
    def _split(self, state: torch.Tensor) -> tuple[torch.Tensor, ...]:
        o, n_obj, n_loc = N_COLS, self.n_obj, self.n_loc
        return (
            state[:, :o],
            state[:, o : o + n_obj],
            state[:, o + n_obj : o + n_obj + n_loc],
            state[:, o + n_obj + n_loc : o + n_obj + 2 * n_loc],
            state[:, o + n_obj + 2 * n_loc :],
        )

    def _rand(self, *shape: int) -> torch.Tensor:
        return torch.rand(shape, generator=self._rng)

    def _set_seed(self, seed: int | None) -> None:
        self._rng.manual_seed(0 if seed is None else seed)

    # -- observation ----------------------------------------------------------------------
    def hel_state(self, state: torch.Tensor) -> torch.Tensor:
        """HEL's (O_T, L, O) from the world: 0 undetermined, 1 matches ELD's, 2 differs."""
        c, _, _, elim, _ = self._split(state)
        ar = torch.arange(state.shape[0])
        ot = torch.where(
            c[:, Col.HEL_OT] < 0, 0, torch.where(c[:, Col.HEL_OT] == c[:, Col.TARGET], 1, 2)
        )
        hl = c[:, Col.HEL_LOC]
        bad_l = (hl != c[:, Col.INTENDED]) | elim[ar, hl.clamp_min(0)].bool()
        l = torch.where(hl < 0, 0, torch.where(bad_l, 2, 1))
        sh = c[:, Col.HEL_SHOWN]
        o = torch.where(sh < 0, 0, torch.where(sh == c[:, Col.TARGET], 1, 2))
        s = torch.stack([ot, l, o], -1)
        if self.cfg.observation == "realistic":
            revealed = c[:, Col.REV_OT : Col.REV_O + 1].bool()
            s = torch.where((s == 2) & ~revealed, 1, s)
        return s

    def observe(self, state: torch.Tensor) -> dict[str, torch.Tensor]:
        """The observation entries of a state (transforms that change the state call this)."""
        c = state[:, :N_COLS]
        hs = self.hel_state(state)
        B = state.shape[0]
        obs = torch.zeros(B, self.obs_dim)
        offs = torch.tensor([0, 3, 6])
        obs.scatter_(1, hs + offs, 1.0)
        obs.scatter_(1, (9 + c[:, Col.ELD_ACTION]).unsqueeze(1), 1.0)
        obs.scatter_(1, (9 + len(EldAction) + c[:, Col.ELD_DA]).unsqueeze(1), 1.0)
        ot_ok, l_ok = c[:, Col.OT_GIVEN].bool(), c[:, Col.L_GIVEN].bool()
        mask = (~self._need_ot | ot_ok.unsqueeze(1)) & (~self._need_l | l_ok.unsqueeze(1))
        return {
            "observation": obs,
            "hel_state": hs,
            "eld_move": c[:, Col.ELD_ACTION : Col.ELD_DA + 1].clone(),
            "action_mask": mask,
        }

    def _out(
        self, state: torch.Tensor, reward: torch.Tensor | None, success: torch.Tensor | None
    ) -> TensorDict:
        B = state.shape[0]
        d = dict(self.observe(state), state=state)
        if reward is None:
            zero = torch.zeros(B, 1, dtype=torch.bool)
            d.update(done=zero, terminated=zero.clone(), truncated=zero.clone())
        else:
            turn = state[:, Col.TURN]
            trunc = (turn >= self.cfg.max_turns) & ~success
            d.update(
                reward=reward.unsqueeze(-1),
                terminated=success.unsqueeze(-1),
                truncated=trunc.unsqueeze(-1),
                done=(success | trunc).unsqueeze(-1),
            )
        return TensorDict(d, batch_size=[B])

    # -- reset ----------------------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        B = self.cfg.batch_size
        rows = None
        if tensordict is not None and "_reset" in tensordict.keys():  # noqa: SIM118 - TensorDict has no `in`
            rows = tensordict.get("_reset").reshape(B).nonzero().squeeze(-1)
        n = B if rows is None else int(rows.numel())
        fresh = self._new_episodes(n)
        if rows is None:
            state = fresh
        else:
            state = torch.zeros(B, self.state_dim, dtype=torch.long)
            state[rows] = fresh
            # rows that are not reset are taken from the input by TorchRL; fill them with a
            # valid state so the observation is well formed
            if rows.numel() < B:
                keep = torch.ones(B, dtype=torch.bool)
                keep[rows] = False
                prev = tensordict.get("state", None)
                state[keep] = (
                    prev[keep] if prev is not None else fresh[:1].expand(int(keep.sum()), -1)
                )
        return self._out(state, None, None)

    def _new_episodes(self, n: int) -> torch.Tensor:
        state = torch.zeros(n, self.state_dim, dtype=torch.long)
        c, placement, _, _, _ = self._split(state)
        placement.copy_((self._rand(n, self.n_obj) * self.n_loc).long())
        target = (self._rand(n) * self.n_obj).long()
        c[:, Col.TARGET] = target
        c[:, Col.TARGET_LOC] = placement.gather(1, target.unsqueeze(1)).squeeze(1)
        knows = self._rand(n) < self.task.eld_knows_location_prob
        c[:, Col.ELD_KNOWS] = knows.long()
        c[:, Col.INTENDED] = torch.where(knows, c[:, Col.TARGET_LOC], -1)
        c[:, Col.HEL_OT] = c[:, Col.HEL_LOC] = c[:, Col.HEL_SHOWN] = -1
        c[:, Col.LAST_HEL] = 0
        c[:, Col.LAST_LOC] = -1
        # ELD's opening move, drawn from the corpus' openings
        pick = torch.multinomial(self._open_w, n, replacement=True, generator=self._rng)
        opening = self._open_keys[pick]
        self._ground_eld(state, opening[:, 0], opening[:, 1], opening[:, 2:5])
        return state

    # -- step -----------------------------------------------------------------------------
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        state = tensordict.get("state").clone()
        pair = tensordict.get("action").reshape(-1)
        act, da = self._pair_action[pair], self._pair_da[pair]
        codes = self._hel_move(state, act, da)
        eld_action, eld_da, beliefs = self._simulate(self.features.encode(codes, check=False))
        c = state[:, :N_COLS]
        shown_target = (act == HelAction.verify_o) & (c[:, Col.HEL_SHOWN] == c[:, Col.TARGET])
        success = shown_target & (eld_action == EldAction.affirm)
        self._ground_eld(state, eld_action, eld_da, beliefs, hel_act=act)
        c[:, Col.TURN] += 1
        r = self.reward_cfg
        turn = c[:, Col.TURN]
        reward = torch.full((state.shape[0],), float(r.step))
        reward = torch.where((turn >= self.cfg.max_turns) & ~success, float(r.failure), reward)
        reward = torch.where(success, float(r.success), reward)
        return self._out(state, reward, success)

    @torch.no_grad()
    def _simulate(self, feats: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """ELD's answer: action, then a DA among those the task allows for it, and beliefs.

        The heads are drawn (or argmax-ed) separately, except that the DA is restricted to the
        action's DAs (an "affirm" is not uttered as a "reply_n").
        """
        heads = self.simulator.split(self.simulator.logits(feats))
        if self.cfg.simulator_mode == "sample":
            heads = {
                k: v
                - torch.log(-torch.log(torch.rand(v.shape, generator=self._rng).clamp_min(1e-20)))
                for k, v in heads.items()
            }
        action = heads["action"].argmax(-1)
        da = torch.where(self._eld_das[action], heads["da"], -torch.inf).argmax(-1)
        beliefs = torch.stack(
            [heads[h].argmax(-1) for h in ("belief_ot", "belief_l", "belief_o")], -1
        )
        return action, da, beliefs

    def _hel_move(self, state: torch.Tensor, act: torch.Tensor, da: torch.Tensor) -> torch.Tensor:
        """Apply HEL's move to the world; return the simulator's feature codes for it."""
        c, placement, seen, elim, shown = self._split(state)
        B = state.shape[0]
        ar = torch.arange(B)
        is_vot, is_vl, is_vo = (
            act == HelAction.verify_ot,
            act == HelAction.verify_l,
            act == HelAction.verify_o,
        )
        hel_ot, hel_loc = c[:, Col.HEL_OT], c[:, Col.HEL_LOC]
        # Asking again means HEL's value is undetermined (and ELD will give it again).
        hel_ot.masked_fill_(act == HelAction.request_ot, -1)
        hel_loc.masked_fill_(act == HelAction.request_l, -1)
        # verify_l / verify_o without a usable location: HEL picks one it has not seen yet
        # (verify_o: one that holds something)
        occupied = torch.zeros(B, self.n_loc, dtype=torch.bool).scatter_(1, placement, True)
        unusable = (hel_loc < 0) | elim[ar, hel_loc.clamp_min(0)].bool()
        pref = (~seen.bool()).float() * 2 + torch.where(
            is_vo.unsqueeze(1), occupied.float() * 4, 0.0
        )
        pick = (pref + self._rand(B, self.n_loc)).argmax(1)
        need = (is_vl | is_vo) & unusable
        moved = need & (pick != hel_loc)
        hel_loc.copy_(torch.where(need, pick, hel_loc))
        c[:, Col.HEL_SHOWN].masked_fill_(moved, -1)
        loc = hel_loc.clamp_min(0)
        seen[ar[is_vl | is_vo], loc[is_vl | is_vo]] = 1
        # verify_o: take out an object of the believed type, one not shown yet if possible
        at_loc = placement == loc.unsqueeze(1)
        ot_c = hel_ot.clamp_min(0)
        exact = torch.arange(self.n_obj).unsqueeze(0) == ot_c.unsqueeze(1)
        same_kind = self._kind_of.unsqueeze(0) == self._kind_of[ot_c].unsqueeze(1)
        fresh = ~shown.bool()
        score = (
            exact.float() * 8
            + (same_kind & fresh).float() * 4
            + fresh.float() * 2
            + self._rand(B, self.n_obj)
        )
        score = torch.where(at_loc, score, -1.0)
        obj = score.argmax(1)
        obj = torch.where(at_loc.any(1), obj, -1)
        c[:, Col.HEL_SHOWN] = torch.where(is_vo, obj, c[:, Col.HEL_SHOWN])
        shown[ar[is_vo & (obj >= 0)], obj[is_vo & (obj >= 0)]] = 1
        # verify_ot: HEL holds up an object of the type it believes
        held = torch.where(is_vot, hel_ot, torch.where(is_vo, c[:, Col.HEL_SHOWN], -1))
        # negate after looking: "it's not here" (HEL saw its type is not at its location)
        hel_obj_loc = placement.gather(1, ot_c.unsqueeze(1)).squeeze(1)
        absent = (hel_loc >= 0) & seen[ar, loc].bool() & (hel_ot >= 0) & (hel_obj_loc != hel_loc)
        neg_absent = (act == HelAction.negate) & absent
        about_loc = is_vl | is_vo | neg_absent
        # -- the simulator's view of this move (see findrl.modules.features) --
        target, intended = c[:, Col.TARGET], c[:, Col.INTENDED]
        loc_match = torch.where(
            intended < 0,
            int(Match.no_reference),
            torch.where(hel_loc == intended, int(Match.same), int(Match.other)),
        )
        obj_match = torch.where(held == target, int(Match.same), int(Match.other))
        ho = self._ho_of[act]
        ho = torch.where(is_vl & ~self._closed[loc], HO_CODE[HoAction.touch], ho)
        codes = {
            "belief_ot": c[:, Col.B_OT],
            "belief_l": c[:, Col.B_L],
            "belief_o": c[:, Col.B_O],
            "hel_action": act,
            "hel_da": da,
            "pointing_kind": self._pointing_of[act],
            "pointing_match": torch.where(
                self._pointing_of[act] == PointingKind.location, loc_match, int(Match.none)
            ),
            "ho_action": ho,
            "ho_match": torch.where(
                is_vl,
                loc_match,
                torch.where((is_vot | is_vo) & (held >= 0), obj_match, int(Match.none)),
            ),
            "hel_ot": torch.where(
                is_vot | is_vo,
                torch.where(hel_ot == target, int(OtCode.target), int(OtCode.other)),
                int(OtCode.none),
            ),
            "loc_has_target": torch.where(
                about_loc,
                torch.where(hel_loc == c[:, Col.TARGET_LOC], int(Seen.yes), int(Seen.no)),
                int(Seen.none),
            ),
            "shown_is_target": torch.where(
                held >= 0, torch.where(held == target, int(Seen.yes), int(Seen.no)), int(Seen.none)
            ),
            "eld_prev_action": c[:, Col.ELD_ACTION],
            "eld_prev_da": c[:, Col.ELD_DA],
            "ot_given": c[:, Col.OT_GIVEN],
            "l_given": c[:, Col.L_GIVEN],
        }
        # HEL's "not here": ELD now knows the target is not there
        elim[ar[neg_absent], loc[neg_absent]] = 1
        c[:, Col.INTENDED].masked_fill_(neg_absent & (intended == hel_loc), -1)
        hel_loc.masked_fill_(neg_absent, -1)
        c[:, Col.HEL_SHOWN].masked_fill_(neg_absent, -1)
        c[:, Col.LAST_HEL] = act
        c[:, Col.LAST_LOC] = torch.where(neg_absent, -1, torch.where(about_loc, loc, -1))
        return self.features.stack(codes)

    def _ground_eld(
        self,
        state: torch.Tensor,
        action: torch.Tensor,
        da: torch.Tensor,
        beliefs: torch.Tensor,
        hel_act: torch.Tensor | None = None,
    ) -> None:
        """Apply ELD's move to the world: what ELD names, rejects and accepts."""
        c, _, seen, elim, _ = self._split(state)
        B = state.shape[0]
        ar = torch.arange(B)
        gives_ot = (action == EldAction.give_ot) | (action == EldAction.give_ot_l)
        gives_l = (action == EldAction.give_l) | (action == EldAction.give_ot_l)
        # the location ELD names: the one in mind, else a guess among the unsearched
        intended = c[:, Col.INTENDED]
        stale = (intended < 0) | elim[ar, intended.clamp_min(0)].bool()
        open_ = ~elim.bool()
        pref = open_.float() * 2 + (~seen.bool() & open_).float()
        guess = (pref + self._rand(B, self.n_loc)).argmax(1)
        named = torch.where(stale, guess, intended)
        c[:, Col.INTENDED] = torch.where(gives_l, named, intended)
        c[:, Col.OT_HEARD] = (gives_ot & (c[:, Col.OT_GIVEN] == 0)).long()
        c[:, Col.L_HEARD] = (gives_l & (c[:, Col.L_GIVEN] == 0)).long()
        c[:, Col.HEL_OT] = torch.where(gives_ot, c[:, Col.TARGET], c[:, Col.HEL_OT])
        c[:, Col.HEL_LOC] = torch.where(gives_l, named, c[:, Col.HEL_LOC])
        c[:, Col.HEL_SHOWN].masked_fill_(gives_ot | gives_l, -1)
        c[:, Col.OT_GIVEN] |= gives_ot.long()
        c[:, Col.L_GIVEN] |= gives_l.long()
        # a new value is not known to be wrong yet
        c[:, Col.REV_OT].masked_fill_(gives_ot, 0)
        c[:, Col.REV_L].masked_fill_(gives_l, 0)
        c[:, Col.REV_O].masked_fill_(gives_ot | gives_l, 0)
        if hel_act is not None:
            neg = action == EldAction.negate
            last_loc = c[:, Col.LAST_LOC]
            looked = (hel_act == HelAction.verify_l) | (hel_act == HelAction.verify_o)
            not_there = neg & looked & (last_loc >= 0) & (last_loc != c[:, Col.TARGET_LOC])
            elim[ar[not_there], last_loc[not_there]] = 1
            c[:, Col.INTENDED].masked_fill_(not_there & (c[:, Col.INTENDED] == last_loc), -1)
            c[:, Col.REV_L] |= (neg & (hel_act == HelAction.verify_l)).long()
            wrong_ot = c[:, Col.HEL_OT] != c[:, Col.TARGET]
            c[:, Col.REV_OT] |= (
                neg
                & ((hel_act == HelAction.verify_ot) | ((hel_act == HelAction.verify_o) & wrong_ot))
            ).long()
            c[:, Col.REV_O] |= (neg & (hel_act == HelAction.verify_o)).long()
        c[:, Col.B_OT : Col.B_O + 1] = beliefs
        c[:, Col.ELD_ACTION], c[:, Col.ELD_DA] = action, da

    # -- helpers for users ----------------------------------------------------------------
    def pair_index(self, action: str, da: str | None = None) -> int:
        """The agent's action index of HEL's (action, DA); DA defaults to the typical one."""
        da = da or self.task.hel_action(action).das[0]
        try:
            return self.pairs.index((action, da))
        except ValueError:
            raise KeyError(
                f"({action!r}, {da!r}) is not a HEL move of task '{self.task.name}'; "
                f"allowed: {self.pairs}"
            ) from None

    def pairs_of_action(self) -> torch.Tensor:
        """HEL action index of each pair, (P,)."""
        return self._pair_action.clone()


def make_opening(trials: Sequence[Trial], task: FindTask) -> EldOpening:
    return EldOpening.from_trials(trials, task)
