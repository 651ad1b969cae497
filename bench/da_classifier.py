"""DA classifier: held-out accuracy on the generator's corpus, and perception on annotated files.

Two measurements.

**Corpus** (the default): for each synthetic corpus size (seed 0; 100 trials is the default
corpus) and each setting (the default ``DaClassifierConfig``, and the same with ``n_aug=0``),
trains once per seed (a seed fixes the train/validation/test split by trial, the augmentation
and the initial weights: the 10% test split holds only ~70 sentences at 100 trials, so the
spread over splits matters) and prints a Markdown table of the medians (and ranges) of the test
accuracy on the held-out 10% of the trials, the majority baseline, the training time and the
training rate. These sentences come from the same grammar as the training ones.

    python bench/da_classifier.py [--trials 100 500] [--seeds 0 1 2] [--threads 1] [--out DIR]

**Files** (``--tsv FILE ...``): the whole text perception path (DA classifier, action
extractor, the combination rules of :mod:`findrl.interaction.perceive`) on annotated ELD
utterances (the format of ``python -m findrl.evaluate_perception``, whose scoring this uses),
with the classifier the session would use (trained on the configured corpus, cached under
``FINDRL_CACHE``), for each ``--context`` and each ``--min-confidence``: DA accuracy and
full-intent accuracy (DA, action, object, location) over all lines (an input the robot asks
again counts as perceived (none, none)) and over the answered ones, the re-prompt rate, the
acknowledgements perceived as affirm outside a verification, and per-DA accuracy. Run it from
the repository root with ``PYTHONPATH=.`` (so this checkout's findrl is imported).

    PYTHONPATH=. python bench/da_classifier.py --tsv findrl/data/eld_utterances_dev.tsv \\
        --context none previous_hel --min-confidence 0 0.5 0.7 [--override KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time
from dataclasses import replace
from pathlib import Path

import torch

from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.interaction.perceive import VERIFICATIONS
from findrl.perception.da_classifier import DaClassifierConfig
from findrl.perception.da_trainer import DaReport, train_da_classifier
from findrl.task import load_task


def _range(xs: list[float], scale: float = 100.0, digits: int = 1) -> str:
    med = statistics.median(xs) * scale
    if len(xs) == 1:
        return f"{med:.{digits}f}"
    return f"{med:.{digits}f} ({min(xs) * scale:.{digits}f}–{max(xs) * scale:.{digits}f})"


def corpus_table(args: argparse.Namespace) -> None:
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
        "| majority % | best epoch | train time s | sentences/s | T | test NLL before → after "
        "| test ECE % before → after |"
    )
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n_trials in args.trials:
        trials = generate_corpus(task, SyntheticCorpusConfig(n_trials=n_trials, seed=0))
        for aug in (True, False):
            reports: list[DaReport] = []
            for seed in args.seeds:
                cfg = DaClassifierConfig(
                    seed=seed, n_aug=default.n_aug if aug else 0, context=args.corpus_context
                )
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
                f"| {statistics.median(rates):.0f} "
                f"| {_range([r.calibration.temperature for r in reports], 1.0, 2)} "
                f"| {_range([r.calibration.test_nll_before for r in reports], 1.0, 3)} → "
                f"{_range([r.calibration.test_nll_after for r in reports], 1.0, 3)} "
                f"| {_range([r.calibration.test_ece_before for r in reports])} → "
                f"{_range([r.calibration.test_ece_after for r in reports])} |",
                flush=True,
            )


# ------------------------------------------------------------------------------------------
# Annotated files through the perception path
# ------------------------------------------------------------------------------------------
def files_table(args: argparse.Namespace) -> None:
    """Each file scored by :func:`findrl.evaluate_perception.evaluate_lines` for each context
    and threshold (one classifier per context)."""
    from omegaconf import OmegaConf

    from findrl.cli.evaluate_perception import evaluate_lines, read_annotations
    from findrl.config import compose, group
    from findrl.corpus.source import build_corpus
    from findrl.interaction.assemble import build_perception
    from findrl.task import task_from_dict

    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} thread(s); the text perception "
        "path (findrl.evaluate_perception's scores); a re-prompt counts as wrong in the "
        "all-lines columns"
    )
    for context in args.context:
        cfg = compose([*args.override, f"perception.da.context={context}"])
        task = task_from_dict(OmegaConf.to_container(cfg.task, resolve=True), source="task")
        corpus_cfg = group(cfg, "corpus")
        trials = build_corpus(task, corpus_cfg)
        pcfg = group(cfg, "perception")
        perception = build_perception(task, trials, corpus_cfg, pcfg)
        for path in args.tsv:
            items = read_annotations(path, task)
            print()
            print(f"## {path} ({len(items)} lines), perception.da.context={context}")
            print()
            print(
                "| min_confidence | DA acc % | intent acc % | re-prompt % | DA acc answered % "
                "| intent acc answered % | ack as affirm outside a verification |"
            )
            print("|---:|---:|---:|---:|---:|---:|---:|")
            reports = {}
            for threshold in args.min_confidence:
                perception.cfg = replace(pcfg, da=replace(pcfg.da, min_confidence=threshold))
                rep = evaluate_lines(task, perception, items, file=str(path))
                reports[threshold] = rep
                answered = [x for x in rep.lines if not x["reprompt"]]
                na = max(1, len(answered))
                ack_affirm = sum(
                    x["action"] == "affirm"
                    and x["gold_da"][0] in ("acknowledge", "align")
                    and x["after"] not in VERIFICATIONS
                    for x in rep.lines
                )
                print(
                    f"| {threshold:g} | {100 * rep.da_accuracy:.1f} "
                    f"| {100 * rep.intent_accuracy:.1f} | {100 * rep.reprompt_rate:.1f} "
                    f"| {100 * sum(x['da_ok'] for x in answered) / na:.1f} "
                    f"| {100 * sum(x['intent_ok'] for x in answered) / na:.1f} | {ack_affirm} |",
                    flush=True,
                )
            print()
            print("Per main DA tag: DA right / lines at each min_confidence")
            print()
            print("| DA | " + " | ".join(f"{t:g}" for t in args.min_confidence) + " |")
            print("|---|" + "---:|" * len(args.min_confidence))
            first = reports[args.min_confidence[0]]
            for tag, sc in first.per_da.items():
                cells = [
                    f"{round(r.per_da[tag]['accuracy'] * sc['n'])}/{int(sc['n'])}"
                    for r in reports.values()
                ]
                print(f"| {tag} | " + " | ".join(cells) + " |")
            if args.show_errors:
                print()
                for x in first.lines:
                    if not x["intent_ok"]:
                        print(
                            f"- {x['text']!r} after {x['after']}: gold {x['gold_da']} "
                            f"{x['gold_action']}, got {x['da']} {x['action']} ot={x['ot']} "
                            f"l={x['l']} {x['problem'] or ''}"
                        )


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--trials", type=int, nargs="+", default=[100, 500])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, default=None, help="write each run's report here")
    p.add_argument("--tsv", type=Path, nargs="+", default=None, help="annotated ELD files")
    p.add_argument("--context", nargs="+", default=["none", "previous_hel"])
    p.add_argument("--min-confidence", type=float, nargs="+", default=[0.0])
    p.add_argument("--override", nargs="*", default=[], help="Hydra overrides, e.g. seed=1")
    p.add_argument(
        "--corpus-context", default="none", help="perception.da.context of the corpus table"
    )
    p.add_argument("--show-errors", action="store_true", help="list the wrong lines")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    if args.tsv:
        files_table(args)
    else:
        corpus_table(args)


if __name__ == "__main__":
    main()
