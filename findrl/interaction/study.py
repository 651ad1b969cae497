"""The user study's measures (paper §5.3, Table "Results of the preliminary user study").

Computed per participant from the session log (``session.jsonl``: the ELD moves as the robot
perceived them, HEL's moves) and the participant's gold record
(:class:`~findrl.interaction.virtual.ParticipantRecord`: every input as said and meant, what
perception made of it, and the true situation at each HEL move). Definitions as implemented:

* **Input** — one participant move: a line the session asked for. Inputs the robot could not
  act on and *asked again* for are inputs too (the paper's non-understandings); they get no
  logged move. Every input gets one response: the HEL move after it, the robot's "could you
  say it again?", or its "here you go" when it takes the input as accepting the object shown.
* **Participants** — each plays as a persona (``study.personas``, participant i the i-th mod
  their number): ``corpus`` (the corpus' ELD, worded by the corpus grammar) or a held-out
  persona of :mod:`findrl.participants.personas`; the report gives every measure per persona
  beside the pooled one. A trial the participant *gave up* (impatient) is a failure.
* **Turns** — inputs per trial (one human move and the robot's response), so asked-again
  inputs count; **moves** — logged moves per trial. **Success** — the robot closed the trial on
  the target (HEL showed it and took ELD's affirmation) within ``max_turns`` inputs; where
  ELD changed its mind, the final target (the record's ``final_targets``) is the target.
* **Wrong DA** — a taken-in input whose perceived DA is none of its gold DAs (denominator:
  the inputs taken in; an asked-again input has no DA). An input has one gold DA, except a
  negation with a correction ("no, shelf", "no, try the cabinet", "hang on, I meant the red
  cup"), which carries two (:func:`~findrl.interaction.virtual.acceptable_das`, the record's
  ``das``): its negation's DA (``reply_n``, ``state_n``, ``clarify``) and the DA of the give
  action it words (``instruct``, or ``query_yn`` for a question). Perception rightly takes
  such a correction for the give action it names, whose DAs hold no negation, so with the
  negation's DA alone it could never be right. Two more moves carry two or three: a
  location given right after HEL asked where to look (``instruct`` and ``reply_w``), and a
  give worded as an indirect request ("can you bring me the red cup?": ``instruct`` and
  ``query_yn``, the personas' and the corpus' conventions). **Wrong DA (single label)** —
  ``wrong_da_single_label``, reported beside it: the perceived DA differs from the primary
  gold DA (``da``, the one the session log's corpus format would hold), every correction
  perceived as a give counting as wrong. **Wrong DA (classifier)** — the same two with the DA
  classifier's own most probable DA
  (:attr:`~findrl.interaction.session.Heard.classifier_da`) instead of the perceived one,
  which perception fits to the perceived action; the paper's classifier gave its DA alone. An
  input without words (a gesture) keeps its perceived DA.
* **SSRE** — an input with speech whose recognised words differ from the gold words, where the
  error changed what the move gives: the robot asked again for it (for anything but a gesture),
  or it took it in with another (action, O_T, L) than the gold one *and* the action extractor
  finds another (action, O_T, L) in the recognised words than in the gold words (so the
  recognition, not extraction, lost or changed a task word). Denominator: all inputs.
* **Wrong pointing** — a gesture the pointing recogniser missed or took for another location.
  Denominator: gestures made.
* **Non-eligible response** — judged against the true situation, the first rule that holds
  (:class:`ResponseRule`). The session's own: ``asked_again``; ``wrong_close`` (the robot ended
  the trial although ELD did not accept the target); ``missed_acceptance`` (ELD accepted the
  target shown, the robot went on). Then the rules of :mod:`findrl.envs.eligibility`, in
  their meaning: ``precondition`` (verify O_T / L / O before ELD *said* O_T / L / both, in any
  input of the trial); ``redundant_request_ot`` (request O_T while HEL holds the target: its
  O_T, replayed from the log, is ELD's object); ``redundant_request_l`` (request L while HEL
  holds the location ELD has in mind); ``unprompted_response`` (acknowledge / affirm / negate
  answering an empty ELD move, except HEL's "not here" after its own search); ``ignored_move``
  (HEL waits after a task move). Denominator: inputs (one response each).
* **Error-free input** — taken in with a gold DA, the gold action (a negation with a
  correction perceived as the give action of the same slots counts as right: perception words
  it so), the gold O_T and L, every gesture recognised, and no SSRE. **RL policy accuracy**
  (the paper's first approach): the share of eligible responses among the responses to
  error-free inputs; **caused by the policy**: those responses' non-eligible share of all
  non-eligible responses.
"""

