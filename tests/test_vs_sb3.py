"""bench/vs_sb3.py: findrl's agents and SB3's on the same env and evaluation (tiny budgets)."""

from __future__ import annotations

import dataclasses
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


def _run(vs_sb3, agent: str, seed: int, cpu: float):
    P = vs_sb3.Point
    return vs_sb3.RunResult(
        agent,
        seed,
        train_s=2 * cpu,
        eval_s=1.0,
        time_to_target=cpu,
        cpu_s=cpu + 1,
        cpu_to_target=cpu,
        points=[P(cpu / 2, cpu / 2, 0.5, -5.0, 9.0, -5.0), P(2 * cpu, cpu, 0.97, -1.5, 4.5, -1.5)],
        final={"return": -1.5, "success": 0.99, "turns": 4.5, "non_eligible_per_episode": 0.0},
    )


def _write_json(vs_sb3, path: Path, runs, **meta_over) -> dict:
    meta = {
        "command": "python bench/vs_sb3.py --agents sb3_dqn",
        "task": vs_sb3.TASK,
        "error": vs_sb3.ERROR,
        "max_turns": vs_sb3.MAX_TURNS,
        "target": 0.96,
        "budget": 20_000,
        "eval_episodes": 1000,
        "eval_interval_s": 2.0,
        "findrl_overrides": [],
        "sb3_kwargs": vs_sb3.SB3_KWARGS,
        "periodic_eval_seed": vs_sb3.PERIODIC_EVAL_SEED,
        "final_eval_seed": vs_sb3.FINAL_EVAL_SEED,
        "torch_threads": 1,
    } | meta_over
    doc = {
        "meta": meta,
        "summary": vs_sb3.summarise(runs, 0.96),
        "runs": [dataclasses.asdict(r) for r in runs],
    }
    path.write_text(json.dumps(doc, default=str))
    return meta


def test_resume_keeps_the_runs_in_the_file_and_runs_none_again(vs_sb3, tmp_path, monkeypatch):
    runs = [_run(vs_sb3, "sb3_dqn", s, 20.0 + s) for s in (0, 1)]
    _write_json(vs_sb3, tmp_path / "vs_sb3.json", runs)
    monkeypatch.setattr(vs_sb3, "sb3_available", lambda: True)

    def no_world(*a, **k):
        raise AssertionError("a kept (agent, seed) was run again")

    monkeypatch.setattr(vs_sb3, "make_world", no_world)
    argv = ["--resume", "--agents", "sb3_dqn", "--seeds", "0", "1", "--out", str(tmp_path)]
    assert vs_sb3.main(argv) == 0
    doc = json.loads((tmp_path / "vs_sb3.json").read_text())
    assert [(r["agent"], r["seed"]) for r in doc["runs"]] == [("sb3_dqn", 0), ("sb3_dqn", 1)]
    assert [vs_sb3.run_from_dict(r) for r in doc["runs"]] == runs  # round trip
    assert doc["summary"]["agents"]["sb3_dqn"]["cpu_to_target_per_seed"] == [20.0, 21.0]
    assert doc["meta"]["earlier_commands"] == ["python bench/vs_sb3.py --agents sb3_dqn"]
    assert "| sb3_dqn |" in (tmp_path / "vs_sb3.md").read_text()


def test_resume_runs_only_the_missing_pairs(vs_sb3, tmp_path, monkeypatch):
    kept = [_run(vs_sb3, "sb3_dqn", 0, 20.0)]
    calls = []

    def fake_sb3(world, agent, seed, *a, **k):
        calls.append((agent, seed))
        return _run(vs_sb3, agent, seed, 30.0)

    monkeypatch.setattr(vs_sb3, "run_sb3", fake_sb3)
    monkeypatch.setattr(vs_sb3, "sb3_available", lambda: True)
    summary, runs = vs_sb3.run_all(["sb3_dqn"], [0, 1], 100, tmp_path, world=object(), done=kept)
    assert calls == [("sb3_dqn", 1)]
    assert [(r.agent, r.seed) for r in runs] == [("sb3_dqn", 0), ("sb3_dqn", 1)]
    assert summary["agents"]["sb3_dqn"]["cpu_to_target_per_seed"] == [20.0, 30.0]


