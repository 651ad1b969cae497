"""The analytic DQN update as one compiled inductor graph: ``agent.dqn.update: compiled``.

:class:`~findrl.trainers.dqn_analytic.AnalyticDqnUpdate` (``analytic``) spends what is left of
its time in ~40 eager torch calls per update around ~170 µs of matrix products.
:class:`CompiledDqnUpdate` runs the whole arithmetic of an update as one graph compiled by
inductor (CPU, fixed batch), called from C++ (``cpp_wrapper``):

* the minibatch gather from the storage's leaf tensors, the online network on the observation
  and the next observation (stacked: one pass of 2·batch rows for double DQN), the target
  network on the next observation, the action mask (QValueModule's lowest value), the TD(0)
  target with the value estimator's ``gamma`` (its buffer, an input of the graph: a resume
  loads into it), the l2 loss's mean;
* for ``dropout_draws: packed`` the masks from the drawn words (each int16 chunk compared with
  :func:`~findrl.trainers.dqn_analytic.packed_threshold`, divided by 1 − p: analytic's
  arithmetic); for ``exact`` the masks analytic's ``bernoulli_`` draws make;
* the hand-written backward pass of :mod:`~findrl.trainers.dqn_analytic` (the loss's gradient
  reaches the output at the taken action only; ``dW = gᵀx``, ``db = Σg``, ``dx = gW``, the
  dropout mask, ReLU's ``out > 0``);
* gradient clipping (the gradient divided by ``max(1, (‖g‖ + 1e-6)/max_norm)``, as analytic
  gives the fused kernel its ``grad_scale``) and Adam as tensor ops with the fused kernel's
  arithmetic (``exp_avg`` lerped to the gradient, ``exp_avg_sq``, ``p -= lr/bc1 · m /
  (√v/√bc2 + eps)``), on the optimiser's own state tensors, written in place:
  ``opt.state_dict()``, resume and checkpoints work as with ``opt.step()``. The step count is
  analytic's flat tensor (the optimiser's per-parameter steps are its views), incremented
  before the call, and ``beta^step`` is one eager ``pow`` into a float64 buffer (inside the
  graph inductor would recompute the ``pow`` for every element). A changed learning rate
  (or betas, eps, weight decay, or the dropout layers' mode) is a new constant of the graph:
  it compiles a second one.

What stays eager is what draws random numbers, so that the stream is torch's and analytic's:
the minibatch indices (the sampler's ``torch.randint`` into a buffer, as analytic) and the
dropout draws (analytic's own: packed, its one ``random_`` of the words; exact, its
``bernoulli_`` and scaling). The compiled update takes from torch's stream exactly what
analytic takes, in the same order, and its parameters equal analytic's up to float rounding
(inductor's summation order and fused arithmetic; ``tests/test_dqn_compiled.py`` asserts the
losses and parameters after 300 updates within 1e-4, the masks and the RNG state exactly). A
seeded run repeats itself bit for bit. A batch of another size (the last one of a pass of a
sampler without replacement) runs analytic's eager update rather than compiling a graph for it.

Several updates per call (``agent.dqn.updates_per_call: K``, :meth:`CompiledDqnUpdate.block`,
which :meth:`DqnTrainer.learn <findrl.trainers.dqn.DqnTrainer.learn>` calls): the K minibatches
and dropout draws are drawn first, in the order K single updates draw them (minibatch 1, draws
1, minibatch 2, ...; each update's draws copied into its row of stacked inputs), then one graph
runs the K updates one after the other. The stream is therefore that of K single updates, and
so are the results up to float rounding (bit for bit in the test, asserted to 1e-5). It needs
the uniform sampler (a pass without replacement ends with a smaller batch) and a K that
divides ``updates_per_step`` and ``target_update_interval`` (online schedule: the target copy
falls between blocks) or ``updates_per_optimisation`` (paper schedule); with the defaults
(4, 250) that is K = 2; K = 4 needs e.g. ``target_update_interval: 200``. The K-update graph
compiles in about K times as long.

How it is compiled: the update is traced by ``make_fx`` on fake tensors (functionalised, with
inductor's decompositions: the in-place updates of the parameters and Adam's state become
copies into those inputs at the graph's end) and compiled by inductor's ``compile_fx_inner``
with the C++ wrapper, and the compiled module's entry point is called with the list of
inputs. This skips ``torch.compile``'s frame evaluation, guards and AOTAutograd runtime
wrappers, which cost as much as the arithmetic here: ``torch.compile(fullgraph=True)`` of the
same function was *slower* than analytic (~790 µs against ~700 µs per update of CPU time on
the loaded 2-core machine; Python wrappers ~1/3 of its time in ``perf``). Called this way,
``bench/dqn_updates.py --batches 128`` (one thread, load average ~3-5 on the 2 cores, CPU-time
medians): compiled+packed 2,467 updates/s against analytic+packed 1,823 (1.35x), compiled
1,783 against analytic 1,434; batch 64: 3,177 against 2,219; batch 256: 1,380 against 1,127;
a second run with ``updates_per_call: 4`` (load ~6): compiled+packed/4 3,024 (best repeat
3,205), compiled+packed 2,576, analytic+packed 1,870 (1.62x).
What is left (``perf``): the matrix products (MKL, ~1/3), the generated kernels (~1/6, the
minibatch gather's cache misses the largest), the packed draw's ``random_`` and ~1/6 of
Python around the call. (``max_autotune`` with inductor's C++ GEMM template gave nothing.)
These are torch-internal entry points (``torch._inductor.compile_fx.compile_fx_inner``),
checked against the installed torch by the tests.

The graph is compiled at the first update (~18 s with an empty cache on the loaded machine;
the log says how long, :attr:`CompiledDqnUpdate.compile_seconds` keeps it). Inductor keeps compiled
code in its on-disk FX graph cache (torch's ``TORCHINDUCTOR_CACHE_DIR``, by default a
``torchinductor_<user>`` folder in the temp directory), so another process with the same
network, batch and hyperparameters loads it (~6 s, the tracing included). Inductor's CPU
backend writes C++ and needs a C++ compiler (``g++``, or what ``CXX`` names): without one the
update fails at construction with an error naming ``agent.dqn.update = compiled``.
"""

