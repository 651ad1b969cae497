"""``python -m findrl.corpus generate | validate | stats``.

Examples::

    python -m findrl.corpus generate --task find_study --trials 100 --seed 0 --out corpus.jsonl
    python -m findrl.corpus validate corpus.jsonl --task find_study
    python -m findrl.corpus stats corpus.jsonl --task find_study [--json]
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

from findrl.corpus.generator import SyntheticCorpusConfig, iter_corpus
from findrl.corpus.io import CorpusError, dumps_trial, load_trials, validate_file
from findrl.corpus.stats import corpus_stats
from findrl.task import load_task
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger("findrl.corpus")


def _generate(args: argparse.Namespace) -> int:
    task = load_task(args.task)
    cfg = SyntheticCorpusConfig(n_trials=args.trials, seed=args.seed, augment_ratio=args.augment)
    t0 = time.perf_counter()
    lines = []
    for i, trial in enumerate(iter_corpus(task, cfg), start=1):
        lines.append(dumps_trial(trial) + "\n")
        if i % 2000 == 0:
            log.info("%d trials (%.0f trials/s)", i, i / (time.perf_counter() - t0))
    atomic_write_text(args.out, "".join(lines))
    log.info("wrote %d trials to %s in %.2f s", len(lines), args.out, time.perf_counter() - t0)
    return 0


def _validate(args: argparse.Namespace) -> int:
    task = load_task(args.task)
    problems = validate_file(args.path, task)
    for p in problems:
        sys.stdout.write(f"{args.path}:{p}\n")
    if problems:
        sys.stdout.write(f"{len(problems)} problem(s) in {args.path}\n")
        return 1
    sys.stdout.write(f"{args.path}: valid\n")
    return 0


def _stats(args: argparse.Namespace) -> int:
    task = load_task(args.task)
    try:
        stats = corpus_stats(load_trials(args.path, task))
    except CorpusError as e:
        sys.stderr.write(f"{e}\n")
        return 1
    if args.json:
        sys.stdout.write(json.dumps(stats.to_dict(), indent=2) + "\n")
    else:
        sys.stdout.write(stats.to_markdown())
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m findrl.corpus",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="generate a synthetic corpus as JSONL")
    g.add_argument("--task", default="find_study", help="task config name or YAML path")
    g.add_argument("--trials", type=int, default=SyntheticCorpusConfig.n_trials)
    g.add_argument("--seed", type=int, default=SyntheticCorpusConfig.seed)
    g.add_argument(
        "--augment",
        type=float,
        default=SyntheticCorpusConfig.augment_ratio,
        help="augmented trials per trial (0: none)",
    )
    g.add_argument("--out", type=Path, required=True)
    g.set_defaults(run=_generate)
    for name, fn, help_ in (
        ("validate", _validate, "report every problem of a corpus file"),
        ("stats", _stats, "print corpus statistics"),
    ):
        p = sub.add_parser(name, help=help_)
        p.add_argument("path", type=Path)
        p.add_argument("--task", default="find_study", help="task config name or YAML path")
        if name == "stats":
            p.add_argument("--json", action="store_true", help="print JSON instead of markdown")
        p.set_defaults(run=fn)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    if args.command == "generate" and args.seed < 0:
        parser.error(f"--seed = {args.seed}: expected an integer >= 0")
    try:
        return args.run(args)
    except OSError as e:  # a folder where a file should be, no permission, ...
        where = e.filename if e.filename is not None else ""
        sys.stderr.write(f"error: {where}: {e.strerror or e}\n")
        return 2
    except ValueError as e:
        sys.stderr.write(f"error: {e}\n")
        return 2


if __name__ == "__main__":
    sys.exit(main())