from __future__ import annotations

import enum
import json
import logging
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from findrl.corpus.schema import Move, Trial
from findrl.interaction.session import InputProblem
from findrl.interaction.virtual import GoldInput, HelContext, ParticipantConfig, ParticipantRecord
from findrl.participants.personas import PERSONAS
from findrl.perception.phonetic import tokenize
from findrl.perception.recognition import word_errors
from findrl.perception.voices import HELD_OUT, VOICE_SET, Voice, VoiceError
from findrl.task import FindTask, Speaker
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger(__name__)

__all__ = [
    "CORPUS_PARTICIPANT",
    "PAPER_USER_STUDY",
    "InputVerdict",
    "ResponseRule",
    "StudyConfig",
    "StudyCounts",
    "UserStudyReport",
    "judge_input",
    "measure_session",
]

#: The paper's Table (its user study; RL accuracy by the first approach: 98.11 %).
PAPER_USER_STUDY: Mapping[str, float] = {
    "avg_turns": 6.3,
    "success_rate": 0.96,
    "non_eligible": 0.098,
    "ssre": 0.064,
    "wrong_da": 0.1514,
    "wrong_pointing": 0.1364,
    "policy_accuracy": 0.9811,
    "by_policy": 0.1522,
}


#: ``study.personas``' name of the corpus' ELD (the participant without a persona).
CORPUS_PARTICIPANT = "corpus"


def _all_participants() -> list[str]:
    return [CORPUS_PARTICIPANT, *PERSONAS]


def _all_voices() -> list[str]:
    """The speech bench's voices (:data:`~findrl.perception.voices.VOICE_SET`, the held-out
    ``flite:slt`` among them), at the participant's speed."""
    return [f"{v.engine}:{v.name}" for v in VOICE_SET]


@dataclass
class StudyConfig:
    """The user study (the ``study`` group)."""

    #: Virtual participants (the paper had 12 people doing 5 to 7 trials each).
    participants: int = 12
    trials: int = 6
    #: Participant i plays with seed ``seed + i`` (its room, targets, words, the gestures'
    #: noise and the robot's searches).
    seed: int = 0
    #: Each participant's own room (else every participant gets ``interaction.placement``).
    own_room: bool = True
    #: The corpus' ELD (its probabilities; the channel and voice are every participant's).
    participant: ParticipantConfig = field(default_factory=ParticipantConfig)
    #: Who plays: participant i is ``personas[i % len(personas)]``, ``corpus`` (the corpus'
    #: ELD) or a persona's name (its default parameters). Default: the corpus' ELD and every
    #: persona; ``[corpus]`` is the study of the corpus' ELD alone.
    personas: list[str] = field(default_factory=_all_participants)
    #: Who speaks (channel ``wav``): participant i speaks with ``voices[i % len(voices)]``
    #: (:meth:`~findrl.perception.voices.Voice.parse`: ``engine:name``, a bare espeak-ng
    #: name, optionally ``@wpm``; without it, ``participant.speed``). Default: the speech
    #: bench's five voices, two espeak-ng and three flite, the held-out ``flite:slt`` among
    #: them; ``[en-us]`` is espeak-ng's plain voice alone. Ignored for typed text.
    voices: list[str] = field(default_factory=_all_voices)

    def __post_init__(self) -> None:
        for name in ("participants", "trials"):
            if getattr(self, name) < 1:
                raise ValueError(f"study.{name} = {getattr(self, name)!r}: expected >= 1")
        self.personas = list(self.personas)
        if not self.personas:
            raise ValueError(
                f"study.personas = []: expected at least one of {', '.join(_all_participants())}"
            )
        for i, name in enumerate(self.personas):
            if name != CORPUS_PARTICIPANT and name not in PERSONAS:
                raise ValueError(
                    f"study.personas[{i}] = {name!r}: unknown participant; allowed: "
                    f"{', '.join(_all_participants())}"
                )
        self.voices = [str(v) for v in self.voices]
        if not self.voices:
            raise ValueError(
                f"study.voices = []: expected at least one voice, e.g. {', '.join(_all_voices())}"
            )
        for i, spec in enumerate(self.voices):
            try:
                Voice.parse(spec)
            except VoiceError as e:
                raise ValueError(f"study.voices[{i}] = {spec!r}: {e}") from None

    def persona_of(self, i: int) -> str:
        """The persona participant ``i`` plays."""
        return self.personas[i % len(self.personas)]

    def voice_of(self, i: int) -> str:
        """The voice participant ``i`` speaks with (channel ``wav``)."""
        return self.voices[i % len(self.voices)]


