"""The corpus grammar's data files: its templates and lexicon, read and validated.

The templates the synthetic corpus is worded with (:mod:`findrl.corpus.grammar`) are data, in
``findrl/data/grammar/`` (see its ``README.md``): ``eld.yaml`` and ``hel.yaml`` (each speaker's
templates, by action and dialogue act), ``frames.yaml`` (request frames, fillers, openers, false
starts) and ``lexicon.yaml`` (prepositions of location kinds, verbs that double a consonant).
``FINDRL_GRAMMAR`` names another folder of the same four files (a copy to edit); an empty one
counts as unset. :func:`grammar_digest` is a hash of the four files: caches of what is trained
on the corpus put it in their key, so they go stale when the grammar changes.

Every file is checked as it is read: a malformed file, a duplicate key, an unknown action,
dialogue act, option or placeholder is a :class:`GrammarDataError` naming the file, the line,
the key path and the value, and what is allowed.

Example::

    >>> data = load_grammar()
    >>> data.combos["ELD", "give_ot", "instruct"].templates[0].text
    'I need my {ot}.'
    >>> len(grammar_digest())
    16
"""

from __future__ import annotations

import functools
import hashlib
import os
import string
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any

import yaml

from findrl.task.spec import EldAction, HelAction, LocationKind

__all__ = [
    "DIALOGUE_ACTS",
    "FIELD_SLOT",
    "GRAMMAR_FILES",
    "Combo",
    "DataFile",
    "GrammarData",
    "GrammarDataError",
    "Template",
    "find_grammar_dir",
    "grammar_digest",
    "load_grammar",
]

#: The files of a grammar folder, each read by its own part of :func:`load_grammar`.
GRAMMAR_FILES: tuple[str, ...] = ("eld.yaml", "hel.yaml", "frames.yaml", "lexicon.yaml")

#: The dialogue act tags a template may be filed under (the paper's tag set; a task's
#: ``dialogue_acts`` are among them). ``none`` is always silent and has no templates.
DIALOGUE_ACTS: tuple[str, ...] = (
    "instruct",
    "acknowledge",
    "query_w",
    "check",
    "query_yn",
    "reply_y",
    "reply_n",
    "reply_w",
    "explain",
    "clarify",
    "state_y",
    "state_n",
    "align",
)

#: Template placeholders and the slot each one speaks of ("ot" is the subject object or kind).
FIELD_SLOT: Mapping[str, str] = {
    "ot": "ot",
    "a_ot": "ot",
    "kind": "ot",
    "a_kind": "ot",
    "kinds": "ot",
    "colour": "ot",
    "a_colour": "ot",
    "l": "l",
    "the_l": "l",
    "in_l": "l",
    "prep": "l",
}
#: The placeholders of a request frame: the imperative verb phrase and its gerund.
FRAME_FIELDS: tuple[str, ...] = ("vp", "ving")
_SLOTS = ("ot", "l", "o")
_SPEAKER_ACTIONS: Mapping[str, tuple[str, ...]] = {
    "ELD": tuple(a.name for a in EldAction),
    "HEL": tuple(a.name for a in HelAction),
}


class GrammarDataError(ValueError):
    """A grammar data file is invalid; the message names file, line, key path and value."""

    def __init__(self, file: str, line: int, key: str, value: Any, problem: str) -> None:
        self.file, self.line, self.key, self.value, self.problem = file, line, key, value, problem
        where = f"{file}:{line}" if line else file
        what = f" {key} = {value!r}:" if key else ""
        super().__init__(f"{where}:{what} {problem}")


# ------------------------------------------------------------------------------------------
# Reading YAML with line numbers
# ------------------------------------------------------------------------------------------
_STR = "tag:yaml.org,2002:str"
_YAML_TYPES = {
    "tag:yaml.org,2002:bool": "a boolean",
    "tag:yaml.org,2002:int": "a number",
    "tag:yaml.org,2002:float": "a number",
    "tag:yaml.org,2002:null": "empty (null)",
    "tag:yaml.org,2002:timestamp": "a date",
}


