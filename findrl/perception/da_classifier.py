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

Training is :func:`findrl.trainers.da_trainer.train_da_classifier`. A move without speech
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
import json
import logging
import os
import shutil
import tempfile
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from findrl.perception.synonyms import DEFAULT_WORDNET_ROOT, SynonymChoice
from findrl.task import Speaker
from findrl.utils.atomic import atomic_write_text

if TYPE_CHECKING:
    from transformers import AlbertForSequenceClassification, PreTrainedTokenizerBase

    from findrl.task import FindTask

log = logging.getLogger(__name__)

__all__ = [
    "META_FILE",
    "NO_SPEECH_DA",
    "SPECIAL_TOKENS",
    "DaClassifier",
    "DaClassifierConfig",
    "DaClassifierLoadError",
    "train_tokenizer",
]

#: The file beside the model and tokenizer that records the labels and the config.
META_FILE = "da_classifier.json"
FORMAT_VERSION = 1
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
    # -- training --
    epochs: int = 15
    batch_size: int = 32
    lr: float = 1e-3
    weight_decay: float = 0.01
    #: Share of the optimisation steps with a linear warm-up of the learning rate (then a
    #: linear decay to 0 at the last epoch), as ALBERT is trained.
    warmup_fraction: float = 0.1
    #: Gradient-norm clipping (``None``: off).
    grad_clip: float | None = 1.0
    #: Stop after this many epochs without a better validation accuracy (``None``: never).
    patience: int | None = 5
    # -- augmentation (EDA) of the training sentences --
    #: New sentences per distinct training sentence (0: no augmentation).
    n_aug: int = 4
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
        for name in (
            "classifier_dropout",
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
        d["speakers"] = [s.value for s in self.speakers]
        return d

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], source: str = "<dict>") -> DaClassifierConfig:
        """Build from a mapping (a saved classifier's config or a Hydra node).

        Raises:
            ValueError: an unknown key (naming it and the allowed ones) or a bad value.
        """
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(set(raw) - set(allowed))
        if unknown:
            raise ValueError(
                f"{source}: perception.da.{unknown[0]}: unknown key; allowed: {', '.join(allowed)}"
            )
        return cls(**dict(raw))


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


def train_tokenizer(texts: Sequence[str], vocab_size: int, max_length: int) -> Any:
    """A lower-casing BPE sub-word tokenizer trained on ``texts`` (a ``PreTrainedTokenizerFast``).

    Special tokens [PAD] [UNK] [CLS] [SEP] [MASK] have ids 0-4; every encoding is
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
    trainer = BpeTrainer(
        vocab_size=vocab_size, special_tokens=list(SPECIAL_TOKENS.values()), show_progress=False
    )
    tok.train_from_iterator(list(texts), trainer)
    cls, sep = SPECIAL_TOKENS["cls_token"], SPECIAL_TOKENS["sep_token"]
    tok.post_processor = processors.TemplateProcessing(
        single=f"{cls} $A {sep}",
        special_tokens=[(cls, tok.token_to_id(cls)), (sep, tok.token_to_id(sep))],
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
    :func:`findrl.trainers.da_trainer.train_da_classifier`.
    """

    def __init__(
        self,
        model: AlbertForSequenceClassification,
        tokenizer: PreTrainedTokenizerBase,
        labels: Sequence[str],
        config: DaClassifierConfig,
        task_name: str | None = None,
    ) -> None:
        self.labels = _check_labels(labels)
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

    # -- building ---------------------------------------------------------------------------
    @classmethod
    def create(
        cls,
        config: DaClassifierConfig,
        labels: Sequence[str],
        texts: Sequence[str] = (),
        task_name: str | None = None,
    ) -> DaClassifier:
        """An untrained classifier: from scratch (tokenizer trained on ``texts``) or from the
        pretrained folder ``config.model_name_or_path``. Weights are drawn from torch's global
        random state: seed it first.

        Raises:
            FileNotFoundError: the pretrained model or tokenizer is not available locally.
        """
        from transformers import AlbertConfig, AlbertForSequenceClassification, AutoTokenizer

        labels = _check_labels(labels)
        id2label = dict(enumerate(labels))
        label2id = {d: i for i, d in id2label.items()}
        if config.model_name_or_path is None:
            tokenizer = train_tokenizer(texts, config.vocab_size, config.max_length)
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
        return cls(model, tokenizer, labels, config, task_name)

    # -- prediction -------------------------------------------------------------------------
    def _encode(self, texts: Sequence[str]) -> Mapping[str, torch.Tensor]:
        enc = self.tokenizer(
            list(texts),
            padding=True,
            truncation=True,
            max_length=self.config.max_length,
            return_tensors="pt",
        )
        return {"input_ids": enc["input_ids"], "attention_mask": enc["attention_mask"]}

    def logits(self, texts: Sequence[str]) -> torch.Tensor:
        """The model's class scores, ``[len(texts), len(labels)]`` (float32, CPU).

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
        self.model.eval()
        device = next(self.model.parameters()).device
        out = []
        with torch.inference_mode():
            for s in range(0, len(texts), self.config.eval_batch_size):
                enc = self._encode(texts[s : s + self.config.eval_batch_size])
                enc = {k: v.to(device) for k, v in enc.items()}
                out.append(self.model(**enc).logits.float().cpu())
        if not out:
            return torch.zeros(0, len(self.labels))
        return torch.cat(out)

    def _proba(self, texts: Sequence[str]) -> torch.Tensor:
        texts = list(texts)
        for i, t in enumerate(texts):
            if not isinstance(t, str):
                raise TypeError(f"texts[{i}] = {t!r}: expected a string")
        spoken = [i for i, t in enumerate(texts) if t.strip()]
        probs = torch.zeros(len(texts), len(self.labels))
        probs[:, self._index[NO_SPEECH_DA]] = 1.0  # silent moves: DA none for sure
        if spoken:
            probs[spoken] = torch.softmax(self.logits([texts[i] for i in spoken]), dim=-1)
        return probs

    def predict(self, text: str) -> str:
        """The DA tag of one sentence; ``"none"`` for an empty or whitespace-only one."""
        return self.predict_batch([text])[0]

    def predict_proba(self, text: str) -> dict[str, float]:
        """Each DA tag's probability for one sentence (one-hot on ``"none"`` when empty)."""
        return dict(zip(self.labels, self._proba([text])[0].tolist(), strict=True))

    def predict_batch(self, texts: Sequence[str]) -> list[str]:
        """The DA tag of each sentence (batched through the model)."""
        return [self.labels[i] for i in self._proba(texts).argmax(-1).tolist()]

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
            files = sorted(p.name for p in tmp.iterdir())
            meta = {
                "format": FORMAT_VERSION,
                "labels": list(self.labels),
                "task": self.task_name,
                "files": [*files, META_FILE],
                "config": self.config.to_dict(),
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
        try:
            config = DaClassifierConfig.from_dict(meta["config"], source=str(meta_path))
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
        return cls(model, tokenizer, labels, config, meta.get("task"))


def _read_meta(path: Path) -> dict[str, Any]:
    try:
        meta = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DaClassifierLoadError(path, "<json>", None, f"not valid JSON: {e}") from e
    if not isinstance(meta, dict):
        raise DaClassifierLoadError(path, "<json>", meta, "expected a JSON object")
    if meta.get("format") != FORMAT_VERSION:
        raise DaClassifierLoadError(
            path, "format", meta.get("format"), f"allowed: {FORMAT_VERSION}"
        )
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
