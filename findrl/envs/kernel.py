"""FindEnv's step as a C++ loop over the batch (``env.compiled``, off by default).

On CPU a vector op over the batch costs microseconds whatever its length, and the tensor code
of a step (:mod:`~findrl.envs.dynamics`, :mod:`~findrl.envs.sampler`,
:mod:`~findrl.envs.perception_errors`) is about 1,100 of them. With ``env.compiled`` the
per-row logic runs instead as a few loops over the rows in :file:`kernel.cpp`: HEL's move with
its look and take-out, the draw cache's lookup, ELD's draw from the tables, its grounding
with mishearing and perception, the turn's end, a new episode's world and opening, the
observation, the feature codes and running sums of the moves the cache has not met, and the
copies of a partial reset's rows (about 250 torch calls a step remain of 1,100, most of them
TorchRL's and the simulator's network). What stays tensor code: the simulator's network and its
exponentials, the draw cache's additions, ``torch.multinomial`` of the openings (called from
the kernel), TorchRL's step and its transforms (error injection, the precondition penalty).

The kernel draws its random numbers with ``at::rand`` (and ``at::multinomial``) on the env's
generator, each of the size and at the point where the tensor code draws it, and repeats its
arithmetic (float32 sums, divisions and comparisons, truncation to integers), so that a
seeded env gives the same rollouts bit for bit with the flag on or off, and leaves its
generator in the same state (``tests/test_env_kernel.py``, in eleven configurations). Not
covered, and left to the tensor code (with a warning): a persona user
(``FindEnv(user=...)``), a ``hearing`` other than a profile's
:class:`~findrl.envs.perception_errors.HeardMoves`, and a task whose move keys overflow 62
bits. The flag is read at each step (it can be switched between steps).

It is built with :func:`torch.utils.cpp_extension.load` on first use into torch's extension
folder (``TORCH_EXTENSIONS_DIR``, else ``~/.cache/torch_extensions``; one to two minutes,
then loaded from there, a new build for a new source or torch version). Building needs a C++
compiler (``c++``, or ``$CXX``) and ``ninja``; without them ``env.compiled=true`` raises
:class:`KernelUnavailable`, which names the flag.

Speed (``python bench/env_throughput.py --compiled --batches 64,1024,8192 --threads 1``, CPU
time, the tensor code in the same process, a loaded machine): 3.1x at batch 8192 (2.5M
moves/s against 0.82M), 3.5x at 1024, 4.2x at 64.
"""

from __future__ import annotations

import functools
import logging
import os
import shutil
import sysconfig
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from torch import nn

from findrl.envs.draw_cache import DrawCache
from findrl.envs.sampler import DEDUP_FROM, NET_ROWS, SHORTCUT_FROM, _distinct
from findrl.envs.state import MISHEAR, PERCEIVE, STATE_DTYPE, Col
from findrl.modules.features import BELIEF_HEADS, HO_CODE, Match, OtCode, PointingKind, Seen
from findrl.modules.user_simulator import UserSimulator
from findrl.task import EldAction, HelAction, HoAction
from findrl.utils.cache import cache_key

if TYPE_CHECKING:
    from findrl.envs.find_env import FindEnv

log = logging.getLogger(__name__)

# What kernel.cpp hard-codes, checked against the Python enums when it is built.
_KERNEL_COLS = [
    "TARGET", "TARGET_LOC", "ELD_KNOWS", "INTENDED", "HEL_OT", "HEL_LOC", "HEL_SHOWN",
    "OT_GIVEN", "L_GIVEN", "B_OT", "B_L", "B_O", "ELD_ACTION", "ELD_DA", "TURN", "REV_OT",
    "REV_L", "REV_O", "OT_HEARD", "L_HEARD", "LAST_HEL", "LAST_LOC",
]  # fmt: skip
_KERNEL_HEL = {"request_ot": 1, "request_l": 2, "verify_ot": 3, "verify_l": 4, "verify_o": 5}
_KERNEL_HEL["negate"] = 8
_KERNEL_ELD = {"affirm": 5, "negate": 6}
#: The simulator's feature blocks in the order kernel.cpp's move_codes computes them.
_CODE_BLOCKS = [
    "belief_ot", "belief_l", "belief_o", "hel_action", "hel_da", "pointing_kind",
    "pointing_match", "ho_action", "ho_match", "hel_ot", "loc_has_target", "shown_is_target",
    "eld_prev_action", "eld_prev_da", "ot_given", "l_given",
]  # fmt: skip


