"""Question intonation (findrl.perception.prosody) and its hook in perception's WAV channel."""

from __future__ import annotations

import shutil
import wave
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from findrl.config import compose, group
from findrl.interaction.perceive import Perception
from findrl.perception.prosody import (
    ProsodyConfig,
    f0_track,
    final_rise,
    rise_of,
    sounds_like_question,
)
from findrl.perception.voices import Voice, synthesize, synthesize_wav

RATE = 16000
needs_espeak = pytest.mark.skipif(
    shutil.which("espeak-ng") is None, reason="espeak-ng is not installed"
)


def glide(f_start: float, f_end: float, seconds: float = 0.5) -> np.ndarray:
    """A harmonic-rich tone whose pitch glides from ``f_start`` to ``f_end`` Hz."""
    t = np.arange(int(seconds * RATE)) / RATE
    f = np.linspace(f_start, f_end, t.size)
    phase = 2 * np.pi * np.cumsum(f) / RATE
    x = sum(np.sin(k * phase) / k for k in range(1, 6))
    pad = np.zeros(RATE // 10)
    return np.concatenate([pad, 8000 * x, pad])


def test_f0_track_follows_a_tone() -> None:
    f0 = f0_track(glide(150.0, 150.0), RATE)
    voiced = f0[~np.isnan(f0)]
    assert voiced.size >= 40  # 0.5 s of tone, 10 ms hop
    assert np.all(np.abs(voiced - 150.0) < 3.0)
    assert np.isnan(f0[:5]).all()  # the silence before it is unvoiced


def test_final_rise_of_a_rising_and_a_falling_glide() -> None:
    up = rise_of(glide(120.0, 180.0), RATE)
    down = rise_of(glide(180.0, 120.0), RATE)
    assert up is not None and 5.0 < up < 8.0  # 12 log2(1.5) = 7.0 semitones
    assert down is not None and down < 0.5  # it ends at its lowest
    assert final_rise(np.full(10, np.nan)) is None
    assert rise_of(np.zeros(RATE), RATE) is None  # silence: nothing voiced


def test_f0_stays_in_its_search_range_on_noisy_high_pitch() -> None:
    # random high, gliding, noisy tones: the parabolic refinement once gave negative F0 here
    # (a math domain error in final_rise, and a correctly heard input thrown away)
    rng = np.random.default_rng(0)
    t = np.arange(RATE // 2) / RATE
    cfg = ProsodyConfig()
    for _ in range(200):
        f, a, s = rng.uniform(300, 1500), rng.uniform(-0.3, 0.3), rng.uniform(0.0, 0.5)
        x = np.sin(2 * np.pi * f * t * (1 + a * t)) + s * rng.standard_normal(t.size)
        f0 = f0_track(8000 * x, RATE, cfg.f0_min, cfg.f0_max, cfg.yin_threshold)
        voiced = f0[~np.isnan(f0)]
        assert np.all((voiced >= cfg.f0_min) & (voiced <= cfg.f0_max))
        rise = rise_of(8000 * x, RATE, cfg)
        assert rise is None or np.isfinite(rise)


@needs_espeak
@pytest.mark.parametrize(
    ("voice", "question", "statement"),
    [
        ("en-us", "shelf?", "shelf."),
        ("en-us+f2", "shelf?", "shelf."),
        ("en-us", "is it on the shelf?", "it is on the shelf."),
        ("en-us+f2", "is it the red cup?", "it is the red cup."),
        # espeak en-us's "cup" is too short and breathy to track (its final rise reads 0.0
        # for the question, 2.8 for the statement): a known miss, not asserted
    ],
)
def test_espeak_question_is_heard(voice: str, question: str, statement: str) -> None:
    v = Voice.parse(voice, rate=150)  # the study's speaking rate
    cfg = ProsodyConfig(question_intonation=True)
    assert sounds_like_question(*synthesize(v, question), cfg)
    assert not sounds_like_question(*synthesize(v, statement), cfg)


def _perception(on: bool) -> SimpleNamespace:
    return SimpleNamespace(cfg=SimpleNamespace(prosody=ProsodyConfig(question_intonation=on)))


def _write(path: Path, samples: np.ndarray) -> Path:
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(RATE)
        w.writeframes(np.asarray(samples, dtype=np.int16).tobytes())
    return path


def test_hook_appends_a_question_mark_when_the_pitch_rises(tmp_path: Path) -> None:
    rising = _write(tmp_path / "up.wav", glide(120.0, 180.0))
    falling = _write(tmp_path / "down.wav", glide(180.0, 120.0))
    assert Perception._intonation(_perception(True), "shelf", rising) == "shelf?"
    assert Perception._intonation(_perception(True), "shelf", falling) == "shelf"
    assert Perception._intonation(_perception(False), "shelf", rising) == "shelf"  # switched off
    assert Perception._intonation(_perception(True), "", rising) == ""  # nothing recognised


@needs_espeak
def test_hook_on_espeak_speech(tmp_path: Path) -> None:
    v = Voice.parse("en-us+f2", rate=150)
    q = synthesize_wav(v, "shelf?", tmp_path / "q.wav")
    s = synthesize_wav(v, "shelf.", tmp_path / "s.wav")
    assert Perception._intonation(_perception(True), "shelf", q) == "shelf?"
    assert Perception._intonation(_perception(True), "shelf", s) == "shelf"


def test_wav_config_turns_it_on_and_text_leaves_it_off() -> None:
    assert group(compose(["perception=wav"]), "perception").prosody.question_intonation is True
    assert group(compose(["perception=text"]), "perception").prosody.question_intonation is False


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("rise_semitones", 100.0),
        ("f0_min", 5.0),
        ("yin_threshold", 0.0),
        ("end_frames", 0),
        ("question_intonation", "yes"),
    ],
)
def test_bad_config_names_the_key(key: str, value: object) -> None:
    with pytest.raises(ValueError, match=rf"perception\.prosody\.{key} = .*allowed"):
        ProsodyConfig(**{key: value})


def test_bad_override_names_the_key() -> None:
    with pytest.raises(Exception, match=r"perception\.prosody\.rise_semitones"):
        group(compose(["perception=wav", "perception.prosody.rise_semitones=99"]), "perception")
    with pytest.raises(ValueError, match="f0_min < f0_max"):
        ProsodyConfig(f0_min=300.0, f0_max=200.0)
