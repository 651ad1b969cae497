"""The dialogue-act classifier of the robot's perception (paper §5.1): one sentence -> one DA.

As in the paper, the model is transformers' ``AlbertForSequenceClassification`` used as it is,
with one class per dialogue-act tag of the task (the task's full tag set, so a saved classifier
fits the task it was trained for). Two ways to get one, chosen by
:attr:`DaClassifierConfig.model_name_or_path`:

* ``None`` (the default: there is no model hub here): a lower-casing sub-word (BPE) tokenizer
  is trained on the corpus' sentences with the ``tokenizers`` library
  (:func:`train_tokenizer`), and a small ALBERT is built from scratch
  (:class:`transformers.AlbertConfig` from the config's sizes).
* a local folder (or a name already in the local Hugging Face cache) holding a pretrained
  ALBERT and its tokenizer: both are loaded with ``local_files_only=True`` and fine-tuned;
  a classification head of another size is replaced by a new one.

**The ensemble** (:attr:`DaClassifierConfig.ngram_weight`, default 0.9): ALBERT's
log-probabilities are mixed with those of a sparse n-gram logistic model
(:mod:`findrl.perception.ngram`: words, word pairs, character 3-5-grams, and with context HEL's
action joined with them), which holds up better on hand-written wording; 0 is ALBERT alone,
the paper's. Both are trained on the corpus' sentences plus the hand-written DA phrases of
:attr:`DaClassifierConfig.phrases` (:mod:`findrl.perception.da_phrases`; the classifier's
training data only, never the corpus). The paper's classifier is ``ngram_weight=0
phrases=null n_aug=4``.

Two options a researcher chooses in config (both recorded in the saved classifier):

* :attr:`DaClassifierConfig.context`: ``none`` classifies the sentence alone (the paper's);
  ``previous_hel`` gives the model HEL's previous action as well, as a special token before
  the sentence (``[after_verify_o] yes``; ``[after_none]`` when HEL has not moved yet), one
  token per HEL action of the task, added to the tokenizer so it is never split or
  lower-cased. The action is the context the annotated test files carry (their ``after``
  column); HEL's DA adds nothing the action does not say about ELD's reply.
* :attr:`DaClassifierConfig.calibrate`: the probabilities are ``softmax(logits / T)`` with a
  temperature ``T`` fitted on the validation split after training (temperature scaling,
  Guo et al. 2017): the argmax is unchanged, but a probability can be read as a confidence,
  which :attr:`DaClassifierConfig.min_confidence` thresholds (perception asks again below it).

Training is :func:`findrl.perception.da_trainer.train_da_classifier`. A move without speech
has the DA ``none`` in the corpus, so :meth:`DaClassifier.predict` of an empty or
whitespace-only text returns ``"none"`` without running the model (a pointing-only move is
such a move); :meth:`DaClassifier.logits` raises ``ValueError`` for it instead.

``transformers`` is imported only when a classifier is built or loaded.

Example::

    >>> clf = DaClassifier.load("outputs/da_classifier")  # doctest: +SKIP
    >>> clf.predict("Is it in the drawer?")  # doctest: +SKIP
    'query_yn'
    >>> clf.predict("   ")  # doctest: +SKIP
    'none'
"""

from __future__ import annotations

import contextlib
import enum
import json
import logging
import math
import os
import shutil
import tempfile
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from findrl.perception.ngram import NgramDaModel
from findrl.perception.synonyms import DEFAULT_WORDNET_ROOT, SynonymChoice
from findrl.task import Speaker
from findrl.utils.atomic import atomic_write_text

if TYPE_CHECKING:
    from transformers import AlbertForSequenceClassification, PreTrainedTokenizerBase

    from findrl.task import FindTask

log = logging.getLogger(__name__)

__all__ = [
    "CACHE_VERSION",
    "META_FILE",
    "NO_SPEECH_DA",
    "SPECIAL_TOKENS",
    "DaClassifier",
    "DaClassifierConfig",
    "DaClassifierLoadError",
    "DaContext",
    "context_token",
    "train_tokenizer",
]

#: The file beside the model and tokenizer that records the labels and the config.
META_FILE = "da_classifier.json"
#: 2 adds ``temperature`` and ``context_actions``; a format-1 folder loads with T = 1 and no
#: context.
#: 3 adds the n-gram model (``ngram.pt``, listed in ``files``) of the ensemble.
FORMAT_VERSION = 3
_READABLE_FORMATS = (1, 2, 3)
#: The n-gram model's file in a saved classifier folder (with ``ngram_weight > 0``).
NGRAM_FILE = "ngram.pt"
#: Part of the key of a cached classifier
#: (:func:`findrl.interaction.assemble.cached_da_classifier`): raise it when training changes
#: what a config trains, so old cached classifiers are retrained.
CACHE_VERSION = 3
#: The DA of a move without speech (every task's first tag).
NO_SPEECH_DA = "none"
#: Files every saved classifier holds (the tokenizer's own files are listed in META_FILE).
_CORE_FILES = (META_FILE, "config.json", "model.safetensors", "tokenizer_config.json")
SPECIAL_TOKENS = {
    "pad_token": "[PAD]",
    "unk_token": "[UNK]",
    "cls_token": "[CLS]",
    "sep_token": "[SEP]",
    "mask_token": "[MASK]",
}