class KernelUnavailable(RuntimeError):
    """``env.compiled=true`` where the C++ kernel cannot be built (no compiler, no ninja)."""


def _check_layout() -> None:
    if [c.name for c in Col] != _KERNEL_COLS:
        raise RuntimeError("findrl/envs/kernel.cpp: its Col enum is not findrl.envs.state.Col")
    for enum, want in ((HelAction, _KERNEL_HEL), (EldAction, _KERNEL_ELD)):
        if any(int(enum[k]) != v for k, v in want.items()):
            raise RuntimeError(f"findrl/envs/kernel.cpp: its {enum.__name__} values are stale")
    if len(BELIEF_HEADS) != 3:
        raise RuntimeError("findrl/envs/kernel.cpp draws 3 belief heads")


def build_tools_missing() -> str | None:
    """Why the kernel cannot be built here (a message naming ``env.compiled``), or None.

    Puts a pip-installed ninja's binary on PATH (a venv's bin folder is not on it unless the
    venv is activated), which is where torch.utils.cpp_extension looks for it."""
    cxx = os.environ.get("CXX", "c++")
    if shutil.which(cxx) is None:
        return (
            f"env.compiled = true builds a C++ kernel, but the C++ compiler {cxx!r} is not on "
            "PATH (install g++ or set CXX), or set env.compiled=false"
        )
    if shutil.which("ninja") is None:
        try:
            import ninja  # pip's ninja: its binary, which cpp_extension runs by name
        except ImportError:
            return (
                "env.compiled = true builds a C++ kernel with torch.utils.cpp_extension, which "
                "needs ninja (pip install ninja), or set env.compiled=false"
            )
        os.environ["PATH"] = ninja.BIN_DIR + os.pathsep + os.environ.get("PATH", "")
    header = Path(sysconfig.get_paths()["include"]) / "Python.h"
    if not header.is_file():
        return (
            f"env.compiled = true builds a C++ kernel, which needs Python's headers ({header} "
            "is missing: install python3-dev), or set env.compiled=false"
        )
    return None


@functools.cache
def load_kernel() -> Any:
    """The built kernel module (built on first use, see the module docstring).

    Raises:
        KernelUnavailable: no C++ compiler or no ninja (the message names ``env.compiled``).
    """
    _check_layout()
    missing = build_tools_missing()
    if missing is not None:
        raise KernelUnavailable(missing)
    from torch.utils.cpp_extension import load

    source = resources.files("findrl") / "envs" / "kernel.cpp"
    # one build per source and torch version (the key's code_version is findrl's too)
    digest = cache_key(
        "env_kernel",
        {"torch": torch.__version__, "source": source.read_text(encoding="utf-8")},
        version=1,
    )
    name = f"findrl_env_kernel_{digest}"
    with resources.as_file(source) as path:
        # torch's extension folder (TORCH_EXTENSIONS_DIR, else ~/.cache/torch_extensions):
        # one build per source and torch version, shared by every findrl cache and test run
        log.info("env.compiled: loading the C++ kernel %s (built on first use)", name)
        return load(name=name, sources=[str(path)], extra_cflags=["-O3"], verbose=False)


