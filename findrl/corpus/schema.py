"""The corpus schema: a trial is the world, ELD's target and knowledge, and the moves in order.

One trial is one JSON object (one line of a JSONL file)::

    {"id": "find_study-0-00000", "task": "find_study", "source": "synthetic",
     "placement": {"red_cup": "drawer", ...}, "target": "red_cup",
     "eld_knows_location": false, "augmented": false,
     "moves": [
       {"speaker": "ELD", "text": "I need my red mug.", "da": "instruct", "action": "give_ot",
        "ot": "red_cup", "l": null, "o": null, "pointing": null,
        "ho_action": null, "ho_target": null, "belief": [1, 0, 0]},
       ...]}

``belief`` is ELD's belief of HEL's knowledge of (O_T, L, O) after the move: 0 HEL does not
know, 1 knows (matches ELD's), 2 has a wrong one. ``ot`` is an object name or a bare kind name
(ELD said only "my cup"); ``l`` a location; ``o`` the object HEL took out. ``gold`` holds
optional gold annotations (what was really said, the intended DA, ...) that evaluation uses;
the same schema stores interactive sessions, whose ``text`` is what the robot recognised.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from findrl.task import FindTask, HoAction, Speaker


class TrialSource(enum.StrEnum):
    synthetic = "synthetic"
    human = "human"
    session = "session"


#: Keys allowed in a move's ``gold`` annotations.
GOLD_KEYS = ("text", "da", "action", "ot", "l", "pointing")


@dataclass
class Move:
    speaker: Speaker
    text: str
    da: str
    action: str
    belief: tuple[int, int, int]
    ot: str | None = None
    l: str | None = None
    o: str | None = None
    pointing: str | None = None
    ho_action: HoAction | None = None
    ho_target: str | None = None
    gold: dict[str, str | None] | None = None
    augmented: bool = False

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "speaker": self.speaker.value,
            "text": self.text,
            "da": self.da,
            "action": self.action,
            "ot": self.ot,
            "l": self.l,
            "o": self.o,
            "pointing": self.pointing,
            "ho_action": self.ho_action.value if self.ho_action else None,
            "ho_target": self.ho_target,
            "belief": list(self.belief),
        }
        if self.gold:
            d["gold"] = dict(self.gold)
        if self.augmented:
            d["augmented"] = True
        return d


@dataclass
class Trial:
    id: str
    task: str
    placement: dict[str, str]
    target: str
    eld_knows_location: bool
    moves: list[Move] = field(default_factory=list)
    source: TrialSource = TrialSource.synthetic
    augmented: bool = False

    @property
    def success(self) -> bool:
        """HEL showed the target and ELD affirmed (the Find task's success)."""
        for prev, nxt in zip(self.moves, self.moves[1:], strict=False):
            if (
                prev.speaker is Speaker.HEL
                and prev.action == "verify_o"
                and prev.o == self.target
                and nxt.speaker is Speaker.ELD
                and nxt.action == "affirm"
            ):
                return True
        return False

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "id": self.id,
            "task": self.task,
            "source": self.source.value,
            "placement": dict(self.placement),
            "target": self.target,
            "eld_knows_location": self.eld_knows_location,
        }
        if self.augmented:
            d["augmented"] = True
        d["moves"] = [m.to_dict() for m in self.moves]
        return d


# ------------------------------------------------------------------------------------------
# Validation against a task
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Problem:
    """One thing wrong with a trial: the field (e.g. ``moves[3].da``), its value, the rule."""

    field: str
    value: Any
    message: str

    def __str__(self) -> str:
        return f"field '{self.field}' = {self.value!r}: {self.message}"


_TRIAL_KEYS = {
    "id",
    "task",
    "source",
    "placement",
    "target",
    "eld_knows_location",
    "moves",
    "augmented",
}
_TRIAL_REQUIRED = _TRIAL_KEYS - {"source", "augmented"}
_MOVE_KEYS = {
    "speaker",
    "text",
    "da",
    "action",
    "ot",
    "l",
    "o",
    "pointing",
    "ho_action",
    "ho_target",
    "belief",
    "gold",
    "augmented",
}
_MOVE_REQUIRED = {"speaker", "text", "da", "action", "belief"}


def _allowed(values: Any) -> str:
    return "allowed: " + ", ".join(map(str, values))


def _name_problem(field: str, value: Any, allowed: Any, known: bool) -> Problem | None:
    """The problem of a field that holds a name (a string among ``allowed``), if any."""
    if not isinstance(value, str):
        return Problem(field, value, f"expected a name (a string); {_allowed(allowed)}")
    return None if known else Problem(field, value, _allowed(allowed))


