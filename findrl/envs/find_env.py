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
import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from findrl.corpus.schema import Trial
from findrl.envs.rewards import RewardConfig
from findrl.modules.features import (
    BELIEF_HEADS,
    HEAD_NAMES,
    HO_CODE,
    Match,
    OtCode,
    PointingKind,
    Seen,
    SimulatorFeatures,
)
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
#: dtype of ``state``: its values are small, and a small state keeps a step's memory traffic low
STATE_DTYPE = torch.int16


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
    """The Find task, batched; see the module docstring for the spec tree.

    Speed (DESIGN §4): on CPU a vector op over the batch costs a few microseconds whatever its
    length, so a step is kept to a few hundred of them. The state is int16 (one or two cache
    lines a row); what only some rows do (look at a location, name a new one) runs on those
    rows; equal simulator inputs, common in a large batch, go through the network once; lookup
    tables replace one-hot scatters; a partial reset computes only the rows it resets.
    """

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
        self._build_step_tables(B)
        self.observation_spec = Composite(
            observation=Unbounded((B, self.obs_dim), dtype=torch.float32),
            hel_state=Bounded(0, 2, (B, 3), dtype=torch.int64),
            eld_move=Unbounded((B, 2), dtype=torch.int64),
            action_mask=Binary(n=self.n_pairs, shape=(B, self.n_pairs), dtype=torch.bool),
            state=Unbounded((B, self.state_dim), dtype=STATE_DTYPE),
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

    def _build_step_tables(self, batch: int) -> None:
        n_act, n_da, n_obj = len(EldAction), self.n_da, self.n_obj
        # where the blocks of the state start, and each row in the flattened state
        self._placement_at = N_COLS
        self._seen_at = N_COLS + n_obj
        self._elim_at = N_COLS + n_obj + self.n_loc
        self._shown_at = N_COLS + n_obj + 2 * self.n_loc
        self._row_start = torch.arange(0, batch * self.state_dim, self.state_dim)
        # HEL's choice of object (see _look): its score by believed type, for an object not
        # shown yet and for one already shown
        exact = torch.eye(n_obj, dtype=torch.long) * 8
        same_kind = (self._kind_of.unsqueeze(1) == self._kind_of.unsqueeze(0)).long()
        self._score_fresh, self._score_shown = exact + same_kind * 4 + 2, exact
        # the DAs each ELD action allows, (DA, action), as weights
        self._eld_das_w = self._eld_das.T.float().contiguous()
        # simulator inputs as one integer (mixed radix over the feature blocks), so that equal
        # inputs are found with one sort; None if the product of the block sizes overflows
        sizes = [s for _, s in self.features.blocks]
        radix = [math.prod(sizes[i + 1 :]) for i in range(len(sizes))]
        self._radix = radix if math.prod(sizes) < 2**62 else None
        # the observation of every (HEL state, ELD action, ELD DA): a lookup, not a scatter
        i = torch.arange(27 * n_act * n_da)
        hot = torch.stack(
            [
                i // (9 * n_act * n_da),
                3 + i // (3 * n_act * n_da) % 3,
                6 + i // (n_act * n_da) % 3,
                9 + i // n_da % n_act,
                9 + n_act + i % n_da,
            ],
            -1,
        )
        self._obs_table = torch.zeros(len(i), self.obs_dim).scatter_(1, hot, 1.0)
        # the preconditions' mask for (O_T given, L given)
        given = torch.tensor([[0, 0], [0, 1], [1, 0], [1, 1]], dtype=torch.bool)
        self._mask_table = (~self._need_ot | given[:, :1]) & (~self._need_l | given[:, 1:])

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

    def _starts(self, state: torch.Tensor) -> torch.Tensor:
        n, k = state.shape
        if n <= self._row_start.numel():
            return self._row_start[:n]
        return torch.arange(0, n * k, k)

    def _cells(self, state: torch.Tensor, block: int, idx: torch.Tensor) -> torch.Tensor:
        """``state[b, block + idx[b]]`` for each row ``b`` (one gather, not per-row indexing)."""
        return state.reshape(-1)[block:].index_select(0, self._starts(state) + idx)

    def _mark(self, state: torch.Tensor, block: int, idx: torch.Tensor, rows: torch.Tensor):
        """``state[b, block + idx[b]] = 1`` where ``rows[b]``, in place (``state`` contiguous)."""
        flat = state.view(-1)[block:]
        i = self._starts(state) + idx
        flat.index_put_((i,), flat.index_select(0, i) | rows)

    def _rand(self, *shape: int) -> torch.Tensor:
        return torch.rand(shape, generator=self._rng)

    def _rands(self, n: int, *widths: int) -> list[torch.Tensor]:
        """Uniforms ``(n, w)`` for each width: the numbers of one ``torch.rand`` per width, in
        order, from a single call."""
        flat = torch.rand(n * sum(widths), generator=self._rng)
        parts = flat.split([n * w for w in widths])
        return [u.view(n, w) for u, w in zip(parts, widths, strict=True)]

    def _set_seed(self, seed: int | None) -> None:
        self._rng.manual_seed(0 if seed is None else seed)

    # -- observation ----------------------------------------------------------------------
    def hel_state(self, state: torch.Tensor) -> torch.Tensor:
        """HEL's (O_T, L, O) from the world: 0 undetermined, 1 matches ELD's, 2 differs."""
        c = state[:, :N_COLS]
        target, ot, hl, sh = (c[:, k] for k in (Col.TARGET, Col.HEL_OT, Col.HEL_LOC, Col.HEL_SHOWN))
        ot = torch.where(ot < 0, 0, torch.where(ot == target, 1, 2))
        bad_l = (hl != c[:, Col.INTENDED]) | (
            self._cells(state, self._elim_at, hl.clamp_min(0)) != 0
        )
        l = torch.where(hl < 0, 0, torch.where(bad_l, 2, 1))
        o = torch.where(sh < 0, 0, torch.where(sh == target, 1, 2))
        if self.cfg.observation == "realistic":
            # a mismatch shows once ELD has revealed it
            ot, l, o = (
                torch.where((s == 2) & (c[:, k] == 0), 1, s)
                for s, k in ((ot, Col.REV_OT), (l, Col.REV_L), (o, Col.REV_O))
            )
        return torch.stack([ot, l, o], -1)

    def observe(self, state: torch.Tensor) -> dict[str, torch.Tensor]:
        """The observation entries of a state (transforms that change the state call this)."""
        c = state[:, :N_COLS]
        hs = self.hel_state(state)
        n_act, n_da = len(EldAction), self.n_da
        key = torch.add(hs[:, 2], hs[:, 1], alpha=3).add_(hs[:, 0], alpha=9).mul_(n_act * n_da)
        key.add_(c[:, Col.ELD_ACTION], alpha=n_da).add_(c[:, Col.ELD_DA])
        given = torch.add(c[:, Col.L_GIVEN], c[:, Col.OT_GIVEN], alpha=2).int()
        return {
            "observation": self._obs_table.index_select(0, key),
            "hel_state": hs,
            "eld_move": c[:, Col.ELD_ACTION : Col.ELD_DA + 1].long(),
            "action_mask": self._mask_table.index_select(0, given),
        }

    def _out(self, state, reward=None, success=None, trunc=None) -> dict[str, torch.Tensor]:
        d = dict(self.observe(state), state=state)
        if reward is None:
            zero = torch.zeros(state.shape[0], 1, dtype=torch.bool)
            d.update(done=zero, terminated=zero.clone(), truncated=zero.clone())
        else:
            d.update(
                reward=reward.unsqueeze(-1),
                terminated=success.unsqueeze(-1),
                truncated=trunc.unsqueeze(-1),
                done=(success | trunc).unsqueeze(-1),
            )
        return d

    # -- reset ----------------------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        B = self.cfg.batch_size
        reset = None if tensordict is None else tensordict.get("_reset", None)
        if reset is None or bool(reset.all()):
            return TensorDict(self._out(self._new_episodes(B)), batch_size=[B])
        # Only the reset rows are computed. TorchRL takes the other rows from the input
        # (EnvBase.reset -> _update_during_reset): they are placeholders (zeros) here.
        rows = reset.reshape(B).nonzero().squeeze(-1)
        part = self._out(self._new_episodes(rows.numel()))
        full = {k: v.new_zeros((B, *v.shape[1:])).index_copy_(0, rows, v) for k, v in part.items()}
        return TensorDict(full, batch_size=[B])

    def _new_episodes(self, n: int) -> torch.Tensor:
        state = torch.zeros(n, self.state_dim, dtype=STATE_DTYPE)
        c, placement, _, _, _ = self._split(state)
        u_place, u_target, u_knows = self._rands(n, self.n_obj, 1, 1)
        placement.copy_(u_place * self.n_loc)  # truncates to the location index
        target = (u_target.squeeze(1) * self.n_obj).long()
        c[:, Col.TARGET] = target
        c[:, Col.TARGET_LOC] = self._cells(state, self._placement_at, target)
        knows = u_knows.squeeze(1) < self.task.eld_knows_location_prob
        c[:, Col.ELD_KNOWS] = knows
        c[:, Col.INTENDED] = torch.where(knows, c[:, Col.TARGET_LOC], -1)
        c[:, Col.HEL_OT : Col.HEL_SHOWN + 1] = -1
        c[:, Col.LAST_HEL] = 0
        c[:, Col.LAST_LOC] = -1
        # ELD's opening move, drawn from the corpus' openings
        pick = torch.multinomial(self._open_w, n, replacement=True, generator=self._rng)
        opening = self._open_keys[pick]
        u_guess = self._rand(n, self.n_loc)
        self._ground_eld(state, opening[:, 0], opening[:, 1], opening[:, 2:5], u_guess)
        return state

    # -- step -----------------------------------------------------------------------------
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        state = tensordict.get("state").clone(memory_format=torch.contiguous_format)
        B = state.shape[0]
        pair = tensordict.get("action").reshape(-1)
        act = self._pair_action[pair]
        n_sim = len(HEAD_NAMES) if self.cfg.simulator_mode == "sample" else 0
        u_pick, u_obj, u_sim, u_guess = self._rands(B, self.n_loc, self.n_obj, n_sim, self.n_loc)
        codes = self._hel_move(state, act, self._pair_da[pair], u_pick, u_obj)
        eld_action, eld_da, beliefs = self._simulate(codes, u_sim)
        c = state[:, :N_COLS]
        shown_target = (act == HelAction.verify_o) & (c[:, Col.HEL_SHOWN] == c[:, Col.TARGET])
        success = shown_target & (eld_action == EldAction.affirm)
        self._ground_eld(state, eld_action, eld_da, beliefs, u_guess, hel_act=act)
        turn = c[:, Col.TURN] + 1
        c[:, Col.TURN] = turn
        trunc = (turn >= self.cfg.max_turns) & ~success
        r = self.reward_cfg
        reward = torch.where(
            success, float(r.success), torch.where(trunc, float(r.failure), float(r.step))
        )
        return TensorDict(self._out(state, reward, success, trunc), batch_size=[B])

    @torch.no_grad()
    def _simulate(
        self, codes: list[torch.Tensor], u: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """ELD's answer: action, then a DA among those the task allows for it, and beliefs.

        The heads are drawn (or argmax-ed) separately, except that the DA is restricted to the
        action's DAs (an "affirm" is not uttered as a "reply_n"). The network sees each
        distinct input once (with a random policy about 1,500 of 8,192). A draw is by inverse
        CDF, from one uniform per head (``u``: beliefs, action, DA).
        """
        if self._radix is None:
            inputs, inv = torch.unique(torch.stack(codes, -1), dim=0, return_inverse=True)
        else:
            key = codes[-1].long()
            for code, r in zip(codes[:-1], self._radix[:-1], strict=True):
                key = torch.add(key, code, alpha=r)
            key, inv = torch.unique(key, return_inverse=True)
            inputs = key.unsqueeze(1) // torch.tensor(self._radix) % self.features.sizes
        feats = self.features.encode(inputs, check=False)
        heads = self.simulator.split(self.simulator.logits(feats))
        if self.cfg.simulator_mode == "argmax":
            action = heads["action"].argmax(-1)
            da = torch.where(self._eld_das[action], heads["da"], -torch.inf).argmax(-1)
            beliefs = torch.stack([heads[h].argmax(-1) for h in BELIEF_HEADS], -1)
            return action[inv], da[inv], beliefs[inv]
        # inverse CDF, heads laid out (value, row) so that each op runs along the batch
        u = u.T
        drawn = [_draw(_cdf(heads[h]).T, inv, u[i]) for i, h in enumerate(BELIEF_HEADS)]
        action = _draw(_cdf(heads["action"]).T, inv, u[3])
        p = heads["da"] - heads["da"].amax(-1, keepdim=True)
        p = p.exp_().T.contiguous().index_select(1, inv) * self._eld_das_w.index_select(1, action)
        da = _draw(p.cumsum_(0), None, u[4])
        return action, da, torch.stack(drawn, -1)

    def _hel_move(
        self,
        state: torch.Tensor,
        act: torch.Tensor,
        da: torch.Tensor,
        u_pick: torch.Tensor,
        u_obj: torch.Tensor,
    ) -> list[torch.Tensor]:
        """Apply HEL's move to the world; return the simulator's feature codes for it, one
        tensor per block in :class:`SimulatorFeatures` order."""
        c = state[:, :N_COLS]
        is_vot, is_vl, is_vo = (
            act == HelAction.verify_ot,
            act == HelAction.verify_l,
            act == HelAction.verify_o,
        )
        looks = is_vl | is_vo
        # Asking again means HEL's value is undetermined (and ELD will give it again).
        hel_ot = torch.where(act == HelAction.request_ot, -1, c[:, Col.HEL_OT])
        c[:, Col.HEL_OT] = hel_ot
        c[:, Col.HEL_LOC] = torch.where(act == HelAction.request_l, -1, c[:, Col.HEL_LOC])
        rows = looks.nonzero().squeeze(1)
        if rows.numel():
            u_pick, u_obj = u_pick.index_select(0, rows), u_obj.index_select(0, rows)
            self._look(state, rows, is_vo.index_select(0, rows), u_pick, u_obj)
        hel_loc, hel_shown = c[:, Col.HEL_LOC], c[:, Col.HEL_SHOWN]
        loc = hel_loc.clamp_min(0)
        # verify_ot: HEL holds up an object of the type it believes
        held = torch.where(is_vot, hel_ot, torch.where(is_vo, hel_shown, -1))
        # negate after looking: "it's not here" (HEL saw its type is not at its location)
        absent = (
            (hel_loc >= 0)
            & (self._cells(state, self._seen_at, loc) != 0)
            & (hel_ot >= 0)
            & (self._cells(state, self._placement_at, hel_ot.clamp_min(0)) != hel_loc)
        )
        neg_absent = (act == HelAction.negate) & absent
        about_loc = looks | neg_absent
        # -- the simulator's view of this move (see findrl.modules.features) --
        target, intended = c[:, Col.TARGET], c[:, Col.INTENDED]
        loc_match = torch.where(
            intended < 0,
            int(Match.no_reference),
            torch.where(hel_loc == intended, int(Match.same), int(Match.other)),
        )
        obj_match = torch.where(held == target, int(Match.same), int(Match.other))
        pointing = self._pointing_of[act]
        touch = is_vl & ~self._closed[loc.long()]
        codes = {
            "belief_ot": c[:, Col.B_OT],
            "belief_l": c[:, Col.B_L],
            "belief_o": c[:, Col.B_O],
            "hel_action": act,
            "hel_da": da,
            "pointing_kind": pointing,
            "pointing_match": torch.where(
                pointing == PointingKind.location, loc_match, int(Match.none)
            ),
            "ho_action": torch.where(touch, HO_CODE[HoAction.touch], self._ho_of[act]),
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
        codes = [codes[n] for n in self.features.names]
        # HEL's "not here": ELD now knows the target is not there
        self._mark(state, self._elim_at, loc, neg_absent)
        c[:, Col.INTENDED] = torch.where(neg_absent & (intended == hel_loc), -1, intended)
        c[:, Col.LAST_LOC] = torch.where(about_loc & ~neg_absent, loc, -1)
        c[:, Col.HEL_LOC] = torch.where(neg_absent, -1, hel_loc)
        c[:, Col.HEL_SHOWN] = torch.where(neg_absent, -1, hel_shown)
        c[:, Col.LAST_HEL] = act
        return codes

    def _look(
        self,
        state: torch.Tensor,
        rows: torch.Tensor,
        is_vo: torch.Tensor,
        u_pick: torch.Tensor,
        u_obj: torch.Tensor,
    ) -> None:
        """HEL's verify_l / verify_o (``is_vo``) in ``rows``: without a usable location HEL
        picks one it has not seen yet (verify_o: one that holds something) and looks there;
        verify_o takes out an object of the believed type, one not shown yet if possible.
        Ties are broken at random (``u_pick``, ``u_obj``)."""
        sub = state.index_select(0, rows)
        c, placement, seen, elim, shown = self._split(sub)
        hel_loc = c[:, Col.HEL_LOC].long()
        unusable = (hel_loc < 0) | (elim.gather(1, hel_loc.clamp_min(0).unsqueeze(1)) != 0).squeeze(
            1
        )
        place = placement.long()
        occupied = torch.zeros_like(seen, dtype=torch.bool).scatter_(1, place, True)
        pref = (seen == 0) * 2 + (occupied & is_vo.unsqueeze(1)) * 4
        pick = (pref + u_pick).argmax(1)
        moved = unusable & (pick != hel_loc)
        hel_loc = torch.where(unusable, pick, hel_loc)
        c[:, Col.HEL_SHOWN].masked_fill_(moved, -1)
        seen.scatter_(1, hel_loc.unsqueeze(1), 1)
        # verify_o
        ot_c = c[:, Col.HEL_OT].long().clamp_min(0)
        score = torch.where(shown == 0, self._score_fresh[ot_c], self._score_shown[ot_c])
        at_loc = place == hel_loc.unsqueeze(1)
        obj = torch.where(at_loc, score + u_obj, -1.0).argmax(1)
        obj = torch.where(at_loc.any(1), obj, -1)
        c[:, Col.HEL_SHOWN] = torch.where(is_vo, obj, c[:, Col.HEL_SHOWN])
        vo_rows = (is_vo & (obj >= 0)).nonzero().squeeze(1)
        shown[vo_rows, obj[vo_rows]] = 1
        c[:, Col.HEL_LOC] = hel_loc
        state.index_copy_(0, rows, sub)

    def _ground_eld(
        self,
        state: torch.Tensor,
        action: torch.Tensor,
        da: torch.Tensor,
        beliefs: torch.Tensor,
        u_guess: torch.Tensor,
        hel_act: torch.Tensor | None = None,
    ) -> None:
        """Apply ELD's move to the world: what ELD names, rejects and accepts."""
        c = state[:, :N_COLS]
        gives_ot = (action == EldAction.give_ot) | (action == EldAction.give_ot_l)
        gives_l = (action == EldAction.give_l) | (action == EldAction.give_ot_l)
        gives = gives_ot | gives_l
        # the location ELD names: the one in mind, else a guess among the unsearched
        intended = c[:, Col.INTENDED]
        stale = (intended < 0) | (self._cells(state, self._elim_at, intended.clamp_min(0)) != 0)
        rows = (gives_l & stale).nonzero().squeeze(1)
        named = intended
        if rows.numel():
            _, _, seen, elim, _ = self._split(state.index_select(0, rows))
            open_ = elim == 0
            guess = ((open_ * 2 + (open_ & (seen == 0))) + u_guess.index_select(0, rows)).argmax(1)
            named = intended.index_copy(0, rows, guess.to(intended.dtype))
        intended = torch.where(gives_l, named, intended)
        hel_ot = torch.where(gives_ot, c[:, Col.TARGET], c[:, Col.HEL_OT])
        c[:, Col.OT_HEARD] = gives_ot & (c[:, Col.OT_GIVEN] == 0)
        c[:, Col.L_HEARD] = gives_l & (c[:, Col.L_GIVEN] == 0)
        c[:, Col.HEL_OT] = hel_ot
        c[:, Col.HEL_LOC] = torch.where(gives_l, named, c[:, Col.HEL_LOC])
        c[:, Col.HEL_SHOWN] = torch.where(gives, -1, c[:, Col.HEL_SHOWN])
        c[:, Col.OT_GIVEN] |= gives_ot
        c[:, Col.L_GIVEN] |= gives_l
        # a new value is not known to be wrong yet
        rev_ot = torch.where(gives_ot, 0, c[:, Col.REV_OT])
        rev_l = torch.where(gives_l, 0, c[:, Col.REV_L])
        rev_o = torch.where(gives, 0, c[:, Col.REV_O])
        if hel_act is not None:
            neg = action == EldAction.negate
            last_loc = c[:, Col.LAST_LOC]
            looked = (hel_act == HelAction.verify_l) | (hel_act == HelAction.verify_o)
            not_there = neg & looked & (last_loc >= 0) & (last_loc != c[:, Col.TARGET_LOC])
            self._mark(state, self._elim_at, last_loc.clamp_min(0), not_there)
            intended = torch.where(not_there & (intended == last_loc), -1, intended)
            rev_l = rev_l | (neg & (hel_act == HelAction.verify_l))
            wrong_ot = hel_ot != c[:, Col.TARGET]
            rev_ot = rev_ot | (
                neg
                & ((hel_act == HelAction.verify_ot) | ((hel_act == HelAction.verify_o) & wrong_ot))
            )
            rev_o = rev_o | (neg & (hel_act == HelAction.verify_o))
        c[:, Col.INTENDED] = intended
        c[:, Col.REV_OT], c[:, Col.REV_L], c[:, Col.REV_O] = rev_ot, rev_l, rev_o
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


def _cdf(logits: torch.Tensor) -> torch.Tensor:
    """Cumulative softmax over the last dim, its last entry exactly 1 (a draw ``u < 1`` then
    always lands on an entry of positive probability)."""
    c = (logits - logits.amax(-1, keepdim=True)).exp_().cumsum_(-1)
    return c / c[..., -1:]


def _draw(cdf: torch.Tensor, inv: torch.Tensor | None, u: torch.Tensor) -> torch.Tensor:
    """Inverse-CDF draws: ``cdf`` (values, inputs), ``inv`` each row's input (None: ``cdf`` is
    per row, unnormalised), ``u`` one uniform per row -> the drawn value of each row."""
    cdf = cdf.contiguous().index_select(1, inv) if inv is not None else cdf / cdf[-1:]
    return (cdf <= u).sum(0)


def make_opening(trials: Sequence[Trial], task: FindTask) -> EldOpening:
    return EldOpening.from_trials(trials, task)
