"""A fast DQN update on TorchRL's ``DQNLoss`` parameters: ``agent.dqn.update: fused``.

:meth:`DqnTrainer.update <findrl.trainers.dqn.DqnTrainer.update>` with ``update: torchrl``
calls the replay buffer's ``sample()`` and ``DQNLoss.forward`` on the tensordict it returns;
about half of its time (2.1–2.4 ms at batch 128 with a 64×64 network, unloaded) is tensordict
bookkeeping (cloning the batch, swapping parameters into the module three times,
``step_mdp``, the value estimator's key lookups), not arithmetic.

:class:`FusedDqnUpdate` runs the same update with plain tensors and the same ops in the same
order, on what the loss module owns:

* the minibatch indices come from the buffer's own sampler (``rb.sampler.sample``: the same
  draws from torch's stream as ``rb.sample()``), and the batch is gathered straight from the
  storage's leaf tensors;
* the online network is ``loss.value_network_params`` (the very parameters the optimiser steps)
  and the target network ``loss.target_value_network_params`` (which
  :class:`~torchrl.objectives.HardUpdate` copies into), run through the network's own layers
  (each ``nn.Linear`` as ``F.linear`` on those parameters, every other layer, dropout included,
  as itself), in DQNLoss's order: online on the observation, then for double DQN online on the
  next observation (the argmax) and target on the next observation (its value);
* the target is TorchRL's TD(0) (``reward + gamma * (~terminated) * next_value`` with the
  estimator's ``gamma``), the loss ``distance_loss``'s l2 averaged as ``_reduce_loss`` does;
* gradient clipping and Adam as the plain path, multi-tensor (``foreach``).

So it draws the same random numbers (minibatch, three dropout masks) in the same order and,
on CPU, ends with exactly the parameters the TorchRL path does
(``tests/test_dqn_update.py`` checks bit equality after hundreds of updates for both samplers,
with and without double DQN, with and without an action mask): the default training stream
is unchanged. ``DqnTrainer`` checks at construction that the loss module is one this update
reproduces (categorical actions, l2, mean reduction, TD(0), no prioritised sampler).

What is left is arithmetic: three passes of the network (the online one on the next
observation too, for double DQN, with dropout on as DQNLoss runs it), three dropout masks
(``bernoulli_`` of 128×64), the backward pass, clipping and Adam. ``torch.compile`` (inductor
works on this CPU: a C compiler is there) was measured on both paths and gave no gain over this
one (fused: 357 against 349 updates/s of CPU time, after 25 s of compiling; DQNLoss itself:
~1.7× its eager speed after 75–95 s), and it draws dropout from its own generator, which
would change the seeded stream; so this path has no compile flag. ``agent.dqn.update:
compiled`` (findrl.trainers.dqn_compiled) compiles the analytic update instead, with its random
draws kept eager.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import TensorDictReplayBuffer
from torchrl.data.replay_buffers import RandomSampler, SamplerWithoutReplacement
from torchrl.objectives import DQNLoss
from torchrl.objectives.value import TD0Estimator


def _layers(seq: nn.Sequential, name: str = "fused") -> list[tuple[nn.Module, int]]:
    """Each layer of ``seq`` with the index of its first parameter in ``seq.parameters()``
    (-1: a layer without parameters, run as itself); ``name``: the ``agent.dqn.update`` value
    the errors name."""
    out, i = [], 0
    for layer in seq:
        if isinstance(layer, nn.Linear):
            out.append((layer, i))
            i += 2 if layer.bias is not None else 1
        elif next(layer.parameters(recurse=True), None) is not None:
            raise TypeError(
                f"agent.dqn.update = {name}: the Q-network layer {type(layer).__name__} has "
                "parameters and is not nn.Linear; use agent.dqn.update = torchrl"
            )
        else:
            out.append((layer, -1))
    return out


class FusedDqnUpdate:
    """One DQN update (sample, loss, backward, clip, Adam step) without tensordicts; see the
    module docstring for why it equals ``DQNLoss`` on a ``rb.sample()`` batch.

    ``seq`` is the Q-network's ``nn.Sequential`` (``HelQNetwork.net``), whose parameters, in
    order, are ``loss.value_network_params``'s leaves.
    """

    #: the ``agent.dqn.update`` value this class runs (named in its errors)
    name = "fused"

    def __init__(
        self,
        loss: DQNLoss,
        seq: nn.Sequential,
        rb: TensorDictReplayBuffer,
        opt: torch.optim.Optimizer,
        *,
        batch_size: int,
        max_grad_norm: float,
        masked: bool,
    ) -> None:
        why = self.unsupported(loss, rb)
        if why:
            raise ValueError(
                f"agent.dqn.update = {self.name}: {why}; use agent.dqn.update = torchrl"
            )
        self.loss, self.rb, self.opt = loss, rb, opt
        self.batch_size, self.max_grad_norm, self.masked = batch_size, max_grad_norm, masked
        self.double = bool(loss.double_dqn)
        self.layers = _layers(seq, self.name)
        keys = list(loss.value_network_params.keys(True, True))
        self.online = [loss.value_network_params.get(k) for k in keys]
        self.target = [loss.target_value_network_params.get(k) for k in keys]
        seq_params = list(seq.parameters())
        if len(seq_params) != len(self.online) or any(
            a is not b for a, b in zip(seq_params, self.online, strict=True)
        ):
            raise ValueError(
                f"agent.dqn.update = {self.name}: the loss module's parameters are not the "
                "Q-network's"
            )
        self.params = self.online  # what the optimiser steps (loss.parameters())
        self._leaves: tuple[TensorDictBase | None, tuple[torch.Tensor, ...]] = (None, ())

    @staticmethod
    def unsupported(loss: DQNLoss, rb: TensorDictReplayBuffer) -> str | None:
        """Why this update would not reproduce ``loss`` on ``rb.sample()`` (None: it does)."""
        if loss.action_space != "categorical":
            return f"action space {loss.action_space!r} (only categorical)"
        if loss.loss_function != "l2":
            return f"loss function {loss.loss_function!r} (only l2)"
        if loss.reduction != "mean":
            return f"reduction {loss.reduction!r} (only mean)"
        if not isinstance(loss.value_estimator, TD0Estimator):
            return f"value estimator {type(loss.value_estimator).__name__} (only TD0)"
        if loss.value_estimator.average_rewards:
            return "a value estimator that averages rewards"
        if type(rb.sampler) not in (RandomSampler, SamplerWithoutReplacement):
            return f"sampler {type(rb.sampler).__name__} (only uniform or without replacement)"
        if rb._transform is not None and len(rb._transform) > 0:
            return "a replay buffer with transforms"
        return None

    # -- the batch ----------------------------------------------------------------------------
    def _storage_leaves(self) -> tuple[torch.Tensor, ...]:
        st = self.rb.storage._storage  # the storage's contiguous TensorDict
        if self._leaves[0] is not st:
            keys: list = [
                "observation",
                "action",
                ("next", "observation"),
                ("next", "reward"),
                ("next", "terminated"),
            ]
            if self.masked:
                keys += ["action_mask", ("next", "action_mask")]
            self._leaves = (st, tuple(st.get(k) for k in keys))
        return self._leaves[1]

    # -- the network ----------------------------------------------------------------------------
    def _q(self, x: torch.Tensor, params: Sequence[torch.Tensor]) -> torch.Tensor:
        for layer, i in self.layers:
            if i < 0:
                x = layer(x)
            elif layer.bias is not None:
                x = F.linear(x, params[i], params[i + 1])
            else:
                x = F.linear(x, params[i])
        return x

    @staticmethod
    def _masked(q: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        # QValueModule: masked-out actions get the dtype's lowest value
        return q if mask is None else torch.where(mask, q, torch.finfo(q.dtype).min)

    # -- one update ----------------------------------------------------------------------------
    def __call__(self) -> torch.Tensor:
        """One update; returns the loss (a 0-d tensor, detached)."""
        loss = self.backward()
        nn.utils.clip_grad_norm_(self.params, self.max_grad_norm, foreach=True)
        self.opt.step()
        return loss.detach()

    def backward(self) -> torch.Tensor:
        """The update up to its gradients: sample, loss, and autograd's backward pass into the
        parameters' ``.grad`` (returns the loss, still in its graph)."""
        if len(self.rb) == 0:
            raise RuntimeError("DQN update on an empty replay buffer")
        idx, _ = self.rb.sampler.sample(self.rb.storage, self.batch_size)
        leaves = self._storage_leaves()
        obs, action, nobs, reward, term, *masks = (t.index_select(0, idx) for t in leaves)
        mask, nmask = masks if self.masked else (None, None)
        # the sampler's draw first, then the dropout masks in DQNLoss's order; the masks as
        # QValueActor applies them (DQNLoss gathers the taken action from masked values)
        pred = self._masked(self._q(obs, self.online), mask)
        pred = torch.gather(pred, -1, action.unsqueeze(-1)).squeeze(-1)
        with torch.no_grad():
            if self.double:
                online_next = self._masked(self._q(nobs, self.online), nmask)
                next_action = torch.argmax(online_next, dim=-1)
                target_next = self._masked(self._q(nobs, self.target), nmask)
                next_value = torch.gather(target_next, -1, next_action.unsqueeze(-1))
            else:
                target_next = self._masked(self._q(nobs, self.target), nmask)
                best = torch.argmax(target_next, dim=-1)
                next_value = target_next.gather(-1, best.unsqueeze(-1))
            gamma = self.loss.value_estimator.gamma
            target = (reward + gamma * (~term).int() * next_value).squeeze(-1)
        loss = F.mse_loss(pred, target, reduction="none").mean()
        for p in self.params:  # Optimizer.zero_grad(set_to_none=True), without its hooks
            p.grad = None
        loss.backward()
        return loss
