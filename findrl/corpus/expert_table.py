"""The corpus expert table: what human helpers did in each context.

A context is (ELD's last DA, ELD's last action, HEL's state (ot, l, o)) when HEL chose its move.
The table is read from a corpus of trials, or from the format of the authors' published
``find_rule_data.json`` (a JSON list of ``{"eld_da", "eld_action", "ot", "l", "o",
"hel_action"}`` rows with integer indices; ``eld_da`` is ``""`` for a move without speech and
``eld_action`` 7 marks an unknown action).
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from findrl.corpus.schema import Trial
from findrl.task import EldAction, FindTask, HelAction, Speaker

State = tuple[int, int, int]
#: (eld_da, eld_action, ot, l, o); eld_da / eld_action are -1 where the source marks unknown.
Context = tuple[int, int, int, int, int]


class ExpertTableError(ValueError):
    """A row of an expert-table file is invalid: names the file, row, field and value."""


@dataclass
class ExpertTable:
    """Counts of HEL actions (indices of :class:`HelAction`) per context."""

    counts: dict[Context, Counter[int]]

    @classmethod
    def from_rows(cls, rows: Iterable[Context], actions: Iterable[int]) -> ExpertTable:
        counts: dict[Context, Counter[int]] = defaultdict(Counter)
        for ctx, a in zip(rows, actions, strict=True):
            counts[ctx][a] += 1
        return cls(dict(counts))

    @classmethod
    def from_rule_data(cls, path: str | Path) -> ExpertTable:
        """Read the authors' ``find_rule_data.json`` format."""
        path = Path(path)
        try:
            rows = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise ExpertTableError(f"{path}: not valid JSON: {e}") from e
        if not isinstance(rows, list):
            raise ExpertTableError(
                f"{path}: expected a JSON list of rows, got {type(rows).__name__}"
            )
        ctxs, acts = [], []
        n_da = 14
        for i, r in enumerate(rows):
            where = f"{path}: row {i}"
            if not isinstance(r, Mapping):
                raise ExpertTableError(f"{where}: expected an object, got {r!r}")
            for k in ("eld_da", "eld_action", "ot", "l", "o", "hel_action"):
                if k not in r:
                    raise ExpertTableError(f"{where}: field '{k}' is missing")
            da = 0 if r["eld_da"] == "" else r["eld_da"]
            if type(da) is not int or not 0 <= da < n_da:
                raise ExpertTableError(
                    f"{where}: field 'eld_da' = {r['eld_da']!r}: allowed: '' or 0..{n_da - 1}"
                )
            ea = r["eld_action"]
            if type(ea) is not int or not 0 <= ea <= len(EldAction):
                raise ExpertTableError(
                    f"{where}: field 'eld_action' = {ea!r}: allowed: 0..{len(EldAction)}"
                    " (7 unknown)"
                )
            for k in ("ot", "l", "o"):
                if r[k] not in (0, 1, 2) or type(r[k]) is not int:
                    raise ExpertTableError(f"{where}: field '{k}' = {r[k]!r}: allowed: 0, 1, 2")
            ha = r["hel_action"]
            if type(ha) is not int or not 0 <= ha < len(HelAction):
                raise ExpertTableError(
                    f"{where}: field 'hel_action' = {ha!r}: allowed: 0..{len(HelAction) - 1}"
                )
            ctxs.append((da, -1 if ea == len(EldAction) else ea, r["ot"], r["l"], r["o"]))
            acts.append(ha)
        return cls.from_rows(ctxs, acts)

    @classmethod
    def from_trials(cls, trials: Iterable[Trial], task: FindTask) -> ExpertTable:
        """One row per HEL move: the context it saw and what it did."""
        ctxs, acts = [], []
        for t in trials:
            state: State = (0, 0, 0)
            last_eld: tuple[int, int] = (0, 0)
            for m in t.moves:
                if m.speaker is Speaker.HEL:
                    ctxs.append((*last_eld, *state))
                    acts.append(int(HelAction[m.action]))
                    last_eld = (0, 0)  # a HEL move that follows a HEL move sees no ELD action
                else:
                    last_eld = (task.da_index(m.da), int(EldAction[m.action]))
                state = m.belief
        return cls.from_rows(ctxs, acts)

    # -- views -------------------------------------------------------------------------------
    def by_state(self) -> dict[State, Counter[int]]:
        out: dict[State, Counter[int]] = defaultdict(Counter)
        for ctx, c in self.counts.items():
            out[ctx[2:]].update(c)  # type: ignore[index]
        return dict(out)

    def total(self) -> int:
        return sum(sum(c.values()) for c in self.counts.values())

    def most_frequent(self, ctx: Context) -> int | None:
        """The expert's action for a context (ties: the lower index), or None if unseen."""
        c = self.counts.get(ctx)
        if not c:
            return None
        return max(sorted(c), key=lambda a: c[a])


def tv_distance(p: Mapping[int, float], q: Mapping[int, float]) -> float:
    """Total-variation distance between two count or probability mappings."""
    sp, sq = sum(p.values()), sum(q.values())
    if sp == 0 or sq == 0:
        raise ValueError("tv_distance of an empty distribution")
    keys = set(p) | set(q)
    return 0.5 * sum(abs(p.get(k, 0) / sp - q.get(k, 0) / sq) for k in keys)


@dataclass(frozen=True)
class StateTv:
    """How far the per-state HEL action distributions of two tables are apart."""

    per_state: dict[State, float]
    #: Mean of the per-state distances weighted by the reference's state frequencies.
    weighted: float
    #: Distance between the state frequencies themselves.
    state_visits: float
    #: Share of the reference's HEL moves whose state the other table never visits.
    uncovered: float


def per_state_tv(table: ExpertTable, reference: ExpertTable) -> StateTv:
    mine, ref = table.by_state(), reference.by_state()
    n_ref = sum(sum(c.values()) for c in ref.values())
    per_state, weighted, uncovered = {}, 0.0, 0.0
    for s, c in ref.items():
        w = sum(c.values()) / n_ref
        if s in mine:
            per_state[s] = tv_distance(mine[s], c)
            weighted += w * per_state[s]
        else:
            uncovered += w
    covered = 1.0 - uncovered
    visits = tv_distance(
        {hash(s): sum(c.values()) for s, c in mine.items()},
        {hash(s): sum(c.values()) for s, c in ref.items()},
    )
    return StateTv(per_state, weighted / covered if covered else 1.0, visits, uncovered)
