"""The Find task as a typed object, loaded and validated from a task config.

A task config (``conf/task/*.yaml``) lists the room (locations, object kinds, colours, objects),
the dialogue-act tag set, the HEL and ELD action inventories with their dialogue acts and
multimodal realisations, the preconditions, and what ELD knows. A new task is a new config.

The *meaning* of each action (what ``verify_l`` does to the world) is fixed by :class:`HelAction`
and :class:`EldAction`; their integer values are the indices of the authors' published
expert table (``find_rule_data.json``), so a real annotated file and the synthetic corpus share
one encoding. A config chooses which actions exist and how each is realised.

Example::

    >>> from findrl.task import load_task
    >>> task = load_task("find_study")
    >>> [loc.name for loc in task.locations]
    ['drawer', 'shelf', 'cabinet']
    >>> task.hel_action("verify_o").requires
    ('ot', 'l')
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from findrl.paths import CONF_DIR

Slot = Literal["ot", "l", "o"]
SLOTS: tuple[Slot, ...] = ("ot", "l", "o")


class HelAction(enum.IntEnum):
    """HEL's actions; the value is the index used by the corpus and the expert table."""

    none = 0
    request_ot = 1
    request_l = 2
    verify_ot = 3
    verify_l = 4
    verify_o = 5
    acknowledge = 6
    affirm = 7
    negate = 8


class EldAction(enum.IntEnum):
    """ELD's actions; the value is the index used by the corpus and the expert table."""

    none = 0
    give_ot = 1
    give_l = 2
    give_ot_l = 3
    acknowledge = 4
    affirm = 5
    negate = 6


class Speaker(enum.StrEnum):
    ELD = "ELD"
    HEL = "HEL"


class HoAction(enum.StrEnum):
    """Haptic-ostensive actions: they bring a physical thing into focus through touch."""

    touch = "touch"
    open = "open"
    hold_up = "hold_up"
    take_out_show = "take_out_show"


class LocationKind(enum.StrEnum):
    """How a location is built (the simulated robot uses it): a drawer slides on a prismatic
    joint, a cabinet and a fridge have a hinged door, the others are open surfaces."""

    drawer = "drawer"
    cabinet = "cabinet"
    fridge = "fridge"
    shelf = "shelf"
    counter = "counter"
    table = "table"
    basket = "basket"


#: Locations whose contents are hidden until HEL opens them.
CLOSED_KINDS = frozenset({LocationKind.drawer, LocationKind.cabinet, LocationKind.fridge})


class TaskConfigError(ValueError):
    """A task config is invalid; the message names the source, the field and the value."""

    def __init__(self, source: str, field_path: str, value: Any, problem: str) -> None:
        self.source, self.field, self.value, self.problem = source, field_path, value, problem
        super().__init__(f"{source}: field '{field_path}' = {value!r}: {problem}")


@dataclass(frozen=True)
class Location:
    name: str
    kind: LocationKind
    synonyms: tuple[str, ...]
    #: Position in the room (metres, robot base frame); used by pointing and the robot.
    position: tuple[float, float, float]


@dataclass(frozen=True)
class ObjectKind:
    name: str
    synonyms: tuple[str, ...]


@dataclass(frozen=True)
class TaskObject:
    name: str
    kind: str
    colour: str

    @property
    def description(self) -> str:
        return f"{self.colour} {self.kind}"


@dataclass(frozen=True)
class ActionSpec:
    """One action of an inventory and its fixed multimodal realisation."""

    name: str
    index: int
    #: Dialogue acts this action is uttered with, the typical one first.
    das: tuple[str, ...]
    speech: bool
    #: What the speaker points at while doing it (``None``: no pointing gesture).
    pointing: Literal["location", "object"] | None
    ho: HoAction | None
    ho_target: Literal["location", "object"] | None
    #: Slots ELD must have uttered before HEL may take this action (the paper's preconditions).
    requires: tuple[Slot, ...] = ()


