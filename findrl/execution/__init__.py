"""Execution: what the robot says and does for a HEL move (paper §5.1).

* :class:`TextGenerator`: HEL's (DA, action) worded in the corpus' phrasing;
* :class:`RobotBackend` (``make_robot``): the physical part (point, open, take out and show),
  ``none`` (:class:`LoggingRobot`) or ``pybullet`` (:class:`PybulletRobot`, a simulated room);
* :class:`TextToSpeech` / :class:`SilentSpeech`: speaking the sentence.

``PybulletRobot`` is imported on first use (pybullet is heavier than the rest); the speech
engine (pyttsx3) only when a :class:`TextToSpeech` starts.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from findrl.execution.robot import (
    ExecutionRecord,
    LoggingRobot,
    Motion,
    MotionResult,
    PhysicalAction,
    RobotBackend,
    RobotBackendKind,
    RobotConfig,
    make_robot,
)
from findrl.execution.synthesis import (
    SilentSpeech,
    Speech,
    SpeechOutputError,
    TextToSpeech,
    TtsConfig,
    make_speech,
)
from findrl.execution.text_generator import ROBOT_STYLE, TextGenerator, TextGeneratorConfig

if TYPE_CHECKING:
    from findrl.execution.pybullet_robot import PybulletRobot

#: Names imported from their module on first use.
_LAZY = {
    "PybulletRobot": "findrl.execution.pybullet_robot",
}

__all__ = [
    "ROBOT_STYLE",
    "ExecutionRecord",
    "LoggingRobot",
    "Motion",
    "MotionResult",
    "PhysicalAction",
    "PybulletRobot",
    "RobotBackend",
    "RobotBackendKind",
    "RobotConfig",
    "SilentSpeech",
    "Speech",
    "SpeechOutputError",
    "TextGenerator",
    "TextGeneratorConfig",
    "TextToSpeech",
    "TtsConfig",
    "make_robot",
    "make_speech",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
