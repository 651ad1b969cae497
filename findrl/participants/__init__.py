"""Held-out participants: personas (ELD behaviours the corpus does not have) and the
``participant`` config group (:func:`participants_of`). See :mod:`findrl.participants.personas`;
their batched user model for FindEnv is :class:`findrl.envs.PersonaUser` (one layer up)."""

from findrl.participants.config import participants_of
from findrl.participants.personas import (
    PERSONAS,
    ChangesMind,
    GesturesOnly,
    Impatient,
    LiteralMinded,
    OverInformative,
    Persona,
    Terse,
    Uncertain,
    Vague,
    WrongThenCorrects,
    persona,
)

__all__ = [
    "PERSONAS",
    "ChangesMind",
    "GesturesOnly",
    "Impatient",
    "LiteralMinded",
    "OverInformative",
    "Persona",
    "Terse",
    "Uncertain",
    "Vague",
    "WrongThenCorrects",
    "participants_of",
    "persona",
]
