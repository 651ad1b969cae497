"""A virtual participant: a scripted ELD that plays the user study through a session's I/O.

:class:`VirtualParticipant` is a :class:`~findrl.interaction.session.SessionIO`: the session asks
it for its target at the start of each trial and for its next move at every turn, exactly as it
asks a person. It knows the room (a fixed placement: the session is given
:attr:`VirtualParticipant.placement`) but, like the user study's participants, not where its
target is, unless the task's ``eld.knows_location_prob`` says so; it guesses among the
locations it has not seen emptied. It follows HEL's moves through the session's ``on_move``
hook and answers each one as the synthetic corpus' ELD does
(:mod:`findrl.corpus.generator`, ``_TrialSimulation.eld_respond``):

* it opens with O_T (sometimes vague: "my cup"; sometimes with a location), or a location only;
* request O_T: O_T (sometimes with L); request L: a guess among the unsearched locations, often
  with a ``<point L>`` gesture, or "I don't know" when it has no idea (``p_unsure``);
* verify O_T / verify O: affirms when HEL holds up / shows the target, else negates, with a
  correction ("no, the red one") with ``p_correct``; when HEL had the right type but found
  nothing or another object, the correction is another location (the corpus' ELD, never shown
  an empty location, has no such case);
* verify L: affirms when HEL opened the target's location (or points at ELD's guess of an open
  one), else negates, with a new location with ``p_correct``;
* HEL's "not here": another location; acknowledge / affirm / wait: acknowledges (or gives a
  location it has not given yet).

Unlike the corpus' ELD it never stays silent: in a session an empty line is no move (the robot
asks again), so where the corpus' ELD would say nothing the participant acknowledges. When the
robot asks again, it says the same move again in other words (the grammar's next paraphrase).

Every move is worded by the corpus grammar and kept with its gold (DA, action, O_T, L, the
location pointed at) in :attr:`VirtualParticipant.record`. Channel ``text`` answers the
sentence; channel ``wav`` speaks it with espeak-ng into a WAV file (and a ``.txt`` with the gold
text beside it) and answers the file's path, so the robot's speech recognition is in the loop.
:meth:`VirtualParticipant.wrap` wraps the robot's perceiver so that what perception made of each
input (and what the pointing recogniser saw) is added to the record: the measures of
:mod:`findrl.interaction.study` come from the record and the session log.

With ``persona=`` (one of :mod:`findrl.participants.personas`) the participant is that
held-out persona instead of the corpus' ELD: its decisions are
:class:`~findrl.interaction.persona_eld.PersonaMind`'s and its words, where the persona's point
is to be unlike the corpus, come from its own phrase lists
(:mod:`findrl.interaction.persona_words`), not the grammar. The gold of every input is kept as
for the corpus' ELD. An impatient persona gives up (the line :data:`~findrl.interaction.session.
GIVE_UP`: the trial ends as failed, the session goes on); a persona that changes its mind
changes its target (:attr:`ParticipantRecord.final_targets`).

Seeded: the same seed, task, room and persona give the same moves, words and WAV files.

Example::

    vp = VirtualParticipant(task, seed=3)
    session = InteractiveSession(task, policy, vp.wrap(perception), executor, vp, log,
        InteractionConfig(trials=6, survey=False, placement=vp.placement), seed=3,
        on_move=vp.on_move)
    session.run(); vp.record.save(out / "gold.json")
"""

from __future__ import annotations

import enum
import json
import logging
import random
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from findrl.corpus.calibration import ELD_DAS_BY_ACTION
from findrl.corpus.generator import SyntheticCorpusConfig
from findrl.corpus.grammar import UtteranceContext, UtteranceGrammar
from findrl.corpus.schema import Move
from findrl.interaction.perceive import INDIRECT_REQUEST
from findrl.interaction.persona_eld import GESTURE, PersonaMind, Said
from findrl.interaction.persona_words import PersonaWords
from findrl.interaction.session import GIVE_UP, Heard, Perceiver
from findrl.interaction.tracker import TrialTracker
from findrl.participants.personas import Persona
from findrl.perception.action_extractor import ActionExtractor
from findrl.perception.voices import Voice, VoiceError, synthesize_wav
from findrl.task import CLOSED_KINDS, FindTask, Speaker
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger(__name__)

