"""Input features of the user simulator (ELD) and training examples from a corpus.

The simulator answers one HEL move. What it sees is a fixed set of small integer *codes*
(one per feature block); :meth:`SimulatorFeatures.encode` turns a batch of codes into
concatenated one-hots with one ``scatter`` (pure tensor ops, cheap for batches of thousands,
which the batched environment needs). The blocks, in order:

* ``belief_ot``, ``belief_l``, ``belief_o`` (3 each): ELD's belief of HEL's O_T, L and O before
  HEL's move (0 HEL doesn't know, 1 knows, 2 has a wrong one).
* ``hel_action`` (``len(HelAction)`` = 9): HEL's action, by :class:`HelAction` value.
* ``hel_da`` (``len(task.dialogue_acts)``): HEL's dialogue act, by task index (0 = none).
* ``pointing_kind`` (3, :class:`PointingKind`): HEL points at nothing / a location / an object.
* ``pointing_match`` (4, :class:`Match`): does HEL point at what ELD means (ELD's target
  object, ELD's intended location)? ``no_reference``: a location while ELD has none in mind.
* ``ho_action`` (5, :data:`HO_CODE`): none, then :class:`HoAction` in order (touch, open,
  hold_up, take_out_show).
* ``ho_match`` (4, :class:`Match`): is the H-O target ELD's target object / intended location?
* ``hel_ot`` (4, :class:`OtCode`): the O_T HEL names: none / the target / only the target's
  kind / another one.
* ``loc_has_target`` (3, :class:`Seen`): the location HEL's move is about (H-O target, pointing
  or spoken L) holds the target: what ELD sees once HEL opens it.
* ``shown_is_target`` (3, :class:`Seen`): the object HEL shows or holds up is the target (what
  ELD can see, DESIGN §5).
* ``eld_prev_action`` (``len(EldAction)`` = 7), ``eld_prev_da`` (``len(task.dialogue_acts)``):
  ELD's previous move.
* ``ot_given``, ``l_given`` (2 each): ELD has already given O_T / L (DESIGN §5).

Only the two dialogue-act blocks depend on the task; locations and objects enter as relations to
ELD's intent (match / other), so a task with more rooms or objects keeps the same layout apart
from the tag set. The beliefs are the ones after ELD's *previous* move: the paper passes the
simulator's own output back to it at the next step, so the environment needs nothing else. "Who
moved last" (DESIGN §5) is always HEL here, since every example answers a HEL move, and is left
out.

ELD's *intended location* is the world's business in the environment; from a corpus trial it is
reconstructed as the last location ELD uttered (or pointed at, or affirmed when HEL verified it),
dropped when ELD rejects it, and the target's true location at the start when ELD knows it.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence

import torch
from tensordict import TensorDict

from findrl.corpus.schema import Move, Trial
from findrl.task import EldAction, FindTask, HelAction, HoAction, Speaker

#: Output heads of the simulator, in the order of the flat logits.
HEAD_NAMES: tuple[str, ...] = ("belief_ot", "belief_l", "belief_o", "da", "action")
BELIEF_HEADS: tuple[str, ...] = HEAD_NAMES[:3]


class PointingKind(enum.IntEnum):
    none = 0
    location = 1
    object = 2


class Match(enum.IntEnum):
    """How the thing HEL refers to relates to ELD's intent."""

    none = 0  # HEL refers to nothing (of this kind of block)
    same = 1  # ELD's target object / ELD's intended location
    other = 2  # another object / location
    no_reference = 3  # a location, but ELD has no location in mind yet


class OtCode(enum.IntEnum):
    """The O_T HEL's move names (speech or H-O on an object of that type)."""

    none = 0
    target = 1  # exactly ELD's target
    target_kind = 2  # only the target's kind ("a cup")
    other = 3  # another object or kind


class Seen(enum.IntEnum):
    none = 0  # the move concerns no location / shows no object
    yes = 1
    no = 2


#: H-O codes: 0 none, then :class:`HoAction` in declaration order.
HO_CODE: dict[HoAction | None, int] = {None: 0, **{h: i + 1 for i, h in enumerate(HoAction)}}


