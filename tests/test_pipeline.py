"""The entry points end to end, on small settings."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from findrl.cli import evaluate as evaluate_entry
from findrl.cli import train
from findrl.config import compose

#: Small but real: the whole pipeline in a few seconds.
SMALL = [
    "agent.dagger.iterations=3",
    "agent.dagger.warmup_iteration=2",
    "agent.dagger.episodes_per_iteration=8",
    "agent.dqn.episodes=400",
    "agent.dqn.eval_every=200",
    "agent.dqn.learning_starts=300",
    "trainer.eval_episodes=200",
    "trainer.tensorboard=false",
    # the regret references (tests/test_regret.py turns them on)
    "trainer.regret=false",
    "corpus.n_trials=60",
    # pytest-xdist already runs two workers on the two cores
    "trainer.threads=1",
]


def test_train_writes_checkpoints_curves_and_results(tmp_path):
    results = train.run(compose(["+experiment=dqn_warm", *SMALL]), tmp_path)
    assert list(results) == ["dqn", "hbatn", "expert", "random"]
    for name in (
        "simulator.pt",
        "table1.md",
        "warmup.pt",
        "dagger.csv",
        "dagger.png",
        "best.pt",
        "final.pt",
        "dqn_state.pt",
        "dqn.csv",
        "dqn.png",
        "results.md",
        "results.json",
    ):
        assert (tmp_path / name).exists(), name
    md = (tmp_path / "results.md").read_text()
    for row in ("| dqn |", "| hbatn |", "| expert |", "| random |"):
        assert row in md
    data = json.loads((tmp_path / "results.json").read_text())
    assert set(data["results"]["dqn"]) >= {
        "eval/success_rate",
        "eval/avg_turns",
        "eval/avg_moves",
        "eval/avg_return",
        "eval/precondition_violations",
        "eval/non_eligible",
        "eval/agreement/expert",
        "eval/agreement/hbatn",
    }


def test_resume_continues_from_the_run_folder(tmp_path):
    first = train.run(compose(["+experiment=dqn_warm", *SMALL]), tmp_path)
    again = train.run(compose(["+experiment=dqn_warm", *SMALL, "trainer.resume=true"]), tmp_path)
    # nothing left to train: the resumed run reloads every stage and evaluates the same policy
    assert again["dqn"].success_rate == first["dqn"].success_rate
    assert again["dqn"].avg_turns == first["dqn"].avg_turns


def test_baselines_run_without_training(tmp_path):
    results = train.run(compose(["+experiment=hbatn", *SMALL]), tmp_path)
    assert list(results) == ["hbatn", "expert", "random"]
    assert not (tmp_path / "best.pt").exists()
    assert results["hbatn"].success_rate > results["random"].success_rate


def test_evaluate_entry_point(tmp_path):
    train.run(compose(["+experiment=dagger_only", *SMALL]), tmp_path / "run")
    out = evaluate_entry.run(
        compose([*SMALL, f"+policy={tmp_path / 'run' / 'warmup.pt'}"]), tmp_path / "eval"
    )
    assert 0.0 <= out["eval/success_rate"] <= 1.0 and "eval/agreement/hbatn" in out
    assert (tmp_path / "eval" / "evaluation.md").exists()
    with pytest.raises(FileNotFoundError, match="neither a baseline"):
        evaluate_entry.run(compose([*SMALL, "+policy=nowhere.pt"]), tmp_path / "eval2")


def test_two_job_sweep_runs_in_parallel(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "findrl.train",
        "-m",
        "hydra/launcher=local",
        "+experiment=dqn_warm",
        *SMALL,
        "seed=0,1",
        f"hydra.sweep.dir={tmp_path}",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    for job in ("0", "1"):
        res = json.loads((tmp_path / job / "results.json").read_text())
        assert res["config"]["seed"] == int(job)
