"""A sparse n-gram logistic model of dialogue acts: the robust half of the DA ensemble.

The from-scratch ALBERT of :mod:`findrl.perception.da_classifier` learns the corpus grammar's
sentences very well and hand-written ones less so: it has seen a few hundred distinct
sentences. This model reads surface cues a person's wording keeps whatever its frame: the
words, word pairs, the first and last word, the question mark, the length, and the character
3- to 5-grams of every word (so "cabnet" and "okey" still share most of their features with
"cabinet" and "okay"). With ``context`` it also reads HEL's previous action alone and joined
with the first word, the last word and every word ("yes" after ``verify_o`` is reply_y,
"the drawer" after ``request_l`` is reply_w), i.e. a learned prior p(DA | HEL's action)
mixed with the sentence.

It is multinomial logistic regression on binary features scaled to unit length, trained
full-batch with Adam and an L2 penalty (deterministic: no sampling at all). The classifier
averages its log-probabilities with ALBERT's (:attr:`DaClassifierConfig.ngram_weight`).

Example::

    >>> m = NgramDaModel.fit(["yes", "no", "yes please", "no thanks"], [0, 1, 0, 1], 2)
    >>> m.logits(["yes!"]).argmax(-1).tolist()
    [0]
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

__all__ = ["NgramDaModel", "features", "normalise_tokens"]

_TOKEN = re.compile(r"[a-z0-9]+(?:['\-][a-z0-9]+)*|\?")
_CONTEXT_TOKEN = re.compile(r"^\[after_([a-z_0-9]+)\]\s*")


def normalise_tokens(text: str) -> list[str]:
    """Lower-case word tokens and ``?`` (other punctuation is dropped)."""
    text = text.lower().replace("\u2019", "'").replace("`", "'")
    return _TOKEN.findall(text)


def _length_bucket(n: int) -> str:
    for limit, name in ((1, "1"), (2, "2"), (3, "3"), (5, "4-5"), (8, "6-8")):
        if n <= limit:
            return name
    return "9+"


def features(text: str, context: str | None = None) -> list[str]:
    """The binary features of ``text`` (said after HEL's action ``context``, if given)."""
    toks = normalise_tokens(text)
    words = [t for t in toks if t != "?"]
    out = {f"len:{_length_bucket(len(words))}"}
    if "?" in toks:
        out.add("has:?")
    seq = ["<s>", *toks, "</s>"]
    for a, b in itertools.pairwise(seq):
        out.add(f"b:{a}_{b}")
    for w in toks:
        out.add(f"w:{w}")
    if words:
        out.add(f"first:{words[0]}")
        out.add(f"last:{words[-1]}")
    for w in words:
        padded = f"^{w}$"
        for n in (3, 4, 5):
            for i in range(len(padded) - n + 1):
                out.add(f"c{n}:{padded[i : i + n]}")
    if context is not None:
        c = f"ctx:{context}"
        joined = [c, f"{c}|len:{_length_bucket(len(words))}"]
        if words:
            joined += [f"{c}|first:{words[0]}", f"{c}|last:{words[-1]}"]
        if "?" in toks:
            joined.append(f"{c}|has:?")
        joined += [f"{c}|w:{w}" for w in toks]
        out.update(joined)
    return sorted(out)


def split_context(model_input: str) -> tuple[str, str | None]:
    """``("yes", "verify_o")`` for the classifier's input ``"[after_verify_o] yes"``."""
    m = _CONTEXT_TOKEN.match(model_input)
    if m is None:
        return model_input, None
    return model_input[m.end() :], m.group(1)


@dataclass
class NgramDaModel:
    """Feature names, weights ``[features, classes]`` and biases ``[classes]``."""

    vocabulary: list[str]
    weight: torch.Tensor
    bias: torch.Tensor

    def __post_init__(self) -> None:
        if self.weight.ndim != 2 or self.weight.shape[0] != len(self.vocabulary):
            raise ValueError(
                f"n-gram weight {tuple(self.weight.shape)}: expected [{len(self.vocabulary)}, "
                "classes]"
            )
        if self.bias.shape != (self.weight.shape[1],):
            raise ValueError(
                f"n-gram bias {tuple(self.bias.shape)}: expected [{self.weight.shape[1]}]"
            )
        if not (torch.isfinite(self.weight).all() and torch.isfinite(self.bias).all()):
            raise ValueError("n-gram weights: not all finite")
        self._index = {f: i for i, f in enumerate(self.vocabulary)}

    @property
    def num_classes(self) -> int:
        return int(self.weight.shape[1])

    def _matrix(self, inputs: Sequence[str]) -> torch.Tensor:
        rows, cols = [], []
        for r, text in enumerate(inputs):
            sentence, context = split_context(text)
            for f in features(sentence, context):
                j = self._index.get(f)
                if j is not None:
                    rows.append(r)
                    cols.append(j)
        return _sparse(rows, cols, len(inputs), len(self.vocabulary))

    def logits(self, inputs: Sequence[str]) -> torch.Tensor:
        """Class scores ``[len(inputs), classes]`` of the classifier's inputs (a context token
        first where the classifier reads one)."""
        x = self._matrix(inputs)
        return torch.sparse.mm(x, self.weight) + self.bias

    @classmethod
    def fit(
        cls,
        inputs: Sequence[str],
        targets: Sequence[int],
        num_classes: int,
        *,
        l2: float = 1e-4,
        steps: int = 300,
        lr: float = 0.05,
        sample_weight: torch.Tensor | None = None,
        min_count: int = 1,
    ) -> NgramDaModel:
        """Multinomial logistic regression on ``inputs`` (deterministic, full batch).

        Raises:
            ValueError: no inputs, or inputs and targets of different lengths.
        """
        if not inputs or len(inputs) != len(targets):
            raise ValueError(
                f"n-gram model: {len(inputs)} inputs and {len(targets)} targets: expected the "
                "same number > 0"
            )
        feats = [features(*split_context(t)) for t in inputs]
        counts: dict[str, int] = {}
        for fs in feats:
            for f in fs:
                counts[f] = counts.get(f, 0) + 1
        vocabulary = sorted(f for f, c in counts.items() if c >= min_count)
        index = {f: i for i, f in enumerate(vocabulary)}
        rows, cols = [], []
        for r, fs in enumerate(feats):
            for f in fs:
                j = index.get(f)
                if j is not None:
                    rows.append(r)
                    cols.append(j)
        x = _sparse(rows, cols, len(inputs), len(vocabulary))
        y = torch.as_tensor(list(targets), dtype=torch.long)
        w = torch.zeros(len(vocabulary), num_classes, requires_grad=True)
        b = torch.zeros(num_classes, requires_grad=True)
        opt = torch.optim.Adam([w, b], lr=lr)
        sw = None if sample_weight is None else sample_weight.float()
        for _ in range(steps):
            z = torch.sparse.mm(x, w) + b
            loss = torch.nn.functional.cross_entropy(z, y, reduction="none")
            loss = (loss * sw).sum() / sw.sum() if sw is not None else loss.mean()
            loss = loss + l2 * (w * w).sum()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        return cls(vocabulary, w.detach().clone(), b.detach().clone())

    # -- saving -----------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        torch.save(
            {"vocabulary": list(self.vocabulary), "weight": self.weight, "bias": self.bias},
            path,
        )

    @classmethod
    def load(cls, path: str | Path) -> NgramDaModel:
        """Raises ValueError naming the file for a malformed one."""
        try:
            raw = torch.load(path, weights_only=True)
        except Exception as e:  # a truncated or foreign file: pickle's and torch's errors vary
            raise ValueError(f"{path}: not an n-gram model file ({type(e).__name__}: {e})") from e
        if not isinstance(raw, dict) or set(raw) != {"vocabulary", "weight", "bias"}:
            raise ValueError(f"{path}: expected an n-gram model (vocabulary, weight, bias)")
        vocab = raw["vocabulary"]
        if not (isinstance(vocab, list) and all(isinstance(v, str) for v in vocab)):
            raise ValueError(f"{path}: field 'vocabulary': expected a list of feature names")
        try:
            return cls(vocab, raw["weight"].float(), raw["bias"].float())
        except (AttributeError, ValueError) as e:
            raise ValueError(f"{path}: {e}") from e


def _sparse(rows: list[int], cols: list[int], n: int, f: int) -> torch.Tensor:
    """Binary rows scaled to unit length, as a sparse COO matrix ``[n, f]``."""
    r = torch.as_tensor(rows, dtype=torch.long)
    c = torch.as_tensor(cols, dtype=torch.long)
    per_row = torch.bincount(r, minlength=n).clamp_min(1).float()
    values = per_row[r].rsqrt() if len(r) else torch.zeros(0)
    x = torch.sparse_coo_tensor(torch.stack([r, c]), values, (n, f), check_invariants=True)
    return x.coalesce()
