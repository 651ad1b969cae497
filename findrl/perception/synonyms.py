"""Offline synonym sources for data augmentation (EDA's synonym replacement and insertion).

Two sources, and their union:

* :class:`WordNetSynonyms` reads the WordNet 3.0 database files (Debian's ``wordnet-base``
  installs them in ``/usr/share/wordnet``) with nltk's ``WordNetCorpusReader``: no download.
* :class:`TaskLexiconSynonyms` takes the synonym lists of a task config, so the room's words
  get the room's synonyms (mug/cup, cupboard/cabinet) that WordNet does not give
  (WordNet's "cup" is "cupful", "loving cup", "transfuse").

Every source answers lower-case words, turns WordNet's multi-word lemmas (``loving_cup``)
into spaces and never returns the word itself.

Example::

    >>> from findrl.task import load_task
    >>> lex = TaskLexiconSynonyms.from_task(load_task("find_study"))
    >>> lex.synonyms("Mug")
    ('cup', 'cups', 'mugs', 'glass')
"""

from __future__ import annotations

import enum
import io
import logging
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

if TYPE_CHECKING:
    from findrl.task import FindTask

log = logging.getLogger(__name__)

__all__ = [
    "DEFAULT_WORDNET_ROOT",
    "CombinedSynonyms",
    "SynonymChoice",
    "SynonymSource",
    "TaskLexiconSynonyms",
    "WordNetSynonyms",
    "WordNetUnavailableError",
    "make_synonym_source",
]

DEFAULT_WORDNET_ROOT = "/usr/share/wordnet"

#: The database files a WordNet 3.0 root must hold (the ``lexnames`` file is optional: see
#: :data:`_LEXNAMES_30`).
_WORDNET_FILES = (
    "index.noun",
    "index.verb",
    "index.adj",
    "index.adv",
    "data.noun",
    "data.verb",
    "data.adj",
    "data.adv",
    "noun.exc",
    "verb.exc",
    "adj.exc",
    "adv.exc",
)

#: WordNet 3.0's lexicographer file names in file-number order (lexnames(5WN)). nltk's reader
#: needs the ``lexnames`` file, which Debian's wordnet-base does not ship; the list is fixed
#: by the 3.0 database, so it is given here when the file is absent.
_LEXNAMES_30_TEXT = (
    "adj.all adj.pert adv.all noun.Tops noun.act noun.animal noun.artifact noun.attribute "
    "noun.body noun.cognition noun.communication noun.event noun.feeling noun.food noun.group "
    "noun.location noun.motive noun.object noun.person noun.phenomenon noun.plant "
    "noun.possession noun.process noun.quantity noun.relation noun.shape noun.state "
    "noun.substance noun.time verb.body verb.change verb.cognition verb.communication "
    "verb.competition verb.consumption verb.contact verb.creation verb.emotion verb.motion "
    "verb.perception verb.possession verb.social verb.stative verb.weather adj.ppl"
)
_LEXNAMES_30 = tuple(_LEXNAMES_30_TEXT.split())
_LEX_CATEGORY = {"noun": 1, "verb": 2, "adj": 3, "adv": 4}


class SynonymChoice(enum.StrEnum):
    """Which synonym source augmentation uses."""

    wordnet = "wordnet"
    task = "task"
    both = "both"
    none = "none"


@runtime_checkable
class SynonymSource(Protocol):
    """Anything that gives the synonyms of one word (lower case, never the word itself)."""

    def synonyms(self, word: str) -> tuple[str, ...]: ...


class WordNetUnavailableError(FileNotFoundError):
    """The WordNet database is not where it was looked for."""


def _normalise(word: str) -> str:
    return " ".join(word.replace("_", " ").lower().split())


def _dedupe(word: str, candidates: Iterable[str]) -> tuple[str, ...]:
    key = _normalise(word)
    out = dict.fromkeys(c for c in (_normalise(x) for x in candidates) if c and c != key)
    return tuple(out)


