"""The ``>>>`` examples in findrl's docstrings run and print what they show.

Examples that need objects built elsewhere (an env, a trained simulator) are written without
prompts; every example with prompts is a doctest, so a docstring cannot drift from the code.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import findrl

#: modules whose examples train a model (tens of seconds to minutes): run with -m slow
SLOW = frozenset(
    {
        "findrl.perception.da_trainer",
        "findrl.perception.language_model",
        "findrl.perception.action_extractor",
    }
)


def _modules_with_examples() -> list[str]:
    names = []
    for info in pkgutil.walk_packages(findrl.__path__, "findrl."):
        spec = importlib.util.find_spec(info.name)
        if spec is None or spec.origin is None or not spec.origin.endswith(".py"):
            continue
        with open(spec.origin, encoding="utf-8") as f:
            if ">>>" in f.read():
                names.append(info.name)
    return sorted(names)


MODULES = _modules_with_examples()


def test_the_examples_are_found():
    assert "findrl.corpus.generator" in MODULES and len(MODULES) >= 20, MODULES


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in MODULES]
)
def test_docstring_examples_run(name: str, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # examples that write (the robot's images) write there
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"
