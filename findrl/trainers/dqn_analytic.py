"""A DQN update with a hand-written backward pass: ``agent.dqn.update: analytic``.

:class:`~findrl.trainers.dqn_update.FusedDqnUpdate` (``fused``) runs DQNLoss's update on plain
tensors; what is left of its time is ~70 torch calls and autograd building and walking a graph
for every update. :class:`AnalyticDqnUpdate` does the same update in about 48 calls and no
graph, for the Q-networks made of ``nn.Linear``, ``nn.ReLU``, ``nn.Dropout`` (and
``nn.Identity``) layers, which is what :class:`~findrl.modules.qnet.HelQNetwork` is:

* every intermediate tensor is a buffer allocated once, written by the ``out=`` form of each
  op (the whole forward and backward pass is a list of ``functools.partial`` calls bound to
  those buffers at construction); no tensor requires grad, so autograd records nothing;
* the forward pass keeps what the backward pass needs: each layer's input (a Linear's weight
  gradient), each ReLU's output (``threshold_backward``, as autograd's ``ReluBackward``) and
  each dropout mask;
* for double DQN the online network runs once on the observation and the next observation
  stacked (2·batch rows), the target network on the next observation; with one dropout layer
  (HelQNetwork) the three masks are one ``bernoulli_`` on one buffer (torch draws them one
  after the other, so that is the three draws ``fused`` makes);
* the gradient of the l2 loss's mean reaches the output only at the taken action
  (``2·(pred − target)/batch``, scattered there, zero where the action mask rules the action
  out); it goes back through the layers by hand (``dW = gᵀx``, ``db = Σg``, ``dx = gW``,
  ``g·mask`` for dropout, ``threshold_backward`` for ReLU) into one flat gradient buffer;
* gradient clipping is one norm of that buffer, and its factor goes into Adam as the fused
  kernel's ``grad_scale`` (the gradient divided by ``max(1, (‖g‖ + 1e-6)/max_norm)``, where
  ``clip_grad_norm_`` multiplies by ``min(1, max_norm/(‖g‖ + 1e-6))``);
* Adam is ``torch._fused_adam_`` (the kernel of ``Adam(fused=True)``, which the trainer builds
  for this update) on the optimiser's own state, so ``opt.state_dict()``, resume and learning
  rate changes work as with ``opt.step()``.

Random numbers: the minibatch comes from the buffer's sampler (as ``fused``), then the dropout
masks in ``fused``'s order (online network on the observation, online on the next observation
for double DQN, target on the next observation; each drawn by ``bernoulli_`` on a tensor of the
same shape, so the same masks; a last, smaller batch of a sampler without replacement gets
buffers of its size). It therefore draws what ``fused`` draws, in the same order, and
differs from it only by float rounding (a different summation order in the matrix products,
the fused Adam kernel instead of the multi-tensor one, the clipping as a division): on the
test buffers the gradients equal autograd's to ~1e-7 of their largest value and the parameters
after 300 updates ``fused``'s to ~1e-6 (``tests/test_dqn_update.py`` asserts 1e-4 / 1e-5).
DqnTrainer's training stream is therefore not bit-identical to ``fused``'s (a seeded run may
part from it where a near-tie flips an argmax), which is why it is not the default. With a
:class:`~torchrl.data.replay_buffers.RandomSampler` the minibatch is the ``torch.randint`` that
sampler makes (same bounds, generator and stream), called directly into a buffer: the
sampler's wrappers cost ~25 µs of Python a call. The TD target's ``gamma`` is the value
estimator's buffer, looked up once at construction (a resume loads into that tensor).

Dropout draws (``agent.dqn.dropout_draws``, :class:`DropoutDraws`):

* ``exact`` (the default): the ``bernoulli_`` draws above. On CPU ``bernoulli_(p)`` draws a
  53-bit double uniform per entry, i.e. two 32-bit Mersenne Twister outputs (``random64()``),
  ~7–9 µs per thousand entries: ~190–250 µs of each update for the 3 × 128 × 64 entries.
* ``packed``: one ``random_`` per update on an int64 buffer of a quarter of the mask entries,
  over the full 64 bits (``random_(-2**63, None)``: ``random64()`` unchanged; plain
  ``random_()`` fills [0, 2^63), which would leave every word's top 16-bit chunk without its
  sign bit), read as int16 chunks, one per entry; an entry is dropped where its chunk is below
  :func:`packed_threshold` (``round(p·2^16) − 2^15``), kept as 1/(1−p) as ``bernoulli_``'s masks
  are. So each entry is Bernoulli(1 − p′) with p′ = round(p·2^16)/2^16, |p′ − p| ≤ 2^-17 (p =
  0.1: p′ = 0.1000061; the kept mean is then (1 − p′)/(1 − p) = 1 − 6.8e-6 rather than 1), the
  entries independent as the generator's 16-bit halves are (``tests/test_dqn_update.py``
  checks the rate overall and at each chunk of a word, and the correlation of neighbouring
  entries and of consecutive updates, over 400 updates). A quarter of ``exact``'s random bits
  and no double arithmetic: ~50 µs instead of ~250 µs (CPU time, loaded machine). These are
  other random numbers than ``fused``'s: a seeded run repeats itself bit for bit but is a
  different stream from ``exact``'s. The minibatch draw comes first, then this one ``random_``
  (so ``torch``'s stream advances by the minibatch and 2 outputs per word, nothing else).

Where the time goes (batch 128, double DQN, one thread, a loaded 2-core machine): with
``exact`` draws, the three dropout masks (3 × 128 × 64 Bernoulli draws, two Mersenne Twister
outputs each, ~190–250 µs, the same numbers as ``fused`` has to draw; ``packed``: ~50 µs) and
the matrix products (~110 µs forward, ~60 µs backward, near the core's peak); the other ~40
calls are the per-call overhead that is left. ``bench/dqn_updates.py --batches 128 64 256``
(one process, load average ~13 on the 2 cores, process CPU time medians): batch 128 fused
298/s, analytic 867/s, analytic+packed 1,195/s (4.0x fused); batch 64 326, 1,102, 1,671;
batch 256 236, 507, 612.

``agent.dqn.update: compiled`` (:mod:`~findrl.trainers.dqn_compiled`) is this update with
everything but its random draws one inductor graph called from C++ (the same draws, equal up
to float rounding): ~1.35x this one with packed draws at batch 128 (CPU time, loaded machine).
``torch.compile`` of the forward/backward/norm part alone, tried first, gave ~1.3x on that part
after 45-62 s of compiling; of the whole update it was slower than this eager one (its guards
and Python wrappers cost as much as the arithmetic).
"""

