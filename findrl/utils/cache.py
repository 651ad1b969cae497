"""findrl's one on-disk cache: where it lives, how an entry is named, how it is filled.

Everything findrl keeps between runs to save time (trained default simulators, DA
classifiers, phonetic lexicons, rendered audio) goes through this module:

- :func:`cache_dir`: the folder (``FINDRL_CACHE``, else ``~/.cache/findrl``);
- :func:`cache_key`: a hash of a JSON-able *payload* (the configs an artefact is made from),
  a per-kind *format version* (raise it when the saved format or what a config builds
  changes), findrl's package version and the *digests* of whatever else the artefact depends
  on (:func:`source_digest` of the modules that build it; for anything trained on the
  synthetic corpus, :func:`findrl.corpus.grammar.grammar_digest`). A change to any of them
  names another entry, so a stale one is never read back;
- :func:`cache_path`: ``cache_dir() / kind / f"{name}-{key}{suffix}"``;
- :func:`load_or_build`: load the entry, or build it and save it atomically.

A cached entry that cannot be read back (truncated, corrupt, an older layout) is rebuilt:
:func:`load_or_build` logs a warning naming the file and the error, deletes it and builds
it again (the artefacts are seeded, so a rebuild gives the same thing; the cache only saves
time).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import pickle
import shutil
import sys
import uuid
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

log = logging.getLogger(__name__)

__all__ = [
    "CORRUPT_ERRORS",
    "cache_dir",
    "cache_key",
    "cache_path",
    "code_version",
    "load_or_build",
    "source_digest",
]

T = TypeVar("T")

#: What a loader raises on an entry it cannot read (then :func:`load_or_build` rebuilds it).
CORRUPT_ERRORS: tuple[type[BaseException], ...] = (
    ValueError,
    OSError,
    EOFError,
    KeyError,
    RuntimeError,
    pickle.UnpicklingError,
)


def cache_dir() -> Path:
    """The cache folder: ``FINDRL_CACHE``, else ``~/.cache/findrl`` (an empty value is unset)."""
    env = os.environ.get("FINDRL_CACHE", "")
    return Path(env) if env else Path.home() / ".cache" / "findrl"


def code_version() -> str:
    """findrl's package version (part of every key)."""
    from findrl import __version__

    return __version__


def source_digest(modules: Iterable[str]) -> str:
    """A hash (16 hex digits) of the source files of ``modules`` (dotted names, imported).

    Raises:
        ValueError: a module has no source file (a namespace package, a builtin).
    """
    import importlib

    h = hashlib.sha256()
    for name in sorted(set(modules)):
        mod = sys.modules.get(name) or importlib.import_module(name)
        file = getattr(mod, "__file__", None)
        if not file or not file.endswith(".py"):
            raise ValueError(f"source_digest: module {name!r} has no .py source ({file!r})")
        data = Path(file).read_bytes()
        h.update(name.encode() + b"\0" + str(len(data)).encode() + b"\0" + data)
    return h.hexdigest()[:16]


def file_digest(paths: Iterable[str | Path]) -> str:
    """A hash (16 hex digits) of the bytes of ``paths`` (data files an artefact is built from,
    e.g. a phrase file), in the order given."""
    h = hashlib.sha256()
    for p in paths:
        data = Path(p).read_bytes()
        h.update(str(len(data)).encode() + b"\0" + data)
    return h.hexdigest()[:16]


def cache_key(
    kind: str,
    payload: Any,
    *,
    version: int,
    depends_on: Mapping[str, str] | None = None,
    length: int = 16,
) -> str:
    """A hash (``length`` hex digits) of ``payload`` (JSON-able; dataclasses, enums and paths
    through ``str``), the entry ``kind``, its format ``version``, :func:`code_version` and
    ``depends_on`` (name -> digest: the code and data the artefact is made from)."""
    text = json.dumps(
        {
            "kind": kind,
            "version": version,
            "findrl": code_version(),
            "depends_on": dict(depends_on or {}),
            "payload": payload,
        },
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def cache_path(
    kind: str,
    payload: Any,
    *,
    version: int,
    depends_on: Mapping[str, str] | None = None,
    name: str = "",
    suffix: str = "",
    root: Path | None = None,
) -> Path:
    """``root / f"{name}-{key}{suffix}"`` (``root`` defaults to ``cache_dir() / kind``; no
    ``name-`` prefix without ``name``), ``key`` being :func:`cache_key` of the rest."""
    key = cache_key(kind, payload, version=version, depends_on=depends_on)
    folder = root if root is not None else cache_dir() / kind
    return folder / (f"{name}-{key}{suffix}" if name else f"{key}{suffix}")


def load_or_build(
    path: Path,
    *,
    load: Callable[[Path], T],
    build: Callable[[], T],
    save: Callable[[T, Path], object],
    corrupt: tuple[type[BaseException], ...] = CORRUPT_ERRORS,
) -> T:
    """``load(path)`` where ``path`` exists; else ``build()``, saved by ``save(obj, tmp)`` to a
    temporary path beside ``path`` (same suffix) that is then renamed to ``path`` (a file or a
    folder): a crash mid-write never leaves a half-written entry under the real name.

    An entry ``load`` fails on with one of ``corrupt`` is logged (naming the file and the
    error), deleted and rebuilt. Another process that wins the race to the same entry is
    fine: the rename then finds ``path`` in place and keeps it.
    """
    path = Path(path)
    if path.exists():
        try:
            return load(path)
        except corrupt as e:
            log.warning(
                "cache entry %s is unreadable (%s: %s): rebuilding it", path, type(e).__name__, e
            )
            _remove(path)
    obj = build()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{uuid.uuid4().hex[:8]}.tmp{path.suffix}")
    try:
        save(obj, tmp)
        try:
            os.replace(tmp, path)
        except OSError:
            if not path.exists():  # a race lost to another writer leaves its entry
                raise
    finally:
        if tmp.exists():
            _remove(tmp)
    return obj


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)
