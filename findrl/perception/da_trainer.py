"""Training of the dialogue-act classifier (paper §5.1) and its report.

The sentences are the moves with speech of the chosen speakers (ELD by default: the robot
classifies the person's utterances), labelled with their gold DA; a sentence is classified
alone (``context = none``, the paper's) or after HEL's previous action (``previous_hel``: the
last HEL move before it in its trial, ``none`` at the trial's start). Trials are split *by
source trial* into train, validation and test (as for the user simulator:
:func:`split_trials`), so a held-out sentence is never seen through an augmented copy of its
trial. The DA phrases (``phrases``, :func:`phrase_sentences`) join the training sentences;
the n-gram half of the ensemble (``ngram_weight > 0``, :func:`fit_ngram`) is fitted on the same
inputs before ALBERT, so the best epoch is the ensemble's. Only the training sentences are
augmented (EDA, :func:`findrl.perception.augment.augment`, ``n_aug`` new sentences per distinct
training sentence). The loss is the cross-entropy; the optimiser is AdamW, i.e. Adam with
the weight decay decoupled from the gradient as ALBERT and BERT are fine-tuned (with
``weight_decay=0`` it is Adam exactly), with a linear warm-up and decay of the learning rate.
Every epoch logs the loss, the validation accuracy and the rate; the weights of the epoch with
the best validation accuracy are kept. Then, with ``calibrate``, a temperature is fitted on the
validation split (:func:`fit_temperature`: the one that minimises its negative log-likelihood)
and the report gives the NLL and the expected calibration error (:func:`calibration_error`)
before and after, on the validation and on the held-out test split. A seed fixes everything:
the split, the augmentation, the tokenizer, the initial weights, the dropout and the order of
the batches.

Example::

    >>> from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
    >>> from findrl.task import load_task
    >>> task = load_task("find_study")
    >>> trials = generate_corpus(task, SyntheticCorpusConfig(n_trials=30))
    >>> clf, report = train_da_classifier(task, trials, DaClassifierConfig(epochs=2))
    >>> report.test_accuracy > report.majority_accuracy  # doctest: +SKIP
    True
"""

from __future__ import annotations

import json
import logging
import math
import random
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F

from findrl.corpus.schema import Trial
from findrl.perception.augment import augment
from findrl.perception.da_classifier import DaClassifier, DaClassifierConfig, DaContext
from findrl.perception.language_model import speech_form
from findrl.perception.ngram import NgramDaModel
from findrl.perception.synonyms import make_synonym_source
from findrl.task import FindTask, Speaker
from findrl.trainers.simulator_trainer import split_trials
from findrl.utils.atomic import atomic_write_text
from findrl.utils.progress import progress_iter

log = logging.getLogger(__name__)

__all__ = [
    "Calibration",
    "DaReport",
    "DaScore",
    "Sentence",
    "TrainingData",
    "calibration_error",
    "fit_ngram",
    "fit_temperature",
    "phrase_sentences",
    "score_predictions",
    "sentences_from_trials",
    "train_da_classifier",
    "training_data",
]


@dataclass(frozen=True)
class Sentence:
    """One utterance with its gold DA and where it comes from."""

    text: str
    da: str
    trial: int
    move: int
    #: HEL's last action before this move in its trial (``"none"``: HEL has not moved yet).
    previous_hel: str = "none"


def sentences_from_trials(
    task: FindTask,
    trials: Sequence[Trial],
    cfg: DaClassifierConfig,
    indices: Sequence[int] | None = None,
) -> list[Sentence]:
    """The classifier's examples: moves with speech of ``cfg.speakers`` in the trials at
    ``indices`` (all by default). Of an augmented trial only the moves after its injection are
    taken (the others repeat its source trial), and only with ``cfg.use_augmented_trials``.

    Raises:
        ValueError: a move's DA is not one of the task's, naming the trial, move and tags.
    """
    out = []
    for ti in range(len(trials)) if indices is None else indices:
        trial = trials[ti]
        if trial.augmented and not cfg.use_augmented_trials:
            continue
        previous_hel = "none"
        for mi, m in enumerate(trial.moves):
            before, previous_hel = (
                previous_hel,
                m.action if m.speaker is Speaker.HEL else previous_hel,
            )
            if m.speaker not in cfg.speakers or not m.text.strip():
                continue
            if trial.augmented and not m.augmented:
                continue
            if not task.has("da", m.da):
                raise ValueError(
                    f"trial {trial.id!r}: field 'moves[{mi}].da' = {m.da!r}: not a dialogue act "
                    f"of task '{task.name}'; allowed: {', '.join(task.dialogue_acts)}"
                )
            out.append(Sentence(m.text, m.da, ti, mi, before))
    return out


