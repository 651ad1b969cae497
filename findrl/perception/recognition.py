"""Offline speech-to-text for the robot (paper §5.1 used a cloud recogniser; findrl does not).

:class:`SpeechRecognizer` decodes 16 kHz mono speech with pocketsphinx's shipped en-us acoustic
model and a task language model (:mod:`findrl.perception.language_model`: an n-gram model
trained on the corpus' utterances plus every task word), a JSGF grammar of the corpus'
sentences, or pocketsphinx's generic en-us LM. It reads WAV files (validated: RIFF/WAVE, 16-bit
PCM, not empty; stereo is downmixed, other rates are resampled), raw samples, and, where
PortAudio and an input device exist, a microphone. The n-gram model is the default: on unseen
corpus sentences spoken by espeak-ng it beats both the generic LM and the grammar (see
``bench/speech_accuracy.py``).

Before decoding, a seeded Gaussian dither (``dither``, 32 steps) is added: synthetic speech
and the silence padding are exact zeros, which throws pocketsphinx's noise and mean estimates
off (espeak-ng's plain en-us lost its first words). With ``n_best > 1`` the decoder's N-best
list is rescored with the task's lexicon and the dialogue context
(:mod:`findrl.perception.rescoring`); the dither, the language weight (4) and the rescoring
weights were tuned on the tuning voices of :mod:`findrl.perception.voices` only
(:mod:`findrl.perception.speech_eval`), and rescoring, which lowered tuning accuracy at every
weight tried, is off by default. The dictionary adds hand-written variants of discourse words
(``pronunciation_addenda``: "yeah" as Y EH, "mm-hmm" as M HH M) and the word insertion
penalty is 0.3, and each utterance is decoded once per frequency-warp factor (0.85 and 1.0,
the best decoder score kept: twice the decoding time) (session 7, chosen on the dev user
studies' WAVs and the bench's tuning sentences, never on the held-out voice; see
:class:`SpeechConfig`).

Channels share one interface, ``listen() -> Transcript``, so a session can swap speech for
typed text (:class:`TextChannel`), WAV files (:class:`WavChannel`) or a microphone
(:class:`MicrophoneChannel`). Recognising nothing gives an empty transcript (the session asks
again), never an exception.

Example::

    >>> from findrl.task import load_task
    >>> task = load_task("find_study")
    >>> TextChannel(["Bring me the red mug, please."]).listen().words
    ('bring', 'me', 'the', 'red', 'mug', 'please')
    >>> rec = SpeechRecognizer(task, sentences=["I need my red cup."])  # doctest: +SKIP
    >>> rec.transcribe_wav("red_cup.wav").text  # doctest: +SKIP
    'i need my red cup'
"""

from __future__ import annotations

import contextlib
import enum
import logging
import math
import struct
import tempfile
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from findrl.perception.language_model import (
    SMOOTHINGS,
    LanguageModelError,
    PronunciationDict,
    Smoothing,
    build_jsgf,
    build_language_model,
    corpus_sentences,
    pocketsphinx_model_path,
    read_addenda,
    task_phrases,
    words,
)
from findrl.perception.phonetic import PhoneticLexicon
from findrl.perception.rescoring import Expect, RescoreConfig, Rescorer, context_models
from findrl.task import FindTask, Speaker
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger(__name__)

#: The rate the en-us acoustic model was trained at; all audio is resampled to it.
DECODER_RATE = 16000
#: Rates pocketsphinx's voice-activity detector supports exactly (microphone capture).
CAPTURE_RATES = (8000, 16000, 32000, 48000)


# StrEnums rather than Literals: Hydra's structured configs take them (and they equal their
# strings, so ``channel == "text"`` holds).
class ChannelKind(enum.StrEnum):
    text = "text"
    wav = "wav"
    microphone = "microphone"


class LanguageModelKind(enum.StrEnum):
    task = "task"
    grammar = "grammar"
    generic = "generic"


class WarpType(enum.StrEnum):
    """pocketsphinx's frequency-warping functions (``-warp_type``), each with one factor
    (``-warp_params``): ``inverse_linear`` maps frequency f to f / factor; ``piecewise_linear``
    to f * factor below a cut-off and linearly to the Nyquist frequency above it."""

    inverse_linear = "inverse_linear"
    piecewise_linear = "piecewise_linear"


CHANNELS: tuple[ChannelKind, ...] = tuple(ChannelKind)
LANGUAGE_MODELS: tuple[LanguageModelKind, ...] = tuple(LanguageModelKind)


class WarpChoice(enum.StrEnum):
    """Which warp factor's hypothesis is kept: ``score``, the best decoder path score (as
    VTLN picks a speaker's warp by likelihood; the scores of different warps include no
    Jacobian, so they favour some factors), or ``consensus``, the hypothesis closest to the
    others (the least total word edit distance to the other factors' hypotheses; ties go to
    the unwarped decode, then to the better score): a sentence-level vote (ROVER-like)."""

    score = "score"
    consensus = "consensus"


WARP_TYPES: tuple[WarpType, ...] = tuple(WarpType)
WARP_CHOICES: tuple[WarpChoice, ...] = tuple(WarpChoice)
#: Bounds of a warp factor (vocal-tract lengths of adults and children are within them).
WARP_RANGE = (0.7, 1.3)


class AudioError(ValueError):
    """Audio cannot be used: the message names the source, what is wrong and what is allowed."""

    def __init__(self, source: str | Path, problem: str, allowed: str) -> None:
        self.source, self.problem, self.allowed = str(source), problem, allowed
        super().__init__(f"{source}: {problem}; allowed: {allowed}")


@dataclass(frozen=True)
class Transcript:
    """What a channel heard: the text, its words and, for speech, the decoder's measures.

    ``confidence`` is the hypothesis' posterior probability in [0, 1] (pocketsphinx's lattice
    posterior) and ``score`` the decoder's best path score (pocketsphinx's log domain, base
    1.0001; higher is better); both are ``None`` for typed text and when nothing was heard.
    Typed text has confidence 1.
    """

    text: str
    words: tuple[str, ...]
    channel: ChannelKind
    confidence: float | None = None
    score: float | None = None
    duration_s: float | None = None

    @property
    def empty(self) -> bool:
        return not self.words

    @classmethod
    def nothing(cls, channel: ChannelKind, duration_s: float | None = None) -> Transcript:
        return cls("", (), channel, None, None, duration_s)