def _shown(node: yaml.Node) -> Any:
    if isinstance(node, yaml.ScalarNode):
        return node.value
    return "a list" if isinstance(node, yaml.SequenceNode) else "a mapping"


class DataFile:
    """One YAML data file as a node tree: typed accessors that fail with file, line and key.

    Duplicate keys (which YAML readers silently merge) are an error; so is a value whose YAML
    type is not the one asked for (``yes`` read as a boolean, ``!get ...`` read as a tag).
    """

    def __init__(self, name: str, text: str) -> None:
        self.name = name
        try:
            self.root = yaml.compose(text, Loader=yaml.SafeLoader)
        except yaml.MarkedYAMLError as e:
            mark = e.problem_mark or e.context_mark
            line = mark.line + 1 if mark is not None else 0
            raise GrammarDataError(
                name, line, "", None, f"not valid YAML: {e.problem or e.context}"
            ) from None
        except yaml.YAMLError as e:
            raise GrammarDataError(name, 0, "", None, f"not valid YAML: {e}") from None

    def fail(self, node: yaml.Node | None, key: str, problem: str, value: Any = None) -> None:
        line = node.start_mark.line + 1 if node is not None else 0
        shown = _shown(node) if value is None and node is not None else value
        raise GrammarDataError(self.name, line, key, shown, problem)

    def mapping(
        self,
        node: yaml.Node | None,
        key: str,
        *,
        allowed: tuple[str, ...] | None = None,
        what: str = "key",
    ) -> list[tuple[str, yaml.Node, yaml.Node]]:
        """The (key, key node, value node) items of a mapping, in file order."""
        if not isinstance(node, yaml.MappingNode):
            self.fail(node, key or "(top level)", "expected a mapping (key: value lines)")
        assert isinstance(node, yaml.MappingNode)
        seen: dict[str, int] = {}
        out = []
        for k_node, v_node in node.value:
            path = f"{key}.{k_node.value}" if key else str(k_node.value)
            if not isinstance(k_node, yaml.ScalarNode) or k_node.tag != _STR:
                self.fail(k_node, path, "a key must be a plain word")
            name = k_node.value
            if name in seen:
                self.fail(k_node, path, f"duplicate key (first at line {seen[name]})", name)
            seen[name] = k_node.start_mark.line + 1
            if allowed is not None and name not in allowed:
                self.fail(k_node, path, f"unknown {what}; allowed: {', '.join(allowed)}", name)
            out.append((name, k_node, v_node))
        return out

    def sequence(self, node: yaml.Node, key: str, *, nonempty: bool = True) -> list[yaml.Node]:
        if not isinstance(node, yaml.SequenceNode):
            self.fail(node, key, "expected a list (lines starting with '- ')")
        assert isinstance(node, yaml.SequenceNode)
        if nonempty and not node.value:
            self.fail(node, key, "expected at least one entry")
        return list(node.value)

    def string(self, node: yaml.Node, key: str) -> str:
        if not isinstance(node, yaml.ScalarNode):
            self.fail(node, key, "expected a text, not a list or mapping")
        if node.tag == _STR:
            return str(node.value)
        if node.tag in _YAML_TYPES:
            self.fail(node, key, f"YAML reads this as {_YAML_TYPES[node.tag]}: put it in quotes")
        self.fail(
            node,
            key,
            f"YAML reads the leading {node.tag!r} as a tag: put the whole text in quotes "
            f'("{node.tag} {node.value}")',
            f"{node.tag} {node.value}",
        )
        raise AssertionError  # unreachable: fail raises

    def boolean(self, node: yaml.Node, key: str) -> bool:
        if not isinstance(node, yaml.ScalarNode) or node.tag != "tag:yaml.org,2002:bool":
            self.fail(node, key, "expected true or false")
        return bool(yaml.safe_load(node.value))

    def probability(self, node: yaml.Node, key: str) -> float:
        ok = isinstance(node, yaml.ScalarNode) and node.tag in (
            "tag:yaml.org,2002:int",
            "tag:yaml.org,2002:float",
        )
        value = float(yaml.safe_load(node.value)) if ok else None
        if value is None or not 0.0 <= value <= 1.0:
            self.fail(node, key, "expected a probability in [0, 1]")
        assert value is not None
        return value

    def choice(self, node: yaml.Node, key: str, allowed: tuple[str, ...], what: str) -> str:
        value = self.string(node, key)
        if value not in allowed:
            self.fail(node, key, f"unknown {what}; allowed: {', '.join(allowed)}")
        return value

    def strings(self, node: yaml.Node, key: str, *, nonempty: bool = True) -> list[str]:
        return [
            self.string(n, f"{key}[{i}]")
            for i, n in enumerate(self.sequence(node, key, nonempty=nonempty))
        ]

    def fields(
        self, node: yaml.Node, key: str, text: str, allowed: tuple[str, ...]
    ) -> tuple[str, ...]:
        """The placeholders of a template (``{ot}``), each one of ``allowed``."""
        try:
            parts = list(string.Formatter().parse(text))
        except ValueError as e:
            self.fail(node, key, f"malformed placeholder ({e}); write {{name}}, e.g. {{ot}}", text)
        out = []
        for _, field, spec, conv in parts:
            if field is None:
                continue
            if field not in allowed or spec or conv:
                shown = "{" + field + (f"!{conv}" if conv else "") + (f":{spec}" if spec else "")
                self.fail(
                    node,
                    key,
                    f"unknown placeholder {shown + '}'}; allowed: "
                    + ", ".join("{" + a + "}" for a in allowed),
                    text,
                )
            out.append(field)
        return tuple(out)

    def prefix(self, node: yaml.Node, key: str, *, empty_ok: bool = False) -> str:
        """A phrase put in front of an utterance, written without its trailing space."""
        text = self.string(node, key)
        if not text and not empty_ok:
            self.fail(node, key, "expected a phrase, not an empty text")
        if text != text.strip():
            self.fail(node, key, "no space at the start or end: the grammar puts one after it")
        return text + " " if text else ""


