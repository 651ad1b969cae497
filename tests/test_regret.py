"""results.md's regret: each policy's mean return against the simulator's reference."""

from __future__ import annotations

import json
import math
import re

from findrl import train
from findrl.config import compose
from findrl.evaluation.regret import EPISODES, ReferenceKind
from tests.test_pipeline import SMALL


def test_results_give_each_policy_s_regret_on_the_simulator(tmp_path):
    cfg = compose(["+experiment=hbatn", *SMALL, "trainer.eval_participants=[corpus,terse]"])
    results = train.run(cfg, tmp_path)
    md = (tmp_path / "results.md").read_text()
    assert "## Regret" in md and str(ReferenceKind.hindsight) in md
    ref = json.loads((tmp_path / "results.json").read_text())["regret_reference"]
    assert ref["kind"] == str(ReferenceKind.hindsight) and ref["participant"] == "corpus"
    assert ref["n_episodes"] == EPISODES and not ref["missing"]
    lo, hi = ref["ci"]
    assert lo <= ref["value"] <= hi
    for name, r in results.items():
        # an upper bound of every policy's mean return (within the intervals)
        assert r.intervals["return"][0] <= hi, (name, r.avg_return, ref)
        row = re.search(rf"^\| corpus \| {name} \| [^|]+ \| (-?[\d.]+) \[", md, re.M)
        assert row, name
        assert math.isclose(float(row.group(1)), ref["value"] - r.avg_return, abs_tol=0.006)
        assert re.search(rf"^\| terse \| {name} \| [^|]+ \| n/a \|$", md, re.M), name
    # a real reference: far above the random policy
    assert ref["value"] - results["random"].avg_return > 10
