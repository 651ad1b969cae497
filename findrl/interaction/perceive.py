"""The perception side of a session: a person's input line to the perceived intent vector.

A line is words plus optional gestures (:func:`~findrl.interaction.session.parse_gestures`):

* the words are typed text (channel ``text``), the path of a WAV file to recognise (``wav``), or
  ignored while the microphone records one utterance (``microphone``);
* ``<point LOCATION>`` is the participant pointing at a location: the camera's view of the arm is
  made with :func:`~findrl.perception.pointing.synthetic_pointing` (with the configured pose and
  gesture noise) and read back by the :class:`~findrl.perception.PointingRecognizer` through
  the camera calibration, so a gesture can be missed or mistaken as with a real camera;
  ``<keypoints sx sy sz wx wy wz>`` gives the shoulder and wrist in camera coordinates directly.

Then, as in the paper's perception module: the :class:`~findrl.perception.ActionExtractor`
finds objects and locations (with the phonetic dictionary) and labels give O_T / give L /
give O_T and L; the ALBERT DA classifier gives the dialogue act. How the two combine
(the paper leaves it open):

* an extracted give action keeps its action, with the classifier's most probable DA among the
  DAs the task allows for it, less those the dialogue rules out (:meth:`Perception._give_das`):
  a reply to a wh-question (``reply_w``) only right after HEL asked one (request_ot,
  request_l: "drawer" after "is it here?" answers no wh-question), and a correction (words
  that say no right after HEL's verification: "no, try the drawer"; or, anywhere, words that
  correct what was said: "hang on, I meant the red cup", "actually, the shelf") is an
  instruction or a yes/no question (``instruct``, ``query_yn``), the DA of the give action the
  correction words; and words heard as a question (ending in "?": typed, or the question
  intonation the recogniser heard, ``perception.prosody``: "green cup?", "over there?") are
  a question (``query_yn``, ``check``), never an instruction, an explanation or a reply;
* otherwise the move is one of ELD's slot-less actions (acknowledge, affirm, negate, none): the
  most probable DA among theirs decides, and a DA shared by several (``instruct`` is both an
  affirmation and a negation in the corpus) goes to negate when the words say no ("no",
  "not", ...) or send HEL on ("put it back", "somewhere else", "another one");
* a negation needs something to negate: right after HEL asked for a value (a wh-question:
  request_ot, request_l) a move with no slot is never negate; "not sure" or "no idea" there
  is the answer "I don't know" (the action none with ``reply_w``, as in the corpus, where ELD
  never negates right after a request), the probability of negate's own DAs (``reply_n``,
  ``state_n``, ...) going to ``reply_w``;
* an acceptance needs something to accept: only right after HEL's verification (verify_ot,
  verify_l, verify_o) can a move be affirm. Elsewhere "okay", "sure", "yes" are no more than
  an acknowledgement, whatever DA the classifier gives them (affirm and its DAs are left out
  of the choice, and ``instruct`` counts only as a negation). Right after a verification ELD
  answers it: an acknowledgement ("okay", "right") is a yes (its probability counts for
  affirm's first DA, ``reply_y``); but words that say no and not yes ("no thanks", "i don't
  think that's it") are never an acceptance either (accepting the shown object ends the trial);
* a DA of the task's scheme that no ELD action allows (find_study: ``query_w``, a wh-question
  to the robot such as "where did you look?") is still recognised (the classifier learns it
  from its phrases, :func:`~findrl.perception.da_phrases.unused_eld_das`): the move is the
  action ``none`` with that DA, as it gives no slot value;
* a colour said alone that several objects share ("the red one", with no kind said or
  known) gives the first object of that colour in the task's order, and a bare kind after a
  colour said alone ("the white one, the ball") gives the object of both: HEL verifies it
  rather than asking again about what was just said;
* pointing alone is give L with no DA.

The classifier reads HEL's previous action too when it was trained with
``perception.da.context = previous_hel`` (a classifier without a ``context`` attribute reads
the sentence alone). Where the DA decides the move (the slot-less actions), the DA's
probability among the DAs it was chosen from is the move's confidence
(:attr:`~findrl.interaction.session.Heard.confidence`); below ``perception.da.min_confidence``
the robot asks again instead of guessing (:attr:`InputProblem.unsure`). A give action is not
asked again: the action extractor found its slot, and the DA does not change what HEL does.

Input the robot cannot act on is not a move; :attr:`Heard.problem` says what the robot answers
(it asks again): nothing heard, only unknown words, a colour with no kind to attach it to, or
audio it cannot read. Typed input is cleaned first (:func:`clean_line`): control characters
become spaces and undecodable bytes (U+FFFD from the console's replacement decoding, or lone
surrogates) make it :attr:`InputProblem.unusable`; a line longer than
:data:`MAX_UTTERANCE_CHARS` is :attr:`InputProblem.too_long` (asked again, not truncated: a
truncated line is not what the person said); a line with no word of the task's language (no
word the corpus, the task, the short answers or the classifier know, even drawn out as in
"nooo", and no English word of CMUdict: only symbols, emoji, another script, made-up words) is
:attr:`InputProblem.unknown_words`, never a move; a malformed gesture (``<point>``,
``<point nowhere>``, a stray ``<`` or ``>``) is asked again with the allowed locations.
"""