@dataclass
class SpeechConfig:
    """The speech channel (the ``perception.speech`` config group's knobs)."""

    #: What the robot listens to: typed text, WAV files or a microphone.
    channel: ChannelKind = ChannelKind.text
    #: The decoder's language: the task n-gram LM, a JSGF grammar of the corpus' sentences, or
    #: pocketsphinx's generic en-us LM.
    language_model: LanguageModelKind = LanguageModelKind.task
    lm_order: int = 3
    smoothing: Smoothing = Smoothing.witten_bell
    #: Whose corpus utterances train the LM (ELD's: the person the robot listens to).
    speakers: tuple[str, ...] = ("ELD",)
    #: More sentences for the LM (e.g. a deployment's own phrasing).
    extra_sentences: tuple[str, ...] = ()
    #: How often the one-phrase-per-task-word list is added to the LM's training text.
    task_phrase_weight: int = 1
    #: The DA classifier's hand-written ELD phrases (:mod:`findrl.perception.da_phrases`:
    #: ``builtin``, a YAML path, or null) added, each distinct text once, to the LM's training
    #: text: the recogniser can then say the wordings perception understands beyond the corpus
    #: grammar ("hang on", "and", "it'll be"). Measured (session 5): on the hand-written dev
    #: set (whose lines the phrases' writer had read) word accuracy 0.60 -> 0.76 (espeak en-us),
    #: 0.63 -> 0.80 (en-us+f2), 0.74 -> 0.89 (flite kal16); on the 645 utterances of two user
    #: studies (personas mixed, paired: the same WAV files) 0.837 -> 0.874 pooled, the
    #: held-out flite slt 0.805 -> 0.917, but espeak en-us 0.817 -> 0.807 (its grammar
    #: sentences lose a little: 0.95 -> 0.86 on test_speech's 14).
    lm_phrases: str | None = "builtin"
    #: Fillings of each phrase with placeholders (seeded with 0, as the classifier's).
    lm_phrase_fills: int = 3
    #: Hand-written pronunciation variants of discourse words ("yeah" Y EH, "mm-hmm" M HH M;
    #: :func:`~findrl.perception.language_model.read_addenda`): ``builtin`` (the shipped
    #: ``findrl/data/pronunciation_addenda.dict``, which says what it was measured on), a file
    #: of ``WORD PH1 PH2 ...`` lines, or null (the dictionaries alone).
    pronunciation_addenda: str | None = "builtin"
    #: Where the LM, dictionary and grammar files go (``None``: a temporary folder).
    model_dir: str | None = None
    #: Silence added before and after each utterance, seconds: the decoder's silence model and
    #: cepstral mean settle on it (recordings cut tight to the speech lose their first word).
    pad_silence_s: float = 0.3
    #: Gaussian dither added to every sample (standard deviation in 16-bit steps; 0: none),
    #: from a generator seeded with ``dither_seed`` per utterance (the same audio always
    #: decodes the same). Synthetic speech and the padding are digital silence (exact zeros)
    #: between words, which throws pocketsphinx's noise and mean estimates off: espeak-ng's
    #: en-us lost its first words (word accuracy 0.57 -> 0.84 on 20 tuning sentences).
    #: 32 (session 6; 16 before), measured on the tuning voices only, at the study's 150 wpm:
    #: on bench/speech_accuracy.py's 30 tuning sentences word accuracy 0.869 -> 0.879 clean
    #: (espeak en-us 0.833 -> 0.872) and 0.719 -> 0.749 in 20 dB babble; on the 258 inputs of
    #: a wav user study of another seed (study.seed=1000, flite slt left out) 0.874 -> 0.876,
    #: SSRE 5% -> 3%, polarity flips 6 -> 3 (espeak en-us's, "not that one" heard as "go to
    #: that one", 4 -> 1).
    dither: float = 32.0
    dither_seed: int = 0
    #: Frequency warping (vocal-tract length normalisation: speaker normalisation): each
    #: utterance is decoded once per factor of ``warp_factors`` (pocketsphinx's
    #: ``-warp_type`` and ``-warp_params``; the language model is loaded once, only the
    #: front end is re-initialised) and the hypothesis with the best decoder path score is
    #: kept, as VTLN picks a speaker's warp by likelihood. ``[1.0]``: no warping, one decode
    #: (the decoder as it was before). Each factor costs one more decode per utterance.
    #: Session 6 left it off: on the same study inputs (dither 32) the best decoder score of
    #: [0.85, 1.0] raised word accuracy 0.874 -> 0.889 (espeak en-us 0.827 -> 0.863, SSRE
    #: 0.039 -> 0.023), but on the bench's tuning sentences it lowered it (0.879 -> 0.871),
    #: and ``consensus`` of 3 to 5 factors gained at most 0.005 there. On (session 7) with
    #: ``wip`` 0.3 and the pronunciation addenda, where [0.85, 1.0] by ``score`` no longer
    #: costs the tuning sentences (30 tuning sentences x 4 tuning voices, clean, 20 dB white
    #: and babble: mean word accuracy 0.875 -> 0.876, SSRE 0.050 -> 0.058) and raised the dev
    #: user studies' (WAVs of study seeds 1000 and 2000 re-decoded, flite slt left out) espeak
    #: en-us 0.853 -> 0.871, en-us+f2 0.867 -> 0.886, flite awb 0.936 -> 0.947, flite kal16
    #: 0.933 -> 0.927. It doubles the decoding time.
    warp_type: WarpType = WarpType.inverse_linear
    warp_factors: tuple[float, ...] = (0.85, 1.0)
    warp_choice: WarpChoice = WarpChoice.score
    #: Audio with less speech than this (seconds, by the voice-activity detector) is not
    #: decoded: an empty transcript. The decoder, given only silence or hum, makes up a word.
    min_speech_s: float = 0.2
    #: pocketsphinx's beam widths and language weight (``None``: pocketsphinx's defaults, lw
    #: 6.5). lw 4 was tuned with the dither on the tuning voices (``speech_eval.tune``).
    beam: float | None = None
    wbeam: float | None = None
    lw: float | None = 4.0
    #: pocketsphinx's word insertion penalty (``-wip``, a probability; ``None``: its default
    #: 0.65); smaller penalises each hypothesised word more. Note that ``-lw`` weighs the
    #: first (tree) pass only: pocketsphinx's later passes use ``-fwdflatlw`` (8.5) and
    #: ``-bestpathlw`` (9.5) whatever ``lw`` is. 0.3 (session 7) was chosen on the tuning data
    #: only (the dev user studies' WAVs of seeds 1000 and 2000 re-decoded, flite slt left out:
    #: insertions were a third of espeak-ng en-us's errors; with the pronunciation addenda,
    #: word accuracy en-us 0.846 -> 0.853, en-us+f2 0.859 -> 0.867, flite kal16 and awb
    #: unchanged; 0.1 gained nothing more on en-us).
    wip: float | None = 0.3
    #: N-best rescoring (:mod:`findrl.perception.rescoring`): how many of pocketsphinx's
    #: hypotheses to weigh (1: the decoder's best, no rescoring), and the weights of task
    #: words and of fitting the dialogue context. Tuned on the tuning voices only: every
    #: weight tried lowered word accuracy, so it is off by default.
    n_best: int = 1
    lexicon_weight: float = 0.0
    context_weight: float = 0.0
    # -- microphone --
    #: Capture rate of the microphone, Hz (resampled to 16 kHz for the decoder).
    sample_rate: int = 16000
    #: Record this long per ``listen()``; ``None`` records until ``silence_s`` of silence.
    listen_seconds: float | None = None
    silence_s: float = 0.8
    #: Voice-activity detector aggressiveness, 0 (loose) to 3 (strict).
    vad_mode: int = 1
    #: Give up waiting for speech after this long (an empty transcript: the session asks again).
    start_timeout_s: float = 8.0
    max_listen_s: float = 15.0
    #: sounddevice input device (index or name; ``None``: the default input).
    device: str | None = None

    def __post_init__(self) -> None:
        def bad(name: str, allowed: str) -> None:
            raise ValueError(
                f"speech.{name} = {getattr(self, name)!r}: not allowed; allowed: {allowed}"
            )

        if self.channel not in CHANNELS:
            bad("channel", ", ".join(CHANNELS))
        if self.language_model not in LANGUAGE_MODELS:
            bad("language_model", ", ".join(LANGUAGE_MODELS))
        if not isinstance(self.lm_order, int) or not 1 <= self.lm_order <= 5:
            bad("lm_order", "an integer from 1 to 5")
        if self.smoothing not in SMOOTHINGS:
            bad("smoothing", ", ".join(SMOOTHINGS))
        self.speakers = tuple(self.speakers)
        for s in self.speakers:
            if s not in tuple(Speaker):
                raise ValueError(f"speech.speakers contains {s!r}; allowed: {', '.join(Speaker)}")
        self.extra_sentences = tuple(self.extra_sentences)
        if not isinstance(self.task_phrase_weight, int) or self.task_phrase_weight < 0:
            bad("task_phrase_weight", "an integer >= 0")
        if self.lm_phrases is not None and (
            not isinstance(self.lm_phrases, str) or not self.lm_phrases.strip()
        ):
            bad("lm_phrases", "'builtin', a YAML file of DA phrases, or null")
        if not isinstance(self.lm_phrase_fills, int) or self.lm_phrase_fills < 1:
            bad("lm_phrase_fills", "an integer >= 1")
        if not 0.0 <= self.min_speech_s <= 5.0:
            bad("min_speech_s", "seconds from 0 (decode everything) to 5")
        if not 0.0 <= self.pad_silence_s <= 5.0:
            bad("pad_silence_s", "seconds from 0 to 5")
        if not 0.0 <= self.dither <= 1000.0:
            bad("dither", "a standard deviation from 0 (none) to 1000 sample steps")
        if self.warp_type not in WARP_TYPES:
            bad("warp_type", ", ".join(WARP_TYPES))
        if self.warp_choice not in WARP_CHOICES:
            bad("warp_choice", ", ".join(WARP_CHOICES))
        self.warp_factors = tuple(self.warp_factors)
        lo, hi = WARP_RANGE
        if (
            not self.warp_factors
            or len(set(self.warp_factors)) != len(self.warp_factors)
            or not all(
                isinstance(w, int | float) and not isinstance(w, bool) and lo <= w <= hi
                for w in self.warp_factors
            )
        ):
            bad("warp_factors", f"a non-empty list of distinct factors from {lo} to {hi}, "
                "e.g. [1.0] (no warping) or [0.9, 1.0]")  # fmt: skip
        for name in ("beam", "wbeam"):
            v = getattr(self, name)
            if v is not None and not 0.0 < v < 1.0:
                bad(name, "None or a probability in (0, 1), e.g. 1e-48")
        if self.lw is not None and not 0.0 < self.lw <= 50.0:
            bad("lw", "None or a language weight in (0, 50]")
        if self.wip is not None and not 0.0 < self.wip <= 1.0:
            bad("wip", "None or a word insertion probability in (0, 1], e.g. 0.3")
        addenda = self.pronunciation_addenda
        if addenda is not None and (not isinstance(addenda, str) or not addenda.strip()):
            bad("pronunciation_addenda", "'builtin', a file of 'WORD PH1 PH2 ...' lines, or null")
        if not isinstance(self.n_best, int) or not 1 <= self.n_best <= 100:
            bad("n_best", "an integer from 1 (no rescoring) to 100")
        for name in ("lexicon_weight", "context_weight"):
            if not 0.0 <= getattr(self, name) <= 100.0:
                bad(name, "a weight from 0 to 100")
        if self.sample_rate not in CAPTURE_RATES:
            bad("sample_rate", ", ".join(map(str, CAPTURE_RATES)))
        if self.listen_seconds is not None and not 0.0 < self.listen_seconds <= 120.0:
            bad("listen_seconds", "None (until silence) or seconds in (0, 120]")
        if not 0.1 <= self.silence_s <= 5.0:
            bad("silence_s", "seconds from 0.1 to 5")
        if self.vad_mode not in (0, 1, 2, 3):
            bad("vad_mode", "0, 1, 2, 3")
        if not self.start_timeout_s > 0:
            bad("start_timeout_s", "seconds > 0")
        if not self.max_listen_s > 0:
            bad("max_listen_s", "seconds > 0")