# ------------------------------------------------------------------------------------------
# The report
# ------------------------------------------------------------------------------------------
@dataclass
class DaScore:
    """One DA's scores on the test sentences (``None`` where undefined: never predicted /
    never in the test set)."""

    precision: float | None
    recall: float | None
    f1: float | None
    support: int


@dataclass
class Calibration:
    """The fitted temperature and what it did: negative log-likelihood (nats per sentence) and
    expected calibration error (15 equal-width confidence bins) before (T = 1) and after, on
    the validation split it was fitted on and on the held-out test split."""

    temperature: float
    val_nll_before: float
    val_nll_after: float
    val_ece_before: float
    val_ece_after: float
    test_nll_before: float
    test_nll_after: float
    test_ece_before: float
    test_ece_after: float


@dataclass
class DaReport:
    """What training gave: held-out accuracy against the majority baseline, per-DA scores,
    the confusion matrix, the sizes, the per-epoch history."""

    test_accuracy: float
    majority_label: str
    majority_accuracy: float
    #: Best validation accuracy and its epoch (1-based; ``None`` without a validation split).
    val_accuracy: float | None
    best_epoch: int
    epochs_run: int
    #: Test scores of every DA that is in the test set or was predicted, in tag order.
    per_da: dict[str, DaScore]
    #: Rows: gold DA, columns: predicted DA, both in :attr:`confusion_labels` order.
    confusion: list[list[int]]
    confusion_labels: list[str]
    sizes: dict[str, int]
    train_seconds: float
    history: list[dict[str, float | None]] = field(default_factory=list)
    config: dict[str, Any] = field(default_factory=dict)
    #: The temperature scaling (``None``: ``calibrate`` off or no validation split).
    calibration: Calibration | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> DaReport:
        d = dict(raw)
        d["per_da"] = {k: DaScore(**v) for k, v in d["per_da"].items()}
        if d.get("calibration") is not None:
            d["calibration"] = Calibration(**d["calibration"])
        return cls(**d)

    def to_json(self, path: str | Path | None = None) -> str:
        """The report as JSON; written atomically to ``path`` when given."""
        text = json.dumps(self.to_dict(), indent=2) + "\n"
        if path is not None:
            atomic_write_text(path, text)
        return text

    @classmethod
    def read_json(cls, path: str | Path) -> DaReport:
        return cls.from_dict(json.loads(Path(path).read_text()))

    def to_markdown(self, path: str | Path | None = None) -> str:
        """The report as Markdown tables; written atomically to ``path`` when given."""

        def pct(x: float | None) -> str:
            return "—" if x is None else f"{100 * x:.1f}"

        s = self.sizes
        lines = [
            "# DA classifier",
            "",
            f"Test accuracy **{pct(self.test_accuracy)}%** on {s['sentences_test']} held-out "
            f"sentences ({s['trials_test']} trials); majority baseline "
            f"({self.majority_label}) {pct(self.majority_accuracy)}%.",
            "",
            f"Trained on {s['sentences_train']} sentences + {s['sentences_augmented']} augmented "
            f"({s['trials_train']} trials), best epoch {self.best_epoch} of {self.epochs_run} by "
            f"validation accuracy {pct(self.val_accuracy)}% ({s['sentences_val']} sentences, "
            f"{s['trials_val']} trials); {s['parameters']} parameters, vocabulary "
            f"{s['vocab_size']}; {self.train_seconds:.1f} s.",
            "",
        ]
        c = self.calibration
        if c is not None:
            lines += [
                f"Temperature scaling: T = {c.temperature:.3f} (fitted on the validation split). "
                f"NLL {c.val_nll_before:.3f} -> {c.val_nll_after:.3f} (validation), "
                f"{c.test_nll_before:.3f} -> {c.test_nll_after:.3f} (test); ECE "
                f"{pct(c.val_ece_before)}% -> {pct(c.val_ece_after)}% (validation), "
                f"{pct(c.test_ece_before)}% -> {pct(c.test_ece_after)}% (test).",
                "",
            ]
        lines += [
            "| DA | precision | recall | F1 | support |",
            "|---|---:|---:|---:|---:|",
        ]
        for da, sc in self.per_da.items():
            lines.append(
                f"| {da} | {pct(sc.precision)} | {pct(sc.recall)} | {pct(sc.f1)} | {sc.support} |"
            )
        lines += [
            "",
            "Confusion (rows gold, columns predicted):",
            "",
            "| gold \\ predicted | " + " | ".join(self.confusion_labels) + " |",
            "|---|" + "---:|" * len(self.confusion_labels),
        ]
        for da, row in zip(self.confusion_labels, self.confusion, strict=True):
            lines.append(f"| {da} | " + " | ".join(map(str, row)) + " |")
        text = "\n".join(lines) + "\n"
        if path is not None:
            atomic_write_text(path, text)
        return text