from __future__ import annotations

import itertools
import logging
import re
import unicodedata
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from findrl.interaction.session import Heard, InputProblem, parse_gestures
from findrl.interaction.tracker import TrialTracker
from findrl.perception.action_extractor import ActionExtractor, Extraction
from findrl.perception.da_classifier import DaClassifierConfig, DaContext
from findrl.perception.da_phrases import unused_eld_das
from findrl.perception.phonetic import PhoneticConfig, pronunciations, tokenize
from findrl.perception.pointing import (
    CameraCalibration,
    PointingConfig,
    PointingRecognizer,
    synthetic_pointing,
)
from findrl.perception.prosody import ProsodyConfig, sounds_like_question
from findrl.perception.recognition import AudioError, SpeechConfig, read_wav
from findrl.task import FindTask

log = logging.getLogger(__name__)

__all__ = [
    "CORRECTION_DAS",
    "INDIRECT_REQUEST",
    "MAX_UTTERANCE_CHARS",
    "QUESTION_DAS",
    "REPLY_W",
    "VERIFICATIONS",
    "Perception",
    "PerceptionConfig",
    "clean_line",
    "default_calibration",
]

#: The longest input line the robot reads (characters, gestures included): ten times the
#: corpus' longest utterance is well under it; a longer line is asked again.
MAX_UTTERANCE_CHARS = 1000
_UNDECODABLE = "\ufffd"

