"""ELD's answer from the neural user simulator, for :class:`~findrl.envs.FindEnv` (a mixin).

The simulator's input is a function of a few facts of HEL's move (see
:meth:`~findrl.envs.dynamics.WorldDynamics._move_codes`). From its logits come *draw tables*
(:meth:`SimulatorSampler._tables`): per move, the inverse CDFs of the belief heads, of ELD's
action and of the DA of each action (or, for ``argmax``, the answer itself). A draw is by
inverse CDF, one uniform per head, so that the same uniforms give the same answer however the
tables were computed. Two speed devices, each behind a flag of
:class:`~findrl.envs.FindEnvConfig`:

* ``draw_cache``: the tables are kept by move across steps (:mod:`findrl.envs.draw_cache`);
  the network sees only moves not met before. Off: the network sees each step's distinct
  moves (the batch's rows below :data:`DEDUP_FROM`).
* ``embedding_shortcut``: for :data:`SHORTCUT_FROM` moves or more, the one-hot input times
  the first layer is an embedding bag (a sum of weight columns), without the one-hot matrix
  (1.3x faster at 2,048 moves, slower below 256: the cached path's misses are fewer, the
  uncached path and :mod:`findrl.evaluation.optimum` meet more). Off: the simulator's own
  ``logits`` always. Both give the same bits.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F

from findrl.envs.draw_cache import TABLE_SIZES, DrawCache
from findrl.envs.state import STATE_BLOCKS
from findrl.modules.features import BELIEF_HEADS, HEAD_NAMES, Match, SimulatorFeatures
from findrl.modules.user_simulator import UserSimulator
from findrl.task import EldAction

#: The batch size from which the uncached path looks for equal moves (below, it costs more
#: than it saves).
DEDUP_FROM = 256
#: The fewest rows the simulator's network sees at once (see :meth:`_move_tables`).
NET_ROWS = 64
#: The fewest moves for which ``embedding_shortcut`` computes the logits (measured: one-hot
#: 0.20 ms vs 0.27 at 64 moves, about even at 256, 0.73 vs 0.68 at 512, 2.9 vs 2.2 at 2,048).
SHORTCUT_FROM = 512


class SimulatorSampler:
    """Draws ELD's action, DA and beliefs from the simulator (a mixin of FindEnv: it needs
    ``simulator``, ``features``, ``cfg``, ``n_pairs``, ``n_da``, ``_eld_das``, ``_rand`` and
    ``_move_codes``)."""

    simulator: UserSimulator
    features: SimulatorFeatures

    def _build_sampler_tables(self) -> None:
        n_act = len(EldAction)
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
        # A move's facts as one integer (mixed radix) find the distinct inputs (see
        # _distinct) and key the cache; None if the product of their sizes overflows.
        blocks = dict(self.features.blocks)
        sizes = [self.n_pairs, len(Match), 3, 3, 2, 2, 2] + [blocks[b] for b in STATE_BLOCKS]
        radix = [math.prod(sizes[i + 1 :]) for i in range(len(sizes))]
        self._radix = radix if math.prod(sizes) < 2**62 else None
        self._key_dtype = torch.int32 if math.prod(sizes) < 2**31 else torch.long
        self._draw_cache = DrawCache(self._key_dtype)

    @torch.no_grad()
    def _simulate(self, facts: list[torch.Tensor]) -> tuple[torch.Tensor, ...]:
        """ELD's answer: action, then a DA among those the task allows for it, and beliefs.

        The heads are drawn (or argmax-ed) separately, except that the DA is restricted to the
        action's DAs (an "affirm" is not uttered as a "reply_n"). With ``draw_cache``, what a
        move's draws need is kept across steps by the move's key, so that the network sees
        only moves not seen before, each once (with a random policy at batch 8,192: about
        1,500 distinct moves a step, of them after a few hundred steps some ten new).
        """
        n = facts[0].shape[0]
        if self._radix is None:
            if n < DEDUP_FROM:
                inv = torch.arange(n)
            else:
                facts, inv = torch.unique(torch.stack(facts, -1), dim=0, return_inverse=True)
                facts = facts.unbind(-1)
            return self._draw_all(self._move_tables(facts), inv)
        key = facts[-1].to(self._key_dtype)
        for fact, r in zip(facts[:-1], self._radix[:-1], strict=True):
            key.add_(fact, alpha=r)
        cache = self._draw_cache
        if not (self.cfg.draw_cache and cache.valid(self.simulator, self.cfg.simulator_mode)):
            if n < DEDUP_FROM:
                return self._draw_all(self._move_tables(facts), torch.arange(n))
            first, inv = _distinct(key.long())  # the facts of one row per distinct move
            return self._draw_all(self._move_tables([f.index_select(0, first) for f in facts]), inv)
        entry = cache.find(key)
        miss = (entry < 0).nonzero().squeeze(1)
        if miss.numel():
            new, at = torch.unique(key.index_select(0, miss), return_inverse=True)
            rows = miss.new_empty(new.shape).scatter_(0, at, miss)  # a row of each new move
            tables = self._move_tables([f.index_select(0, rows) for f in facts])
            entry.index_copy_(0, miss, cache.add(new, tables).index_select(0, at))
        return self._draw_all(cache.table, entry)

    def _move_tables(self, facts: Sequence[torch.Tensor]) -> torch.Tensor:
        """:meth:`_tables` of some moves, from their facts. A few moves are padded to
        :data:`NET_ROWS` (copies of the first), so that a move's tables do not depend on how
        many moves are computed with it (a small matmul takes another kernel)."""
        codes = torch.stack(self._move_codes(*facts), -1)
        m = codes.shape[0]
        if 0 < m < NET_ROWS:
            codes = torch.cat([codes, codes[:1].expand(NET_ROWS - m, -1)])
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
        # every distribution at once (see _build_sampler_tables): -inf pads weigh 0, come last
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
        j = (table.reshape(-1).index_select(0, at.view(-1)).view(k - 1, -1) <= u[n_b + 1]).sum(0)
        da = self._eld_da_list.view(-1).index_select(0, torch.add(j, action, alpha=k))
        return action, da, beliefs

    def _logits(self, codes: torch.Tensor) -> torch.Tensor:
        """The simulator's logits for feature codes. With ``embedding_shortcut`` (from
        :data:`SHORTCUT_FROM` codes, and a simulator whose first layer is linear), the one-hot
        input times the first layer is a sum of weight columns: an embedding bag, without the
        one-hot matrix."""
        sim, net = self.simulator, self.simulator.net
        if (
            not self.cfg.embedding_shortcut
            or codes.shape[0] < SHORTCUT_FROM
            or type(sim).logits is not UserSimulator.logits
            or not isinstance(net[0], torch.nn.Linear)
        ):
            return sim.logits(self.features.encode(codes, check=False))
        first = net[0]
        h = F.embedding_bag(codes + self.features.offsets, first.weight.T.contiguous(), mode="sum")
        h.add_(first.bias)
        for layer in net[1:]:  # the activations are ours: ReLU in place
            h = h.relu_() if isinstance(layer, torch.nn.ReLU) else layer(h)
        return h


def _distinct(key: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """One row of each distinct value of ``key`` >= 0 (``first``), and each row's index in
    ``first`` (``inv``): ``key[first][inv] == key``. Hashing into a table (cheaper than the sort
    of :func:`torch.unique`): the first row in each slot; rows whose slot another key took go
    to the next round, with a smaller table; :func:`torch.unique` if rounds do not suffice."""
    n, rows = key.numel(), torch.arange(key.numel())
    rep = torch.empty_like(key)
    todo = rows
    for _ in range(3):
        size = next((p for p in TABLE_SIZES if p >= 4 * todo.numel()), None)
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


def _weights(logits: torch.Tensor) -> torch.Tensor:
    """Logits (values, ...) -> unnormalised softmax over the values."""
    return (logits - logits.amax(0)).exp_()


def _cum(weights: torch.Tensor) -> torch.Tensor:
    """Weights (values, ...) -> the cumulative distribution over the values, in place; its last
    entry is exactly 1, so that a draw ``u < 1`` always lands on a value of positive weight."""
    for i in range(1, weights.shape[0]):  # faster than cumsum along a short leading dim
        weights[i] += weights[i - 1]
    return weights.div_(weights[-1].clone())
