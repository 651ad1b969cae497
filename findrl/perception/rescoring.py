"""N-best rescoring of the recogniser's hypotheses with the task's lexicon and the dialogue.

The paper (§5.1) corrects recognition with a dictionary of the task's words and their
sound-alikes. pocketsphinx gives an N-best list from its lattice; :class:`Rescorer` picks
from it, per hypothesis:

* the decoder's path score (log base 1.0001, as pocketsphinx keeps it) relative to the best,
  times ``score_scale`` (1e-3: a thousand decoder units count as one);
* ``+ lexicon_weight`` per task word in it (kinds, colours, locations: :func:`task_terms`),
  after sound-alikes are mapped to the task word they stand for (the phonetic dictionary,
  :class:`~findrl.perception.phonetic.PhoneticLexicon`): the task LM's n-grams make
  the decoder trade a weakly heard task word for a common one ("from the kitchen" for
  "from the cabinet"), the N-best list often has it;
* ``+ context_weight`` times how much likelier the hypothesis is after what HEL just did
  than in general: log10 P(h | context) - log10 P(h), both bigram models over the task LM's
  vocabulary, the first estimated from the ELD utterances that followed HEL actions of that
  :class:`Expect` in the training corpus (:func:`context_models`): after "is this it?" a
  yes or no is likelier, after "what are you looking for?" an object. Without context models
  (no training trials), the context term counts 1 for a hypothesis that holds what was asked
  (an object, a location, a yes or no) and 0 otherwise.

The chosen hypothesis is returned with its sound-alikes corrected. The weights are tuned on
the tuning voices only (``findrl.perception.speech_eval.tune``).

    >>> from findrl.task import load_task
    >>> r = Rescorer(load_task("find_study"), RescoreConfig(lexicon_weight=1.0))
    >>> r.choose([(("the", "cap"), -100), (("the", "cup"), -400)], Expect.object)
    ('the', 'cup')
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from findrl.perception.language_model import ArpaModel, Smoothing, estimate, words
from findrl.perception.phonetic import PhoneticLexicon, task_terms
from findrl.task import FindTask, Speaker

#: Words that answer a yes/no question (the corpus' affirmations and negations).
YES_NO_WORDS = frozenset(
    [
        "yes",
        "yeah",
        "yep",
        "yup",
        "sure",
        "right",
        "correct",
        "exactly",
        "okay",
        "ok",
        "no",
        "nope",
        "nah",
        "not",
        "isn't",
        "wrong",
    ]
)


class Expect(enum.StrEnum):
    """What the dialogue makes ELD likely to say next."""

    any = "any"
    object = "object"
    location = "location"
    yes_no = "yes_no"


#: HEL's last action -> what ELD's answer likely holds.
EXPECT_AFTER: dict[str, Expect] = {
    "request_ot": Expect.object,
    "request_l": Expect.location,
    "verify_ot": Expect.yes_no,
    "verify_l": Expect.yes_no,
    "verify_o": Expect.yes_no,
}


def expectation(hel_action: str | None) -> Expect:
    """What ELD's next utterance likely holds after HEL's ``hel_action`` (a HelAction name)."""
    return EXPECT_AFTER.get(str(hel_action), Expect.any) if hel_action else Expect.any


def context_models(
    trials: Iterable[Any], vocabulary: Sequence[str], order: int = 2
) -> dict[Expect, ArpaModel]:
    """Per :class:`Expect` (``any`` included: all of them), an n-gram model over ``vocabulary``
    of the ELD utterances of ``trials`` that followed a HEL action of that expectation; words
    outside ``vocabulary`` are dropped (the decoder cannot say them)."""
    known = set(vocabulary)
    by: dict[Expect, list[list[str]]] = {e: [] for e in Expect}
    for t in trials:
        last: str | None = None
        for m in t.moves:
            if m.speaker == Speaker.HEL:
                last = m.action
            elif m.text.strip():
                ws = [w for w in words(m.text) if w in known]
                if ws:
                    by[expectation(last)].append(ws)
                    if expectation(last) is not Expect.any:
                        by[Expect.any].append(ws)
    return {e: estimate(ss, vocabulary, order, Smoothing.witten_bell) for e, ss in by.items()}


@dataclass(frozen=True)
class RescoreConfig:
    """Rescoring weights (``perception.speech.rescore``); ``n_best = 1`` turns it off."""

    n_best: int = 10
    score_scale: float = 1e-3
    lexicon_weight: float = 0.0
    context_weight: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.n_best, int) or not 1 <= self.n_best <= 100:
            raise ValueError(f"speech.rescore.n_best = {self.n_best!r}: expected 1 to 100")
        if not self.score_scale > 0:
            raise ValueError(f"speech.rescore.score_scale = {self.score_scale!r}: expected > 0")
        for name in ("lexicon_weight", "context_weight"):
            v = getattr(self, name)
            if not 0.0 <= v <= 100.0:
                raise ValueError(f"speech.rescore.{name} = {v!r}: expected 0 to 100")


class Rescorer:
    """Chooses among N-best hypotheses (see the module docstring)."""

    def __init__(
        self,
        task: FindTask,
        config: RescoreConfig,
        lexicon: PhoneticLexicon | None = None,
        contexts: Mapping[Expect, ArpaModel] | None = None,
    ) -> None:
        self.config = config
        self.lexicon = lexicon
        self.contexts = dict(contexts) if contexts else None
        self._terms = task_terms(task)
        self._concept = {w: t.concept for w, t in self._terms.items()}

    def correct(self, words: Sequence[str]) -> tuple[str, ...]:
        """``words`` with each sound-alike of a task word replaced by the task word."""
        if self.lexicon is None:
            return tuple(words)
        return tuple(w if w in self._terms else (self.lexicon.lookup(w) or w) for w in words)

    def _features(self, words: Sequence[str], expect: Expect) -> tuple[int, float]:
        concepts = [self._concept.get(w) for w in words]
        n_task = sum(c is not None for c in concepts)
        if expect is Expect.any:
            return n_task, 0.0
        if self.contexts is not None:
            general, given = self.contexts[Expect.any], self.contexts[expect]
            vocab = general.ngrams[1]
            ws = [w for w in words if (w,) in vocab]
            return n_task, given.sentence_logprob(ws) - general.sentence_logprob(ws)
        if expect is Expect.object:
            fits = any(c in ("kind", "colour") for c in concepts)
        elif expect is Expect.location:
            fits = "location" in concepts
        else:
            fits = any(w in YES_NO_WORDS for w in words)
        return n_task, float(fits)

    def score(
        self, words: Sequence[str], decoder_score: float, best: float, expect: Expect
    ) -> float:
        """The rescoring score of one hypothesis (the module docstring's sum)."""
        n_task, fits = self._features(words, expect)
        c = self.config
        return (
            c.score_scale * (decoder_score - best)
            + c.lexicon_weight * n_task
            + c.context_weight * fits
        )

    def choose(
        self, hypotheses: Sequence[tuple[Sequence[str], float]], expect: Expect = Expect.any
    ) -> tuple[str, ...]:
        """The best of ``hypotheses`` ((words, decoder score), decoder's best first),
        corrected; the first one wins ties. No hypotheses: ``()``."""
        if not hypotheses:
            return ()
        fixed = [(self.correct(w), s) for w, s in hypotheses[: self.config.n_best]]
        best = max(s for _, s in fixed)
        scored = [self.score(w, s, best, expect) for w, s in fixed]
        top = max(range(len(fixed)), key=lambda i: (scored[i], -i))
        return fixed[top][0]