# ------------------------------------------------------------------------------------------
# The grammar's data
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Template:
    """One template; ``imperative`` ones are verb phrases that get a request frame."""

    text: str
    imperative: bool
    #: A plain statement that takes ", please" in a request ("I need my red cup, please.").
    pleasable: bool
    fields: tuple[str, ...]

    @property
    def slots(self) -> frozenset[str]:
        return frozenset(FIELD_SLOT[f] for f in self.fields)


@dataclass(frozen=True)
class Combo:
    """The templates of one (speaker, action, DA) and how they are used."""

    templates: tuple[Template, ...]
    #: Used instead of ``templates`` (with ``deixis_prob``) while the speaker points.
    deictic: tuple[Template, ...] = ()
    #: Required slots; "ot|o" means either one (the first given becomes the subject).
    requires: tuple[str, ...] = ()
    #: Which given slot is the subject the ot-fields speak of, in order of preference.
    subject: tuple[str, ...] = ("ot",)
    #: The subject counts only as a kind: HEL asking "which cup?" knows the kind, not the
    #: object (a full object name is then ignored: there is nothing left to ask).
    kind_only: bool = False
    #: Prefixes for imperatives ("yes, " + "give it to me").
    leads: tuple[str, ...] = ()
    #: A request: politeness ("please", "could you ...?") may be drawn.
    polite: bool = False
    #: Probability of a template that speaks of a given optional slot, when there are some.
    optional_weight: float = 0.7