def score_predictions(
    labels: Sequence[str], gold: Sequence[str], pred: Sequence[str]
) -> tuple[float, dict[str, DaScore], list[list[int]], list[str]]:
    """Accuracy, per-DA scores, confusion matrix and its labels (tags in ``labels`` order that
    occur in ``gold`` or ``pred``).

    Raises:
        ValueError: ``gold`` and ``pred`` differ in length or are empty.
    """
    if len(gold) != len(pred) or not gold:
        raise ValueError(f"gold ({len(gold)}) and pred ({len(pred)}): expected the same length > 0")
    present = set(gold) | set(pred)
    used = [d for d in labels if d in present]
    idx = {d: i for i, d in enumerate(used)}
    confusion = [[0] * len(used) for _ in used]
    for g, p in zip(gold, pred, strict=True):
        confusion[idx[g]][idx[p]] += 1
    per_da = {}
    for d, i in idx.items():
        tp = confusion[i][i]
        n_pred = sum(row[i] for row in confusion)
        support = sum(confusion[i])
        precision = tp / n_pred if n_pred else None
        recall = tp / support if support else None
        f1 = (
            2 * precision * recall / (precision + recall)
            if precision is not None and recall is not None and precision + recall > 0
            else (0.0 if precision is not None and recall is not None else None)
        )
        per_da[d] = DaScore(precision, recall, f1, support)
    accuracy = sum(g == p for g, p in zip(gold, pred, strict=True)) / len(gold)
    return accuracy, per_da, confusion, used


# ------------------------------------------------------------------------------------------
# Calibration
# ------------------------------------------------------------------------------------------
#: The temperatures :func:`fit_temperature` tries: log-spaced from 0.05 to 20.
_TEMPERATURES = torch.logspace(math.log10(0.05), math.log10(20.0), 601, dtype=torch.float64)


def fit_temperature(logits: torch.Tensor, targets: torch.Tensor) -> float:
    """The temperature ``T`` of ``softmax(logits / T)`` with the least mean negative
    log-likelihood of ``targets`` (temperature scaling, Guo et al. 2017), searched on a grid of
    601 log-spaced values in [0.05, 20] (a grid: deterministic, and a 1-D convex problem).

    Raises:
        ValueError: no logits, or logits and targets of different lengths.
    """
    if logits.ndim != 2 or len(logits) == 0 or len(logits) != len(targets):
        raise ValueError(
            f"logits {tuple(logits.shape)} and targets {tuple(targets.shape)}: expected "
            "[n, classes] and [n] with n > 0"
        )
    z = logits.double().unsqueeze(0) / _TEMPERATURES.view(-1, 1, 1)
    nll = -z.log_softmax(-1).gather(-1, targets.view(1, -1, 1).expand(len(z), -1, 1)).mean((1, 2))
    return float(_TEMPERATURES[int(nll.argmin())])


