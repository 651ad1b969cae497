"""Interactive trials with a person playing ELD: the paper's Fig. 1 loop, perception to execution.

One trial::

    the room is reset (objects placed at random), the person picks a target object
    repeat until HEL shows an object and the person accepts it, or M turns have passed:
        person's move   -> channel (typed text | WAV file | microphone) -> text + gesture
                        -> perception (DA classifier, action extractor, pointing recognition)
                        -> the perceived intent vector (state, DA, action), shown to the person
        HEL's move      <- the policy, on the tracked state (realistic observation)
                        -> execution (sentence, speech, robot: point / open / take out and show)

Each move is logged as it happens (:class:`~findrl.interaction.log.SessionLog`, the corpus
schema); input that gives the robot nothing to act on (empty, unknown words, a recognition
failure) makes it ask again and is counted, not logged as a move. After the trials, the paper's
survey (:mod:`findrl.interaction.survey`).

Everything the session talks to is passed in (:class:`SessionIO`, the perceiver, the executor),
so a test drives a whole session with a list of lines, and ``python -m findrl.interact`` with
the console.
"""

from __future__ import annotations

import enum
import logging
import random
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Protocol

import torch
from tensordict import TensorDict
from torch import nn

from findrl.corpus.schema import Move
from findrl.interaction.log import SessionLog
from findrl.interaction.survey import SurveyAnswers, ask_survey
from findrl.interaction.tracker import HelMoveResult, TrialTracker
from findrl.task import FindTask, HoAction, Speaker

log = logging.getLogger(__name__)

__all__ = [
    "GIVE_UP",
    "Heard",
    "InputProblem",
    "InteractionConfig",
    "InteractiveSession",
    "SessionIO",
    "SessionResult",
    "TrialResult",
    "parse_gestures",
]


#: The input that gives up the trial (it ends as failed; the session goes on): a person who has
#: lost patience with the robot.
GIVE_UP = "give up"
#: The inputs that end the session.
_QUIT = ("quit", "exit")


@dataclass
class InteractionConfig:
    """An interactive session (the ``interaction`` group)."""

    #: Trials in the session (the paper's participants did 5 to 7).
    trials: int = 5
    #: Turns before a trial counts as failed (the user study counts success within 15).
    max_turns: int = 15
    #: Ask the paper's 15 survey questions at the end.
    survey: bool = True
    #: Times one move may be asked again (empty input, unknown words) before the trial stops
    #: (as failed; the next trial starts).
    max_reprompts: int = 5
    #: Ask the person for the target at the start of each trial (else drawn at random: for
    #: scripted participants); the policy never sees it, the log and success check do.
    ask_target: bool = True
    #: Who is playing (goes into the trial ids).
    participant: str = "p00"
    #: A fixed room for every trial ({object: location}; a lab's own set-up, or a scripted
    #: participant who must know where things are); empty: objects placed at random.
    placement: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("trials", "max_turns"):
            if getattr(self, name) < 1:
                raise ValueError(f"interaction.{name} = {getattr(self, name)!r}: expected >= 1")
        if self.max_reprompts < 0:
            raise ValueError(f"interaction.max_reprompts = {self.max_reprompts!r}: expected >= 0")
        self.placement = dict(self.placement)
        if not re.fullmatch(r"[A-Za-z0-9_.-]+", self.participant):
            raise ValueError(
                f"interaction.participant = {self.participant!r}: expected letters, digits, "
                "'_', '-' or '.'"
            )


class SessionIO(Protocol):
    """How the session talks to the person: ``ask`` raises EOFError when the input ends."""

    def ask(self, prompt: str) -> str: ...

    def tell(self, text: str) -> None: ...


class InputProblem(enum.StrEnum):
    """Why the robot cannot act on an input (it asks again)."""

    unusable = "unusable"  # unreadable audio, a malformed gesture
    nothing_heard = "nothing_heard"  # no words and no gesture
    missed_gesture = "missed_gesture"  # only a gesture, and the camera did not see where
    unknown_words = "unknown_words"  # no word the robot knows
    unresolved_object = "unresolved_object"  # a colour without a kind ("the green one")
    unsure = "unsure"  # the DA classifier is below perception.da.min_confidence
    too_long = "too_long"  # longer than perception's MAX_UTTERANCE_CHARS


