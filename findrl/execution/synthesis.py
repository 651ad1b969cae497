"""Text-to-speech for the robot's moves: pyttsx3 over espeak-ng, or a silent, logging backend.

pyttsx3 2.99's espeak driver synthesises into memory (espeak's retrieval mode, no audio device
needed) and then, for ``say``, shells out to ``aplay`` with ``os.system``, ignoring a missing
player or device; after a ``save_to_file`` it also keeps writing later ``say`` calls to that
file. So :class:`TextToSpeech` only asks pyttsx3 for WAV files and plays them itself with the
first player found (``aplay``, ``paplay``, ``pw-play``, ``ffplay``): where there is none, or
playing fails (a headless machine), ``say`` logs a warning and returns; it never raises.

Example::

    >>> tts = SilentSpeech()
    >>> tts.say("Is it this one?")
    >>> tts.said
    ['Is it this one?']
"""

from __future__ import annotations

import contextlib
import enum
import io
import logging
import shutil
import subprocess
import tempfile
import wave
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from findrl.utils.atomic import atomic_write

log = logging.getLogger(__name__)


class TtsBackend(enum.StrEnum):
    """The speech output (a StrEnum: Hydra's structured configs take it)."""

    pyttsx3 = "pyttsx3"
    silent = "silent"


TTS_BACKENDS: tuple[TtsBackend, ...] = tuple(TtsBackend)

#: WAV players tried in order, with their arguments before the file name.
PLAYERS: tuple[tuple[str, ...], ...] = (
    ("aplay", "-q"),
    ("paplay",),
    ("pw-play",),
    ("ffplay", "-nodisp", "-autoexit", "-loglevel", "quiet"),
)


class SpeechOutputError(RuntimeError):
    """Speech could not be synthesised or saved; the message names the text or file and why."""


@dataclass
class TtsConfig:
    """Text-to-speech knobs (the ``execution.speech`` config group)."""

    backend: TtsBackend = TtsBackend.pyttsx3
    #: An espeak-ng voice, optionally with a variant: "en-us", "gmw/en-gb", "en-us+f2".
    voice: str = "en-us"
    #: Speaking rate in words per minute (espeak-ng allows 80 to 450).
    rate: int = 175
    volume: float = 1.0
    #: A WAV player command (e.g. ["aplay", "-q"]); ``None``: the first of :data:`PLAYERS` found.
    player: tuple[str, ...] | None = None
    #: Seconds a player may take per utterance before it is stopped.
    play_timeout_s: float = 60.0

    def __post_init__(self) -> None:
        if self.backend not in TTS_BACKENDS:
            raise ValueError(f"tts.backend = {self.backend!r}; allowed: {', '.join(TTS_BACKENDS)}")
        if not isinstance(self.voice, str) or not self.voice.strip():
            raise ValueError(f"tts.voice = {self.voice!r}; allowed: an espeak-ng voice name")
        if not isinstance(self.rate, int) or not 80 <= self.rate <= 450:
            raise ValueError(f"tts.rate = {self.rate!r}; allowed: words per minute, 80 to 450")
        if not 0.0 <= self.volume <= 1.0:
            raise ValueError(f"tts.volume = {self.volume!r}; allowed: 0.0 to 1.0")
        if self.player is not None:
            self.player = tuple(self.player)
            if not self.player:
                raise ValueError("tts.player = (); allowed: None or a command such as aplay -q")
        if not self.play_timeout_s > 0:
            raise ValueError(f"tts.play_timeout_s = {self.play_timeout_s!r}; allowed: > 0")


class Speech(Protocol):
    """What the robot's speech output offers."""

    def say(self, text: str) -> None: ...


class SilentSpeech:
    """Headless speech: logs each utterance and records it in :attr:`said` (in order)."""

    def __init__(self) -> None:
        self.said: list[str] = []

    def say(self, text: str) -> None:
        self.said.append(text)
        log.info("robot says: %s", text)


