"""Measuring and tuning the recogniser on synthetic voices (``bench/speech_accuracy.py``).

**Sentences.** The LM is trained on the ELD utterances of one synthetic corpus (seed
``train_seed``); the evaluation sentences are the distinct ELD utterances of another corpus
(``test_seed``) that are *not* among the LM's training sentences, each with what HEL did just
before (its :class:`~findrl.perception.rescoring.Expect`). :func:`split_sentences` splits them,
seeded, into a tuning part and a test part: tuning never sees the test part.

**Serious errors** (SSRE, as :mod:`findrl.interaction.study` counts them for an input):
the recognised words differ from the spoken ones *and* the action extractor finds another
(action, O_T, L) in them than in the spoken words, or the yes/no polarity differs (the words
of an affirmation or a negation).

**Tuning** (:func:`tune`) picks the dither level, pocketsphinx's language weight and the
rescoring weights by
word accuracy on the tuning sentences, clean and with noise, spoken by the tuning voices:
:func:`~findrl.perception.voices.check_tuning_voices` refuses the held-out voice.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
from findrl.perception.action_extractor import ActionExtractor
from findrl.perception.language_model import corpus_sentences, words
from findrl.perception.phonetic import tokenize
from findrl.perception.recognition import SpeechConfig, SpeechRecognizer, WordErrors, word_errors
from findrl.perception.rescoring import YES_NO_WORDS, Expect, RescoreConfig, Rescorer, expectation
from findrl.perception.voices import (
    NoiseKind,
    Voice,
    add_noise,
    check_tuning_voices,
    synthesize,
)
from findrl.task import FindTask, Speaker
from findrl.utils.cache import cache_path, load_or_build, source_digest

log = logging.getLogger(__name__)

#: The format of a cached rendering (:func:`render`: the rate, then the int16 samples as int32).
AUDIO_CACHE_VERSION = 1
#: The modules a rendering depends on: their source is part of its cache key.
AUDIO_MODULES: tuple[str, ...] = ("findrl.perception.voices",)

NO_WORDS = frozenset({"no", "nope", "nah", "not", "isn't", "wrong"})

#: (words, decoder score) hypotheses of one utterance, the decoder's best first.
NBest = list[tuple[tuple[str, ...], float]]


@dataclass(frozen=True)
class Sentence:
    text: str
    expect: Expect


def eval_sentences(
    task: FindTask, train_trials: int, train_seed: int, n: int, test_seed: int
) -> tuple[list[Sentence], list]:
    """``n`` distinct ELD sentences of a ``test_seed`` corpus that the LM's corpus
    (``train_trials`` trials of ``train_seed``, returned too) does not have."""
    train = generate_corpus(task, SyntheticCorpusConfig(n_trials=train_trials, seed=train_seed))
    seen = set(corpus_sentences(train))
    out: dict[str, Sentence] = {}
    trials = 50
    while len(out) < n:
        if trials > 20_000:
            raise ValueError(
                f"only {len(out)} unseen ELD sentences in {trials} trials; asked for n = {n}"
            )
        out = {}
        for t in generate_corpus(task, SyntheticCorpusConfig(n_trials=trials, seed=test_seed)):
            last_hel: str | None = None
            for m in t.moves:
                if m.speaker == Speaker.HEL:
                    last_hel = m.action
                elif m.text.strip() and words(m.text) and m.text not in seen:
                    out.setdefault(m.text, Sentence(m.text, expectation(last_hel)))
        trials *= 2
    return list(out.values())[:n], train


def split_sentences(
    sentences: Sequence[Sentence], n_tune: int, seed: int
) -> tuple[list[Sentence], list[Sentence]]:
    """A seeded split into ``n_tune`` tuning sentences and the rest (the test part)."""
    if not 0 <= n_tune <= len(sentences):
        raise ValueError(f"n_tune = {n_tune}: expected 0 to {len(sentences)}")
    order = np.random.default_rng(seed).permutation(len(sentences))
    tune_idx = set(order[:n_tune].tolist())
    tune = [s for i, s in enumerate(sentences) if i in tune_idx]
    test = [s for i, s in enumerate(sentences) if i not in tune_idx]
    return tune, test


def render(
    voice: Voice, sentences: Sequence[Sentence], cache_dir: Path | None = None
) -> list[tuple[np.ndarray, int]]:
    """Each sentence spoken by ``voice``; kept as ``.npy`` in ``cache_dir`` where given (keyed
    by the voice, the text and the source of :data:`AUDIO_MODULES`: :mod:`findrl.utils.cache`)."""
    if cache_dir is None:
        return [synthesize(voice, s.text) for s in sentences]
    depends_on = {"code": source_digest(AUDIO_MODULES)}
    out = []
    for s in sentences:
        path = cache_path(
            "audio",
            {"voice": voice.spec, "text": s.text},
            version=AUDIO_CACHE_VERSION,
            depends_on=depends_on,
            suffix=".npy",
            root=cache_dir,
        )
        out.append(
            load_or_build(
                path,
                load=_load_audio,
                build=lambda s=s: synthesize(voice, s.text),
                save=_save_audio,
            )
        )
    return out


def _load_audio(path: Path) -> tuple[np.ndarray, int]:
    arr = np.load(path)
    return arr[1:].astype(np.int16), int(arr[0])


def _save_audio(audio: tuple[np.ndarray, int], path: Path) -> None:
    x, rate = audio
    np.save(path, np.concatenate([[rate], x.astype(np.int32)]))


def with_noise(
    audio: Sequence[tuple[np.ndarray, int]],
    snr: float | None,
    seed: int,
    kind: NoiseKind = NoiseKind.white,
    sources: Sequence[np.ndarray] = (),
) -> list[tuple[np.ndarray, int]]:
    """``audio`` with noise at ``snr`` dB (``None``: as is); utterance ``i`` uses seed + i."""
    if snr is None:
        return list(audio)
    return [(add_noise(x, snr, seed + i, kind, sources), r) for i, (x, r) in enumerate(audio)]


def polarity(tokens: Sequence[str]) -> str | None:
    if any(t in NO_WORDS for t in tokens):
        return "no"
    if any(t in YES_NO_WORDS for t in tokens):
        return "yes"
    return None


def serious_error(extractor: ActionExtractor, reference: str, heard: Sequence[str]) -> bool:
    """The module docstring's SSRE of one utterance."""
    ref, hyp = tokenize(reference), tokenize(" ".join(heard))
    if ref == hyp:
        return False
    a, b = extractor.extract(" ".join(ref)), extractor.extract(" ".join(hyp))
    return (a.action, a.ot, a.l) != (b.action, b.ot, b.l) or polarity(ref) != polarity(hyp)