class CompiledStep:
    """The ``env.compiled`` path of :class:`~findrl.envs.FindEnv` (a mixin: it needs the
    tables of WorldDynamics and SimulatorSampler, ``cfg``, ``user``, ``hearing`` and
    ``_rng``)."""

    _kernel: Any
    _kernel_cfg: tuple | None
    #: the fallback for another hearing was logged (once an env)
    _kernel_warned: bool = False
    _kernel_hearing: object | None
    _kernel_mirror: tuple[int, int, torch.Tensor | None] = (-1, 0, None)

    def __getstate__(self) -> dict:
        """A copy or a pickle leaves the kernel out (a C++ object); it is rebuilt on first use
        (the cache-loaded module, no new build)."""
        parent = super()
        state = parent.__getstate__() if hasattr(parent, "__getstate__") else self.__dict__
        state = dict(state)
        state.update(_kernel=None, _kernel_cfg=None, _kernel_hearing=None)
        state["_kernel_mirror"] = (-1, 0, None)
        return state

    def _build_kernel(self: FindEnv) -> None:
        """Build the kernel's tables for the config as it is (none where it does not apply)."""
        self._kernel, self._kernel_hearing = None, None
        self._kernel_cfg = self._kernel_key()
        if self.user is not None or self._radix is None:
            why = "a persona user" if self.user is not None else "move keys past 62 bits"
            log.warning("env.compiled: not with %s; the step runs the tensor code", why)
            return
        mod = load_kernel()
        cfg = self.cfg
        k_da = self._eld_da_list.shape[1]
        ints = [
            self.n_obj, self.n_loc, self.state_dim, self.n_da, len(EldAction), self.obs_dim,
            self.n_pairs, cfg.max_turns, self._belief_size, k_da,
            int(cfg.simulator_mode == "argmax"), int(cfg.observation == "realistic"),
        ]  # fmt: skip
        tables = [
            self._pair_action, self._pair_uses_loc.long(), self._closed.long(),
            self._gives_ot.long(), self._gives_l.long(), torch.tensor(self._radix),
            self._eld_da_list, self._score_fresh, self._score_shown, self._obs_table,
            self._mask_table,
        ]  # fmt: skip
        r = self.reward_cfg
        reals = [float(self._knows_prob), float(r.success), float(r.failure), float(r.step)]
        kernel = mod.Kernel(ints, tables, reals)
        values = [
            PointingKind.location, Match.none, HO_CODE[HoAction.touch], OtCode.none,
            OtCode.target, OtCode.other, Seen.none, Seen.yes, Seen.no,
        ]  # fmt: skip
        order = [_CODE_BLOCKS.index(name) for name in self.features.names]
        kernel.set_codes(
            self._pair_da, self._pointing_of, self._ho_of, [int(v) for v in values], order
        )
        kernel.set_dists(self._dist_logit, *self._dist_shape, self.simulator.n_outputs)
        self._kernel = kernel

    def _kernel_key(self: FindEnv) -> tuple:
        c, r = self.cfg, self.reward_cfg
        return (c.max_turns, c.simulator_mode, c.observation, r.success, r.failure, r.step)

    def _kernel_now(self: FindEnv, request: TensorDictBase | None = None) -> Any:
        """The kernel if it covers this step or reset (``request``: its input), else None (the
        tensor code runs)."""
        if not self.cfg.compiled:
            return None
        p = None if request is None else request.get(MISHEAR, None)
        if p is not None and p.shape[0] > 1 and p.stride(0) != 0 and not bool((p == p[:1]).all()):
            return None  # mishearing probabilities that differ by row: the kernel reads one pair
        if self._kernel_cfg != self._kernel_key():  # first use, or the config changed
            self._build_kernel()
        if self._kernel is None:
            return None
        h = self.hearing
        if h is not None and h is not self._kernel_hearing:
            from findrl.envs.perception_errors import HeardMoves

            if type(h) is not HeardMoves:
                if not self._kernel_warned:
                    log.warning(
                        "env.compiled: the hearing %s is not HeardMoves; the tensor code runs",
                        type(h).__name__,
                    )
                    self._kernel_warned = True
                return None
            self._kernel.set_hearing(h._cdf, h._heard_id, h._carries, h._sub, h._lost, h.n_da)
            self._kernel_hearing = h
        return self._kernel

    def _kernel_errors(self: FindEnv, request: TensorDictBase | None) -> tuple:
        """The ``ground`` arguments of the errors a step's or reset's input asks for."""
        p = None if request is None else request.get(MISHEAR, None)
        p_ot, p_l = (0.0, 0.0) if p is None else p[0].tolist()
        perceive = (
            self.hearing is not None
            and request is not None
            and request.get(PERCEIVE, None) is not None
        )
        return p is not None, p_ot, p_l, perceive

    def _kernel_step(self: FindEnv, kernel: Any, tensordict: TensorDictBase) -> TensorDictBase:
        state = tensordict.get("state").clone(memory_format=torch.contiguous_format)
        if state.dtype != STATE_DTYPE:
            raise TypeError(f"state: expected {STATE_DTYPE}, got {state.dtype}")
        B = state.shape[0]
        pair = tensordict.get("action").reshape(-1).to(torch.long).contiguous()
        act, key = kernel.hel_move(state, pair, self._rng, self._key_dtype == torch.int32)
        table, idx = self._kernel_tables(kernel, key)
        _, reward, terminated, truncated, done, obs, hel_state, eld_move, mask = kernel.answer(
            table, idx, state, act, self._rng, *self._kernel_errors(tensordict)
        )
        out = {
            "observation": obs, "hel_state": hel_state, "eld_move": eld_move,
            "action_mask": mask, "state": state, "reward": reward, "terminated": terminated,
            "truncated": truncated, "done": done,
        }  # fmt: skip
        return TensorDict(out, batch_size=[B])

    def _kernel_new_episodes(
        self: FindEnv, kernel: Any, n: int, request: TensorDictBase | None
    ) -> torch.Tensor:
        state, self._opening_heard = kernel.open_episodes(
            n, self._open_w, self._open_keys, self._rng, *self._kernel_errors(request)
        )
        return state

    @torch.no_grad()
    def _kernel_tables(
        self: FindEnv, kernel: Any, key: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The draw tables, move-major (moves, rows), and each row's move in them
        (SimulatorSampler._simulate after the key; the cache's lookup in the kernel)."""
        n = key.shape[0]
        cache = self._draw_cache
        if not (self.cfg.draw_cache and cache.valid(self.simulator, self.cfg.simulator_mode)):
            if n < DEDUP_FROM:
                table, idx = self._kernel_move_tables(kernel, key), torch.arange(n)
            else:
                first, idx = _distinct(key.long())
                table = self._kernel_move_tables(kernel, key.index_select(0, first))
            return table.T.contiguous(), idx
        c = cache
        entry, miss = kernel.find(
            key, c.slots, c.key_of, c.keys, c.entry, c.recent, c.recent_entry, c.n
        )
        if miss.numel():
            new, at = torch.unique(key.index_select(0, miss), return_inverse=True)
            tables = self._kernel_move_tables(kernel, new)
            entry.index_copy_(0, miss, cache.add(new, tables).index_select(0, at))
        return self._kernel_mirror_of(cache), entry

    def _kernel_move_tables(self: FindEnv, kernel: Any, key: torch.Tensor) -> torch.Tensor:
        """SimulatorSampler._move_tables of move keys, the codes from the kernel."""
        codes = kernel.move_codes(key)
        m = codes.shape[0]
        if 0 < m < NET_ROWS:  # as _move_tables pads them
            codes = torch.cat([codes, codes[:1].expand(NET_ROWS - m, -1)])
        logits = self._kernel_logits(codes)
        if self.cfg.simulator_mode == "argmax":
            return self._tables(logits)[:, :m]
        # SimulatorSampler._tables: the gather, shift, running sums and rows in the kernel,
        # the exponentials torch's
        weights = kernel.shifted_logits(logits).exp_()
        return kernel.cum_tables(weights, self._table_rows)[:, :m]

    def _kernel_logits(self: FindEnv, codes: torch.Tensor) -> torch.Tensor:
        """SimulatorSampler._logits, the layers of a plain simulator (Linear, ReLU, Dropout
        in eval mode) called as functions (the same ops, without the modules' calls)."""
        sim, net = self.simulator, self.simulator.net
        plain = (
            type(sim).logits is UserSimulator.logits
            and not any(x.training for x in net.modules())
            and all(type(x) in (nn.Linear, nn.ReLU, nn.Dropout) for x in net)
        )
        if not plain or (self.cfg.embedding_shortcut and codes.shape[0] >= SHORTCUT_FROM):
            return self._logits(codes)
        h = self.features.encode(codes, check=False)
        for layer in net:
            if type(layer) is nn.Linear:
                h = F.linear(h, layer.weight, layer.bias)
            elif type(layer) is nn.ReLU:
                h = h.relu_()
        return h

    def _kernel_mirror_of(self: FindEnv, cache: DrawCache) -> torch.Tensor:
        """The cache's table move-major, (capacity, rows): a mirror kept in step with it
        (columns are only appended until the cache is cleared)."""
        gen, m, mirror = self._kernel_mirror
        n, rows = cache.n, cache.table.shape[0]
        if gen != cache.generation or mirror is None or mirror.shape[1] != rows:
            m, mirror = 0, None
        if mirror is None or mirror.shape[0] < n:
            grown = torch.empty(max(n, cache.table.shape[1]), rows)
            if m:
                grown[:m] = mirror[:m]
            mirror = grown
        if n > m:
            mirror[m:n] = cache.table[:, m:n].T
        self._kernel_mirror = (cache.generation, n, mirror)
        return mirror
