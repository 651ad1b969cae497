"""The execution side of a session: HEL's move as a sentence, speech and a robot's motions."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field

from findrl.execution.robot import RobotBackend
from findrl.execution.synthesis import Speech, TtsConfig
from findrl.execution.text_generator import TextGenerator, TextGeneratorConfig
from findrl.interaction.tracker import HelMoveResult
from findrl.task import FindTask

log = logging.getLogger(__name__)

__all__ = ["ExecutionConfig", "MoveExecutor"]


@dataclass
class ExecutionConfig:
    """How HEL's moves are worded and spoken (the ``execution`` group; the robot has its own)."""

    text: TextGeneratorConfig = field(default_factory=TextGeneratorConfig)
    speech: TtsConfig = field(default_factory=TtsConfig)


class MoveExecutor:
    """Words HEL's move (:class:`TextGenerator`), speaks it and has the robot act it out.

    The robot acts first and the sentence is spoken while it shows the result, as the paper's
    Baxter "performs physical actions while speaking the generated speech".
    """

    def __init__(
        self, task: FindTask, text: TextGenerator, speech: Speech, robot: RobotBackend
    ) -> None:
        self.task, self.text, self.speech, self.robot = task, text, speech, robot
        self._kind_said = False

    def reset(self, placement: Mapping[str, str]) -> None:
        self.robot.reset(placement)
        self._kind_said = False

    def execute(self, move: HelMoveResult) -> tuple[str, list[str]]:
        spec = self.task.hel_action(move.action)
        l = move.l if move.l is not None else None
        record = self.robot.execute(move.action, ot=move.ot, l=l, o=move.o)
        da, action = move.da, move.action
        if action == "verify_o" and move.o is None:
            # the search found nothing to show: the robot says so (HEL's "not here" phrasing)
            # instead of presenting an object; the logged move stays the verify_o it was
            da, action = "state_n", "negate"
        sentence = self.text.generate(
            da,
            action,
            ot=move.ot,
            l=l,
            o=move.o,
            pointing=spec.pointing is not None and l is not None,
            kind_mentioned=self._kind_said,
        )
        self._kind_said = self._kind_said or move.ot is not None
        if sentence:
            try:
                self.speech.say(sentence)
            except Exception as e:  # no audio device mid-session: the text is still shown
                log.warning("speech output failed (%s): %s", e, sentence)
        return sentence, record.describe()
