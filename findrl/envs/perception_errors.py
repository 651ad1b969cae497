"""Perception-calibrated errors: HEL hears ELD as the robot's own perception stack would.

:class:`PerceptionErrorProfile` is what ``python -m findrl.calibrate_errors`` measures by
running the real perception stack (:class:`~findrl.interaction.perceive.Perception`: speech
recogniser for channel ``wav``, DA classifier, action extractor, pointing recogniser) on
held-out inputs whose truth is known. It holds counts, not rates, so every figure carries its
``n`` and the names of the sources it was measured on:

* ``da_confusion``: the DA classifier alone, P(heard DA | said DA) over the task's tags (the
  classifier's argmax on the utterance as the channel delivers it);
* ``move_confusion``: the whole stack, P(heard (action, DA) | said (action, DA)) over ELD's
  (action, DA) pairs: what HEL observes of ELD's move. An input the robot cannot act on (it
  asks again) is heard as ``(none, none)``;
* ``slots``: for O_T and a spoken L, of the moves that give the slot: how often the heard
  move carries it (``carried``), and the heard value is wrong (``substituted``) or missing
  (``deleted``, which includes the moves not carried);
* ``pointing``: the pointing recogniser on the noisy gesture model: a gesture at a location
  recognised as another (``wrong``) or as none (``missed``).

:class:`PerceptionErrors` (a TorchRL transform) drives :class:`~findrl.envs.FindEnv` with a
profile. Per ELD move (the opening included), in tensor operations over the batch and with the
env's generator:

1. the move HEL hears is drawn from the ``move_confusion`` row of the move ELD made; a silent
   ``give_l`` is a pointing gesture alone (the corpus' and the env's convention) and is heard
   from the ``pointing`` figures instead (missed: ``(none, none)``);
2. a slot ELD gives whose heard move does not carry it is deleted (HEL's value stays what it
   was); one that is carried is substituted (a wrong value, drawn uniformly as
   :class:`~findrl.envs.transforms.ErrorInjection` does) or deleted at the rates measured
   given that it was carried (a gesture alone at the pointing rates);
3. HEL's observation (``observation``, ``eld_move``) shows the heard move; the user
   simulator goes on seeing what ELD really said (ELD knows what it said), and under the
   realistic observation a mismatch is revealed only by a "No" that HEL heard as one.

Every utterance is perceived, not only a slot's first one (unlike ``ErrorInjection``): the
robot's perception does not get better on a repeat. Not modelled: which wrong value the
recogniser prefers (the substitute is uniform among the others), and a slot heard in a move
that does not give it (a "no, the green one" heard as give O_T changes only what HEL observes).

File format (JSON, ``format`` and ``version`` checked on load)::

    {"format": "findrl.perception_error_profile", "version": 1, "task": "find_study",
     "channel": "text", "command": "python -m findrl.calibrate_errors ...",
     "sources": {"generator": {"kind": "generated", "n_moves": 812, "description": "..."}},
     "dialogue_acts": ["none", "instruct", ...],
     "eld_moves": [["none", "none"], ["give_ot", "instruct"], ...],
     "da_confusion": {"counts": [[...], ...], "sources": ["generator"]},
     "move_confusion": {"counts": [[...], ...], "sources": ["generator"]},
     "slots": {"ot": {"n": 300, "carried": 290, "substituted": 12, "deleted": 11,
                      "sources": ["generator"]},
               "l": {...}},
     "pointing": {"n": 600, "wrong": 3, "missed": 40, "sources": ["gestures"]}}
"""

from __future__ import annotations

import enum
import json
import logging
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs.transforms import Transform

from findrl.envs.find_env import PERCEIVE, FindEnv
from findrl.task import EldAction, FindTask
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger(__name__)

