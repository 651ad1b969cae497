"""Synthetic voices for testing the recogniser, and a seeded noise mixer.

A :class:`Voice` is an engine (espeak-ng or flite), one of its voices and a speaking rate;
:func:`synthesize` renders text with it to 16-bit mono samples. The speech bench and the
virtual participant's wav channel (``study.participant.voice = "flite:slt"``) speak through
it, so the recogniser is measured on more than one synthesiser.

:data:`VOICE_SET` is the fixed set the bench reports. :data:`HELD_OUT` (flite's ``slt``, a
female US voice of another engine than the espeak-ng voices) is never used while tuning
anything: :func:`check_tuning_voices` refuses it, and the tuning code calls it first.

:func:`add_noise` mixes white or babble noise (a sum of other utterances) into speech at a
given signal-to-noise ratio, seeded; :func:`snr_db` measures it back.

    >>> Voice.parse("flite:slt").engine
    <Engine.flite: 'flite'>
    >>> Voice.parse("en-us+f2")  # a bare name is an espeak-ng voice
    Voice(engine=<Engine.espeak: 'espeak'>, name='en-us+f2', rate=175)
"""

from __future__ import annotations

import enum
import logging
import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)


class Engine(enum.StrEnum):
    espeak = "espeak"
    flite = "flite"


#: The program each engine runs, and the Debian package that has it.
PROGRAMS: dict[Engine, tuple[str, str]] = {
    Engine.espeak: ("espeak-ng", "espeak-ng"),
    Engine.flite: ("flite", "flite"),
}
#: flite's built-in voices (Debian's flite 2.2).
FLITE_VOICES = ("kal", "kal16", "awb", "rms", "slt")
#: The rate flite speaks at by default, words per minute (its duration_stretch scales it).
FLITE_DEFAULT_WPM = 175
RATES = (80, 450)


class VoiceError(ValueError):
    """A voice spec or synthesis problem; the message names the voice and what is allowed."""


class EngineMissing(RuntimeError):
    """The engine's program is not installed; the message names the Debian package."""


@dataclass(frozen=True)
class Voice:
    """One synthetic speaker: ``engine`` voice ``name`` at ``rate`` words per minute."""

    engine: Engine
    name: str
    rate: int = 175

    def __post_init__(self) -> None:
        if self.engine not in tuple(Engine):
            raise VoiceError(f"voice engine = {self.engine!r}; allowed: {', '.join(Engine)}")
        object.__setattr__(self, "engine", Engine(self.engine))
        if not isinstance(self.name, str) or not self.name.strip() or " " in self.name:
            raise VoiceError(f"voice name = {self.name!r}; allowed: a voice name without spaces")
        if self.engine is Engine.flite and self.name not in FLITE_VOICES:
            raise VoiceError(f"flite voice = {self.name!r}; allowed: {', '.join(FLITE_VOICES)}")
        if not isinstance(self.rate, int) or not RATES[0] <= self.rate <= RATES[1]:
            raise VoiceError(
                f"voice rate = {self.rate!r}; allowed: words per minute, {RATES[0]} to {RATES[1]}"
            )

    @classmethod
    def parse(cls, spec: str, rate: int = 175) -> Voice:
        """``"engine:name"`` (``"flite:slt"``, ``"espeak:en-us+f2"``) or a bare espeak-ng
        voice name (``"en-us"``), optionally ``@rate`` (``"flite:awb@150"``)."""
        text = spec.strip()
        if "@" in text:
            text, _, r = text.partition("@")
            try:
                rate = int(r)
            except ValueError:
                raise VoiceError(
                    f"voice {spec!r}: rate {r!r} is not an integer; allowed: engine:name@wpm"
                ) from None
        engine, sep, name = text.partition(":")
        if not sep:
            engine, name = Engine.espeak, text
        if engine not in tuple(Engine):
            raise VoiceError(
                f"voice {spec!r}: engine {engine!r}; allowed: {', '.join(Engine)} "
                "(as engine:name), or a bare espeak-ng voice name"
            )
        return cls(Engine(engine), name, rate)

    @property
    def spec(self) -> str:
        return f"{self.engine}:{self.name}@{self.rate}"

    @property
    def available(self) -> bool:
        return shutil.which(PROGRAMS[self.engine][0]) is not None

    def __str__(self) -> str:
        return self.spec


#: The bench's fixed voices: two espeak-ng and three flite voices.
VOICE_SET: tuple[Voice, ...] = (
    Voice(Engine.espeak, "en-us"),
    Voice(Engine.espeak, "en-us+f2"),
    Voice(Engine.flite, "kal16"),
    Voice(Engine.flite, "awb"),
    Voice(Engine.flite, "slt"),
)
#: Never used to tune anything (LM weight, rescoring weights, thresholds).
HELD_OUT: Voice = Voice(Engine.flite, "slt")
TUNING_VOICES: tuple[Voice, ...] = tuple(v for v in VOICE_SET if v != HELD_OUT)