class ResponseRule(enum.StrEnum):
    """Why a response is non-eligible (checked in this order; the first that holds)."""

    asked_again = "asked_again"
    wrong_close = "wrong_close"
    missed_acceptance = "missed_acceptance"
    precondition = "precondition"
    redundant_request_ot = "redundant_request_ot"
    redundant_request_l = "redundant_request_l"
    unprompted_response = "unprompted_response"
    ignored_move = "ignored_move"


_GIVES_OT = frozenset({"give_ot", "give_ot_l"})
_GIVES_L = frozenset({"give_l", "give_ot_l"})
_RESPONSES = frozenset({"acknowledge", "affirm", "negate"})


@dataclass
class StudyCounts:
    """Counts of one or more sessions (they add up: :meth:`add`)."""

    participants: int = 0
    trials: int = 0
    successes: int = 0
    inputs: int = 0
    taken_in: int = 0
    moves: int = 0
    asked_again: int = 0
    #: The perceived (classifier's) DA is none of the input's gold DAs.
    wrong_da: int = 0
    wrong_classifier_da: int = 0
    #: ... differs from its primary gold DA (the single-label count).
    wrong_da_single_label: int = 0
    wrong_classifier_da_single_label: int = 0
    #: Of the wrong DAs: a negation with a correction perceived as the give action it names
    #: but with neither of its DAs, and the others on words recognised wrong (speech).
    wrong_da_correction: int = 0
    wrong_da_misheard: int = 0
    ssre: int = 0
    gestures: int = 0
    wrong_pointing: int = 0
    non_eligible: int = 0
    error_free: int = 0
    error_free_non_eligible: int = 0
    #: Trials the participant gave up (impatient; failures).
    gave_up: int = 0
    #: Spoken inputs' gold words and the recognition's word errors (substitutions, deletions,
    #: insertions against them): word accuracy = 1 - errors / words.
    words: int = 0
    word_errors: int = 0
    rules: Counter[str] = field(default_factory=Counter)

    def add(self, other: StudyCounts) -> None:
        for name in self.__dataclass_fields__:
            if name == "rules":
                self.rules.update(other.rules)
            else:
                setattr(self, name, getattr(self, name) + getattr(other, name))


def _is_gesture_problem(heard: Mapping[str, Any]) -> bool:
    return heard.get("problem_kind") == InputProblem.missed_gesture


def _ssre(g: GoldInput) -> bool:
    if not g.text.strip() or g.heard is None:
        return False
    if tokenize(g.heard["text"]) == tokenize(g.text):
        return False
    if not g.accepted:
        return not _is_gesture_problem(g.heard)
    if _meaning_right(g):
        return False
    return g.words_gold is not None and g.words_gold != g.words_heard


def _recognised(g: GoldInput) -> bool:
    """A spoken input whose words went through the recogniser (not a gesture alone, nor a
    line refused before recognition)."""
    return (
        bool(g.text.strip())
        and g.heard is not None
        and g.heard.get("problem_kind") not in (InputProblem.unusable, InputProblem.too_long)
    )


def _correction_as_give(g: GoldInput) -> bool:
    """A negation that names a value (a correction), perceived as a give action."""
    return (
        g.action == "negate"
        and (g.ot is not None or g.l is not None)
        and g.heard is not None
        and g.heard["action"] in _GIVES_OT | _GIVES_L
    )


