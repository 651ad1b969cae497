"""FindEnv: the Find task as a batched TorchRL environment around the neural user simulator.

One step is one *turn*: HEL's move (a (dialogue act, action) pair, the agent's action) is
applied to the world, the user simulator answers as ELD, ELD's action is grounded in the world
(which location ELD names, what HEL finds when it opens a location or takes an object out),
and HEL's state is updated. Every part is a tensor operation over the batch; there is no Python
loop over episodes. Episodes start with ELD's opening move, drawn from the corpus' openings.
With a user model (``FindEnv(..., user=PersonaUser(persona))``, :mod:`findrl.participants`)
the user opens and answers instead of the simulator, from the true world state.

The whole episode state lives in the tensordict (``"state"``, one int16 row per episode,
:mod:`findrl.envs.state`), as in TorchRL's stateless envs: ``_step`` reads it back from its
input, transforms such as :class:`~findrl.envs.transforms.ErrorInjection` can change what HEL
heard, partial resets keep the rows that are not reset, and a rollout can be replayed from any
state. The parts: :mod:`~findrl.envs.dynamics` (HEL's move, ELD's grounding, the observation),
:mod:`~findrl.envs.sampler` (ELD's answer from the simulator, with
:mod:`~findrl.envs.draw_cache`), :mod:`~findrl.envs.merge` (partial resets).

Spec tree (``B`` the batch size, ``P`` the number of (DA, action) pairs, ``K`` the state width,
e.g. ``print(env.specs)``)::

    output_spec: Composite(
        full_observation_spec: Composite(
            observation: Unbounded(B, obs_dim, float32)  # HEL's state one-hot, ELD action, DA
            hel_state:   Bounded(B, 3, int64, 0..2)      # (O_T, L, O) as HEL observes it
            eld_move:    Unbounded(B, 2, int64)          # ELD's last (action, DA) as heard
            action_mask: Binary(B, P, bool)              # the paper's preconditions
            state:       Unbounded(B, K, int16))         # the world (see Col)
        full_reward_spec: Composite(reward: Unbounded(B, 1, float32))
        full_done_spec: Composite(done, terminated (success), truncated (M turns): (B, 1) bool))
    input_spec: Composite(
        full_state_spec: Composite(state: Unbounded(B, K, int16))  # what _step reads back
        full_action_spec: Composite(action: Categorical(P, shape=(B,))))

Example::

    env = FindEnv(FindEnvConfig(batch_size=4), simulator, task, opening)
    td = env.reset()                     # ELD has opened: observation, state, done
    td = env.rand_step(td)               # a random HEL move; ELD answers
    td["next", "reward"].shape, td["next", "state"].dtype
    # -> (torch.Size([4, 1]), torch.int16)
    td = env.rollout(30, break_when_any_done=False)   # finished episodes restart
    td["next", "done"].shape
    # -> torch.Size([4, 30, 1])
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from findrl.envs.dynamics import EldOpening, WorldDynamics
from findrl.envs.kernel import CompiledStep
from findrl.envs.merge import CopyMerge, ResetParts, RowMerge, copy_rows_, merge_partial_reset
from findrl.envs.rewards import RewardConfig
from findrl.envs.sampler import SimulatorSampler
from findrl.envs.state import MISHEAR, N_COLS, PERCEIVE, STATE_DTYPE, Col, state_width
from findrl.modules.features import SimulatorFeatures
from findrl.modules.user_simulator import UserSimulator
from findrl.task import EldAction, FindTask, HelAction

if TYPE_CHECKING:
    from findrl.envs.persona_user import PersonaUser

__all__ = ["MISHEAR", "N_COLS", "PERCEIVE", "STATE_DTYPE", "Col", "EldOpening", "FindEnv"]
__all__ += ["FindEnvConfig", "ObservationKind", "SimulatorMode", "merge_partial_reset"]


class ObservationKind(enum.StrEnum):
    """What HEL observes (the ``observation`` config group)."""

    paper = "paper"  # its true state: 2 marks a mismatch at once (an oracle)
    realistic = "realistic"  # a mismatch shows only once ELD has revealed it by negating


class SimulatorMode(enum.StrEnum):
    argmax = "argmax"  # ELD's most likely response
    sample = "sample"  # a draw from the simulator's softmax


@dataclass
class FindEnvConfig:
    """The ``env`` config group. The last four are speed devices: each gives the same
    rollouts on or off (tests/test_env_devices.py and tests/test_env_kernel.py check it)."""

    #: Episodes run at once (the batch of the TorchRL env).
    batch_size: int = 64
    #: An episode that has not succeeded after this many turns is truncated (paper: M = 20).
    max_turns: int = 20
    #: What HEL observes (the ``observation`` group sets it: findrl.envs.observation).
    observation: ObservationKind = ObservationKind.paper
    #: How ELD's response is drawn from the simulator: ``sample`` | ``argmax``.
    simulator_mode: SimulatorMode = SimulatorMode.sample
    #: Keep the simulator's draw tables by move across steps (:mod:`findrl.envs.draw_cache`).
    draw_cache: bool = True
    #: The simulator's first layer as an embedding bag over the codes (from 512 moves at
    #: once), not a one-hot matmul.
    embedding_shortcut: bool = True
    #: Merge partial resets by copying the reset rows (:mod:`findrl.envs.merge`).
    copy_merge: bool = True
    #: Run a step's per-row logic as C++ loops over the batch (:mod:`findrl.envs.kernel`;
    #: built on first use, needs a C++ compiler and ninja): the same rollouts bit for bit,
    #: 2.9x the tensor code at batch 8192 (2.2M moves/s, a quiet 2-core machine, README).
    #: Off by default (the build, the compiler).
    compiled: bool = False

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
        for name in ("draw_cache", "embedding_shortcut", "copy_merge", "compiled"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"env.{name} = {getattr(self, name)!r}: allowed: true, false")


class FindEnv(CopyMerge, CompiledStep, WorldDynamics, SimulatorSampler, EnvBase):
    """The Find task, batched; see the module docstring for the spec tree.

    Speed (DESIGN §4): on CPU a vector op over the batch costs a few microseconds whatever its
    length, so a step is kept to a few hundred of them: the state is int16 (one or two cache
    lines a row), lookup tables replace one-hot scatters, a partial reset computes only the
    rows it resets; the flags of :class:`FindEnvConfig` switch the rest.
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
        self.features = SimulatorFeatures(task)
        if self.features.dim != simulator.features.dim:
            raise ValueError(
                f"simulator expects {simulator.features.dim} features; task "
                f"'{task.name}' gives {self.features.dim}"
            )
        self._rng = torch.Generator()
        self._rng.manual_seed(0 if seed is None else seed)
        self._build_world_tables(task, opening)
        self.state_dim = state_width(self.n_obj, self.n_loc)
        self.user = user
        self._knows_prob = task.eld_knows_location_prob
        if user is not None:  # its memory columns come after the world's
            user.bind(self, self.state_dim)
            self.state_dim += user.memory_cols
            if user.knows_location_prob is not None:
                self._knows_prob = user.knows_location_prob
        B = cfg.batch_size
        self._build_layout(B)
        self._build_sampler_tables()
        #: How HEL perceives ELD's moves where a step's input asks for it (:data:`PERCEIVE`):
        #: ``hearing(action, da, u)`` -> heard action, heard DA, and the outcome of O_T and of
        #: L (0 as said, 1 substituted, 2 deleted); set by ``PerceptionErrors``.
        self.hearing: Callable[..., tuple[torch.Tensor, ...]] | None = None
        self._opening_heard: torch.Tensor | None = None  # the last _new_episodes' heard moves
        self._reset_parts: ResetParts | None = None  # the last partial reset's rows
        state = Unbounded((B, self.state_dim), dtype=STATE_DTYPE)
        self.observation_spec = Composite(
            observation=Unbounded((B, self.obs_dim), dtype=torch.float32),
            hel_state=Bounded(0, 2, (B, 3), dtype=torch.int64),
            eld_move=Unbounded((B, 2), dtype=torch.int64),
            action_mask=Binary(n=self.n_pairs, shape=(B, self.n_pairs), dtype=torch.bool),
            state=state,
            shape=(B,),
        )
        self.state_spec = Composite(state=state.clone(), shape=(B,))
        self.action_spec = Categorical(self.n_pairs, shape=(B,), dtype=torch.int64)
        self.reward_spec = Unbounded((B, 1), dtype=torch.float32)
        self.done_spec = Composite(
            done=Categorical(2, (B, 1), dtype=torch.bool),
            terminated=Categorical(2, (B, 1), dtype=torch.bool),
            truncated=Categorical(2, (B, 1), dtype=torch.bool),
            shape=(B,),
        )
        self._kernel, self._kernel_cfg, self._kernel_hearing = None, None, None
        if cfg.compiled:  # built now, so that a missing compiler says so at once
            self._build_kernel()

    # -- randomness -----------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        self._rng.manual_seed(0 if seed is None else seed)

    def _rand(self, *shape: int) -> torch.Tensor:
        return torch.rand(shape, generator=self._rng)

    def _rands(self, n: int, *widths: int) -> list[torch.Tensor]:
        """Uniforms ``(n, w)`` for each width: the numbers of one ``torch.rand`` per width, in
        order, from a single call."""
        flat = torch.rand(n * sum(widths), generator=self._rng)
        parts = flat.split([n * w for w in widths])
        return [u.view(n, w) for u, w in zip(parts, widths, strict=True)]

    # -- reset ----------------------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        B = self.cfg.batch_size
        reset = None if tensordict is None else tensordict.get("_reset", None)
        self._reset_parts = None
        if reset is None or bool(reset.all()):
            state = self._new_episodes(B, tensordict)
            return TensorDict(self._out(state, heard=self._opening_heard), batch_size=[B])
        # Only the reset rows are computed: TorchRL takes the others from the input
        # (EnvBase.reset -> _update_during_reset, or merge.CopyMerge), so they are left unset
        # here (done: False).
        rows = reset.reshape(B).nonzero().squeeze(-1)
        state = self._new_episodes(rows.numel(), tensordict)
        part = self._out(state, heard=self._opening_heard)
        full, done_keys, kernel = {}, self.done_keys, self._kernel_now()
        for k, v in part.items():
            if k in done_keys:  # False in every row, the reset ones too (see _out)
                full[k] = v.new_zeros((B, *v.shape[1:]))
            elif kernel is not None:
                full[k] = kernel.spread_rows(B, rows, v)
            else:
                full[k] = copy_rows_(v.new_empty((B, *v.shape[1:])), rows, v)
        # the merge (merge.CopyMerge) copies the reset rows from these, not from ``full``
        self._reset_parts = ResetParts(reset, rows, full, part)
        return TensorDict(full, batch_size=[B])

    def _copy_merge(self) -> bool:
        return self.cfg.copy_merge

    def _take_reset_parts(self) -> ResetParts | None:
        parts, self._reset_parts = self._reset_parts, None
        return parts

    def _row_merge(self) -> RowMerge | None:
        kernel = self._kernel_now()
        return None if kernel is None else kernel.merge_rows

    # -- step -----------------------------------------------------------------------------
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        kernel = self._kernel_now(tensordict)
        if kernel is not None:
            return self._kernel_step(kernel, tensordict)
        state = tensordict.get("state").clone(memory_format=torch.contiguous_format)
        B = state.shape[0]
        pair = tensordict.get("action").reshape(-1)
        act = self._pair_action.index_select(0, pair)
        facts = self._hel_move(state, pair, act)  # HEL's move; what the simulator sees of it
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
        heard = self._ground_eld(state, eld_action, eld_da, beliefs, act, tensordict, answer)
        turn = c[:, Col.TURN] + 1
        c[:, Col.TURN] = turn
        trunc = (turn >= self.cfg.max_turns) & ~success
        if answer is not None:  # a user who gives up ends the episode as a failure
            trunc |= answer.quit & ~success
        r = self.reward_cfg
        reward = torch.where(
            success, float(r.success), torch.where(trunc, float(r.failure), float(r.step))
        )
        return TensorDict(self._out(state, reward, success, trunc, heard), batch_size=[B])

    def _out(
        self,
        state: torch.Tensor,
        reward: torch.Tensor | None = None,
        success: torch.Tensor | None = None,
        trunc: torch.Tensor | None = None,
        heard: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        kernel = self._kernel_now()
        if kernel is None:
            d = dict(self.observe(state, heard), state=state)
        else:
            obs, hel_state, eld_move, mask = kernel.observe(state, heard)
            d = dict(observation=obs, hel_state=hel_state, eld_move=eld_move, action_mask=mask)
            d["state"] = state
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
