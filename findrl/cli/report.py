"""``python -m findrl.report DIR [DIR...]``: the multi-seed report of training runs.

Reads the ``results.json`` of every run under each DIR (a multirun folder such as
``multirun/2026-12-15/21-00-00``, or run folders themselves), groups the runs whose composed
configs are the same but for ``seed`` (compared as composed, so values interpolated from it,
``corpus.seed: ${seed}``, do not split a group), and writes ``report.md`` and ``report.json``
(atomically; into the one DIR given, else ``--out``, default the current folder) with, per
group, participant and policy, the mean over seeds of each measure and its 95% **t-interval
over seeds** (mean ± t(0.975, n−1)·s/√n, s the seeds' sample standard deviation; the
per-run bootstrap intervals of results.md, which are over episodes of one run, are not used).
Intervals of shares (success, non-eligible moves, violations) are clipped to [0, 1].
Every row says how many seeds it has and is flagged where fewer than
:data:`MIN_SEEDS` (no interval at all with one seed). Policies are ranked by the mean of
:func:`~findrl.evaluation.selection_score` over seeds.

    python -m findrl.train -m +experiment=dqn_warm seed=0,1,2,3,4
    python -m findrl.report multirun/2026-12-15/21-00-00
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from findrl.evaluation import SELECTION_CRITERION, selection_score
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger("findrl.report")

#: Fewer seeds than this and a row is flagged (the issue's "at least 5 seeds").
MIN_SEEDS = 5
LEVEL = 0.95

#: The measures of the report: (results.json key, column, percent?).
MEASURES: tuple[tuple[str, str, bool], ...] = (
    ("score", "Score", False),
    ("eval/success_rate", "Success", True),
    ("eval/avg_turns", "Turns", False),
    ("eval/avg_return", "Return", False),
    ("eval/non_eligible", "Non-elig.", True),
    ("eval/precondition_violations", "Precond. viol.", True),
)


#: The key of a policy's regret against its run's reference (where results.json has one).
REGRET = "regret"


class ReportError(ValueError):
    """A results.json that cannot be reported on (the message names the file)."""


# -- Student's t quantile ------------------------------------------------------------------------
def _t_pdf(x: float, df: int) -> float:
    c = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    return math.exp(c - (df + 1) / 2 * math.log1p(x * x / df))


def _t_cdf(x: float, df: int, steps: int = 2000) -> float:
    """P(T <= x) for x >= 0 by Simpson's rule on the density (smooth: 1e-9 accurate)."""
    h = x / steps
    s = _t_pdf(0.0, df) + _t_pdf(x, df)
    s += sum((4 if i % 2 else 2) * _t_pdf(i * h, df) for i in range(1, steps))
    return 0.5 + s * h / 3


def t_quantile(p: float, df: int) -> float:
    """The ``p`` quantile (``p`` in [0.5, 1)) of Student's t with ``df`` degrees of freedom."""
    if not 0.5 <= p < 1.0:
        raise ValueError(f"p = {p!r}: expected [0.5, 1)")
    if df < 1:
        raise ValueError(f"df = {df!r}: expected >= 1")
    lo, hi = 0.0, 1.0
    while _t_cdf(hi, df) < p:
        lo, hi = hi, 2 * hi
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _t_cdf(mid, df) < p else (lo, mid)
    return (lo + hi) / 2


@dataclass(frozen=True)
class SeedSummary:
    """One measure over seeds: mean and 95% t-interval (None with fewer than 2 seeds)."""

    values: tuple[float, ...]
    mean: float
    ci: tuple[float, float] | None

    @property
    def n(self) -> int:
        return len(self.values)

    @classmethod
    def of(cls, values: Sequence[float], level: float = LEVEL, rate: bool = False) -> SeedSummary:
        """``rate``: a share, whose interval is clipped to [0, 1] (the t-interval of seeds
        that split between 0 and 1 reaches past them)."""
        mean = statistics.fmean(values)
        if len(values) < 2:
            return cls(tuple(values), mean, None)
        half = t_quantile(0.5 + level / 2, len(values) - 1) * statistics.stdev(values)
        half /= math.sqrt(len(values))
        low, high = mean - half, mean + half
        if rate:
            low, high = max(low, 0.0), min(high, 1.0)
        return cls(tuple(values), mean, (low, high))

    def to_dict(self) -> dict[str, Any]:
        return {
            "mean": self.mean,
            "ci_low": self.ci[0] if self.ci else None,
            "ci_high": self.ci[1] if self.ci else None,
            "n_seeds": self.n,
            "values": list(self.values),
        }


# -- reading runs --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Run:
    """One run's results.json: its seed, config without the seed, and participant -> policy
    -> measures (with ``score``, the selection score, added)."""

    path: Path
    seed: int
    config: dict[str, Any]
    participants: dict[str, dict[str, dict[str, float]]]
    training_participant: str = "corpus"


