from __future__ import annotations

import pytest
from hydra.errors import ConfigCompositionException

from findrl.config import SCHEMAS, compose, group, schema
from findrl.envs import FindEnvConfig, RewardConfig


def test_default_config_gives_the_papers_setup():
    cfg = compose()
    env, reward = group(cfg, "env"), group(cfg, "reward")
    assert env == FindEnvConfig(batch_size=64, max_turns=20)
    assert reward == RewardConfig(step=-1.0, success=2.0, failure=-2.0)
    assert group(cfg, "error").p_ot == 0.25 and group(cfg, "preconditions").z == 50
    assert group(cfg, "simulator").model.dropout == 0.2
    for name in SCHEMAS:
        assert isinstance(group(cfg, name), schema(name))


def test_groups_swap_parts():
    cfg = compose(
        [
            "observation=realistic",
            "preconditions=mask",
            "error=none",
            "reward=sparse",
            "task=kitchen",
            "seed=3",
        ]
    )
    assert group(cfg, "env").observation == "realistic"
    assert group(cfg, "preconditions").mode == "mask"
    assert group(cfg, "error").p_l == 0.0 and group(cfg, "reward").step == 0.0
    assert cfg.task.name == "kitchen" and group(cfg, "corpus").seed == 3


@pytest.mark.parametrize(
    "override",
    ["env.batchsize=3", "env.observation=oracle", "preconditions.mode=sometimes", "reward=dense"],
)
def test_typos_fail_at_compose_time(override):
    with pytest.raises(ConfigCompositionException):
        compose([override])


def test_values_are_checked_when_the_group_is_built():
    with pytest.raises(ValueError, match=r"env\.max_turns"):
        group(compose(["env.max_turns=0"]), "env")
    with pytest.raises(ValueError, match=r"corpus\.path"):
        group(compose(["corpus=file", "corpus.path=null"]), "corpus")


def test_the_registry_names_schemas_by_path_and_imports_them_on_use():
    import subprocess
    import sys

    # findrl.config imports nothing of findrl's but findrl.paths: no schema module, no torch
    code = (
        "import sys, findrl.config as c; "
        "print(sorted(m for m in sys.modules if m.startswith('findrl.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['findrl.config', 'findrl.paths']", out.stdout
    assert all(":" in path for path in SCHEMAS.values())
    from findrl.trainers.dqn import DqnConfig

    assert schema("buffer").__name__ == "BufferConfig" and schema("agent")().dqn == DqnConfig()
    with pytest.raises(KeyError, match="config group 'nope': allowed: corpus, simulator"):
        schema("nope")