def negative_log_likelihood(probs: torch.Tensor, targets: torch.Tensor) -> float:
    """Mean ``-log p(target)`` in nats (probabilities floored at 1e-12)."""
    return float(-probs.double().gather(1, targets.view(-1, 1)).clamp_min(1e-12).log().mean())


def calibration_error(probs: torch.Tensor, targets: torch.Tensor, bins: int = 15) -> float:
    """The expected calibration error: over ``bins`` equal-width bins of the top
    probability, the share-weighted gap between the mean top probability and the accuracy."""
    conf, pred = probs.double().max(1)
    right = (pred == targets).double()
    index = (conf * bins).long().clamp(max=bins - 1)
    ece = 0.0
    for b in range(bins):
        inside = index == b
        if inside.any():
            ece += float(
                inside.double().mean() * (conf[inside].mean() - right[inside].mean()).abs()
            )
    return ece


def _calibrate(
    clf: DaClassifier, task: FindTask, val_s: Sequence[Sentence], test_s: Sequence[Sentence]
) -> Calibration:
    """Fit ``clf.temperature`` on ``val_s`` and measure it there and on ``test_s``."""

    def logits_targets(part: Sequence[Sentence]) -> tuple[torch.Tensor, torch.Tensor]:
        logits = clf.logits([s.text for s in part], [s.previous_hel for s in part])
        return logits, torch.tensor([task.da_index(s.da) for s in part])

    val_z, val_y = logits_targets(val_s)
    test_z, test_y = logits_targets(test_s)
    t = fit_temperature(val_z, val_y)
    clf.temperature = t

    def scores(z: torch.Tensor, y: torch.Tensor, temp: float) -> tuple[float, float]:
        p = torch.softmax(z.double() / temp, -1)
        return negative_log_likelihood(p, y), calibration_error(p, y)

    (vn0, ve0), (vn1, ve1) = scores(val_z, val_y, 1.0), scores(val_z, val_y, t)
    (tn0, te0), (tn1, te1) = scores(test_z, test_y, 1.0), scores(test_z, test_y, t)
    cal = Calibration(t, vn0, vn1, ve0, ve1, tn0, tn1, te0, te1)
    log.info(
        "DA classifier: temperature %.3f; test NLL %.3f -> %.3f, ECE %.3f -> %.3f",
        t, tn0, tn1, te0, te1,
        extra={"metrics": {"da/temperature": t, "da/test_ece": te1, "da/test_nll": tn1}},
    )  # fmt: skip
    return cal


# ------------------------------------------------------------------------------------------
# Training
# ------------------------------------------------------------------------------------------
def _augmented(
    sentences: Sequence[Sentence], task: FindTask, cfg: DaClassifierConfig
) -> list[tuple[str, str, str | None]]:
    """EDA sentences (text, DA, previous HEL action) for each distinct training sentence (its
    text and DA, and its context when the classifier reads one): the words are augmented, the
    context is kept."""
    if cfg.n_aug == 0:
        return []
    source = make_synonym_source(cfg.synonyms, task, cfg.wordnet_root)
    rng = random.Random(cfg.seed)
    with_context = cfg.context is not DaContext.none
    out = []
    distinct = dict.fromkeys(
        (s.text, s.da, s.previous_hel if with_context else None) for s in sentences
    )
    for text, da, previous_hel in distinct:
        for new in augment(
            text,
            rng,
            n_aug=cfg.n_aug,
            alpha_sr=cfg.alpha_sr,
            alpha_ri=cfg.alpha_ri,
            alpha_rs=cfg.alpha_rs,
            p_rd=cfg.p_rd,
            synonyms=source,
        ):
            out.append((new, da, previous_hel))
    return out


def _accuracy(clf: DaClassifier, sentences: Sequence[Sentence]) -> float | None:
    if not sentences:
        return None
    pred = clf.predict_batch([s.text for s in sentences], [s.previous_hel for s in sentences])
    return sum(p == s.da for p, s in zip(pred, sentences, strict=True)) / len(sentences)


