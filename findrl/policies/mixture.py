"""DAgger's β-mixture as one TorchRL policy module (the design card's "DAgger collector").

At every step and for every row, :class:`MixturePolicy` runs the expert and the learner on the
same tensordict, then lets the expert act with probability β and the learner otherwise, with
one uniform a row from its own seeded generator. It writes

* ``action``: the action executed (the expert's or the learner's);
* ``expert_action``: the expert's action at that state, whoever acted (DAgger's label);
* ``expert_acted``: whether the expert's action was the one executed.

so a TorchRL :class:`~torchrl.collectors.Collector` running it yields the roll-out and the
labels together. The draws are, in order: the expert, the learner, then
``torch.rand(batch, generator=generator)`` (the order of the hand-written loop it replaces);
the expert and the learner are deterministic (a table lookup, an argmax in eval mode).
"""

from __future__ import annotations

from typing import ClassVar

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class MixturePolicy(TensorDictModuleBase):
    """The expert with probability :attr:`beta`, the learner otherwise, per row and step.

    Args:
        expert: a module writing ``action`` (e.g.
            :class:`~findrl.policies.scripted.CorpusExpertPolicy`).
        learner: a module writing ``action`` (e.g. the Q-network's greedy
            :func:`~findrl.policies.actor.make_actor`).
        beta: the probability that the expert acts, in [0, 1]; settable between roll-outs.
        generator: the stream of the per-row draws (seeded by the caller).

    Raises:
        ValueError: ``beta`` outside [0, 1].
    """

    out_keys: ClassVar[list[str]] = ["action", "expert_action", "expert_acted"]

    def __init__(
        self,
        expert: TensorDictModuleBase,
        learner: TensorDictModuleBase,
        beta: float,
        generator: torch.Generator,
    ) -> None:
        super().__init__()
        self.expert, self.learner, self.generator = expert, learner, generator
        self.in_keys = list(dict.fromkeys([*expert.in_keys, *learner.in_keys]))
        self._beta = 1.0
        self.beta = beta

    @property
    def beta(self) -> float:
        return self._beta

    @beta.setter
    def beta(self, value: float) -> None:
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"MixturePolicy.beta = {value!r}: expected a probability in [0, 1]")
        self._beta = float(value)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        # each party writes "action" on its own shallow copy; neither sees the other's
        expert = self.expert(tensordict.copy()).get("action")
        learner = self.learner(tensordict.copy()).get("action")
        use_expert = torch.rand(tensordict.batch_size, generator=self.generator) < self._beta
        tensordict.set("expert_action", expert)
        tensordict.set("expert_acted", use_expert)
        tensordict.set("action", torch.where(use_expert, expert, learner))
        return tensordict