class DaContext(enum.StrEnum):
    """What the classifier sees besides the sentence."""

    #: The sentence alone (the paper's).
    none = "none"
    #: HEL's previous action as a special token before the sentence.
    previous_hel = "previous_hel"


def context_token(hel_action: str) -> str:
    """The special token that stands for HEL's previous action ``hel_action``."""
    return f"[after_{hel_action}]"


@dataclass
class DaClassifierConfig:
    """Model, data and training settings of the DA classifier (the ``perception.da`` node).

    The default sizes give a from-scratch ALBERT of about 0.2 M parameters that trains on one
    CPU core in a minute or two. ``lr`` suits training from scratch; fine-tuning a real
    pretrained ALBERT wants about 2e-5 to 5e-5.
    """

    #: A local folder with a pretrained ALBERT and tokenizer; ``None`` builds one from scratch.
    model_name_or_path: str | None = None
    # -- from-scratch tokenizer and model --
    vocab_size: int = 2000
    embedding_size: int = 64
    hidden_size: int = 128
    num_hidden_layers: int = 2
    num_attention_heads: int = 4
    intermediate_size: int = 256
    classifier_dropout: float = 0.1
    #: Tokens per sentence, [CLS] and [SEP] included; longer sentences are truncated.
    max_length: int = 48
    #: The sentence alone (``none``, the paper's) or with HEL's previous action
    #: (``previous_hel``).
    context: DaContext = DaContext.none
    #: With ``previous_hel``: the share of the training sentences whose context token is
    #: replaced by ``[after_none]`` (drawn with the seed), so that a missing context (an
    #: annotated line without ``after``) reads as "no context" rather than "the trial's start".
    context_dropout: float = 0.25
    #: Fit a temperature on the validation split after training (temperature scaling), so the
    #: probabilities are calibrated confidences; false: T = 1.
    calibrate: bool = True
    #: Perception asks again instead of guessing when the chosen DA's probability (among the
    #: DAs perception chooses from) is below this, where the DA decides the move (affirm,
    #: negate, acknowledge, none); 0 never asks. Not part of training: a saved or cached
    #: classifier serves any value. The default was chosen on the dev set
    #: (``findrl/data/eld_utterances_dev.tsv``; ``bench/da_classifier.py --tsv``): of 0, 0.4,
    #: 0.5, 0.6, 0.7, 0.8 the highest that does not lower the intent accuracy over all lines
    #: (a re-prompt counted wrong). Rechecked for the ensemble (0, 0.3, ..., 0.7): 0.4 still
    #: (with context none, 0.5 asks again about one more dev line that it had right).
    min_confidence: float = 0.4
    # -- training --
    epochs: int = 15
    batch_size: int = 32
    lr: float = 1e-3
    weight_decay: float = 0.01
    #: Share of the optimisation steps with a linear warm-up of the learning rate (then a
    #: linear decay to 0 at the last epoch), as ALBERT is trained.
    warmup_fraction: float = 0.1
    #: Weighting of the loss by DA: each sentence weighs ``count(its DA) ** -class_balance``
    #: (0: plain cross-entropy; 1: every DA weighs the same in all), so DAs the corpus says
    #: rarely (explain, check, clarify) are still learned.
    class_balance: float = 0.0
    #: Gradient-norm clipping (``None``: off).
    grad_clip: float | None = 1.0
    #: Stop after this many epochs without a better validation accuracy (``None``: never).
    patience: int | None = 5
    # -- the n-gram half of the ensemble (findrl.perception.ngram) --
    #: The weight of the sparse n-gram logistic model in the ensemble: the classifier's
    #: log-probabilities are ``(1 - w) log p_ALBERT + w log p_ngram`` (before the
    #: temperature). 0: ALBERT alone (the paper's; no n-gram model is trained). Chosen on the
    #: dev set (``bench/da_classifier.py --tsv findrl/data/eld_utterances_dev.tsv``).
    ngram_weight: float = 0.9
    #: The n-gram model's L2 penalty and its full-batch Adam steps.
    ngram_l2: float = 1e-4
    ngram_steps: int = 300
    # -- extra training sentences (the classifier's only; never the corpus) --
    #: A YAML file of hand-written DA phrases (:mod:`findrl.perception.da_phrases`) added to
    #: the training sentences: ``builtin`` (``findrl/data/da_phrases.yaml``), a path, or null
    #: (the corpus alone, the paper's).
    phrases: str | None = "builtin"
    #: Fillings of each phrase with placeholders ({ot}, {l}, ...).
    phrase_fills: int = 3
    # -- the speech form of the training sentences --
    #: Also train on each training sentence's speech form (as the recogniser writes it: lower
    #: case, punctuation gone; :func:`findrl.perception.language_model.speech_form`) where it
    #: differs from the sentence, so that a question without its "?" or a capital-less reply
    #: reads as it does typed. False: the written sentences alone (the paper's); the speech
    #: perceptions (``perception=wav``, ``microphone``) set it true: it costs typed input
    #: 2-3 points of DA accuracy and gains speech-form input 4-8 (independent and fresh sets).
    speech_form: bool = False
    # -- augmentation (EDA) of the training sentences --
    #: New sentences per distinct training sentence (0: no augmentation; the paper's EDA: 4).
    #: Off by default: with the phrases, EDA lowered the dev set's DA accuracy (n-gram model:
    #: 0.951 -> 0.918 with n_aug = 1) and multiplies the training time.
    n_aug: int = 0
    alpha_sr: float = 0.1
    alpha_ri: float = 0.1
    alpha_rs: float = 0.1
    p_rd: float = 0.1
    synonyms: SynonymChoice = SynonymChoice.both
    wordnet_root: str = DEFAULT_WORDNET_ROOT
    # -- data --
    test_fraction: float = 0.1
    #: Part of the trials (of all) held out to pick the best epoch and to stop early.
    val_fraction: float = 0.1
    #: Whose utterances to learn: the robot classifies the person's (ELD's); HEL optional.
    speakers: tuple[Speaker, ...] = (Speaker.ELD,)
    #: Learn from the moves of augmented trials after their injected misunderstanding (the
    #: moves before it repeat the source trial's).
    use_augmented_trials: bool = True
    eval_batch_size: int = 128
    seed: int = 0

    def __post_init__(self) -> None:
        p = "perception.da"
        try:
            self.context = DaContext(self.context)
        except ValueError:
            allowed = ", ".join(c.value for c in DaContext)
            raise ValueError(f"{p}.context = {self.context!r}: allowed: {allowed}") from None
        for name in ("calibrate", "speech_form"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{p}.{name} = {getattr(self, name)!r}: expected true or false")
        if (
            isinstance(self.min_confidence, bool)
            or not isinstance(self.min_confidence, int | float)
            or not 0.0 <= self.min_confidence < 1.0
        ):
            raise ValueError(
                f"{p}.min_confidence = {self.min_confidence!r}: expected a probability in [0, 1)"
            )
        try:
            self.synonyms = SynonymChoice(self.synonyms)
        except ValueError:
            allowed = ", ".join(c.value for c in SynonymChoice)
            raise ValueError(f"{p}.synonyms = {self.synonyms!r}: allowed: {allowed}") from None
        if isinstance(self.speakers, str) or not isinstance(self.speakers, Sequence):
            raise ValueError(f"{p}.speakers = {self.speakers!r}: expected a list, e.g. [ELD]")
        try:
            self.speakers = tuple(dict.fromkeys(Speaker(s) for s in self.speakers))
        except ValueError:
            raise ValueError(f"{p}.speakers = {list(self.speakers)!r}: allowed: ELD, HEL") from None
        if not self.speakers:
            raise ValueError(f"{p}.speakers = []: name at least one of ELD, HEL")
        if self.model_name_or_path is not None and not str(self.model_name_or_path).strip():
            raise ValueError(
                f"{p}.model_name_or_path = {self.model_name_or_path!r}: expected a folder or null"
            )
        for name in (
            "vocab_size",
            "embedding_size",
            "hidden_size",
            "num_hidden_layers",
            "num_attention_heads",
            "intermediate_size",
            "epochs",
            "batch_size",
            "ngram_steps",
            "phrase_fills",
            "eval_batch_size",
        ):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{p}.{name} = {v!r}: expected an integer >= 1")
        if self.hidden_size % self.num_attention_heads:
            raise ValueError(
                f"{p}.hidden_size = {self.hidden_size}: must be a multiple of "
                f"num_attention_heads = {self.num_attention_heads}"
            )
        if self.vocab_size < len(SPECIAL_TOKENS) + 1:
            raise ValueError(f"{p}.vocab_size = {self.vocab_size}: expected >= 6")
        if not isinstance(self.max_length, int) or self.max_length < 3:
            raise ValueError(f"{p}.max_length = {self.max_length!r}: expected an integer >= 3")
        if not isinstance(self.n_aug, int) or self.n_aug < 0:
            raise ValueError(f"{p}.n_aug = {self.n_aug!r}: expected an integer >= 0")
        if self.lr <= 0:
            raise ValueError(f"{p}.lr = {self.lr!r}: expected > 0")
        if self.weight_decay < 0:
            raise ValueError(f"{p}.weight_decay = {self.weight_decay!r}: expected >= 0")
        if self.grad_clip is not None and self.grad_clip <= 0:
            raise ValueError(f"{p}.grad_clip = {self.grad_clip!r}: expected > 0 or null")
        if self.patience is not None and (not isinstance(self.patience, int) or self.patience < 1):
            raise ValueError(f"{p}.patience = {self.patience!r}: expected an integer >= 1 or null")
        if self.phrases is not None and (
            not isinstance(self.phrases, str) or not self.phrases.strip()
        ):
            raise ValueError(
                f"{p}.phrases = {self.phrases!r}: expected 'builtin', a YAML file or null"
            )
        if isinstance(self.ngram_l2, bool) or not (
            isinstance(self.ngram_l2, int | float) and self.ngram_l2 >= 0
        ):
            raise ValueError(f"{p}.ngram_l2 = {self.ngram_l2!r}: expected a number >= 0")
        for name in (
            "ngram_weight",
            "classifier_dropout",
            "class_balance",
            "context_dropout",
            "warmup_fraction",
            "alpha_sr",
            "alpha_ri",
            "alpha_rs",
            "p_rd",
        ):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{p}.{name} = {v!r}: expected a rate in [0, 1]")
        if not 0.0 < self.test_fraction < 1.0:
            raise ValueError(
                f"{p}.test_fraction = {self.test_fraction!r}: expected (0, 1) (the report needs "
                "held-out trials)"
            )
        if not 0.0 <= self.val_fraction < 1.0:
            raise ValueError(f"{p}.val_fraction = {self.val_fraction!r}: expected [0, 1)")
        if self.val_fraction + self.test_fraction >= 1.0:
            raise ValueError(
                f"{p}: val_fraction + test_fraction = "
                f"{self.val_fraction + self.test_fraction}: must leave trials to train on"
            )

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["synonyms"] = self.synonyms.value
        d["context"] = self.context.value
        d["speakers"] = [s.value for s in self.speakers]
        # The phrase file's digest: a cached classifier's key (the config's to_dict) changes
        # when the file's text does. Not a setting: from_dict drops it.
        d["phrases_digest"] = _phrases_digest(self.phrases)
        return d

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], source: str = "<dict>") -> DaClassifierConfig:
        """Build from a mapping (a saved classifier's config or a Hydra node).

        Raises:
            ValueError: an unknown key (naming it and the allowed ones) or a bad value.
        """
        allowed = [f.name for f in fields(cls)]
        raw = {k: v for k, v in raw.items() if k != "phrases_digest"}  # to_dict's record
        unknown = sorted(set(raw) - set(allowed))
        if unknown:
            raise ValueError(
                f"{source}: perception.da.{unknown[0]}: unknown key; allowed: {', '.join(allowed)}"
            )
        return cls(**dict(raw))