__all__ = [
    "Channel",
    "GoldInput",
    "HelContext",
    "ParticipantConfig",
    "ParticipantRecord",
    "RecordingPerceiver",
    "VirtualParticipant",
    "acceptable_das",
]

_CORPUS = SyntheticCorpusConfig()
_PROBS = ("p_open_with_l", "p_open_with_both", "p_vague", "p_point", "p_correct", "p_unsure")


class Channel(enum.StrEnum):
    """How the participant's words reach the robot."""

    text = "text"  # the sentence, typed
    wav = "wav"  # a WAV file of the sentence spoken by espeak-ng


@dataclass
class ParticipantConfig:
    """A virtual participant (the user study's ``study.participant`` knobs).

    The probabilities default to the synthetic corpus' ELD
    (:class:`~findrl.corpus.generator.SyntheticCorpusConfig`).
    """

    channel: Channel = Channel.text
    p_open_with_l: float = _CORPUS.p_open_with_l
    p_open_with_both: float = _CORPUS.p_open_with_both
    p_vague: float = _CORPUS.p_vague
    p_point: float = _CORPUS.p_point
    p_correct: float = _CORPUS.p_correct
    p_unsure: float = _CORPUS.p_unsure
    #: The voice and words per minute (channel ``wav``): an espeak-ng voice ("en-us") or
    #: engine:voice ("flite:slt", "espeak:en-us+f2"; :class:`findrl.perception.voices.Voice`).
    voice: str = "en-us"
    speed: int = 150

    def __post_init__(self) -> None:
        try:
            self.channel = Channel(self.channel)
        except ValueError:
            raise ValueError(
                f"study.participant.channel = {self.channel!r}: allowed "
                f"{', '.join(c.value for c in Channel)}"
            ) from None
        for name in _PROBS:
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(
                    f"study.participant.{name} = {v!r}: expected a probability in [0, 1]"
                )
        if not 80 <= self.speed <= 450:
            raise ValueError(f"study.participant.speed = {self.speed!r}: expected 80 to 450")
        try:
            Voice.parse(self.voice, self.speed)
        except VoiceError as e:
            raise ValueError(f"study.participant.voice = {self.voice!r}: {e}") from None


#: A correction's give action worded as a question ("no, is it on the shelf?").
_QUESTION_DA = "query_yn"
#: ... and otherwise: the personas' and the grammar's give wordings of a bare or imperative
#: place or object ("shelf.", "try the shelf", "the red cup", "the red cup should be on the
#: shelf") are all ``instruct`` (findrl/data/persona_words.yaml, findrl/data/grammar/eld.yaml).
_INSTRUCTION_DA = "instruct"


#: (HEL's previous action, ELD action) -> DAs that are each right for it whichever of them
#: the gold says: a location given right after "where should I look?" (or "what are you
#: looking for?") answers a wh-question
#: (``reply_w``, the corpus' usual DA there: findrl.corpus.calibration.ELD_DA_SHARES_AFTER)
#: and is worded as an instruction too ("the drawer.", "try the drawer"); the personas' word
#: lists label it ``instruct`` whatever HEL asked.
_ANSWER_DAS: dict[tuple[str, str], tuple[str, ...]] = {
    # HEL's actions that ask a wh-question (find_study's with the DA query_w; perception's
    # Perception._give_das allows reply_w after the same ones)
    ("request_l", "give_l"): ("instruct", "reply_w"),
    ("request_ot", "give_l"): ("instruct", "reply_w"),
}


#: The give actions (a slot value given), whose request DAs an indirect request
#: (:data:`~findrl.interaction.perceive.INDIRECT_REQUEST`) pairs.
_GIVE_ACTIONS = frozenset({"give_ot", "give_l", "give_ot_l"})
_REQUEST_DAS = (_INSTRUCTION_DA, _QUESTION_DA)


