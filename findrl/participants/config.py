"""The ``participant`` config group: who answers as ELD in the env (and in evaluations).

Options: ``corpus`` (the default: the neural user simulator, trained on the corpus), one per
persona of :data:`~findrl.participants.personas.PERSONAS` (its parameters overridable, e.g.
``participant=impatient participant.patience=5``), and ``all`` (every persona and the
simulator, for cross-evaluation). The options have different fields, so each has its own
schema, ``participant/schema_participant_<option>``; the persona options' schemas ARE the
persona dataclasses (:func:`option_schemas`), so the registry stays the one list of personas
and their parameters.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from omegaconf import DictConfig, OmegaConf

from findrl.participants.personas import GROUP, PERSONAS, Persona

#: The option for the neural user simulator.
CORPUS = "corpus"
#: The option for every persona (and the simulator).
ALL = "all"


@dataclass
class CorpusParticipant:
    """``participant=corpus``: the neural user simulator answers (the corpus' ELD)."""

    name: str = CORPUS

    def __post_init__(self) -> None:
        if self.name != CORPUS:
            raise ValueError(f"{GROUP}.name = {self.name!r}: expected {CORPUS!r}")


@dataclass
class AllParticipants:
    """``participant=all``: each of ``personas`` (default parameters), and the simulator
    unless ``include_corpus`` is false."""

    name: str = ALL
    personas: list[str] = field(default_factory=lambda: list(PERSONAS))
    include_corpus: bool = True

    def __post_init__(self) -> None:
        if self.name != ALL:
            raise ValueError(f"{GROUP}.name = {self.name!r}: expected {ALL!r}")
        for p in self.personas:
            if p not in PERSONAS:
                raise ValueError(
                    f"{GROUP}.personas: {p!r} is not a persona; allowed: {', '.join(PERSONAS)}"
                )
        if not self.personas and not self.include_corpus:
            raise ValueError(f"{GROUP}.personas = []: with include_corpus false, nobody answers")


def option_schemas() -> dict[str, type]:
    """option -> schema of the ``participant`` group: corpus, each persona, all."""
    return {CORPUS: CorpusParticipant, **PERSONAS, ALL: AllParticipants}


def participants_of(cfg: DictConfig | Any) -> dict[str, Persona | None]:
    """Who to evaluate on, from a composed config (or its ``participant`` node): name ->
    persona, None for the neural simulator. ``{"corpus": None}`` by default, ``{name:
    persona}`` for one persona, every persona (and ``"corpus"``) for ``all``. A value out of
    range raises ``ValueError("participant.<key> = <value>: expected ...")``: call it right
    after composing, before any work."""
    node = cfg
    if isinstance(cfg, DictConfig) and "name" not in cfg:  # the whole config
        node = cfg.get(GROUP, None)  # a config from before the group: the simulator
    if node is None:
        return {CORPUS: None}
    name = node["name"] if isinstance(node, DictConfig | Mapping) else node.name
    schema = option_schemas().get(name)
    if schema is None:
        allowed = ", ".join(option_schemas())
        raise ValueError(f"{GROUP}.name = {name!r}: expected one of {allowed}")
    if isinstance(node, DictConfig):
        obj = OmegaConf.to_object(node)  # the schema's __post_init__ checks the values
    elif isinstance(node, Mapping):
        obj = schema(**node)
    else:
        obj = node
    if not isinstance(obj, schema):
        raise TypeError(f"{GROUP}: {type(obj).__name__} is not the schema of {name!r}")
    if isinstance(obj, CorpusParticipant):
        return {CORPUS: None}
    if isinstance(obj, AllParticipants):
        out: dict[str, Persona | None] = {CORPUS: None} if obj.include_corpus else {}
        out.update({p: PERSONAS[p]() for p in obj.personas})
        return out
    return {obj.name: obj}