def _phrases_digest(name: str | None) -> str | None:
    from findrl.perception.da_phrases import phrases_digest

    try:
        return phrases_digest(name)
    except FileNotFoundError:
        return None  # training names the missing file


class DaClassifierLoadError(ValueError):
    """A saved classifier cannot be used; the message names the file, field, value and why."""

    def __init__(self, path: str | Path, field_name: str, value: Any, problem: str) -> None:
        self.path, self.field, self.value, self.problem = str(path), field_name, value, problem
        super().__init__(f"{path}: field '{field_name}' = {value!r}: {problem}")


@contextlib.contextmanager
def _quiet_transformers() -> Iterator[None]:
    """No tqdm bars from transformers while saving and loading (library code stays quiet)."""
    from transformers.utils import logging as hf_logging

    was = hf_logging.is_progress_bar_enabled()
    hf_logging.disable_progress_bar()
    try:
        yield
    finally:
        if was:
            hf_logging.enable_progress_bar()


def train_tokenizer(
    texts: Sequence[str], vocab_size: int, max_length: int, extra_tokens: Sequence[str] = ()
) -> Any:
    """A lower-casing BPE sub-word tokenizer trained on ``texts`` (a ``PreTrainedTokenizerFast``).

    Special tokens [PAD] [UNK] [CLS] [SEP] [MASK] have ids 0-4, then ``extra_tokens`` (the
    context tokens: whole, never lower-cased or split, wherever they occur in a text); every
    encoding is
    ``[CLS] ... [SEP]``; words are split at spaces and punctuation first (BERT's
    pre-tokenizer), so "?" is a token of its own. Same texts -> same vocabulary: BPE without a
    continuing-subword prefix, because the ``tokenizers`` WordPiece trainer is not
    reproducible (huggingface/tokenizers#1794: its "##" pieces get ids in hash-map order, and
    those ids break ties between merges).
    """
    from tokenizers import Tokenizer, models, normalizers, pre_tokenizers, processors
    from tokenizers.trainers import BpeTrainer
    from transformers import PreTrainedTokenizerFast

    if not texts:
        raise ValueError("train_tokenizer: no texts to learn a vocabulary from")
    tok = Tokenizer(models.BPE(unk_token=SPECIAL_TOKENS["unk_token"]))
    tok.normalizer = normalizers.BertNormalizer(lowercase=True)
    tok.pre_tokenizer = pre_tokenizers.BertPreTokenizer()
    extra = list(dict.fromkeys(extra_tokens))
    trainer = BpeTrainer(
        vocab_size=vocab_size + len(extra),
        special_tokens=[*SPECIAL_TOKENS.values(), *extra],
        show_progress=False,
    )
    tok.train_from_iterator(list(texts), trainer)
    cls, sep = SPECIAL_TOKENS["cls_token"], SPECIAL_TOKENS["sep_token"]
    tok.post_processor = processors.TemplateProcessing(
        single=f"{cls} $A {sep}",
        special_tokens=[(cls, tok.token_to_id(cls)), (sep, tok.token_to_id(sep))],
    )
    if extra:
        return PreTrainedTokenizerFast(
            tokenizer_object=tok,
            model_max_length=max_length,
            additional_special_tokens=extra,
            **SPECIAL_TOKENS,
        )
    return PreTrainedTokenizerFast(
        tokenizer_object=tok, model_max_length=max_length, **SPECIAL_TOKENS
    )


