"""Held-out participants: personas (ELD behaviours the corpus does not have) and their batched
user model for FindEnv. See :mod:`findrl.participants.personas`."""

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
    "persona",
]
