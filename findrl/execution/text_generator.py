"""Rule-based text generation for the robot's moves (paper §5.1).

The paper's robot speaks sentences from "a rule-based text generator that is based on the
corpus". :class:`TextGenerator` words a HEL (dialogue act, action) with the corpus grammar
(:class:`findrl.corpus.grammar.UtteranceGrammar`, the templates the synthetic corpus is worded
with), under a clean :class:`~findrl.corpus.grammar.GrammarStyle`: a robot does not say "um" or
break off and restart, and it names things by their canonical words (the words perception
listens for), unless a :class:`TextGeneratorConfig` asks otherwise.

The generator owns one seeded random stream, so a session (the same moves in the same order)
repeats word for word; :meth:`TextGenerator.reset` starts the stream again.

Example::

    >>> from findrl.task import load_task
    >>> gen = TextGenerator(load_task("find_study"), seed=0)
    >>> gen.generate("check", "verify_l", l="drawer")
    'In this drawer?'
    >>> gen.generate("none", "none")
    ''
"""

from __future__ import annotations

import logging
import random
from dataclasses import dataclass, fields

from findrl.corpus.grammar import GrammarStyle, UtteranceContext, UtteranceGrammar
from findrl.task import FindTask

__all__ = ["ROBOT_STYLE", "TextGenerator", "TextGeneratorConfig"]

log = logging.getLogger(__name__)


@dataclass
class TextGeneratorConfig:
    """How the robot words its moves (probabilities per utterance, as in ``GrammarStyle``).

    The defaults are a robot's clean speech: no fillers, false starts or openers, canonical
    words instead of synonyms and no ellipsis ("the red one"), but the corpus' paraphrases,
    politeness frames and deixis while pointing ("over here?").
    """

    seed: int = 0
    filler_prob: float = 0.0
    false_start_prob: float = 0.0
    synonym_prob: float = 0.0
    ellipsis_prob: float = 0.0
    politeness_prob: float = 0.3
    deixis_prob: float = 0.5

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"text.seed = {self.seed!r}: expected an integer")
        for f in fields(self):
            if f.name == "seed":
                continue
            value = getattr(self, f.name)
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not 0.0 <= value <= 1.0
            ):
                raise ValueError(f"text.{f.name} = {value!r}: expected a probability in [0, 1]")

    def style(self) -> GrammarStyle:
        """The grammar style these knobs describe (HEL never opens a trial: no openers)."""
        return GrammarStyle(
            filler_prob=self.filler_prob,
            false_start_prob=self.false_start_prob,
            synonym_prob=self.synonym_prob,
            ellipsis_prob=self.ellipsis_prob,
            politeness_prob=self.politeness_prob,
            deixis_prob=self.deixis_prob,
            opener_prob=0.0,
        )


#: The robot's default style (:class:`TextGeneratorConfig`'s defaults).
ROBOT_STYLE: GrammarStyle = TextGeneratorConfig().style()


class TextGenerator:
    """Words HEL's moves in the corpus' phrasing: ``generate(da, action, ot=, l=, o=)``.

    Args:
        task: the task whose inventories and words are used.
        seed: seed of the generator's random stream (which paraphrase, which frame).
        style: the grammar's variation; :data:`ROBOT_STYLE` (clean speech) by default.
    """

    def __init__(self, task: FindTask, seed: int = 0, *, style: GrammarStyle = ROBOT_STYLE) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise ValueError(f"TextGenerator seed = {seed!r}: expected an integer")
        self.task = task
        self.style = style
        self.seed = seed
        self.grammar = UtteranceGrammar(task, style)
        self._rng = random.Random(seed)

    @classmethod
    def from_config(cls, task: FindTask, cfg: TextGeneratorConfig) -> TextGenerator:
        return cls(task, cfg.seed, style=cfg.style())

    def reset(self, seed: int | None = None) -> None:
        """Start the random stream again (a new session), with ``seed`` or the original one."""
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int):
                raise ValueError(f"TextGenerator seed = {seed!r}: expected an integer")
            self.seed = seed
        self._rng = random.Random(self.seed)

    def generate(
        self,
        da: str,
        action: str,
        *,
        ot: str | None = None,
        l: str | None = None,
        o: str | None = None,
        pointing: bool = False,
        kind_mentioned: bool = False,
    ) -> str:
        """The sentence HEL says for one move; ``""`` exactly when ``da == "none"``.

        Args:
            da: the dialogue act (one of the action's DAs in the task config).
            action: HEL's action name.
            ot: the object type spoken of: an object name ("red_cup") or a kind ("cup");
                ``verify_ot`` needs it (or ``o``).
            l: a location name; ``verify_l`` needs it.
            o: the object held up or shown; ``verify_o`` needs it (or ``ot``).
            pointing: the robot points while speaking (licenses "here?", "this one?").
            kind_mentioned: the target's kind was already said (licenses "the red one"
                when the style's ``ellipsis_prob`` is above zero).

        Raises:
            ValueError: naming action and DA, for an (action, DA) the task does not allow, a
                missing required slot or a slot value that is not in the task.
        """
        text = self.grammar.realise(
            "HEL",
            action,
            da,
            self._rng,
            ot=ot,
            l=l,
            o=o,
            context=UtteranceContext(kind_mentioned=kind_mentioned, pointing=pointing),
        )
        log.debug("HEL %s/%s -> %r", action, da, text)
        return text