# ------------------------------------------------------------------------------------------
# Audio
# ------------------------------------------------------------------------------------------
#: Bounds of a usable recording: a header outside them is corrupt or not speech.
WAV_RATES = (8_000, 96_000)
WAV_MAX_CHANNELS = 8
#: The longest utterance read (a longer file is refused before its samples are decoded).
WAV_MAX_SECONDS = 120
_WAVE_ALLOWED = (
    f"a RIFF/WAVE file of 16-bit PCM samples, 1 to {WAV_MAX_CHANNELS} channels, "
    f"{WAV_RATES[0]:,} to {WAV_RATES[1]:,} Hz, at most {WAV_MAX_SECONDS} s"
)


def read_wav(path: str | Path) -> tuple[np.ndarray, int]:
    """Read a WAV file's samples as mono ``int16`` and its sample rate.

    Stereo (or more channels) is averaged to mono. Anything but 16-bit integer PCM (8-bit,
    24-bit, float, compressed), an empty data chunk, a file that is not RIFF/WAVE or cannot be
    read raises :class:`AudioError` naming the file.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise AudioError(path, f"cannot be read ({e.strerror or e})", _WAVE_ALLOWED) from e
    if len(raw) < 12 or raw[:4] != b"RIFF" or raw[8:12] != b"WAVE":
        head = raw[:12]
        raise AudioError(path, f"not a RIFF/WAVE file (starts with {head!r})", _WAVE_ALLOWED)
    fmt: tuple[int, int, int, int] | None = None
    data: bytes | None = None
    pos = 12
    while pos + 8 <= len(raw):
        cid, size = raw[pos : pos + 4], struct.unpack_from("<I", raw, pos + 4)[0]
        body = raw[pos + 8 : pos + 8 + size]
        if cid == b"fmt ":
            if len(body) < 16:
                raise AudioError(path, f"'fmt ' chunk of {len(body)} bytes", _WAVE_ALLOWED)
            tag, channels, rate, byte_rate, align, bits = struct.unpack_from("<HHIIHH", body)
            if tag == 0xFFFE and len(body) >= 40:  # WAVE_FORMAT_EXTENSIBLE: the real tag
                tag = struct.unpack_from("<H", body, 24)[0]
            fmt = (tag, channels, rate, bits)
            _check_header(path, channels, rate, byte_rate, align, bits, tag)
        elif cid == b"data":
            # Writers that stream (espeak-ng --stdout) leave the size at 0 or 0xFFFFFFFF.
            if size in (0, 0xFFFFFFFF):
                data = raw[pos + 8 :]
            elif len(body) < size:
                raise AudioError(
                    path,
                    f"the data chunk declares {size:,} bytes but the file holds {len(body):,}",
                    _WAVE_ALLOWED,
                )
            else:
                data = body
            break
        pos += 8 + size + (size & 1)
    if fmt is None:
        raise AudioError(path, "no 'fmt ' chunk", _WAVE_ALLOWED)
    tag, channels, rate, bits = fmt
    if tag != 1:
        kind = {3: "IEEE float", 6: "A-law", 7: "mu-law", 2: "ADPCM"}.get(tag, f"format {tag}")
        raise AudioError(path, f"{kind} samples, not integer PCM", _WAVE_ALLOWED)
    if bits != 16:
        raise AudioError(path, f"{bits}-bit PCM", _WAVE_ALLOWED)
    if not data:
        raise AudioError(path, "no audio: the data chunk is empty or missing", _WAVE_ALLOWED)
    frame = 2 * channels
    if len(data) // frame > WAV_MAX_SECONDS * rate:
        seconds = len(data) / frame / rate
        raise AudioError(path, f"{seconds:,.0f} s of audio", _WAVE_ALLOWED)
    samples = np.frombuffer(data[: len(data) // frame * frame], dtype="<i2")
    if samples.size == 0:
        raise AudioError(path, "no audio: less than one sample frame", _WAVE_ALLOWED)
    if channels > 1:
        samples = np.round(samples.reshape(-1, channels).mean(axis=1)).astype(np.int16)
    return samples.astype(np.int16, copy=False), rate


def _check_header(
    path: Path, channels: int, rate: int, byte_rate: int, align: int, bits: int, tag: int
) -> None:
    """The 'fmt ' chunk's numbers within bounds and consistent with each other (a header that
    lies about the rate would otherwise be decoded as noise, or take minutes to resample)."""
    if not 1 <= channels <= WAV_MAX_CHANNELS:
        raise AudioError(path, f"channels = {channels}", _WAVE_ALLOWED)
    if not WAV_RATES[0] <= rate <= WAV_RATES[1]:
        raise AudioError(path, f"sample rate = {rate:,} Hz", _WAVE_ALLOWED)
    if tag == 1 and bits == 16 and (align != 2 * channels or byte_rate != rate * align):
        raise AudioError(
            path,
            f"an inconsistent header: {rate:,} Hz x {channels} channel(s) x 2 bytes, but "
            f"block align {align} and byte rate {byte_rate:,}",
            _WAVE_ALLOWED,
        )


def resample(samples: np.ndarray, rate: int, target: int = DECODER_RATE) -> np.ndarray:
    """Resample ``samples`` from ``rate`` to ``target`` Hz, band-limited (FFT; numpy only).

    The spectrum is cut (downsampling: no aliasing) or zero-padded (upsampling) and
    transformed back; the result is ``int16``.

    >>> resample(np.zeros(22050, np.int16), 22050).shape
    (16000,)
    """
    x = np.asarray(samples)
    if x.ndim != 1:
        raise AudioError("samples", f"shape {x.shape}", "a 1-D array of mono samples")
    if rate < 1 or target < 1:
        raise AudioError("samples", f"rate {rate} -> {target} Hz", "positive sample rates")
    if rate == target or x.size == 0:
        return x.astype(np.int16)
    n, m = x.size, max(1, round(x.size * target / rate))
    spec = np.fft.rfft(x.astype(np.float64))
    out = np.zeros(m // 2 + 1, dtype=complex)
    k = min(spec.size, out.size)
    out[:k] = spec[:k]
    y = np.fft.irfft(out, m) * (m / n)
    return np.clip(np.round(y), -32768, 32767).astype(np.int16)


def _as_int16(samples: np.ndarray | Sequence[float]) -> np.ndarray:
    x = np.asarray(samples)
    if x.ndim == 2:  # (frames, channels)
        x = x.mean(axis=1)
    if x.ndim != 1:
        raise AudioError("samples", f"shape {x.shape}", "1-D mono or 2-D (frames, channels)")
    if x.dtype.kind == "f":  # float audio in [-1, 1]
        return np.clip(np.round(x * 32767.0), -32768, 32767).astype(np.int16)
    if x.dtype.kind in "iu":
        return np.clip(x, -32768, 32767).astype(np.int16)
    raise AudioError("samples", f"dtype {x.dtype}", "int16 samples or floats in [-1, 1]")


# ------------------------------------------------------------------------------------------
# Models
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SpeechModelFiles:
    """The files a decoder loads: acoustic model folder, dictionary, and an LM or a grammar."""

    dictionary: Path
    lm: Path | None = None
    jsgf: Path | None = None
    acoustic_model: Path = field(default_factory=lambda: pocketsphinx_model_path("en-us", "en-us"))

    def __post_init__(self) -> None:
        if (self.lm is None) == (self.jsgf is None):
            raise ValueError(
                f"SpeechModelFiles: lm = {self.lm!r}, jsgf = {self.jsgf!r}; exactly one is allowed"
            )
        for name in ("dictionary", "lm", "jsgf", "acoustic_model"):
            p = getattr(self, name)
            if p is not None and not Path(p).exists():
                raise FileNotFoundError(f"SpeechModelFiles.{name}: {p} does not exist")

    @classmethod
    def generic(cls) -> SpeechModelFiles:
        """pocketsphinx's shipped generic US English LM and its full CMU dictionary."""
        return cls(
            dictionary=pocketsphinx_model_path("en-us", "cmudict-en-us.dict"),
            lm=pocketsphinx_model_path("en-us", "en-us.lm.bin"),
        )


