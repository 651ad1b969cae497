"""bench/vs_sb3.py: findrl's agents and SB3's on the same env and evaluation (tiny budgets)."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench" / "vs_sb3.py"

#: findrl's budgets cut to a few seconds (the figures are not judged, only their shape).
TINY_FINDRL = [
    "agent.dagger.iterations=1",
    "agent.dagger.warmup_iteration=1",
    "agent.dagger.epochs=2",
    "agent.dqn.episodes=100",
    "agent.dqn.eval_every=50",
    "agent.dqn.learning_starts=128",
    "agent.ppo.episodes=50",
    "agent.ppo.eval_every=50",
    "agent.ppo.epochs=1",
]
TINY_SB3 = {"sb3_ppo": {"n_steps": 128, "batch_size": 64, "n_epochs": 1}}


@pytest.fixture(scope="module")
def vs_sb3():
    spec = importlib.util.spec_from_file_location("vs_sb3", BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["vs_sb3"] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_without_sb3_exits_naming_the_extra(vs_sb3, monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(vs_sb3, "sb3_available", lambda: False)
    assert vs_sb3.main(["--quick", "--out", str(tmp_path)]) == 2
    assert "pip install -e .[bench]" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
    with pytest.raises(ImportError, match=r"\[bench\]"):
        vs_sb3.run_all(["sb3_dqn"], [0], 10, tmp_path)


def test_unknown_agent_is_named(vs_sb3, tmp_path):
    with pytest.raises(ValueError, match="'a2c'"):
        vs_sb3.run_all(["a2c"], [0], 10, tmp_path)


def test_every_agent_in_the_table_with_finite_figures(vs_sb3, study_simulator, tmp_path):
    pytest.importorskip("stable_baselines3", reason="needs findrl's bench extra (SB3)")
    world = vs_sb3.make_world(64, simulator=study_simulator)
    agents = ["dqn_warm", "ppo_warm", "sb3_dqn", "sb3_ppo"]
    summary, runs = vs_sb3.run_all(
        agents,
        [0],
        300,
        tmp_path,
        eval_episodes=64,
        eval_interval=0.5,
        findrl_overrides=TINY_FINDRL,
        sb3_kwargs=TINY_SB3,
        world=world,
    )
    assert list(summary["agents"]) == agents
    assert [r.agent for r in runs] == agents
    for name, row in summary["agents"].items():
        for k in ("return", "success", "turns", "non_eligible_per_episode", "time_to_target_s"):
            assert math.isfinite(row[k][0]), (name, k)
        assert 0.0 <= row["success"][0] <= 1.0
        assert 1.0 <= row["turns"][0] <= 20.0
        assert row["non_eligible_per_episode"][0] >= 0.0
    for r in runs:
        assert r.points, r.agent  # evaluated at least once (the end of training)
    for name in ("sb3_dqn", "sb3_ppo"):
        assert summary["agents"][name]["ratio_vs_best_findrl"] > 0
    assert summary["verdict"]["best_findrl"] in ("dqn_warm", "ppo_warm")
    meta = {"eval_episodes": 64, "budget": 300, "command": "x", "wall_s": 1.0}
    md = vs_sb3.markdown(summary, runs, meta)
    for name in agents:
        assert f"| {name} |" in md
    json.dumps(summary)  # the JSON the script writes
