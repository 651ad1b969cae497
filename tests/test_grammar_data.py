"""The corpus grammar's data files (findrl/data/grammar) and the personas' phrase lists: the
corpus they make is the one the Python tables made, and a bad file is a clear error."""

from __future__ import annotations

import fnmatch
import hashlib
import random
import re
import shutil
import tomllib
from pathlib import Path

import pytest

from findrl.corpus.generator import SyntheticCorpusConfig, iter_corpus
from findrl.corpus.grammar import (
    GrammarStyle,
    UtteranceContext,
    UtteranceGrammar,
    grammar_digest,
    load_grammar,
)
from findrl.corpus.grammar_data import (
    DIALOGUE_ACTS,
    GRAMMAR_FILES,
    GrammarDataError,
    find_grammar_dir,
)
from findrl.corpus.io import dumps_trial
from findrl.interaction.persona_words import PHRASES, PHRASES_FILE, PersonaWords, load_phrases
from findrl.task import load_task

ROOT = Path(__file__).resolve().parents[1]
GRAMMAR_DIR = ROOT / "findrl" / "data" / "grammar"

# Digests taken on main (472596f) before the templates moved out of grammar.py and
# persona_words.py, with the commands of the tests below. A change of the grammar's files or of
# the generator that changes the corpus on purpose updates them, and says why.
CORPUS_SHA256 = {
    "find_study": "16c4307510fb32f0353230a46da62cd319c507a5031d88baa58c31a03f59fa11",
    "kitchen": "a8de51be77754b5721d59f13ad758c8c3157edae4933f14c9978751425b2d419",
}
REALISE_SHA256 = {
    "find_study": "8c1ba919b36eb5c9425b54e438062f4db518e3ca5dee5a50edfc2c09b4b24bbc",
    "kitchen": "6679c05760efb576d04803e32aba9d43f22fcf36627b01b83ae77643d625c644",
}
PERSONA_SHA256 = {
    "find_study": "0879d973ceea05ca3b109a68d153dabf11f64ca67cf68bec191fc9e02143f928",
    "kitchen": "2c0542a22286b6fc565f9ea48fc7475b651b2b8269f5486f5a024144f8daa105",
}


# -- behaviour unchanged -------------------------------------------------------------------------
@pytest.mark.parametrize("task_name", ["find_study", "kitchen"])
def test_corpus_is_byte_identical_to_main(task_name):
    # 300 trials (and their 150 augmented replays) of seed 3, as JSONL lines
    h, n = hashlib.sha256(), 0
    for trial in iter_corpus(load_task(task_name), SyntheticCorpusConfig(n_trials=300, seed=3)):
        h.update((dumps_trial(trial) + "\n").encode())
        n += 1
    assert n == 450
    assert h.hexdigest() == CORPUS_SHA256[task_name]


@pytest.mark.parametrize("task_name", ["find_study", "kitchen"])
def test_every_combination_realises_as_on_main(task_name):
    # every (speaker, action, DA) of the task, three slot sets, three contexts, with a style
    # that draws fillers, false starts and politeness often: frames, prefixes and swaps too
    task = load_task(task_name)
    style = GrammarStyle(filler_prob=0.5, false_start_prob=0.5, politeness_prob=0.5)
    g, rng, h = UtteranceGrammar(task, style), random.Random(11), hashlib.sha256()
    obj, other, loc = task.objects[0], task.objects[-1], task.locations[-1]
    slot_sets = (
        {"ot": obj.name, "l": loc.name, "o": other.name},
        {"ot": obj.kind, "l": loc.name, "o": other.name},
        {"o": other.name, "l": loc.name},
    )
    contexts = (
        UtteranceContext(),
        UtteranceContext(kind_mentioned=True, pointing=True),
        UtteranceContext(first_move=True),
    )
    for speaker, actions in (("ELD", task.eld_actions), ("HEL", task.hel_actions)):
        for action in actions:
            for da in action.das:
                for slots in slot_sets:
                    for ctx in contexts:
                        for _ in range(8):
                            try:
                                text = g.realise(
                                    speaker, action.name, da, rng, context=ctx, **slots
                                )
                            except ValueError as e:
                                text = f"ERR {e}"
                            h.update((text + "\n").encode())
    assert h.hexdigest() == REALISE_SHA256[task_name]


