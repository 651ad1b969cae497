"""results.md's regret: each policy's mean return against its participant's reference."""

from __future__ import annotations

import json
import math
import re

from findrl import experiment
from findrl.config import compose
from findrl.evaluation.regret import EPISODES, ReferenceKind
from tests.test_pipeline import SMALL


def test_results_give_each_policy_s_regret(tmp_path):
    cfg = compose(
        [
            "+experiment=hbatn",
            *SMALL,
            "trainer.regret=true",
            "trainer.eval_participants=[corpus,terse]",
        ]
    )
    results = experiment.run(cfg, tmp_path)
    md = (tmp_path / "results.md").read_text()
    assert "## Regret" in md and str(ReferenceKind.hindsight) in md
    data = json.loads((tmp_path / "results.json").read_text())
    refs = data["regret_references"]
    assert list(refs) == ["corpus", "terse", "pooled"]
    for p, ref in refs.items():
        assert ref["kind"] == str(ReferenceKind.hindsight) and ref["participant"] == p
        assert ref["n_episodes"] == EPISODES and not ref["missing"]
        lo, hi = ref["ci"]
        assert lo <= ref["value"] <= hi
        for name in results:
            r = data["participants"][p][name]
            # an upper bound of every policy's mean return (within the intervals)
            assert r["eval/return_ci_low"] <= hi, (p, name, r["eval/avg_return"], ref)
            row = re.search(rf"^\| {p} \| [^|]+ \| {name} \| [^|]+ \| (-?[\d.]+) \[", md, re.M)
            assert row, (p, name)
            regret = ref["value"] - r["eval/avg_return"]
            assert math.isclose(float(row.group(1)), regret, abs_tol=0.006)
        # a real reference: far above the random policy
        assert ref["value"] - data["participants"][p]["random"]["eval/avg_return"] > 10
    # the pooled reference: the held-out participants' (here terse alone)
    assert refs["pooled"]["value"] == refs["terse"]["value"]


def test_a_run_the_bound_does_not_cover_says_why(tmp_path):
    """Perception-profile errors: no reference, n/a with the reason."""
    cfg = compose(
        [
            "+experiment=hbatn",
            *SMALL,
            "trainer.regret=true",
            "trainer.eval_participants=corpus",
            "error=perception",
        ]
    )
    experiment.run(cfg, tmp_path)
    md = (tmp_path / "results.md").read_text()
    ref = json.loads((tmp_path / "results.json").read_text())["regret_references"]["corpus"]
    assert ref["missing"] and "unknown transform" in ref["missing"]
    assert re.search(r"^\| corpus \| n/a \(optimum: unknown transform .*\| n/a \|$", md, re.M)