from __future__ import annotations

import enum
import functools
from collections.abc import Callable

import torch
from torch import nn
from torchrl.data import TensorDictReplayBuffer
from torchrl.data.replay_buffers import RandomSampler
from torchrl.objectives import DQNLoss

from findrl.trainers.dqn_update import FusedDqnUpdate

_threshold_backward = torch.ops.aten.threshold_backward.grad_input

#: ``random_(from=_INT64_MIN, to=None)`` fills an int64 tensor with all 64 bits of
#: ``random64()`` (two Mersenne Twister outputs); plain ``random_()`` fills [0, 2^63) and
#: would leave the top 16-bit chunk of every word with a zero sign bit
_INT64_MIN = -(2**63)
#: the resolution of a packed draw: each mask entry reads one 16-bit chunk
PACKED_BITS = 16


class DropoutDraws(enum.StrEnum):
    """How the analytic update draws its dropout masks (``agent.dqn.dropout_draws``)."""

    #: ``bernoulli_`` per pass, as ``fused`` (and nn.Dropout) draw them: the same numbers
    exact = "exact"
    #: one ``random_`` of 16 random bits per mask entry, compared with ``round(p·2^16)``:
    #: Bernoulli(p) up to p's 2^-16 quantisation, a quarter of the random bits
    packed = "packed"


