"""Perception: what the robot makes of a person's speech and gestures (paper §5.1).

Names are exported lazily (module ``__getattr__``): ``import findrl.perception`` stays light,
and ``transformers`` or ``nltk`` are imported only once a classifier or WordNet is built.

Example::

    >>> from findrl.perception import DaClassifierConfig
    >>> DaClassifierConfig().speakers
    (<Speaker.ELD: 'ELD'>,)
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# Public name -> the module (under findrl.perception) that defines it.
_EXPORTS: dict[str, str] = {
    # -- dialogue-act classifier (ALBERT) and its data augmentation --
    "DaClassifier": "da_classifier",
    "DaClassifierConfig": "da_classifier",
    "DaClassifierLoadError": "da_classifier",
    "NO_SPEECH_DA": "da_classifier",
    "augment": "augment",
    "random_deletion": "augment",
    "random_insertion": "augment",
    "random_swap": "augment",
    "synonym_replacement": "augment",
    "DEFAULT_STOP_WORDS": "augment",
    "CombinedSynonyms": "synonyms",
    "SynonymChoice": "synonyms",
    "SynonymSource": "synonyms",
    "TaskLexiconSynonyms": "synonyms",
    "WordNetSynonyms": "synonyms",
    "WordNetUnavailableError": "synonyms",
    "make_synonym_source": "synonyms",
    # -- action extractor: add its names here --
    # -- pointing recognition: add its names here --
    # -- speech to text: add its names here --
}

# Every name of _EXPORTS (kept sorted, as ruff wants).
__all__ = [
    "DEFAULT_STOP_WORDS",
    "NO_SPEECH_DA",
    "CombinedSynonyms",
    "DaClassifier",
    "DaClassifierConfig",
    "DaClassifierLoadError",
    "SynonymChoice",
    "SynonymSource",
    "TaskLexiconSynonyms",
    "WordNetSynonyms",
    "WordNetUnavailableError",
    "augment",
    "make_synonym_source",
    "random_deletion",
    "random_insertion",
    "random_swap",
    "synonym_replacement",
]

if TYPE_CHECKING:
    from findrl.perception.augment import (
        DEFAULT_STOP_WORDS,
        augment,
        random_deletion,
        random_insertion,
        random_swap,
        synonym_replacement,
    )
    from findrl.perception.da_classifier import (
        NO_SPEECH_DA,
        DaClassifier,
        DaClassifierConfig,
        DaClassifierLoadError,
    )
    from findrl.perception.synonyms import (
        CombinedSynonyms,
        SynonymChoice,
        SynonymSource,
        TaskLexiconSynonyms,
        WordNetSynonyms,
        WordNetUnavailableError,
        make_synonym_source,
    )


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'findrl.perception' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"findrl.perception.{module}"), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