@dataclass(frozen=True)
class FindTask:
    """A validated Find task: the room, the inventories and the tag set."""

    name: str
    locations: tuple[Location, ...]
    object_kinds: tuple[ObjectKind, ...]
    colours: tuple[str, ...]
    objects: tuple[TaskObject, ...]
    dialogue_acts: tuple[str, ...]
    hel_actions: tuple[ActionSpec, ...]
    eld_actions: tuple[ActionSpec, ...]
    #: Probability that ELD's first location guess is right (the corpus' ELD lives in the
    #: home; the user study's participants did not know where things were).
    eld_knows_location_prob: float
    source: str = "<dict>"
    _index: dict[str, dict[str, int]] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._index.update(
            location={x.name: i for i, x in enumerate(self.locations)},
            object={x.name: i for i, x in enumerate(self.objects)},
            kind={x.name: i for i, x in enumerate(self.object_kinds)},
            da={x: i for i, x in enumerate(self.dialogue_acts)},
            hel={x.name: i for i, x in enumerate(self.hel_actions)},
            eld={x.name: i for i, x in enumerate(self.eld_actions)},
        )

    # -- look-ups ---------------------------------------------------------------------------
    @property
    def location_names(self) -> tuple[str, ...]:
        return tuple(x.name for x in self.locations)

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(x.name for x in self.objects)

    @property
    def hel_action_names(self) -> tuple[str, ...]:
        return tuple(x.name for x in self.hel_actions)

    @property
    def eld_action_names(self) -> tuple[str, ...]:
        return tuple(x.name for x in self.eld_actions)

    def location(self, name: str) -> Location:
        return self.locations[self._lookup("location", name)]

    def object(self, name: str) -> TaskObject:
        return self.objects[self._lookup("object", name)]

    def object_kind(self, name: str) -> ObjectKind:
        return self.object_kinds[self._lookup("kind", name)]

    def hel_action(self, name: str) -> ActionSpec:
        return self.hel_actions[self._lookup("hel", name)]

    def eld_action(self, name: str) -> ActionSpec:
        return self.eld_actions[self._lookup("eld", name)]

    def action(self, speaker: Speaker | str, name: str) -> ActionSpec:
        return self.hel_action(name) if Speaker(speaker) is Speaker.HEL else self.eld_action(name)

    def da_index(self, name: str) -> int:
        return self._lookup("da", name)

    def has(
        self, table: Literal["location", "object", "kind", "da", "hel", "eld"], name: str
    ) -> bool:
        return name in self._index[table]

    @property
    def hel_pairs(self) -> tuple[tuple[str, str], ...]:
        """HEL's (action, DA) pairs in inventory order: the agent's action space."""
        return tuple((a.name, d) for a in self.hel_actions for d in a.das)

    def objects_of_kind(self, kind: str) -> tuple[TaskObject, ...]:
        return tuple(o for o in self.objects if o.kind == kind)

    def kind_of(self, ot: str) -> str:
        """The kind an O_T value speaks of: an object's kind, or the value itself when it is
        already a kind name (ELD said only "my cup")."""
        return self.object(ot).kind if self.has("object", ot) else ot

    def _lookup(self, table: str, name: str) -> int:
        try:
            return self._index[table][name]
        except KeyError:
            allowed = ", ".join(self._index[table])
            raise KeyError(
                f"task '{self.name}': unknown {table} {name!r}; allowed: {allowed}"
            ) from None


# ------------------------------------------------------------------------------------------
# Loading and validation
# ------------------------------------------------------------------------------------------
_TOP_KEYS = {
    "name",
    "locations",
    "object_kinds",
    "colours",
    "objects",
    "dialogue_acts",
    "hel_actions",
    "eld_actions",
    "eld",
}
_ACTION_KEYS = {"name", "das", "speech", "pointing", "ho", "ho_target", "requires"}


