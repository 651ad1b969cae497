"""Word and sentence accuracy of the offline recogniser on corpus sentences spoken by espeak-ng.

N distinct ELD utterances of a held-out synthetic corpus (another seed than the LM's training
corpus) are spoken by espeak-ng (``espeak-ng -w``) in a few voices and rates, and recognised
with the task n-gram LM, the task JSGF grammar and pocketsphinx's generic en-us LM. Word
accuracy is 1 - WER (substitutions, deletions and insertions over reference words); sentence
accuracy counts exact matches. The real-time factor (decode time / audio time) is the median
over ``--repeats`` passes. Prints a markdown table.

    python bench/speech_accuracy.py [--n 100] [--train-trials 300] [--repeats 3]
        [--voices en-us,en-us+klatt,en-us+f2] [--rates 150,175]
        [--models task,task_absolute,task_bigram,grammar,generic]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import torch

from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.perception.language_model import corpus_sentences, words
from findrl.perception.speech import (
    SpeechConfig,
    SpeechRecognizer,
    WordErrors,
    read_wav,
    word_errors,
)
from findrl.task import load_task


def held_out_sentences(task, n: int, seed: int) -> list[str]:
    """``n`` distinct ELD utterances with at least one scored word, in corpus order."""
    out: dict[str, None] = {}
    trials = 50
    while len(out) < n:
        corpus = generate_corpus(task, SyntheticCorpusConfig(n_trials=trials, seed=seed))
        out = dict.fromkeys(s for s in corpus_sentences(corpus) if words(s))
        trials *= 2
    return list(out)[:n]


def speak(sentences: list[str], voice: str, rate: int, folder: Path) -> list[Path]:
    paths = []
    for i, s in enumerate(sentences):
        p = folder / f"{voice.replace('/', '_')}-{rate}-{i:03d}.wav"
        subprocess.run(["espeak-ng", "-v", voice, "-s", str(rate), "-w", str(p), s], check=True)
        paths.append(p)
    return paths


def evaluate(
    rec: SpeechRecognizer, sentences: list[str], paths: list[Path], repeats: int
) -> tuple[WordErrors, float]:
    audio = [read_wav(p) for p in paths]
    seconds = sum(x.size / rate for x, rate in audio)
    rtfs, total = [], WordErrors()
    for r in range(repeats):
        t0 = time.perf_counter()
        hyps = [rec.transcribe_pcm(x, rate) for x, rate in audio]
        rtfs.append((time.perf_counter() - t0) / seconds)
        if r == 0:
            for ref, hyp in zip(sentences, hyps, strict=True):
                total += word_errors(ref, hyp.words)
    return total, statistics.median(rtfs)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=100, help="held-out sentences")
    p.add_argument("--train-trials", type=int, default=300, help="LM training corpus size")
    p.add_argument("--train-seed", type=int, default=0)
    p.add_argument("--test-seed", type=int, default=12345)
    p.add_argument("--repeats", type=int, default=3, help="decode passes for the RTF median")
    p.add_argument("--voices", default="en-us,en-us+klatt,en-us+f2")
    p.add_argument("--rates", default="150,175")
    p.add_argument("--models", default="task,grammar,generic")
    p.add_argument("--task", default="find_study")
    args = p.parse_args()
    torch.set_num_threads(1)
    task = load_task(args.task)
    train = generate_corpus(
        task, SyntheticCorpusConfig(n_trials=args.train_trials, seed=args.train_seed)
    )
    sentences = held_out_sentences(task, args.n, args.test_seed)
    n_words = sum(len(words(s)) for s in sentences)
    configs = {
        "task": SpeechConfig(),
        "task_absolute": SpeechConfig(smoothing="absolute"),
        "task_bigram": SpeechConfig(lm_order=2),
        "grammar": SpeechConfig(language_model="grammar"),
        "generic": SpeechConfig(language_model="generic"),
    }
    unknown = sorted(set(args.models.split(",")) - set(configs))
    if unknown:
        p.error(f"--models: unknown {', '.join(unknown)}; allowed: {', '.join(configs)}")
    recs = {
        m: SpeechRecognizer(task, trials=train, config=configs[m]) for m in args.models.split(",")
    }
    print(
        f"task={args.task} LM corpus: {args.train_trials} trials (seed {args.train_seed}), "
        f"test: {len(sentences)} ELD sentences, {n_words} words (seed {args.test_seed}), "
        f"RTF median of {args.repeats}"
    )
    print()
    print("| LM | voice | rate (wpm) | word acc | sentence acc | S | D | I | RTF |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="findrl-bench-speech-") as tmp:
        for voice in args.voices.split(","):
            for rate in map(int, args.rates.split(",")):
                paths = speak(sentences, voice, rate, Path(tmp))
                for name, rec in recs.items():
                    e, rtf = evaluate(rec, sentences, paths, args.repeats)
                    print(
                        f"| {name} | {voice} | {rate} | {e.word_accuracy:.3f} | "
                        f"{e.sentence_accuracy:.3f} | {e.substitutions} | {e.deletions} | "
                        f"{e.insertions} | {rtf:.3f} |",
                        flush=True,
                    )


if __name__ == "__main__":
    main()
