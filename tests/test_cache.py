"""findrl.utils.cache: keys that change with the code, the grammar and the inputs; atomic,
self-repairing entries; every cache user on it."""

from __future__ import annotations

import dataclasses
import logging
import os
import re
from pathlib import Path

import pytest

from findrl.corpus.source import CorpusConfig, CorpusSource
from findrl.trainers import simulator as simulator_mod
from findrl.trainers.simulator import SimulatorConfig, simulator_cache_path
from findrl.utils import cache
from findrl.utils.cache import cache_dir, cache_key, cache_path, load_or_build, source_digest

ROOT = Path(__file__).resolve().parents[1]


def test_cache_dir_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("FINDRL_CACHE", str(tmp_path))
    assert cache_dir() == tmp_path
    monkeypatch.setenv("FINDRL_CACHE", "")
    assert cache_dir() == Path.home() / ".cache" / "findrl"
    monkeypatch.delenv("FINDRL_CACHE")
    assert cache_dir() == Path.home() / ".cache" / "findrl"


def test_same_inputs_same_path_and_each_part_changes_the_key(monkeypatch, tmp_path):
    monkeypatch.setenv("FINDRL_CACHE", str(tmp_path))
    payload = {"a": 1, "b": [1, 2]}
    p = cache_path("things", payload, version=1, depends_on={"code": "x"}, name="n", suffix=".pt")
    assert p == cache_path(
        "things", {"b": [1, 2], "a": 1}, version=1, depends_on={"code": "x"}, name="n", suffix=".pt"
    )
    assert re.fullmatch(r"n-[0-9a-f]{16}\.pt", p.name) and p.parent == tmp_path / "things"
    base = cache_key("things", payload, version=1, depends_on={"code": "x"})
    assert cache_key("things", {"a": 2, "b": [1, 2]}, version=1, depends_on={"code": "x"}) != base
    assert cache_key("things", payload, version=2, depends_on={"code": "x"}) != base
    assert cache_key("things", payload, version=1, depends_on={"code": "y"}) != base
    assert cache_key("others", payload, version=1, depends_on={"code": "x"}) != base
    monkeypatch.setattr(cache, "code_version", lambda: "999.0")
    assert cache_key("things", payload, version=1, depends_on={"code": "x"}) != base


def test_source_digest_follows_the_source(tmp_path, monkeypatch):
    mod = tmp_path / "findrl_cache_probe.py"
    mod.write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    first = source_digest(["findrl_cache_probe"])
    assert first == source_digest(["findrl_cache_probe"])
    mod.write_text("X = 2\n")
    assert source_digest(["findrl_cache_probe"]) != first
    with pytest.raises(ValueError, match=r"'sys' has no \.py source"):
        source_digest(["sys"])


def test_simulator_key_has_the_code_version_and_the_grammar(monkeypatch, tmp_path):
    monkeypatch.setenv("FINDRL_CACHE", str(tmp_path))
    from findrl.task import load_task

    task = load_task("find_study")
    corpus, sim = CorpusConfig(), SimulatorConfig()
    path = simulator_cache_path(task, corpus, sim)
    assert path == simulator_cache_path(task, CorpusConfig(), SimulatorConfig())
    assert path.parent == tmp_path / "simulators" and path.name.startswith("find_study-")

    monkeypatch.setattr(simulator_mod, "grammar_digest", lambda: "0" * 16)
    assert simulator_cache_path(task, corpus, sim) != path
    monkeypatch.undo()
    monkeypatch.setenv("FINDRL_CACHE", str(tmp_path))
    assert simulator_cache_path(task, corpus, sim) == path

    monkeypatch.setattr(cache, "code_version", lambda: "999.0")
    assert simulator_cache_path(task, corpus, sim) != path
    monkeypatch.undo()
    monkeypatch.setenv("FINDRL_CACHE", str(tmp_path))

    monkeypatch.setattr(simulator_mod, "source_digest", lambda modules: "f" * 16)
    assert simulator_cache_path(task, corpus, sim) != path
    monkeypatch.undo()
    monkeypatch.setenv("FINDRL_CACHE", str(tmp_path))

    other = dataclasses.replace(sim, trainer=dataclasses.replace(sim.trainer, lr=0.01))
    assert simulator_cache_path(task, corpus, other) != path
    # a corpus read from a file does not depend on the grammar
    from_file = CorpusConfig(source=CorpusSource.file, path="x.jsonl")
    key = simulator_cache_path(task, from_file, sim)
    monkeypatch.setattr(simulator_mod, "grammar_digest", lambda: "0" * 16)
    assert simulator_cache_path(task, from_file, sim) == key