@dataclass(frozen=True)
class Score:
    errors: WordErrors
    ssre: int
    utterances: int

    @property
    def word_accuracy(self) -> float:
        return self.errors.word_accuracy

    @property
    def ssre_rate(self) -> float:
        return self.ssre / self.utterances if self.utterances else 0.0


def score(
    extractor: ActionExtractor, sentences: Sequence[Sentence], heard: Sequence[Sequence[str]]
) -> Score:
    total = WordErrors()
    ssre = 0
    for s, h in zip(sentences, heard, strict=True):
        total += word_errors(s.text, list(h))
        ssre += serious_error(extractor, s.text, h)
    return Score(total, ssre, len(sentences))


def decode(rec: SpeechRecognizer, audio: Sequence[tuple[np.ndarray, int]]) -> list[NBest]:
    return [rec.nbest(x, rate) for x, rate in audio]


def choose(rescorer: Rescorer, nbests: Sequence[NBest], sentences: Sequence[Sentence]):
    """The rescored words of each utterance (``n_best = 1``: the decoder's best)."""
    if rescorer.config.n_best == 1:
        return [rescorer.correct(nb[0][0]) if nb else () for nb in nbests]
    return [rescorer.choose(nb, s.expect) for nb, s in zip(nbests, sentences, strict=True)]


@dataclass(frozen=True)
class TuneResult:
    dither: float
    lw: float
    rescore: RescoreConfig
    #: (dither, lw, lexicon_weight, context_weight, word accuracy, SSRE rate) per grid point.
    table: tuple[tuple[float, float, float, float, float, float], ...]


def tune(
    task: FindTask,
    train: Sequence,
    sentences: Sequence[Sentence],
    voices: Sequence[Voice],
    *,
    dithers: Sequence[float] = (8.0, 16.0, 32.0),
    lws: Sequence[float] = (4.0, 6.5),
    lexicon_weights: Sequence[float] = (0.0, 0.25),
    context_weights: Sequence[float] = (0.0, 0.03, 0.1, 0.3),
    n_best: int = 10,
    snrs: Sequence[float | None] = (None, 20.0),
    noise_seed: int = 0,
    base: SpeechConfig | None = None,
    lexicon=None,
    cache_dir: Path | None = None,
) -> TuneResult:
    """The dither, LM weight and rescoring weights with the best mean word accuracy over ``voices``
    (never the held-out voice: :class:`~findrl.perception.voices.VoiceError`) and ``snrs``
    on ``sentences`` (the tuning part); ties go to the earlier grid point."""
    voices = check_tuning_voices(voices)
    base = base or SpeechConfig()
    extractor = ActionExtractor(task, lexicon)
    audio = {v: render(v, sentences, cache_dir) for v in voices}
    conds = [(v, snr) for v in voices for snr in snrs]
    table = []
    best: tuple[float, float, float, float, RescoreConfig] | None = None
    for dither, lw in itertools.product(dithers, lws):
        # context_weight > 0 builds the context models; each grid point weighs them itself.
        cfg = replace(base, dither=dither, lw=lw, n_best=n_best, context_weight=1.0)
        rec = SpeechRecognizer(task, trials=train, config=cfg, lexicon=lexicon)
        nb = {(v, snr): decode(rec, with_noise(audio[v], snr, noise_seed)) for v, snr in conds}
        for lex_w, ctx_w in itertools.product(lexicon_weights, context_weights):
            rcfg = RescoreConfig(n_best, lexicon_weight=lex_w, context_weight=ctx_w)
            rs = Rescorer(task, rcfg, lexicon, rec.rescorer.contexts)
            scores = [score(extractor, sentences, choose(rs, nb[c], sentences)) for c in conds]
            acc = float(np.mean([s.word_accuracy for s in scores]))
            ssre = float(np.mean([s.ssre_rate for s in scores]))
            table.append((dither, lw, lex_w, ctx_w, acc, ssre))
            log.info("tune dither=%s lw=%s lexicon=%s context=%s: acc %.3f ssre %.3f", dither,
                     lw, lex_w, ctx_w, acc, ssre)  # fmt: skip
            if best is None or (acc, -ssre) > (best[0], -best[1]):
                best = (acc, ssre, dither, lw, rcfg)
    assert best is not None
    return TuneResult(best[2], best[3], best[4], tuple(table))