def _check_labels(labels: Sequence[str]) -> tuple[str, ...]:
    labels = tuple(labels)
    if len(labels) < 2 or len(set(labels)) != len(labels):
        raise ValueError(f"labels = {list(labels)!r}: expected at least two distinct DA tags")
    if NO_SPEECH_DA not in labels:
        raise ValueError(
            f"labels = {list(labels)!r}: must hold {NO_SPEECH_DA!r} (the DA of a move "
            "without speech)"
        )
    return labels


class DaClassifier:
    """An ALBERT sequence classifier and its tokenizer, mapping one sentence to a DA tag.

    Build one with :meth:`create` (untrained) or :meth:`load`; train it with
    :func:`findrl.perception.da_trainer.train_da_classifier`.
    """

    def __init__(
        self,
        model: AlbertForSequenceClassification,
        tokenizer: PreTrainedTokenizerBase,
        labels: Sequence[str],
        config: DaClassifierConfig,
        task_name: str | None = None,
        *,
        context_actions: Sequence[str] = (),
        temperature: float = 1.0,
        ngram: NgramDaModel | None = None,
    ) -> None:
        self.labels = _check_labels(labels)
        if ngram is not None and ngram.num_classes != len(self.labels):
            raise ValueError(
                f"the n-gram model has {ngram.num_classes} classes but {len(self.labels)} labels"
            )
        #: The n-gram model of the ensemble (``None``: ALBERT alone).
        self.ngram = ngram
        if model.config.num_labels != len(self.labels):
            raise ValueError(
                f"model has {model.config.num_labels} classes but {len(self.labels)} labels"
            )
        if tokenizer.pad_token_id is None:
            raise ValueError("the tokenizer has no padding token (pad_token)")
        self.model = model.eval()
        self.tokenizer = tokenizer
        self.config = config
        self.task_name = task_name
        self._index = {d: i for i, d in enumerate(self.labels)}
        #: HEL's actions the context tokens stand for (empty with ``context = none``).
        self.context_actions = tuple(context_actions)
        if config.context is DaContext.previous_hel:
            if "none" not in self.context_actions:
                raise ValueError(
                    f"context_actions = {list(self.context_actions)!r}: with perception.da."
                    "context = previous_hel expected HEL's actions, 'none' among them"
                )
            unk = tokenizer.unk_token_id
            lost = [
                a
                for a in self.context_actions
                if tokenizer.convert_tokens_to_ids(context_token(a)) in (None, unk)
            ]
            if lost:
                raise ValueError(
                    f"the tokenizer lacks the context tokens of {lost}: build the classifier "
                    "with DaClassifier.create"
                )
        self.temperature = temperature

    @property
    def known_words(self) -> frozenset[str]:
        """The words the classifier has learned weights for (its n-gram model's words; empty
        without one): perception does not take them for unknown words."""
        if self.ngram is None:
            return frozenset()
        return frozenset(f[2:] for f in self.ngram.vocabulary if f.startswith("w:") and f != "w:?")

    @property
    def context(self) -> DaContext:
        """What the classifier sees besides the sentence (``config.context``)."""
        return self.config.context

    @property
    def temperature(self) -> float:
        """The softmax temperature of :meth:`predict_proba` (1: uncalibrated)."""
        return self._temperature

    @temperature.setter
    def temperature(self, value: float) -> None:
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ValueError(f"temperature = {value!r}: expected a finite number > 0")
        self._temperature = float(value)

    # -- building ---------------------------------------------------------------------------
    @classmethod
    def create(
        cls,
        config: DaClassifierConfig,
        labels: Sequence[str],
        texts: Sequence[str] = (),
        task_name: str | None = None,
        context_actions: Sequence[str] = (),
    ) -> DaClassifier:
        """An untrained classifier: from scratch (tokenizer trained on ``texts``) or from the
        pretrained folder ``config.model_name_or_path``. Weights are drawn from torch's global
        random state: seed it first. With ``config.context = previous_hel``,
        ``context_actions`` are HEL's action names (``task.hel_action_names``): each gets its
        special token (:func:`context_token`).

        Raises:
            FileNotFoundError: the pretrained model or tokenizer is not available locally.
        """
        from transformers import AlbertConfig, AlbertForSequenceClassification, AutoTokenizer

        labels = _check_labels(labels)
        id2label = dict(enumerate(labels))
        label2id = {d: i for i, d in id2label.items()}
        if config.context is DaContext.none:
            context_actions = ()
        tokens = [context_token(a) for a in context_actions]
        if config.model_name_or_path is None:
            tokenizer = train_tokenizer(texts, config.vocab_size, config.max_length, tokens)
            albert = AlbertConfig(
                vocab_size=len(tokenizer),
                embedding_size=config.embedding_size,
                hidden_size=config.hidden_size,
                num_hidden_layers=config.num_hidden_layers,
                num_attention_heads=config.num_attention_heads,
                intermediate_size=config.intermediate_size,
                max_position_embeddings=max(config.max_length, 8),
                classifier_dropout_prob=config.classifier_dropout,
                pad_token_id=tokenizer.pad_token_id,
                bos_token_id=tokenizer.cls_token_id,
                eos_token_id=tokenizer.sep_token_id,
                num_labels=len(labels),
                id2label=id2label,
                label2id=label2id,
            )
            model = AlbertForSequenceClassification(albert)
        else:
            path = config.model_name_or_path
            try:
                with _quiet_transformers():
                    tokenizer = AutoTokenizer.from_pretrained(path, local_files_only=True)
                    model = AlbertForSequenceClassification.from_pretrained(
                        path,
                        num_labels=len(labels),
                        id2label=id2label,
                        label2id=label2id,
                        classifier_dropout_prob=config.classifier_dropout,
                        ignore_mismatched_sizes=True,
                        local_files_only=True,
                    )
            except OSError as e:
                raise FileNotFoundError(
                    f"perception.da.model_name_or_path = {path!r}: no pretrained ALBERT with a "
                    "tokenizer there; expected a local folder written by save_pretrained "
                    f"(config.json, model weights, tokenizer files); nothing is downloaded ({e})"
                ) from e
            if tokenizer.pad_token_id is None:
                raise ValueError(
                    f"perception.da.model_name_or_path = {path!r}: its tokenizer has no "
                    "padding token (pad_token)"
                )
            if tokens:
                tokenizer.add_special_tokens({"additional_special_tokens": tokens})
                model.resize_token_embeddings(len(tokenizer))
        return cls(model, tokenizer, labels, config, task_name, context_actions=context_actions)

    # -- prediction -------------------------------------------------------------------------
    def model_input(self, text: str, previous_hel: str | None = None) -> str:
        """The text the model reads for ``text`` said after HEL's action ``previous_hel``
        (``None``: HEL has not moved yet): the sentence alone with ``context = none``, else the
        context token before it.

        Raises:
            ValueError: ``previous_hel`` is not one of the classifier's HEL actions.
        """
        if self.config.context is DaContext.none:
            return text
        action = "none" if previous_hel is None else previous_hel
        if action not in self.context_actions:
            raise ValueError(
                f"previous_hel = {previous_hel!r}: not a HEL action of the classifier; allowed: "
                f"{', '.join(self.context_actions)} (or None)"
            )
        return f"{context_token(action)} {text}"

    def _inputs(self, texts: Sequence[str], previous_hel: Sequence[str | None] | None) -> list[str]:
        if previous_hel is None:
            previous_hel = [None] * len(texts)
        if len(previous_hel) != len(texts):
            raise ValueError(
                f"previous_hel has {len(previous_hel)} entries for {len(texts)} texts: expected "
                "one per text"
            )
        return [self.model_input(t, p) for t, p in zip(texts, previous_hel, strict=True)]

    def _encode(self, texts: Sequence[str]) -> Mapping[str, torch.Tensor]:
        enc = self.tokenizer(
            list(texts),
            padding=True,
            truncation=True,
            max_length=self.config.max_length,
            return_tensors="pt",
        )
        return {"input_ids": enc["input_ids"], "attention_mask": enc["attention_mask"]}

    def logits(
        self, texts: Sequence[str], previous_hel: Sequence[str | None] | None = None
    ) -> torch.Tensor:
        """The model's class scores, ``[len(texts), len(labels)]`` (float32, CPU), before the
        temperature; ``previous_hel``: HEL's previous action of each text (the context). With
        an n-gram model (``ngram_weight > 0``) they are the ensemble's mixed
        log-probabilities.

        Raises:
            ValueError: a text is empty or whitespace only (it has no model output).
            TypeError: a text is not a string.
        """
        texts = list(texts)
        for i, t in enumerate(texts):
            if not isinstance(t, str):
                raise TypeError(f"texts[{i}] = {t!r}: expected a string")
            if not t.strip():
                raise ValueError(
                    f"texts[{i}] = {t!r}: empty text has no logits (predict() answers "
                    f"{NO_SPEECH_DA!r} for it)"
                )
        texts = self._inputs(texts, previous_hel)
        if not texts:
            return torch.zeros(0, len(self.labels))
        albert = self.albert_logits(texts)
        w = self.config.ngram_weight
        if self.ngram is None or w == 0:
            return albert
        with torch.inference_mode():
            ngram = self.ngram.logits(texts)
        return (1 - w) * albert.log_softmax(-1) + w * ngram.log_softmax(-1)

    def albert_logits(self, inputs: Sequence[str]) -> torch.Tensor:
        """ALBERT's class scores of the model inputs (context tokens included)."""
        self.model.eval()
        device = next(self.model.parameters()).device
        out = []
        with torch.inference_mode():
            for s in range(0, len(inputs), self.config.eval_batch_size):
                enc = self._encode(inputs[s : s + self.config.eval_batch_size])
                enc = {k: v.to(device) for k, v in enc.items()}
                out.append(self.model(**enc).logits.float().cpu())
        if not out:
            return torch.zeros(0, len(self.labels))
        return torch.cat(out)

    def proba(
        self, texts: Sequence[str], previous_hel: Sequence[str | None] | None = None
    ) -> torch.Tensor:
        """Each text's DA probabilities ``softmax(logits / temperature)``,
        ``[len(texts), len(labels)]``; one-hot on ``"none"`` for an empty text."""
        texts = list(texts)
        for i, t in enumerate(texts):
            if not isinstance(t, str):
                raise TypeError(f"texts[{i}] = {t!r}: expected a string")
        self._inputs(texts, previous_hel)  # every context is checked, silent texts' too
        prev = list(previous_hel) if previous_hel is not None else [None] * len(texts)
        spoken = [i for i, t in enumerate(texts) if t.strip()]
        probs = torch.zeros(len(texts), len(self.labels))
        probs[:, self._index[NO_SPEECH_DA]] = 1.0  # silent moves: DA none for sure
        if spoken:
            logits = self.logits([texts[i] for i in spoken], [prev[i] for i in spoken])
            probs[spoken] = torch.softmax(logits / self.temperature, dim=-1)
        return probs

    def predict(self, text: str, previous_hel: str | None = None) -> str:
        """The DA tag of one sentence; ``"none"`` for an empty or whitespace-only one."""
        return self.predict_batch([text], [previous_hel])[0]

    def predict_proba(self, text: str, previous_hel: str | None = None) -> dict[str, float]:
        """Each DA tag's probability for one sentence said after HEL's action
        ``previous_hel`` (used with ``context = previous_hel``); one-hot on ``"none"`` when
        empty."""
        return dict(zip(self.labels, self.proba([text], [previous_hel])[0].tolist(), strict=True))

    def predict_batch(
        self, texts: Sequence[str], previous_hel: Sequence[str | None] | None = None
    ) -> list[str]:
        """The DA tag of each sentence (batched through the model)."""
        return [self.labels[i] for i in self.proba(texts, previous_hel).argmax(-1).tolist()]

    # -- saving and loading -----------------------------------------------------------------
    def save(self, folder: str | Path) -> Path:
        """Write the model (``save_pretrained``), tokenizer and :data:`META_FILE` to ``folder``.

        Atomic: everything is written into a temporary folder beside it, which then replaces
        ``folder`` (an existing one is moved aside first and deleted after).
        """
        folder = Path(folder)

        def write(tmp: Path) -> None:
            with _quiet_transformers():
                self.model.save_pretrained(tmp)
                self.tokenizer.save_pretrained(tmp)
            if self.ngram is not None:
                self.ngram.save(tmp / NGRAM_FILE)
            files = sorted(p.name for p in tmp.iterdir())
            meta = {
                "format": FORMAT_VERSION,
                "labels": list(self.labels),
                "task": self.task_name,
                "files": [*files, META_FILE],
                "config": self.config.to_dict(),
                "temperature": self.temperature,
                "context_actions": list(self.context_actions),
            }
            atomic_write_text(tmp / META_FILE, json.dumps(meta, indent=2) + "\n")

        _atomic_folder(folder, write)
        log.info("DA classifier saved to %s", folder)
        return folder

    @classmethod
    def load(cls, folder: str | Path, task: FindTask | None = None) -> DaClassifier:
        """Load a classifier written by :meth:`save`; with ``task``, check its labels fit it.

        Raises:
            FileNotFoundError: ``folder`` or one of its files is missing (all are named).
            DaClassifierLoadError: :data:`META_FILE` is malformed, the model does not fit its
                labels, or the labels are not the task's dialogue acts.
        """
        from transformers import AlbertForSequenceClassification, AutoTokenizer

        folder = Path(folder)
        if not folder.is_dir():
            raise FileNotFoundError(f"DA classifier folder {str(folder)!r} does not exist")
        meta_path = folder / META_FILE
        listed: list[str] = []
        if meta_path.is_file():
            meta = _read_meta(meta_path)
            listed = meta["files"]
        expected = list(dict.fromkeys([*_CORE_FILES, *listed]))
        missing = [f for f in expected if not (folder / f).is_file()]
        if missing:
            raise FileNotFoundError(
                f"DA classifier folder {str(folder)!r} lacks {', '.join(missing)}; a saved "
                f"classifier holds {', '.join(expected)} (write it with DaClassifier.save)"
            )
        labels = meta["labels"]
        raw_config = dict(meta["config"])
        if meta["format"] < 3:  # before the ensemble and the phrases: ALBERT on the corpus
            raw_config.setdefault("ngram_weight", 0.0)
            raw_config.setdefault("phrases", None)
        # saved before the option: trained on the written sentences alone
        raw_config.setdefault("speech_form", False)
        try:
            config = DaClassifierConfig.from_dict(raw_config, source=str(meta_path))
        except (TypeError, ValueError) as e:
            raise DaClassifierLoadError(meta_path, "config", meta["config"], str(e)) from e
        if task is not None and tuple(labels) != task.dialogue_acts:
            raise DaClassifierLoadError(
                meta_path,
                "labels",
                labels,
                f"the classifier does not fit task '{task.name}', whose dialogue acts are "
                f"{', '.join(task.dialogue_acts)}: train one for this task",
            )
        with _quiet_transformers():
            model = AlbertForSequenceClassification.from_pretrained(folder, local_files_only=True)
            tokenizer = AutoTokenizer.from_pretrained(folder, local_files_only=True)
        model_labels = [model.config.id2label[i] for i in range(model.config.num_labels)]
        if model_labels != labels:
            raise DaClassifierLoadError(
                folder / "config.json",
                "id2label",
                model_labels,
                f"the model's classes differ from the labels of {META_FILE}: {labels}",
            )
        ngram = None
        if NGRAM_FILE in listed:
            try:
                ngram = NgramDaModel.load(folder / NGRAM_FILE)
            except (ValueError, RuntimeError, OSError) as e:
                raise DaClassifierLoadError(folder / NGRAM_FILE, "<file>", None, str(e)) from e
        elif config.ngram_weight > 0:
            raise DaClassifierLoadError(
                meta_path,
                "files",
                listed,
                f"config ngram_weight = {config.ngram_weight} but no {NGRAM_FILE}",
            )
        try:
            return cls(
                model,
                tokenizer,
                labels,
                config,
                meta.get("task"),
                context_actions=meta.get("context_actions", []),
                temperature=meta.get("temperature", 1.0),
                ngram=ngram,
            )
        except ValueError as e:
            raise DaClassifierLoadError(
                meta_path, "temperature/context_actions", None, str(e)
            ) from e