class TextToSpeech:
    """pyttsx3 with the espeak-ng driver.

    ``say`` blocks until the utterance has played; ``save_wav`` writes 16-bit mono WAV at
    espeak's 22,050 Hz, atomically. An unknown voice raises ``ValueError`` at construction.
    """

    def __init__(self, config: TtsConfig | None = None) -> None:
        self.config = cfg = config or TtsConfig()
        self.said: list[str] = []
        try:
            import pyttsx3

            self._engine: Any = pyttsx3.init("espeak")
        except Exception as e:  # pyttsx3 raises RuntimeError, OSError or ImportError here
            raise SpeechOutputError(
                f"pyttsx3 cannot start its espeak driver ({type(e).__name__}: {e}); "
                "install espeak-ng (Debian: espeak-ng) or use tts.backend=silent"
            ) from e
        self._check_voice(cfg.voice)
        self._player = self._find_player()

    # -- voices ---------------------------------------------------------------------------------
    def voices(self) -> list[str]:
        """Voice identifiers espeak-ng offers (add ``+variant`` for a variant, e.g. ``+f2``)."""
        return [v.id for v in self._engine.getProperty("voices")]

    def _apply(self, voice: str) -> None:
        e = self._engine
        # pyttsx3 shares one espeak instance per process: set every property each time.
        e.setProperty("voice", voice)
        e.setProperty("rate", self.config.rate)
        e.setProperty("volume", self.config.volume)

    def _check_voice(self, voice: str) -> None:
        # pyttsx3 ignores a voice espeak does not know; synthesise a word and see what was used.
        self._synthesize("a")
        got = str(self._engine.getProperty("voice") or "")
        if got != voice and not got.endswith(f"/{voice}"):
            english = ", ".join(v for v in self.voices() if "/en" in v)
            raise ValueError(
                f"tts.voice = {voice!r}: espeak-ng has no such voice (it used {got!r}); "
                f"allowed: a voice id or language such as {english}, optionally with +variant"
            )

    # -- synthesis ------------------------------------------------------------------------------
    def _synthesize(self, text: str) -> bytes:
        """WAV bytes of ``text``."""
        if not text.strip():
            raise ValueError(f"text = {text!r}: nothing to say; allowed: non-empty text")
        with tempfile.TemporaryDirectory(prefix="findrl-tts-") as tmp:
            path = Path(tmp) / "utterance.wav"
            self._apply(self.config.voice)
            # pyttsx3's driver prints "Audio saved to ..." on stdout: keep it out of the CLI's.
            with contextlib.redirect_stdout(io.StringIO()):
                self._engine.save_to_file(text, str(path))
                self._engine.runAndWait()
            if not path.exists():
                raise SpeechOutputError(f"espeak-ng wrote no audio for {text!r}")
            return path.read_bytes()

    def save_wav(self, text: str, path: str | Path) -> Path:
        """Synthesise ``text`` to a WAV file (written atomically); returns the path."""
        data = self._synthesize(text)
        with wave.open(io.BytesIO(data)) as w:
            if w.getnframes() == 0:
                raise SpeechOutputError(f"espeak-ng produced no samples for {text!r} ({path})")
        return atomic_write(path, lambda f: f.write(data))

    def say(self, text: str) -> None:
        """Speak ``text`` and wait until it has played; problems are logged, never raised."""
        self.said.append(text)
        if not text.strip():
            return
        try:
            data = self._synthesize(text)
        except Exception as e:  # a robot that cannot speak still acts: log and go on
            log.warning("could not synthesise %r: %s", text, e)
            return
        if self._player is None:
            log.warning("no audio output (no WAV player found: %s); not spoken: %r", _names(), text)
            return
        with tempfile.TemporaryDirectory(prefix="findrl-tts-") as tmp:
            path = Path(tmp) / "say.wav"
            path.write_bytes(data)
            try:
                done = subprocess.run(
                    [*self._player, str(path)],
                    capture_output=True,
                    text=True,
                    timeout=self.config.play_timeout_s,
                )
            except (OSError, subprocess.SubprocessError) as e:
                log.warning("%s failed (%s); not spoken: %r", self._player[0], e, text)
                return
        if done.returncode != 0:
            log.warning(
                "%s exited with %d (%s); not spoken: %r",
                self._player[0],
                done.returncode,
                done.stderr.strip() or "no message",
                text,
            )

    def _find_player(self) -> tuple[str, ...] | None:
        if self.config.player is not None:
            if shutil.which(self.config.player[0]) is None:
                log.warning("tts.player %s is not on PATH: say() will not play", self.config.player)
                return None
            return self.config.player
        for cmd in PLAYERS:
            if shutil.which(cmd[0]):
                return cmd
        return None


def _names() -> str:
    return ", ".join(p[0] for p in PLAYERS)


def make_speech(
    config: TtsConfig | None = None, *, fallback_silent: bool = True
) -> TextToSpeech | SilentSpeech:
    """The backend ``config.backend`` names.

    With ``fallback_silent``, a machine where pyttsx3/espeak-ng cannot start gets
    :class:`SilentSpeech` and a logged warning instead of an error (a bad voice still raises).
    """
    cfg = config or TtsConfig()
    if cfg.backend == "silent":
        return SilentSpeech()
    try:
        return TextToSpeech(cfg)
    except SpeechOutputError as e:
        if not fallback_silent:
            raise
        log.warning("%s; the robot's speech is only logged", e)
        return SilentSpeech()