#: The slots each action's move must carry (a give names what it gives; a verification what it
#: verifies). HEL's verify_o may find nothing at the location (``o`` null), so ``o`` is optional.
REQUIRED_SLOTS: dict[tuple[str, str], tuple[str, ...]] = {
    ("ELD", "give_ot"): ("ot",),
    ("ELD", "give_l"): ("l",),
    ("ELD", "give_ot_l"): ("ot", "l"),
    ("HEL", "verify_ot"): ("ot",),
    ("HEL", "verify_l"): ("l",),
    ("HEL", "verify_o"): ("ot", "l"),
}


def check_trial(raw: Any, task: FindTask) -> list[Problem]:
    """Every problem of one parsed trial against ``task`` (empty when it is valid)."""
    out: list[Problem] = []
    if not isinstance(raw, Mapping):
        return [Problem("<trial>", raw, "expected a JSON object")]
    for k in sorted(set(raw) - _TRIAL_KEYS):
        out.append(Problem(k, raw[k], f"unknown field; {_allowed(sorted(_TRIAL_KEYS))}"))
    for k in sorted(_TRIAL_REQUIRED - set(raw)):
        out.append(Problem(k, None, "required field is missing"))
    if out:
        return out

    if not isinstance(raw["id"], str) or not raw["id"]:
        out.append(Problem("id", raw["id"], "expected a non-empty string"))
    if raw["task"] != task.name:
        out.append(Problem("task", raw["task"], f"the corpus is read against task '{task.name}'"))
    sources = [s.value for s in TrialSource]
    source = raw.get("source", "synthetic")
    if (bad := _name_problem("source", source, sources, source in sources)) is not None:
        out.append(bad)
    for k in ("eld_knows_location", "augmented"):
        if k in raw and not isinstance(raw[k], bool):
            out.append(Problem(k, raw[k], "expected true or false"))

    placement = raw["placement"]
    if not isinstance(placement, Mapping) or not placement:
        out.append(
            Problem("placement", placement, "expected a non-empty object {object: location}")
        )
        placement = {}
    for obj, loc in placement.items():
        if not task.has("object", obj):
            out.append(Problem(f"placement.{obj}", obj, _allowed(task.object_names)))
        known = isinstance(loc, str) and task.has("location", loc)
        if (bad := _name_problem(f"placement.{obj}", loc, task.location_names, known)) is not None:
            out.append(bad)
    target = raw["target"]
    known = isinstance(target, str) and task.has("object", target)
    if (bad := _name_problem("target", target, task.object_names, known)) is not None:
        out.append(bad)
    elif placement and target not in placement:
        out.append(Problem("target", target, "the target must be placed in the room"))

    moves = raw["moves"]
    if not isinstance(moves, list) or not moves:
        out.append(Problem("moves", moves, "expected a non-empty list of moves"))
        return out
    session = source == TrialSource.session.value
    for i, m in enumerate(moves):
        out.extend(_check_move(f"moves[{i}]", m, task, session=session))
    return out


def _allowed_das(task: FindTask, speaker: str, action: str, session: bool) -> tuple[str, ...]:
    """The DAs a move of ``speaker``'s ``action`` may have: the task's; in a session log, ELD's
    ``none`` also those perception alone gives (:func:`_perceived_only_das`)."""
    das = tuple(task.action(speaker, action).das)
    if session and speaker == "ELD" and action == "none":
        das += _perceived_only_das(task)
    return das


def _perceived_only_das(task: FindTask) -> tuple[str, ...]:
    """The DAs of the task's scheme that no ELD action allows (find_study: ``query_w``, a
    wh-question to the robot), ``none`` aside: the robot's perception still perceives them,
    as ELD's action ``none`` (:mod:`findrl.interaction.perceive`), so a session log holds
    them."""
    used = {d for a in task.eld_actions for d in a.das}
    return tuple(d for d in task.dialogue_acts if d not in used and d != "none")