from __future__ import annotations

import logging
import os
import shutil
import sysconfig
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torchrl.data import TensorDictReplayBuffer
from torchrl.objectives import DQNLoss

from findrl.trainers.dqn_analytic import AnalyticDqnUpdate, DropoutDraws, packed_threshold

log = logging.getLogger(__name__)

#: a layer of the graph: ("linear", first parameter index, has bias) | ("relu",) |
#: ("dropout", its mask's index, packed threshold or None, p) | ("identity",)
_Layer = tuple[Any, ...]


def cxx_compiler() -> str | None:
    """The C++ compiler inductor's CPU backend would run (``CXX``, else ``g++``, as
    ``torch._inductor.config.cpp.cxx`` searches), or None where there is none or where
    Python's headers (``Python.h``, which inductor's C++ wrapper includes) are missing."""
    found = shutil.which(os.environ.get("CXX") or "g++")
    if found is None or not (Path(sysconfig.get_paths()["include"]) / "Python.h").is_file():
        return None
    return found


def _update_fn(
    spec: tuple[_Layer, ...], B: int, double: bool, masked: bool
) -> Callable[..., torch.Tensor]:
    """The update's arithmetic for a batch of ``B`` and the layers ``spec`` (a function of
    tensors to compile: minibatch indices and masks in, parameters and Adam state updated in
    place, the loss out)."""
    lowest = torch.finfo(torch.float32).min
    dropouts = [layer for layer in spec if layer[0] == "dropout"]
    first_linear = next(j for j, layer in enumerate(spec) if layer[0] == "linear")

    def run(
        x: torch.Tensor, params: list[torch.Tensor], masks: list[torch.Tensor]
    ) -> tuple[torch.Tensor, list[tuple[torch.Tensor, torch.Tensor]]]:
        saved = []
        for layer in spec:
            kind = layer[0]
            if kind == "linear":
                _, i, bias = layer
                out = torch.addmm(params[i + 1], x, params[i].t()) if bias else x @ params[i].t()
            elif kind == "relu":
                out = torch.relu(x)
            elif kind == "dropout":
                out = x * masks[layer[1]]
            else:
                out = x
            saved.append((x, out))
            x = out
        return x, saved

    def update(
        idx: torch.Tensor,
        draws: list[torch.Tensor],
        leaves: list[torch.Tensor],
        online: list[torch.Tensor],
        target: list[torch.Tensor],
        exp_avgs: list[torch.Tensor],
        exp_avg_sqs: list[torch.Tensor],
        powers: torch.Tensor,
        gamma: torch.Tensor,
        hyper: tuple[float, float, float, float, float, float],
    ) -> torch.Tensor:
        lr, beta1, beta2, eps, weight_decay, max_norm = hyper
        # the dropout masks as analytic's plan makes them: packed, each int16 chunk compared
        # with the threshold (1 kept, 0 dropped), then divided by 1 - p; exact, the masks
        masks = [
            d if layer[2] is None else (d >= layer[2]).float() / (1 - layer[3])
            for d, layer in zip(draws, dropouts, strict=True)
        ]
        obs, action, nobs, reward, term = leaves[:5]
        x_obs = obs.index_select(0, idx)
        x_next = nobs.index_select(0, idx)
        a = action.index_select(0, idx).unsqueeze(1)
        r = reward.index_select(0, idx)
        done = term.index_select(0, idx)
        R = 2 * B if double else B
        x = torch.cat([x_obs, x_next]) if double else x_obs
        q_online, saved = run(x, online, [m[:R] for m in masks])
        q_target, _ = run(x_next, target, [m[R:] for m in masks])
        if masked:
            allowed_obs = leaves[5].index_select(0, idx)
            allowed_next = leaves[6].index_select(0, idx)
            allowed = torch.cat([allowed_obs, allowed_next]) if double else allowed_obs
            q_online = torch.where(allowed, q_online, lowest)
            q_target = torch.where(allowed_next, q_target, lowest)
        q_obs = q_online[:B]
        pred = q_obs.gather(1, a)
        if double:
            next_action = q_online[B:].argmax(1, keepdim=True)
            next_value = q_target.gather(1, next_action)
        else:
            next_value = q_target.amax(1, keepdim=True)
        next_value = next_value.masked_fill(done, 0.0)
        td_target = r + next_value * gamma
        diff = pred - td_target
        loss = (diff * diff).sum() / B
        g = torch.zeros_like(q_obs).scatter(1, a, diff * (2.0 / B))
        if masked:
            g = g.masked_fill(~allowed_obs, 0.0)
        grads: list[torch.Tensor | None] = [None] * len(online)
        for j in range(len(spec) - 1, first_linear - 1, -1):
            layer = spec[j]
            xin, out = saved[j]
            xin, out = xin[:B], out[:B]
            if layer[0] == "linear":
                _, i, bias = layer
                grads[i] = g.t() @ xin
                if bias:
                    grads[i + 1] = g.sum(0)
                if j > first_linear:
                    g = g @ online[i]
            elif layer[0] == "relu":
                g = torch.where(out > 0, g, 0.0)
            elif layer[0] == "dropout":
                g = g * masks[layer[1]][:B]
        # clip_grad_norm_'s factor, as a divisor (the analytic update's grad_scale)
        norm = torch.sqrt(sum((gi * gi).sum() for gi in grads))  # type: ignore[misc]
        scale = torch.clamp_min((norm + 1e-6) / max_norm, 1.0)
        # Adam, the fused kernel's arithmetic; ``powers``: beta1^step and beta2^step per
        # parameter (float64, computed before the call: pow inside the graph would be
        # recomputed for every element)
        step_size = (lr / (1.0 - powers[0])).float()
        bc2_sqrt = torch.sqrt(1.0 - powers[1]).float()
        for i, (p, m, v) in enumerate(zip(online, exp_avgs, exp_avg_sqs, strict=True)):
            gi = grads[i] / scale
            if weight_decay:
                gi = gi + p * weight_decay
            m.lerp_(gi, 1.0 - beta1)
            v.mul_(beta2).addcmul_(gi, gi, value=1.0 - beta2)
            denom = v.sqrt() / bc2_sqrt[i : i + 1] + eps  # slices: no select_copy fallback
            p.sub_(step_size[i : i + 1] * m / denom)
        return loss

    return update