@dataclass
class TrainingData:
    """What a classifier is trained on: the split (trial indices), its sentences, the extra
    DA phrases, the augmented sentences, and the training inputs (texts, contexts, targets:
    the corpus' training sentences, then the phrases, then the augmented ones)."""

    split: tuple[list[int], list[int], list[int]]
    train: list[Sentence]
    val: list[Sentence]
    test: list[Sentence]
    phrases: list[Sentence]
    extra: list[tuple[str, str, str | None]]
    #: The speech forms (text, DA, previous HEL action) of the training and augmented
    #: sentences that differ from their written form (``speech_form``; else none).
    speech: list[tuple[str, str, str | None]]
    texts: list[str]
    contexts: list[str]
    targets: torch.Tensor


def training_data(task: FindTask, trials: Sequence[Trial], cfg: DaClassifierConfig) -> TrainingData:
    """Split ``trials``, add the DA phrases (:attr:`DaClassifierConfig.phrases`), augment.

    Raises:
        ValueError: too few trials to split, a split without sentences, or a bad phrase file.
    """
    train_i, val_i, test_i = split_trials(trials, cfg.val_fraction, cfg.test_fraction, cfg.seed)
    train_s = sentences_from_trials(task, trials, cfg, train_i)
    val_s = sentences_from_trials(task, trials, cfg, val_i)
    test_s = sentences_from_trials(task, trials, cfg, test_i)
    speakers = "/".join(s.value for s in cfg.speakers)
    for name, part in (("train", train_s), ("test", test_s)):
        if not part:
            raise ValueError(
                f"no {speakers} sentences in the {name} split of {len(trials)} trials: "
                "need more trials"
            )
    phrases = phrase_sentences(task, cfg)
    learned = [*train_s, *phrases]
    extra = _augmented(learned, task, cfg)
    written = [(s.text, s.da, s.previous_hel) for s in learned] + extra
    speech = _speech_forms(written) if cfg.speech_form else []
    texts = [s.text for s in learned] + [t for t, _, _ in extra] + [t for t, _, _ in speech]
    contexts = [s.previous_hel for s in learned] + [p or "none" for _, _, p in extra + speech]
    if cfg.context is DaContext.previous_hel and cfg.context_dropout > 0:
        # its own stream: the split, augmentation and weights stay those of context = none
        drop = random.Random(f"context-dropout-{cfg.seed}")
        contexts = ["none" if drop.random() < cfg.context_dropout else c for c in contexts]
    targets = torch.tensor(
        [task.da_index(s.da) for s in learned] + [task.da_index(d) for _, d, _ in extra + speech]
    )
    return TrainingData(
        (train_i, val_i, test_i), train_s, val_s, test_s, phrases, extra, speech, texts,
        contexts, targets,
    )  # fmt: skip


def _speech_forms(
    written: Sequence[tuple[str, str, str | None]],
) -> list[tuple[str, str, str | None]]:
    """The speech form (:func:`~findrl.perception.language_model.speech_form`) of each
    (text, DA, previous HEL action), in order, where it differs from the text and is not
    empty (a sentence of punctuation alone has none)."""
    out = []
    for text, da, previous_hel in written:
        said = speech_form(text)
        if said and said != text:
            out.append((said, da, previous_hel))
    return out


def phrase_sentences(task: FindTask, cfg: DaClassifierConfig) -> list[Sentence]:
    """The DA phrase file's sentences for ``task`` (none when ``cfg.phrases`` is null), each
    with the HEL action it follows (trial -1: not from the corpus)."""
    if cfg.phrases is None:
        return []
    from findrl.perception.da_phrases import expand_phrases, load_phrases

    groups = load_phrases(cfg.phrases, task)
    return [
        Sentence(text, da, -1, i, after)
        for i, (text, da, after) in enumerate(
            expand_phrases(groups, task, cfg.phrase_fills, cfg.seed)
        )
    ]


