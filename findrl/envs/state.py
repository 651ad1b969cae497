"""The packed episode state of :class:`~findrl.envs.FindEnv`: one small-integer row per episode.

A row holds the columns of :class:`Col`, then four blocks: each object's location
(placement), the locations HEL has seen, those known not to hold the target (eliminated), and
the objects HEL has shown; a user model's memory columns come last. The helpers here read and
write the row with a few vector ops over the batch (one gather, one strided copy), not one op
per column or per row.
"""

from __future__ import annotations

import enum

import torch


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
#: The input entry by which :class:`~findrl.envs.perception_errors.PerceptionErrors` asks a
#: step or a reset to let HEL perceive ELD's move through :attr:`FindEnv.hearing` (a flag).
PERCEIVE = "_perceive"

# The simulator's feature blocks that are columns of the state, and those columns.
STATE_BLOCKS = ("belief_ot", "belief_l", "belief_o", "eld_prev_action", "eld_prev_da")
STATE_BLOCKS += ("ot_given", "l_given")
STATE_COLS = (Col.B_OT, Col.B_L, Col.B_O, Col.ELD_ACTION, Col.ELD_DA, Col.OT_GIVEN, Col.L_GIVEN)
REVEALED = (Col.REV_OT, Col.REV_L, Col.REV_O)
# Runs of consecutive columns written at once (see put): by a new episode, HEL's move, ELD's.
WORLD_COLS = (Col.TARGET, Col.TARGET_LOC, Col.ELD_KNOWS, Col.INTENDED)
HEL_COLS = (Col.INTENDED, Col.HEL_OT, Col.HEL_LOC, Col.HEL_SHOWN)
LAST_COLS = (Col.LAST_HEL, Col.LAST_LOC)
ELD_COLS = (Col.INTENDED, Col.HEL_OT, Col.HEL_LOC, Col.HEL_SHOWN, Col.OT_GIVEN, Col.L_GIVEN)
ELD_COLS += (Col.B_OT, Col.B_L, Col.B_O, Col.ELD_ACTION, Col.ELD_DA)
NEWS_COLS = (Col.REV_OT, Col.REV_L, Col.REV_O, Col.OT_HEARD, Col.L_HEARD)
for _run in (WORLD_COLS, HEL_COLS, LAST_COLS, ELD_COLS, NEWS_COLS):
    assert list(_run) == list(range(_run[0], _run[-1] + 1)), _run


def state_width(n_obj: int, n_loc: int) -> int:
    """The width of a row without a user model's memory: the columns and the four blocks."""
    return N_COLS + 2 * n_obj + 2 * n_loc


def put(state: torch.Tensor, cols: tuple[Col, ...], *values: torch.Tensor) -> None:
    """Write ``values`` to the consecutive columns ``cols`` (one strided copy, not one each)."""
    block = torch.stack(values, out=state.new_empty(len(values), state.shape[0]))
    state[:, cols[0] : cols[-1] + 1] = block.T


def match(x: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """0 where ``x`` is undetermined (-1), 1 where it is ``target``, 2 elsewhere."""
    known = x >= 0
    return known.long() + (known & (x != target))


class PackedState:
    """Views into the packed state, for :class:`~findrl.envs.FindEnv` (a mixin: it needs
    ``n_obj``, ``n_loc`` and ``state_dim``; :meth:`_build_layout` sets the blocks' offsets)."""

    n_obj: int
    n_loc: int
    state_dim: int

    def _build_layout(self, batch: int) -> None:
        n_obj, n_loc = self.n_obj, self.n_loc
        self._placement_at = N_COLS
        self._seen_at = N_COLS + n_obj
        self._elim_at = N_COLS + n_obj + n_loc
        self._shown_at = N_COLS + n_obj + 2 * n_loc
        # where each row starts in the flattened state
        self._row_start = torch.arange(0, batch * self.state_dim, self.state_dim)

    def _split(self, state: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """The columns, placement, seen, eliminated and shown blocks of ``state`` (views)."""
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
