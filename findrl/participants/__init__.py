"""Held-out participants: personas (ELD behaviours the corpus does not have), their batched
user model for FindEnv (:class:`PersonaUser`) and the ``participant`` config group
(:func:`participants_of`). See :mod:`findrl.participants.personas`."""

from findrl.participants.batched import EldAnswer, PersonaUser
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
    "EldAnswer",
    "GesturesOnly",
    "Impatient",
    "LiteralMinded",
    "OverInformative",
    "Persona",
    "PersonaUser",
    "Terse",
    "Uncertain",
    "Vague",
    "WrongThenCorrects",
    "participants_of",
    "persona",
]