def train_da_classifier(
    task: FindTask, trials: Sequence[Trial], cfg: DaClassifierConfig | None = None
) -> tuple[DaClassifier, DaReport]:
    """Split, augment, train and evaluate a DA classifier; returns it (at its best epoch) and
    its report on the held-out test trials.

    Raises:
        ValueError: too few trials to split, or a split without sentences.
    """
    cfg = cfg or DaClassifierConfig()
    start = time.perf_counter()
    data = training_data(task, trials, cfg)
    train_i, val_i, test_i = data.split
    train_s, val_s, test_s = data.train, data.val, data.test
    texts, contexts, targets, extra = data.texts, data.contexts, data.targets, data.extra
    speakers = "/".join(s.value for s in cfg.speakers)
    log.info(
        "DA classifier: %d train sentences + %d phrases + %d augmented + %d speech forms, "
        "%d val, %d test (%s; %d/%d/%d trials)",
        len(train_s), len(data.phrases), len(extra), len(data.speech), len(val_s), len(test_s),
        speakers, len(train_i), len(val_i), len(test_i),
    )  # fmt: skip

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.seed)
        clf = DaClassifier.create(
            cfg, task.dialogue_acts, texts, task_name=task.name,
            context_actions=task.hel_action_names,
        )  # fmt: skip
        inputs = [clf.model_input(t, p) for t, p in zip(texts, contexts, strict=True)]
        if cfg.ngram_weight > 0:
            # first, so that the best epoch is chosen by the ensemble's validation accuracy
            clf.ngram = fit_ngram(inputs, targets, len(task.dialogue_acts), cfg)
        history, best_epoch, best_val = _fit(clf, inputs, targets, val_s, cfg)

    calibration = None
    if cfg.calibrate and val_s:
        calibration = _calibrate(clf, task, val_s, test_s)
    elif cfg.calibrate:
        log.warning("DA classifier: no validation sentences to calibrate on: temperature 1")
    test_pred = clf.predict_batch([s.text for s in test_s], [s.previous_hel for s in test_s])
    gold = [s.da for s in test_s]
    accuracy, per_da, confusion, used = score_predictions(task.dialogue_acts, gold, test_pred)
    majority = Counter(s.da for s in train_s).most_common(1)[0][0]
    report = DaReport(
        test_accuracy=accuracy,
        majority_label=majority,
        majority_accuracy=sum(g == majority for g in gold) / len(gold),
        val_accuracy=best_val,
        best_epoch=best_epoch,
        epochs_run=len(history),
        per_da=per_da,
        confusion=confusion,
        confusion_labels=used,
        sizes={
            "trials_train": len(train_i),
            "trials_val": len(val_i),
            "trials_test": len(test_i),
            "sentences_train": len(train_s),
            "sentences_augmented": len(extra),
            "sentences_speech_form": len(data.speech),
            "sentences_val": len(val_s),
            "sentences_test": len(test_s),
            "vocab_size": len(clf.tokenizer),
            "parameters": sum(p.numel() for p in clf.model.parameters()),
        },
        train_seconds=time.perf_counter() - start,
        history=history,
        config=cfg.to_dict(),
        calibration=calibration,
    )
    log.info(
        "DA classifier: test accuracy %.3f (majority %s %.3f), best epoch %d, %.1f s",
        report.test_accuracy, majority, report.majority_accuracy, best_epoch, report.train_seconds,
        extra={"metrics": {"da/test_accuracy": accuracy}, "step": len(history)},
    )  # fmt: skip
    return clf, report


def fit_ngram(
    inputs: Sequence[str], targets: torch.Tensor, num_classes: int, cfg: DaClassifierConfig
) -> NgramDaModel:
    """The n-gram half of the ensemble on the classifier's training inputs (deterministic),
    with the loss weighted by DA as ALBERT's (``class_balance``)."""
    t0 = time.perf_counter()
    weight = None
    if cfg.class_balance > 0:
        counts = torch.bincount(targets, minlength=num_classes).double()
        weight = (counts.clamp_min(1) ** -cfg.class_balance)[targets]
    model = NgramDaModel.fit(
        inputs,
        targets.tolist(),
        num_classes,
        l2=cfg.ngram_l2,
        steps=cfg.ngram_steps,
        sample_weight=weight,
    )
    log.info(
        "DA classifier: n-gram model, %d features, %.1f s",
        len(model.vocabulary), time.perf_counter() - t0,
    )  # fmt: skip
    return model


