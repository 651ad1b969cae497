"""Time to generate a synthetic corpus of 10,000 trials (and 1,000 for the per-trial rate).

Prints the median over repeats of the wall time, trials per second and moves per second,
with and without augmentation, and the ratio of the two rates.

    python bench/corpus_generation.py [--trials 10000] [--repeats 3] [--task find_study]
"""

from __future__ import annotations

import argparse
import statistics
import time

from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.task import load_task


def _time(task, cfg: SyntheticCorpusConfig, repeats: int) -> tuple[float, int, int]:
    times, n_trials, n_moves = [], 0, 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        trials = generate_corpus(task, cfg)
        times.append(time.perf_counter() - t0)
        n_trials, n_moves = len(trials), sum(len(t.moves) for t in trials)
    return statistics.median(times), n_trials, n_moves


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--trials", type=int, default=10_000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--task", default="find_study")
    args = p.parse_args()
    task = load_task(args.task)
    rates = {}
    print(f"task={args.task} trials={args.trials} repeats={args.repeats} (median wall time)")
    for ratio in (0.0, 0.5):
        cfg = SyntheticCorpusConfig(n_trials=args.trials, seed=0, augment_ratio=ratio)
        wall, n_trials, n_moves = _time(task, cfg, args.repeats)
        rates[ratio] = n_trials / wall
        print(
            f"augment_ratio={ratio}: {wall:.2f} s for {n_trials} trials ({n_moves} moves): "
            f"{n_trials / wall:,.0f} trials/s, {n_moves / wall:,.0f} moves/s"
        )
    print(f"ratio of trial rates (augmented / plain): {rates[0.5] / rates[0.0]:.2f}")


if __name__ == "__main__":
    main()