@dataclass(frozen=True)
class GrammarData:
    """Everything the grammar's files say, checked."""

    #: (speaker, action, DA) -> its templates and options.
    combos: Mapping[tuple[str, str, str], Combo]
    #: Request frames around an imperative ``{vp}`` ("{ving}": its gerund form).
    plain_frames: tuple[str, ...]
    polite_frames: tuple[str, ...]
    #: Phrases put in front of an utterance, each with its trailing space.
    fillers: tuple[str, ...]
    openers: Mapping[str, tuple[str, ...]]
    hel_polite_prefixes: tuple[str, ...]
    #: (prefix with its trailing space, what the speaker says first and breaks off).
    false_starts: tuple[tuple[str, str], ...]
    #: Location kinds whose things are *in* them (the others are surfaces: *on*).
    in_location_kinds: frozenset[LocationKind]
    #: Verbs that double their last consonant before -ing ("get" -> "getting").
    doubling_verbs: frozenset[str]
    #: :func:`grammar_digest` of the files this was read from.
    digest: str


_COMBO_KEYS = (
    "templates",
    "deictic",
    "requires",
    "subject",
    "kind_only",
    "leads",
    "polite",
    "optional_weight",
)


def _template(f: DataFile, node: yaml.Node, key: str) -> Template:
    # A leading "!" marks an imperative verb phrase ("!get me the {ot}"), a leading "+" a
    # statement that may take "please"; questions always may.
    raw = f.string(node, key)
    if not raw.strip() or raw.strip() in ("!", "+"):
        f.fail(node, key, "expected a template, not an empty text", raw)
    if raw != raw.strip():
        f.fail(node, key, "no space at the start or end of a template", raw)
    imperative, pleasable = raw.startswith("!"), raw.startswith("+") or raw.endswith("?")
    text = raw[1:] if raw[:1] in ("!", "+") else raw
    if imperative and text[-1:] in (".", "?", "!", ","):
        f.fail(node, key, "an imperative ('!...') ends without punctuation: its frame adds it", raw)
    return Template(text, imperative, pleasable, f.fields(node, key, text, tuple(FIELD_SLOT)))


def _slot_spec(f: DataFile, node: yaml.Node, key: str, alternatives: bool) -> str:
    # requires: any slot, or alternatives "ot|o"; subject: a slot the ot-placeholders can speak
    # of (the object type said, or the object shown)
    value = f.string(node, key)
    parts = value.split("|") if alternatives else [value]
    allowed = _SLOTS if alternatives else ("ot", "o")
    if not all(p in allowed for p in parts) or len(set(parts)) != len(parts):
        extra = " (or alternatives like 'ot|o')" if alternatives else ""
        f.fail(node, key, f"unknown slot; allowed: {', '.join(allowed)}{extra}")
    return value


def _combo(f: DataFile, node: yaml.Node, key: str) -> Combo:
    items = {
        name: (k, v) for name, k, v in f.mapping(node, key, allowed=_COMBO_KEYS, what="option")
    }
    if "templates" not in items:
        f.fail(node, key, "expected a 'templates:' list", "(no templates)")
    opts: dict[str, Any] = {}
    for name, (_, v) in items.items():
        path = f"{key}.{name}"
        if name in ("templates", "deictic"):
            nodes = f.sequence(v, path)
            opts[name] = tuple(_template(f, n, f"{path}[{i}]") for i, n in enumerate(nodes))
        elif name in ("requires", "subject"):
            nodes = f.sequence(v, path)
            opts[name] = tuple(
                _slot_spec(f, n, f"{path}[{i}]", name == "requires") for i, n in enumerate(nodes)
            )
        elif name in ("kind_only", "polite"):
            opts[name] = f.boolean(v, path)
        elif name == "leads":
            nodes = f.sequence(v, path)
            opts[name] = tuple(
                f.prefix(n, f"{path}[{i}]", empty_ok=True) for i, n in enumerate(nodes)
            )
        else:
            opts[name] = f.probability(v, path)
    return Combo(**opts)


def _speaker_file(f: DataFile, speaker: str) -> dict[tuple[str, str, str], Combo]:
    out: dict[tuple[str, str, str], Combo] = {}
    actions = _SPEAKER_ACTIONS[speaker]
    for action, _, das in f.mapping(f.root, "", allowed=actions, what=f"{speaker} action"):
        for da, da_node, combo in f.mapping(
            das, action, allowed=(*DIALOGUE_ACTS, "none"), what="dialogue act"
        ):
            if da == "none":
                f.fail(
                    da_node, f"{action}.{da}", "the DA 'none' is always silent: no templates", da
                )
            out[speaker, action, da] = _combo(f, combo, f"{action}.{da}")
    return out