def find_results(dirs: Sequence[str | Path]) -> list[Path]:
    """The results.json of each DIR (a run folder) or every one under it (a multirun folder).

    Raises:
        FileNotFoundError: a DIR does not exist, or holds no results.json.
    """
    found: list[Path] = []
    for d in map(Path, dirs):
        if not d.exists():
            raise FileNotFoundError(f"{d}: no such run or multirun folder")
        if d.is_file():
            paths = [d] if d.name == "results.json" else []
        elif (d / "results.json").exists():
            paths = [d / "results.json"]
        else:
            paths = sorted(d.rglob("results.json"))
        if not paths:
            raise FileNotFoundError(
                f"{d}: no results.json found (expected a run folder of python -m findrl.train "
                "or a multirun folder of such runs)"
            )
        found.extend(p for p in paths if p not in found)
    return found


def read_run(path: Path) -> Run:
    """One results.json (written by :meth:`findrl.experiment.Experiment.write_results`).

    Raises:
        ReportError: the file is not JSON or lacks what the report needs.
    """
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ReportError(f"{path}: not a readable results.json ({e})") from e
    if not isinstance(data, dict):
        raise ReportError(f"{path}: expected a JSON object, got {type(data).__name__}")
    config = data.get("config")
    if not isinstance(config, dict) or not isinstance(config.get("seed"), int):
        raise ReportError(f"{path}: 'config' with an integer 'seed' is missing")
    tables = data.get("participants")
    if tables is None and isinstance(data.get("results"), dict):  # written before personas
        tables = {"corpus": data["results"]}
    if not isinstance(tables, dict) or not tables:
        raise ReportError(f"{path}: 'participants' (participant -> policy -> measures) missing")
    participants: dict[str, dict[str, dict[str, float]]] = {}
    for p, table in tables.items():
        if not isinstance(table, dict) or not table:
            raise ReportError(f"{path}: participants.{p}: expected policy -> measures")
        participants[p] = {}
        for policy, m in table.items():
            if not isinstance(m, dict) or not all(
                isinstance(m.get(k), int | float) for k, _, _ in MEASURES[1:]
            ):
                raise ReportError(
                    f"{path}: participants.{p}.{policy}: expected the measures "
                    f"{', '.join(k for k, _, _ in MEASURES[1:])}"
                )
            participants[p][policy] = {**m, "score": selection_score(m)}
    refs = data.get("regret_references")  # participant -> its reference (evaluation.regret)
    for p, ref in refs.items() if isinstance(refs, dict) else ():
        value = ref.get("value") if isinstance(ref, dict) else None
        if isinstance(value, int | float) and math.isfinite(value):
            for m in participants.get(p, {}).values():
                m[REGRET] = value - m["eval/avg_return"]
    composed = data.get("config_unresolved")
    if isinstance(composed, dict):
        rest = {k: v for k, v in composed.items() if k != "seed"}
    else:  # an older results.json: which seeds were derived from the run's is unknown
        rest = _without_seed(config)
    trained_on = str(data.get("training_participant", "corpus"))
    return Run(path, config["seed"], rest, participants, trained_on)


def _without_seed(config: dict[str, Any]) -> dict[str, Any]:
    """The config without any ``seed``/``*_seed`` key: in a resolved config a seed equal to the
    run's may be interpolated from it or set to the same number (with seed 0 the two look
    alike), so seeds do not split groups of older results."""
    out: dict[str, Any] = {}
    for k, v in config.items():
        if isinstance(v, dict):
            out[k] = _without_seed(v)
        elif not (k == "seed" or k.endswith("_seed")):
            out[k] = v
    return out