@pytest.mark.parametrize(
    ("key", "value"),
    [("budget", 5000), ("eval_episodes", 500), ("target", 0.9), ("error", 0.1)],
)
def test_resume_refuses_a_file_of_other_settings_naming_it(vs_sb3, tmp_path, key, value):
    path = tmp_path / "vs_sb3.json"
    meta = _write_json(vs_sb3, path, [_run(vs_sb3, "sb3_dqn", 0, 20.0)], **{key: value})
    now = meta | {key: {"budget": 20_000, "eval_episodes": 1000, "target": 0.96}.get(key, 0.25)}
    with pytest.raises(ValueError, match=rf"{key} = {value!r}"):
        vs_sb3.load_runs(path, now)
    assert vs_sb3.load_runs(path, meta)[0].seed == 0


def test_resume_checks_findrl_overrides_only_with_findrl_runs_and_redo_drops(vs_sb3, tmp_path):
    path = tmp_path / "vs_sb3.json"
    runs = [_run(vs_sb3, "sb3_dqn", 0, 20.0), _run(vs_sb3, "dqn_warm_fast", 0, 5.0)]
    meta = _write_json(vs_sb3, path, runs, findrl_overrides=["agent.dqn.episodes=10"])
    other = meta | {"findrl_overrides": []}
    with pytest.raises(ValueError, match="findrl_overrides"):
        vs_sb3.load_runs(path, other)
    # findrl's runs dropped (--redo): the overrides no longer matter
    kept = vs_sb3.load_runs(path, other, redo=["dqn_warm_fast"])
    assert [r.agent for r in kept] == ["sb3_dqn"]
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ValueError, match=r"not a readable vs_sb3\.json"):
        vs_sb3.load_runs(tmp_path / "bad.json", meta)


def test_resume_also_merges_files_and_refuses_a_run_in_two(vs_sb3, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(vs_sb3, "sb3_available", lambda: True)
    monkeypatch.setattr(vs_sb3, "make_world", lambda *a, **k: pytest.fail("nothing to run"))
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    _write_json(vs_sb3, tmp_path / "a" / "vs_sb3.json", [_run(vs_sb3, "sb3_dqn", 0, 20.0)])
    _write_json(vs_sb3, tmp_path / "b" / "vs_sb3.json", [_run(vs_sb3, "sb3_dqn", 1, 30.0)])
    out = tmp_path / "all"
    argv = ["--resume", "--agents", "sb3_dqn", "--seeds", "0", "1", "--out", str(out)]
    also = ["--also", str(tmp_path / "a" / "vs_sb3.json"), str(tmp_path / "b" / "vs_sb3.json")]
    assert vs_sb3.main([*argv, *also]) == 0
    doc = json.loads((out / "vs_sb3.json").read_text())
    assert doc["summary"]["agents"]["sb3_dqn"]["cpu_to_target_per_seed"] == [20.0, 30.0]
    # the merged file again, with one of its sources: seed 0 twice
    assert vs_sb3.main([*argv, "--also", str(tmp_path / "a" / "vs_sb3.json")]) == 2
    assert "repeats the runs [('sb3_dqn', 0)]" in capsys.readouterr().err
    assert vs_sb3.main(["--also", str(tmp_path / "a" / "vs_sb3.json"), "--out", str(out)]) == 2


def test_the_table_is_the_asked_agents_and_seeds_the_file_keeps_all(vs_sb3, tmp_path, monkeypatch):
    monkeypatch.setattr(vs_sb3, "sb3_available", lambda: True)
    monkeypatch.setattr(vs_sb3, "make_world", lambda *a, **k: pytest.fail("nothing to run"))
    runs = [_run(vs_sb3, a, s, 10.0 + s) for s in (0, 1) for a in ("sb3_dqn", "sb3_ppo")]
    _write_json(vs_sb3, tmp_path / "vs_sb3.json", runs)
    argv = ["--resume", "--agents", "sb3_ppo", "--seeds", "1", "--out", str(tmp_path)]
    assert vs_sb3.main(argv) == 0
    doc = json.loads((tmp_path / "vs_sb3.json").read_text())
    assert list(doc["summary"]["agents"]) == ["sb3_ppo"]
    assert doc["summary"]["agents"]["sb3_ppo"]["seeds"] == [1]
    assert len(doc["runs"]) == 4  # the others stay for a later --resume
    assert "sb3_dqn" not in (tmp_path / "vs_sb3.md").read_text()
