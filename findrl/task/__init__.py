"""The Find task: the room, the action inventories and the dialogue-act tag set."""

from findrl.task.spec import (
    CLOSED_KINDS,
    SLOTS,
    ActionSpec,
    EldAction,
    FindTask,
    HelAction,
    HoAction,
    Location,
    LocationKind,
    ObjectKind,
    Slot,
    Speaker,
    TaskConfigError,
    TaskObject,
    load_task,
    task_from_dict,
)

__all__ = [
    "CLOSED_KINDS",
    "SLOTS",
    "ActionSpec",
    "EldAction",
    "FindTask",
    "HelAction",
    "HoAction",
    "Location",
    "LocationKind",
    "ObjectKind",
    "Slot",
    "Speaker",
    "TaskConfigError",
    "TaskObject",
    "load_task",
    "task_from_dict",
]