def _fit(
    clf: DaClassifier,
    texts: list[str],  # the model's inputs (context tokens included)
    targets: torch.Tensor,
    val_s: Sequence[Sentence],
    cfg: DaClassifierConfig,
) -> tuple[list[dict[str, float | None]], int, float | None]:
    """The training loop; leaves ``clf`` at its best epoch. Returns the history, the best
    epoch and its validation accuracy."""
    model = clf.model
    enc = clf.tokenizer(
        texts, padding=True, truncation=True, max_length=cfg.max_length, return_tensors="pt"
    )
    ids, mask = enc["input_ids"], enc["attention_mask"]
    n = len(texts)
    steps_per_epoch = math.ceil(n / cfg.batch_size)
    total = steps_per_epoch * cfg.epochs
    warmup = max(1, round(cfg.warmup_fraction * total)) if cfg.warmup_fraction > 0 else 0
    params = list(model.named_parameters())
    # As BERT and ALBERT are trained: no weight decay of biases and LayerNorm weights.
    decay = [p for name, p in params if p.ndim >= 2 and "norm" not in name.lower()]
    no_decay = [p for name, p in params if not (p.ndim >= 2 and "norm" not in name.lower())]
    opt = torch.optim.AdamW(
        [{"params": decay}, {"params": no_decay, "weight_decay": 0.0}],
        lr=cfg.lr,
        weight_decay=cfg.weight_decay,
    )

    def lr_factor(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        return max(0.0, (total - step) / max(1, total - warmup))

    sched = torch.optim.lr_scheduler.LambdaLR(opt, lr_factor)
    weight = None
    if cfg.class_balance > 0:
        # rare DAs weigh more: count ** -class_balance, scaled to a mean of 1 per sentence
        counts = torch.bincount(targets, minlength=len(clf.labels)).double()
        w = torch.where(counts > 0, counts.clamp_min(1) ** -cfg.class_balance, 0.0)
        weight = (w * n / (w * counts).sum()).float()
    shuffle = torch.Generator().manual_seed(cfg.seed)
    history: list[dict[str, float | None]] = []
    best_state: dict[str, torch.Tensor] | None = None
    best_val: float | None = None
    best_epoch, stale = 0, 0
    for epoch in progress_iter(range(1, cfg.epochs + 1), "DA classifier", "epoch"):
        model.train()
        t0 = time.perf_counter()
        loss_sum = 0.0
        for b in torch.randperm(n, generator=shuffle).split(cfg.batch_size):
            width = int(mask[b].sum(1).max())  # the batch's longest sentence
            logits = model(input_ids=ids[b, :width], attention_mask=mask[b, :width]).logits
            loss = F.cross_entropy(logits, targets[b], weight=weight)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.grad_clip is not None:
                torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
            opt.step()
            sched.step()
            loss_sum += loss.detach().item() * len(b)
        seconds = time.perf_counter() - t0
        model.eval()
        val = _accuracy(clf, val_s)
        rec = {
            "epoch": epoch,
            "train_loss": loss_sum / n,
            "val_accuracy": val,
            "sentences_per_s": n / seconds,
        }
        history.append(rec)
        metrics = {f"da/{k}": v for k, v in rec.items() if k != "epoch" and v is not None}
        log.info(
            "DA classifier: epoch %d/%d loss %.4f val accuracy %s, %.0f sentences/s",
            epoch, cfg.epochs, rec["train_loss"], "-" if val is None else f"{val:.3f}",
            rec["sentences_per_s"],
            extra={"metrics": metrics, "step": epoch},
        )  # fmt: skip
        if val is None:
            best_epoch = epoch  # no validation split: the last epoch is kept
            continue
        if best_val is None or val > best_val:
            best_val, best_epoch, stale = val, epoch, 0
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            stale += 1
            if cfg.patience is not None and stale >= cfg.patience:
                log.info("DA classifier: early stop after epoch %d (best %d)", epoch, best_epoch)
                break
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    return history, best_epoch, best_val
