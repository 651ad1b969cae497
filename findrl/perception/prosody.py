"""Question intonation: hear a final pitch rise in an utterance.

Recognised words carry no punctuation, so a yes/no question said as a bare phrase ("shelf?",
"the red cup?") reaches the DA classifier as an instruction ("shelf"). Its audio may still
say it is a question: a final rise of the voice's pitch (F0). This module measures it.

* :func:`f0_track` — the fundamental frequency of each 10 ms frame (YIN, de Cheveigné and
  Kawahara 2002: the cumulative-mean-normalised difference function, its first dip under a
  threshold, parabolic interpolation), ``nan`` where the frame is unvoiced or quiet; then
  octave jumps and voiced stretches shorter than ``min_stretch`` frames are dropped.
* :func:`final_rise` — how far the pitch climbs at the end of the utterance: semitones (12 log2
  of the ratio) from the lowest F0 of the final voiced stretch to its end.
* :func:`sounds_like_question` — ``final_rise >= rise_semitones``.

Measured (session 6, the synthesised voices of :mod:`findrl.perception.voices`): espeak-ng
raises the pitch at the end of a "?" sentence and lowers it after "." ("shelf?" en-us+f2:
155 -> 205 Hz; "shelf.": 195 -> 144 Hz); flite does not: its WAV of "shelf?" is byte for byte
the one of "shelf." (kal16, awb, slt), so on flite voices nothing can be heard and the test
only risks false alarms. The threshold (3 semitones) was chosen on the tuning voices'
utterances of the dev user studies (DQN, study seeds 1000 and 2000, 626 WAVs), never on flite
slt nor the seed-0 study: a "?" in the spoken sentence detected with precision 0.97, recall
0.72 on espeak-ng (en-us 0.94/0.61, en-us+f2 1.00/0.84), none on flite kal16 or slt (no false
alarm), and flite awb 2 of 21 questions with 6 false alarms in 80 statements. Re-classifying
the dev studies' recognised words offline with the "?" added: wrong DA 18.0% -> 15.4%.

numpy only; about 9 ms of CPU time per second of 16 kHz audio (one core, measured by review).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

log = logging.getLogger(__name__)

FRAME_S = 0.04
HOP_S = 0.01


@dataclass
class ProsodyConfig:
    """The question-intonation hook (the ``perception.prosody`` config group's knobs)."""

    #: Append "?" to the recognised words of a WAV input whose pitch rises at its end
    #: (:func:`sounds_like_question`), so the DA classifier (trained with "?" in its written
    #: sentences) sees a question. false: the recognised words alone.
    question_intonation: bool = False
    #: The final rise (:func:`final_rise`: semitones from the final voiced stretch's lowest F0
    #: to its end) that makes a question. 3 was tuned on the dev studies' tuning voices.
    rise_semitones: float = 3.0
    #: Unvoiced gaps up to this long (seconds) join voiced runs into the final stretch.
    bridge_s: float = 0.1
    #: F0 search range, Hz.
    f0_min: float = 60.0
    f0_max: float = 450.0
    #: YIN's threshold on the normalised difference (higher: more frames voiced).
    yin_threshold: float = 0.35
    #: How many frames (10 ms) at the end of the last voiced stretch give its final F0.
    end_frames: int = 3

    def __post_init__(self) -> None:
        if not isinstance(self.question_intonation, bool):
            raise ValueError(
                f"perception.prosody.question_intonation = {self.question_intonation!r}; "
                "allowed: true or false"
            )
        for key, lo, hi in (
            ("rise_semitones", -12.0, 24.0),
            ("f0_min", 30.0, 1000.0),
            ("f0_max", 30.0, 1000.0),
            ("yin_threshold", 0.01, 1.0),
            ("bridge_s", 0.0, 1.0),
        ):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
                raise ValueError(f"perception.prosody.{key} = {v!r}; allowed: {lo} to {hi}")
            setattr(self, key, float(v))
        if self.f0_min >= self.f0_max:
            raise ValueError(
                f"perception.prosody.f0_min = {self.f0_min!r} >= f0_max = {self.f0_max!r}; "
                "allowed: f0_min < f0_max"
            )
        if isinstance(self.end_frames, bool) or not isinstance(self.end_frames, int):
            raise ValueError(
                f"perception.prosody.end_frames = {self.end_frames!r}; allowed: an integer 1 to 50"
            )
        if not 1 <= self.end_frames <= 50:
            raise ValueError(
                f"perception.prosody.end_frames = {self.end_frames!r}; allowed: an integer 1 to 50"
            )


def f0_track(
    samples: np.ndarray,
    rate: int,
    f0_min: float = 60.0,
    f0_max: float = 450.0,
    threshold: float = 0.35,
    energy_db: float = -40.0,
    min_stretch: int = 3,
) -> np.ndarray:
    """F0 in Hz of each frame (40 ms, every 10 ms) of ``samples``; ``nan`` where unvoiced.

    A frame is voiced where its energy is within ``energy_db`` of the loudest frame's and its
    YIN difference dips under ``threshold``; a voiced frame more than 7 semitones from the
    median of its stretch (an octave error, a fricative) is dropped, and so are stretches (runs
    of voiced frames) shorter than ``min_stretch``.
    """
    if rate <= 0:
        raise ValueError(f"rate = {rate!r}; allowed: a positive sample rate")
    x = np.asarray(samples, dtype=np.float64).ravel()
    n = round(FRAME_S * rate)
    hop = round(HOP_S * rate)
    tmax = int(rate / f0_min)
    tmin = max(2, int(rate / f0_max))
    if x.size < n + tmax + 1:
        return np.full(0, np.nan)
    x = x - x.mean()
    nfr = 1 + (x.size - n - tmax) // hop
    idx = np.arange(n + tmax)[None, :] + hop * np.arange(nfr)[:, None]
    fr = x[idx]
    energy = np.sum(fr[:, :n] ** 2, axis=1)
    out = np.full(nfr, np.nan)
    loud = energy >= energy.max() * 10 ** (energy_db / 10) if energy.max() > 0 else energy > 0
    if not loud.any():
        return out
    fr = fr[loud]
    size = 1 << math.ceil(math.log2(2 * (n + tmax)))
    # sum_{j<n} x[j] x[j + tau] for every tau, by FFT
    cross = np.fft.irfft(
        np.fft.rfft(fr, size, axis=1) * np.conj(np.fft.rfft(fr[:, :n], size, axis=1)), size, axis=1
    )[:, : tmax + 1]
    cs = np.concatenate([np.zeros((fr.shape[0], 1)), np.cumsum(fr**2, axis=1)], axis=1)
    tau = np.arange(tmax + 1)
    diff = cs[:, [n]] + (cs[:, tau + n] - cs[:, tau]) - 2 * cross
    diff[:, 0] = 0.0
    mean = np.cumsum(diff[:, 1:], axis=1) / np.arange(1, tmax + 1)
    norm = np.ones_like(diff)
    norm[:, 1:] = diff[:, 1:] / np.maximum(mean, 1e-12)
    f0 = np.full(fr.shape[0], np.nan)
    for i, row in enumerate(norm):
        below = np.flatnonzero(row[tmin:tmax] < threshold)
        if below.size == 0:
            continue
        t = int(below[0]) + tmin
        while t + 1 < tmax and row[t + 1] < row[t]:
            t += 1
        a, b, c = row[t - 1], row[t], row[t + 1]
        den = a - 2 * b + c
        # parabolic refinement only at a true minimum, and within half a lag of it
        shift = float(np.clip(0.5 * (a - c) / den, -0.5, 0.5)) if den > 0 else 0.0
        f0[i] = rate / (t + shift)
    f0[(f0 < f0_min) | (f0 > f0_max)] = np.nan  # outside the search range: not a pitch
    out[loud] = f0
    return _clean(out, min_stretch)


def _stretches(f0: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of voiced (non-nan) frames."""
    voiced = np.concatenate([[False], ~np.isnan(f0), [False]])
    edges = np.flatnonzero(np.diff(voiced.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def _clean(f0: np.ndarray, min_stretch: int) -> np.ndarray:
    out = f0.copy()
    for a, b in _stretches(out):
        med = np.median(out[a:b])
        out[a:b][np.abs(12 * np.log2(out[a:b] / med)) > 7.0] = np.nan
    voiced = ~np.isnan(out)
    if voiced.any():  # an octave error that is a stretch of its own ("shelf"'s f)
        med = np.median(out[voiced])
        out[voiced & (np.abs(12 * np.log2(np.where(voiced, out, 1.0) / med)) > 9.0)] = np.nan
    for a, b in _stretches(out):
        if b - a < min_stretch:
            out[a:b] = np.nan
    return out


def final_rise(f0: np.ndarray, end_frames: int = 3, bridge_frames: int = 10) -> float | None:
    """Semitones from the lowest F0 of the utterance's final voiced stretch to its end (the
    median of its last ``end_frames`` voiced frames); ``None`` where nothing is voiced.

    The final stretch is the last run of voiced frames joined with the runs before it that
    end at most ``bridge_frames`` frames earlier (a voiceless consonant: "ball", "cup"). A
    statement falls to its end (rise 0); a question climbs out of its last low point.
    """
    stretches = _stretches(f0)
    if not stretches:
        return None
    a, b = stretches[-1]
    for a2, b2 in reversed(stretches[:-1]):
        if a - b2 > bridge_frames:
            break
        a = a2
    seg = f0[a:b]
    voiced = seg[~np.isnan(seg)]
    end = float(np.median(voiced[-end_frames:]))
    return 12.0 * math.log2(end / float(voiced.min()))


def rise_of(samples: np.ndarray, rate: int, cfg: ProsodyConfig | None = None) -> float | None:
    """:func:`final_rise` of ``samples`` (``None``: no voiced frame)."""
    cfg = cfg or ProsodyConfig()
    f0 = f0_track(samples, rate, cfg.f0_min, cfg.f0_max, cfg.yin_threshold)
    return final_rise(f0, cfg.end_frames, round(cfg.bridge_s / HOP_S))


def sounds_like_question(samples: np.ndarray, rate: int, cfg: ProsodyConfig | None = None) -> bool:
    """Whether the pitch at the end of ``samples`` rises ``cfg.rise_semitones`` or more."""
    cfg = cfg or ProsodyConfig()
    rise = rise_of(samples, rate, cfg)
    log.debug("final rise %s semitones (threshold %.2f)", rise, cfg.rise_semitones)
    return rise is not None and rise >= cfg.rise_semitones