__all__ = [
    "PROFILE_FORMAT",
    "PROFILE_VERSION",
    "Confusion",
    "PerceptionErrorProfile",
    "PerceptionErrors",
    "PointingErrors",
    "ProfileError",
    "ProfileSource",
    "SlotErrors",
    "SourceKind",
    "builtin_profile",
    "load_profile",
]

PROFILE_FORMAT = "findrl.perception_error_profile"
PROFILE_VERSION = 1
#: The channels of the profiles shipped in the package
#: (``findrl/data/perception_profile_{task}_{channel}.json``, measured for each task).
BUILTIN_CHANNELS = ("text", "wav")
_SLOTS = ("ot", "l")
_GIVES_SLOT = {
    "ot": ("give_ot", "give_ot_l"),
    "l": ("give_l", "give_ot_l"),
}


class ProfileError(ValueError):
    """A profile file (or dict) that is not a valid profile: names the file, field and value."""


class SourceKind(enum.StrEnum):
    """Where a profile's inputs came from (so a figure on the generator's output says so)."""

    generated = "generated"  # held-out trials of the synthetic corpus generator (another seed)
    annotated = "annotated"  # utterances written and labelled apart from the generator
    gestures = "gestures"  # synthetic pointing gestures through the noisy gesture model


@dataclass(frozen=True)
class ProfileSource:
    kind: SourceKind
    #: ELD moves (or gestures) measured from this source.
    n_moves: int
    description: str = ""


@dataclass(frozen=True)
class Confusion:
    """Counts ``counts[said][heard]`` and the sources they were measured on."""

    counts: tuple[tuple[int, ...], ...]
    sources: tuple[str, ...]

    @property
    def n(self) -> int:
        return sum(map(sum, self.counts))

    def probabilities(self) -> torch.Tensor:
        """Row-normalised counts; a row without data is the identity (heard as said)."""
        c = torch.tensor(self.counts, dtype=torch.float64)
        rows = c.sum(1, keepdim=True)
        eye = torch.eye(c.shape[0], c.shape[1], dtype=torch.float64)
        return torch.where(rows > 0, c / rows.clamp_min(1), eye)

    def accuracy(self) -> float:
        c = torch.tensor(self.counts, dtype=torch.float64)
        return float(c.diagonal().sum() / c.sum()) if c.sum() > 0 else float("nan")


@dataclass(frozen=True)
class SlotErrors:
    """Of ``n`` moves that give a slot: heard moves that carry it, wrong and missing values."""

    n: int
    carried: int
    substituted: int
    deleted: int
    sources: tuple[str, ...]

    @property
    def substitution_rate(self) -> float:
        return self.substituted / self.n if self.n else 0.0

    @property
    def deletion_rate(self) -> float:
        return self.deleted / self.n if self.n else 0.0

    def given_carried(self) -> tuple[float, float]:
        """(P(substituted), P(deleted)) of a slot that the heard move carries."""
        if not self.carried:
            return 0.0, 0.0
        lost = self.deleted - (self.n - self.carried)  # carried, but with no value
        return self.substituted / self.carried, lost / self.carried


@dataclass(frozen=True)
class PointingErrors:
    """Of ``n`` gestures at a location: recognised as another one, or as none."""

    n: int
    wrong: int
    missed: int
    sources: tuple[str, ...]

    @property
    def wrong_rate(self) -> float:
        return self.wrong / self.n if self.n else 0.0

    @property
    def missed_rate(self) -> float:
        return self.missed / self.n if self.n else 0.0