def acceptable_das(
    da: str, action: str, ot: str | None, l: str | None, text: str, after: str | None = None
) -> list[str]:
    """Every DA that is right for a move said as ``text`` with gold ``da``, the gold first.

    A move carries two DAs where it is a negation that names a value (a correction, ELD action
    ``negate`` with an O_T or an L: "no, shelf", "no, try the cabinet", "hang on, I meant the
    red cup"): the negation's own DA (``reply_n``, ``state_n``, ``clarify``, ...) and the DA
    of the give action it words, which perception rightly perceives it as (whose DAs hold no
    negation): ``query_yn`` where the words are a question, else ``instruct``. Any other move
    (a gesture alone included) has its gold DA alone, except an answer to HEL's wh-question
    (``after``, HEL's previous action): a location given after ``request_l`` or ``request_ot``
    is right as ``instruct`` and as ``reply_w`` (:data:`_ANSWER_DAS`), and a give worded as
    an indirect request ("can you bring me the red cup?",
    :data:`~findrl.interaction.perceive.INDIRECT_REQUEST`) is
    right as ``instruct`` and as ``query_yn``, whichever of them the gold says.

    >>> acceptable_das("reply_n", "negate", None, "shelf", "No, shelf.")
    ['reply_n', 'instruct']
    >>> acceptable_das("reply_n", "negate", None, None, "No.")
    ['reply_n']
    >>> acceptable_das("instruct", "give_l", None, "shelf", "Shelf.", after="request_l")
    ['instruct', 'reply_w']
    >>> acceptable_das("instruct", "give_l", None, "shelf", "Shelf.", after="verify_l")
    ['instruct']
    >>> acceptable_das("instruct", "give_ot", "red_cup", None, "Hey, can you get my red cup?")
    ['instruct', 'query_yn']
    >>> acceptable_das("query_yn", "give_l", None, "shelf", "Is it on the shelf?")
    ['query_yn']
    """
    said = text.strip()
    out = [da]
    answers = _ANSWER_DAS.get((after or "", action), ())
    if da in answers and said:
        out += [x for x in answers if x not in out]
    if da in _REQUEST_DAS and action in _GIVE_ACTIONS and INDIRECT_REQUEST.match(said.lower()):
        out += [x for x in _REQUEST_DAS if x not in out]
    if len(out) > 1:
        return out
    if action != "negate" or (ot is None and l is None) or not text.strip():
        return [da]
    give = _QUESTION_DA if text.rstrip().endswith("?") else _INSTRUCTION_DA
    return [da] if give == da else [da, give]


@dataclass
class GoldInput:
    """One input of the participant: what it said, meant and pointed at, and what the robot
    made of it (filled in by :class:`RecordingPerceiver`)."""

    trial: int
    #: The input's number within the trial (asked-again inputs included).
    index: int
    #: The sentence said (gold text); "" for a pointing gesture alone.
    text: str
    da: str
    action: str
    ot: str | None
    l: str | None
    #: The location pointed at, if the move has a gesture.
    pointing: str | None
    #: What was sent to the session (the sentence or the WAV path, and the gesture).
    line: str
    #: The robot took it in (a logged ELD move), and its index in the logged trial's moves.
    accepted: bool = False
    move: int | None = None
    #: What the robot answered when it asked again (None: taken in).
    problem: str | None = None
    #: What perception made of it: Heard's text, da, action, ot, l, pointing, problem,
    #: problem_kind and classifier_da.
    heard: dict[str, Any] | None = None
    #: Each gesture as the pointing recogniser saw it: [intended, recognised].
    gestures: list[list[str | None]] = field(default_factory=list)
    #: (action, O_T, L) the action extractor finds in the gold words and in the recognised
    #: words alone (no gesture), where the channel recognised speech: SSRE attribution.
    words_gold: list[str | None] | None = None
    words_heard: list[str | None] | None = None
    #: HEL's action just before it (None: the trial's first input).
    after: str | None = None
    #: Every DA that is right for it, ``da`` (the primary one) first (:func:`acceptable_das`:
    #: a correction carries its negation's DA and its give action's; a location after HEL's
    #: request_l, instruct and reply_w). Derived from the gold (written in the record for its
    #: readers, derived again on load).
    das: list[str] = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        self.das = acceptable_das(self.da, self.action, self.ot, self.l, self.text, self.after)


@dataclass
class HelContext:
    """The true situation when HEL made the move ``move`` of trial ``trial``."""

    trial: int
    move: int
    #: ELD has said an O_T / an L in this trial so far (in any input).
    ot_given: bool
    l_given: bool
    #: The location ELD has in mind (None: none yet, or it was seen not to hold the target).
    in_mind: str | None