@dataclass(frozen=True)
class Heard:
    """One input of the person, as the channel and perception make it out."""

    text: str
    da: str
    action: str
    ot: str | None = None
    l: str | None = None
    pointing: str | None = None
    #: What was really said, where the channel knows it and it differs (a scripted WAV).
    gold_text: str | None = None
    #: What the robot answers when it cannot act on the input (it asks again), else None.
    problem: str | None = None
    #: Why it cannot act on it (set exactly when ``problem`` is).
    problem_kind: InputProblem | None = None
    #: Words the phonetic dictionary corrected (heard -> task word).
    corrections: Mapping[str, str] = field(default_factory=dict)
    #: How sure perception is of the DA it chose (its probability among the DAs it chose
    #: from), where the DA decided the move; None otherwise.
    confidence: float | None = None
    #: The DA classifier's own most probable DA, before perception fits the DA to the
    #: perceived action (a give action allows only its DAs, an acceptance needs a
    #: verification); None where no words were classified.
    classifier_da: str | None = None


class Perceiver(Protocol):
    def perceive(self, line: str, tracker: TrialTracker) -> Heard: ...


class Executor(Protocol):
    def reset(self, placement: Mapping[str, str]) -> None: ...

    def execute(self, move: HelMoveResult) -> tuple[str, list[str]]:
        """Say and do HEL's move; returns the sentence and a description of what was done."""
        ...


@dataclass
class TrialResult:
    trial_id: str
    target: str
    success: bool
    turns: int
    moves: int
    reprompts: int
    #: "success", "wrong_object" (ELD accepted an object that is not the target),
    #: "max_turns", "not_understood" (more than ``max_reprompts`` inputs in a row asked again:
    #: the trial stops, the session goes on), "gave_up" (the person typed ``give up``: the trial
    #: stops as failed, the session goes on), "quit" (the session stops) or "interrupted"
    #: (Ctrl-C during the trial: its moves so far are logged and it counts as not found).
    ended: str


@dataclass
class SessionResult:
    trials: list[TrialResult]
    survey: SurveyAnswers | None
    log_path: Path

    @property
    def success_rate(self) -> float:
        return sum(t.success for t in self.trials) / max(1, len(self.trials))

    def to_dict(self) -> dict[str, object]:
        done = [t for t in self.trials if t.ended not in ("quit", "interrupted")] or self.trials
        return {
            "session/trials": len(self.trials),
            "session/success_rate": self.success_rate,
            "session/avg_turns": sum(t.turns for t in done) / max(1, len(done)),
            "session/avg_moves": sum(t.moves for t in done) / max(1, len(done)),
            "session/reprompts": sum(t.reprompts for t in self.trials),
            "trials": [asdict(t) for t in self.trials],
            "survey": None if self.survey is None else self.survey.to_dict(),
        }

    def to_markdown(self) -> str:
        d = self.to_dict()
        lines = [
            "| trial | target | success | turns | moves | asked again | ended |",
            "|---|---|---|---|---|---|---|",
        ]
        for t in self.trials:
            lines.append(
                f"| {t.trial_id} | {t.target} | {'yes' if t.success else 'no'} | {t.turns} | "
                f"{t.moves} | {t.reprompts} | {t.ended} |"
            )
        lines += [
            "",
            f"success rate {d['session/success_rate']:.0%}, {d['session/avg_turns']:.1f} turns "
            f"and {d['session/avg_moves']:.1f} moves a trial, {d['session/reprompts']} inputs "
            "asked again",
        ]
        if self.survey is not None:
            from findrl.interaction.survey import survey_table

            lines += ["", "## Survey", "", survey_table([self.survey])]
        return "\n".join(lines) + "\n"


_GESTURE = re.compile(r"<\s*(point|keypoints)\s+([^>]*)>", re.IGNORECASE)


def parse_gestures(line: str) -> tuple[str, list[tuple[str, str]]]:
    """Split a typed input into its words and its gestures.

    ``<point drawer>`` is a pointing gesture at a location (the participant's gesture as the
    camera would see it, see :class:`~findrl.interaction.perceive.Perception`), and
    ``<keypoints sx sy sz wx wy wz>`` raw shoulder and wrist keypoints in camera coordinates.
    """
    gestures = [(m.group(1).lower(), m.group(2).strip()) for m in _GESTURE.finditer(line)]
    return _GESTURE.sub(" ", line).strip(), gestures