class _Checker:
    """Small helpers that raise :class:`TaskConfigError` with the field path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, value: Any, problem: str) -> None:
        raise TaskConfigError(self.source, path, value, problem)

    def mapping(self, path: str, value: Any, keys: set[str], required: set[str]) -> Mapping:
        if not isinstance(value, Mapping):
            self.fail(path, value, "expected a mapping")
        unknown = sorted(set(value) - keys)
        if unknown:
            self.fail(
                f"{path}.{unknown[0]}" if path else unknown[0],
                value[unknown[0]],
                f"unknown key; allowed: {', '.join(sorted(keys))}",
            )
        for k in sorted(required):
            if k not in value:
                self.fail(f"{path}.{k}" if path else k, None, "required key is missing")
        return value

    def name(self, path: str, value: Any) -> str:
        if not isinstance(value, str) or not value.strip() or value != value.strip():
            self.fail(path, value, "expected a non-empty name without surrounding spaces")
        return value

    def nonempty_list(self, path: str, value: Any) -> Sequence:
        if not isinstance(value, Sequence) or isinstance(value, str) or len(value) == 0:
            self.fail(path, value, "expected a non-empty list")
        return value

    def unique(self, path: str, names: Sequence[str]) -> None:
        seen: set[str] = set()
        for i, n in enumerate(names):
            if n in seen:
                self.fail(
                    f"{path}[{i}].name" if path.endswith("s") else f"{path}[{i}]",
                    n,
                    "duplicate name",
                )
            seen.add(n)

    def choice(self, path: str, value: Any, allowed: Sequence[Any]) -> Any:
        if value not in allowed:
            self.fail(path, value, f"allowed: {', '.join(map(str, allowed))}")
        return value


def task_from_dict(raw: Mapping[str, Any], source: str = "<dict>") -> FindTask:
    """Build a :class:`FindTask` from a plain mapping (a parsed YAML or Hydra node).

    Raises:
        TaskConfigError: naming the field and value of the first problem found.
    """
    c = _Checker(source)
    c.mapping("", raw, _TOP_KEYS, _TOP_KEYS - {"eld"})
    name = c.name("name", raw["name"])

    locations = []
    for i, loc in enumerate(c.nonempty_list("locations", raw["locations"])):
        p = f"locations[{i}]"
        c.mapping(p, loc, {"name", "kind", "synonyms", "position"}, {"name", "kind"})
        kind = c.choice(f"{p}.kind", loc["kind"], [k.value for k in LocationKind])
        pos = loc.get("position", (0.0, 0.0, 0.0))
        if not (
            isinstance(pos, Sequence)
            and len(pos) == 3
            and all(isinstance(x, int | float) for x in pos)
        ):
            c.fail(f"{p}.position", pos, "expected three numbers [x, y, z] in metres")
        locations.append(
            Location(
                name=c.name(f"{p}.name", loc["name"]),
                kind=LocationKind(kind),
                synonyms=_synonyms(c, f"{p}.synonyms", loc.get("synonyms", []), loc["name"]),
                position=tuple(float(x) for x in pos),
            )
        )
    c.unique("locations", [x.name for x in locations])

    kinds = []
    for i, k in enumerate(c.nonempty_list("object_kinds", raw["object_kinds"])):
        p = f"object_kinds[{i}]"
        c.mapping(p, k, {"name", "synonyms"}, {"name"})
        kinds.append(
            ObjectKind(
                c.name(f"{p}.name", k["name"]),
                _synonyms(c, f"{p}.synonyms", k.get("synonyms", []), k["name"]),
            )
        )
    c.unique("object_kinds", [x.name for x in kinds])
    kind_names = [k.name for k in kinds]
    # A word may name one location or one kind only: perception could not tell which is meant.
    owner: dict[str, str] = {}
    named = [(f"locations[{i}]", x) for i, x in enumerate(locations)]
    named += [(f"object_kinds[{i}]", x) for i, x in enumerate(kinds)]
    for p, x in named:
        for j, word in enumerate(x.synonyms):
            first = owner.setdefault(word.lower(), f"{p} ('{x.name}')")
            if not first.startswith(f"{p} "):
                where = f"{p}.name" if j == 0 else f"{p}.synonyms[{j - 1}]"
                c.fail(where, word, f"already names {first}; a word names one place or kind")

    colours = [
        c.name(f"colours[{i}]", x) for i, x in enumerate(c.nonempty_list("colours", raw["colours"]))
    ]
    c.unique("colours", colours)

    objects = []
    for i, o in enumerate(c.nonempty_list("objects", raw["objects"])):
        p = f"objects[{i}]"
        c.mapping(p, o, {"name", "kind", "colour"}, {"kind", "colour"})
        kind = c.choice(f"{p}.kind", o["kind"], kind_names)
        colour = c.choice(f"{p}.colour", o["colour"], colours)
        oname = c.name(f"{p}.name", o.get("name", f"{colour}_{kind}"))
        objects.append(TaskObject(oname, kind, colour))
    c.unique("objects", [x.name for x in objects])
    descriptions = [o.description for o in objects]
    for i, d in enumerate(descriptions):
        if descriptions.index(d) != i:
            c.fail(
                f"objects[{i}]",
                d,
                "two objects share kind and colour: ELD could not tell them apart",
            )

    das = [
        c.name(f"dialogue_acts[{i}]", x)
        for i, x in enumerate(c.nonempty_list("dialogue_acts", raw["dialogue_acts"]))
    ]
    c.unique("dialogue_acts", das)
    if das[0] != "none":
        c.fail("dialogue_acts[0]", das[0], "the first tag must be 'none' (a move without speech)")

    hel = _actions(c, "hel_actions", raw["hel_actions"], HelAction, das)
    eld = _actions(c, "eld_actions", raw["eld_actions"], EldAction, das)
    for required, actions, path in (
        ((HelAction.none, HelAction.verify_o), hel, "hel_actions"),
        ((EldAction.none, EldAction.affirm), eld, "eld_actions"),
    ):
        have = {a.name for a in actions}
        for r in required:
            if r.name not in have:
                c.fail(path, sorted(have), f"the Find task needs action '{r.name}'")

    eld_raw = c.mapping("eld", raw.get("eld", {}), {"knows_location_prob"}, set())
    prob = eld_raw.get("knows_location_prob", 0.0)
    if not isinstance(prob, int | float) or not 0.0 <= prob <= 1.0:
        c.fail("eld.knows_location_prob", prob, "expected a probability in [0, 1]")

    return FindTask(
        name=name,
        locations=tuple(locations),
        object_kinds=tuple(kinds),
        colours=tuple(colours),
        objects=tuple(objects),
        dialogue_acts=tuple(das),
        hel_actions=hel,
        eld_actions=eld,
        eld_knows_location_prob=float(prob),
        source=source,
    )


def _synonyms(c: _Checker, path: str, value: Any, name: str) -> tuple[str, ...]:
    if not isinstance(value, Sequence) or isinstance(value, str):
        c.fail(path, value, "expected a list of words")
    words = [c.name(f"{path}[{i}]", w) for i, w in enumerate(value)]
    # The canonical name (with '_' read as a space) is always a synonym of itself.
    canonical = name.replace("_", " ")
    return tuple(dict.fromkeys([canonical, *words]))


def _actions(
    c: _Checker, path: str, value: Any, enum_cls: type[enum.IntEnum], das: list[str]
) -> tuple[ActionSpec, ...]:
    specs = []
    allowed_names = [a.name for a in enum_cls]
    for i, a in enumerate(c.nonempty_list(path, value)):
        p = f"{path}[{i}]"
        c.mapping(p, a, _ACTION_KEYS, {"name", "das"})
        name = c.choice(f"{p}.name", a["name"], allowed_names)
        act_das = c.nonempty_list(f"{p}.das", a["das"])
        for j, d in enumerate(act_das):
            c.choice(f"{p}.das[{j}]", d, das)
        pointing = a.get("pointing")
        if pointing is not None:
            c.choice(f"{p}.pointing", pointing, ["location", "object"])
        ho = a.get("ho")
        if ho is not None:
            c.choice(f"{p}.ho", ho, [h.value for h in HoAction])
        ho_target = a.get("ho_target")
        if (ho is None) != (ho_target is None):
            c.fail(f"{p}.ho_target", ho_target, "'ho' and 'ho_target' go together")
        if ho_target is not None:
            c.choice(f"{p}.ho_target", ho_target, ["location", "object"])
        requires = a.get("requires", [])
        if not isinstance(requires, Sequence) or isinstance(requires, str):
            c.fail(f"{p}.requires", requires, "expected a list of slots")
        for j, s in enumerate(requires):
            c.choice(f"{p}.requires[{j}]", s, ["ot", "l"])
        speech = a.get("speech", act_das[0] != "none")
        if not isinstance(speech, bool):
            c.fail(f"{p}.speech", speech, "expected true or false")
        specs.append(
            ActionSpec(
                name=name,
                index=int(enum_cls[name]),
                das=tuple(act_das),
                speech=speech,
                pointing=pointing,
                ho=HoAction(ho) if ho else None,
                ho_target=ho_target,
                requires=tuple(requires),
            )
        )
    c.unique(path, [s.name for s in specs])
    specs.sort(key=lambda s: s.index)
    return tuple(specs)


def typical_pairs(pairs: Sequence[tuple[str, str]]) -> dict[str, int]:
    """Each HEL action's index in ``pairs`` with its typical DA (its first pair: an action's
    DAs are listed typical first)."""
    out: dict[str, int] = {}
    for i, (action, _) in enumerate(pairs):
        out.setdefault(action, i)
    return out


def load_task(name_or_path: str | Path) -> FindTask:
    """Load a task by config name (``conf/task/NAME.yaml``) or from a YAML file path."""
    path = Path(name_or_path)
    if path.suffix not in {".yaml", ".yml"}:
        path = CONF_DIR / "task" / f"{name_or_path}.yaml"
        if not path.exists():
            known = sorted(p.stem for p in (CONF_DIR / "task").glob("*.yaml"))
            raise FileNotFoundError(
                f"no task config named {str(name_or_path)!r}; known: {', '.join(known)}"
            )
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise TaskConfigError(str(path), "<yaml>", None, f"not valid YAML: {e}") from e
    return task_from_dict(raw, source=str(path))