@dataclass
class ParticipantRecord:
    """Everything a participant said and meant in one session, plus the targets."""

    participant: str
    seed: int
    placement: dict[str, str]
    #: The trials' targets as told to the session at their start.
    targets: list[str] = field(default_factory=list)
    #: Whether each trial's ELD knew where the target was (``eld.knows_location_prob``).
    knows: list[bool] = field(default_factory=list)
    inputs: list[GoldInput] = field(default_factory=list)
    hel: list[HelContext] = field(default_factory=list)
    #: Who played: "corpus" (the corpus' ELD) or a persona's name.
    persona: str = "corpus"
    #: Each trial's target at its end (another than ``targets`` where ELD changed its mind).
    final_targets: list[str] = field(default_factory=list)
    #: The trials ELD gave up (impatient).
    gave_up: list[int] = field(default_factory=list)
    #: The voice that spoke (``engine:name@wpm``; "" for typed text).
    voice: str = ""

    def final_target(self, trial: int) -> str:
        """The target that counts for success in trial ``trial``."""
        finals = self.final_targets
        return finals[trial] if trial < len(finals) else self.targets[trial]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ParticipantRecord:
        keys = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - keys)
        if unknown:
            raise ValueError(
                f"participant record: unknown fields {unknown}; allowed {sorted(keys)}"
            )
        return cls(
            participant=str(d["participant"]),
            seed=int(d["seed"]),
            placement=dict(d["placement"]),
            targets=list(d.get("targets", [])),
            knows=list(d.get("knows", [])),
            inputs=[
                GoldInput(**{k: v for k, v in x.items() if k != "das"}) for x in d.get("inputs", [])
            ],
            hel=[HelContext(**x) for x in d.get("hel", [])],
            persona=str(d.get("persona", "corpus")),
            final_targets=list(d.get("final_targets", [])),
            gave_up=[int(x) for x in d.get("gave_up", [])],
            voice=str(d.get("voice", "")),
        )

    def save(self, path: str | Path) -> Path:
        """Written atomically, as JSON."""
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> ParticipantRecord:
        return cls.from_dict(json.loads(Path(path).read_text(encoding="utf-8")))


@dataclass(frozen=True)
class _Plan:
    action: str
    da: str
    ot: str | None = None
    l: str | None = None
    pointing: str | None = None