def build_speech_models(
    task: FindTask,
    sentences: Iterable[str],
    out_dir: str | Path,
    config: SpeechConfig | None = None,
) -> SpeechModelFiles:
    """Write ``task.lm`` (ARPA) or ``task.gram`` (JSGF) and ``task.dic`` to ``out_dir``.

    ``config.language_model`` picks the n-gram model or the grammar; ``"generic"`` writes
    nothing and returns :meth:`SpeechModelFiles.generic`.
    """
    cfg = config or SpeechConfig()
    if cfg.language_model == "generic":
        return SpeechModelFiles.generic()
    out = Path(out_dir)
    texts = [*sentences, *cfg.extra_sentences]
    vocab = {w for t in [*texts, *task_phrases(task)] for w in words(t)}
    addenda = read_addenda(cfg.pronunciation_addenda) if cfg.pronunciation_addenda else None
    # warns of words it drops
    lexicon, _ = PronunciationDict.for_words(sorted(vocab), addenda=addenda)
    lm = build_language_model(
        task,
        texts,
        cfg.lm_order,
        smoothing=cfg.smoothing,
        task_phrase_weight=cfg.task_phrase_weight,
        pronounceable=lexicon.__contains__,
    )
    lexicon = PronunciationDict({w: lexicon.entries[w] for w in lm.vocabulary if w in lexicon})
    dic = lexicon.write(out / "task.dic")
    if cfg.language_model == "task":
        return SpeechModelFiles(dictionary=dic, lm=lm.write(out / "task.lm"))
    gram = atomic_write_text(out / "task.gram", build_jsgf(task, texts, lexicon=lexicon))
    return SpeechModelFiles(dictionary=dic, jsgf=gram)


