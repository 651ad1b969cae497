"""Word accuracy and SSRE of the offline recogniser per synthetic voice, clean and in noise,
before and after the tuned LM weight and N-best rescoring.

The LM is trained on the ELD utterances of a synthetic corpus (``--train-seed``); the
evaluation sentences are distinct ELD utterances of another corpus (``--test-seed``) that the
LM's corpus does not have, split (seeded, ``--split-seed``) into ``--n-tune`` tuning sentences
and the test sentences. Each voice of :data:`findrl.perception.voices.VOICE_SET` speaks the
test sentences; the held-out voice (flite ``slt``, marked) is never used to tune anything.
"before" is the decoder as session 2 left it (no dither, pocketsphinx's default language
weight and word insertion penalty, no pronunciation addenda, no warping, its 1-best); "after"
the :class:`~findrl.perception.recognition.SpeechConfig` defaults (the
tuned dither, LM weight and word insertion penalty, the pronunciation addenda, frequency warping
over 0.85 and 1.0, N-best rescoring with the task lexicon and HEL's last action as context where
tuning kept it). Noise (``--noise`` white or
babble, made from the tuning sentences spoken by the other voices) is mixed at ``--snr`` dB,
seeded. SSRE as :mod:`findrl.perception.speech_eval` defines it. ``--tune`` first reruns the
tuning on the tuning voices and sentences and prints its table (and then uses its result for
"after"). Prints markdown tables.

    python bench/speech_accuracy.py [--n 100] [--n-tune 30] [--snr 20] [--noise white]
        [--tune] [--voices espeak:en-us,flite:slt,...] [--dither 32]
        [--warp-factors 1.0 (no warping) --warp-choice score|consensus]
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import torch

from findrl.perception.action_extractor import ActionExtractor
from findrl.perception.language_model import words
from findrl.perception.phonetic import PhoneticLexicon, corpus_vocabulary
from findrl.perception.recognition import SpeechConfig, SpeechRecognizer, WarpChoice
from findrl.perception.speech_eval import (
    choose,
    decode,
    eval_sentences,
    render,
    score,
    split_sentences,
    tune,
    with_noise,
)
from findrl.perception.voices import HELD_OUT, TUNING_VOICES, VOICE_SET, NoiseKind, Voice
from findrl.task import load_task
from findrl.utils.cache import cache_dir


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=100, help="evaluation sentences (tuning + test)")
    p.add_argument("--n-tune", type=int, default=30, help="of them, tuning sentences")
    p.add_argument("--test-limit", type=int, default=None, help="use the first K test sentences")
    p.add_argument("--train-trials", type=int, default=300, help="LM training corpus size")
    p.add_argument("--train-seed", type=int, default=0)
    p.add_argument("--test-seed", type=int, default=12345)
    p.add_argument("--split-seed", type=int, default=0)
    p.add_argument("--snr", type=float, default=20.0, help="noise level, dB")
    p.add_argument("--noise", default="white", choices=[str(k) for k in NoiseKind])
    p.add_argument("--noise-seed", type=int, default=0)
    p.add_argument("--voices", default=",".join(v.spec for v in VOICE_SET))
    p.add_argument("--tune", action="store_true", help="rerun the tuning first and use it")
    p.add_argument(
        "--dither", type=float, default=None, help="the after decoder's dither (default: config)"
    )
    p.add_argument(
        "--warp-factors",
        default=None,
        help="the after decoder's warp factors, comma-separated (default: config; 1.0: none)",
    )
    p.add_argument("--warp-choice", default=None, choices=[str(c) for c in WarpChoice])
    p.add_argument("--task", default="find_study")
    p.add_argument("--cache", default=None, help="folder for rendered speech (default: temp)")
    args = p.parse_args()
    torch.set_num_threads(1)
    logging.basicConfig(level=logging.WARNING)
    task = load_task(args.task)
    voices = [Voice.parse(v) for v in args.voices.split(",")]
    sentences, train = eval_sentences(
        task, args.train_trials, args.train_seed, args.n, args.test_seed
    )
    tune_part, test = split_sentences(sentences, args.n_tune, args.split_seed)
    test = test[: args.test_limit]
    lexicon = PhoneticLexicon.cached(
        task, cache_dir() / "lexicons", vocabulary=corpus_vocabulary(train, task)
    )
    extractor = ActionExtractor(task, lexicon)
    after_cfg = SpeechConfig()
    if args.dither is not None:
        after_cfg = replace(after_cfg, dither=args.dither)
    if args.warp_factors is not None:
        factors = tuple(float(w) for w in args.warp_factors.split(","))
        after_cfg = replace(after_cfg, warp_factors=factors)
    if args.warp_choice is not None:
        after_cfg = replace(after_cfg, warp_choice=WarpChoice(args.warp_choice))
    n_words = sum(len(words(s.text)) for s in test)
    with tempfile.TemporaryDirectory(prefix="findrl-bench-speech-") as tmp:
        cache = Path(args.cache) if args.cache else Path(tmp)
        if args.tune:
            t0 = time.perf_counter()
            result = tune(task, train, tune_part, TUNING_VOICES, snrs=(None, args.snr),
                          noise_seed=args.noise_seed, lexicon=lexicon, cache_dir=cache)  # fmt: skip
            print(
                f"Tuning: {len(tune_part)} sentences x {len(TUNING_VOICES)} tuning voices, "
                f"clean and {args.snr:g} dB white noise ({time.perf_counter() - t0:.0f} s); "
                f"mean word accuracy and SSRE rate"
            )
            print()
            print("| dither | lw | lexicon weight | context weight | word acc | SSRE |")
            print("|---|---|---|---|---|---|")
            for dither, lw, lex_w, ctx_w, acc, ssre in result.table:
                print(f"| {dither:g} | {lw:g} | {lex_w:g} | {ctx_w:g} | {acc:.3f} | {ssre:.3f} |")
            print(f"\nchosen: dither {result.dither:g}, lw {result.lw:g}, {result.rescore}\n")
            after_cfg = replace(
                after_cfg,
                dither=result.dither,
                lw=result.lw,
                n_best=result.rescore.n_best,
                lexicon_weight=result.rescore.lexicon_weight,
                context_weight=result.rescore.context_weight,
            )
        before_cfg = replace(
            after_cfg,
            dither=0.0,
            lw=None,
            wip=None,
            pronunciation_addenda=None,
            warp_factors=(1.0,),
            n_best=1,
            lexicon_weight=0.0,
            context_weight=0.0,
        )
        before = SpeechRecognizer(task, trials=train, config=before_cfg)  # no correction
        after = SpeechRecognizer(task, trials=train, config=after_cfg, lexicon=lexicon)
        print(
            f"task={args.task} LM corpus: {args.train_trials} trials (seed {args.train_seed}); "
            f"test: {len(test)} unseen ELD sentences, {n_words} words (seed {args.test_seed}, "
            f"split seed {args.split_seed}); noise: {args.noise} at {args.snr:g} dB (seed "
            f"{args.noise_seed}); before: no dither, lw and wip default, no addenda, 1-best; "
            f"after: dither {after_cfg.dither:g}, lw {after_cfg.lw}, wip {after_cfg.wip}, "
            f"addenda {after_cfg.pronunciation_addenda}, warp factors "
            f"{','.join(f'{w:g}' for w in after_cfg.warp_factors)} ({after_cfg.warp_choice}), "
            f"{after_cfg.n_best}-best, lexicon weight {after_cfg.lexicon_weight}, context "
            f"weight {after_cfg.context_weight}"
        )
        print()
        print("| voice | held out | noise | word acc before | word acc after | SSRE before | "
              "SSRE after |")  # fmt: skip
        print("|---|---|---|---|---|---|---|")
        clean = {v: render(v, test, cache) for v in voices}
        for v in voices:
            sources = []
            if args.noise == NoiseKind.babble:
                for o in VOICE_SET:
                    if o != v:
                        sources += [x for x, _ in render(o, tune_part, cache)]
            conds = [("clean", clean[v]), (f"{args.snr:g} dB", with_noise(
                clean[v], args.snr, args.noise_seed, NoiseKind(args.noise), sources))]  # fmt: skip
            for label, audio in conds:
                b = score(extractor, test, choose(before.rescorer, decode(before, audio), test))
                a = score(extractor, test, choose(after.rescorer, decode(after, audio), test))
                held = (
                    "**held out**" if (v.engine, v.name) == (HELD_OUT.engine, HELD_OUT.name) else ""
                )
                print(
                    f"| {v.spec} | {held} | {label} | {b.word_accuracy:.3f} | "
                    f"{a.word_accuracy:.3f} | {b.ssre_rate:.3f} | {a.ssre_rate:.3f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
