"""Defaults in one place: the dataclass schemas (findrl/config.py's SCHEMAS) hold every default;
a group's YAML holds its defaults list and what the option changes.

A key an option sets to its schema's default is allowed in one case: a sibling option of the
same group sets it to something else (``error/paper.yaml``'s ``p_ot: 0.25`` beside
``error/none.yaml``'s ``0.0``; ``agent/dqn.yaml``'s ``kind: dqn`` beside ``agent/ppo.yaml``'s
``ppo``): there the key is what tells the options apart, and the option names its choice.
``conf/experiment/`` is not a group of a schema (an experiment overrides the composed config, and
states its whole setting on purpose); ``conf/task/`` files are task descriptions, not schema nodes.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest
import yaml
from omegaconf import OmegaConf

from findrl.config import SCHEMAS, compose, group, option_schemas, schema
from findrl.paths import CONF_DIR

#: (file, key) -> why it restates its schema's default though no sibling option differs.
ALLOWED: dict[tuple[str, str], str] = {}
#: Folders of conf/ that are no schema's group (see the module docstring).
NOT_SCHEMA_GROUPS = frozenset({"experiment", "task", "hydra"})


def _option_files() -> list[Path]:
    return sorted(p for p in CONF_DIR.glob("*/*.yaml") if p.parent.name not in NOT_SCHEMA_GROUPS)


def _schema_of(path: Path) -> type:
    text = path.read_text(encoding="utf-8")
    package = re.search(r"^# @package (\S+)", text, re.M)
    name = package.group(1) if package else path.parent.name
    per_option = option_schemas().get((path.parent.name, path.stem))
    if per_option is not None:
        return per_option
    if name not in SCHEMAS:
        raise AssertionError(f"{path}: package {name!r} has no schema in findrl.config.SCHEMAS")
    return schema(name)


def _flat(node: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in node.items():
        if not prefix and k == "defaults":
            continue
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _defaults(cls: type) -> dict[str, Any]:
    return _flat(OmegaConf.to_container(OmegaConf.structured(cls), enum_to_str=True))


def restatements() -> list[str]:
    """``file: key = value`` for each key an option sets to its schema's default, bar the
    sibling-distinguishing ones and :data:`ALLOWED`."""
    files = _option_files()
    values = {p: _flat(yaml.safe_load(p.read_text(encoding="utf-8")) or {}) for p in files}
    found = []
    for path in files:
        defaults = _defaults(_schema_of(path))
        rel = str(path.relative_to(CONF_DIR))
        for key, value in values[path].items():
            if key not in defaults or value != defaults[key] or (rel, key) in ALLOWED:
                continue
            siblings = [values[q] for q in files if q.parent == path.parent and q != path]
            if any(key in s and s[key] != value for s in siblings):
                continue
            found.append(f"{rel}: {key} = {value!r} (the default of {_schema_of(path).__name__})")
    return found


def test_no_yaml_value_restates_its_schema_default():
    found = restatements()
    assert not found, "YAML values equal to their schema's default (delete them):\n" + "\n".join(
        found
    )


def test_the_check_catches_a_restated_default(tmp_path, monkeypatch):
    """A copy of conf/ with ``buffer.size: 50000`` written out is caught, naming file and key."""
    import shutil

    import tests.test_conf_defaults as me

    copy = tmp_path / "conf"
    shutil.copytree(CONF_DIR, copy)
    with (copy / "buffer" / "fifo.yaml").open("a", encoding="utf-8") as f:
        f.write("size: 50000\n")
    monkeypatch.setattr(me, "CONF_DIR", copy)
    assert me.restatements() == ["buffer/fifo.yaml: size = 50000 (the default of BufferConfig)"]


def test_allow_list_names_existing_keys():
    for (rel, key), why in ALLOWED.items():
        assert why and key in _flat(yaml.safe_load((CONF_DIR / rel).read_text()) or {}), rel


@pytest.mark.parametrize("name", sorted(SCHEMAS))
def test_the_default_config_is_the_schemas_defaults(name):
    """The default options restate nothing, so with seed 0 the composed default config is each
    schema's defaults (every default lives in the dataclass)."""
    cfg = compose(["seed=0"])
    composed = OmegaConf.to_container(cfg[name], resolve=True, enum_to_str=True)
    assert composed == OmegaConf.to_container(OmegaConf.structured(schema(name)), enum_to_str=True)
    group(cfg, name)  # and it validates