def _frames(f: DataFile) -> dict[str, Any]:
    top = {
        name: v
        for name, _, v in f.mapping(
            f.root,
            "",
            allowed=("request_frames", "fillers", "openers", "hel_polite_prefixes", "false_starts"),
        )
    }
    for need in ("request_frames", "fillers", "openers", "hel_polite_prefixes", "false_starts"):
        if need not in top:
            f.fail(f.root, need, "missing", "(not given)")
    out: dict[str, Any] = {}
    kinds = {
        n: v
        for n, _, v in f.mapping(
            top["request_frames"], "request_frames", allowed=("plain", "polite")
        )
    }
    for kind in ("plain", "polite"):
        path = f"request_frames.{kind}"
        if kind not in kinds:
            f.fail(top["request_frames"], path, "missing", "(not given)")
        frames = []
        for i, n in enumerate(f.sequence(kinds[kind], path)):
            text = f.string(n, f"{path}[{i}]")
            if not f.fields(n, f"{path}[{i}]", text, FRAME_FIELDS):
                f.fail(n, f"{path}[{i}]", "a frame must place the request: {vp} or {ving}", text)
            frames.append(text)
        out[f"{kind}_frames"] = tuple(frames)

    def prefixes(node: yaml.Node, path: str) -> tuple[str, ...]:
        return tuple(f.prefix(n, f"{path}[{i}]") for i, n in enumerate(f.sequence(node, path)))

    out["fillers"] = prefixes(top["fillers"], "fillers")
    out["hel_polite_prefixes"] = prefixes(top["hel_polite_prefixes"], "hel_polite_prefixes")
    openers = {
        n: v
        for n, _, v in f.mapping(top["openers"], "openers", allowed=("ELD", "HEL"), what="speaker")
    }
    for spk in ("ELD", "HEL"):
        if spk not in openers:
            f.fail(top["openers"], f"openers.{spk}", "missing", "(not given)")
    out["openers"] = {spk: prefixes(openers[spk], f"openers.{spk}") for spk in ("ELD", "HEL")}
    swaps = []
    for name, k_node, v in f.mapping(top["false_starts"], "false_starts"):
        path = f"false_starts.{name}"
        if name != name.strip() or not name:
            f.fail(k_node, path, "no space at the start or end of the prefix")
        swaps.append((name + " ", f.string(v, path)))
    out["false_starts"] = tuple(swaps)
    return out


def _lexicon(f: DataFile) -> dict[str, Any]:
    keys = ("in_location_kinds", "doubling_verbs")
    top = {name: v for name, _, v in f.mapping(f.root, "", allowed=keys)}
    for need in keys:
        if need not in top:
            f.fail(f.root, need, "missing", "(not given)")
    kinds = tuple(k.value for k in LocationKind)
    nodes = f.sequence(top["in_location_kinds"], "in_location_kinds")
    return {
        "in_location_kinds": frozenset(
            LocationKind(f.choice(n, f"in_location_kinds[{i}]", kinds, "location kind"))
            for i, n in enumerate(nodes)
        ),
        "doubling_verbs": frozenset(f.strings(top["doubling_verbs"], "doubling_verbs")),
    }


# ------------------------------------------------------------------------------------------
# Finding, hashing and loading a grammar folder
# ------------------------------------------------------------------------------------------
def find_grammar_dir(environ: Mapping[str, str] | None = None) -> Traversable:
    """``FINDRL_GRAMMAR`` when set (not empty), else the package's ``findrl/data/grammar``."""
    env = (os.environ if environ is None else environ).get("FINDRL_GRAMMAR", "")
    if env:
        return Path(env)
    return _package_dir()


@functools.cache
def _package_dir() -> Traversable:
    return resources.files("findrl") / "data" / "grammar"