class InteractiveSession:
    """Runs trials with a person as ELD and ``policy`` as HEL (see the module docstring)."""

    def __init__(
        self,
        task: FindTask,
        policy: nn.Module,
        perceiver: Perceiver,
        executor: Executor,
        io: SessionIO,
        log_path: str | Path,
        cfg: InteractionConfig | None = None,
        *,
        seed: int = 0,
        on_move: Callable[[Move], None] | None = None,
    ) -> None:
        self.task, self.policy, self.perceiver, self.executor = task, policy, perceiver, executor
        self.io, self.cfg = io, cfg or InteractionConfig()
        self.pairs = list(task.hel_pairs)
        self.rng = random.Random(seed)
        self.seed = seed
        self.log = SessionLog(log_path, task.name, f"{task.name}-{self.cfg.participant}")
        self.on_move = on_move
        if self.cfg.placement:
            missing = sorted(set(task.object_names) - set(self.cfg.placement))
            if missing:
                raise ValueError(
                    f"interaction.placement: objects {missing} have no location; a fixed room "
                    f"places every object of task '{task.name}'"
                )
        self.results: list[TrialResult] = []
        self.survey: SurveyAnswers | None = None
        #: The trial in progress as a result with a given ending (None between trials).
        self._progress: Callable[[str], TrialResult] | None = None

    # -- the session ----------------------------------------------------------------------
    def run(self) -> SessionResult:
        """All trials, then the survey. The end of the input stops the session (the log has
        every move so far); a KeyboardInterrupt propagates, and :meth:`result` still holds
        the finished trials and the one in progress (ended "interrupted")."""
        self.results, self.survey = [], None
        try:
            for i in range(self.cfg.trials):
                try:
                    self.results.append(self.run_trial(i))
                except KeyboardInterrupt:
                    if self._progress is not None:
                        self.results.append(self._progress("interrupted"))
                    raise
                if self.results[-1].ended == "quit":
                    break
            if self.cfg.survey and self.results and self.results[-1].ended != "quit":
                self.io.tell("Thank you! A few questions about the interaction, please.")
                self.survey = ask_survey(self.io.ask, self.io.tell)
        except EOFError:
            self.io.tell("(input ended: the session stops; every move so far is logged)")
        return self.result()

    def result(self) -> SessionResult:
        return SessionResult(list(self.results), self.survey, self.log.path)

    def run_trial(self, index: int) -> TrialResult:
        placement = self._placement()
        target = self._target(index)
        self.executor.reset(placement)
        tracker = TrialTracker(self.task, placement, seed=self.seed * 1000 + index)
        trial = self.log.start_trial(placement, target)
        self.io.tell(
            f"--- Trial {index + 1} of {self.cfg.trials}: the objects are in place. Tell the "
            f"robot what you are looking for (type '{GIVE_UP}' to give up this trial, 'quit' "
            "to stop). ---"
        )
        turns = reprompts = 0
        ended = "max_turns"
        self._progress = lambda how: TrialResult(
            trial.id, target, False, turns, len(trial.moves), reprompts, how
        )
        while turns < self.cfg.max_turns:
            heard, asked = self._eld_turn(tracker)
            reprompts += asked
            if isinstance(heard, str):  # the person quit or gave up, or the robot gave up
                ended = heard
                break
            turns += 1
            shown = tracker.last_hel.o if tracker.last_hel is not None else None
            accepted = (
                heard.action == "affirm"
                and tracker.last_hel is not None
                and tracker.last_hel.action == "verify_o"
                and shown is not None
            )
            tracker.eld_move(heard.action, heard.da, ot=heard.ot, l=heard.l)
            self._show_intent(heard, tracker)
            self._log_eld(heard, tracker)
            if accepted:
                ended = "success" if shown == target else "wrong_object"
                self.io.tell("HEL: Here you go!")
                break
            self._hel_turn(tracker)
        self._progress = None
        success = ended == "success"
        self.io.tell(
            f"--- Trial {index + 1}: {'found the ' + target if success else 'not found'} "
            f"in {turns} turns ---"
        )
        return TrialResult(trial.id, target, success, turns, len(trial.moves), reprompts, ended)

    # -- ELD ------------------------------------------------------------------------------
    def _eld_turn(self, tracker: TrialTracker) -> tuple[Heard | str, int]:
        """The person's next usable move, or why the trial ends ("quit", "gave_up",
        "not_understood"), and how often the robot asked again."""
        asked = 0
        while True:
            line = self.io.ask("ELD> ")
            said = " ".join(line.lower().split())
            if said in _QUIT:
                return "quit", asked
            if said == GIVE_UP:
                return "gave_up", asked
            heard = self.perceiver.perceive(line, tracker)
            if heard.problem is None:
                return heard, asked
            asked += 1
            log.info("asked again (%s): %r", heard.problem, line)
            if asked > self.cfg.max_reprompts:
                self.io.tell("HEL: I'm sorry, I can't understand. Let's stop this trial.")
                return "not_understood", asked
            self.io.tell(f"HEL: {heard.problem}")

    def _show_intent(self, heard: Heard, tracker: TrialTracker) -> None:
        """The perceived intent vector the policy acts on: HEL's state after ELD's move, ELD's
        DA and action (the paper's Fig. 1), and what perception made of the input."""
        ot, l, o = tracker.state
        extra = ""
        if heard.corrections:
            extra = " corrected " + ", ".join(f"{a}->{b}" for a, b in heard.corrections.items())
        self.io.tell(
            f"  perceived intent: state (O_T, L, O) = ({ot}, {l}, {o}), DA = {heard.da}, "
            f"action = {heard.action}  [heard {heard.text!r}; O_T {heard.ot or '-'}, "
            f"L {heard.l or '-'}, pointing {heard.pointing or '-'}{extra}]"
        )

    def _log_eld(self, heard: Heard, tracker: TrialTracker) -> None:
        text = heard.text
        said = heard.gold_text if heard.gold_text is not None else heard.text
        if heard.da == "none" and text.strip():
            # words with no dialogue act (a filler, "erm", "let me think"): in the corpus
            # schema that is ELD's silent move; the words said go into its gold text
            text = ""
        gold = {"text": said} if said != text else None
        move = Move(
            Speaker.ELD,
            text,
            heard.da if text.strip() or heard.da == "none" else "none",
            heard.action,
            tracker.state,
            ot=heard.ot,
            l=heard.l,
            pointing=heard.pointing,
            gold=gold,
        )
        self._add(move)

    # -- HEL ------------------------------------------------------------------------------
    def _hel_turn(self, tracker: TrialTracker) -> None:
        action, da = self._choose(tracker)
        result = tracker.hel_move(action, da)
        text, did = self.executor.execute(result)
        self.io.tell(f"HEL: {text}" + (f"  [{'; '.join(did)}]" if did else ""))
        spec = self.task.hel_action(action)
        ho, ho_target = None, None
        if spec.ho is not None:
            ho_target = result.o if spec.ho_target == "object" else result.l
            if spec.ho is HoAction.hold_up:
                ho_target = self._held_object(result)
            ho = spec.ho if ho_target is not None else None
        pointing = result.l if spec.pointing == "location" else None
        self._add(
            Move(
                Speaker.HEL,
                text,
                da if text.strip() else "none",
                action,
                tracker.state,
                ot=result.ot,
                l=result.l,
                o=result.o,
                pointing=pointing,
                ho_action=ho,
                ho_target=ho_target if ho is not None else None,
            )
        )

    def _choose(self, tracker: TrialTracker) -> tuple[str, str]:
        inputs = tracker.observation(self.pairs)
        td = TensorDict({k: v for k, v in inputs.items()}, batch_size=[1])
        with torch.no_grad():
            idx = int(self.policy(td).get("action").reshape(-1)[0])
        mask = inputs["action_mask"][0]
        if not bool(mask[idx]):
            # a move whose precondition fails has no effect in the env; with a person the
            # robot asks for what it lacks instead
            need = self.task.hel_action(self.pairs[idx][0]).requires
            missing = "request_ot" if "ot" in need and not tracker.ot_given else "request_l"
            log.warning(
                "policy chose %s, which breaks a precondition: %s", self.pairs[idx], missing
            )
            idx = next(i for i, (a, _) in enumerate(self.pairs) if a == missing)
        return self.pairs[idx]

    def _held_object(self, result: HelMoveResult) -> str | None:
        ot = result.ot
        if ot is None:
            return None
        if self.task.has("object", ot):
            return ot
        same = self.task.objects_of_kind(ot)
        return same[0].name if same else None

    # -- world ----------------------------------------------------------------------------
    def _placement(self) -> dict[str, str]:
        if self.cfg.placement:
            return dict(self.cfg.placement)
        locs = self.task.location_names
        return {o: self.rng.choice(locs) for o in self.task.object_names}

    def _target(self, index: int) -> str:
        names = self.task.object_names
        if not self.cfg.ask_target:
            return self.rng.choice(names)
        while True:
            answer = self.io.ask(
                f"Trial {index + 1}: which object will you look for? ({', '.join(names)}) "
            )
            choice = answer.strip().lower().replace(" ", "_")
            if choice in names:
                return choice
            self.io.tell(f"Please type one of: {', '.join(names)}")

    def _add(self, move: Move) -> None:
        self.log.add(move)
        if self.on_move is not None:
            self.on_move(move)


def lines_io(lines: Sequence[str], echo: Callable[[str], None] | None = None) -> SessionIO:
    """A :class:`SessionIO` over scripted lines (tests, replay); ``echo`` sees every output."""
    it: Iterator[str] = iter(lines)

    class _Lines:
        def ask(self, prompt: str) -> str:
            try:
                return next(it)
            except StopIteration:
                raise EOFError from None

        def tell(self, text: str) -> None:
            if echo is not None:
                echo(text)

    return _Lines()
