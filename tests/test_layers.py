"""findrl's packages import downward only (issue #13): every ``import`` under ``findrl/``,
at module level or inside a function, names a module of its own layer or a lower one.

The layers, bottom to top (:data:`LAYERS`); two packages in one layer (perception and
execution) may not import each other. Imports under ``if TYPE_CHECKING:`` are allowed upward
(annotations only: they never run). The config registry (:mod:`findrl.config`) names its
schemas by path (``"findrl.trainers.dqn:DqnConfig"``) and imports them through importlib,
which no ``import`` statement shows: it is the one by-path lookup.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "findrl"

#: Bottom to top; each entry is one layer: the packages (or modules) in it.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("findrl", "findrl.paths", "findrl.utils", "findrl.config"),
    ("findrl.task",),
    ("findrl.corpus",),
    ("findrl.modules",),
    ("findrl.participants",),
    ("findrl.envs",),
    ("findrl.policies",),
    ("findrl.trainers",),
    ("findrl.evaluation",),
    ("findrl.perception", "findrl.execution"),
    ("findrl.interaction",),
    ("findrl.experiment",),
    ("findrl.cli",),
)

#: ``python -m findrl.X`` shims: a command's two lines, in the top layer wherever they sit.
ENTRY_SHIMS: frozenset[str] = frozenset(
    {
        "findrl.train",
        "findrl.evaluate",
        "findrl.user_study",
        "findrl.interact",
        "findrl.report",
        "findrl.train_simulator",
        "findrl.train_da_classifier",
        "findrl.evaluate_perception",
        "findrl.calibrate_errors",
        "findrl.corpus.__main__",
    }
)


@dataclass(frozen=True)
class Upward:
    """One import from a higher layer (or a sibling of the same layer)."""

    path: str
    line: int
    imported: str
    why: str

    def __str__(self) -> str:
        return f"{self.path}:{self.line}: imports {self.imported} ({self.why})"


def unit_of(module: str) -> str:
    """The layer entry (package or module) ``module`` belongs to: the longest that prefixes it."""
    if module in ENTRY_SHIMS:
        return "findrl.cli"
    best = ""
    for layer in LAYERS:
        for unit in layer:
            # the package itself (findrl/__init__.py) is its own entry; a top-level module
            # must be named in LAYERS
            inside = module.startswith(unit + ".") and unit != "findrl"
            if (module == unit or inside) and len(unit) > len(best):
                best = unit
    if not best:
        raise ValueError(f"{module}: in no layer of tests/test_layers.py's LAYERS")
    return best


def level_of(unit: str) -> int:
    return next(i for i, layer in enumerate(LAYERS) if unit in layer)


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _type_checking_only(node: ast.AST, parents: dict[ast.AST, ast.AST]) -> bool:
    while node in parents:
        node = parents[node]
        if isinstance(node, ast.If):
            test = node.test
            name = test.id if isinstance(test, ast.Name) else getattr(test, "attr", None)
            if name == "TYPE_CHECKING":
                return True
    return False


def imports_of(source: str, module: str, is_package: bool) -> list[tuple[int, str, bool]]:
    """(line, imported findrl module, under TYPE_CHECKING) for every import in ``source``."""
    tree = ast.parse(source)
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join([*base, node.module] if node.module else base)
            else:
                target = node.module or ""
            # ``from findrl.x import y``: y may be a module; the package x is what is imported
            names = [target]
        else:
            continue
        for name in names:
            if name == "findrl" or name.startswith("findrl."):
                out.append((node.lineno, name, _type_checking_only(node, parents)))
    return out


def upward_imports(path: str, module: str, source: str, is_package: bool = False) -> list[Upward]:
    """The imports of ``source`` (module ``module``, file ``path``) from a higher layer or a
    sibling package of its own layer."""
    unit = unit_of(module)
    level = level_of(unit)
    found = []
    for line, imported, type_only in imports_of(source, module, is_package):
        if type_only:
            continue
        other = unit_of(imported)
        other_level = level_of(other)
        if other_level > level:
            why = f"layer {unit} imports the higher layer {other}"
        elif other_level == level and other != unit and level > 0:
            why = f"{unit} imports its sibling {other} of the same layer"
        else:
            continue
        found.append(Upward(path, line, imported, why))
    return found


def all_upward_imports(root: Path = ROOT) -> list[Upward]:
    found = []
    for path in sorted(root.rglob("*.py")):
        rel = str(path.relative_to(root.parent))
        module = module_name(path, root)
        found += upward_imports(rel, module, path.read_text(), path.name == "__init__.py")
    return found


def test_no_module_imports_upward():
    found = all_upward_imports()
    assert not found, "imports from a higher layer:\n" + "\n".join(map(str, found))


def test_every_package_is_in_a_layer():
    for path in ROOT.rglob("*.py"):
        unit_of(module_name(path, ROOT))  # raises for a package LAYERS does not name
    for pkg in (p for p in ROOT.iterdir() if p.is_dir() and (p / "__init__.py").exists()):
        assert unit_of(f"findrl.{pkg.name}") == f"findrl.{pkg.name}", pkg


def test_every_package_has_an_init():
    for d in ROOT.rglob("*"):
        if d.is_dir() and d.name != "__pycache__" and any(d.glob("*.py")):
            assert (d / "__init__.py").exists(), f"{d}: no __init__.py"


SYNTHETIC = """\
from __future__ import annotations
from typing import TYPE_CHECKING

from findrl.task import FindTask
from findrl.utils.atomic import atomic_write

if TYPE_CHECKING:
    from findrl.trainers.dqn import DqnTrainer


def late():
    from findrl.evaluation.runner import evaluate_policy
    import findrl.cli.train
"""


def test_an_injected_upward_import_is_caught_with_file_line_and_module():
    found = upward_imports("findrl/envs/injected.py", "findrl.envs.injected", SYNTHETIC)
    assert [str(u) for u in found] == [
        "findrl/envs/injected.py:12: imports findrl.evaluation.runner "
        "(layer findrl.envs imports the higher layer findrl.evaluation)",
        "findrl/envs/injected.py:13: imports findrl.cli.train "
        "(layer findrl.envs imports the higher layer findrl.cli)",
    ]


def test_module_level_relative_and_sibling_imports_are_caught():
    source = "from ..interaction import session\nfrom findrl.execution.robot import make_robot\n"
    found = upward_imports("findrl/perception/x.py", "findrl.perception.x", source)
    assert [(u.line, u.imported) for u in found] == [
        (1, "findrl.interaction"),
        (2, "findrl.execution.robot"),
    ]
    assert "sibling" in found[1].why


def test_the_check_fails_on_a_tree_with_an_upward_import(tmp_path):
    pkg = tmp_path / "findrl"
    (pkg / "task").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "task" / "__init__.py").write_text("import findrl.trainers.dqn\n")
    found = all_upward_imports(pkg)
    assert [str(u) for u in found] == [
        "findrl/task/__init__.py:1: imports findrl.trainers.dqn "
        "(layer findrl.task imports the higher layer findrl.trainers)"
    ]


def test_a_module_outside_every_layer_is_named():
    with pytest.raises(ValueError, match=r"findrl\.nowhere: in no layer"):
        unit_of("findrl.nowhere")