@pytest.mark.parametrize("task_name", ["find_study", "kitchen"])
def test_persona_phrases_say_what_they_said_on_main(task_name):
    task = load_task(task_name)
    words, rng, h = PersonaWords(task), random.Random(5), hashlib.sha256()
    obj, other, loc = task.objects[0], task.objects[-1], task.locations[-1]
    slot_sets = (
        {"ot": obj.name, "l": loc.name, "wrong": other.name},
        {"ot": obj.kind, "l": loc.name},
        {"ot": obj.name},
    )
    for style, actions in PHRASES.items():
        for action, das in actions.items():
            for da in das:
                for slots in slot_sets:
                    for _ in range(5):
                        try:
                            text = words.say(style, action, da, rng, **slots)
                        except ValueError as e:
                            text = f"ERR {e}"
                        h.update((text + "\n").encode())
    assert h.hexdigest() == PERSONA_SHA256[task_name]


def test_the_task_dialogue_acts_are_the_grammars():
    for name in ("find_study", "kitchen"):
        task = load_task(name)
        assert set(task.dialogue_acts) - {"none"} <= set(DIALOGUE_ACTS)
        g = UtteranceGrammar(task)
        for speaker, actions in (("ELD", task.eld_actions), ("HEL", task.hel_actions)):
            missing = [
                (a.name, d) for a in actions for d in a.das if not g.covers(speaker, a.name, d)
            ]
            assert not missing, (name, speaker, missing)


def test_the_files_are_package_data():
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"
    ]["findrl"]
    files = [*sorted(GRAMMAR_DIR.iterdir()), Path(str(PHRASES_FILE))]
    for path in files:
        rel = path.relative_to(ROOT / "findrl").as_posix()
        assert any(fnmatch.fnmatch(rel, g) for g in globs), f"{rel} is not in package-data"
    assert {p.name for p in GRAMMAR_DIR.glob("*.yaml")} == set(GRAMMAR_FILES)
    assert Path(str(find_grammar_dir({}))) == GRAMMAR_DIR


# -- the digest and another folder ---------------------------------------------------------------
@pytest.fixture
def copy(tmp_path) -> Path:
    folder = tmp_path / "grammar"
    shutil.copytree(GRAMMAR_DIR, folder)
    return folder


def edit(path: Path, old: str, new: str) -> int:
    """Replace the first ``old`` by ``new``; the 1-based line where ``new`` starts."""
    text = path.read_text()
    assert old in text, (path, old)
    i = text.index(old)
    path.write_text(text[:i] + new + text[i + len(old) :])
    return text[:i].count("\n") + 1 + new[: len(new) - len(new.lstrip("\n"))].count("\n")


def test_digest_follows_the_templates_not_the_readme(copy):
    assert grammar_digest(copy) == grammar_digest() == load_grammar().digest
    assert re.fullmatch(r"[0-9a-f]{16}", grammar_digest())
    (copy / "README.md").write_text("notes\n")
    assert grammar_digest(copy) == grammar_digest()
    edit(copy / "eld.yaml", "- +I need my {ot}.", "- +I really need my {ot}.")
    assert grammar_digest(copy) != grammar_digest()
    assert load_grammar(copy).digest == grammar_digest(copy)


def test_findrl_grammar_points_the_grammar_at_another_folder(copy, monkeypatch):
    study = load_task("find_study")
    text = "bring me my {ot}, my dear."
    for tpl in ("- +I need my {ot}.", "- +I need the {ot}.", "- +I want my {ot}."):
        edit(copy / "eld.yaml", tpl, f"- {text}")
    before = grammar_digest()
    monkeypatch.setenv("FINDRL_GRAMMAR", str(copy))
    assert grammar_digest() == grammar_digest(copy) != before
    g = UtteranceGrammar(study, GrammarStyle(0, 0, 0, 0, 0, 0, 0))
    said = {
        g.realise("ELD", "give_ot", "instruct", random.Random(i), ot="red_cup") for i in range(60)
    }
    assert "Bring me my red cup, my dear." in said
    monkeypatch.setenv("FINDRL_GRAMMAR", "")  # empty counts as unset
    assert grammar_digest() == before


def test_a_folder_needs_its_four_files(copy):
    (copy / "lexicon.yaml").unlink()
    with pytest.raises(GrammarDataError, match=r"missing lexicon\.yaml; a grammar folder holds"):
        load_grammar(copy)
    (copy / "lexicon.yaml").write_text((GRAMMAR_DIR / "lexicon.yaml").read_text())
    (copy / "Eld.yaml").write_text("{}\n")
    with pytest.raises(GrammarDataError, match=r"unknown file Eld\.yaml"):
        load_grammar(copy)
    with pytest.raises(GrammarDataError, match=r"no such grammar folder"):
        load_grammar(copy / "nowhere")