def check_tuning_voices(voices: Iterable[Voice]) -> tuple[Voice, ...]:
    """``voices`` if none is the held-out voice (any rate); else :class:`VoiceError`."""
    out = tuple(voices)
    for v in out:
        if (v.engine, v.name) == (HELD_OUT.engine, HELD_OUT.name):
            raise VoiceError(
                f"voice {v.spec} is the held-out voice: it is never used for tuning; "
                f"allowed: {', '.join(t.spec for t in TUNING_VOICES)} or other voices"
            )
    return out


def _command(voice: Voice, text: str, out: Path) -> list[str]:
    if voice.engine is Engine.espeak:
        return ["espeak-ng", "-v", voice.name, "-s", str(voice.rate), "-w", str(out), text]
    stretch = FLITE_DEFAULT_WPM / voice.rate
    return [
        "flite", "-voice", voice.name, "--setf", f"duration_stretch={stretch:.3f}",
        "-t", text, "-o", str(out),
    ]  # fmt: skip


def synthesize_wav(voice: Voice, text: str, path: str | Path) -> Path:
    """Speak ``text`` with ``voice`` into the WAV file ``path`` (written atomically)."""
    from findrl.perception.recognition import read_wav  # speech imports this module

    if not text.strip():
        raise VoiceError(f"text = {text!r}: nothing to say; allowed: non-empty text")
    program, package = PROGRAMS[voice.engine]
    if shutil.which(program) is None:
        raise EngineMissing(
            f"voice {voice.spec}: {program} is not installed (Debian package {package}; "
            "scripts/system-deps.sh installs it)"
        )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".wav")
    os.close(fd)
    try:
        done = subprocess.run(_command(voice, text, Path(tmp)), capture_output=True, text=True)
        if done.returncode != 0:
            raise VoiceError(
                f"voice {voice.spec}: {program} exited with {done.returncode} for {text!r} "
                f"({done.stderr.strip() or 'no message'})"
            )
        read_wav(tmp)  # refuses an empty or malformed file, naming it
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def synthesize(voice: Voice, text: str) -> tuple[np.ndarray, int]:
    """``text`` spoken by ``voice``: mono ``int16`` samples and their rate."""
    from findrl.perception.recognition import read_wav

    with tempfile.TemporaryDirectory(prefix="findrl-voice-") as tmp:
        return read_wav(synthesize_wav(voice, text, Path(tmp) / "utterance.wav"))


# ------------------------------------------------------------------------------------------
# Noise
# ------------------------------------------------------------------------------------------
class NoiseKind(enum.StrEnum):
    white = "white"
    babble = "babble"


def _power(x: np.ndarray) -> float:
    return float(np.mean(np.asarray(x, dtype=np.float64) ** 2))


def snr_db(clean: np.ndarray, noisy: np.ndarray) -> float:
    """The signal-to-noise ratio of ``noisy`` = ``clean`` + noise, in dB (whole utterance)."""
    c = np.asarray(clean, dtype=np.float64)
    n = np.asarray(noisy, dtype=np.float64) - c
    pn = _power(n)
    return float("inf") if pn == 0 else 10.0 * np.log10(_power(c) / pn)


def babble(sources: Sequence[np.ndarray], n: int, rng: np.random.Generator, talkers: int = 4):
    """``n`` samples of babble: ``talkers`` of ``sources`` (other utterances, same rate), each
    from a random offset, looped, at equal power, summed."""
    if not sources:
        raise VoiceError("babble noise needs at least one source utterance; got none")
    out = np.zeros(n)
    for i in rng.choice(len(sources), size=talkers, replace=len(sources) < talkers):
        s = np.asarray(sources[i], dtype=np.float64)
        if s.size == 0 or _power(s) == 0:
            continue
        s = np.tile(s, n // s.size + 2)
        start = int(rng.integers(0, s.size - n))
        out += s[start : start + n] / np.sqrt(_power(s))
    return out


def add_noise(
    samples: np.ndarray,
    snr: float,
    seed: int,
    kind: NoiseKind = NoiseKind.white,
    sources: Sequence[np.ndarray] = (),
) -> np.ndarray:
    """``samples`` (``int16``) with ``kind`` noise at ``snr`` dB over the whole utterance.

    The noise (white Gaussian, or :func:`babble` of ``sources``) comes from ``seed``. Where the
    sum would clip, speech and noise are scaled down together (the ratio holds).
    """
    if kind not in tuple(NoiseKind):
        raise VoiceError(f"noise kind = {kind!r}; allowed: {', '.join(NoiseKind)}")
    if not -20.0 <= snr <= 80.0:
        raise VoiceError(f"snr = {snr!r} dB; allowed: -20 to 80")
    x = np.asarray(samples, dtype=np.float64)
    if x.ndim != 1 or x.size == 0 or _power(x) == 0:
        raise VoiceError("add_noise: samples must be a non-silent 1-D array")
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal(x.size) if kind is NoiseKind.white else babble(sources, x.size, rng)
    noise *= np.sqrt(_power(x) / (_power(noise) * 10 ** (snr / 10)))
    peak = float(np.max(np.abs(x + noise)))
    scale = min(1.0, 32767.0 / peak) if peak else 1.0
    return np.round((x + noise) * scale).astype(np.int16)
