"""The merge of a partial reset into its input, by copying the reset rows (``env.copy_merge``).

TorchRL merges a partial reset (the auto-reset of ``step_and_maybe_reset`` and of collectors)
in ``EnvBase._reset_proc_data`` -> ``_update_during_reset``: the reset rows from the reset,
the other rows kept, 0 in the rows that a side without the entry gives, by a
``TensorDict.where`` over every element. :class:`CopyMerge` overrides that private method of
TorchRL's (on :class:`~findrl.envs.FindEnv` and on
:class:`~findrl.envs.transforms.FindTransformedEnv`) to copy the reset rows instead, with the
same result, and falls back on TorchRL's merge for anything it does not handle.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase


@dataclass
class ResetParts:
    """What a partial reset computed, before it was spread over the batch: the ``_reset``
    entry it answered, the reset rows, the batch-sized entries it returned (``full``) and
    the same entries of the reset rows only (``part``). :func:`merge_partial_reset` copies
    the reset rows of an entry from ``part`` where the reset's entry is still that very
    tensor, unchanged since (the same ``_version``), instead of gathering them again."""

    reset: torch.Tensor
    rows: torch.Tensor
    full: dict[str, torch.Tensor]
    part: dict[str, torch.Tensor]

    def __post_init__(self) -> None:
        self._versions = {k: v._version for k, v in self.full.items()}

    def rows_of(self, key: str, new: torch.Tensor) -> torch.Tensor | None:
        """The reset rows of ``new`` (the reset's entry ``key``) if they are known."""
        if self.full.get(key) is new and new._version == self._versions[key]:
            return self.part[key]
        return None


def copy_rows_(dst: torch.Tensor, rows: torch.Tensor, src: torch.Tensor) -> torch.Tensor:
    """``dst.index_copy_(0, rows, src)``, bit for bit, with rows of 1- or 2-byte elements
    (the int16 state, the bool mask) copied as 4-byte ones where a row's bytes allow it:
    ``index_copy_`` costs by element (2.4x faster on the state's rows at batch 8192)."""
    if (
        dst.dim() >= 2
        and dst.element_size() < 4
        and dst.dtype == src.dtype
        and dst.is_contiguous()
        and src.is_contiguous()
        and math.prod(dst.shape[1:]) * dst.element_size() % 4 == 0
    ):
        dst.view(torch.int32).index_copy_(0, rows, src.view(torch.int32))
        return dst
    return dst.index_copy_(0, rows, src)


#: ``merge_rows(old, rows, part)``: a new tensor, ``old`` with ``part`` in ``rows`` (the
#: result of ``copy_rows_(old.clone(), rows, part)``, e.g. env.compiled's one-pass copy).
RowMerge = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]


def merge_partial_reset(
    tensordict: TensorDictBase | None,
    tensordict_reset: TensorDictBase,
    reset_keys: list,
    parts: ResetParts | None = None,
    merge_rows: RowMerge | None = None,
) -> TensorDictBase | None:
    """TorchRL's merge of a partial reset into its input (``_update_during_reset``: the reset
    rows from the reset, the other rows kept, 0 in the rows that a side without the entry
    gives), by copying the reset rows. TorchRL's ``torch.where`` over every element runs a
    scalar kernel (about 2 ms a step at batch 8192; the copies take a fifth). The entries
    are new tensors: the input's are those of the step's output. None, the input untouched,
    where TorchRL's merge should run: all rows or none, more than one batch dim or reset key,
    nested or non-tensor entries, shapes or dtypes that differ. ``parts``: what the reset
    computed of its rows (:class:`ResetParts`), used where it is that reset's. ``merge_rows``:
    how an entry's rows are merged (default: a clone, then :func:`copy_rows_`)."""
    if tensordict is None or list(reset_keys) != ["_reset"] or tensordict.batch_dims != 1:
        return None
    reset = tensordict.get("_reset", None)
    if not isinstance(reset, torch.Tensor) or reset.numel() != tensordict.shape[0]:
        return None
    if parts is not None and parts.reset is reset:
        rows = parts.rows
    else:
        rows, parts = reset.reshape(-1).nonzero().squeeze(1), None
    if not 0 < rows.numel() < reset.numel():
        return None
    out = {}
    for key, old in tensordict.items():
        if key == "_reset":
            continue
        new = tensordict_reset.get(key, None)
        if not isinstance(old, torch.Tensor):
            return None
        if new is None:
            out[key] = old.index_fill(0, rows, 0)
        elif isinstance(new, torch.Tensor) and new.shape == old.shape and new.dtype == old.dtype:
            part = None if parts is None else parts.rows_of(key, new)
            part = new.index_select(0, rows) if part is None else part
            if merge_rows is None:
                merged = copy_rows_(old.clone(memory_format=torch.contiguous_format), rows, part)
            else:
                merged = merge_rows(old, rows, part)
            out[key] = merged
        else:
            return None
    for key, new in tensordict_reset.items():
        if key not in out and key != "_reset":
            if not isinstance(new, torch.Tensor):
                return None
            out[key] = torch.zeros_like(new).index_copy_(0, rows, new.index_select(0, rows))
    tensordict.pop("_reset")
    return tensordict.update(out)


class CopyMerge:
    """Mixin before :class:`~torchrl.envs.EnvBase` (or ``TransformedEnv``): partial resets
    merge by :func:`merge_partial_reset` where :meth:`_copy_merge` says so, else by TorchRL's
    own ``_reset_proc_data``."""

    #: Whether the reset's done entries are completed first, as EnvBase does (a base env).
    _complete_done_first = True

    def _copy_merge(self) -> bool:
        """Whether partial resets merge by copy: each class that mixes this in says (FindEnv:
        its ``copy_merge`` flag; FindTransformedEnv: its base env's)."""
        raise NotImplementedError(f"{type(self).__name__} mixes in CopyMerge but not _copy_merge")

    def _take_reset_parts(self) -> ResetParts | None:
        """What the last partial reset computed of its rows (then forgotten), or None: each
        class that mixes this in says (FindEnv: its own; FindTransformedEnv: its base env's)."""
        return None

    def _row_merge(self) -> RowMerge | None:
        """How the rows of an entry are merged (None: a clone, then :func:`copy_rows_`; FindEnv
        with env.compiled: its kernel's one-pass copy; FindTransformedEnv: its base env's)."""
        return None

    def _reset_proc_data(
        self, tensordict: TensorDictBase | None, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        if not self._copy_merge():
            return super()._reset_proc_data(tensordict, tensordict_reset)
        if self._complete_done_first:
            self._complete_done(self.full_done_spec, tensordict_reset)
        # TorchRL's check finds nothing to say unless a done entry of the reset is True
        done = [tensordict_reset.get(k, None) for k in self.done_keys]
        if any(d is None or bool(d.any()) for d in done):
            self._reset_check_done(tensordict, tensordict_reset)
        parts = self._take_reset_parts()
        merged = merge_partial_reset(
            tensordict, tensordict_reset, self.reset_keys, parts, self._row_merge()
        )
        return super()._reset_proc_data(tensordict, tensordict_reset) if merged is None else merged