def packed_threshold(p: float) -> int:
    """The int16 threshold of a packed dropout draw: an entry (a uniform int16 chunk) is kept
    where ``chunk >= packed_threshold(p)``, i.e. dropped with probability
    ``round(p·2^16) / 2^16`` (within 2^-17 of ``p``; 0 drops nothing).

    Raises ``ValueError`` for a ``p`` outside [0, 1) or one that rounds to 1."""
    if not 0.0 <= p < 1.0:
        raise ValueError(f"dropout p = {p!r}: expected [0, 1)")
    drop = round(p * 2**PACKED_BITS)
    if drop >= 2**PACKED_BITS:
        raise ValueError(
            f"agent.dqn.dropout_draws = packed: dropout p = {p!r} rounds to 1 at "
            f"{PACKED_BITS} bits; use agent.dqn.dropout_draws = exact"
        )
    return drop - 2 ** (PACKED_BITS - 1)


#: the layers the hand-written backward pass knows
_SUPPORTED = (nn.Linear, nn.ReLU, nn.Dropout, nn.Identity)


class _Plan:
    """The bound calls of one update for one setting of the dropout layers' ``training``."""

    def __init__(self, batch: _Batch) -> None:
        self.batch = batch
        self.draws: list[Callable[[], object]] = []  # dropout masks, in fused's order
        self.forward: list[Callable[[], object]] = []  # online pass, then target pass
        self.backward: list[Callable[[], object]] = []  # from the output's gradient down
        self.q_online = torch.empty(0)  # the online pass's output (rows: obs[, next obs])
        self.q_target = torch.empty(0)  # the target pass's output (next obs)
        # the (masked, where there is an action mask) values the loss reads: the online
        # network's on the observation and on the next observation (double DQN)
        self.q_online_obs = torch.empty(0)
        self.q_online_next = torch.empty(0)
        # each active dropout layer's mask (by layer index; rows: online pass, target pass)
        # and, for packed draws, the words they are read from
        self.masks: dict[int, torch.Tensor] = {}
        self.words = torch.empty(0, dtype=torch.int64)


class _Batch:
    """The buffers of one update for a batch of ``B`` transitions (every op writes into them;
    a sampler without replacement ends a pass with a smaller batch, which gets its own)."""

    def __init__(self, B: int, in_features: int, n: int, double: bool) -> None:
        self.rows_online = 2 * B if double else B
        self.x = torch.empty(2 * B, in_features)  # rows: obs, next obs
        self.action = torch.empty(B, dtype=torch.long)
        self.action_col = self.action.unsqueeze(1)
        self.reward = torch.empty(B, 1)
        self.terminated = torch.empty(B, 1, dtype=torch.bool)
        self.allowed = torch.empty(2 * B, n, dtype=torch.bool)  # rows: mask, next mask
        self.ruled_out = torch.empty(2 * B, n, dtype=torch.bool)
        self.q_online_masked = torch.empty(self.rows_online, n)
        self.q_target_masked = torch.empty(B, n)
        self.two_over_b = torch.tensor(2.0 / B)
        # the views the update reads (made once: slicing is a call too)
        self.x_obs, self.x_next = self.x[:B], self.x[B:]
        self.allowed_obs, self.allowed_next = self.allowed[:B], self.allowed[B:]
        self.allowed_online = self.allowed[: self.rows_online]
        self.ruled_out_obs = self.ruled_out[:B]
        self.pred = torch.empty(B, 1)
        self.next_action = torch.empty(B, 1, dtype=torch.long)
        self.next_value = torch.empty(B, 1)
        self.td_target = torch.empty(B, 1)
        self.diff = torch.empty(B, 1)
        self.diff_flat = self.diff.view(B)
        self.batch = torch.tensor(float(B))
        self.d_pred = torch.empty(B, 1)
        self.d_out = torch.empty(B, n)  # the loss's gradient at the network's output