class CompiledDqnUpdate(AnalyticDqnUpdate):
    """:class:`AnalyticDqnUpdate`'s update with its arithmetic (everything but the random
    draws) one compiled inductor graph; see the module docstring."""

    name = "compiled"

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
        updates_per_call: int = 1,
    ) -> None:
        if cxx_compiler() is None:
            raise RuntimeError(
                "agent.dqn.update = compiled: torch.compile's CPU backend (inductor) needs a "
                "C++ compiler ($CXX, else g++ on the PATH) and Python's headers (Python.h), "
                "and one of them is missing; install them (e.g. apt-get install g++ "
                "python3-dev) or use agent.dqn.update = analytic"
            )
        super().__init__(
            loss,
            seq,
            rb,
            opt,
            batch_size=batch_size,
            max_grad_norm=max_grad_norm,
            masked=masked,
            dropout_draws=dropout_draws,
        )
        #: the compiled graphs by (dropout layers on, hyperparameters)
        self._graphs: dict[tuple[Any, ...], Callable[[list[torch.Tensor]], list[Any]]] = {}
        #: seconds spent tracing and compiling (the first call of each graph)
        self.compile_seconds = 0.0
        # the graph's inputs, in order, and what they were made from (rebuilt when a resume
        # replaces the storage or the optimiser's state)
        self._inputs: list[torch.Tensor] = []
        self._inputs_of: tuple[object, ...] = ()
        # Adam's beta1^step, beta2^step per parameter (float64), from betas (2, 1)
        self._powers = torch.empty(2, len(self._online), dtype=torch.float64)
        self._betas = torch.empty(2, 1, dtype=torch.float64)
        self._fast: tuple[Any, ...] | None = None
        #: updates per :meth:`block` (``agent.dqn.updates_per_call``)
        self.k = updates_per_call
        if self.k > 1 and not self._randint:
            raise ValueError(
                f"agent.dqn.updates_per_call = {self.k}: needs buffer.sampler = uniform (a "
                "sampler without replacement ends its passes with a smaller batch)"
            )
        self._block: tuple[Any, ...] | None = None
        self._ar = torch.arange(1, self.k + 1, dtype=torch.float32).view(self.k, 1, 1)
        self._steps_k = torch.empty(self.k, 1, len(self._online))
        self._powers_k = torch.empty(self.k, 2, len(self._online), dtype=torch.float64)
        self._betas_k = self._betas.view(1, 2, 1)

    def _draw_inputs(self, plan: Any) -> list[torch.Tensor]:
        """What the graph reads of the dropout draws: packed, each active layer's int16
        chunks (a view of the plan's words, the shape of its mask); exact, the masks."""
        if self.dropout_draws is not DropoutDraws.packed:
            return list(plan.masks.values())
        chunks, start, out = plan.words.view(torch.int16), 0, []
        for m in plan.masks.values():
            out.append(chunks[start : start + m.numel()].view(m.shape))
            start += m.numel()
        return out

    def _draws(self, plan: Any) -> list[Callable[[], object]]:
        """The eager draws: packed, the one ``random_`` of the words (the masks are made in
        the graph); exact, analytic's ``bernoulli_`` draws and scaling."""
        return plan.draws[:1] if self.dropout_draws is DropoutDraws.packed else plan.draws

    def _spec(self, active: tuple[bool, ...]) -> tuple[_Layer, ...]:
        spec: list[_Layer] = []
        k = m = 0
        for layer, i in self.layers:
            if isinstance(layer, nn.Linear):
                spec.append(("linear", i, layer.bias is not None))
            elif isinstance(layer, nn.ReLU):
                spec.append(("relu",))
            elif isinstance(layer, nn.Dropout):
                if active[k]:
                    packed = self.dropout_draws is DropoutDraws.packed
                    threshold = packed_threshold(layer.p) if packed else None
                    spec.append(("dropout", m, threshold, layer.p))
                    m += 1
                else:
                    spec.append(("identity",))
                k += 1
            else:
                spec.append(("identity",))
        return tuple(spec)

    def _active(self) -> tuple[bool, ...]:
        return tuple(
            layer.training and layer.p > 0
            for layer, _ in self.layers
            if isinstance(layer, nn.Dropout)
        )

    def _hyper(self) -> tuple[float, float, float, float, float, float]:
        group = self.opt.param_groups[0]
        beta1, beta2 = group["betas"]
        return (
            float(group["lr"]),
            float(beta1),
            float(beta2),
            float(group["eps"]),
            float(group["weight_decay"]),
            float(self.max_grad_norm),
        )

    def _compile(
        self,
        active: tuple[bool, ...],
        hyper: tuple[float, ...],
        k: int,
        inputs: list[torch.Tensor],
    ) -> Callable[[list[torch.Tensor]], list[Any]]:
        """Trace the update (``make_fx`` on fake tensors, functionalised: the in-place
        updates of the parameters and Adam's state become copies into those inputs at the
        end) and compile it with inductor (C++ wrapper: no Python between the kernels)."""
        fn = _update_fn(self._spec(active), self.batch_size, self.double, self.masked)
        n_updates = k
        n_masks, n_leaves, n_params = (
            sum(active),
            len(self._storage_leaves()),
            len(self._online),
        )

        def flat(*t: torch.Tensor) -> tuple[torch.Tensor]:
            k = 1 + n_masks
            masks = list(t[1:k])
            leaves = list(t[k : k + n_leaves])
            k += n_leaves
            on, tg, ea, es = (list(t[k + j * n_params : k + (j + 1) * n_params]) for j in range(4))
            powers, gamma = t[k + 4 * n_params], t[k + 4 * n_params + 1]
            if n_updates == 1:
                return (fn(t[0], masks, leaves, on, tg, ea, es, powers, gamma, hyper),)
            # a block: the inputs of the draws stacked, one update after the other
            losses = [
                fn(t[0][j], [m[j] for m in masks], leaves, on, tg, ea, es, powers[j], gamma, hyper)
                for j in range(n_updates)
            ]
            return (torch.stack(losses),)

        t0 = time.perf_counter()
        try:  # torch-internal entry points: a torch without them fails here, named
            from torch._inductor.compile_fx import compile_fx_inner
            from torch._inductor.decomposition import select_decomp_table
            from torch.fx.experimental.proxy_tensor import make_fx

            with torch.no_grad():
                gm = make_fx(
                    torch.func.functionalize(flat, remove="mutations"),
                    decomposition_table=select_decomp_table(),
                    tracing_mode="fake",
                )(*inputs)
                graph = compile_fx_inner(gm, inputs, cpp_wrapper=True)
        except Exception as e:
            raise RuntimeError(
                f"agent.dqn.update = compiled: compiling the update failed ({type(e).__name__}: "
                f"{e}); use agent.dqn.update = analytic"
            ) from e
        dt = time.perf_counter() - t0
        self.compile_seconds += dt
        log.info("agent.dqn.update = compiled: compiled the graph of %d update(s) in %.1f s", k, dt)
        return graph

    def _graph_inputs(self, plan: Any) -> list[torch.Tensor]:
        (exp_avgs, exp_avg_sqs, _), _ = self._adam_state()
        leaves = self._storage_leaves()
        of = (self._adam[1], leaves, plan)
        if len(of) != len(self._inputs_of) or any(
            a is not b for a, b in zip(of, self._inputs_of, strict=True)
        ):
            self._inputs = [
                self._idx,
                *self._draw_inputs(plan),
                *leaves,
                *self._online,
                *self._target,
                *exp_avgs,
                *exp_avg_sqs,
                self._powers,
                self.gamma,
            ]
            self._inputs_of = of
        return self._inputs

    def __call__(self) -> torch.Tensor:
        """One update; returns the loss (a 0-d tensor)."""
        idx = self._sample()
        if idx.shape[0] != self.batch_size:  # a pass's last, smaller batch: eager
            loss = self._backward(idx)
            self._clip_and_step()
            return loss
        if idx is not self._idx:  # a sampler's own indices: into the graph's input
            self._idx.copy_(idx)
        key = (self._active(), self._hyper())
        fast = self._fast
        if (
            fast is None
            or fast[0] is not self.opt.state
            or fast[1] is not self.rb.storage._storage
            or fast[2] != key
        ):
            fast = self._prepare(key)
        _, _, _, draws, steps, inputs, run = fast
        for call in draws:  # analytic's dropout draws (the same numbers)
            call()
        steps.add_(1)
        torch.pow(self._betas, steps, out=self._powers)
        return run(list(inputs))[0]

    def _prepare(self, key: tuple[Any, ...]) -> tuple[Any, ...]:
        """What :meth:`__call__` needs for this dropout setting and these hyperparameters,
        compiling the graph if it is new; kept until the optimiser's state, the storage or
        the key changes (a resume replaces the first two)."""
        plan = self._plan(self.batch_size)
        inputs = self._graph_inputs(plan)  # makes the optimiser's state if it has none
        graph = self._graphs.get((*key, 1))
        if graph is None:
            graph = self._graphs[(*key, 1)] = self._compile(*key, 1, inputs)
        self._betas.copy_(torch.tensor(key[1][1:3], dtype=torch.float64).view(2, 1))
        self._block = None  # it reads the betas: prepared again
        # the compiled module's entry point (CompiledFxGraph.__call__ only wraps it in
        # autotuning-cache contexts, which a compiled graph no longer uses)
        run = getattr(graph, "current_callable", None) or graph
        self._fast = (
            self.opt.state,
            self.rb.storage._storage,
            key,
            self._draws(plan),
            self._adam[2],
            inputs,
            run,
        )
        return self._fast

    # -- K updates per call ------------------------------------------------------------------
    def block(self) -> torch.Tensor:
        """:attr:`k` updates in one graph call; returns their losses (shape ``(k,)``).

        The draws come first, in the order :attr:`k` calls of :meth:`__call__` make them
        (minibatch 1, dropout draws 1, minibatch 2, ...; each update's draws copied into its
        row of the graph's stacked inputs), so torch's stream and the updates are those of
        :attr:`k` single updates (up to float rounding: the graph is another compilation)."""
        storage = self.rb.storage
        n = len(storage)
        if n == 0:
            raise RuntimeError("DQN update on an empty replay buffer")
        key = (self._active(), self._hyper())
        fast = self._block
        if (
            fast is None
            or fast[0] is not self.opt.state
            or fast[1] is not storage._storage
            or fast[2] != key
        ):
            fast = self._prepare_block(key)
        _, _, _, draws, copies, idx, steps, inputs, run = fast
        gen, b = storage._rng, self.batch_size
        for j in range(self.k):
            torch.randint(0, n, (b,), generator=gen, out=idx[j])
            for call in draws:
                call()
            for dst, src in copies[j]:
                dst.copy_(src)
        torch.add(steps, self._ar, out=self._steps_k)  # the steps of the k updates
        torch.pow(self._betas_k, self._steps_k, out=self._powers_k)
        steps.add_(self.k)
        return run(list(inputs))[0]

    def _prepare_block(self, key: tuple[Any, ...]) -> tuple[Any, ...]:
        """:meth:`_prepare` for :meth:`block`: stacked buffers of the k updates' draws."""
        plan = self._plan(self.batch_size)
        (exp_avgs, exp_avg_sqs, _), steps = self._adam_state()
        singles = self._draw_inputs(plan)
        stacked = [torch.empty(self.k, *d.shape, dtype=d.dtype) for d in singles]
        idx = torch.empty(self.k, self.batch_size, dtype=torch.long)
        inputs = [
            idx,
            *stacked,
            *self._storage_leaves(),
            *self._online,
            *self._target,
            *exp_avgs,
            *exp_avg_sqs,
            self._powers_k,
            self.gamma,
        ]
        gkey = (*key, self.k)
        graph = self._graphs.get(gkey)
        if graph is None:
            graph = self._graphs[gkey] = self._compile(*key, self.k, inputs)
        self._betas.copy_(torch.tensor(key[1][1:3], dtype=torch.float64).view(2, 1))
        self._fast = None  # it reads the betas: prepared again
        run = getattr(graph, "current_callable", None) or graph
        copies = [
            [(st[j], d) for st, d in zip(stacked, singles, strict=True)] for j in range(self.k)
        ]
        self._block = (
            self.opt.state,
            self.rb.storage._storage,
            key,
            self._draws(plan),
            copies,
            idx,
            steps,
            inputs,
            run,
        )
        return self._block