def _misheard(g: GoldInput) -> bool:
    assert g.heard is not None
    return tokenize(g.heard["text"]) != tokenize(g.text)


def _meaning_right(g: GoldInput) -> bool:
    """Perceived action, O_T and L are the gold ones (a correction may read as a give)."""
    h = g.heard
    assert h is not None
    action = g.action
    if action == "negate" and (g.ot is not None or g.l is not None):
        action = {(True, False): "give_ot", (False, True): "give_l"}.get(
            (g.ot is not None, g.l is not None), "give_ot_l"
        )
    return (h["action"], h["ot"], h["l"]) == (action, g.ot, g.l)


def _pointing_right(g: GoldInput) -> bool:
    return all(want == got for want, got in g.gestures if want is not None)


def _error_free(g: GoldInput) -> bool:
    if not g.accepted or g.heard is None:
        return False
    return _heard_da(g) in g.das and _meaning_right(g) and _pointing_right(g) and not _ssre(g)


@dataclass(frozen=True)
class InputVerdict:
    """What went wrong with one input (see the module docstring)."""

    wrong_da: bool
    wrong_classifier_da: bool
    ssre: bool
    wrong_pointing: int
    error_free: bool
    #: The same as ``wrong_da`` / ``wrong_classifier_da`` against the primary gold DA alone.
    wrong_da_single_label: bool = False
    wrong_classifier_da_single_label: bool = False


def judge_input(g: GoldInput) -> InputVerdict:
    """The perception errors of one input of a participant's record."""
    wrong = sum(want != got for want, got in g.gestures if want is not None)
    classifier = g.heard.get("classifier_da") if g.heard is not None else None
    heard, by_classifier = _heard_da(g), classifier or _heard_da(g)
    return InputVerdict(
        g.accepted and heard not in g.das,
        g.accepted and by_classifier not in g.das,
        _ssre(g),
        wrong,
        _error_free(g),
        wrong_da_single_label=g.accepted and heard != g.da,
        wrong_classifier_da_single_label=g.accepted and by_classifier != g.da,
    )


def _heard_da(g: GoldInput) -> str:
    return str(g.heard["da"]) if g.heard is not None else "none"


def _trial_index(trial: Trial) -> int:
    try:
        return int(trial.id.rsplit("-", 1)[1])
    except (IndexError, ValueError):
        raise ValueError(
            f"trial id {trial.id!r}: expected a session trial id ending in '-NNN'"
        ) from None


def _judge(
    task: FindTask,
    trial: Trial | None,
    target: str,
    inputs: Sequence[GoldInput],
    hel_ctx: Mapping[int, HelContext],
) -> list[ResponseRule | None]:
    """One entry per input: the rule its response breaks, or None (eligible)."""
    moves: list[Move] = trial.moves if trial is not None else []
    # HEL's O_T / L before each move, replayed from the log as the tracker keeps them
    hel_ot: list[str | None] = []
    hel_loc: list[str | None] = []
    ot = loc = None
    for m in moves:
        hel_ot.append(ot)
        hel_loc.append(loc)
        if m.speaker is Speaker.ELD:
            ot = m.ot if m.action in _GIVES_OT else ot
            loc = m.l if m.action in _GIVES_L else loc
        elif m.action == "request_ot":
            ot = None
        elif m.action == "request_l":
            loc = None
        elif m.action in ("verify_l", "verify_o"):
            loc = m.l
        elif m.action == "negate" and m.l is not None:
            loc = None
    out: list[ResponseRule | None] = []
    for g in inputs:
        if not g.accepted:
            out.append(ResponseRule.asked_again)
            continue
        assert g.move is not None
        prev = moves[g.move - 1] if g.move >= 1 else None
        accepts = (
            g.action == "affirm"
            and prev is not None
            and prev.speaker is Speaker.HEL
            and prev.action == "verify_o"
            and prev.o == target
        )
        if g.move + 1 >= len(moves):  # nothing after it: the robot closed the trial
            closed = (
                prev is not None and prev.action == "verify_o" and moves[g.move].action == "affirm"
            )
            out.append(None if not closed or accepts else ResponseRule.wrong_close)
            continue
        h = moves[g.move + 1]
        ctx = hel_ctx.get(g.move + 1)
        if ctx is None:
            raise ValueError(
                f"participant record: no HEL context for move {g.move + 1} of trial {g.trial}"
            )
        out.append(
            _rule(task, h, g, prev, ctx, accepts, hel_ot[g.move + 1], hel_loc[g.move + 1], target)
        )
    return out


