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

import torch
from tensordict import TensorDictBase


def merge_partial_reset(
    tensordict: TensorDictBase | None, tensordict_reset: TensorDictBase, reset_keys: list
) -> TensorDictBase | None:
    """TorchRL's merge of a partial reset into its input (``_update_during_reset``: the reset
    rows from the reset, the other rows kept, 0 in the rows that a side without the entry
    gives), by copying the reset rows. TorchRL's ``torch.where`` over every element runs a
    scalar kernel (about 2 ms a step at batch 8192; the copies take a fifth). The entries
    are new tensors: the input's are those of the step's output. None, the input untouched,
    where TorchRL's merge should run: all rows or none, more than one batch dim or reset key,
    nested or non-tensor entries, shapes or dtypes that differ."""
    if tensordict is None or list(reset_keys) != ["_reset"] or tensordict.batch_dims != 1:
        return None
    reset = tensordict.get("_reset", None)
    if not isinstance(reset, torch.Tensor) or reset.numel() != tensordict.shape[0]:
        return None
    rows = reset.reshape(-1).nonzero().squeeze(1)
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
            out[key] = old.index_copy(0, rows, new.index_select(0, rows))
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

    def _reset_proc_data(
        self, tensordict: TensorDictBase | None, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        if not self._copy_merge():
            return super()._reset_proc_data(tensordict, tensordict_reset)
        if self._complete_done_first:
            self._complete_done(self.full_done_spec, tensordict_reset)
        self._reset_check_done(tensordict, tensordict_reset)
        merged = merge_partial_reset(tensordict, tensordict_reset, self.reset_keys)
        return super()._reset_proc_data(tensordict, tensordict_reset) if merged is None else merged