def lm_phrase_texts(task: FindTask, config: SpeechConfig) -> list[str]:
    """The distinct texts of ``config.lm_phrases``' DA phrases (none when it is null), in a
    fixed order: the LM learns the wordings the DA classifier was given beyond the corpus."""
    if config.lm_phrases is None:
        return []
    from findrl.perception.da_phrases import expand_phrases, load_phrases

    expanded = expand_phrases(
        load_phrases(config.lm_phrases, task), task, config.lm_phrase_fills, 0
    )
    return list(dict.fromkeys(text for text, _, _ in expanded))


# ------------------------------------------------------------------------------------------
# The recogniser
# ------------------------------------------------------------------------------------------
#: One decode: the N-best (words, score) list, the best first; its posterior; its path score.
Decoded = tuple[list[tuple[tuple[str, ...], float]], float | None, float | None]


def _choose_warp(
    decoded: Sequence[tuple[float | None, Decoded]], choice: WarpChoice
) -> tuple[float | None, Decoded]:
    """The (warp factor, decode) :class:`WarpChoice` ``choice`` keeps of one utterance's
    decodes (each with a hypothesis), in ``config.warp_factors``' order."""
    if len(decoded) == 1:
        return decoded[0]

    def score(i: int) -> float:
        s = decoded[i][1][2]
        return s if s is not None else -math.inf

    if choice == WarpChoice.score:  # the first one wins ties
        return decoded[max(range(len(decoded)), key=lambda i: (score(i), -i))]
    said = [d[1][0][0][0] for d in decoded]
    cost = [sum(word_errors(a, b).errors for b in said) for a in said]
    order = range(len(decoded))
    return decoded[min(order, key=lambda i: (cost[i], decoded[i][0] != 1.0, -score(i), i))]