def _rule(
    task: FindTask,
    h: Move,
    g: GoldInput,
    prev: Move | None,
    ctx: HelContext,
    accepts: bool,
    hel_ot: str | None,
    hel_loc: str | None,
    target: str,
) -> ResponseRule | None:
    a = h.action
    if accepts:
        return ResponseRule.missed_acceptance
    need = task.hel_action(a).requires
    if ("ot" in need and not ctx.ot_given) or ("l" in need and not ctx.l_given):
        return ResponseRule.precondition
    if a == "request_ot" and hel_ot is not None and hel_ot == target:
        return ResponseRule.redundant_request_ot
    if a == "request_l" and hel_loc is not None and hel_loc == ctx.in_mind:
        return ResponseRule.redundant_request_l
    searched = (
        prev is not None
        and prev.speaker is Speaker.HEL
        and prev.action
        in (
            "verify_l",
            "verify_o",
        )
    )
    empty = g.action == "none" and g.da == "none"
    if a in _RESPONSES and empty and not (a == "negate" and searched):
        return ResponseRule.unprompted_response
    if a == "none" and g.action != "none":
        return ResponseRule.ignored_move
    return None


def measure_session(
    task: FindTask,
    trials: Iterable[Trial],
    record: ParticipantRecord,
    *,
    max_turns: int = 15,
) -> StudyCounts:
    """The counts of one participant's session (see the module docstring)."""
    logged = {_trial_index(t): t for t in trials}
    c = StudyCounts(participants=1, trials=len(record.targets))
    c.gave_up = len(set(record.gave_up))
    for i, told in enumerate(record.targets):
        trial = logged.get(i)
        if trial is not None and trial.target != told:
            raise ValueError(
                f"trial {trial.id}: target {trial.target!r} in the log, {told!r} in the "
                "participant's record"
            )
        target = record.final_target(i)
        inputs = [g for g in record.inputs if g.trial == i]
        ctx = {h.move: h for h in record.hel if h.trial == i}
        rules = _judge(task, trial, target, inputs, ctx)
        c.inputs += len(inputs)
        c.moves += len(trial.moves) if trial is not None else 0
        closed_on_target = (
            trial is not None
            and len(trial.moves) >= 2
            and trial.moves[-1].speaker is Speaker.ELD
            and trial.moves[-1].action == "affirm"
            and trial.moves[-2].action == "verify_o"
            and trial.moves[-2].o == target
        )
        c.successes += int(closed_on_target and len(inputs) <= max_turns)
        for g, rule in zip(inputs, rules, strict=True):
            if record.voice and _recognised(g):
                e = word_errors(tokenize(g.text), tokenize(g.heard["text"]))  # type: ignore[index]
                c.words += e.reference_words
                c.word_errors += e.errors
            c.taken_in += int(g.accepted)
            c.asked_again += int(not g.accepted)
            v = judge_input(g)
            c.wrong_da += int(v.wrong_da)
            c.wrong_classifier_da += int(v.wrong_classifier_da)
            c.wrong_da_single_label += int(v.wrong_da_single_label)
            c.wrong_classifier_da_single_label += int(v.wrong_classifier_da_single_label)
            if v.wrong_da:
                if _correction_as_give(g):
                    c.wrong_da_correction += 1
                elif record.voice and _recognised(g) and _misheard(g):
                    c.wrong_da_misheard += 1
            c.ssre += int(v.ssre)
            c.gestures += sum(want is not None for want, _ in g.gestures)
            c.wrong_pointing += v.wrong_pointing
            if rule is not None:
                c.non_eligible += 1
                c.rules[rule.value] += 1
            if v.error_free:
                c.error_free += 1
                c.error_free_non_eligible += int(rule is not None)
    return c


def _rate(n: int, d: int) -> float | None:
    return n / d if d else None