def _flat(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out |= _flat(v, f"{key}.")
        else:
            out[key] = json.dumps(v, sort_keys=True, default=str)
    return out


@dataclass
class Group:
    """Runs with the same config but for the seed."""

    config: dict[str, Any]
    runs: list[Run] = field(default_factory=list)
    #: the config keys in which this group differs from the others (its label)
    label: dict[str, str] = field(default_factory=dict)

    @property
    def seeds(self) -> list[int]:
        return [r.seed for r in self.runs]

    def summary(self) -> dict[str, dict[str, dict[str, SeedSummary]]]:
        """participant -> policy -> measure -> over seeds (the runs that have them)."""
        out: dict[str, dict[str, dict[str, SeedSummary]]] = {}
        for p in dict.fromkeys(p for r in self.runs for p in r.participants):
            policies = dict.fromkeys(k for r in self.runs for k in r.participants.get(p, {}))
            out[p] = {}
            for policy in policies:
                rows = [
                    r.participants[p][policy]
                    for r in self.runs
                    if policy in r.participants.get(p, {})
                ]
                out[p][policy] = {
                    key: SeedSummary.of([row[key] for row in rows], rate=pct)
                    for key, _, pct in MEASURES
                }
                if all(REGRET in row for row in rows):
                    out[p][policy][REGRET] = SeedSummary.of([row[REGRET] for row in rows])
        return out


def group_runs(runs: Sequence[Run]) -> list[Group]:
    """Runs grouped by config but the seed (in the order first seen).

    Raises:
        ReportError: two runs of one group have the same seed (naming both files).
    """
    groups: dict[str, Group] = {}
    for r in runs:
        key = json.dumps(r.config, sort_keys=True, default=str)
        g = groups.setdefault(key, Group(r.config))
        twin = next((o for o in g.runs if o.seed == r.seed), None)
        if twin is not None:
            raise ReportError(
                f"{r.path} and {twin.path}: the same config and seed {r.seed}; "
                "a seed counts once (give one of them)"
            )
        g.runs.append(r)
    out = list(groups.values())
    flats = [_flat(g.config) for g in out]
    keys = sorted(set().union(*flats))
    differing = [k for k in keys if len({f.get(k) for f in flats}) > 1]
    for g, f in zip(out, flats, strict=True):
        g.label = {k: f.get(k, "–") for k in differing}
    return out


# -- writing ---------------------------------------------------------------------------------------
def _cell(s: SeedSummary, percent: bool) -> str:
    def fmt(x: float) -> str:
        return f"{100 * x:.1f}%" if percent else f"{x:.2f}"

    if s.ci is None:
        return f"{fmt(s.mean)} [n/a]"
    return f"{fmt(s.mean)} [{fmt(s.ci[0])}, {fmt(s.ci[1])}]"


def _seeds_cell(n: int) -> str:
    return str(n) if n >= MIN_SEEDS else f"{n} ⚠ fewer than {MIN_SEEDS}"


def report_markdown(groups: Sequence[Group]) -> str:
    lines = [
        "# findrl report over seeds",
        "",
        f"Each cell: the mean over seeds [95% t-interval over seeds: mean ± t(0.975, n−1)·s/√n]; "
        f"shares clipped to [0, 1]; n/a with one seed; ⚠ where fewer than {MIN_SEEDS} seeds. "
        f"The per-run bootstrap intervals (over episodes) are not used. Ranked by the mean score "
        f"({SELECTION_CRITERION}). Regret: each run's reference (the hindsight upper bound of "
        "the optimum of the participant's MDP, see results.md) minus the policy's mean "
        "return.",
    ]
    for i, g in enumerate(groups, 1):
        label = ", ".join(f"{k}={v}" for k, v in g.label.items()) or "all runs"
        lines += [
            "",
            f"## Group {i}: {label}",
            "",
            f"Seeds {sorted(g.seeds)} ({len(g.runs)} runs): "
            + ", ".join(f"`{r.path.parent}`" for r in g.runs),
        ]
        trained_on = {r.training_participant for r in g.runs}
        for p, table in g.summary().items():
            role = (
                " (over the held-out participants)"
                if p == "pooled"
                else " (the training participant)"
                if p in trained_on
                else " (held out)"
            )
            ranked = sorted(table, key=lambda k: table[k]["score"].mean, reverse=True)
            header = ["Policy", "Rank", "Seeds", *(col for _, col, _ in MEASURES), "Regret"]
            lines += ["", f"### {p}{role}", "", "| " + " | ".join(header) + " |"]
            lines.append("|" + "---|" * len(header))
            for policy, m in table.items():
                cells = [policy, str(ranked.index(policy) + 1), _seeds_cell(m["score"].n)]
                cells += [_cell(m[key], pct) for key, _, pct in MEASURES]
                cells.append(_cell(m[REGRET], False) if REGRET in m else "n/a")
                lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def report_json(groups: Sequence[Group]) -> str:
    return json.dumps(
        {
            "interval": "95% t-interval over seeds: mean ± t(0.975, n-1)·s/√n, "
            "shares clipped to [0, 1]",
            "min_seeds": MIN_SEEDS,
            "selection_criterion": SELECTION_CRITERION,
            "groups": [
                {
                    "label": g.label,
                    "seeds": g.seeds,
                    "runs": [str(r.path) for r in g.runs],
                    "config": g.config,
                    "participants": {
                        p: {
                            policy: {k: s.to_dict() for k, s in m.items()}
                            for policy, m in table.items()
                        }
                        for p, table in g.summary().items()
                    },
                }
                for g in groups
            ],
        },
        indent=2,
        default=str,
    )


def report(dirs: Sequence[str | Path], out: str | Path) -> tuple[Path, Path]:
    """Read every run under ``dirs``, write ``out``/report.md and report.json; their paths."""
    paths = find_results(dirs)
    groups = group_runs([read_run(p) for p in paths])
    out = Path(out)
    md = atomic_write_text(out / "report.md", report_markdown(groups))
    js = atomic_write_text(out / "report.json", report_json(groups))
    log.info("report of %d runs in %d groups: %s", len(paths), len(groups), md)
    return md, js


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m findrl.report", description=__doc__.split("\n")[0])
    ap.add_argument("dirs", nargs="+", help="multirun folders or run folders")
    ap.add_argument("--out", help="where report.md/.json go (default: the one DIR, else .)")
    args = ap.parse_args(argv)
    out = args.out or (args.dirs[0] if len(args.dirs) == 1 and Path(args.dirs[0]).is_dir() else ".")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        md, _ = report(args.dirs, out)
    except (FileNotFoundError, ReportError) as e:
        ap.exit(2, f"error: {e}\n")
    print(md.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