def _filler(word: str) -> bool:
    return word.startswith(("<", "[", "++")) or word in ("", "<sil>")


class SpeechRecognizer:
    """pocketsphinx with the task's language model; one decoder, reused for every utterance.

    Give ``models`` (prebuilt files, or :meth:`SpeechModelFiles.generic`), or corpus
    ``trials`` and/or ``sentences`` to build the task LM from (``config.speakers``' utterances
    of ``trials``). With ``config.model_dir`` unset the files are built in a temporary folder
    and removed once the decoder has loaded them (``self.models`` then names removed files).
    A file pocketsphinx refuses raises :class:`LanguageModelError` with pocketsphinx's reason.
    """

    def __init__(
        self,
        task: FindTask,
        *,
        models: SpeechModelFiles | None = None,
        trials: Iterable[Any] | None = None,
        sentences: Iterable[str] = (),
        config: SpeechConfig | None = None,
        lexicon: PhoneticLexicon | None = None,
    ) -> None:
        self.task = task
        self.config = cfg = config or SpeechConfig()
        #: The front end's (warp type, factor); None: never warped (the decoder as before).
        self._warp: tuple[str, float] | None = None
        #: The warp factor of the last decoded utterance's hypothesis (None: no warping).
        self.last_warp: float | None = None
        #: What the dialogue makes the next utterance likely to hold (set it before listening).
        self.context: Expect = Expect.any
        trials = list(trials) if trials is not None else None
        # The context models need the dialogue (trials) and only matter when weighed.
        need_contexts = bool(trials) and cfg.n_best > 1 and cfg.context_weight > 0

        def vocabulary_of(m: SpeechModelFiles) -> list[str]:
            return list(PronunciationDict.read(m.dictionary).entries) if need_contexts else []

        if models is None:
            texts = list(sentences)
            if trials is not None:
                texts += corpus_sentences(trials, cfg.speakers)
            texts += lm_phrase_texts(task, cfg)
            if cfg.model_dir is not None:
                models = build_speech_models(task, texts, cfg.model_dir, cfg)
                self._decoder = self._make_decoder(models)
                vocabulary = vocabulary_of(models)
            else:
                with tempfile.TemporaryDirectory(prefix="findrl-speech-") as tmp:
                    models = build_speech_models(task, texts, tmp, cfg)
                    self._decoder = self._make_decoder(models)
                    vocabulary = vocabulary_of(models)
        else:
            self._decoder = self._make_decoder(models)
            vocabulary = vocabulary_of(models)
        self.models = models
        contexts = context_models(trials, vocabulary) if need_contexts and trials else None
        #: Picks among the N-best hypotheses; ``lexicon`` maps sound-alikes to task words.
        self.rescorer = Rescorer(
            task,
            RescoreConfig(cfg.n_best, lexicon_weight=cfg.lexicon_weight,
                          context_weight=cfg.context_weight),
            lexicon,
            contexts,
        )  # fmt: skip

    def _make_decoder(self, models: SpeechModelFiles) -> Any:
        from pocketsphinx import Decoder

        kwargs: dict[str, Any] = {
            "hmm": str(models.acoustic_model),
            "dict": str(models.dictionary),
            "samprate": DECODER_RATE,
            "loglevel": "FATAL",
        }
        if models.lm is not None:
            kwargs["lm"] = str(models.lm)
        else:
            kwargs["jsgf"] = str(models.jsgf)
        for name in ("beam", "wbeam", "lw", "wip"):
            if getattr(self.config, name) is not None:
                kwargs[name] = float(getattr(self.config, name))
        try:
            return Decoder(**kwargs)
        except (RuntimeError, ValueError) as e:
            # Load again with pocketsphinx's own log captured: it says which file and why.
            with tempfile.TemporaryDirectory() as tmp:
                logfile = Path(tmp) / "pocketsphinx.log"
                with contextlib.suppress(RuntimeError, ValueError):
                    Decoder(**{**kwargs, "loglevel": "ERROR", "logfn": str(logfile)})
                reason = logfile.read_text(errors="replace").strip() if logfile.exists() else ""
            raise LanguageModelError(
                f"pocketsphinx could not load lm={models.lm} jsgf={models.jsgf} "
                f"dict={models.dictionary}: {e}; {reason or 'no log'}"
            ) from e

    def transcribe_wav(self, path: str | Path) -> Transcript:
        """Recognise a WAV file (see :func:`read_wav` for what is accepted)."""
        samples, rate = read_wav(path)
        return self.transcribe_pcm(samples, rate, channel="wav")

    def transcribe_pcm(
        self,
        samples: np.ndarray | Sequence[float],
        rate: int,
        *,
        channel: ChannelKind = "wav",
        context: Expect | None = None,
    ) -> Transcript:
        """Recognise mono samples (``int16``, or floats in [-1, 1]) recorded at ``rate`` Hz.

        With ``config.n_best > 1`` the N-best hypotheses are rescored (``context``, default
        :attr:`context`, says what the dialogue expects); confidence and score stay the
        decoder's best path's."""
        x = resample(_as_int16(samples), rate, DECODER_RATE)
        duration = x.size / DECODER_RATE
        hyps, confidence, score = self._decode(x, duration)
        if not hyps:
            return Transcript.nothing(channel, duration)
        if self.config.n_best > 1:
            said = self.rescorer.choose(hyps, self.context if context is None else context)
        else:
            said = self.rescorer.correct(hyps[0][0])
        if not said:
            return Transcript.nothing(channel, duration)
        return Transcript(
            text=" ".join(said),
            words=said,
            channel=channel,
            confidence=confidence,
            score=score,
            duration_s=duration,
        )

    def nbest(
        self, samples: np.ndarray | Sequence[float], rate: int
    ) -> list[tuple[tuple[str, ...], float]]:
        """The decoder's hypotheses of the samples, its best first: (words, path score in
        pocketsphinx's log domain), up to ``config.n_best`` distinct ones; ``[]`` for none."""
        x = resample(_as_int16(samples), rate, DECODER_RATE)
        return self._decode(x, x.size / DECODER_RATE)[0]

    def _decode(self, x: np.ndarray, duration: float) -> Decoded:
        if x.size == 0:
            return [], None, None
        speech_s = self._speech_seconds(x)
        if speech_s < self.config.min_speech_s:
            log.info("no speech in %.2f s of audio (%.2f s voiced)", duration, speech_s)
            return [], None, None
        pad = np.zeros(int(self.config.pad_silence_s * DECODER_RATE), dtype=np.int16)
        audio = np.concatenate([pad, x, pad]) if pad.size else x
        if self.config.dither > 0:
            noise = np.random.default_rng(self.config.dither_seed).standard_normal(audio.size)
            audio = np.clip(np.round(audio + self.config.dither * noise), -32768, 32767)
        self.last_warp = None
        warps = tuple(self.config.warp_factors)
        if warps == (1.0,):  # no warping: the front end as loaded (or back to no warp)
            if self._warp is not None:
                self._set_warp(1.0)
            warps = (None,)  # type: ignore[assignment]
        decoded: list[tuple[float | None, Decoded]] = []
        for warp in warps:
            if warp is not None:
                self._set_warp(warp)
            out = self._decode_once(audio)
            if out[0]:
                decoded.append((warp, out))
        if not decoded:
            log.info("recognised nothing in %.2f s of audio", duration)
            return [], None, None
        self.last_warp, best = _choose_warp(decoded, self.config.warp_choice)
        return best

    def _set_warp(self, warp: float) -> None:
        """Re-initialise the decoder's front end (only) with ``config.warp_type`` and factor
        ``warp``; the acoustic and language models stay loaded."""
        want = (str(self.config.warp_type), float(warp))
        if self._warp != want:
            self._decoder.config["warp_type"] = want[0]
            self._decoder.config["warp_params"] = f"{warp:g}"
            self._decoder.reinit_feat()
            self._warp = want

    def _decode_once(self, audio: np.ndarray) -> Decoded:
        """One pass of the decoder over the (padded, dithered) ``audio``."""
        d = self._decoder
        d.start_utt()
        d.process_raw(audio.astype("<i2").tobytes(), full_utt=True)
        d.end_utt()
        hyp = d.hyp()
        if hyp is None or not hyp.hypstr.strip():
            return [], None, None
        logmath = d.get_logmath()
        said = tuple(w for w in (s.word.split("(")[0] for s in d.seg()) if not _filler(w)) or tuple(
            hyp.hypstr.split()
        )
        # The Python API returns exp(score); the log is the decoder's own path score.
        score = float(logmath.log(hyp.score)) if hyp.score > 0 else None
        if self.config.n_best == 1:
            return [(said, score if score is not None else 0.0)], float(hyp.prob), score
        # The N-best list's scores are the lattice's (another scale than hyp()'s): the
        # decoder's best takes its own N-best score, or the top one's where it is not listed.
        listed: dict[tuple[str, ...], float] = {}
        for i, n in enumerate(d.nbest()):
            if len(listed) >= self.config.n_best or i >= 4 * self.config.n_best:
                break
            ws = tuple(w for w in (t.split("(")[0] for t in n.hypstr.split()) if not _filler(w))
            if ws and ws not in listed and n.score > 0:
                listed[ws] = float(logmath.log(n.score))
        top = max(listed.values(), default=0.0)
        hyps = [(said, listed.pop(said, top))]
        hyps += list(listed.items())[: self.config.n_best - 1]
        return hyps, float(hyp.prob), score

    def _speech_seconds(self, x: np.ndarray) -> float:
        """Seconds of ``x`` (16 kHz) that pocketsphinx's voice-activity detector calls speech."""
        from pocketsphinx import Vad

        vad = Vad(mode=self.config.vad_mode, sample_rate=DECODER_RATE)
        n = vad.frame_bytes // 2
        frames = x[: x.size // n * n].astype("<i2").reshape(-1, n)
        return sum(vad.is_speech(f.tobytes()) for f in frames) * vad.frame_length

    def listen(self, seconds: float | None = None) -> Transcript:
        """Record from the microphone and recognise it.

        ``seconds`` (default ``config.listen_seconds``) records that long; ``None`` records from
        the first speech until ``config.silence_s`` of silence (pocketsphinx's endpointer).
        No PortAudio or no input device raises :class:`AudioError`; hearing nothing gives an
        empty transcript.
        """
        cfg = self.config
        seconds = cfg.listen_seconds if seconds is None else seconds
        stream = _open_microphone(cfg)
        with stream:
            if seconds is not None:
                frames, _ = stream.read(int(seconds * cfg.sample_rate))
                pcm = np.frombuffer(bytes(frames), dtype="<i2")
            else:
                pcm = _record_until_silence(stream, cfg)
        if pcm.size == 0:
            return Transcript.nothing("microphone", 0.0)
        return self.transcribe_pcm(pcm, cfg.sample_rate, channel="microphone")


def _device(device: str | None) -> int | str | None:
    """sounddevice's device: an index given as digits, else a (part of a) name."""
    return int(device) if device is not None and device.strip().isdigit() else device


def _open_microphone(cfg: SpeechConfig) -> Any:
    try:
        import sounddevice as sd
    except (OSError, ImportError) as e:
        raise AudioError(
            "microphone",
            f"no audio input: sounddevice cannot load PortAudio ({e})",
            "a machine with PortAudio (Debian: libportaudio2) and an input device, or "
            "speech.channel=text / wav",
        ) from e
    try:
        sd.query_devices(_device(cfg.device), kind="input")
        return sd.RawInputStream(
            samplerate=cfg.sample_rate, channels=1, dtype="int16", device=_device(cfg.device)
        )
    except (ValueError, sd.PortAudioError) as e:
        raise AudioError(
            f"microphone {cfg.device if cfg.device is not None else '(default)'}",
            f"no usable input device ({e})",
            "an input device sounddevice lists (python -m sounddevice), or speech.channel="
            "text / wav",
        ) from e


def _record_until_silence(stream: Any, cfg: SpeechConfig) -> np.ndarray:
    """Read frames through pocketsphinx's endpointer until speech has started and stopped."""
    from pocketsphinx import Endpointer

    ep = Endpointer(window=cfg.silence_s, vad_mode=cfg.vad_mode, sample_rate=cfg.sample_rate)
    n = ep.frame_bytes // 2
    speech: list[bytes] = []
    start = time.monotonic()
    while True:
        frame, _ = stream.read(n)
        out = ep.process(bytes(frame))
        if out is not None:
            speech.append(bytes(out))
        elapsed = time.monotonic() - start
        if speech and not ep.in_speech:
            break
        if (not speech and elapsed > cfg.start_timeout_s) or elapsed > cfg.max_listen_s:
            break
    return np.frombuffer(b"".join(speech), dtype="<i2")


# ------------------------------------------------------------------------------------------
# Channels
# ------------------------------------------------------------------------------------------
class SpeechChannel(Protocol):
    """Where a person's words come from; every channel returns a :class:`Transcript`."""

    def listen(self) -> Transcript: ...


class TextChannel:
    """Typed text through the speech interface: from ``lines`` or, by default, standard input.

    An empty line gives an empty transcript (the session asks again); the end of the input
    raises ``EOFError`` (the session ends).
    """

    def __init__(self, lines: Iterable[str] | None = None, prompt: str = "> ") -> None:
        self._lines: Iterator[str] | None = iter(lines) if lines is not None else None
        self.prompt = prompt

    def listen(self) -> Transcript:
        if self._lines is None:
            line = input(self.prompt)
        else:
            try:
                line = next(self._lines)
            except StopIteration:
                raise EOFError("TextChannel: no more lines") from None
        return self.transcribe_text(line)

    @staticmethod
    def transcribe_text(text: str) -> Transcript:
        ws = tuple(words(text))
        if not ws:
            return Transcript.nothing("text")
        return Transcript(text.strip(), ws, "text", confidence=1.0)


class WavChannel:
    """Recognises the given WAV files one per ``listen()``; ``EOFError`` once they are used."""

    def __init__(self, recognizer: SpeechRecognizer, paths: Iterable[str | Path]) -> None:
        self.recognizer = recognizer
        self._paths = iter(paths)

    def listen(self) -> Transcript:
        try:
            path = next(self._paths)
        except StopIteration:
            raise EOFError("WavChannel: no more WAV files") from None
        return self.recognizer.transcribe_wav(path)


class MicrophoneChannel:
    """Live speech: each ``listen()`` records one utterance (:meth:`SpeechRecognizer.listen`)."""

    def __init__(self, recognizer: SpeechRecognizer) -> None:
        self.recognizer = recognizer

    def listen(self) -> Transcript:
        return self.recognizer.listen()


def open_channel(
    task: FindTask,
    config: SpeechConfig,
    *,
    trials: Iterable[Any] | None = None,
    wav_files: Iterable[str | Path] = (),
    lines: Iterable[str] | None = None,
) -> SpeechChannel:
    """The channel ``config.channel`` names; speech channels build the recogniser from
    ``trials`` (the corpus whose utterances train the task LM)."""
    if config.channel == "text":
        return TextChannel(lines)
    rec = SpeechRecognizer(task, trials=trials, config=config)
    if config.channel == "wav":
        return WavChannel(rec, wav_files)
    return MicrophoneChannel(rec)


# ------------------------------------------------------------------------------------------
# Scoring
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class WordErrors:
    """Word errors of hypotheses against references (Levenshtein alignment of words)."""

    substitutions: int = 0
    deletions: int = 0
    insertions: int = 0
    reference_words: int = 0
    sentences: int = 0
    correct_sentences: int = 0

    @property
    def errors(self) -> int:
        return self.substitutions + self.deletions + self.insertions

    @property
    def wer(self) -> float:
        """(S + D + I) / N; can exceed 1 with many insertions."""
        return self.errors / self.reference_words if self.reference_words else 0.0

    @property
    def word_accuracy(self) -> float:
        """1 - WER."""
        return 1.0 - self.wer

    @property
    def sentence_accuracy(self) -> float:
        return self.correct_sentences / self.sentences if self.sentences else 0.0

    def __add__(self, other: WordErrors) -> WordErrors:
        return WordErrors(
            *(a + b for a, b in zip(_fields(self), _fields(other), strict=True))  # type: ignore[arg-type]
        )


def _fields(e: WordErrors) -> tuple[int, ...]:
    return (
        e.substitutions,
        e.deletions,
        e.insertions,
        e.reference_words,
        e.sentences,
        e.correct_sentences,
    )


def word_errors(reference: Sequence[str] | str, hypothesis: Sequence[str] | str) -> WordErrors:
    """Align two word sequences (strings go through :func:`words`) and count the errors.

    >>> e = word_errors("the red cup please", "a red cup please now")
    >>> (e.substitutions, e.deletions, e.insertions, e.reference_words)
    (1, 0, 1, 4)
    """
    ref = words(reference) if isinstance(reference, str) else list(reference)
    hyp = words(hypothesis) if isinstance(hypothesis, str) else list(hypothesis)
    n, m = len(ref), len(hyp)
    # cost[i][j] = (errors, substitutions, deletions, insertions) aligning ref[:i] to hyp[:j].
    cost = [[(0, 0, 0, 0)] * (m + 1) for _ in range(n + 1)]
    for i in range(1, n + 1):
        cost[i][0] = (i, 0, i, 0)
    for j in range(1, m + 1):
        cost[0][j] = (j, 0, 0, j)
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            e, s, d, ins = cost[i - 1][j - 1]
            same = ref[i - 1] == hyp[j - 1]
            best = (e + (not same), s + (not same), d, ins)
            e, s, d, ins = cost[i - 1][j]
            best = min(best, (e + 1, s, d + 1, ins))
            e, s, d, ins = cost[i][j - 1]
            best = min(best, (e + 1, s, d, ins + 1))
            cost[i][j] = best
    _, s, d, ins = cost[n][m]
    return WordErrors(s, d, ins, n, 1, int(s + d + ins == 0))