def _read_meta(path: Path) -> dict[str, Any]:
    try:
        meta = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DaClassifierLoadError(path, "<json>", None, f"not valid JSON: {e}") from e
    if not isinstance(meta, dict):
        raise DaClassifierLoadError(path, "<json>", meta, "expected a JSON object")
    if meta.get("format") not in _READABLE_FORMATS:
        raise DaClassifierLoadError(
            path, "format", meta.get("format"), f"allowed: {', '.join(map(str, _READABLE_FORMATS))}"
        )
    temperature = meta.get("temperature", 1.0)
    if isinstance(temperature, bool) or not (
        isinstance(temperature, int | float) and math.isfinite(temperature) and temperature > 0
    ):
        raise DaClassifierLoadError(path, "temperature", temperature, "expected a number > 0")
    actions = meta.get("context_actions", [])
    if not (isinstance(actions, list) and all(isinstance(a, str) for a in actions)):
        raise DaClassifierLoadError(path, "context_actions", actions, "expected a list of names")
    labels = meta.get("labels")
    if not (isinstance(labels, list) and labels and all(isinstance(x, str) for x in labels)):
        raise DaClassifierLoadError(path, "labels", labels, "expected a list of DA tags")
    try:
        _check_labels(labels)
    except ValueError as e:
        raise DaClassifierLoadError(path, "labels", labels, str(e)) from e
    files = meta.get("files", [])
    if not (isinstance(files, list) and all(isinstance(x, str) and "/" not in x for x in files)):
        raise DaClassifierLoadError(path, "files", files, "expected a list of file names")
    if not isinstance(meta.get("config"), dict):
        raise DaClassifierLoadError(path, "config", meta.get("config"), "expected an object")
    return meta


def _atomic_folder(folder: Path, write: Callable[[Path], None]) -> None:
    """Run ``write`` on a temporary folder beside ``folder``, then put it in its place."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"{str(folder)!r} exists and is not a folder")
    tmp = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.", suffix=".tmp"))
    try:
        write(tmp)
        if folder.exists():
            # Directories cannot be renamed over a non-empty one: move the old one aside.
            old = folder.parent / f".{folder.name}.{uuid.uuid4().hex}.old"
            os.rename(folder, old)
            os.rename(tmp, folder)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