def _check_move(p: str, m: Any, task: FindTask, *, session: bool = False) -> list[Problem]:
    out: list[Problem] = []
    if not isinstance(m, Mapping):
        return [Problem(p, m, "expected a JSON object")]
    for k in sorted(set(m) - _MOVE_KEYS):
        out.append(Problem(f"{p}.{k}", m[k], f"unknown field; {_allowed(sorted(_MOVE_KEYS))}"))
    for k in sorted(_MOVE_REQUIRED - set(m)):
        out.append(Problem(f"{p}.{k}", None, "required field is missing"))
    if out:
        return out
    speaker, action, da = m["speaker"], m["action"], m["da"]
    action_ok = False
    if bad := _name_problem(f"{p}.speaker", speaker, ["ELD", "HEL"], speaker in ("ELD", "HEL")):
        out.append(bad)
    else:
        names = task.hel_action_names if speaker == "HEL" else task.eld_action_names
        action_ok = isinstance(action, str) and action in names
        if not action_ok:
            msg = f"not an action of {speaker}; {_allowed(names)}"
            if not isinstance(action, str):
                msg = f"expected a name (a string); {msg}"
            out.append(Problem(f"{p}.action", action, msg))
    if not isinstance(m["text"], str):
        out.append(Problem(f"{p}.text", m["text"], "expected a string"))
    da_ok = isinstance(da, str) and task.has("da", da)
    if (bad := _name_problem(f"{p}.da", da, task.dialogue_acts, da_ok)) is not None:
        out.append(bad)
    elif isinstance(m["text"], str) and m["text"].strip() and da == "none":
        out.append(Problem(f"{p}.da", da, "a move with speech needs a dialogue act"))
    elif action_ok and da not in (das := _allowed_das(task, speaker, action, session)):
        out.append(
            Problem(f"{p}.da", da, f"not a dialogue act of {speaker} {action}; {_allowed(das)}")
        )
    if action_ok:
        for slot in REQUIRED_SLOTS.get((speaker, action), ()):
            if m.get(slot) is None:
                out.append(Problem(f"{p}.{slot}", None, f"{speaker} {action} needs its '{slot}'"))

    kinds = [k.name for k in task.object_kinds]
    for slot, ok in (
        ("ot", lambda v: task.has("object", v) or v in kinds),
        ("o", lambda v: task.has("object", v)),
        ("l", lambda v: task.has("location", v)),
        ("pointing", lambda v: task.has("location", v) or task.has("object", v)),
        ("ho_target", lambda v: task.has("location", v) or task.has("object", v)),
    ):
        v = m.get(slot)
        if v is not None and (not isinstance(v, str) or not ok(v)):
            allowed = {
                "ot": [*task.object_names, *kinds],
                "o": task.object_names,
                "l": task.location_names,
            }.get(slot, [*task.location_names, *task.object_names])
            out.append(Problem(f"{p}.{slot}", v, _allowed(allowed)))
    ho = m.get("ho_action")
    hos = [h.value for h in HoAction]
    if ho is not None and (bad := _name_problem(f"{p}.ho_action", ho, hos, ho in hos)):
        out.append(bad)
    if (ho is None) != (m.get("ho_target") is None):
        out.append(
            Problem(f"{p}.ho_target", m.get("ho_target"), "'ho_action' and 'ho_target' go together")
        )

    b = m["belief"]
    if not (
        isinstance(b, list) and len(b) == 3 and all(type(x) is int and x in (0, 1, 2) for x in b)
    ):
        out.append(Problem(f"{p}.belief", b, "expected [O_T, L, O], each 0, 1 or 2"))
    gold = m.get("gold")
    if gold is not None:
        if not isinstance(gold, Mapping):
            out.append(Problem(f"{p}.gold", gold, "expected an object"))
        else:
            for k in sorted(set(gold) - set(GOLD_KEYS)):
                out.append(
                    Problem(f"{p}.gold.{k}", gold[k], f"unknown gold field; {_allowed(GOLD_KEYS)}")
                )
            for k in sorted(set(gold) & set(GOLD_KEYS)):
                if gold[k] is not None and not isinstance(gold[k], str):
                    out.append(Problem(f"{p}.gold.{k}", gold[k], "expected a string or null"))
            g = gold.get("da")
            if isinstance(g, str) and not task.has("da", g):
                out.append(Problem(f"{p}.gold.da", g, _allowed(task.dialogue_acts)))
    if "augmented" in m and not isinstance(m["augmented"], bool):
        out.append(Problem(f"{p}.augmented", m["augmented"], "expected true or false"))
    return out


def trial_from_dict(raw: Mapping[str, Any]) -> Trial:
    """Build a :class:`Trial` from a mapping that :func:`check_trial` accepted."""
    moves = [
        Move(
            speaker=Speaker(m["speaker"]),
            text=m["text"],
            da=m["da"],
            action=m["action"],
            belief=tuple(m["belief"]),
            ot=m.get("ot"),
            l=m.get("l"),
            o=m.get("o"),
            pointing=m.get("pointing"),
            ho_action=HoAction(m["ho_action"]) if m.get("ho_action") else None,
            ho_target=m.get("ho_target"),
            gold=dict(m["gold"]) if m.get("gold") else None,
            augmented=bool(m.get("augmented", False)),
        )
        for m in raw["moves"]
    ]
    return Trial(
        id=raw["id"],
        task=raw["task"],
        placement=dict(raw["placement"]),
        target=raw["target"],
        eld_knows_location=raw["eld_knows_location"],
        moves=moves,
        source=TrialSource(raw.get("source", "synthetic")),
        augmented=bool(raw.get("augmented", False)),
    )