_GIVES = ("give_ot", "give_l", "give_ot_l")
_NEGATIVE = frozenset(
    {"no", "not", "nope", "nah", "nay", "wrong", "isn't", "isnt", "don't", "never", "negative"}
    | {"nothing", "nowhere", "neither", "nor"}
)
#: Words that say yes: with one of them a move with a negative word can still accept ("yes,
#: nothing else"); without, a negative word ("no thanks", "i don't think so") never accepts.
_YES = frozenset({"yes", "yeah", "yep", "yup", "ya", "aye", "correct", "exactly", "indeed"})
#: A letter said three or more times in a row ("nooo", "mmm", "yesss"): drawn out speech.
_DRAWN_OUT = re.compile(r"(.)\1{2,}")
#: Words that make an instruction a rejection of what HEL shows ("put it back", "try somewhere
#: else", "another place", "put it down again", "leave it") rather than an acceptance ("bring
#: it here").
_REJECTING = _NEGATIVE | frozenset(
    {"back", "else", "elsewhere", "another", "other", "different", "again", "away", "down", "leave"}
)
#: Words that correct what was said or understood ("actually, the shelf", "the drawer
#: instead"), and the speaker's own "I mean" before what it names ("hang on, I meant the red
#: cup"; "you mean the cupboard?" and "you know which one I mean?" are checks): a give action
#: with them is a correction.
_CORRECTING = frozenset({"actually", "instead"})
_CORRECTING_AFTER_I = frozenset({"mean", "meant"})
_SLOTLESS = ("acknowledge", "affirm", "negate", "none")
#: Yes/no/okay words a person says whether or not the corpus has them: never "unknown words".
_SHORT_ANSWERS = frozenset(
    {"yes", "yeah", "yep", "yup", "ya", "ok", "okay", "no", "nope", "nah", "mhm", "mm-hmm"}
)
#: HEL's moves that ask ELD to accept or reject something: only after them can ELD affirm.
VERIFICATIONS = frozenset({"verify_ot", "verify_l", "verify_o"})
#: A reply to a wh-question, and HEL's wh-question it answers (Map Task's reply-w, query-w).
REPLY_W = "reply_w"
_QUERY_W = "query_w"
#: The DAs of a correction's give action ("no, try the drawer" after a verification): an
#: instruction, or a yes/no question where the words ask one (as the user study's gold has it,
#: :func:`findrl.interaction.virtual.acceptable_das`).
CORRECTION_DAS = ("instruct", "query_yn")
#: A request worded as a yes/no question about the hearer ("can you bring me the red cup?",
#: "could you look in the drawer?", "do you mind checking the shelf?", "have you got my
#: mug?") or as a suggestion ("what about the shelf?"), after any greeting or filler ("hey,
#: hmm, could you ..."): a yes/no question in form, an instruction in function. Both
#: conventions are in use: the corpus grammar, calibrated on the paper's annotated data,
#: labels "can you get my {ot}?" ``query_yn``; the Map Task coding manual codes a move by
#: its function (``instruct``), as the personas' word lists do. Matched on lower-case text.
INDIRECT_REQUEST = re.compile(
    r"^(?:(?:hey|hi|hello|oh|ah|um|uh|erm|hmm|well|so|okay|ok|please|robot|there)\b[\s,.!]*)*"
    r"(?:(?:can|could|would|will)\s+you\b|(?:do|would)\s+you\s+mind\b|have\s+you\s+got\b"
    r"|(?:what|how)\s+about\b)"
)
#: Words heard as a question: a final "?", after which only closing quotes, brackets, "!" or
#: spaces may come ("green cup?", "green cup?!", 'green cup?"').
_ASKED = re.compile(r"\?[\s!\"'\u201d\u2019)\]]*$")
#: The DAs of a give action heard as a question (its words end with "?"): a yes/no question or a
#: check ("green cup?", "the drawer, right?").
_QUERY_YN = "query_yn"
QUESTION_DAS = (_QUERY_YN, "check")


