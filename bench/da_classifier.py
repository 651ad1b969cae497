"""DA classifier: held-out accuracy and training time, with and without EDA augmentation.

For each synthetic corpus size (seed 0; 100 trials is the default corpus) and each setting
(the default ``DaClassifierConfig``, and the same with ``n_aug=0``), trains once per seed (a
seed fixes the train/validation/test split by trial, the augmentation and the initial
weights: the 10% test split holds only ~70 sentences at 100 trials, so the spread over splits
matters) and prints a Markdown table of the medians (and ranges) of the test accuracy on the
held-out 10% of the trials, the majority baseline, the training time and the training rate.

    python bench/da_classifier.py [--trials 100 500] [--seeds 0 1 2] [--threads 1] [--out DIR]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time
from pathlib import Path

import torch

from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.perception.da_classifier import DaClassifierConfig
from findrl.task import load_task
from findrl.trainers.da_trainer import DaReport, train_da_classifier


def _range(xs: list[float], scale: float = 100.0, digits: int = 1) -> str:
    med = statistics.median(xs) * scale
    if len(xs) == 1:
        return f"{med:.{digits}f}"
    return f"{med:.{digits}f} ({min(xs) * scale:.{digits}f}–{max(xs) * scale:.{digits}f})"


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--trials", type=int, nargs="+", default=[100, 500])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, default=None, help="write each run's report here")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    task = load_task("find_study")
    default = DaClassifierConfig()
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} thread(s); ALBERT from scratch "
        f"(embedding {default.embedding_size}, hidden {default.hidden_size}, "
        f"{default.num_hidden_layers} layers, {default.num_attention_heads} heads), at most "
        f"{default.epochs} epochs, best by validation accuracy; EDA n_aug={default.n_aug}, "
        f"synonyms={default.synonyms.value}; ELD sentences; median (min–max) over training "
        f"seeds {args.seeds} (split, augmentation, weights)"
    )
    print()
    print(
        "| trials | augmentation | train sentences | test sentences | test accuracy % "
        "| majority % | best epoch | train time s | sentences/s |"
    )
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for n_trials in args.trials:
        trials = generate_corpus(task, SyntheticCorpusConfig(n_trials=n_trials, seed=0))
        for aug in (True, False):
            reports: list[DaReport] = []
            for seed in args.seeds:
                cfg = DaClassifierConfig(seed=seed, n_aug=default.n_aug if aug else 0)
                t0 = time.perf_counter()
                _, report = train_da_classifier(task, trials, cfg)
                report.train_seconds = time.perf_counter() - t0
                reports.append(report)
                if args.out is not None:
                    stem = args.out / f"da_{n_trials}_{'aug' if aug else 'noaug'}_seed{seed}"
                    report.to_json(stem.with_suffix(".json"))
                    report.to_markdown(stem.with_suffix(".md"))

            def med(key: str, rs: list[DaReport] = reports) -> int:
                return round(statistics.median(r.sizes[key] for r in rs))

            rates = [statistics.median(h["sentences_per_s"] for h in r.history) for r in reports]
            n_train = f"{med('sentences_train')}"
            if aug:
                n_train += f" + {med('sentences_augmented')}"
            print(
                f"| {n_trials} | {'EDA' if aug else 'none'} | {n_train} | {med('sentences_test')} "
                f"| {_range([r.test_accuracy for r in reports])} "
                f"| {_range([r.majority_accuracy for r in reports])} "
                f"| {statistics.median(r.best_epoch for r in reports):.0f} "
                f"| {_range([r.train_seconds for r in reports], 1.0)} "
                f"| {statistics.median(rates):.0f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
