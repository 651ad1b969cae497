"""The simulator's draw tables kept by move across steps (``env.draw_cache``).

A move's key is its simulator input as one integer (see :mod:`findrl.envs.sampler`); the
cache maps keys to columns of one table, ``(rows, moves)``, so that a step runs the network
only on the moves it has not met before. Keys are kept sorted (a binary search finds any) and
hashed into slots (a prime number of them: most keys are found with one gather). The sorted
keys are two arrays: those added since the last merge (at most :data:`RECENT_MOVES`) and the
others, so that a step's few new moves are sorted among a few hundred keys, not among all.
"""

from __future__ import annotations

import torch

from findrl.modules.user_simulator import UserSimulator

#: The most moves whose tables a cache keeps (a move's are 47 floats for the study's task; a
#: random policy at batch 8192 meets about 12,000 in 600 steps); past it the cache starts over.
CACHE_MOVES = 1 << 15
#: The most keys kept apart from the others (see the module docstring) before a merge.
RECENT_MOVES = 1024
#: Hash-table sizes: primes, the largest below each power of 2.
TABLE_SIZES = (61, 127, 251, 509, 1021, 2039, 4093, 8191, 16381, 32749, 65521, 131071, 262139)
TABLE_SIZES += (524287, 1048573, 2097143, 4194301, 8388593, 16777213)


class DrawCache:
    """Draw tables by move key; :meth:`valid` drops them when the simulator changes."""

    def __init__(self, key_dtype: torch.dtype) -> None:
        self.key_dtype = key_dtype
        self._token: tuple | None = None
        self.clear()

    def __len__(self) -> int:
        """The number of moves kept."""
        return self.n

    def valid(self, sim: UserSimulator, mode: str) -> bool:
        """Whether the kept tables hold for ``sim`` as it is now (else they are dropped, as
        they are past :data:`CACHE_MOVES` moves); a simulator in training mode (dropout) is
        never cached."""
        if sim.training:
            return False
        params = [*sim.parameters(), *sim.buffers()]
        token = (id(sim), mode, *((p.data_ptr(), p._version) for p in params))
        if token != self._token or self.n >= CACHE_MOVES:
            self._token = token
            self.clear()
        return True

    def clear(self) -> None:
        #: Counts the clears: columns kept under one generation never change (a mirror of
        #: the table, such as env.compiled's, stays valid while it is the same).
        self.generation = getattr(self, "generation", -1) + 1
        self.n = 0
        self.keys = torch.zeros(0, dtype=self.key_dtype)  # sorted, but for the recent ones
        self.entry = torch.zeros(0, dtype=torch.long)  # their columns
        self.recent = torch.zeros(0, dtype=self.key_dtype)  # sorted: added since the merge
        self.recent_entry = torch.zeros(0, dtype=torch.long)
        self.key_of = torch.zeros(0, dtype=self.key_dtype)  # each column's key
        #: The tables, one column a move.
        self.table = torch.zeros(0, 0)
        self.slots = torch.zeros(0, dtype=torch.long)

    def find(self, keys: torch.Tensor) -> torch.Tensor:
        """The table column of each key, -1 for a key not kept. A slot per key (key modulo
        the slots, a prime) finds most in a few ops; the others are looked up among the
        sorted keys."""
        if not self.n:
            return torch.full(keys.shape, -1, dtype=torch.long)
        slots = self.slots
        entry = slots.index_select(0, keys % slots.numel())  # a column, maybe another key's
        todo = (self.key_of.index_select(0, entry) != keys).nonzero().squeeze(1)
        if todo.numel():
            k = keys.index_select(0, todo)
            found = _search(self.keys, self.entry, k)
            if self.recent.numel():  # a key is in one of the two: -1 in the other
                found = torch.maximum(found, _search(self.recent, self.recent_entry, k))
            entry.index_copy_(0, todo, found)
        return entry

    def add(self, keys: torch.Tensor, tables: torch.Tensor) -> torch.Tensor:
        """Keep the tables of new moves (``keys`` sorted, not kept yet); returns their
        columns."""
        n, m = self.n, keys.numel()
        table = self.table
        if n + m > table.shape[1] or table.shape[0] != tables.shape[0]:
            size = max(n + m, min(2 * (n + m), CACHE_MOVES), 1024)
            grown = tables.new_empty(tables.shape[0], size)
            key_of = torch.full((size,), -1, dtype=keys.dtype)
            if n:
                grown[:, :n] = table[:, :n]
                key_of[:n] = self.key_of[:n]
            self.table, self.key_of, table = grown, key_of, grown
        table[:, n : n + m] = tables
        self.key_of[n : n + m] = keys
        cols = torch.arange(n, n + m)
        self.n = n + m
        self.recent, self.recent_entry = _merge(self.recent, self.recent_entry, keys, cols)
        if self.recent.numel() > RECENT_MOVES:
            self.keys, self.entry = _merge(self.keys, self.entry, self.recent, self.recent_entry)
            self.recent, self.recent_entry = self.recent[:0], self.recent_entry[:0]
        # the slots, some 8 a move (rebuilt as the moves grow); where moves share a slot,
        # any takes it (a slot's column counts only if its key is the one looked up)
        if self.slots.numel() < 4 * (n + m):
            size = next((p for p in TABLE_SIZES if p >= 8 * (n + m)), TABLE_SIZES[-1])
            self.slots = torch.zeros(size, dtype=torch.long)
            keys, cols = self.key_of[: n + m], torch.arange(n + m)
        self.slots.index_put_((keys % self.slots.numel(),), cols)
        return torch.arange(n, n + m)


def _search(sorted_keys: torch.Tensor, entry: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """The ``entry`` of each key ``k`` among ``sorted_keys``, -1 where it is not there."""
    if not sorted_keys.numel():
        return torch.full(k.shape, -1, dtype=entry.dtype)
    pos = torch.searchsorted(sorted_keys, k).clamp_max_(sorted_keys.numel() - 1)
    found = sorted_keys.index_select(0, pos) == k
    return torch.where(found, entry.index_select(0, pos), -1)


def _merge(
    a: torch.Tensor, a_entry: torch.Tensor, b: torch.Tensor, b_entry: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Two sorted key arrays without a key in common, and their entries, merged: each key's
    place is its rank among both."""
    n, m = a.numel(), b.numel()
    at_b = torch.searchsorted(a, b).add_(torch.arange(m))
    at_a = torch.searchsorted(b, a).add_(torch.arange(n))
    keys = a.new_empty(n + m).index_copy_(0, at_a, a).index_copy_(0, at_b, b)
    entry = a_entry.new_empty(n + m).index_copy_(0, at_a, a_entry).index_copy_(0, at_b, b_entry)
    return keys, entry
