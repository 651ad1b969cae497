from __future__ import annotations

import json
import subprocess
import sys


def _run(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "findrl.corpus", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        check=False,
    )


def test_generate_validate_stats(tmp_path):
    out = tmp_path / "c.jsonl"
    r = _run("generate", "--trials", "20", "--seed", "1", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert _run("validate", str(out), cwd=tmp_path).returncode == 0
    r = _run("stats", str(out), "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    stats = json.loads(r.stdout)
    assert stats["trials"] == sum(1 for _ in out.open())
    assert stats["trials"] >= 20 and stats["augmented_trials"] == stats["trials"] - 20
    for key in (
        "moves",
        "moves_per_trial",
        "da_counts",
        "action_counts",
        "state_counts",
        "vocabulary_size",
        "distinct_utterances",
    ):
        assert key in stats
    md = _run("stats", str(out), cwd=tmp_path).stdout
    assert "| vocabulary size |" in md and "| HEL:verify_o |" in md


def test_cli_errors_are_clear(tmp_path):
    r = _run("stats", str(tmp_path / "missing.jsonl"), cwd=tmp_path)
    assert r.returncode != 0 and "missing.jsonl" in r.stderr
    r = _run("generate", "--trials", "0", "--out", str(tmp_path / "x.jsonl"), cwd=tmp_path)
    assert r.returncode == 2 and "n_trials" in r.stderr
    r = _run("generate", "--task", "nowhere", "--out", str(tmp_path / "x.jsonl"), cwd=tmp_path)
    assert r.returncode == 2 and "find_study" in r.stderr
