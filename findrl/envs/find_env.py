"""FindEnv: the Find task as a batched TorchRL environment around the neural user simulator.

One step is one *turn*: HEL's move (a (dialogue act, action) pair, the agent's action) is
applied to the world, the user simulator answers as ELD, ELD's action is grounded in the world
(which location ELD names, what HEL finds when it opens a location or takes an object out),
and HEL's state is updated. Every part is a tensor operation over the batch; there is no Python
loop over episodes. Episodes start with ELD's opening move, drawn from the corpus' openings.
With a user model (``FindEnv(..., user=PersonaUser(persona))``, :mod:`findrl.participants`)
the user opens and answers instead of the simulator, from the true world state.

The whole episode state lives in the tensordict (``"state"``, one int16 row per episode), as
in TorchRL's stateless envs: transforms such as :class:`~findrl.envs.transforms.ErrorInjection`
can change what HEL heard, partial resets keep the rows that are not reset, and a rollout can
be replayed from any state.

Spec tree (``B`` the batch size, ``P`` the number of (DA, action) pairs, ``K`` the state width)::

    observation_spec: Composite(
        observation: Unbounded(B, obs_dim, float32)   # HEL's state one-hot, ELD action, ELD DA
        hel_state:   Bounded(B, 3, int64, 0..2)       # (O_T, L, O) as HEL observes it
        eld_move:    Unbounded(B, 2, int64)           # ELD's last (action, DA) indices
        action_mask: Binary(B, P, bool)               # the paper's preconditions
        state:       Unbounded(B, K, int16))          # the world (see :class:`Col`)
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
import itertools
import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F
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

if TYPE_CHECKING:
    from findrl.participants.batched import EldAnswer, PersonaUser


class Col(enum.IntEnum):
    """Columns of the ``state`` tensor (after them: placement, seen, eliminated, shown, then
    a user model's memory columns, see ``FindEnv(user=...)``)."""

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
#: dtype of ``state``: its values are small, and a small state keeps a step's memory traffic low.
STATE_DTYPE = torch.int16
#: The input entry by which :class:`~findrl.envs.transforms.ErrorInjection` asks a step or a
#: reset to let HEL mishear what ELD says: ``(p_ot, p_l)`` in each row.
MISHEAR = "_mishear"

# The simulator's feature blocks that are columns of the state, and those columns.
_STATE_BLOCKS = ("belief_ot", "belief_l", "belief_o", "eld_prev_action", "eld_prev_da")
_STATE_BLOCKS += ("ot_given", "l_given")
_STATE_COLS = (Col.B_OT, Col.B_L, Col.B_O, Col.ELD_ACTION, Col.ELD_DA, Col.OT_GIVEN, Col.L_GIVEN)
_REVEALED = (Col.REV_OT, Col.REV_L, Col.REV_O)
# Runs of consecutive columns written at once (see _put): by a new episode, HEL's move, ELD's.
_WORLD_COLS = (Col.TARGET, Col.TARGET_LOC, Col.ELD_KNOWS, Col.INTENDED)
_HEL_COLS = (Col.INTENDED, Col.HEL_OT, Col.HEL_LOC, Col.HEL_SHOWN)
_LAST_COLS = (Col.LAST_HEL, Col.LAST_LOC)
_ELD_COLS = (Col.INTENDED, Col.HEL_OT, Col.HEL_LOC, Col.HEL_SHOWN, Col.OT_GIVEN, Col.L_GIVEN)
_ELD_COLS += (Col.B_OT, Col.B_L, Col.B_O, Col.ELD_ACTION, Col.ELD_DA)
_NEWS_COLS = (Col.REV_OT, Col.REV_L, Col.REV_O, Col.OT_HEARD, Col.L_HEARD)
for _run in (_WORLD_COLS, _HEL_COLS, _LAST_COLS, _ELD_COLS, _NEWS_COLS):
    assert list(_run) == list(range(_run[0], _run[-1] + 1)), _run
# The batch size from which _simulate looks for equal moves (below, it costs more than it saves).
_DEDUP_FROM = 256
# The fewest rows the simulator's network sees at once (see FindEnv._move_tables).
_NET_ROWS = 64
# The most moves whose tables an env keeps (a move's are 47 floats for the study's task; a
# random policy at batch 8192 meets about 12,000 in 600 steps).
_CACHE_MOVES = 1 << 15
# The table sizes of _distinct: primes, the largest below each power of 2.
_TABLE_SIZES = (61, 127, 251, 509, 1021, 2039, 4093, 8191, 16381, 32749, 65521, 131071, 262139)
_TABLE_SIZES += (524287, 1048573, 2097143, 4194301, 8388593, 16777213)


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
        if not 1 <= self.max_turns <= torch.iinfo(STATE_DTYPE).max:
            raise ValueError(
                f"env.max_turns = {self.max_turns!r}: expected at least 1 and at most "
                f"{torch.iinfo(STATE_DTYPE).max} (the state's dtype)"
            )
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
    rows; the simulator's draw tables are kept by move across steps, so that the network sees
    only moves not seen before; lookup tables replace one-hot scatters; a partial reset
    computes only the rows it resets and merges them by copying (:func:`merge_partial_reset`).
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
        user: PersonaUser | None = None,
    ) -> None:
        """``user``: a batched user model (:class:`~findrl.participants.PersonaUser`) that
        answers instead of the simulator and opens the episodes instead of the corpus'
        openings (the simulator then only fixes the feature layout)."""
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
        self.user = user
        self._knows_prob = task.eld_knows_location_prob
        if user is not None:  # its memory columns come after the world's
            user.bind(self, self.state_dim)
            self.state_dim += user.memory_cols
            if user.knows_location_prob is not None:
                self._knows_prob = user.knows_location_prob
        B = cfg.batch_size
        self._build_step_tables(B)
        self._cache_token: tuple | None = None  # see _cache_valid
        self._cache_clear()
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
        self.pairs: list[tuple[str, str]] = list(task.hel_pairs)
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
        # the DAs of each ELD action (action, k), padded with DA 0
        k = int(self._eld_das.sum(1).max())
        das = [d.nonzero().squeeze(1).tolist() for d in self._eld_das]
        self._eld_da_list = torch.tensor([d + [0] * (k - len(d)) for d in das])
        sizes = {self.simulator.head_sizes[h] for h in BELIEF_HEADS}
        assert len(sizes) == 1, "the belief heads are drawn together"
        self._belief_size = sizes.pop()
        # The distributions of _tables, as logit rows (value, distribution), padded with the
        # row past the logits (-inf): the belief heads, ELD's action, the DA of each action.
        size = self.simulator.head_sizes
        at = dict(zip(HEAD_NAMES, itertools.accumulate(size[h] for h in HEAD_NAMES), strict=True))
        at = {h: at[h] - size[h] for h in HEAD_NAMES}  # where each head's logits start
        dists = [[at[h] + j for j in range(size[h])] for h in BELIEF_HEADS]
        dists.append([at["action"] + j for j in range(n_act)])
        dists += [[at["da"] + j for j in d] for d in das]
        n_values, pad = max(map(len, dists)), self.simulator.n_outputs
        rows = [[d[j] if j < len(d) else pad for d in dists] for j in range(n_values)]
        self._dist_logit = torch.tensor(rows).flatten()
        self._dist_shape = (n_values, len(dists))
        # the rows _draw_all reads: (value, head) of the beliefs, the action's, (value, action)
        # of the DA; each without the last value
        n_b, D = len(BELIEF_HEADS), len(dists)
        table = [j * D + h for j in range(self._belief_size - 1) for h in range(n_b)]
        table += [j * D + n_b for j in range(n_act - 1)]
        table += [j * D + n_b + 1 + a for j in range(k - 1) for a in range(n_act)]
        self._table_rows = torch.tensor(table)
        # The simulator's input is a function of a few facts of each move (see _move_codes).
        # A row's facts as one integer (mixed radix) find the distinct inputs (see _distinct);
        # None if the product of their sizes overflows.
        blocks = dict(self.features.blocks)
        sizes = [self.n_pairs, len(Match), 3, 3, 2, 2, 2] + [blocks[b] for b in _STATE_BLOCKS]
        radix = [math.prod(sizes[i + 1 :]) for i in range(len(sizes))]
        self._radix = radix if math.prod(sizes) < 2**62 else None
        self._key_dtype = torch.int32 if math.prod(sizes) < 2**31 else torch.long
        # what each ELD action gives
        self._gives_ot = torch.zeros(len(EldAction), dtype=torch.bool)
        self._gives_l = torch.zeros(len(EldAction), dtype=torch.bool)
        self._gives_ot[[EldAction.give_ot, EldAction.give_ot_l]] = True
        self._gives_l[[EldAction.give_l, EldAction.give_ot_l]] = True
        # the pairs whose codes say how HEL's location stands to ELD's
        act = self._pair_action
        points_at = self._pointing_of[act] == PointingKind.location
        self._pair_uses_loc = points_at | (act == HelAction.verify_l)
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
            state[:, o + n_obj + 2 * n_loc : o + 2 * n_obj + 2 * n_loc],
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
        at = rows.nonzero().squeeze(1)  # few rows: a fill there, not a write of every row
        i = self._starts(state).index_select(0, at).add_(idx.index_select(0, at))
        state.view(-1)[block:].index_fill_(0, i, 1)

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
        return torch.stack(self._hel_state(state), -1)

    def _hel_state(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        c = state[:, :N_COLS]
        target, hl = c[:, Col.TARGET], c[:, Col.HEL_LOC]
        known = hl >= 0
        bad_l = (hl != c[:, Col.INTENDED]) | (
            self._cells(state, self._elim_at, hl.clamp_min(0)) != 0
        )
        s = (
            _match(c[:, Col.HEL_OT], target),
            known.long() + (known & bad_l),
            _match(c[:, Col.HEL_SHOWN], target),
        )
        if self.cfg.observation == "realistic":
            # a mismatch shows once ELD has revealed it
            s = tuple(
                x - ((x == 2) & (c[:, k] == 0)).long() for x, k in zip(s, _REVEALED, strict=True)
            )
        return s

    def observe(self, state: torch.Tensor) -> dict[str, torch.Tensor]:
        """The observation entries of a state (transforms that change the state call this)."""
        c = state[:, :N_COLS]
        ot, l, o = self._hel_state(state)
        n_act, n_da = len(EldAction), self.n_da
        key = torch.add(o, l, alpha=3).add_(ot, alpha=9).mul_(n_act * n_da)
        key.add_(c[:, Col.ELD_ACTION], alpha=n_da).add_(c[:, Col.ELD_DA])
        given = torch.add(c[:, Col.L_GIVEN], c[:, Col.OT_GIVEN], alpha=2).int()
        return {
            "observation": self._obs_table.index_select(0, key),
            "hel_state": torch.stack([ot, l, o], -1),
            "eld_move": c[:, Col.ELD_ACTION : Col.ELD_DA + 1].long(),
            "action_mask": self._mask_table.index_select(0, given),
        }

    def _out(
        self,
        state: torch.Tensor,
        reward: torch.Tensor | None = None,
        success: torch.Tensor | None = None,
        trunc: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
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
            return TensorDict(self._out(self._new_episodes(B, tensordict)), batch_size=[B])
        # Only the reset rows are computed: TorchRL takes the others from the input
        # (EnvBase.reset -> _update_during_reset), so they are left unset here (done: False).
        rows = reset.reshape(B).nonzero().squeeze(-1)
        part = self._out(self._new_episodes(rows.numel(), tensordict))
        full = {}
        for k, v in part.items():
            blank = v.new_zeros if k in self.done_keys else v.new_empty
            full[k] = blank((B, *v.shape[1:])).index_copy_(0, rows, v)
        return TensorDict(full, batch_size=[B])

    def _reset_proc_data(
        self, tensordict: TensorDictBase | None, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        self._complete_done(self.full_done_spec, tensordict_reset)
        self._reset_check_done(tensordict, tensordict_reset)
        merged = merge_partial_reset(tensordict, tensordict_reset, self.reset_keys)
        return super()._reset_proc_data(tensordict, tensordict_reset) if merged is None else merged

    def _new_episodes(self, n: int, request: TensorDictBase | None = None) -> torch.Tensor:
        """``n`` new episodes, after ELD's opening move (HEL may mishear it: ``request``, the
        reset's input, see :meth:`_ground_eld`)."""
        state = torch.zeros(n, self.state_dim, dtype=STATE_DTYPE)
        c, placement, _, _, _ = self._split(state)
        u_place, u_target, u_knows = self._rands(n, self.n_obj, 1, 1)
        placement.copy_(u_place * self.n_loc)  # truncates to the location index
        target = (u_target.squeeze(1) * self.n_obj).long()
        target_loc = self._cells(state, self._placement_at, target)
        knows = u_knows.squeeze(1) < self._knows_prob
        intended = torch.where(knows, target_loc, -1)
        _put(state, _WORLD_COLS, target, target_loc, knows, intended)
        c[:, Col.HEL_OT : Col.HEL_SHOWN + 1] = -1
        c[:, Col.LAST_LOC] = -1  # LAST_HEL: none (0)
        if self.user is not None:  # the user model's opening
            answer = self.user.open(state)
            self._ground_eld(state, answer.action, answer.da, answer.beliefs, None, request, answer)
            return state
        # ELD's opening move, drawn from the corpus' openings
        if n:
            pick = torch.multinomial(self._open_w, n, replacement=True, generator=self._rng)
        else:  # a reset of no row
            pick = torch.zeros(0, dtype=torch.long)
        opening = self._open_keys[pick]
        self._ground_eld(state, opening[:, 0], opening[:, 1], opening[:, 2:5].T, None, request)
        return state

    # -- step -----------------------------------------------------------------------------
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        state = tensordict.get("state").clone(memory_format=torch.contiguous_format)
        B = state.shape[0]
        pair = tensordict.get("action").reshape(-1)
        act = self._pair_action.index_select(0, pair)
        facts = self._hel_move(state, pair, act)
        c = state[:, :N_COLS]
        answer = None
        if self.user is None:
            eld_action, eld_da, beliefs = self._simulate(facts)
        else:
            answer = self.user.respond(state, act, facts[4])  # facts[4]: HEL's "not here"
            eld_action, eld_da, beliefs = answer.action, answer.da, answer.beliefs
            self._change_target(state, answer.target)
        shown_target = (act == HelAction.verify_o) & (c[:, Col.HEL_SHOWN] == c[:, Col.TARGET])
        success = shown_target & (eld_action == EldAction.affirm)
        self._ground_eld(state, eld_action, eld_da, beliefs, act, tensordict, answer)
        turn = c[:, Col.TURN] + 1
        c[:, Col.TURN] = turn
        trunc = (turn >= self.cfg.max_turns) & ~success
        if answer is not None:  # a user who gives up ends the episode as a failure
            trunc |= answer.quit & ~success
        r = self.reward_cfg
        reward = torch.where(
            success, float(r.success), torch.where(trunc, float(r.failure), float(r.step))
        )
        return TensorDict(self._out(state, reward, success, trunc), batch_size=[B])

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

    @torch.no_grad()
    def _simulate(self, facts: list[torch.Tensor]) -> tuple[torch.Tensor, ...]:
        """ELD's answer: action, then a DA among those the task allows for it, and beliefs.

        The heads are drawn (or argmax-ed) separately, except that the DA is restricted to the
        action's DAs (an "affirm" is not uttered as a "reply_n"). What a move's draws need
        (see :meth:`_tables`) is kept across steps by the move's key, so that the network
        sees only moves not seen before, each once (with a random policy at batch 8,192:
        about 1,500 distinct moves a step, of them after a few hundred steps some ten new).
        A draw is by inverse CDF, one uniform per head.
        """
        n = facts[0].shape[0]
        if self._radix is None:
            if n < _DEDUP_FROM:
                inv = torch.arange(n)
            else:
                facts, inv = torch.unique(torch.stack(facts, -1), dim=0, return_inverse=True)
                facts = facts.unbind(-1)
            return self._draw_all(self._move_tables(facts), inv)
        key = facts[-1].to(self._key_dtype)
        for fact, r in zip(facts[:-1], self._radix[:-1], strict=True):
            key.add_(fact, alpha=r)
        if not self._cache_valid():
            if n < _DEDUP_FROM:
                return self._draw_all(self._move_tables(facts), torch.arange(n))
            first, inv = _distinct(key.long())  # the facts of one row per distinct move
            return self._draw_all(self._move_tables([f.index_select(0, first) for f in facts]), inv)
        entry = self._cache_find(key)
        miss = (entry < 0).nonzero().squeeze(1)
        if miss.numel():
            new, at = torch.unique(key.index_select(0, miss), return_inverse=True)
            rows = miss.new_empty(new.shape).scatter_(0, at, miss)  # a row of each new move
            tables = self._move_tables([f.index_select(0, rows) for f in facts])
            entry.index_copy_(0, miss, self._cache_add(new, tables).index_select(0, at))
        return self._draw_all(self._cache_table, entry)

    def _move_tables(self, facts: Sequence[torch.Tensor]) -> torch.Tensor:
        """:meth:`_tables` of some moves, from their facts. A few moves are padded to
        :data:`_NET_ROWS` (copies of the first), so that a move's tables do not depend on how
        many moves are computed with it (a small matmul takes another kernel)."""
        codes = torch.stack(self._move_codes(*facts), -1)
        m = codes.shape[0]
        if 0 < m < _NET_ROWS:
            codes = torch.cat([codes, codes[:1].expand(_NET_ROWS - m, -1)])
        return self._tables(self._logits(codes))[:, :m]

    def _tables(self, logits: torch.Tensor) -> torch.Tensor:
        """What the draws of each move need, ``(rows, moves)``: for ``argmax`` the answer
        (action, DA, beliefs); else the inverse-CDF tables, laid out (value, move) so that
        each op runs along the batch: beliefs (value, head), action, then the DA among each
        action's k (value, action); a CDF's last entry (1, never below a draw) left out."""
        if self.cfg.simulator_mode == "argmax":  # small integers: exact as floats
            heads = self.simulator.split(logits)
            action = heads["action"].argmax(-1)
            da = torch.where(self._eld_das[action], heads["da"], -torch.inf).argmax(-1)
            beliefs = [heads[h].argmax(-1) for h in BELIEF_HEADS]
            return torch.stack([action, da, *beliefs]).float()
        # every distribution at once (see _build_step_tables): -inf pads weigh 0 and come last
        logits = torch.cat([logits.T, logits.new_full((1, logits.shape[0]), -torch.inf)])
        cdf = _cum(_weights(logits.index_select(0, self._dist_logit).view(*self._dist_shape, -1)))
        return cdf.flatten(0, 1).index_select(0, self._table_rows)

    def _draw_all(self, table: torch.Tensor, idx: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """ELD's action, DA and beliefs in each row, from column ``idx`` of ``table`` (see
        :meth:`_tables`): each draw counts the CDF entries <= its uniform."""
        if self.cfg.simulator_mode == "argmax":
            action, da, *beliefs = table.index_select(1, idx).long()
            return action, da, beliefs
        n_b, n_a = len(BELIEF_HEADS), len(EldAction)
        u = self._rand(n_b + 2, idx.shape[0])  # beliefs, action, DA
        nb = n_b * (self._belief_size - 1)
        cdf = table[:nb].index_select(1, idx).view(-1, n_b, idx.shape[0])
        beliefs = list((cdf <= u[:n_b]).sum(0, dtype=torch.int32))
        cdf = table[nb : nb + n_a - 1].index_select(1, idx)
        action = (cdf <= u[n_b]).sum(0, dtype=torch.int32)
        # the DA: the rows (value j, the row's action) of its column, one gather
        k, C = self._eld_da_list.shape[1], table.shape[1]
        at = torch.add(idx, action, alpha=C).add_((nb + n_a - 1) * C)
        at = at + torch.arange(0, (k - 1) * n_a * C, n_a * C).unsqueeze(1)
        j = (table.view(-1).index_select(0, at.view(-1)).view(k - 1, -1) <= u[n_b + 1]).sum(0)
        da = self._eld_da_list.view(-1).index_select(0, torch.add(j, action, alpha=k))
        return action, da, beliefs

    # -- the moves' tables, kept across steps ----------------------------------------------
    def _cache_valid(self) -> bool:
        """Whether the kept tables hold for the simulator as it is now (else they are
        dropped, as they are past :data:`_CACHE_MOVES` moves); a simulator in training mode
        (dropout) is never cached."""
        sim = self.simulator
        if sim.training:
            return False
        params = [*sim.parameters(), *sim.buffers()]
        token = (id(sim), self.cfg.simulator_mode, *((p.data_ptr(), p._version) for p in params))
        if token != self._cache_token or self._cache_keys.numel() >= _CACHE_MOVES:
            self._cache_token = token
            self._cache_clear()
        return True

    def _cache_clear(self) -> None:
        self._cache_keys = torch.zeros(0, dtype=self._key_dtype)  # sorted
        self._cache_entry = torch.zeros(0, dtype=torch.long)  # their columns
        self._cache_key_of = torch.zeros(0, dtype=self._key_dtype)  # each column's key
        self._cache_table = torch.zeros(0, 0)
        self._cache_slots = torch.zeros(0, dtype=torch.long)

    def _cache_find(self, keys: torch.Tensor) -> torch.Tensor:
        """The table column of each key, -1 for a key not kept. A slot per key (key modulo
        the slots, a prime) finds most in a few ops; the others are looked up among the
        sorted keys."""
        kept, slots = self._cache_keys, self._cache_slots
        if not kept.numel():
            return torch.full(keys.shape, -1, dtype=torch.long)
        entry = slots.index_select(0, keys % slots.numel())  # a column, maybe another key's
        todo = (self._cache_key_of.index_select(0, entry) != keys).nonzero().squeeze(1)
        if todo.numel():
            k = keys.index_select(0, todo)
            pos = torch.searchsorted(kept, k).clamp_max_(kept.numel() - 1)
            found = kept.index_select(0, pos) == k
            entry.index_copy_(
                0, todo, torch.where(found, self._cache_entry.index_select(0, pos), -1)
            )
        return entry

    def _cache_add(self, keys: torch.Tensor, tables: torch.Tensor) -> torch.Tensor:
        """Keep the tables of new moves (``keys`` sorted, not kept yet); returns their
        columns."""
        n, m = self._cache_keys.numel(), keys.numel()
        kept, entry, table = self._cache_keys, self._cache_entry, self._cache_table
        if n + m > table.shape[1] or table.shape[0] != tables.shape[0]:
            size = max(n + m, min(2 * (n + m), _CACHE_MOVES), 1024)
            grown = tables.new_empty(tables.shape[0], size)
            key_of = torch.full((size,), -1, dtype=keys.dtype)
            if n:
                grown[:, :n] = table[:, :n]
                key_of[:n] = self._cache_key_of[:n]
            self._cache_table, self._cache_key_of, table = grown, key_of, grown
        table[:, n : n + m] = tables
        self._cache_key_of[n : n + m] = keys
        cols = torch.arange(n, n + m)
        # merge the sorted keys: each one's place is its rank among both
        at_new = torch.searchsorted(kept, keys).add_(torch.arange(m))
        at_kept = torch.searchsorted(keys, kept).add_(torch.arange(n))
        self._cache_keys = kept.new_empty(n + m).index_copy_(0, at_kept, kept)
        self._cache_keys.index_copy_(0, at_new, keys)
        self._cache_entry = entry.new_empty(n + m).index_copy_(0, at_kept, entry)
        self._cache_entry.index_copy_(0, at_new, cols)
        # the slots, some 8 a move (rebuilt as the moves grow); where moves share a slot,
        # any takes it (a slot's column counts only if its key is the one looked up)
        if self._cache_slots.numel() < 4 * (n + m):
            size = next((p for p in _TABLE_SIZES if p >= 8 * (n + m)), _TABLE_SIZES[-1])
            self._cache_slots = torch.zeros(size, dtype=torch.long)
            keys, cols = self._cache_keys, self._cache_entry
        self._cache_slots.index_put_((keys % self._cache_slots.numel(),), cols)
        return torch.arange(n, n + m)

    def _logits(self, codes: torch.Tensor) -> torch.Tensor:
        """The simulator's logits for feature codes. Its input is one-hot, so a first linear
        layer is a sum of weight columns: an embedding bag, without the one-hot matrix."""
        sim, net = self.simulator, self.simulator.net
        if type(sim).logits is not UserSimulator.logits or not isinstance(net[0], torch.nn.Linear):
            return sim.logits(self.features.encode(codes, check=False))
        first = net[0]
        h = F.embedding_bag(codes + self.features.offsets, first.weight.T.contiguous(), mode="sum")
        h.add_(first.bias)
        for layer in net[1:]:  # the activations are ours: ReLU in place
            h = h.relu_() if isinstance(layer, torch.nn.ReLU) else layer(h)
        return h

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
            _match(hel_ot, target) * (is_vot | is_vo),
            _match(hel_shown, target) * is_vo,
            neg_absent,
            about_loc & (hel_loc == c[:, Col.TARGET_LOC]),
            is_vl & ~self._closed.index_select(0, loc.long()),  # touches an open location
            *(c[:, k] for k in _STATE_COLS),
        ]
        # HEL's "not here": ELD now knows the target is not there
        self._mark(state, self._elim_at, loc, neg_absent)
        intended = torch.where(neg_absent & (intended == hel_loc), -1, intended)
        hel_loc, hel_shown = (torch.where(neg_absent, -1, x) for x in (hel_loc, hel_shown))
        _put(state, _HEL_COLS, intended, hel_ot, hel_loc, hel_shown)
        _put(state, _LAST_COLS, act, torch.where(about_loc & ~neg_absent, loc, -1))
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
            **dict(zip(_STATE_BLOCKS, state_cols, strict=True)),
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
    ) -> None:
        """Apply ELD's move to the world: what ELD names, rejects and accepts, and what HEL
        hears (a mishearing where the step's or reset's input ``request`` asks for it, see
        :data:`MISHEAR`). ``named``: a user model's answer, which says what ELD names (the
        object and location HEL takes, maybe wrong) and the location ELD has in mind."""
        c = state[:, :N_COLS]
        gives_ot = self._gives_ot.index_select(0, action)
        gives_l = self._gives_l.index_select(0, action)
        gives = gives_ot | gives_l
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
            rev_l = rev_l | (neg & is_vl)
            wrong_ot = hel_ot != c[:, Col.TARGET]
            rev_ot = rev_ot | (neg & ((hel_act == HelAction.verify_ot) | (is_vo & wrong_ot)))
            rev_o = rev_o | (neg & is_vo)
        heard = [gives_ot & (given_ot == 0), gives_l & (given_l == 0)]
        p = None if request is None else request.get(MISHEAR, None)
        if p is not None:
            hel_ot, hel_loc = self._mishear(*heard, hel_ot, hel_loc, c[:, Col.TARGET], intended, p)
        hel_shown = torch.where(gives, -1, c[:, Col.HEL_SHOWN])
        given = [given_ot | gives_ot, given_l | gives_l]
        _put(state, _ELD_COLS, intended, hel_ot, hel_loc, hel_shown, *given, *beliefs, action, da)
        _put(state, _NEWS_COLS, rev_ot, rev_l, rev_o, *heard)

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
        u = self._rand(rows.numel(), 4)
        if self.n_obj > 1:
            flip = heard_ot.index_select(0, rows) & (u[:, 0] < p_ot)
            wrong = target.index_select(0, rows) + 1 + (u[:, 2] * (self.n_obj - 1)).long()
            value = torch.where(flip, wrong % self.n_obj, hel_ot.index_select(0, rows))
            hel_ot = hel_ot.index_copy(0, rows, value.to(hel_ot.dtype))
        if self.n_loc > 1:
            flip = heard_l.index_select(0, rows) & (u[:, 1] < p_l)
            wrong = intended.index_select(0, rows) + 1 + (u[:, 3] * (self.n_loc - 1)).long()
            value = torch.where(flip, wrong % self.n_loc, hel_loc.index_select(0, rows))
            hel_loc = hel_loc.index_copy(0, rows, value.to(hel_loc.dtype))
        return hel_ot, hel_loc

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


def _distinct(key: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """One row of each distinct value of ``key`` >= 0 (``first``), and each row's index in
    ``first`` (``inv``): ``key[first][inv] == key``. Hashing into a table (cheaper than the sort
    of :func:`torch.unique`): the first row in each slot; rows whose slot another key took go
    to the next round, with a smaller table; :func:`torch.unique` if rounds do not suffice."""
    n, rows = key.numel(), torch.arange(key.numel())
    rep = torch.empty_like(key)
    todo = rows
    for _ in range(3):
        size = next((p for p in _TABLE_SIZES if p >= 4 * todo.numel()), None)
        if size is None:
            break
        k = key.index_select(0, todo)
        slot = k % size  # a prime: every digit of a mixed-radix key counts
        table = torch.full((size,), n).scatter_reduce_(0, slot, todo, "amin")
        rep.index_copy_(0, todo, table.index_select(0, slot))
        todo = todo[key.index_select(0, rep.index_select(0, todo)) != k]
        if not todo.numel():
            is_first = rep == rows
            return is_first.nonzero().squeeze(1), (is_first.cumsum(0) - 1).index_select(0, rep)
    values, inv = torch.unique(key, return_inverse=True)
    return torch.empty_like(values).scatter_(0, inv, rows), inv


def merge_partial_reset(
    tensordict: TensorDictBase | None, tensordict_reset: TensorDictBase, reset_keys: list
) -> TensorDictBase | None:
    """TorchRL's merge of a partial reset into its input (``_update_during_reset``: the reset
    rows from the reset, the other rows kept, 0 in the rows that a side without the entry
    gives), by copying the reset rows. TorchRL's ``torch.where`` over every element runs a
    scalar kernel (about 2 ms a step at batch 8192; the copies take a fifth). The entries
    are new tensors: the input's are those of the step's output. None, the input untouched,
    where TorchRL's merge should run: all rows or none, more than one batch dim or reset key,
    nested or non-tensor entries, shapes or dtypes that differ."""
    if tensordict is None or list(reset_keys) != ["_reset"] or tensordict.batch_dims != 1:
        return None
    reset = tensordict.get("_reset", None)
    if not isinstance(reset, torch.Tensor) or reset.numel() != tensordict.shape[0]:
        return None
    rows = reset.reshape(-1).nonzero().squeeze(1)
    if not 0 < rows.numel() < reset.numel():
        return None
    out = {}
    for key, old in tensordict.items():
        if key == "_reset":
            continue
        new = tensordict_reset.get(key, None)
        if not isinstance(old, torch.Tensor):
            return None
        if new is None:
            out[key] = old.index_fill(0, rows, 0)
        elif isinstance(new, torch.Tensor) and new.shape == old.shape and new.dtype == old.dtype:
            out[key] = old.index_copy(0, rows, new.index_select(0, rows))
        else:
            return None
    for key, new in tensordict_reset.items():
        if key not in out and key != "_reset":
            if not isinstance(new, torch.Tensor):
                return None
            out[key] = torch.zeros_like(new).index_copy_(0, rows, new.index_select(0, rows))
    tensordict.pop("_reset")
    return tensordict.update(out)


def _put(state: torch.Tensor, cols: tuple[Col, ...], *values: torch.Tensor) -> None:
    """Write ``values`` to the consecutive columns ``cols`` (one strided copy, not one each)."""
    block = torch.stack(values, out=state.new_empty(len(values), state.shape[0]))
    state[:, cols[0] : cols[-1] + 1] = block.T


def _match(x: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """0 where ``x`` is undetermined (-1), 1 where it is ``target``, 2 elsewhere."""
    known = x >= 0
    return known.long() + (known & (x != target))


def _weights(logits: torch.Tensor) -> torch.Tensor:
    """Logits (values, ...) -> unnormalised softmax over the values."""
    return (logits - logits.amax(0)).exp_()


def _cum(weights: torch.Tensor) -> torch.Tensor:
    """Weights (values, ...) -> the cumulative distribution over the values, in place; its last
    entry is exactly 1, so that a draw ``u < 1`` always lands on a value of positive weight."""
    for i in range(1, weights.shape[0]):  # faster than cumsum along a short leading dim
        weights[i] += weights[i - 1]
    return weights.div_(weights[-1].clone())


def make_opening(trials: Sequence[Trial], task: FindTask) -> EldOpening:
    return EldOpening.from_trials(trials, task)