class VirtualParticipant:
    """A scripted ELD behind the :class:`~findrl.interaction.session.SessionIO` interface."""

    def __init__(
        self,
        task: FindTask,
        cfg: ParticipantConfig | None = None,
        *,
        seed: int = 0,
        placement: Mapping[str, str] | None = None,
        wav_dir: str | Path | None = None,
        name: str = "p00",
        persona: Persona | None = None,
    ) -> None:
        self.task, self.cfg = task, cfg or ParticipantConfig()
        self.rng = random.Random(f"findrl-participant-{seed}")
        self.grammar = UtteranceGrammar(task)
        locs = task.location_names
        room = (
            dict(placement) if placement else {o: self.rng.choice(locs) for o in task.object_names}
        )
        missing = sorted(set(task.object_names) - set(room))
        if missing:
            raise ValueError(f"placement: objects {missing} have no location in task '{task.name}'")
        self.placement = room
        self.record = ParticipantRecord(name, seed, dict(room))
        self.persona = persona
        self.mind: PersonaMind | None = None
        if persona is not None:
            self.mind = PersonaMind(self, persona)
            self.words: PersonaWords = self.mind.words
            self.record.persona = persona.name
        if self.cfg.channel is Channel.wav:
            if wav_dir is None:
                raise ValueError(
                    "study.participant.channel = 'wav' needs a wav_dir for the WAV files"
                )
            voice = Voice.parse(self.cfg.voice, self.cfg.speed)
            self.record.voice = voice.spec
            if not voice.available:
                raise RuntimeError(
                    f"channel 'wav' speaks with {voice.engine}, which is not installed "
                    "(scripts/system-deps.sh installs it)"
                )
            Path(wav_dir).mkdir(parents=True, exist_ok=True)
        self.wav_dir = Path(wav_dir) if wav_dir is not None else None
        self._trial = -1
        self._pending: GoldInput | None = None
        self._last_told = ""

    # -- SessionIO ------------------------------------------------------------------------
    def ask(self, prompt: str) -> str:
        """The target when asked which object (a new trial), else the next move's line."""
        if prompt.lstrip().startswith("ELD"):
            if self._trial < 0:
                raise RuntimeError(
                    "VirtualParticipant: asked for a move before a target; run the session "
                    "with interaction.ask_target=true"
                )
            return self._next_input()
        if "which object" in prompt.lower():
            self._new_trial()
            return self.target
        raise ValueError(
            f"VirtualParticipant cannot answer {prompt!r}: it names its target and plays ELD's "
            "moves; run the session with interaction.survey=false"
        )

    def tell(self, text: str) -> None:
        self._last_told = text

    def on_move(self, move: Move) -> None:
        """The session's hook after every logged move: take in HEL's moves, mark ours heard."""
        if move.speaker is Speaker.ELD:
            if self._pending is None:
                raise RuntimeError("VirtualParticipant: an ELD move was logged that it did not say")
            self._pending.accepted, self._pending.move = True, self._moves
            self._pending = None
        else:
            self.record.hel.append(
                HelContext(self._trial, self._moves, self.ot_given, self.l_given, self._in_mind())
            )
            self._see(move)
            if self.mind is not None:
                self.mind.see(move)
            self._last_hel = move
        self._moves += 1

    def wrap(self, perceiver: Perceiver, extractor: ActionExtractor | None = None) -> Perceiver:
        """``perceiver`` with what it makes of each input added to this participant's record."""
        return RecordingPerceiver(perceiver, self, extractor)

    # -- a trial --------------------------------------------------------------------------
    def _new_trial(self) -> None:
        self._trial += 1
        self._pending, self._moves, self._inputs = None, 0, 0
        self._last_hel: Move | None = None
        self.target = self.rng.choice(self.task.object_names)
        self.target_loc = self.placement[self.target]
        knows_prob = self.task.eld_knows_location_prob
        if self.persona is not None and self.persona.knows_location_prob is not None:
            knows_prob = self.persona.knows_location_prob
        self.knows = self.rng.random() < knows_prob
        self.eld_loc: str | None = self.target_loc if self.knows else None
        self.eliminated: set[str] = set()
        self.ot_given = self.l_given = self.kind_mentioned = False
        self.record.targets.append(self.target)
        self.record.knows.append(self.knows)
        if self.mind is not None:
            self.record.final_targets.append(self.target)
            self.mind.new_trial()

    def change_target(self, target: str) -> None:
        """ELD changes its mind: ``target`` is what it wants now (and what success counts)."""
        self.target, self.target_loc = target, self.placement[target]
        self.eld_loc = self.target_loc if self.knows else None
        self.eliminated = set()  # what was ruled out was ruled out for the old target
        self.record.final_targets[self._trial] = target

    def _next_input(self) -> str:
        if self.mind is not None:
            return self._persona_input()
        again = self._pending
        if again is not None:  # not taken in: the robot asked again; say it in other words
            again.problem = self._last_told.removeprefix("HEL: ")
            plan = _Plan(again.action, again.da, again.ot, again.l, again.pointing)
        else:
            plan = self._open() if self._last_hel is None else self._respond(self._last_hel)
        text = self.grammar.realise(
            "ELD",
            plan.action,
            plan.da,
            self.rng,
            ot=plan.ot,
            l=plan.l,
            context=UtteranceContext(
                kind_mentioned=self.kind_mentioned,
                pointing=plan.pointing is not None,
                first_move=self._moves == 0,
            ),
        )
        self.kind_mentioned |= plan.ot is not None
        self.ot_given |= plan.ot is not None
        self.l_given |= plan.l is not None
        line = self._words_line(text)
        if plan.pointing is not None:
            line = f"{line} <point {plan.pointing}>".strip()
        self._pending = GoldInput(
            self._trial,
            self._inputs,
            text,
            plan.da,
            plan.action,
            plan.ot,
            plan.l,
            plan.pointing,
            line,
            after=None if self._last_hel is None else self._last_hel.action,
        )
        self.record.inputs.append(self._pending)
        self._inputs += 1
        return line

    def _persona_input(self) -> str:
        assert self.mind is not None
        again = self._pending
        if again is not None:  # not taken in: the robot asked again
            again.problem = self._last_told.removeprefix("HEL: ")
        if self.mind.gives_up:
            self._pending = None
            self.record.gave_up.append(self._trial)
            return GIVE_UP
        # asked again: the same move, in other words
        said = self._again if again is not None else self.mind.decide(self._last_hel)
        text = self._persona_words(said)
        self.kind_mentioned |= said.ot is not None
        self.ot_given |= said.ot is not None
        self.l_given |= said.l is not None
        line = self._words_line(text)
        if said.pointing is not None:
            line = f"{line} <point {said.pointing}>".strip()
        self._pending = GoldInput(
            self._trial,
            self._inputs,
            text,
            said.da,
            said.action,
            said.ot,
            said.l,
            said.pointing,
            line,
            after=None if self._last_hel is None else self._last_hel.action,
        )
        self._again = said
        self.record.inputs.append(self._pending)
        self._inputs += 1
        return line

    def _persona_words(self, said: Said) -> str:
        if said.style == GESTURE:
            return ""
        if said.style is None:
            return self.grammar.realise(
                "ELD",
                said.action,
                said.da,
                self.rng,
                ot=said.ot,
                l=said.l,
                context=UtteranceContext(
                    kind_mentioned=self.kind_mentioned,
                    pointing=said.pointing is not None and not said.say_l,
                    first_move=self._moves == 0,
                ),
            )
        return self.words.say(
            said.style, said.action, said.da, self.rng, ot=said.ot, l=said.l, wrong=said.wrong
        )

    def _words_line(self, text: str) -> str:
        if self.cfg.channel is Channel.text or not text:
            return text
        assert self.wav_dir is not None
        stem = self.wav_dir / f"{self.record.participant}-t{self._trial:02d}-{self._inputs:03d}"
        wav = stem.with_suffix(".wav")
        synthesize_wav(Voice.parse(self.cfg.voice, self.cfg.speed), text, wav)
        atomic_write_text(stem.with_suffix(".txt"), text + "\n")
        return str(wav)

    # -- ELD's decisions (the corpus' ELD, see the module docstring) ------------------------
    def _in_mind(self) -> str | None:
        return self.eld_loc if self.eld_loc not in self.eliminated else None

    def _guess(self) -> str | None:
        if self.eld_loc is not None and self.eld_loc not in self.eliminated:
            return self.eld_loc
        open_ = [x for x in self.task.location_names if x not in self.eliminated]
        self.eld_loc = self.rng.choice(open_) if open_ else None
        return self.eld_loc

    def _da(self, action: str) -> str:
        allowed = self.task.eld_action(action).das
        counts = {d: c for d, c in ELD_DAS_BY_ACTION.get(action, {}).items() if d in allowed}
        if not counts:
            return allowed[0]
        keys = list(counts)
        return self.rng.choices(keys, weights=[counts[k] for k in keys])[0]

    def _point(self, loc: str | None) -> str | None:
        return loc if loc is not None and self.rng.random() < self.cfg.p_point else None

    def _see(self, hel: Move) -> None:
        """What ELD learns from HEL's move: a location opened (or reported) without the target."""
        if hel.l is None or hel.l == self.target_loc:
            return
        opened = hel.action == "verify_o" or (
            hel.action == "verify_l" and self.task.location(hel.l).kind in CLOSED_KINDS
        )
        if opened or (hel.action == "negate"):  # negate with a location: HEL's "not here"
            self.eliminated.add(hel.l)

    def _open(self) -> _Plan:
        c = self.cfg
        if self.rng.random() < c.p_open_with_l:
            return self._give_l()
        return self._give_ot(with_l=self.rng.random() < c.p_open_with_both)

    def _give_ot(self, with_l: bool) -> _Plan:
        vague = self.rng.random() < self.cfg.p_vague and not self.ot_given
        ot = self.task.object(self.target).kind if vague else self.target
        loc = self._guess() if with_l else None
        action = "give_ot_l" if loc is not None else "give_ot"
        return _Plan(action, self._da(action), ot=ot, l=loc, pointing=self._point(loc))

    def _give_l(self) -> _Plan:
        loc = self._guess()
        if loc is None:
            return _Plan("acknowledge", self._da("acknowledge"))
        da = self._da("give_l")
        point = loc if da == "none" else self._point(loc)  # a silent give L is a gesture
        return _Plan("give_l", da, l=loc, pointing=point)

    def _negate(self, *, correct_ot: bool = False, l: str | None = None) -> _Plan:
        ot = self.target if correct_ot and self.rng.random() < self.cfg.p_correct else None
        return _Plan("negate", self._da("negate"), ot=ot, l=l, pointing=self._point(l))

    def _respond(self, hel: Move) -> _Plan:
        c, a = self.cfg, hel.action
        if a == "request_ot":
            return self._give_ot(with_l=self.rng.random() < c.p_open_with_both)
        if a == "request_l":
            if (
                not self.knows
                and self.rng.random() < c.p_unsure
                and "reply_w" in (self.task.eld_action("none").das)
            ):
                return _Plan("none", "reply_w")  # "I don't know"
            return self._give_l()
        if a == "verify_ot":
            if hel.ot == self.target:
                return _Plan("affirm", self._da("affirm"))
            return self._negate(correct_ot=True)
        if a == "verify_l" and hel.l is not None:
            here = hel.l == self.target_loc
            closed = self.task.location(hel.l).kind in CLOSED_KINDS
            if here or (not closed and hel.l == self._guess()):
                return _Plan("affirm", self._da("affirm"))
            loc = self._guess() if self.rng.random() < c.p_correct else None
            return self._negate(l=loc)
        if a == "verify_o":
            if hel.o is not None and hel.o == self.target:
                return _Plan("affirm", self._da("affirm"))
            if hel.ot != self.target:
                return self._negate(correct_ot=True)
            # the right type, nothing or another object found there: ELD saw the place does
            # not hold it and may name another (a correction after the negation)
            loc = self._guess() if self.rng.random() < c.p_correct else None
            return self._negate(l=loc if loc != hel.l else None)
        if a == "negate":
            return self._give_l()
        if a == "acknowledge" and not self.l_given and self.rng.random() < 0.5:
            return self._give_l()
        return _Plan("acknowledge", self._da("acknowledge"))