@dataclass(frozen=True)
class PerceptionErrorProfile:
    """The robot's perception errors, measured (see the module docstring)."""

    task: str
    channel: str
    dialogue_acts: tuple[str, ...]
    eld_moves: tuple[tuple[str, str], ...]
    da_confusion: Confusion
    move_confusion: Confusion
    slots: Mapping[str, SlotErrors]
    pointing: PointingErrors
    sources: Mapping[str, ProfileSource]
    command: str = ""
    #: Where it was loaded from (not saved).
    origin: str = field(default="<dict>", compare=False)

    # -- summary figures ---------------------------------------------------------------------
    def summary(self) -> dict[str, float]:
        """The headline figures, namespaced (``perception/``)."""
        out = {
            "perception/da_accuracy": self.da_confusion.accuracy(),
            "perception/move_accuracy": self.move_confusion.accuracy(),
            "perception/pointing_wrong": self.pointing.wrong_rate,
            "perception/pointing_missed": self.pointing.missed_rate,
        }
        for name, s in self.slots.items():
            out[f"perception/{name}_substitution"] = s.substitution_rate
            out[f"perception/{name}_deletion"] = s.deletion_rate
        return out

    # -- (de)serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        def conf(c: Confusion) -> dict[str, Any]:
            return {"counts": [list(r) for r in c.counts], "sources": list(c.sources)}

        return {
            "format": PROFILE_FORMAT,
            "version": PROFILE_VERSION,
            "task": self.task,
            "channel": self.channel,
            "command": self.command,
            "sources": {
                k: {"kind": s.kind.value, "n_moves": s.n_moves, "description": s.description}
                for k, s in self.sources.items()
            },
            "dialogue_acts": list(self.dialogue_acts),
            "eld_moves": [list(m) for m in self.eld_moves],
            "da_confusion": conf(self.da_confusion),
            "move_confusion": conf(self.move_confusion),
            "slots": {
                k: {
                    "n": s.n,
                    "carried": s.carried,
                    "substituted": s.substituted,
                    "deleted": s.deleted,
                    "sources": list(s.sources),
                }
                for k, s in self.slots.items()
            },
            "pointing": {
                "n": self.pointing.n,
                "wrong": self.pointing.wrong,
                "missed": self.pointing.missed,
                "sources": list(self.pointing.sources),
            },
        }

    def save(self, path: str | Path) -> Path:
        text = json.dumps(self.to_dict(), indent=1)
        # a list of scalars (a matrix row, a move, the tags) on one line
        text = re.sub(r"\[[^\[\]{}]*\]", lambda m: json.dumps(json.loads(m[0])), text)
        return atomic_write_text(path, text + "\n")

    @classmethod
    def from_dict(
        cls, raw: Any, origin: str = "<dict>", task: FindTask | None = None
    ) -> PerceptionErrorProfile:
        """Validate ``raw``; a problem raises :class:`ProfileError` naming ``origin``, the field,
        its value and what is allowed. With ``task``, the tags and moves must be the task's."""
        return _Reader(origin).profile(raw, task)

    def check_task(self, task: FindTask) -> None:
        """Raise :class:`ProfileError` unless the profile was measured for ``task``'s tags and
        ELD moves."""
        r = _Reader(self.origin)
        if self.task != task.name:
            r.fail("task", self.task, f"the env's task is '{task.name}'")
        if self.dialogue_acts != task.dialogue_acts:
            r.fail(
                "dialogue_acts", list(self.dialogue_acts), f"expected {list(task.dialogue_acts)}"
            )
        if self.eld_moves != eld_moves(task):
            r.fail("eld_moves", [list(m) for m in self.eld_moves], "expected the task's ELD pairs")


def eld_moves(task: FindTask) -> tuple[tuple[str, str], ...]:
    """ELD's (action, DA) pairs in inventory order: a profile's ``move_confusion`` labels."""
    return tuple((a.name, d) for a in task.eld_actions for d in a.das)