# -- bad files ----------------------------------------------------------------------------------
BAD_EDITS = [
    # (file, old, new, what the message says after "FILE:LINE:")
    (
        "eld.yaml",
        "      - +I need the {ot}.",
        "      - +I need the {colr}.",
        r"give_ot\.instruct\.templates\[1\] = 'I need the \{colr\}\.': unknown placeholder "
        r"\{colr\}; allowed: \{ot\}, \{a_ot\}, \{kind\}",
    ),
    (
        "eld.yaml",
        "      - +I need the {ot}.",
        "      - +I need the {ot.",
        r"'I need the \{ot\.': malformed placeholder .*write \{name\}",
    ),
    (
        "eld.yaml",
        "      - +I need the {ot}.",
        "      - +I need the {ot!r}.",
        r"unknown placeholder \{ot!r\}",
    ),
    (
        "eld.yaml",
        "  query_yn:\n    requires: [ot]",
        "  query_why:\n    requires: [ot]",
        r"give_ot\.query_why = 'query_why': unknown dialogue act; allowed: instruct, acknowledge,",
    ),
    (
        "hel.yaml",
        "request_l:",
        "request_location:",
        r"request_location = 'request_location': unknown HEL action; allowed: none, request_ot,",
    ),
    (
        "eld.yaml",
        "  query_yn:\n    requires: [ot]",
        "  instruct:\n    requires: [ot]",
        r"give_ot\.instruct = 'instruct': duplicate key \(first at line \d+\)",
    ),
    (
        "eld.yaml",
        "    polite: true\n    templates:\n      - +I need my",
        "    polit: true\n    templates:\n      - +I need my",
        r"give_ot\.instruct\.polit = 'polit': unknown option; allowed: templates, deictic,",
    ),
    (
        "eld.yaml",
        "    polite: true\n    templates:\n      - +I need my",
        "    polite: sometimes\n    templates:\n      - +I need my",
        r"give_ot\.instruct\.polite = 'sometimes': expected true or false",
    ),
    (
        "eld.yaml",
        "    requires: [ot]\n    polite: true\n    templates:\n      - +I need my",
        "    requires: [object]\n    polite: true\n    templates:\n      - +I need my",
        r"give_ot\.instruct\.requires\[0\] = 'object': unknown slot; allowed: ot, l, o",
    ),
    (
        "eld.yaml",
        '      - "!get me the {ot}"',
        "      - !get me the {ot}",
        r"= '!get me the \{ot\}': YAML reads the leading '!get' as a tag: put the whole text in "
        r"quotes",
    ),
    (
        "eld.yaml",
        '      - "!get me the {ot}"',
        '      - "!get me the {ot}."',
        r"an imperative \('!\.\.\.'\) ends without punctuation",
    ),
    (
        "eld.yaml",
        "      - okay.\n",
        "      - yes\n",
        r"acknowledge\.acknowledge\.templates\[0\] = 'yes': YAML reads this as a boolean: put it "
        r"in quotes",
    ),
    (
        "eld.yaml",
        "      - okay.\n",
        "      -\n",
        r"templates\[0\] = '': YAML reads this as empty \(null\)",
    ),
    (
        "eld.yaml",
        "      - okay.\n",
        "      - {ot}.\n",
        r"not valid YAML",
    ),
    (
        "eld.yaml",
        "the object is\n  reply_w:\n",
        "the object is\n  none:\n",
        r"none\.none = 'none': the DA 'none' is always silent",
    ),
    (
        "hel.yaml",
        "    subject: [o, ot]\n",
        "    subject: [o, l]\n",
        r"subject\[1\] = 'l': unknown slot; allowed: ot, o$",
    ),
    (
        "hel.yaml",
        "    optional_weight: 0.3\n",
        "    optional_weight: 1.3\n",
        r"optional_weight = '1\.3': expected a probability in \[0, 1\]",
    ),
    (
        "frames.yaml",
        "  - um,\n",
        '  - "um, "\n',
        r"fillers\[0\] = 'um, ': no space at the start or end: the grammar puts one after it",
    ),
    (
        "frames.yaml",
        "    - just {vp}.\n",
        "    - just {verb}.\n",
        r"request_frames\.plain\[4\] = 'just \{verb\}\.': unknown placeholder \{verb\}; allowed: "
        r"\{vp\}, \{ving\}",
    ),
    (
        "frames.yaml",
        "    - just {vp}.\n",
        "    - just do it.\n",
        r"a frame must place the request: \{vp\} or \{ving\}",
    ),
    (
        "frames.yaml",
        "  HEL:\n",
        "  ROBOT:\n",
        r"openers\.ROBOT = 'ROBOT': unknown speaker; allowed: ELD, HEL",
    ),
    (
        "lexicon.yaml",
        "[drawer, cabinet, fridge, basket]",
        "[drawer, cupboard, fridge, basket]",
        r"in_location_kinds\[1\] = 'cupboard': unknown location kind; allowed: drawer, cabinet,",
    ),
    (
        "lexicon.yaml",
        "doubling_verbs:",
        "doubling_verb:",
        r"doubling_verb = 'doubling_verb': unknown key; allowed: in_location_kinds, doubling_verbs",
    ),
]


