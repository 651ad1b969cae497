"""python -m findrl.report: results.json of real runs in, means over seeds with t-intervals out."""

from __future__ import annotations

import json
import math
import statistics
import subprocess
import sys

import pytest

from findrl.cli import report as report_mod
from findrl.cli.report import (
    MIN_SEEDS,
    ReportError,
    SeedSummary,
    find_results,
    read_run,
    report,
    t_quantile,
)
from findrl.config import compose
from findrl.corpus.expert_table import ExpertTable
from findrl.experiment import Experiment
from findrl.policies import HbatnPolicy, RandomPolicy

from .test_pipeline import SMALL


@pytest.mark.parametrize(
    ("df", "expected"),
    [(1, 12.7062), (2, 4.3027), (4, 2.7764), (9, 2.2622), (29, 2.0452)],
)
def test_t_quantile_matches_the_tables(df, expected):
    assert t_quantile(0.975, df) == pytest.approx(expected, abs=1e-4)


@pytest.fixture(scope="module")
def multirun(tmp_path_factory, study_task, study_corpus, study_simulator, study_opening):
    """A multirun folder of four small real runs' results.json, written by write_results:
    seeds 0, 1, 2 of one config and seed 0 of another (error 0)."""
    root = tmp_path_factory.mktemp("multirun")
    table = ExpertTable.from_trials(study_corpus, study_task)
    pairs = list(study_task.hel_pairs)
    runs = [("0", 0, []), ("1", 1, []), ("2", 2, []), ("3", 0, ["error.p_ot=0", "error.p_l=0"])]
    for job, seed, extra in runs:
        cfg = compose(
            [
                "trainer.eval_episodes=100",
                "trainer.eval_participants=corpus",
                f"seed={seed}",
                *extra,
            ]
        )
        exp = Experiment(
            cfg, root / job, study_task, study_corpus, study_simulator, study_opening, table, pairs
        )
        policies = {
            "hbatn": HbatnPolicy(study_task, pairs),
            "random": RandomPolicy(len(pairs), seed=seed),
        }
        cross = exp.cross_evaluate(policies, seed + 3, {"corpus": None})
        exp.write_results(cross["corpus"], {"evaluation": 0.1}, cross)
    return root


def test_report_means_and_t_intervals_over_seeds(multirun, tmp_path):
    md_path, js_path = report([multirun], tmp_path)
    data = json.loads(js_path.read_text())
    assert [g["seeds"] for g in data["groups"]] == [[0, 1, 2], [0]]
    assert data["groups"][1]["label"] == {"error.p_l": "0.0", "error.p_ot": "0.0"}
    runs = [json.loads((multirun / j / "results.json").read_text()) for j in "012"]
    values = [r["participants"]["corpus"]["random"]["eval/avg_return"] for r in runs]
    got = data["groups"][0]["participants"]["corpus"]["random"]["eval/avg_return"]
    mean = statistics.fmean(values)
    half = 4.3027 * statistics.stdev(values) / math.sqrt(3)
    assert got["values"] == values and got["n_seeds"] == 3
    assert got["mean"] == pytest.approx(mean)
    assert (got["ci_low"], got["ci_high"]) == pytest.approx((mean - half, mean + half), abs=1e-3)
    one = data["groups"][1]["participants"]["corpus"]["hbatn"]["score"]
    assert one["n_seeds"] == 1 and one["ci_low"] is None
    md = md_path.read_text()
    assert "t-interval over seeds" in md
    assert f"| random | 2 | 3 ⚠ fewer than {MIN_SEEDS} |" in md
    assert "| hbatn | 1 | 1 ⚠" in md and "[n/a]" in md
    assert "## Group 2: error.p_l=0.0, error.p_ot=0.0" in md
    assert "### corpus (the training participant)" in md
    # the regret against each run's reference (results.json's regret_reference), over seeds
    refs = [r["regret_references"]["corpus"]["value"] for r in runs]
    regret = data["groups"][0]["participants"]["corpus"]["random"]["regret"]
    assert regret["values"] == pytest.approx([f - v for f, v in zip(refs, values, strict=True)])
    assert md.count("| Regret |") == 2