def _text_entry(path: Path, builds: list[int]):
    def build() -> str:
        builds.append(1)
        return "built"

    def save(obj: str, tmp: Path) -> None:
        assert tmp != path and tmp.parent == path.parent and tmp.suffix == path.suffix
        tmp.write_text(obj)

    def load(p: Path) -> str:
        text = p.read_text()
        if text != "built":
            raise ValueError(f"{p}: not an entry")
        return text

    return load_or_build(path, load=load, build=build, save=save)


def test_load_or_build_builds_once_then_loads(tmp_path):
    path, builds = tmp_path / "kind" / "e.txt", []
    assert _text_entry(path, builds) == "built" and path.read_text() == "built"
    assert _text_entry(path, builds) == "built"
    assert len(builds) == 1
    assert sorted(os.listdir(path.parent)) == ["e.txt"]  # no temporary left


def test_a_corrupt_entry_is_rebuilt_with_a_warning_naming_it(tmp_path, caplog):
    path, builds = tmp_path / "e.txt", []
    path.write_text("garbage")
    with caplog.at_level(logging.WARNING, logger="findrl.utils.cache"):
        assert _text_entry(path, builds) == "built"
    assert len(builds) == 1 and path.read_text() == "built"
    assert str(path) in caplog.text and "rebuilding" in caplog.text


def test_a_failed_write_leaves_no_entry(tmp_path):
    path = tmp_path / "e.txt"

    def save(obj: str, tmp: Path) -> None:
        tmp.write_text(obj[:2])  # half written, then the crash
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        load_or_build(path, load=Path.read_text, build=lambda: "built", save=save)
    assert not path.exists() and os.listdir(tmp_path) == []


def test_a_folder_entry_is_renamed_into_place(tmp_path):
    path = tmp_path / "model"

    def save(obj: str, tmp: Path) -> None:
        tmp.mkdir()
        (tmp / "weights").write_text(obj)

    obj = load_or_build(
        path, load=lambda p: (p / "weights").read_text(), build=lambda: "w", save=save
    )
    assert obj == "w" and (path / "weights").read_text() == "w"
    assert os.listdir(tmp_path) == ["model"]


def test_a_corrupt_simulator_checkpoint_is_retrained(monkeypatch, tmp_path):
    """default_simulator through the cache: a truncated .pt is retrained, not a crash."""
    monkeypatch.setenv("FINDRL_CACHE", str(tmp_path))
    from findrl.task import load_task

    task = load_task("find_study")
    sim = SimulatorConfig()
    sim = dataclasses.replace(sim, trainer=dataclasses.replace(sim.trainer, max_epochs=1))
    corpus = CorpusConfig(n_trials=4)
    path = simulator_cache_path(task, corpus, sim)
    path.parent.mkdir(parents=True)
    path.write_bytes(b"not a checkpoint")
    model = simulator_mod.default_simulator(task, corpus, sim)
    assert model is not None
    again = simulator_mod.default_simulator(task, corpus, sim)  # now loads
    for a, b in zip(model.state_dict().values(), again.state_dict().values(), strict=True):
        assert (a == b).all()