class AnalyticDqnUpdate(FusedDqnUpdate):
    """One DQN update (sample, loss, hand-written backward, clip, fused Adam) without autograd;
    see the module docstring for what it computes and how it relates to ``fused``.

    ``seq`` is the Q-network's ``nn.Sequential`` of Linear/ReLU/Dropout/Identity layers;
    ``opt`` the ``torch.optim.Adam(fused=True)`` over ``loss.parameters()`` (one group);
    ``dropout_draws`` how the dropout masks are drawn (:class:`DropoutDraws`; ``packed``
    refuses a dropout p that rounds to 1 at 16 bits).
    """

    name = "analytic"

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
        dropout_draws: DropoutDraws = DropoutDraws.exact,
    ) -> None:
        super().__init__(
            loss,
            seq,
            rb,
            opt,
            batch_size=batch_size,
            max_grad_norm=max_grad_norm,
            masked=masked,
        )
        bad = [
            type(layer).__name__ for layer, _ in self.layers if not isinstance(layer, _SUPPORTED)
        ]
        if bad:
            raise ValueError(
                f"agent.dqn.update = {self.name}: the Q-network has layers without a hand-written "
                f"backward pass ({', '.join(bad)}; only Linear, ReLU, Dropout, Identity); use "
                "agent.dqn.update = fused"
            )
        linears = [layer for layer, _ in self.layers if isinstance(layer, nn.Linear)]
        if not linears:
            raise ValueError(
                f"agent.dqn.update = {self.name}: the Q-network has no nn.Linear layer"
            )
        for p in self.online:
            if p.dtype != torch.float32 or p.device.type != "cpu":
                raise ValueError(
                    f"agent.dqn.update = {self.name}: parameters of {p.dtype} on {p.device} "
                    "(only float32 on CPU); use agent.dqn.update = fused"
                )
        why = self._unsupported_optimizer(opt)
        if why:
            raise ValueError(f"agent.dqn.update = {self.name}: {why}; use agent.dqn.update = fused")
        self.dropout_draws = DropoutDraws(dropout_draws)
        if self.dropout_draws is DropoutDraws.packed:
            for layer, _ in self.layers:
                if isinstance(layer, nn.Dropout):
                    packed_threshold(layer.p)  # p rounding to 1 is refused here
        # uniform sampling: torch.randint as RandomSampler draws it (the same numbers), without
        # its wrappers (~25 µs of Python a call); a sampler with a state is called as it is
        self._randint = type(rb.sampler) is RandomSampler and rb.storage.ndim == 1
        self._idx = torch.empty(batch_size, dtype=torch.long)
        # the TD target's gamma: the estimator's buffer (DqnTrainer makes the estimator before
        # the update; a resume loads into this tensor), read once (the lookup costs ~10 µs)
        self.gamma = loss.value_estimator.gamma
        self._scale = torch.empty(())  # the clipping factor (Adam's grad_scale)
        self.in_features = linears[0].in_features
        self.n_actions = linears[-1].out_features
        # the gradient: one flat buffer, each parameter's gradient a view of it
        sizes = [p.numel() for p in self.online]
        self.grad = torch.zeros(sum(sizes))
        self.grads = [
            g.view_as(p) for g, p in zip(self.grad.split(sizes), self.online, strict=True)
        ]
        # parameters without autograd (same storage): ops on them record nothing
        self._online = [p.detach() for p in self.online]
        self._target = [p.detach() for p in self.target]
        self.lowest = torch.tensor(torch.finfo(torch.float32).min)
        self._plans: dict[tuple[int, tuple[bool, ...]], _Plan] = {}
        # the optimiser's state dict, its lists (exp_avg, exp_avg_sq, step) and the steps'
        # flat tensor (each parameter's step a view of it: one add_ counts them all)
        self._adam: tuple[object, list[list[torch.Tensor]], torch.Tensor] = (
            None,
            [],
            torch.empty(0),
        )

    # -- checks ----------------------------------------------------------------------------
    def _unsupported_optimizer(self, opt: torch.optim.Optimizer) -> str | None:
        if type(opt) is not torch.optim.Adam:
            return f"optimiser {type(opt).__name__} (only torch.optim.Adam)"
        if len(opt.param_groups) != 1:
            return f"{len(opt.param_groups)} parameter groups (only one)"
        group = opt.param_groups[0]
        if len(group["params"]) != len(self.online) or any(
            a is not b for a, b in zip(group["params"], self.online, strict=True)
        ):
            return "an optimiser over other parameters than the loss module's"
        if not group.get("fused"):
            return "an Adam without fused=True (the kernel this update calls)"
        for flag in ("amsgrad", "maximize", "capturable", "differentiable"):
            if group.get(flag):
                return f"Adam({flag}=True)"
        if group.get("decoupled_weight_decay"):
            return "Adam(decoupled_weight_decay=True)"
        if isinstance(group["lr"], torch.Tensor):
            return "a tensor learning rate"
        return None

    # -- the bound calls -------------------------------------------------------------------
    def _plan(self, b: int) -> _Plan:
        key = (
            b,
            tuple(
                layer.training and layer.p > 0
                for layer, _ in self.layers
                if isinstance(layer, nn.Dropout)
            ),
        )
        plan = self._plans.get(key)
        if plan is None:
            plan = self._plans[key] = self._build(*key)
        return plan

    def _build(self, b: int, active: tuple[bool, ...]) -> _Plan:
        """The bound calls for a batch of ``b`` and these dropout layers on (``active``)."""
        bf = _Batch(b, self.in_features, self.n_actions, self.double)
        B, R = b, bf.rows_online
        plan = _Plan(bf)
        # one mask buffer per active dropout layer: rows of the online pass, then the target's
        masks: dict[int, torch.Tensor] = {}
        width = self.in_features
        k = 0
        for j, (layer, _) in enumerate(self.layers):
            if isinstance(layer, nn.Linear):
                width = layer.out_features
            elif isinstance(layer, nn.Dropout):
                if active[k]:
                    masks[j] = torch.empty(R + B, width)
                k += 1
        # fused's order: every dropout layer of a pass, pass by pass. bernoulli_ draws one
        # number after the other, so with one dropout layer (whose rows are the passes in
        # that order) a single draw on its whole buffer is the passes' draws one by one
        # (tests/test_dqn_update.py checks the masks through the gradients and the state
        # of torch's stream)
        plan.masks = masks
        if masks and self.dropout_draws is DropoutDraws.packed:
            # one random_ of 64-bit words, read as 16-bit chunks (one per mask entry, layer
            # after layer), each compared with its layer's threshold into the mask (1 kept,
            # 0 dropped; then scaled below as bernoulli_'s masks are)
            total = sum(m.numel() for m in masks.values())
            words = torch.empty(-(-total * PACKED_BITS // 64), dtype=torch.int64)
            chunks = words.view(torch.int16)
            plan.words = words
            plan.draws.append(functools.partial(words.random_, _INT64_MIN, None))
            start = 0
            for j, m in masks.items():
                c = chunks[start : start + m.numel()].view(m.shape)
                start += m.numel()
                threshold = packed_threshold(self.layers[j][0].p)
                plan.draws.append(functools.partial(torch.ge, c, threshold, out=m))
        elif len(masks) == 1:
            ((j, m),) = masks.items()
            plan.draws.append(functools.partial(m.bernoulli_, 1 - self.layers[j][0].p))
        else:
            blocks = [slice(0, B)] + ([slice(B, 2 * B)] if self.double else [])
            for rows in [*blocks, slice(R, R + B)]:
                for j, m in masks.items():
                    p = self.layers[j][0].p
                    plan.draws.append(functools.partial(m[rows].bernoulli_, 1 - p))
        for j, m in masks.items():
            plan.draws.append(functools.partial(m.div_, 1 - self.layers[j][0].p))

        def run(x: torch.Tensor, params: list[torch.Tensor], mrows: slice) -> list[tuple]:
            saved = []  # (layer, first parameter index, input, output, mask)
            for j, (layer, i) in enumerate(self.layers):
                mask = None
                if isinstance(layer, nn.Linear):
                    out = torch.empty(x.shape[0], layer.out_features)
                    wt = params[i].t()
                    if layer.bias is not None:
                        call = functools.partial(torch.addmm, params[i + 1], x, wt, out=out)
                    else:
                        call = functools.partial(torch.mm, x, wt, out=out)
                    plan.forward.append(call)
                elif isinstance(layer, nn.ReLU):
                    out = torch.empty_like(x)  # relu is clamp_min(x, 0) in ATen
                    plan.forward.append(functools.partial(torch.clamp_min, x, 0, out=out))
                elif j in masks:
                    mask = masks[j][mrows]
                    out = torch.empty_like(x)
                    plan.forward.append(functools.partial(torch.mul, x, mask, out=out))
                else:  # Identity, or dropout in eval mode / p = 0
                    out = x
                saved.append((layer, i, x, out, mask))
                x = out
            return saved

        saved = run(bf.x[:R], self._online, slice(0, R))
        plan.q_online = saved[-1][3]
        plan.q_online_obs, plan.q_online_next = plan.q_online[:B], plan.q_online[B:]
        plan.q_target = run(bf.x[B:], self._target, slice(R, R + B))[-1][3]
        if self.masked:
            plan.q_online_obs = bf.q_online_masked[:B]
            plan.q_online_next = bf.q_online_masked[B:]
        # backward, on the online pass's observation rows
        first_linear = next(
            j for j, (layer, _) in enumerate(self.layers) if isinstance(layer, nn.Linear)
        )
        g = bf.d_out
        for j in range(len(saved) - 1, first_linear - 1, -1):
            layer, i, x, out, mask = saved[j]
            x, out = x[:B], out[:B]
            if isinstance(layer, nn.Linear):
                plan.backward.append(functools.partial(torch.mm, g.t(), x, out=self.grads[i]))
                if layer.bias is not None:
                    plan.backward.append(functools.partial(torch.sum, g, 0, out=self.grads[i + 1]))
                if j > first_linear:
                    gin = torch.empty(B, layer.in_features)
                    plan.backward.append(functools.partial(torch.mm, g, self._online[i], out=gin))
                    g = gin
            elif isinstance(layer, nn.ReLU):
                gin = torch.empty_like(g)
                plan.backward.append(
                    functools.partial(_threshold_backward, g, out, 0, grad_input=gin)
                )
                g = gin
            elif mask is not None:
                gin = torch.empty_like(g)
                plan.backward.append(functools.partial(torch.mul, g, mask[:B], out=gin))
                g = gin
        return plan

    # -- one update ------------------------------------------------------------------------
    def backward(self) -> torch.Tensor:
        """The update up to its gradients: sample, forward, loss and the hand-written backward
        pass into :attr:`grad` (``grads``: its views, one per parameter, unclipped); returns
        the loss (0-d)."""
        return self._backward(self._sample())

    def _sample(self) -> torch.Tensor:
        """The minibatch's indices, drawn as the buffer's sampler draws them."""
        storage = self.rb.storage
        n = len(storage)
        if n == 0:
            raise RuntimeError("DQN update on an empty replay buffer")
        if self._randint:  # RandomSampler's torch.randint, into a buffer
            return torch.randint(0, n, (self.batch_size,), generator=storage._rng, out=self._idx)
        idx, _ = self.rb.sampler.sample(storage, self.batch_size)
        return idx

    def _backward(self, idx: torch.Tensor) -> torch.Tensor:
        """:meth:`backward` on the minibatch ``idx`` (the dropout masks drawn here)."""
        plan = self._plan(idx.shape[0])
        bf = plan.batch
        leaves = self._storage_leaves()
        torch.index_select(leaves[0], 0, idx, out=bf.x_obs)
        torch.index_select(leaves[1], 0, idx, out=bf.action)
        torch.index_select(leaves[2], 0, idx, out=bf.x_next)
        torch.index_select(leaves[3], 0, idx, out=bf.reward)
        torch.index_select(leaves[4], 0, idx, out=bf.terminated)
        for call in plan.draws:
            call()
        for call in plan.forward:
            call()
        q_target = plan.q_target
        if self.masked:  # QValueModule: ruled-out actions get the dtype's lowest value
            torch.index_select(leaves[5], 0, idx, out=bf.allowed_obs)
            torch.index_select(leaves[6], 0, idx, out=bf.allowed_next)
            torch.logical_not(bf.allowed, out=bf.ruled_out)
            torch.where(bf.allowed_online, plan.q_online, self.lowest, out=bf.q_online_masked)
            q_target = torch.where(bf.allowed_next, q_target, self.lowest, out=bf.q_target_masked)
        pred = torch.gather(plan.q_online_obs, 1, bf.action_col, out=bf.pred)
        if self.double:
            torch.argmax(plan.q_online_next, 1, keepdim=True, out=bf.next_action)
            torch.gather(q_target, 1, bf.next_action, out=bf.next_value)
        else:
            torch.amax(q_target, 1, keepdim=True, out=bf.next_value)
        bf.next_value.masked_fill_(bf.terminated, 0.0)
        # reward + gamma * (not terminated) * next value
        target = torch.addcmul(bf.reward, bf.next_value, self.gamma, out=bf.td_target)
        # d mean((pred - target)^2) / d pred = 2 (pred - target) / batch, at the taken action
        diff = torch.sub(pred, target, out=bf.diff)
        loss = torch.dot(bf.diff_flat, bf.diff_flat).div_(bf.batch)  # the l2 loss's mean
        torch.mul(diff, bf.two_over_b, out=bf.d_pred)
        bf.d_out.zero_().scatter_(1, bf.action_col, bf.d_pred)
        if self.masked:
            bf.d_out.masked_fill_(bf.ruled_out_obs, 0.0)
        for call in plan.backward:
            call()
        return loss

    def _adam_state(self) -> tuple[list[list[torch.Tensor]], torch.Tensor]:
        """The optimiser's (exp_avg, exp_avg_sq, step) lists, made as ``Adam(fused=True)``
        makes them at its first step, and the flat tensor the steps are views of; made again
        after ``opt.load_state_dict`` (which replaces the state)."""
        state = self.opt.state
        if self._adam[0] is not state or any(p not in state for p in self.online):
            for p in self.online:
                s = state[p]
                if len(s) == 0:
                    s["step"] = torch.zeros((), dtype=torch.float32)
                    s["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                    s["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
            steps = torch.stack([state[p]["step"].to(torch.float32) for p in self.online])
            for i, p in enumerate(self.online):
                state[p]["step"] = steps[i]
            self._adam = (
                state,
                [[state[p][k] for p in self.online] for k in ("exp_avg", "exp_avg_sq", "step")],
                steps,
            )
        return self._adam[1], self._adam[2]

    def __call__(self) -> torch.Tensor:
        """One update; returns the loss (a 0-d tensor)."""
        loss = self.backward()
        self._clip_and_step()
        return loss

    def _clip_and_step(self) -> None:
        """Clip :attr:`grad` by its norm and take the fused Adam step on the optimiser's state."""
        # clip_grad_norm_'s factor min(1, max_norm / (norm + 1e-6)), as Adam's divisor
        # (as a division: n/M + 1e-6/M in one call rounds differently and parts a seeded
        # run from fused's sooner, a near-tie flipping after ~200 updates in the tests)
        scale = torch.linalg.vector_norm(self.grad, out=self._scale)
        scale.add_(1e-6).div_(self.max_grad_norm).clamp_(min=1.0)
        (exp_avgs, exp_avg_sqs, steps), flat_steps = self._adam_state()
        group = self.opt.param_groups[0]
        beta1, beta2 = group["betas"]
        flat_steps.add_(1)
        torch._fused_adam_(
            self._online,
            self.grads,
            exp_avgs,
            exp_avg_sqs,
            [],
            steps,
            amsgrad=False,
            lr=group["lr"],
            beta1=beta1,
            beta2=beta2,
            weight_decay=group["weight_decay"],
            eps=group["eps"],
            maximize=False,
            grad_scale=scale,
            found_inf=None,
        )