@dataclass
class SimulatedGestureConfig:
    """The participant's ``<point LOCATION>`` as the camera sees it."""

    #: The pose model's error: normal noise per keypoint coordinate, metres.
    position_noise_m: float = 0.02
    #: The gesture's own error: normal noise of the arm's direction per axis, degrees.
    angle_noise_deg: float = 2.0
    #: Where the participant stands (base frame, metres).
    person_position: tuple[float, float, float] = (1.8, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("position_noise_m", "angle_noise_deg"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"perception.gesture.{name} = {getattr(self, name)!r}: >= 0")
        if len(self.person_position) != 3:
            raise ValueError(
                f"perception.gesture.person_position = {self.person_position!r}: expected [x, y, z]"
            )
        self.person_position = tuple(float(v) for v in self.person_position)  # type: ignore[assignment]


@dataclass
class PerceptionConfig:
    """The robot's perception (the ``perception`` group)."""

    speech: SpeechConfig = field(default_factory=SpeechConfig)
    #: Question intonation (:mod:`findrl.perception.prosody`): a "?" after the recognised
    #: words of a WAV input whose pitch rises at its end.
    prosody: ProsodyConfig = field(default_factory=ProsodyConfig)
    da: DaClassifierConfig = field(default_factory=DaClassifierConfig)
    #: A saved DA classifier folder (``DaClassifier.save``); ``None``: train one on the corpus
    #: (cached, see :func:`findrl.interaction.assemble.cached_da_classifier`).
    da_checkpoint: str | None = None
    phonetic: PhoneticConfig = field(default_factory=PhoneticConfig)
    #: Use the phonetic dictionary (false: words match only as heard; an ablation).
    phonetic_dictionary: bool = True
    pointing: PointingConfig = field(default_factory=PointingConfig)
    #: A camera calibration JSON (``CameraCalibration.save``); ``None``: the default camera
    #: (:func:`default_calibration`).
    calibration: str | None = None
    gesture: SimulatedGestureConfig = field(default_factory=SimulatedGestureConfig)
    seed: int = 0


def clean_line(line: str) -> tuple[str, bool]:
    """The input line with control and format characters as spaces, and whether it held
    undecodable input (U+FFFD, or a lone surrogate from a ``surrogateescape`` stream)."""
    # a lone surrogate cannot be encoded: it becomes U+FFFD like any other undecodable byte
    line = line.encode("utf-8", "surrogatepass").decode("utf-8", "replace")
    cleaned = "".join(
        " " if unicodedata.category(c) in ("Cc", "Cf", "Cs", "Co", "Zl", "Zp") else c for c in line
    )
    return cleaned, _UNDECODABLE in cleaned


def default_calibration() -> CameraCalibration:
    """The robot's head camera: 1.6 m up behind the arm's base, looking out into the room."""
    return CameraCalibration.look_at(eye=(-0.3, 0.0, 1.6), target=(1.5, 0.0, 0.9))


class Classifier(Protocol):
    def predict_proba(self, text: str) -> dict[str, float]:
        """Each DA's probability; a classifier with ``context = previous_hel`` also takes
        ``previous_hel=`` (HEL's previous action, None before HEL's first move)."""
        ...


class Recognizer(Protocol):
    def transcribe_wav(self, path: str | Path) -> Any: ...

    def listen(self, seconds: float | None = None) -> Any: ...


class Perception:
    """Turns a person's input line into a :class:`~findrl.interaction.session.Heard`."""

    def __init__(
        self,
        task: FindTask,
        classifier: Classifier,
        extractor: ActionExtractor,
        pointing: PointingRecognizer,
        cfg: PerceptionConfig,
        *,
        vocabulary: frozenset[str] = frozenset(),
        recognizer: Recognizer | None = None,
    ) -> None:
        if cfg.speech.channel != "text" and recognizer is None:
            raise ValueError(
                f"perception.speech.channel = {cfg.speech.channel!r} needs a recognizer"
            )
        self.task, self.classifier, self.extractor = task, classifier, extractor
        self.pointing, self.cfg, self.recognizer = pointing, cfg, recognizer
        self.calibration = pointing.calibration
        self.known = (
            vocabulary
            | _SHORT_ANSWERS
            # the words the DA classifier learned beyond the corpus (its training phrases)
            | frozenset(getattr(classifier, "known_words", ()))
            | frozenset(
                w
                for term in (*task.object_names, *task.location_names, *task.colours)
                for w in term.split("_")
            )
        )
        self._rng = np.random.default_rng(cfg.seed)
        #: HEL's actions that can ask a wh-question (their DAs hold ``query_w``).
        self._asks_value = frozenset(a.name for a in task.hel_actions if _QUERY_W in a.das)
        #: Gestures seen and recognised (to report the pointing error rate of a session).
        self.gestures: list[tuple[str | None, str | None]] = []

    # -- the pipeline ---------------------------------------------------------------------
    def perceive(self, line: str, tracker: TrialTracker) -> Heard:
        if len(line) > MAX_UTTERANCE_CHARS:
            return Heard(
                line[:80],
                "none",
                "none",
                problem=f"Sorry, that was too long ({len(line)} characters; at most "
                f"{MAX_UTTERANCE_CHARS}). Could you say it in fewer words?",
                problem_kind=InputProblem.too_long,
            )
        line, undecodable = clean_line(line)
        if undecodable:
            return Heard(
                line,
                "none",
                "none",
                problem="Sorry, part of that was not readable text (invalid UTF-8). "
                "Could you type it again?",
                problem_kind=InputProblem.unusable,
            )
        words, gestures = parse_gestures(line)
        if "<" in words or ">" in words:  # a gesture the parser did not take: "<point>", "<wave>"
            return Heard(
                words,
                "none",
                "none",
                problem="Sorry, I couldn't read that gesture: point with <point LOCATION>, "
                f"LOCATION one of {', '.join(self.task.location_names)}.",
                problem_kind=InputProblem.unusable,
            )
        try:
            text, gold = self._words(words)
            pointing = self._gestures(gestures)
        except (AudioError, ValueError) as e:
            log.warning("input not usable: %s", e)
            return Heard(
                line,
                "none",
                "none",
                problem=f"Sorry, I couldn't take that in ({e}).",
                problem_kind=InputProblem.unusable,
            )
        if not text.strip() and pointing is None:
            what = "see where you pointed" if gestures else "catch that"
            kind = InputProblem.missed_gesture if gestures else InputProblem.nothing_heard
            return Heard(
                text,
                "none",
                "none",
                problem=f"Sorry, I didn't {what}. Could you say it again?",
                problem_kind=kind,
            )
        tokens = tokenize(text)
        if pointing is not None and not any(self._known(t) for t in tokens):
            text = ""  # a gesture with noise around it (symbols, unknown words): the gesture
        kind = None if tracker.hel_ot is None else self.task.kind_of(tracker.hel_ot)
        ex = self.extractor.extract(text, pointing, kind_hint=kind)
        corrections = {c.heard: c.task_word for c in ex.corrections}
        if text.strip() and ex.action.name == "none" and not any(self._known(t) for t in tokens):
            # no word of the task's language (unknown words, or none at all: symbols, emoji,
            # another script): never a move
            unknown = ", ".join(repr(t[:20]) for t in (tokens or text.split())[:3])
            return Heard(
                text,
                "none",
                "none",
                problem=f"Sorry, I don't know {unknown}. Could you say it another way?",
                problem_kind=InputProblem.unknown_words,
            )
        action = ex.action.name
        ot = _resolved_ot(self.task, ex, kind)
        if action in ("give_ot", "give_ot_l") and ot is None:
            return Heard(
                text,
                "none",
                "none",
                problem="Sorry, which object do you mean?",
                problem_kind=InputProblem.unresolved_object,
            )
        if not text.strip():  # a gesture alone
            return Heard("", "none", "give_l", l=ex.l, pointing=pointing, gold_text=gold)
        previous_hel = None if tracker.last_hel is None else tracker.last_hel.action
        if getattr(self.classifier, "context", DaContext.none) is DaContext.none:
            proba = self.classifier.predict_proba(text)
        else:
            proba = self.classifier.predict_proba(text, previous_hel=previous_hel)  # type: ignore[call-arg]
        confidence = None
        classifier_da = max(proba, key=lambda d: proba[d]) if proba else None
        if action in _GIVES:
            asked = _ASKED.search(text) is not None
            da = _best(proba, self._give_das(action, tokens, previous_hel, asked=asked))
        else:
            action, da, confidence = self._slotless(proba, tokens, previous_hel)
            if confidence < self.cfg.da.min_confidence:
                log.info("unsure of %r (%s, %.2f): asking again", text, da, confidence)
                return Heard(
                    text,
                    "none",
                    "none",
                    problem="Sorry, I'm not sure what you mean. Could you say it another way?",
                    problem_kind=InputProblem.unsure,
                    confidence=confidence,
                    classifier_da=classifier_da,
                )
        return Heard(
            text,
            da,
            action,
            ot=ot if action in ("give_ot", "give_ot_l") else None,
            l=ex.l if action in ("give_l", "give_ot_l") else None,
            pointing=pointing,
            gold_text=gold,
            corrections=corrections,
            confidence=confidence,
            classifier_da=classifier_da,
        )

    def _known(self, token: str) -> bool:
        """A word of the task's language: one the corpus, the task, the short answers or the
        classifier know, drawn out or not ("nooo" is "no", "mmm" is "mm"), or an English word
        of CMUdict of two letters or more ("cool", "negative": the classifier reads it, and its
        confidence decides; single letters such as "s" or "d" are no words)."""
        if token in self.known:
            return True
        if any(f in self.known for f in _plain_forms(token)):
            return True
        return len(token) > 1 and token.isalpha() and bool(pronunciations(token))

    def _words(self, words: str) -> tuple[str, str | None]:
        """The recognised text of the input's words, and the gold text where known."""
        channel = self.cfg.speech.channel
        if channel == "text":
            return words, None
        assert self.recognizer is not None
        if channel == "wav":
            if not words:
                return "", None
            path = Path(words).expanduser()
            transcript = self.recognizer.transcribe_wav(path)
            return self._intonation(transcript.text, path), _gold_text(path.with_suffix(".txt"))
        return self.recognizer.listen().text, None

    def _intonation(self, text: str, path: Path) -> str:
        """``text`` with "?" appended where ``perception.prosody.question_intonation`` is on and
        the WAV's pitch rises at its end (recognised words carry no punctuation; the DA
        classifier learned "?" from its written sentences)."""
        cfg = self.cfg.prosody
        if not cfg.question_intonation or not text.strip() or text.rstrip().endswith("?"):
            return text
        samples, rate = read_wav(path)
        if sounds_like_question(samples, rate, cfg):
            log.info("final pitch rise in %s: heard as a question", path.name)
            return text.rstrip() + "?"
        return text

    def _gestures(self, gestures: Sequence[tuple[str, str]]) -> str | None:
        found = None
        for kind, arg in gestures:
            if kind == "point":
                loc = arg.strip().lower().replace(" ", "_")
                if not self.task.has("location", loc):
                    raise ValueError(
                        f"<point {arg}>: not a location; allowed: "
                        f"{', '.join(self.task.location_names)}"
                    )
                g = self.cfg.gesture
                keypoints = synthetic_pointing(
                    self.task,
                    self.calibration,
                    loc,
                    self._rng,
                    g.position_noise_m,
                    g.angle_noise_deg,
                    person_position=g.person_position,
                )
                intended: str | None = loc
            else:
                values = arg.replace(",", " ").split()
                try:
                    xyz = [float(v) for v in values]
                except ValueError:
                    xyz = []
                if len(xyz) != 6:
                    raise ValueError(
                        f"<keypoints {arg}>: expected 6 numbers, shoulder x y z and wrist x y z "
                        "in camera coordinates (metres)"
                    )
                keypoints = {"shoulder": np.array(xyz[:3]), "wrist": np.array(xyz[3:])}
                intended = None
            seen = self.pointing.recognise(keypoints)
            self.gestures.append((intended, seen))
            log.info("pointing gesture %s: recognised %s", intended or "(keypoints)", seen)
            found = seen if seen is not None else found
        return found

    def _give_das(
        self, action: str, tokens: Sequence[str], previous_hel: str | None, *, asked: bool = False
    ) -> list[str]:
        """The DAs a perceived give action can have here (the classifier's likeliest of them
        is its DA): the action's DAs (``none`` aside), less those the dialogue rules out.

        * A reply to a wh-question (:data:`REPLY_W`) answers HEL's question for a value: only
          right after a HEL action that can ask one (a HEL action with the DA ``query_w``,
          find_study's request_ot and request_l). After a verification "shelf" is no reply to
          a wh-question but a correction.
        * A correction (the words say no right after HEL's verification: "no, try the
          drawer", "not there, it's on the shelf"; or, after any move, words that correct
          what was said or understood, :data:`_CORRECTING` or "I mean(t)", and none that says
          yes: "hang on, I meant the red cup", "sorry, I mean the yellow one", "actually, the
          shelf"; not "you mean the cupboard?", a check)
          negates what HEL showed or understood and names another value. Its give action's
          DA is an instruction, or a yes/no question where it asks one
          (:data:`CORRECTION_DAS`, the give DA that the user study's gold gives a correction,
          :func:`~findrl.interaction.virtual.acceptable_das`); the classifier chooses between
          them.
        * A question (``asked``: the words end with "?", typed or the question intonation the
          recogniser heard, :mod:`findrl.perception.prosody`) is a yes/no question or a check
          (:data:`QUESTION_DAS`), never an instruction, an explanation or a reply: "green
          cup?", "over there?" (the words alone would be an instruction). A question that
          corrects is a yes/no question, and so is an indirect request ("can you get the red
          cup?", :data:`INDIRECT_REQUEST`: the gold takes it as ``instruct`` or ``query_yn``,
          never ``check``). A false rise makes a statement a question ("i'm after
          the yellow cup?"): the price of hearing elliptic questions, which only the rise says.

        Where a rule would leave none of the action's DAs, it is not applied.
        """
        das = [d for d in self.task.eld_action(action).das if d != "none"]
        if previous_hel not in self._asks_value:
            das = [d for d in das if d != REPLY_W] or das
        forms = _word_forms(tokens)
        # "I meant" before the value it names (not "you know which one I mean?")
        says_i_mean = any(
            a == "i" and b in _CORRECTING_AFTER_I for a, b in itertools.pairwise(tokens[:-1])
        )
        corrects = bool(forms & _CORRECTING or says_i_mean) and not forms & _YES
        if (previous_hel in VERIFICATIONS and _says_no(tokens)) or corrects:
            das = [d for d in das if d in CORRECTION_DAS] or das
        if asked:
            # an indirect request ("can you get the red cup?") asks nothing to check: a
            # yes/no question in form, as either gold convention allows
            indirect = INDIRECT_REQUEST.match(" ".join(tokens)) is not None
            question = (_QUERY_YN,) if indirect else QUESTION_DAS
            das = [d for d in das if d in question] or das
        return das

    def _slotless(
        self, proba: dict[str, float], tokens: Sequence[str], previous_hel: str | None
    ) -> tuple[str, str, float]:
        """The slot-less action, its DA and the DA's probability among the candidates."""
        names = [a for a in _SLOTLESS if a in self.task.eld_action_names]
        forms = _word_forms(tokens)  # "nooo" says "no"
        negative = bool(forms & _REJECTING)
        says_no = _says_no(tokens)
        affirm_das = set(self.task.eld_action("affirm").das) if "affirm" in names else set()
        owners = {
            d: [a for a in names if d in self.task.eld_action(a).das]
            for a in names
            for d in self.task.eld_action(a).das
        }
        if "none" in names:
            # a DA of the scheme no ELD action allows (find_study: query_w, a wh-question to
            # the robot) is recognised, and changes no slot: the action none
            for d in unused_eld_das(self.task):
                if d in proba:
                    owners[d] = ["none"]
        negation_only = {d for d, own in owners.items() if own == ["negate"]}
        proba = dict(proba)
        if previous_hel not in VERIFICATIONS or says_no:
            # nothing to accept; or the words say no and not yes ("no thanks", "i don't think
            # that's it"): accepting ends the trial, so a no is never taken for a yes
            owners = {d: [a for a in own if a != "affirm"] for d, own in owners.items()}
        if (
            previous_hel in self._asks_value
            and "negate" in names
            and "none" in names
            and REPLY_W in self.task.eld_action("none").das
        ):
            # nothing to negate: HEL asked for a value ("where is it?"), and a no with no value
            # ("not sure", "no idea") is no rejection but the answer "I don't know" (the action
            # none, reply_w, as the corpus has it: ELD never negates right after a request);
            # a DA of the negation alone (reply_n, state_n, clarify) gives its probability to
            # reply_w, a DA it shares (instruct) is left to the other actions
            for d, own in list(owners.items()):
                if "negate" not in own:
                    continue
                owners[d] = [a for a in own if a != "negate"]
                if d in negation_only:
                    proba[REPLY_W] = proba.get(REPLY_W, 0.0) + proba.pop(d, 0.0)
                if not owners[d]:
                    del owners[d]
        answer = {False: "affirm", True: "negate"}[says_no]
        if previous_hel in VERIFICATIONS and answer in names:
            # ELD answers HEL's question: "okay" / "right" to "is this it?" is a yes, "no
            # thanks" a no (the acknowledgement's probability goes to affirm's first DA, or,
            # when the words say no, to negate's likeliest DA)
            answer_das = list(self.task.eld_action(answer).das)
            to = _best(proba, answer_das) if says_no else answer_das[0]
            for d, own in list(owners.items()):
                if own == ["acknowledge"]:
                    proba[to] = proba.get(to, 0.0) + proba.pop(d, 0.0)
                    del owners[d]
        for d, own in owners.items():
            if "negate" in own and (len(own) > 1 or d in affirm_das):
                # a DA that is an affirmation as much as a negation: the words decide
                owners[d] = ["negate"] if negative else [a for a in own if a != "negate"]
        owners = {d: own for d, own in owners.items() if own}
        das = sorted(owners)
        da = _best(proba, das)
        mass = sum(proba.get(d, 0.0) for d in das)
        confidence = proba.get(da, 0.0) / mass if mass > 0 else 0.0
        return owners[da][0], da, confidence


def _says_no(tokens: Sequence[str]) -> bool:
    """The words say no and not yes ("no", "nooo", "not there", "i don't think so"; not "yes,
    nothing else")."""
    forms = _word_forms(tokens)  # "nooo" says "no"
    says = forms & _NEGATIVE or any(t.endswith("n't") for t in tokens)
    return bool(says) and not forms & _YES


def _plain_forms(token: str) -> tuple[str, ...]:
    """The token and, drawn out ("nooo", "yesss"), its forms with each run of three or more
    letters said once and twice ("no", "noo")."""
    if not _DRAWN_OUT.search(token):
        return (token,)
    return (token, _DRAWN_OUT.sub(r"\1", token), _DRAWN_OUT.sub(r"\1\1", token))


def _word_forms(tokens: Sequence[str]) -> set[str]:
    """Every plain form (:func:`_plain_forms`) of the tokens: what the words say."""
    return {f for t in tokens for f in _plain_forms(t)}


def _resolved_ot(task: FindTask, ex: Extraction, kind_hint: str | None) -> str | None:
    """The O_T a give action gives: the extractor's, made as specific as the words allow.

    * A bare kind after a colour said alone ("the white one, the ball") is that colour's object
      of the kind, unless the words say no ("not the red one, the ball": a ball).
    * A colour alone that several objects share ("the red one", with no kind said or known):
      the first of them in the task's order (the extractor gives none; HEL verifies it, and ELD
      corrects a wrong guess, as after any mishearing) rather than asking again about what was
      just said. A colour no object has gives nothing.
    """
    ot = ex.ot
    colours = [m.colour for m in ex.objects if m.colour_only and m.colour is not None]
    if not colours:
        return ot
    colour = colours[-1]
    if ot is not None and task.has("kind", ot):
        if _word_forms(ex.tokens) & _NEGATIVE:
            return ot
        named = [o.name for o in task.objects if o.colour == colour and o.kind == ot]
        return named[0] if named else ot
    if ot is not None:
        return ot
    same = [o for o in task.objects if o.colour == colour]
    if kind_hint is not None:
        same = [o for o in same if o.kind == kind_hint] or same
    return same[0].name if same else None


def _gold_text(path: Path) -> str | None:
    """A WAV file's gold transcript beside it, where there is a readable one (else None, with a
    warning: the gold text is only for the log, never a reason to stop)."""
    if not path.exists():
        return None
    try:
        return path.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as e:
        log.warning("gold transcript %s not readable, ignored: %s", path, e)
        return None


def _best(proba: dict[str, float], allowed: Sequence[str]) -> str:
    return max(allowed, key=lambda d: (proba.get(d, 0.0), -allowed.index(d)))