class RecordingPerceiver:
    """Wraps the robot's perceiver: each input's :class:`Heard` (and the pointing
    recogniser's view of its gestures) goes into the participant's record.

    Where the channel recognised speech (the input has a gold text), the action extractor is
    also run on the gold words and on the recognised words alone, with the same kind hint, so
    that the measures can tell a recognition error that changed a task word (SSRE) from an
    extraction or DA error.
    """

    def __init__(
        self,
        inner: Perceiver,
        participant: VirtualParticipant,
        extractor: ActionExtractor | None = None,
    ) -> None:
        self.inner, self.participant = inner, participant
        self.extractor = extractor if extractor is not None else getattr(inner, "extractor", None)

    @property
    def gestures(self) -> list[tuple[str | None, str | None]]:
        return list(getattr(self.inner, "gestures", []))

    def perceive(self, line: str, tracker: TrialTracker) -> Heard:
        seen = getattr(self.inner, "gestures", None)
        before = len(seen) if seen is not None else 0
        heard = self.inner.perceive(line, tracker)
        gold = self.participant._pending
        if gold is None:
            return heard  # not the participant's input (cannot happen in a session)
        gold.heard = {
            "text": heard.text,
            "da": heard.da,
            "action": heard.action,
            "ot": heard.ot,
            "l": heard.l,
            "pointing": heard.pointing,
            "problem": heard.problem,
            "problem_kind": None if heard.problem_kind is None else heard.problem_kind.value,
            "classifier_da": heard.classifier_da,
        }
        if seen is not None:
            gold.gestures = [[w, g] for w, g in seen[before:]]
        elif gold.pointing is not None:
            gold.gestures = [[gold.pointing, heard.pointing]]
        if heard.gold_text is not None and self.extractor is not None:
            ot = tracker.hel_ot
            kind = None if ot is None else self.participant.task.kind_of(ot)
            gold.words_gold = _words(self.extractor, heard.gold_text, kind)
            gold.words_heard = _words(self.extractor, heard.text, kind)
        return heard


def _words(extractor: ActionExtractor, text: str, kind: str | None) -> list[str | None]:
    ex = extractor.extract(text, None, kind_hint=kind)
    return [ex.action.name, ex.ot, ex.l]