def _read_files(
    folder: Traversable | Path | str | None,
) -> tuple[str, tuple[tuple[str, bytes], ...]]:
    root: Traversable = (
        find_grammar_dir()
        if folder is None
        else (Path(folder) if isinstance(folder, str | os.PathLike) else folder)
    )
    if not root.is_dir():
        raise GrammarDataError(str(root), 0, "", None, "no such grammar folder (FINDRL_GRAMMAR?)")
    present = {p.name for p in root.iterdir() if p.name.endswith((".yaml", ".yml"))}
    missing = [n for n in GRAMMAR_FILES if n not in present]
    unknown = sorted(present - set(GRAMMAR_FILES))
    if missing or unknown:
        problem = f"missing {', '.join(missing)}" if missing else f"unknown file {unknown[0]}"
        raise GrammarDataError(
            str(root), 0, "", None, f"{problem}; a grammar folder holds {', '.join(GRAMMAR_FILES)}"
        )
    return str(root), tuple((n, (root / n).read_bytes()) for n in GRAMMAR_FILES)


def _digest(files: tuple[tuple[str, bytes], ...]) -> str:
    h = hashlib.sha256()
    for name, data in files:
        h.update(name.encode() + b"\0" + str(len(data)).encode() + b"\0" + data)
    return h.hexdigest()[:16]


def grammar_digest(folder: Traversable | Path | str | None = None) -> str:
    """A hash of the grammar's files (:data:`GRAMMAR_FILES` of ``folder``, default
    :func:`find_grammar_dir`): 16 hex digits that change whenever a template or a word does.

    What is trained on the synthetic corpus (the default simulator, the DA classifier) puts
    it in its cache key. The folder's ``README.md`` is not part of it.
    """
    return _digest(_read_files(folder)[1])


def load_grammar(folder: Traversable | Path | str | None = None) -> GrammarData:
    """The grammar in ``folder`` (default :func:`find_grammar_dir`), read and checked once
    per content.

    Raises:
        GrammarDataError: naming file, line, key path and value, for a malformed file, a
            duplicate key, an unknown action, DA, option or placeholder, or a missing file.
    """
    root = find_grammar_dir() if folder is None else folder
    # A folder on disk is read again only when a file's size or modification time changes
    # (UtteranceGrammar is built per trial in places; reading the files costs ~0.3 ms).
    stamp = _stamp(root)
    if stamp is not None and stamp in _LOADED:
        return _LOADED[stamp]
    source, files = _read_files(root)
    data = _parse(source, files)
    if stamp is not None:
        if len(_LOADED) >= 8:
            _LOADED.clear()
        _LOADED[stamp] = data
    return data


_LOADED: dict[tuple[Any, ...], GrammarData] = {}


def _stamp(root: Traversable | Path | str) -> tuple[Any, ...] | None:
    """(folder, its and each file's size, mtime and inode) for a folder on disk; None for
    anything else (a zipped package: read every time)."""
    if not isinstance(root, str | os.PathLike):
        return None
    try:
        stats = [os.stat(root), *(os.stat(os.path.join(root, n)) for n in GRAMMAR_FILES)]
    except OSError:
        return None  # _read_files says what is missing
    return (os.fspath(root), *((s.st_size, s.st_mtime_ns, s.st_ino) for s in stats))


@functools.lru_cache(maxsize=8)
def _parse(source: str, files: tuple[tuple[str, bytes], ...]) -> GrammarData:
    def read(name: str, part: Callable[[DataFile], Any]) -> Any:
        data = dict(files)[name]
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as e:
            raise GrammarDataError(
                f"{source}/{name}", 0, "", None, f"not UTF-8 text ({e})"
            ) from None
        return part(DataFile(f"{source}/{name}", text))

    combos = {
        **read("eld.yaml", lambda f: _speaker_file(f, "ELD")),
        **read("hel.yaml", lambda f: _speaker_file(f, "HEL")),
    }
    return GrammarData(
        combos=combos,
        **read("frames.yaml", _frames),
        **read("lexicon.yaml", _lexicon),
        digest=_digest(files),
    )