class WordNetSynonyms:
    """Synonyms from the lemmas of every WordNet synset of a word (all parts of speech).

    Args:
        root: the folder holding WordNet 3.0's ``index.*``, ``data.*`` and ``*.exc`` files.

    Raises:
        WordNetUnavailableError: a database file is missing; the message names the folder,
            the missing files and how to install them.

    Example::

        >>> wn = WordNetSynonyms()  # doctest: +SKIP
        >>> wn.synonyms("cupboard")  # doctest: +SKIP
        ('closet',)
    """

    def __init__(self, root: str | Path = DEFAULT_WORDNET_ROOT) -> None:
        self.root = Path(root)
        missing = [f for f in _WORDNET_FILES if not (self.root / f).is_file()]
        if missing:
            raise WordNetUnavailableError(
                f"wordnet_root = {str(self.root)!r}: no WordNet 3.0 database there (missing "
                f"{', '.join(missing)}). Install it with `apt-get install wordnet-base` "
                "(files in /usr/share/wordnet), or point wordnet_root at a folder holding the "
                "database, e.g. $NLTK_DATA/corpora/wordnet from nltk.download('wordnet')"
            )
        self._reader = _open_reader(self.root)
        self._cache: dict[str, tuple[str, ...]] = {}
        log.debug("WordNet %s read from %s", self._reader.get_version(), self.root)

    def synonyms(self, word: str) -> tuple[str, ...]:
        key = _normalise(word)
        if key not in self._cache:
            lemmas = (
                lemma.name()
                for synset in self._reader.synsets(key.replace(" ", "_"))
                for lemma in synset.lemmas()
            )
            self._cache[key] = _dedupe(key, lemmas) if key else ()
        return self._cache[key]


def _open_reader(root: Path):  # -> nltk WordNetCorpusReader
    import nltk
    from nltk.corpus.reader.wordnet import WordNetCorpusReader

    # nltk 3.10 only opens corpus files below the folders in nltk.data.path.
    if str(root) not in nltk.data.path:
        nltk.data.path.append(str(root))
    has_lexnames = (root / "lexnames").is_file()

    class _Reader(WordNetCorpusReader):
        def open(self, file: str):  # type: ignore[override]
            if file == "lexnames" and not has_lexnames:
                rows = (
                    f"{i:02d}\t{name}\t{_LEX_CATEGORY[name.split('.')[0]]}\n"
                    for i, name in enumerate(_LEXNAMES_30)
                )
                return io.StringIO("".join(rows))
            return super().open(file)

        def map_wn(self, version: str = "wordnet") -> None:
            # The map from another WordNet version serves multilingual (OMW) look-ups only,
            # and building it would look for nltk's own downloaded copy.
            return None

    with warnings.catch_warnings():
        # "The multilingual functions are not available": we use none of them.
        warnings.simplefilter("ignore", UserWarning)
        return _Reader(str(root), None)


class TaskLexiconSynonyms:
    """Synonyms from a task config: each object kind and location with its synonym list.

    Every word of a group (the canonical name and its synonyms) has the others as synonyms.
    """

    def __init__(self, groups: Iterable[Iterable[str]]) -> None:
        table: dict[str, dict[str, None]] = {}
        for group in groups:
            words = [_normalise(w) for w in group]
            for w in words:
                table.setdefault(w, {}).update(dict.fromkeys(words))
        self._table = {w: _dedupe(w, others) for w, others in table.items()}

    @classmethod
    def from_task(cls, task: FindTask) -> TaskLexiconSynonyms:
        groups = [k.synonyms for k in task.object_kinds] + [loc.synonyms for loc in task.locations]
        return cls(groups)

    @property
    def words(self) -> tuple[str, ...]:
        return tuple(self._table)

    def synonyms(self, word: str) -> tuple[str, ...]:
        return self._table.get(_normalise(word), ())


class CombinedSynonyms:
    """The union of several sources, in source order (the first source's synonyms first)."""

    def __init__(self, *sources: SynonymSource) -> None:
        self.sources = sources

    def synonyms(self, word: str) -> tuple[str, ...]:
        return _dedupe(word, (s for src in self.sources for s in src.synonyms(word)))


class _NoSynonyms:
    def synonyms(self, word: str) -> tuple[str, ...]:
        return ()


def make_synonym_source(
    choice: SynonymChoice | str,
    task: FindTask | None = None,
    wordnet_root: str | Path = DEFAULT_WORDNET_ROOT,
) -> SynonymSource:
    """The source a config names: ``wordnet``, ``task``, ``both`` (task first) or ``none``.

    Raises:
        ValueError: an unknown choice, or ``task``/``both`` without a task.
        WordNetUnavailableError: ``wordnet``/``both`` without the database.
    """
    try:
        choice = SynonymChoice(choice)
    except ValueError:
        allowed = ", ".join(c.value for c in SynonymChoice)
        raise ValueError(f"synonyms = {choice!r}: allowed: {allowed}") from None
    sources: list[SynonymSource] = []
    if choice in (SynonymChoice.task, SynonymChoice.both):
        if task is None:
            raise ValueError(f"synonyms = {choice.value!r} needs the task config (task=None)")
        sources.append(TaskLexiconSynonyms.from_task(task))
    if choice in (SynonymChoice.wordnet, SynonymChoice.both):
        sources.append(WordNetSynonyms(wordnet_root))
    if not sources:
        return _NoSynonyms()
    return sources[0] if len(sources) == 1 else CombinedSynonyms(*sources)