class SimulatorFeatures:
    """The simulator's input layout for a task: block names, sizes, offsets and ``dim``."""

    def __init__(self, task: FindTask) -> None:
        n_da = len(task.dialogue_acts)
        self.task_name = task.name
        self.n_dialogue_acts = n_da
        self.blocks: tuple[tuple[str, int], ...] = (
            ("belief_ot", 3),
            ("belief_l", 3),
            ("belief_o", 3),
            ("hel_action", len(HelAction)),
            ("hel_da", n_da),
            ("pointing_kind", len(PointingKind)),
            ("pointing_match", len(Match)),
            ("ho_action", len(HO_CODE)),
            ("ho_match", len(Match)),
            ("hel_ot", len(OtCode)),
            ("loc_has_target", len(Seen)),
            ("shown_is_target", len(Seen)),
            ("eld_prev_action", len(EldAction)),
            ("eld_prev_da", n_da),
            ("ot_given", 2),
            ("l_given", 2),
        )
        self.names: tuple[str, ...] = tuple(n for n, _ in self.blocks)
        sizes = [s for _, s in self.blocks]
        self.sizes = torch.tensor(sizes, dtype=torch.long)
        self.offsets = torch.cumsum(torch.tensor([0, *sizes[:-1]]), 0)
        self.dim: int = sum(sizes)

    @property
    def n_blocks(self) -> int:
        return len(self.blocks)

    def block_slice(self, name: str) -> slice:
        """Where block ``name`` lies in the feature vector."""
        i = self.names.index(name)
        start = int(self.offsets[i])
        return slice(start, start + self.blocks[i][1])

    def stack(self, codes: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Named code tensors (each of the batch shape) -> one ``(..., n_blocks)`` long tensor."""
        missing = [n for n in self.names if n not in codes]
        if missing:
            raise KeyError(f"missing feature codes: {', '.join(missing)}")
        return torch.stack([torch.as_tensor(codes[n], dtype=torch.long) for n in self.names], -1)

    def encode(
        self, codes: torch.Tensor | Mapping[str, torch.Tensor], *, check: bool = True
    ) -> torch.Tensor:
        """Codes ``(..., n_blocks)`` (or a mapping of named codes) -> float one-hots ``(..., dim)``.

        ``check`` verifies every code is inside its block (an out-of-range code would otherwise
        land silently in the next block); the environment's hot loop may turn it off.
        """
        if not isinstance(codes, torch.Tensor):
            codes = self.stack(codes)
        if codes.shape[-1] != self.n_blocks:
            raise ValueError(f"expected codes (..., {self.n_blocks}), got {tuple(codes.shape)}")
        if check and codes.numel() and bool(((codes < 0) | (codes >= self.sizes)).any()):
            bad = ((codes < 0) | (codes >= self.sizes)).nonzero()[0]
            col = int(bad[-1])
            raise ValueError(
                f"feature '{self.names[col]}' code {int(codes[tuple(bad)])} is outside "
                f"[0, {self.blocks[col][1]})"
            )
        out = torch.zeros(*codes.shape[:-1], self.dim)
        return out.scatter_(-1, codes + self.offsets, 1.0)

    def describe(self) -> list[list[object]]:
        """The layout as plain data ``[[name, size], ...]`` (stored in checkpoints)."""
        return [[n, s] for n, s in self.blocks]


# ------------------------------------------------------------------------------------------
# Training examples from trials
# ------------------------------------------------------------------------------------------
class _EldView:
    """What ELD knows while a trial unfolds: its intent and what it has already given."""

    def __init__(self, task: FindTask, trial: Trial) -> None:
        self.task, self.trial = task, trial
        self.target = trial.target
        self.target_kind = task.object(trial.target).kind
        self.target_loc = trial.placement[trial.target]
        self.intended: str | None = self.target_loc if trial.eld_knows_location else None
        self.ot_given = self.l_given = False

    def after_eld(self, move: Move, hel_before: Move | None) -> None:
        if move.ot is not None:
            self.ot_given = True
        loc = move.l if move.l is not None else self._location(move.pointing)
        hel_loc = self.hel_location(hel_before) if hel_before is not None else None
        if loc is not None:
            self.l_given = True
            self.intended = loc
        elif hel_before is not None and hel_before.action == "verify_l" and hel_loc is not None:
            if move.action == "affirm":
                self.intended = hel_loc  # ELD accepts HEL's location
            elif move.action == "negate" and self.intended == hel_loc:
                self.intended = None  # ELD rejected the place it had in mind

    def _location(self, name: str | None) -> str | None:
        return name if name is not None and self.task.has("location", name) else None

    def _object(self, name: str | None) -> str | None:
        return name if name is not None and self.task.has("object", name) else None

    def hel_location(self, m: Move) -> str | None:
        """The location HEL's move is about: its H-O target, its pointing, or what it says."""
        return self._location(m.ho_target) or self._location(m.pointing) or self._location(m.l)

    def _match(self, name: str | None) -> Match:
        if name is None:
            return Match.none
        if self.task.has("object", name):
            return Match.same if name == self.target else Match.other
        if self.intended is None:
            return Match.no_reference
        return Match.same if name == self.intended else Match.other

    def hel_codes(self, m: Move) -> dict[str, int]:
        pk = PointingKind.none
        if m.pointing is not None:
            pk = (
                PointingKind.location
                if self.task.has("location", m.pointing)
                else PointingKind.object
            )
        if m.ot is None:
            ot = OtCode.none
        elif m.ot == self.target:
            ot = OtCode.target
        elif m.ot == self.target_kind:
            ot = OtCode.target_kind
        else:
            ot = OtCode.other
        loc = self.hel_location(m)
        shown = self._object(m.ho_target) or self._object(m.pointing) or self._object(m.o)
        return {
            "hel_action": int(HelAction[m.action]),
            "hel_da": self.task.da_index(m.da),
            "pointing_kind": int(pk),
            "pointing_match": int(self._match(m.pointing)),
            "ho_action": HO_CODE[m.ho_action],
            "ho_match": int(self._match(m.ho_target)),
            "hel_ot": int(ot),
            "loc_has_target": int(
                Seen.none if loc is None else Seen.yes if loc == self.target_loc else Seen.no
            ),
            "shown_is_target": int(
                Seen.none if shown is None else Seen.yes if shown == self.target else Seen.no
            ),
            "ot_given": int(self.ot_given),
            "l_given": int(self.l_given),
        }


def examples_from_trials(trials: Sequence[Trial], task: FindTask) -> TensorDict:
    """One example per HEL move answered by an ELD move.

    Returns a TensorDict of batch size ``[N]`` with ``codes`` ``(N, n_blocks)`` long,
    ``features`` ``(N, dim)`` float, the targets ``belief_ot``/``belief_l``/``belief_o`` (ELD's
    beliefs after its answer), ``da`` (task DA index) and ``action`` (:class:`EldAction`
    value), all ``(N,)`` long, and ``trial`` ``(N,)``: the index of the example's trial.
    """
    feats = SimulatorFeatures(task)
    rows: list[list[int]] = []
    targets: list[list[int]] = []
    trial_ix: list[int] = []
    for ti, trial in enumerate(trials):
        if trial.task != task.name:
            raise ValueError(f"trial {trial.id!r} is of task {trial.task!r}, not {task.name!r}")
        view = _EldView(task, trial)
        prev_eld: Move | None = None
        prev_hel: Move | None = None
        for i, m in enumerate(trial.moves):
            if m.speaker is Speaker.ELD:
                view.after_eld(m, prev_hel)
                prev_eld, prev_hel = m, None
                continue
            nxt = trial.moves[i + 1] if i + 1 < len(trial.moves) else None
            prev_hel = m
            if nxt is None or nxt.speaker is not Speaker.ELD:
                continue  # a HEL move nobody answered (the trial's closing move)
            belief = prev_eld.belief if prev_eld is not None else (0, 0, 0)
            codes = {
                "belief_ot": belief[0],
                "belief_l": belief[1],
                "belief_o": belief[2],
                "eld_prev_action": int(EldAction[prev_eld.action]) if prev_eld else 0,
                "eld_prev_da": task.da_index(prev_eld.da) if prev_eld else 0,
                **view.hel_codes(m),
            }
            rows.append([codes[n] for n in feats.names])
            targets.append([*nxt.belief, task.da_index(nxt.da), int(EldAction[nxt.action])])
            trial_ix.append(ti)
    codes_t = torch.tensor(rows, dtype=torch.long).reshape(-1, feats.n_blocks)
    tgt = torch.tensor(targets, dtype=torch.long).reshape(-1, len(HEAD_NAMES))
    return TensorDict(
        {
            "codes": codes_t,
            "features": feats.encode(codes_t),
            **{h: tgt[:, j] for j, h in enumerate(HEAD_NAMES)},
            "trial": torch.tensor(trial_ix, dtype=torch.long),
        },
        batch_size=[codes_t.shape[0]],
    )