def study_measures(c: StudyCounts) -> dict[str, float | None]:
    """The study's measures of counts ``c`` (see the module docstring)."""
    return {
        "avg_turns": _rate(c.inputs, c.trials),
        "avg_moves": _rate(c.moves, c.trials),
        "success_rate": _rate(c.successes, c.trials),
        "non_eligible": _rate(c.non_eligible, c.inputs),
        "ssre": _rate(c.ssre, c.inputs),
        "wrong_da": _rate(c.wrong_da, c.taken_in),
        "wrong_da_classifier": _rate(c.wrong_classifier_da, c.taken_in),
        "wrong_da_single_label": _rate(c.wrong_da_single_label, c.taken_in),
        "wrong_da_classifier_single_label": _rate(c.wrong_classifier_da_single_label, c.taken_in),
        "wrong_pointing": _rate(c.wrong_pointing, c.gestures),
        "policy_accuracy": _rate(c.error_free - c.error_free_non_eligible, c.error_free),
        "by_policy": _rate(c.error_free_non_eligible, c.non_eligible),
        "asked_again": _rate(c.asked_again, c.inputs),
        "gave_up": _rate(c.gave_up, c.trials),
        "word_accuracy": None if not c.words else 1.0 - c.word_errors / c.words,
    }


@dataclass
class UserStudyReport:
    """The study's table: one row per (policy, channel) configuration, and per persona."""

    policy: str
    channel: str
    counts: StudyCounts
    seconds: float = 0.0
    #: The counts of each persona's participants (``corpus``: the corpus' ELD).
    by_persona: dict[str, StudyCounts] = field(default_factory=dict)
    #: The counts of each voice's participants (channel ``wav``; ``engine:name@wpm``).
    by_voice: dict[str, StudyCounts] = field(default_factory=dict)

    def measures(self) -> dict[str, float | None]:
        return study_measures(self.counts)

    def to_json(self, path: str | Path | None = None) -> dict[str, Any]:
        c = self.counts
        d: dict[str, Any] = {
            "policy": self.policy,
            "channel": self.channel,
            "measures": self.measures(),
            "counts": {k: getattr(c, k) for k in c.__dataclass_fields__ if k != "rules"},
            "non_eligible_by_rule": dict(sorted(c.rules.items())),
            "by_persona": {
                name: {
                    "measures": study_measures(pc),
                    "counts": {k: getattr(pc, k) for k in pc.__dataclass_fields__ if k != "rules"},
                    "non_eligible_by_rule": dict(sorted(pc.rules.items())),
                }
                for name, pc in self.by_persona.items()
            },
            "by_voice": {
                name: {
                    "measures": study_measures(vc),
                    "counts": {k: getattr(vc, k) for k in vc.__dataclass_fields__ if k != "rules"},
                }
                for name, vc in self.by_voice.items()
            },
            "seconds": self.seconds,
            "paper": dict(PAPER_USER_STUDY),
        }
        if path is not None:
            atomic_write_text(path, json.dumps(d, indent=2) + "\n")
        return d

    def to_markdown(self, path: str | Path | None = None) -> str:
        m, c = self.measures(), self.counts

        def pct(v: float | None) -> str:
            return "-" if v is None else f"{100 * v:.2f}%"

        def row(name: str, v: Mapping[str, float | None]) -> str:
            turns = "-" if v["avg_turns"] is None else f"{v['avg_turns']:.1f}"
            cells = [pct(v[k]) for k in ("success_rate", "non_eligible", "ssre", "wrong_da")]
            cells += [pct(v["wrong_pointing"]), pct(v["policy_accuracy"])]
            return f"| {name} | {turns} | " + " | ".join(cells) + " |"

        lines = [
            "| | Avg. #Turns | Success Rate | Non-eligible Actions | SSREs | Wrong DAs | "
            "Wrong Pointing | RL Policy Acc. |",
            "|---|---|---|---|---|---|---|---|",
            row(f"{self.policy} ({self.channel})", m),
            row("paper", PAPER_USER_STUDY),
            "",
            f"{c.participants} participants, {c.trials} trials, {c.inputs} inputs "
            f"({c.asked_again} asked again), {c.moves} logged moves "
            f"({m['avg_moves'] or 0:.1f} a trial), {c.gestures} gestures; "
            f"{c.error_free} error-free inputs, {c.error_free_non_eligible} of whose responses "
            f"were non-eligible: {pct(m['by_policy'])} of the {c.non_eligible} non-eligible "
            "responses are the policy's (paper 15.22%).",
            "",
            "Wrong DAs: a perceived DA that is none of the input's gold DAs (a correction "
            "carries its negation's DA and its give action's); against the primary gold DA "
            f"alone (single label) {pct(m['wrong_da_single_label'])}. Of the DA classifier "
            "alone (its most probable DA, before perception fits it to the perceived action): "
            f"{pct(m['wrong_da_classifier'])}, single label "
            f"{pct(m['wrong_da_classifier_single_label'])}. Of the "
            f"{c.wrong_da} wrong DAs, {c.wrong_da_correction} are negations with a correction "
            "perceived as the give action they name with neither of their DAs, "
            f"{c.wrong_da_misheard} are on words recognised wrong, "
            f"{c.wrong_da - c.wrong_da_correction - c.wrong_da_misheard} on words heard right.",
            "",
            "Non-eligible responses by rule: "
            + (", ".join(f"{k} {v}" for k, v in sorted(c.rules.items())) or "none"),
        ]
        if self.by_persona:
            lines += ["", *self._persona_table(pct)]
        if self.by_voice:
            lines += ["", *self._voice_table(pct)]
        text = "\n".join(lines) + "\n"
        if path is not None:
            atomic_write_text(path, text)
        return text

    def _persona_table(self, pct: Callable[[float | None], str]) -> list[str]:
        """One row per persona (in the study's order) and the pooled row."""
        lines = [
            "By participant persona (corpus: the corpus' ELD; the others held out):",
            "",
            "| persona | participants | trials | Avg. #Turns | Success Rate | Gave up | "
            "Non-eligible Actions | SSREs | Wrong DAs | Wrong DAs (single label) | "
            "Wrong DAs (classifier) | Wrong Pointing |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        rows = [*self.by_persona.items(), ("pooled", self.counts)]
        for name, pc in rows:
            v = study_measures(pc)
            turns = "-" if v["avg_turns"] is None else f"{v['avg_turns']:.1f}"
            cells = [
                pct(v[k])
                for k in (
                    "success_rate",
                    "gave_up",
                    "non_eligible",
                    "ssre",
                    "wrong_da",
                    "wrong_da_single_label",
                    "wrong_da_classifier",
                    "wrong_pointing",
                )
            ]
            lines.append(
                f"| {name} | {pc.participants} | {pc.trials} | {turns} | "
                + " | ".join(cells)
                + " |"
            )
        return lines

    def _voice_table(self, pct: Callable[[float | None], str]) -> list[str]:
        """One row per voice (in the study's order; the held-out voice marked) and pooled."""
        lines = [
            "By voice (word accuracy of the spoken inputs' recognised words against what was "
            f"said; {HELD_OUT.engine}:{HELD_OUT.name} is held out from all tuning):",
            "",
            "| voice | participants | trials | words | Word Acc. | Success Rate | SSREs | "
            "Wrong DAs | Wrong DAs (single label) | Wrong DAs (classifier) | Asked again |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for name, vc in [*self.by_voice.items(), ("pooled", self.counts)]:
            v = study_measures(vc)
            label = name
            if name != "pooled" and _same_voice(name, HELD_OUT):
                label += " (held out)"
            acc = "-" if v["word_accuracy"] is None else f"{v['word_accuracy']:.3f}"
            keys = (
                "success_rate",
                "ssre",
                "wrong_da",
                "wrong_da_single_label",
                "wrong_da_classifier",
                "asked_again",
            )
            cells = [pct(v[k]) for k in keys]
            lines.append(
                f"| {label} | {vc.participants} | {vc.trials} | {vc.words} | {acc} | "
                + " | ".join(cells)
                + " |"
            )
        return lines


def _same_voice(spec: str, voice: Voice) -> bool:
    try:
        v = Voice.parse(spec)
    except VoiceError:
        return False
    return (v.engine, v.name) == (voice.engine, voice.name)
