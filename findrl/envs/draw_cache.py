"""The simulator's draw tables kept by move across steps (``env.draw_cache``).

A move's key is its simulator input as one integer (see :mod:`findrl.envs.sampler`); the
cache maps keys to columns of one table, ``(rows, moves)``, so that a step runs the network
only on the moves it has not met before. Keys are kept sorted (a binary search finds any) and
hashed into slots (a prime number of them: most keys are found with one gather).
"""

from __future__ import annotations

import torch

from findrl.modules.user_simulator import UserSimulator

#: The most moves whose tables a cache keeps (a move's are 47 floats for the study's task; a
#: random policy at batch 8192 meets about 12,000 in 600 steps); past it the cache starts over.
CACHE_MOVES = 1 << 15
#: Hash-table sizes: primes, the largest below each power of 2.
TABLE_SIZES = (61, 127, 251, 509, 1021, 2039, 4093, 8191, 16381, 32749, 65521, 131071, 262139)
TABLE_SIZES += (524287, 1048573, 2097143, 4194301, 8388593, 16777213)


class DrawCache:
    """Draw tables by move key; :meth:`valid` drops them when the simulator changes."""

    def __init__(self, key_dtype: torch.dtype) -> None:
        self.key_dtype = key_dtype
        self._token: tuple | None = None
        self.clear()

    def valid(self, sim: UserSimulator, mode: str) -> bool:
        """Whether the kept tables hold for ``sim`` as it is now (else they are dropped, as
        they are past :data:`CACHE_MOVES` moves); a simulator in training mode (dropout) is
        never cached."""
        if sim.training:
            return False
        params = [*sim.parameters(), *sim.buffers()]
        token = (id(sim), mode, *((p.data_ptr(), p._version) for p in params))
        if token != self._token or self.keys.numel() >= CACHE_MOVES:
            self._token = token
            self.clear()
        return True

    def clear(self) -> None:
        self.keys = torch.zeros(0, dtype=self.key_dtype)  # sorted
        self.entry = torch.zeros(0, dtype=torch.long)  # their columns
        self.key_of = torch.zeros(0, dtype=self.key_dtype)  # each column's key
        #: The tables, one column a move.
        self.table = torch.zeros(0, 0)
        self.slots = torch.zeros(0, dtype=torch.long)

    def find(self, keys: torch.Tensor) -> torch.Tensor:
        """The table column of each key, -1 for a key not kept. A slot per key (key modulo
        the slots, a prime) finds most in a few ops; the others are looked up among the
        sorted keys."""
        kept, slots = self.keys, self.slots
        if not kept.numel():
            return torch.full(keys.shape, -1, dtype=torch.long)
        entry = slots.index_select(0, keys % slots.numel())  # a column, maybe another key's
        todo = (self.key_of.index_select(0, entry) != keys).nonzero().squeeze(1)
        if todo.numel():
            k = keys.index_select(0, todo)
            pos = torch.searchsorted(kept, k).clamp_max_(kept.numel() - 1)
            found = kept.index_select(0, pos) == k
            entry.index_copy_(0, todo, torch.where(found, self.entry.index_select(0, pos), -1))
        return entry

    def add(self, keys: torch.Tensor, tables: torch.Tensor) -> torch.Tensor:
        """Keep the tables of new moves (``keys`` sorted, not kept yet); returns their
        columns."""
        n, m = self.keys.numel(), keys.numel()
        kept, entry, table = self.keys, self.entry, self.table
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
        # merge the sorted keys: each one's place is its rank among both
        at_new = torch.searchsorted(kept, keys).add_(torch.arange(m))
        at_kept = torch.searchsorted(keys, kept).add_(torch.arange(n))
        self.keys = kept.new_empty(n + m).index_copy_(0, at_kept, kept)
        self.keys.index_copy_(0, at_new, keys)
        self.entry = entry.new_empty(n + m).index_copy_(0, at_kept, entry)
        self.entry.index_copy_(0, at_new, cols)
        # the slots, some 8 a move (rebuilt as the moves grow); where moves share a slot,
        # any takes it (a slot's column counts only if its key is the one looked up)
        if self.slots.numel() < 4 * (n + m):
            size = next((p for p in TABLE_SIZES if p >= 8 * (n + m)), TABLE_SIZES[-1])
            self.slots = torch.zeros(size, dtype=torch.long)
            keys, cols = self.keys, self.entry
        self.slots.index_put_((keys % self.slots.numel(),), cols)
        return torch.arange(n, n + m)