def load_profile(path: str | Path, task: FindTask | None = None) -> PerceptionErrorProfile:
    """Read and validate a profile file (:class:`ProfileError` on a bad one)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ProfileError(f"{path}: cannot read the profile ({e.strerror or e})") from None
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as e:
        raise ProfileError(f"{path}: line {e.lineno}: not JSON ({e.msg})") from None
    return PerceptionErrorProfile.from_dict(raw, str(path), task)


def builtin_profile(channel: str, task: FindTask | str = "find_study") -> PerceptionErrorProfile:
    """The profile shipped in the package for ``task`` and ``channel`` (``text`` or ``wav``):
    ``findrl/data/perception_profile_{task}_{channel}.json``."""
    if channel not in BUILTIN_CHANNELS:
        raise ProfileError(
            f"error.profile = {channel!r}: allowed {', '.join(BUILTIN_CHANNELS)} or a file path"
        )
    name = task if isinstance(task, str) else task.name
    ref = resources.files("findrl") / "data" / f"perception_profile_{name}_{channel}.json"
    if not ref.is_file():
        raise ProfileError(
            f"error.profile = {channel!r}: findrl ships no {channel} profile for task '{name}'; "
            f"measure one (python -m findrl.calibrate_errors task={name} perception={channel} "
            "out=PATH) and pass error.profile=PATH"
        )
    with resources.as_file(ref) as path:
        return load_profile(path, None if isinstance(task, str) else task)


def resolve_profile(spec: str, task: FindTask) -> PerceptionErrorProfile:
    """``text`` / ``wav`` (the task's shipped profiles) or the path of a profile file."""
    return builtin_profile(spec, task) if spec in BUILTIN_CHANNELS else load_profile(spec, task)


class _Reader:
    """Validation with errors that say where: ``FILE: field 'F' = VALUE: expected ...``."""

    def __init__(self, origin: str) -> None:
        self.origin = origin

    def fail(self, where: str, value: Any, message: str) -> None:
        shown = repr(value)
        if len(shown) > 120:
            shown = shown[:117] + "..."
        raise ProfileError(f"{self.origin}: field '{where}' = {shown}: {message}")

    def get(self, raw: Mapping[str, Any], key: str, where: str) -> Any:
        if key not in raw:
            self.fail(f"{where}{key}", None, "required field is missing")
        return raw[key]

    def count(self, value: Any, where: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            self.fail(where, value, "expected a count (an integer >= 0)")
        return value

    def strings(self, value: Any, where: str) -> tuple[str, ...]:
        if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
            self.fail(where, value, "expected a list of strings")
        return tuple(value)

    def sources(self, value: Any, where: str, known: Mapping[str, ProfileSource]):
        names = self.strings(value, where)
        if not names:
            self.fail(where, value, "expected at least one source name")
        for i, n in enumerate(names):
            if n not in known:
                self.fail(f"{where}[{i}]", n, f"not a source; allowed: {', '.join(known)}")
        return names

    def matrix(self, value: Any, where: str, rows: int, cols: int) -> tuple[tuple[int, ...], ...]:
        if not isinstance(value, list) or len(value) != rows:
            self.fail(where, value, f"expected {rows} rows of {cols} counts")
        out = []
        for i, row in enumerate(value):
            if not isinstance(row, list) or len(row) != cols:
                self.fail(f"{where}[{i}]", row, f"expected {cols} counts")
            out.append(tuple(self.count(x, f"{where}[{i}][{j}]") for j, x in enumerate(row)))
        return tuple(out)

    def profile(self, raw: Any, task: FindTask | None) -> PerceptionErrorProfile:
        if not isinstance(raw, Mapping):
            self.fail("", raw, "expected a JSON object")
        fmt = self.get(raw, "format", "")
        if fmt != PROFILE_FORMAT:
            self.fail("format", fmt, f"expected {PROFILE_FORMAT!r}")
        version = self.get(raw, "version", "")
        if version != PROFILE_VERSION:
            self.fail("version", version, f"this findrl reads version {PROFILE_VERSION}")
        name = self.get(raw, "task", "")
        channel = self.get(raw, "channel", "")
        for key, v in (("task", name), ("channel", channel)):
            if not isinstance(v, str) or not v:
                self.fail(key, v, "expected a non-empty string")
        command = raw.get("command", "")
        if not isinstance(command, str):
            self.fail("command", command, "expected a string")
        srcs_raw = self.get(raw, "sources", "")
        if not isinstance(srcs_raw, Mapping) or not srcs_raw:
            self.fail("sources", srcs_raw, "expected an object {name: {kind, n_moves}}")
        sources = {}
        for k, s in srcs_raw.items():
            if not isinstance(s, Mapping):
                self.fail(f"sources.{k}", s, "expected an object {kind, n_moves, description}")
            kind = self.get(s, "kind", f"sources.{k}.")
            if kind not in set(SourceKind):
                allowed = ", ".join(SourceKind)
                self.fail(f"sources.{k}.kind", kind, f"allowed: {allowed}")
            desc = s.get("description", "")
            if not isinstance(desc, str):
                self.fail(f"sources.{k}.description", desc, "expected a string")
            n = self.count(self.get(s, "n_moves", f"sources.{k}."), f"sources.{k}.n_moves")
            sources[k] = ProfileSource(SourceKind(kind), n, desc)
        das = self.strings(self.get(raw, "dialogue_acts", ""), "dialogue_acts")
        if not das or das[0] != "none" or len(set(das)) != len(das):
            self.fail("dialogue_acts", list(das), "expected distinct tags, 'none' first")
        moves_raw = self.get(raw, "eld_moves", "")
        if not isinstance(moves_raw, list) or not moves_raw:
            self.fail("eld_moves", moves_raw, "expected a list of [action, DA] pairs")
        moves = []
        for i, m in enumerate(moves_raw):
            ok = isinstance(m, list) and len(m) == 2 and all(isinstance(x, str) for x in m)
            if not ok or m[0] not in EldAction.__members__ or m[1] not in das:
                self.fail(
                    f"eld_moves[{i}]",
                    m,
                    f"expected [action, DA]: an action of {', '.join(EldAction.__members__)} "
                    "and a tag of dialogue_acts",
                )
            moves.append((m[0], m[1]))
        if len(set(moves)) != len(moves):
            self.fail("eld_moves", moves_raw, "expected distinct pairs")
        if ("none", "none") not in moves:
            self.fail("eld_moves", moves_raw, "expected ['none', 'none'] (an input not heard)")
        confusions = {}
        for key, n in (("da_confusion", len(das)), ("move_confusion", len(moves))):
            c = self.get(raw, key, "")
            if not isinstance(c, Mapping):
                self.fail(key, c, "expected an object {counts, sources}")
            confusions[key] = Confusion(
                self.matrix(self.get(c, "counts", f"{key}."), f"{key}.counts", n, n),
                self.sources(self.get(c, "sources", f"{key}."), f"{key}.sources", sources),
            )
        slots_raw = self.get(raw, "slots", "")
        if not isinstance(slots_raw, Mapping) or set(slots_raw) != set(_SLOTS):
            self.fail("slots", slots_raw, f"expected an object with keys {', '.join(_SLOTS)}")
        slots = {}
        for k in _SLOTS:
            s = slots_raw[k]
            if not isinstance(s, Mapping):
                self.fail(f"slots.{k}", s, "expected {n, carried, substituted, deleted, sources}")
            f = {
                x: self.count(self.get(s, x, f"slots.{k}."), f"slots.{k}.{x}")
                for x in ("n", "carried", "substituted", "deleted")
            }
            if f["carried"] > f["n"]:
                self.fail(f"slots.{k}.carried", f["carried"], f"expected <= n = {f['n']}")
            if f["substituted"] > f["carried"]:
                self.fail(f"slots.{k}.substituted", f["substituted"], "expected <= carried")
            if not f["n"] - f["carried"] <= f["deleted"] <= f["n"] - f["substituted"]:
                self.fail(
                    f"slots.{k}.deleted",
                    f["deleted"],
                    "expected at least n - carried and at most n - substituted",
                )
            slots[k] = SlotErrors(
                **f,
                sources=self.sources(
                    self.get(s, "sources", f"slots.{k}."), f"slots.{k}.sources", sources
                ),
            )
        p = self.get(raw, "pointing", "")
        if not isinstance(p, Mapping):
            self.fail("pointing", p, "expected an object {n, wrong, missed, sources}")
        pf = {
            x: self.count(self.get(p, x, "pointing."), f"pointing.{x}")
            for x in ("n", "wrong", "missed")
        }
        if pf["wrong"] + pf["missed"] > pf["n"]:
            self.fail("pointing.missed", pf["missed"], f"expected wrong + missed <= n = {pf['n']}")
        pointing = PointingErrors(
            **pf,
            sources=self.sources(self.get(p, "sources", "pointing."), "pointing.sources", sources),
        )
        profile = PerceptionErrorProfile(
            task=name,
            channel=channel,
            dialogue_acts=das,
            eld_moves=tuple(moves),
            da_confusion=confusions["da_confusion"],
            move_confusion=confusions["move_confusion"],
            slots=slots,
            pointing=pointing,
            sources=sources,
            command=command,
            origin=self.origin,
        )
        if task is not None:
            profile.check_task(task)
        return profile


# -- the env side ------------------------------------------------------------------------------
class HeardMoves:
    """A profile as tables over the env's ELD moves (``action * n_da + DA``): a callable that
    :class:`~findrl.envs.FindEnv` calls per ELD move (its ``hearing`` hook).

    ``hear(action, da, u)`` with ``u`` (n, 3) uniforms from the env's generator returns the
    heard action and DA, and per slot the outcome (0 heard as said, 1 substituted, 2 deleted)
    of a slot that the move gives (ignored where it does not).
    """

    def __init__(self, profile: PerceptionErrorProfile, task: FindTask) -> None:
        profile.check_task(task)
        self.profile = profile
        n_da = len(task.dialogue_acts)
        self.n_da = n_da
        n_flat = len(EldAction) * n_da
        ids = [int(EldAction[a]) * n_da + task.da_index(d) for a, d in profile.eld_moves]
        prob = torch.eye(n_flat, dtype=torch.float64)  # a move the task lacks: heard as said
        idx = torch.tensor(ids)
        prob[idx.unsqueeze(1), idx.unsqueeze(0)] = profile.move_confusion.probabilities()
        none_id = int(EldAction.none) * n_da + task.da_index("none")
        # a gesture alone (silent give_l) is heard by the pointing recogniser
        pt = profile.pointing
        self.gesture_id = int(EldAction.give_l) * n_da + task.da_index("none")
        if ("give_l", "none") in profile.eld_moves:
            prob[self.gesture_id] = 0.0
            prob[self.gesture_id, none_id] = pt.missed_rate
            prob[self.gesture_id, self.gesture_id] = 1.0 - pt.missed_rate
        # only the heard moves that occur: a small CDF per row
        cols = (prob > 0).any(0).nonzero().squeeze(1)
        cdf = prob[:, cols].cumsum(1)
        cdf = cdf / cdf[:, -1:].clone()
        self._cdf = cdf[:, :-1].float()  # the last entry (1) never lies below a draw
        self._heard_id = cols
        # per heard flat move: does it carry O_T / L
        carries = torch.zeros(n_flat, 2, dtype=torch.bool)
        for slot_i, slot in enumerate(_SLOTS):
            for a in _GIVES_SLOT[slot]:
                carries[int(EldAction[a]) * n_da : (int(EldAction[a]) + 1) * n_da, slot_i] = True
        self._carries = carries
        # per said flat move and slot: P(substituted), P(deleted) of a carried slot
        rates = torch.zeros(n_flat, 2, 2)
        for slot_i, slot in enumerate(_SLOTS):
            rates[:, slot_i] = torch.tensor(profile.slots[slot].given_carried())
        if pt.n > pt.missed:
            rates[self.gesture_id, 1] = torch.tensor([pt.wrong / (pt.n - pt.missed), 0.0])
        # as cumulative thresholds: u < sub -> 1, u < sub + del -> 2
        self._sub = rates[..., 0]
        self._lost = rates[..., 0] + rates[..., 1]

    def __call__(
        self, action: torch.Tensor, da: torch.Tensor, u: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        said = torch.add(da.long(), action.long(), alpha=self.n_da)
        col = (self._cdf.index_select(0, said) <= u[:, :1]).sum(1)
        heard = self._heard_id.index_select(0, col)
        carried = self._carries.index_select(0, heard)
        v = u[:, 1:3]
        outcome = torch.where(
            v < self._sub.index_select(0, said),
            1,
            torch.where(v < self._lost.index_select(0, said), 2, 0),
        )
        outcome = torch.where(carried, outcome, 2)
        return heard // self.n_da, heard % self.n_da, outcome[:, 0], outcome[:, 1]


class PerceptionErrors(Transform):
    """HEL perceives ELD's moves through a measured :class:`PerceptionErrorProfile` (see the
    module docstring): the heard move from the profile's confusion, O_T and L substituted or
    deleted at its rates, a gesture alone at the pointing rates.

    Like :class:`~findrl.envs.transforms.ErrorInjection` it asks each step and reset for it
    through an input entry (:data:`~findrl.envs.find_env.PERCEIVE`); the env calls the
    profile's tables (its ``hearing``) and draws with its own generator, so a seeded env gives
    the same errors.
    """

    def __init__(self, profile: PerceptionErrorProfile) -> None:
        super().__init__(in_keys=[], out_keys=[])
        self.profile = profile

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self._ask(tensordict)

    def _reset_env_preprocess(self, tensordict: TensorDictBase | None) -> TensorDictBase | None:
        return self._ask(tensordict)

    def _ask(self, tensordict: TensorDictBase | None) -> TensorDictBase:
        parent = self.parent
        if parent is None:
            raise RuntimeError("PerceptionErrors must be appended to a FindEnv")
        env = parent.base_env
        if not isinstance(env, FindEnv):
            raise TypeError(f"PerceptionErrors needs a FindEnv, got {type(env).__name__}")
        hearing = env.hearing
        if not isinstance(hearing, HeardMoves) or hearing.profile is not self.profile:
            env.hearing = HeardMoves(self.profile, env.task)
        B = env.batch_size
        if tensordict is None:
            tensordict = TensorDict(batch_size=B)
        return tensordict.set(PERCEIVE, torch.ones(*B, 1, dtype=torch.bool))


def profile_table(profile: PerceptionErrorProfile) -> str:
    """The profile's figures as Markdown (each with its n and sources)."""

    def src(names: Sequence[str]) -> str:
        return ", ".join(f"{n} ({profile.sources[n].kind})" for n in names)

    da, mv, pt = profile.da_confusion, profile.move_confusion, profile.pointing
    rows = [
        "| figure | value | n | measured on |",
        "|---|---:|---:|---|",
        f"| DA classifier accuracy | {da.accuracy():.3f} | {da.n} | {src(da.sources)} |",
        f"| heard move = said move | {mv.accuracy():.3f} | {mv.n} | {src(mv.sources)} |",
    ]
    for k, s in profile.slots.items():
        name = {"ot": "O_T", "l": "L (spoken)"}[k]
        rows.append(
            f"| {name} substitution | {s.substitution_rate:.3f} | {s.n} | {src(s.sources)} |"
        )
        rows.append(f"| {name} deletion | {s.deletion_rate:.3f} | {s.n} | {src(s.sources)} |")
    rows.append(f"| pointing: wrong location | {pt.wrong_rate:.3f} | {pt.n} | {src(pt.sources)} |")
    rows.append(f"| pointing: missed | {pt.missed_rate:.3f} | {pt.n} | {src(pt.sources)} |")
    return "\n".join(rows) + "\n"
