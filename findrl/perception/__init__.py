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
from typing import Any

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
    # -- action extractor and its phonetic dictionary --
    "ActionExtractor": "action_extractor",
    "Correction": "action_extractor",
    "Extraction": "action_extractor",
    "LocationMention": "action_extractor",
    "ObjectMention": "action_extractor",
    "Source": "action_extractor",
    "PHONETIC_STOP_WORDS": "phonetic",
    "PhoneticConfig": "phonetic",
    "PhoneticLexicon": "phonetic",
    "TaskTerm": "phonetic",
    "corpus_vocabulary": "phonetic",
    "phoneme_distance": "phonetic",
    "pronunciations": "phonetic",
    "task_terms": "phonetic",
    "tokenize": "phonetic",
    # -- pointing recognition --
    "KEYPOINTS": "pointing",
    "CameraCalibration": "pointing",
    "PointingConfig": "pointing",
    "PointingRecognizer": "pointing",
    "Ray": "pointing",
    "synthetic_pointing": "pointing",
    # -- speech to text --
    "AudioError": "speech",
    "ChannelKind": "speech",
    "MicrophoneChannel": "speech",
    "SpeechConfig": "speech",
    "SpeechRecognizer": "speech",
    "TextChannel": "speech",
    "Transcript": "speech",
    "WavChannel": "speech",
    "WordErrors": "speech",
    "open_channel": "speech",
    "read_wav": "speech",
    "word_errors": "speech",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'findrl.perception' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"findrl.perception.{module}"), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