def test_no_cache_key_built_outside_the_cache_module():
    """Every cache key goes through findrl.utils.cache (grammar_data's digest is the one other
    hash: it is a digest of data that keys put in depends_on, not a key)."""
    allowed = {
        ROOT / "findrl" / "utils" / "cache.py",
        ROOT / "findrl" / "corpus" / "grammar_data.py",
    }
    users = [
        p.relative_to(ROOT)
        for p in (ROOT / "findrl").rglob("*.py")
        if p not in allowed and re.search(r"^\s*import hashlib|hashlib\.", p.read_text(), re.M)
    ]
    assert users == [], f"hashlib outside findrl/utils/cache.py: {users}"


def test_the_da_classifier_cache_trains_once_and_repairs(
    study_task, study_corpus, study_da_folder, tmp_path, monkeypatch
):
    """cached_da_classifier on findrl.utils.cache: trained (here: a saved one handed back) and
    its report written on the first call, loaded on the second, retrained when the folder is
    broken."""
    from findrl.interaction import assemble
    from findrl.perception import da_trainer
    from findrl.perception.da_classifier import DaClassifier, DaClassifierConfig

    monkeypatch.setenv("FINDRL_CACHE", str(tmp_path))
    trained = []

    class Report:
        def to_markdown(self, path: Path) -> None:
            Path(path).write_text("report\n")

        def to_json(self, path: Path) -> None:
            Path(path).write_text("{}\n")

    def fake_train(task, trials, cfg):
        trained.append(cfg)
        return DaClassifier.load(study_da_folder, task), Report()

    monkeypatch.setattr(da_trainer, "train_da_classifier", fake_train)
    cfg = DaClassifierConfig(epochs=1)
    corpus = CorpusConfig()
    first = assemble.cached_da_classifier(study_task, study_corpus, corpus, cfg)
    (folder,) = [p for p in (tmp_path / "da_classifiers").iterdir() if p.is_dir()]
    assert folder.name.startswith("find_study-") and len(trained) == 1
    assert folder.with_suffix(".md").read_text() == "report\n"
    again = assemble.cached_da_classifier(study_task, study_corpus, corpus, cfg)
    assert len(trained) == 1 and again.labels == first.labels
    # min_confidence is not part of training: the same entry
    assemble.cached_da_classifier(
        study_task, study_corpus, corpus, dataclasses.replace(cfg, min_confidence=0.9)
    )
    assert len(trained) == 1
    (folder / "model.safetensors").unlink()  # a broken entry
    assemble.cached_da_classifier(study_task, study_corpus, corpus, cfg)
    assert len(trained) == 2 and (folder / "model.safetensors").is_file()
    # another version of the training code: another entry
    monkeypatch.setattr(assemble, "source_digest", lambda modules: "0" * 16)
    assemble.cached_da_classifier(study_task, study_corpus, corpus, cfg)
    assert len(trained) == 3
    assert len([p for p in (tmp_path / "da_classifiers").iterdir() if p.is_dir()]) == 2


def test_rendered_audio_is_cached(tmp_path, monkeypatch):
    """speech_eval.render keeps each sentence's audio through the cache utility."""
    import numpy as np

    from findrl.perception import speech_eval
    from findrl.perception.rescoring import Expect

    calls = []

    def fake_synthesize(voice, text):
        calls.append(text)
        return np.arange(len(text), dtype=np.int16), 16000

    class Voice:
        spec = "en-us+f3"

    monkeypatch.setattr(speech_eval, "synthesize", fake_synthesize)
    sentences = [
        speech_eval.Sentence("the red cup", Expect.any),
        speech_eval.Sentence("yes", Expect.any),
    ]
    first = speech_eval.render(Voice(), sentences, tmp_path)
    again = speech_eval.render(Voice(), sentences, tmp_path)
    assert calls == ["the red cup", "yes"] and len(list(tmp_path.glob("*.npy"))) == 2
    for (a, ra), (b, rb) in zip(first, again, strict=True):
        assert ra == rb == 16000 and np.array_equal(a, b) and b.dtype == np.int16
