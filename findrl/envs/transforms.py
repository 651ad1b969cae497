"""Transforms of :class:`~findrl.envs.FindEnv`: error injection and the precondition penalty.

Masking preconditions needs no transform of ours: the env writes the paper's preconditions into
``"action_mask"`` and TorchRL's :class:`~torchrl.envs.transforms.ActionMask` applies it.

Example::

    from torchrl.envs import TransformedEnv, Compose
    env = TransformedEnv(base, Compose(ErrorInjection(p=0.25), PreconditionPenalty(z=50)))
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite
from torchrl.envs.transforms import Transform, TransformedEnv

from findrl.envs.find_env import FindEnv
from findrl.envs.merge import CopyMerge, ResetParts, RowMerge
from findrl.envs.state import MISHEAR


def _find_env(transform: Transform) -> FindEnv:
    parent = transform.parent
    if parent is None:
        raise RuntimeError(f"{type(transform).__name__} must be appended to a FindEnv")
    base = parent.base_env
    if not isinstance(base, FindEnv):
        raise TypeError(f"{type(transform).__name__} needs a FindEnv, got {type(base).__name__}")
    return base


class ErrorInjection(Transform):
    """HEL mishears: when ELD first gives O_T (or L), HEL's value becomes a wrong one with
    probability ``p_ot`` (``p_l``), i.e. its state for the slot is 2 instead of 1.

    As in the paper and its notebooks, only a slot's first utterance is corrupted: HEL can
    repair a mishearing by asking again. ``p = 0`` turns the transform into a no-op. Random
    draws use the env's generator, so a seeded env gives the same errors.

    The env applies the errors as ELD speaks, before it computes HEL's observation, so that a
    step observes once: the transform asks for them in the input of each step and reset (the
    entry :data:`~findrl.envs.state.MISHEAR`, ``(p_ot, p_l)``).
    """

    def __init__(
        self, p: float = 0.25, *, p_ot: float | None = None, p_l: float | None = None
    ) -> None:
        super().__init__(in_keys=[], out_keys=[])
        self.p_ot = p if p_ot is None else p_ot
        self.p_l = p if p_l is None else p_l
        self._p: tuple[tuple, torch.Tensor] | None = None
        for name, v in (("p_ot", self.p_ot), ("p_l", self.p_l)):
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"error.{name} = {v!r}: expected a probability in [0, 1]")

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self._ask(tensordict)

    def _reset_env_preprocess(self, tensordict: TensorDictBase | None) -> TensorDictBase | None:
        return self._ask(tensordict)

    def _ask(self, tensordict: TensorDictBase | None) -> TensorDictBase | None:
        if self.p_ot == 0.0 and self.p_l == 0.0:
            return tensordict
        B = _find_env(self).batch_size
        if tensordict is None:
            tensordict = TensorDict(batch_size=B)
        key = (self.p_ot, self.p_l, tuple(B))
        if self._p is None or self._p[0] != key:  # one read-only (expanded) tensor for all
            self._p = key, torch.tensor([self.p_ot, self.p_l]).expand(*B, 2)
        return tensordict.set(MISHEAR, self._p[1])


class PreconditionPenalty(Transform):
    """The paper's precondition handling: a move that breaks one gets reward −Z and has no
    other effect (HEL's move is replaced by waiting; ELD still answers).

    The chosen action stays in the data (what the agent is penalised for); the violation is
    recorded as ``"precondition_violation"``.
    """

    def __init__(self, z: float = 50.0) -> None:
        super().__init__(
            in_keys=["action_mask"],
            out_keys=["precondition_violation"],
            in_keys_inv=["action"],
            out_keys_inv=["action"],
        )
        if z < 0:
            raise ValueError(f"preconditions.z = {z!r}: expected a penalty >= 0")
        self.z = float(z)

    @staticmethod
    def _violation(tensordict: TensorDictBase) -> torch.Tensor:
        a = tensordict.get("action")
        mask = tensordict.get("action_mask")
        return ~mask.gather(-1, a.unsqueeze(-1)).squeeze(-1)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        if "action_mask" not in tensordict.keys():  # noqa: SIM118 - TensorDict has no `in`
            return tensordict
        env = _find_env(self)
        viol = self._violation(tensordict)
        tensordict.set("action", torch.where(viol, env.noop_pair, tensordict.get("action")))
        # the transforms' _step sees this inverted copy: carry the verdict to it
        tensordict.set("_precondition_violation", viol)
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        viol = tensordict.get("_precondition_violation", None)
        if viol is None:
            viol = self._violation(tensordict)
        reward = next_tensordict.get("reward")
        next_tensordict.set("reward", torch.where(viol.unsqueeze(-1), -self.z, reward))
        next_tensordict.set("precondition_violation", viol.unsqueeze(-1))
        return next_tensordict

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        B = tensordict_reset.batch_size
        tensordict_reset.set("precondition_violation", torch.zeros(*B, 1, dtype=torch.bool))
        return tensordict_reset

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = (*observation_spec.shape, 1)
        observation_spec["precondition_violation"] = Categorical(2, shape, dtype=torch.bool)
        return observation_spec

    def transform_input_spec(self, input_spec):  # the action spec is unchanged
        return input_spec


class FindTransformedEnv(CopyMerge, TransformedEnv):
    """A :class:`~torchrl.envs.TransformedEnv` whose partial resets (the auto-reset of
    ``step_and_maybe_reset`` and collectors) merge by copying the reset rows
    (:func:`~findrl.envs.merge.merge_partial_reset`) where the base env's ``copy_merge`` is
    on, with TorchRL's result."""

    _complete_done_first = False

    def _copy_merge(self) -> bool:
        return self.base_env.cfg.copy_merge

    def _take_reset_parts(self) -> ResetParts | None:
        return self.base_env._take_reset_parts()

    def _row_merge(self) -> RowMerge | None:
        return self.base_env._row_merge()