def test_shares_are_clipped_to_their_range():
    split = [0.0, 1.0, 1.0, 0.0, 1.0]  # e.g. success per seed of a policy that fails on some
    raw = SeedSummary.of(split)
    assert raw.ci[0] < 0.0 and raw.ci[1] > 1.0
    clipped = SeedSummary.of(split, rate=True)
    assert clipped.ci == (0.0, 1.0) and clipped.mean == raw.mean == 0.6


def test_a_run_folder_and_the_cli(multirun, tmp_path, capsys):
    assert find_results([multirun / "1"]) == [multirun / "1" / "results.json"]
    assert report_mod.main([str(multirun / "0"), str(multirun / "1"), "--out", str(tmp_path)]) == 0
    assert "Seeds [0, 1]" in capsys.readouterr().out
    assert (tmp_path / "report.json").exists()


def test_bad_input_names_the_file(multirun, tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match=r"empty: no results\.json found"):
        find_results([tmp_path / "empty"])
    with pytest.raises(FileNotFoundError, match="nowhere: no such"):
        find_results([tmp_path / "nowhere"])
    bad = tmp_path / "bad" / "results.json"
    bad.parent.mkdir()
    bad.write_text('{"results": ')
    with pytest.raises(ReportError, match=r"bad/results\.json: not a readable results\.json"):
        read_run(bad)
    bad.write_text(json.dumps({"config": {"seed": 0}, "participants": {"corpus": {"x": {}}}}))
    with pytest.raises(ReportError, match=r"bad/results\.json: participants\.corpus\.x"):
        read_run(bad)
    bad.write_text(json.dumps({"participants": {}}))
    with pytest.raises(ReportError, match="integer 'seed'"):
        read_run(bad)
    twin = tmp_path / "twin"
    twin.mkdir()
    (twin / "results.json").write_text((multirun / "0" / "results.json").read_text())
    with pytest.raises(ReportError, match="the same config and seed 0"):
        report([multirun, twin], tmp_path)
    with pytest.raises(SystemExit) as e:
        report_mod.main([str(tmp_path / "nowhere")])
    assert e.value.code == 2


@pytest.mark.slow
def test_report_of_a_real_two_seed_multirun(tmp_path):
    """python -m findrl.train -m (basic launcher, two seeds, tiny settings), then the report."""
    sweep = tmp_path / "multirun"
    cmd = [
        sys.executable,
        "-m",
        "findrl.train",
        "-m",
        "+experiment=dqn_warm",
        *SMALL,
        "trainer.eval_participants=corpus",
        "seed=0,1",
        f"hydra.sweep.dir={sweep}",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    r = subprocess.run(
        [sys.executable, "-m", "findrl.report", str(sweep)],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    data = json.loads((sweep / "report.json").read_text())
    (group,) = data["groups"]
    assert group["seeds"] == [0, 1]
    dqn = group["participants"]["corpus"]["dqn"]["eval/success_rate"]
    assert dqn["n_seeds"] == 2 and dqn["ci_low"] <= dqn["mean"] <= dqn["ci_high"]
    assert "| dqn |" in (sweep / "report.md").read_text()


def test_older_results_without_the_composed_config_group_by_seed_keys(multirun, tmp_path):
    """results.json written before ``config_unresolved``: seed keys are left out of the
    comparison, so the three seeds still make one group."""
    for job in "012":
        data = json.loads((multirun / job / "results.json").read_text())
        del data["config_unresolved"]
        (tmp_path / job).mkdir()
        (tmp_path / job / "results.json").write_text(json.dumps(data))
    _, js = report([tmp_path], tmp_path)
    assert [g["seeds"] for g in json.loads(js.read_text())["groups"]] == [[0, 1, 2]]
