"""Supervised training of the user simulator (paper §3.4) and its Table 1.

Trials are split *by trial* into train / validation / test (seeded). An augmented trial replays
its source trial up to the injected misunderstanding, so it stays in its source's split: a
held-out trial is never seen through a shared prefix. The loss is the cross-entropy summed over
the five heads; Adam; at most ``max_epochs`` epochs with early stopping on the validation loss,
and the best epoch's weights are kept. :meth:`SimulatorTrainer.fit` returns the test metrics of
the paper's Table 1 (overall = all five heads right; state = all three beliefs right).

With ``counterfactual`` (the default) the training split also gets the counterfactual examples
of :mod:`findrl.modules.counterfactual` (HEL moves the corpus never shows in a context, with a
person's answer), weighing ``counterfactual_weight`` times the real training examples together;
validation, early stopping and Table 1 use real moves only.

Metrics are logged through :mod:`logging` with namespaced keys (``simulator/train_loss``,
``simulator/val_loss``, ``simulator/test_overall_accuracy`` ...); each record also carries them
as ``record.metrics`` (a dict) and ``record.step`` so a metrics handler can pick them up.

Example::

    >>> from findrl.corpus.generator import SyntheticCorpusConfig, generate_corpus
    >>> from findrl.task import load_task
    >>> task = load_task("find_study")
    >>> trials = generate_corpus(task, SyntheticCorpusConfig(n_trials=30))
    >>> trainer = SimulatorTrainer(task, trials, cfg=SimulatorTrainerConfig(max_epochs=2))
    >>> metrics = trainer.fit()
    >>> 0.0 <= metrics["overall_accuracy"] <= 1.0
    True
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from tensordict import TensorDict

from findrl.corpus.schema import Trial
from findrl.modules.counterfactual import counterfactual_examples
from findrl.modules.features import (
    BELIEF_HEADS,
    HEAD_NAMES,
    SimulatorFeatures,
    examples_from_trials,
)
from findrl.modules.user_simulator import UserSimulator, UserSimulatorConfig
from findrl.task import FindTask
from findrl.utils.atomic import atomic_write_text
from findrl.utils.progress import progress_iter

log = logging.getLogger(__name__)

#: Metric names of Table 1 (plus the per-slot state accuracies), in table order.
TABLE1_KEYS: tuple[tuple[str, str], ...] = (
    ("overall_accuracy", "Overall"),
    ("action_accuracy", "Action"),
    ("da_accuracy", "DA"),
    ("state_accuracy", "State"),
    ("state_ot_accuracy", "State O_T"),
    ("state_l_accuracy", "State L"),
    ("state_o_accuracy", "State O"),
)


@dataclass
class SimulatorTrainerConfig:
    """Training settings (the ``simulator.trainer`` config node)."""

    #: Adam's learning rate (cross-entropy summed over the heads, paper §3.4).
    lr: float = 1e-3
    batch_size: int = 64
    #: At most this many epochs, with early stopping on the validation split after
    #: ``patience`` epochs without improvement.
    max_epochs: int = 100
    patience: int = 10
    #: Fractions of *source* trials (augmented variants stay with their source).
    val_fraction: float = 0.1
    test_fraction: float = 0.1
    #: The split's and the training's seed (conf/simulator/default.yaml sets it to ``${seed}``).
    seed: int = 0
    #: Add the counterfactual examples of findrl.modules.counterfactual to the training split:
    #: HEL moves the corpus never shows in a context (a yes/no to a request, a response to
    #: silence) with a person's answer (nothing new).
    counterfactual: bool = True
    #: Their total loss weight, relative to the real training examples' (each of which weighs 1).
    counterfactual_weight: float = 2.0

    def __post_init__(self) -> None:
        if not 0.0 < self.counterfactual_weight <= 10.0:
            raise ValueError(
                f"simulator.trainer.counterfactual_weight = {self.counterfactual_weight!r}: "
                "expected (0, 10] (the counterfactual examples' total weight relative to the "
                "real ones; counterfactual=false turns them off)"
            )
        if self.lr <= 0:
            raise ValueError(f"simulator.trainer.lr = {self.lr!r}: expected > 0")
        for name in ("batch_size", "max_epochs", "patience"):
            if getattr(self, name) < 1:
                raise ValueError(
                    f"simulator.trainer.{name} = {getattr(self, name)!r}: expected >= 1"
                )
        for name in ("val_fraction", "test_fraction"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(
                    f"simulator.trainer.{name} = {getattr(self, name)!r}: expected [0, 1)"
                )
        if self.val_fraction + self.test_fraction >= 1.0:
            raise ValueError(
                "simulator.trainer: val_fraction + test_fraction must leave training data"
            )


def configs_from_dict(
    raw: Mapping[str, Any],
) -> tuple[UserSimulatorConfig, SimulatorTrainerConfig]:
    """``{model: {...}, trainer: {...}}`` (``conf/simulator/*.yaml``) -> the two dataclasses.

    Raises:
        ValueError: on an unknown key, naming it and the allowed ones.
    """
    out = []
    unknown = sorted(set(raw) - {"model", "trainer"})
    if unknown:
        raise ValueError(f"simulator.{unknown[0]}: unknown key; allowed: model, trainer")
    for node, cls in (("model", UserSimulatorConfig), ("trainer", SimulatorTrainerConfig)):
        sub = dict(raw.get(node) or {})
        allowed = [f.name for f in fields(cls)]
        bad = sorted(set(sub) - set(allowed))
        if bad:
            raise ValueError(
                f"simulator.{node}.{bad[0]}: unknown key; allowed: {', '.join(allowed)}"
            )
        out.append(cls(**sub))
    return out[0], out[1]  # type: ignore[return-value]


def trial_group(trial: Trial) -> str:
    """The source trial of ``trial``: augmented variants share it (``<id>-aug-<kind>-<move>``)."""
    return trial.id.split("-aug-", 1)[0]


def split_trials(
    trials: Sequence[Trial], val_fraction: float, test_fraction: float, seed: int
) -> tuple[list[int], list[int], list[int]]:
    """Indices of the train, validation and test trials, split by source trial (seeded).

    A nonzero fraction gets at least one source trial; training keeps at least one.
    """
    groups: dict[str, list[int]] = {}
    for i, t in enumerate(trials):
        groups.setdefault(trial_group(t), []).append(i)
    keys = list(groups)
    n = len(keys)
    n_test = max(1, round(test_fraction * n)) if test_fraction > 0 else 0
    n_val = max(1, round(val_fraction * n)) if val_fraction > 0 else 0
    if n - n_test - n_val < 1:
        raise ValueError(
            f"{n} source trials cannot be split into train/val/test with fractions "
            f"{val_fraction}/{test_fraction}: need more trials"
        )
    order = torch.randperm(n, generator=torch.Generator().manual_seed(seed)).tolist()
    picked = [keys[j] for j in order]
    test_k, val_k, train_k = (
        picked[:n_test],
        picked[n_test : n_test + n_val],
        picked[n_test + n_val :],
    )

    def flat(ks: list[str]) -> list[int]:
        return sorted(i for k in ks for i in groups[k])

    return flat(train_k), flat(val_k), flat(test_k)


def accuracy_metrics(pred: Mapping[str, torch.Tensor], examples: TensorDict) -> dict[str, float]:
    """Table 1 accuracies of predicted indices per head against an example set's targets."""
    right = {h: pred[h] == examples[h] for h in HEAD_NAMES}
    state = right["belief_ot"] & right["belief_l"] & right["belief_o"]
    overall = state & right["da"] & right["action"]

    def mean(x: torch.Tensor) -> float:
        return float(x.float().mean()) if x.numel() else math.nan

    return {
        "overall_accuracy": mean(overall),
        "action_accuracy": mean(right["action"]),
        "da_accuracy": mean(right["da"]),
        "state_accuracy": mean(state),
        "state_ot_accuracy": mean(right["belief_ot"]),
        "state_l_accuracy": mean(right["belief_l"]),
        "state_o_accuracy": mean(right["belief_o"]),
        "n_examples": float(examples.batch_size[0]),
    }


def majority_baseline(train: TensorDict, test: TensorDict) -> dict[str, float]:
    """Table 1 of a predictor that always answers the training split's commonest values.

    Each head predicts its own majority class; ``state_accuracy`` and ``overall_accuracy`` use
    the commonest joint belief triple and the commonest joint 5-tuple (the strongest constant
    predictor of each).
    """
    n = test.batch_size[0]

    def mode(x: torch.Tensor) -> torch.Tensor:
        return torch.mode(x, dim=0).values if x.numel() else torch.zeros(x.shape[1:], dtype=x.dtype)

    tgt_tr = torch.stack([train[h] for h in HEAD_NAMES], -1)
    tgt_te = torch.stack([test[h] for h in HEAD_NAMES], -1)
    per_head = {h: mode(train[h]).expand(n) for h in HEAD_NAMES}
    out = accuracy_metrics(per_head, test)

    def joint_acc(cols: slice) -> float:
        rows, counts = torch.unique(tgt_tr[:, cols], dim=0, return_counts=True)
        best = rows[counts.argmax()]
        return float((tgt_te[:, cols] == best).all(-1).float().mean()) if n else math.nan

    out["state_accuracy"] = joint_acc(slice(0, len(BELIEF_HEADS)))
    out["overall_accuracy"] = joint_acc(slice(0, len(HEAD_NAMES)))
    return out


def _targets(examples: TensorDict) -> torch.Tensor:
    return torch.stack([examples[h] for h in HEAD_NAMES], -1)


def _loss(
    model: UserSimulator,
    features: torch.Tensor,
    targets: torch.Tensor,
    weights: torch.Tensor | None = None,
) -> torch.Tensor:
    """Cross-entropy summed over the heads (each the mean over the batch, weighted by
    ``weights`` where given)."""
    logits = model(features)
    if weights is None:
        losses = [F.cross_entropy(logits[h], targets[:, j]) for j, h in enumerate(HEAD_NAMES)]
        return torch.stack(losses).sum()
    per_example = sum(
        F.cross_entropy(logits[h], targets[:, j], reduction="none")
        for j, h in enumerate(HEAD_NAMES)
    )
    return (per_example * weights).sum() / weights.sum()


class SimulatorTrainer:
    """Trains a :class:`UserSimulator` on a corpus: split, fit, evaluate, save.

    Deterministic for ``cfg.seed``: the weights are initialised and dropout drawn from a forked
    torch RNG seeded from it (the caller's global RNG is left as it was), and shuffling uses
    its own :class:`torch.Generator`.
    """

    def __init__(
        self,
        task: FindTask,
        trials: Sequence[Trial],
        model_cfg: UserSimulatorConfig | None = None,
        cfg: SimulatorTrainerConfig | None = None,
        *,
        metrics_callback: Callable[[dict[str, float], int], None] | None = None,
    ) -> None:
        self.task = task
        self.model_cfg = model_cfg or UserSimulatorConfig()
        self.cfg = cfg or SimulatorTrainerConfig()
        self.metrics_callback = metrics_callback
        self.features = SimulatorFeatures(task)
        self.trials = list(trials)
        self.train_trials, self.val_trials, self.test_trials = split_trials(
            self.trials, self.cfg.val_fraction, self.cfg.test_fraction, self.cfg.seed
        )
        examples = examples_from_trials(self.trials, task)
        self.train_examples = self._subset(examples, self.train_trials)
        self.val_examples = self._subset(examples, self.val_trials)
        self.test_examples = self._subset(examples, self.test_trials)
        #: The training split's counterfactual examples (empty with ``counterfactual`` off).
        self.counterfactual_examples = (
            counterfactual_examples([self.trials[i] for i in self.train_trials], task)
            if self.cfg.counterfactual
            else examples[:0]
        )
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.cfg.seed)
            self.model = UserSimulator(self.features, self.model_cfg)
        self.history: list[dict[str, float]] = []
        self.best_epoch: int | None = None
        self.test_metrics: dict[str, float] | None = None

    @staticmethod
    def _subset(examples: TensorDict, trial_ix: list[int]) -> TensorDict:
        mask = torch.isin(examples["trial"], torch.tensor(trial_ix, dtype=torch.long))
        return examples[mask]

    def _emit(self, metrics: dict[str, float], step: int, msg: str, *args: Any) -> None:
        log.info(msg, *args, extra={"metrics": metrics, "step": step})
        if self.metrics_callback is not None:
            self.metrics_callback(metrics, step)

    @torch.no_grad()
    def evaluate(self, examples: TensorDict) -> dict[str, float]:
        """Loss and Table 1 accuracies of the current model on ``examples`` (argmax)."""
        if examples.batch_size[0] == 0:
            empty = accuracy_metrics({h: examples[h] for h in HEAD_NAMES}, examples)
            return empty | {"loss": math.nan}
        was = self.model.training
        self.model.eval()
        try:
            loss = float(_loss(self.model, examples["features"], _targets(examples)))
            pred = self.model.predict(examples["features"], sample=False)
        finally:
            self.model.train(was)
        return accuracy_metrics(pred, examples) | {"loss": loss}

    def baseline(self) -> dict[str, float]:
        """Table 1 of the majority-class predictor (train split's commonest values) on test."""
        return majority_baseline(self.train_examples, self.test_examples)

    def fit(self) -> dict[str, float]:
        """Train with early stopping; load the best epoch's weights; return the test metrics.

        Without validation examples (``val_fraction`` 0) it runs ``max_epochs`` and keeps the
        epoch of the lowest training loss.
        """
        cfg, model = self.cfg, self.model
        # plain tensors: indexing a TensorDict per batch costs more than the step itself
        x_train, y_train = self.train_examples["features"], _targets(self.train_examples)
        n_real = x_train.shape[0]
        if n_real == 0:
            raise ValueError("no training examples: the training split holds no HEL→ELD pair")
        w_train = None
        n_cf = self.counterfactual_examples.batch_size[0]
        if n_cf:
            cf = self.counterfactual_examples
            x_train = torch.cat([x_train, cf["features"]])
            y_train = torch.cat([y_train, _targets(cf)])
            w_cf = cfg.counterfactual_weight * n_real / n_cf
            w_train = torch.cat([torch.ones(n_real), torch.full((n_cf,), w_cf)])
        n = x_train.shape[0]
        has_val = self.val_examples.batch_size[0] > 0
        opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
        shuffle = torch.Generator().manual_seed(cfg.seed)
        best_loss, best_state, stale = math.inf, None, 0
        log.info(
            "simulator: %d/%d/%d train/val/test examples from %d/%d/%d trials, %d features, "
            "%d counterfactual examples",
            n_real, self.val_examples.batch_size[0], self.test_examples.batch_size[0],
            len(self.train_trials), len(self.val_trials), len(self.test_trials),
            self.features.dim, n_cf,
        )  # fmt: skip
        t_start = time.perf_counter()
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(cfg.seed + 1)  # dropout masks
            for epoch in progress_iter(range(1, cfg.max_epochs + 1), "simulator", "epoch"):
                t0 = time.perf_counter()
                model.train()
                perm = torch.randperm(n, generator=shuffle)
                total = 0.0
                for start in range(0, n, cfg.batch_size):
                    idx = perm[start : start + cfg.batch_size]
                    w = w_train[idx] if w_train is not None else None
                    loss = _loss(model, x_train[idx], y_train[idx], w)
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    opt.step()
                    total += float(loss.detach()) * idx.shape[0]
                train_loss = total / n
                val = self.evaluate(self.val_examples) if has_val else {"loss": math.nan}
                score = val["loss"] if has_val else train_loss
                rate = n / max(time.perf_counter() - t0, 1e-9)
                # the first epoch always counts, so a NaN loss still leaves weights to keep
                improved = best_state is None or score < best_loss
                if improved:
                    best_loss, stale, self.best_epoch = score, 0, epoch
                    best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
                else:
                    stale += 1
                row = {
                    "simulator/epoch": float(epoch),
                    "simulator/train_loss": train_loss,
                    "simulator/val_loss": val["loss"],
                    "simulator/val_overall_accuracy": val.get("overall_accuracy", math.nan),
                    "simulator/examples_per_s": rate,
                }
                self.history.append(row)
                self._emit(
                    row, epoch,
                    "simulator epoch %d/%d simulator/train_loss=%.4f simulator/val_loss=%.4f "
                    "simulator/val_overall_accuracy=%.3f %s(%.0f examples/s, %.1f s)",
                    epoch, cfg.max_epochs, train_loss, val["loss"],
                    row["simulator/val_overall_accuracy"], "* " if improved else "", rate,
                    time.perf_counter() - t_start,
                )  # fmt: skip
                if has_val and stale >= cfg.patience:
                    log.info(
                        "simulator: early stop after epoch %d (best %d)", epoch, self.best_epoch
                    )
                    break
        assert best_state is not None
        model.load_state_dict(best_state)
        model.eval()
        test = self.evaluate(self.test_examples)
        self.test_metrics = test
        self._emit(
            {f"simulator/test_{k}": v for k, v in test.items()}, self.best_epoch or 0,
            "simulator test (best epoch %d): overall %.4f action %.4f DA %.4f state %.4f "
            "(O_T %.4f L %.4f O %.4f) on %d examples",
            self.best_epoch, test["overall_accuracy"], test["action_accuracy"],
            test["da_accuracy"], test["state_accuracy"], test["state_ot_accuracy"],
            test["state_l_accuracy"], test["state_o_accuracy"], int(test["n_examples"]),
        )  # fmt: skip
        return test

    def save_checkpoint(self, path: str | Path) -> Path:
        """Write the model's checkpoint atomically (see :meth:`UserSimulator.checkpoint`)."""
        return self.model.save_checkpoint(path, self.task)


def write_table1(
    metrics: Mapping[str, float],
    path: str | Path,
    *,
    baseline: Mapping[str, float] | None = None,
    title: str = "User simulator classification accuracy (paper Table 1)",
) -> Path:
    """Write Table 1 (accuracies in %) as markdown, atomically; a baseline row if given."""
    head = "| | " + " | ".join(label for _, label in TABLE1_KEYS) + " |"
    rule = "|---|" + "---:|" * len(TABLE1_KEYS)

    def row(name: str, m: Mapping[str, float]) -> str:
        return f"| {name} | " + " | ".join(f"{100 * m[k]:.2f}%" for k, _ in TABLE1_KEYS) + " |"

    lines = [f"## {title}", "", head, rule, row("user simulator", metrics)]
    if baseline is not None:
        lines.append(row("majority baseline", baseline))
    if "n_examples" in metrics:
        lines += ["", f"Test examples: {int(metrics['n_examples'])}."]
    return atomic_write_text(path, "\n".join(lines) + "\n")