@pytest.mark.parametrize(("name", "old", "new", "message"), BAD_EDITS)
def test_a_bad_file_names_file_line_key_and_what_is_allowed(copy, name, old, new, message):
    line = edit(copy / name, old, new)
    with pytest.raises(GrammarDataError) as info:
        load_grammar(copy)
    err = info.value
    assert err.file == f"{copy}/{name}"
    if "not valid YAML" not in message and "duplicate" not in message and "none" not in message:
        # the line of the edited entry (a duplicate or a 'none' key is on the edit's first line)
        assert err.line in (line, line + 1, line + 2, line + 3), (err.line, line)
    assert err.line > 0
    assert re.match(rf"{re.escape(str(copy / name))}:{err.line}: ", str(err)), str(err)
    assert re.search(message, str(err)), str(err)


def test_a_duplicate_key_points_at_both_lines(copy):
    line = edit(copy / "hel.yaml", "request_l:", "request_ot:")
    first = (copy / "hel.yaml").read_text().split("\n").index("request_ot:") + 1
    with pytest.raises(GrammarDataError) as info:
        load_grammar(copy)
    assert info.value.line == line and f"duplicate key (first at line {first})" in str(info.value)


def test_a_template_without_its_list_or_an_empty_list_is_an_error(copy):
    hel = copy / "hel.yaml"
    text = hel.read_text()
    last = text.rindex("    templates:\n")  # negate.state_n's, the file's last list
    hel.write_text(text[:last] + "    templates: []\n")
    with pytest.raises(GrammarDataError, match=r"negate\.state_n\.templates = .*at least one"):
        load_grammar(copy)
    hel.write_text(text[:last] + "    kind_only: false\n")
    with pytest.raises(GrammarDataError, match=r"negate\.state_n = .*expected a 'templates:' list"):
        load_grammar(copy)
    shutil.copy(GRAMMAR_DIR / "hel.yaml", copy / "hel.yaml")
    edit(copy / "lexicon.yaml", "[get, grab", "get")
    with pytest.raises(
        GrammarDataError, match=r"lexicon\.yaml:\d+: doubling_verbs = .*expected a list"
    ):
        load_grammar(copy)


# -- the personas' phrase lists ------------------------------------------------------------------
@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("  give_l:\n", "  give_location:\n", r"unknown ELD action; allowed: none, give_ot,"),
        ("    reply_y:\n", "    reply_yes:\n", r"reply_yes = 'reply_yes': unknown dialogue act"),
        ("      - try {the_l}.", "      - try {that_l}.", r"unknown placeholder \{that_l\}"),
        ("\nterse:", "\nplain:", r"plain = 'plain': duplicate key \(first at line 18\)"),
        ("      - I'm after the {ot}.", "      - {ot}, please.", r"not valid YAML"),
    ],
)
def test_a_bad_phrase_file_names_its_line(tmp_path, old, new, message):
    path = tmp_path / "persona_words.yaml"
    path.write_text(Path(str(PHRASES_FILE)).read_text())
    edit(path, old, new)
    with pytest.raises(GrammarDataError, match=rf"^{re.escape(str(path))}:\d+: .*{message}"):
        load_phrases(path)


def test_the_phrase_file_is_what_personas_say():
    assert load_phrases() == PHRASES
    assert PHRASES["terse"]["give_ot"]["instruct"] == ("{ot}.", "{ot}!", "{colour} {kind}.")


def test_a_file_edited_after_loading_is_read_again(copy):
    first = load_grammar(copy)
    assert load_grammar(copy) is first  # unchanged files: not read again
    edit(copy / "frames.yaml", "  - um,\n", "  - umm,\n")
    again = load_grammar(copy)
    assert again.fillers[0] == "umm, " and again.digest == grammar_digest(copy) != first.digest
