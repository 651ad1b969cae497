"""``trainer.seeds=N``: N independent seeds of the DQN stage in one process.

The N seeds share one batched FindEnv of N·B rows (seed ``i`` owns rows ``i·B .. (i+1)·B``;
B = ``env.batch_size``), one stacked Q-network (:class:`StackedQNetwork`: every layer's
weights stacked along a leading seed dimension and applied with one batched matmul), one
replay memory with a seed dimension (:class:`StackedReplayBuffer`) and one Adam over the stacked
tensors. A step of the loop is one step of all N·B rows and, per update, one batched forward and
backward for all seeds, so 16 seeds cost little more than one (``bench/multiseed.py``).

What each seed has of its own, as a single run has:

* **network and target network**: its slice of the stacked parameters, initialised as a single
  run of that seed initialises its network (``torch.manual_seed(seed)``, then the DAgger
  warm-up of that seed when ``agent.warm_start``); the target is a stacked copy;
* **optimiser state**: Adam is element-wise, so one Adam over the stacked tensors is N Adams
  (tests/test_multiseed.py checks it against N ``torch.optim.Adam``); the gradient-norm clip is
  per seed (each seed's norm over its own slices), as ``clip_grad_norm_`` is in a single run;
* **replay memory**: a FIFO of ``buffer.size`` transitions per seed, sampled uniformly with
  replacement per seed (TorchRL's ``RandomSampler`` semantics);
* **exploration**: ε from the seed's own episode count, its own ε-greedy draws;
* **evaluation, best.pt, final.pt, curves**: ``keep_best`` on the seed's own evaluations, into
  the seed's own folder with its ``dqn.csv`` (the curves of all seeds are drawn in one
  ``dqn_seeds.png`` above the seeds' folders, not a ``dqn.png`` each). With ``evaluates``
  (one evaluator per seed) each seed is evaluated as its single run would be;
  ``python -m findrl.train trainer.seeds=N`` uses
  :class:`findrl.experiment.multiseed.BatchedEvaluation` instead: the
  seeds' networks are snapshotted when each crosses an evaluation point and evaluated
  together in one env of N·512 rows (N evaluations on 512-row envs cost N times one; the
  env's cost per step hardly grows with its rows).

What is not a single run's (the report says so): the N seeds' env rows, ε draws, dropout masks
and minibatch indices are drawn from one env generator and torch's one global stream (seeded by
the first seed), so the streams of the seeds are disjoint draws of one seeded stream, not the
stream a single run of that seed would draw: seed ``s`` of a multi-seed run is not bit-for-bit
a single run of seed ``s``, and its trajectory depends on N and on the other seeds (an env
row's draws depend on how many rows reset before it). With N = 1 the trainer draws what
:class:`~findrl.trainers.dqn.DqnTrainer` draws, in its order, and repeats it up to float
rounding (the batched matmuls round unlike ``nn.Linear``; tests/test_multiseed.py). The corpus
and the user simulator are those of the first seed (one env, one simulator): the seeds vary
the learner, not the simulated world, and each seed's ``config`` in results.json pins
``corpus.seed`` and ``simulator.trainer.seed`` to the values used. The batched evaluation's
episodes come from one seeded stream split over the seeds' rows (each seed's first episodes
are fixed seeded openings, as in a single run's evaluation, but not that run's). The DAgger
warm-up runs seed after seed (not batched), each exactly as its single run would on the
shared simulator. No resume checkpoint (``trainer.resume`` is refused with ``seeds > 1``).

The loss is written over the stacked parameters (double DQN, TD(0), squared error: the same
function as TorchRL's ``DQNLoss(loss_function="l2", delay_value=True, double_dqn=True)``, which
the tests compare it with) because ``DQNLoss`` binds one module's parameters to one network
and cannot be vmapped over a seed dimension without one functional call per seed.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.envs import TransformedEnv

from findrl.modules.qnet import HelQNetwork, HelQNetworkConfig, save_qnet
from findrl.task import FindTask
from findrl.trainers.dqn import BufferConfig, BufferSampler, DqnConfig, Schedule, keep_best
from findrl.utils.atomic import atomic_write
from findrl.utils.metrics import LoggerConfig, MetricsRecorder, episode_window_means, fmt
from findrl.utils.progress import progress_bar

log = logging.getLogger(__name__)

Evaluate = Callable[[nn.Module], dict[str, float]]
#: N networks (seed order), masked? -> each one's measures (a :class:`BatchedEvaluation`)
BatchEvaluate = Callable[[Sequence["HelQNetwork"], bool], list[dict[str, float]]]

#: The folder of seed ``s`` under the run folder (``python -m findrl.report`` reads each).
SEED_FOLDER = "seed_{seed}"


# -- config relations ---------------------------------------------------------------------------
#: ``agent.dqn.update`` values the stacked update stands for (the same loss through autograd)
_STACKED_UPDATES = ("fused", "torchrl")


def check_config(groups: dict[str, Any]) -> None:
    """The relations ``trainer.seeds > 1`` needs (called by :func:`findrl.entry.validate_config`).

    Raises:
        ValueError: naming the key, its value and what ``trainer.seeds > 1`` allows.
    """
    trainer = groups.get("trainer")
    seeds = getattr(trainer, "seeds", 1)
    if seeds <= 1:
        return
    need = f"trainer.seeds = {seeds}: "
    agent, buffer = groups.get("agent"), groups.get("buffer")
    if agent is not None and str(agent.kind) != "dqn":
        raise ValueError(need + f"agent.kind = {agent.kind}: expected dqn (the batched stage)")
    if agent is not None and agent.dqn.schedule is not Schedule.online:
        raise ValueError(
            need + f"agent.dqn.schedule = {agent.dqn.schedule}: expected online (the paper "
            "schedule optimises at each seed's own episode counts, which do not line up)"
        )
    if agent is not None and str(agent.dqn.update) not in _STACKED_UPDATES:
        raise ValueError(
            need + f"agent.dqn.update = {agent.dqn.update}: expected one of "
            f"{', '.join(_STACKED_UPDATES)} (the seeds' stacked update is autograd's, as "
            "fused and torchrl are; the analytic backward pass is for one network)"
        )
    if buffer is not None and buffer.sampler is not BufferSampler.uniform:
        raise ValueError(need + f"buffer.sampler = {buffer.sampler}: expected uniform")
    if trainer.resume:
        raise ValueError(need + "trainer.resume = true: expected false (no resume state)")


# -- the stacked network ------------------------------------------------------------------------
class StackedQNetwork(nn.Module):
    """N :class:`HelQNetwork` of one config as stacked parameters: ``(N, B, obs_dim)`` ->
    ``(N, B, n_actions)``, network ``i`` applied to ``x[i]`` (one ``baddbmm`` per layer).

    Layer ``k``'s weight is ``(N, out, in)`` (``nn.Linear``'s layout), its bias ``(N, 1, out)``.
    """

    def __init__(self, nets: Sequence[HelQNetwork]) -> None:
        super().__init__()
        if not nets:
            raise ValueError("StackedQNetwork: expected at least one network")
        first = nets[0]
        self.cfg: HelQNetworkConfig = first.cfg
        self.obs_dim, self.n_actions, self.n = first.obs_dim, first.n_actions, len(nets)
        for net in nets[1:]:
            if (net.obs_dim, net.n_actions, net.cfg) != (first.obs_dim, first.n_actions, first.cfg):
                raise ValueError("StackedQNetwork: the networks differ in shape or config")
        layers = [[m for m in net.net if isinstance(m, nn.Linear)] for net in nets]
        self.weights = nn.ParameterList(
            nn.Parameter(torch.stack([ls[k].weight.detach() for ls in layers]).contiguous())
            for k in range(3)
        )
        self.biases = nn.ParameterList(
            nn.Parameter(torch.stack([ls[k].bias.detach()[None] for ls in layers]).contiguous())
            for k in range(3)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        (w0, w1, w2), (b0, b1, b2) = self.weights, self.biases
        h = torch.baddbmm(b0, x, w0.transpose(1, 2)).relu_()
        h = torch.baddbmm(b1, h, w1.transpose(1, 2)).relu_()
        h = F.dropout(h, self.cfg.dropout, self.training)
        q = torch.baddbmm(b2, h, w2.transpose(1, 2))
        return q.relu() if self.cfg.output_relu else q

    @torch.no_grad()
    def network(self, i: int) -> HelQNetwork:
        """Seed ``i``'s network as a plain :class:`HelQNetwork` (a copy, in eval mode)."""
        net = HelQNetwork(self.obs_dim, self.n_actions, self.cfg)
        linears = [m for m in net.net if isinstance(m, nn.Linear)]
        for lin, w, b in zip(linears, self.weights, self.biases, strict=True):
            lin.weight.copy_(w[i])
            lin.bias.copy_(b[i, 0])
        return net.eval()


# -- the stacked replay memory ------------------------------------------------------------------
class StackedReplayBuffer:
    """A FIFO memory of ``size`` transitions per seed: tensors ``(N, size, ...)``.

    :meth:`extend` writes ``(N, B, ...)`` at the cursor (the oldest go first once full, as
    TorchRL's ``LazyTensorStorage`` does); :meth:`sample` draws ``batch_size`` indices per seed
    uniformly with replacement over the stored ones (TorchRL's ``RandomSampler``), from torch's
    global stream.
    """

    def __init__(self, n: int, size: int, batch_size: int) -> None:
        self.n, self.size, self.batch_size = n, size, batch_size
        self.data: dict[str, torch.Tensor] = {}
        self.cursor = self.count = 0
        self._offsets = torch.arange(n)[:, None] * size  # seed i's rows in the flat storage

    def __len__(self) -> int:
        return min(self.count, self.size)

    def extend(self, items: dict[str, torch.Tensor]) -> None:
        b = next(iter(items.values())).shape[1]
        if b > self.size:
            raise ValueError(f"buffer.size = {self.size}: smaller than one step's {b} rows")
        if not self.data:
            self.data = {
                k: torch.empty((self.n, self.size, *v.shape[2:]), dtype=v.dtype)
                for k, v in items.items()
            }
        idx = (self.cursor + torch.arange(b)) % self.size
        for k, v in items.items():
            self.data[k][:, idx] = v
        self.cursor = (self.cursor + b) % self.size
        self.count += b

    def sample(self) -> dict[str, torch.Tensor]:
        idx = torch.randint(len(self), (self.n, self.batch_size))
        flat = (idx + self._offsets).flatten()
        return {
            k: v.flatten(0, 1).index_select(0, flat).view(self.n, self.batch_size, *v.shape[2:])
            for k, v in self.data.items()
        }


def double_dqn_loss(
    net: StackedQNetwork,
    target: StackedQNetwork,
    batch: dict[str, torch.Tensor],
    gamma: float,
    double_dqn: bool = True,
) -> torch.Tensor:
    """Each seed's mean squared TD(0) error, ``(N,)``: what TorchRL's ``DQNLoss`` (l2,
    ``delay_value``) computes for one network, written over the stacked parameters.

    The next action is the online network's argmax (masked by ``next_action_mask`` where the
    batch has it; the target's with ``double_dqn=False``), valued by the target network;
    ``next_terminated`` ends the bootstrap.
    """
    q = net(batch["observation"])
    pred = q.gather(-1, batch["action"][..., None]).squeeze(-1)
    with torch.no_grad():
        nxt = batch["next_observation"]
        q_online = net(nxt) if double_dqn else None  # first: DQNLoss's order of dropout draws
        q_target = target(nxt)
        q_choose = q_online if q_online is not None else q_target
        mask = batch.get("next_action_mask")
        if mask is not None:
            q_choose = q_choose.masked_fill(~mask, torch.finfo(q_choose.dtype).min)
        a_next = q_choose.argmax(-1, keepdim=True)
        value = q_target.gather(-1, a_next).squeeze(-1)
        not_term = (~batch["next_terminated"].squeeze(-1)).to(value.dtype)
        y = batch["next_reward"].squeeze(-1) + gamma * not_term * value
    return (pred - y).pow(2).mean(-1)


def clip_grad_norm_per_seed(params: Sequence[torch.Tensor], max_norm: float) -> torch.Tensor:
    """``clip_grad_norm_`` of each seed's slices (dimension 0) of ``params``; returns the norms."""
    grads = [p.grad for p in params if p.grad is not None]
    per_tensor = torch.stack([torch.linalg.vector_norm(g.flatten(1), dim=1) for g in grads])
    norms = torch.linalg.vector_norm(per_tensor, dim=0)  # as clip_grad_norm_ sums them
    coef = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(coef.view(-1, *([1] * (g.dim() - 1))))
    return norms


# -- batched evaluation -----------------------------------------------------------------------
class StackedGreedyPolicy(TensorDictModuleBase):
    """The greedy policy of N stacked networks on an env of N·B rows (seed ``i``: rows
    ``i·B .. (i+1)·B``): the argmax of each seed's Q-values, over the allowed actions where
    ``masked`` (what :func:`~findrl.trainers.dqn.make_actor`'s ``QValueActor`` chooses)."""

    in_keys = ["observation", "action_mask"]  # noqa: RUF012 - read as class attributes
    out_keys = ["action"]  # noqa: RUF012

    def __init__(self, net: StackedQNetwork, masked: bool) -> None:
        super().__init__()
        self.net, self.masked = net.eval(), masked

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        obs = tensordict.get("observation")
        q = self.net(obs.view(self.net.n, -1, obs.shape[-1])).reshape(obs.shape[0], -1)
        if self.masked:
            q = q.masked_fill(~tensordict.get("action_mask"), torch.finfo(q.dtype).min)
        tensordict.set("action", q.argmax(-1))
        return tensordict


# -- one seed's outputs -------------------------------------------------------------------------
@dataclass
class SeedSlot:
    """What :func:`~findrl.trainers.dqn.keep_best` and the curves need of one seed."""

    seed: int
    out_dir: Path
    metrics: MetricsRecorder
    evaluate: Evaluate | None
    task: FindTask
    pairs: list[tuple[str, str]]
    net: HelQNetwork | None = None
    episodes: int = 0
    best: float | None = None
    finished: bool = False


class MultiSeedDqnTrainer:
    """The DQN stage of N seeds at once (see the module docstring; online schedule only).

    ``env`` has ``N·B`` rows, seed ``i`` rows ``i·B .. (i+1)·B``; ``nets[i]`` is seed ``i``'s
    initial network; ``out_dirs[i]`` and ``evaluates[i]`` its folder and evaluator.
    """

    def __init__(
        self,
        env: TransformedEnv,
        nets: Sequence[HelQNetwork],
        cfg: DqnConfig,
        buffer: BufferConfig,
        out_dirs: Sequence[str | Path],
        *,
        seeds: Sequence[int],
        task: FindTask,
        pairs: list[tuple[str, str]],
        masked: bool,
        evaluates: Sequence[Evaluate | None] | None = None,
        batched_eval: BatchEvaluate | None = None,
        tensorboard: bool = True,
        logger: LoggerConfig | None = None,
    ) -> None:
        n = len(nets)
        if evaluates is not None and batched_eval is not None:
            raise ValueError("MultiSeedDqnTrainer: evaluates or batched_eval, not both")
        if getattr(batched_eval, "n", n) != n:
            raise ValueError(f"batched_eval is for {batched_eval.n} seeds, not {n}")
        self.batched_eval = batched_eval
        if cfg.schedule is not Schedule.online:
            raise ValueError(f"agent.dqn.schedule = {cfg.schedule}: expected online")
        if buffer.sampler is not BufferSampler.uniform:
            raise ValueError(f"buffer.sampler = {buffer.sampler}: expected uniform")
        if not (len(out_dirs) == len(seeds) == n) or n < 1:
            raise ValueError(f"{n} networks, {len(out_dirs)} folders, {len(seeds)} seeds")
        rows = env.batch_size[0]
        if rows % n:
            raise ValueError(f"env batch {rows} is not a multiple of the {n} seeds")
        self.env, self.cfg, self.n, self.b = env, cfg, n, rows // n
        self.task, self.pairs, self.masked = task, pairs, masked
        self.net = StackedQNetwork(nets)
        self.target = copy.deepcopy(self.net).requires_grad_(False)
        self.params = list(self.net.parameters())
        self.opt = torch.optim.Adam(self.params, lr=cfg.lr)
        self.rb = StackedReplayBuffer(n, buffer.size, buffer.batch_size)
        evaluates = list(evaluates) if evaluates is not None else [None] * n
        self.slots = [
            SeedSlot(
                seed,
                Path(d),
                MetricsRecorder(Path(d), "dqn", tensorboard=tensorboard, logger=logger),
                ev,
                task,
                pairs,
            )
            for seed, d, ev in zip(seeds, out_dirs, evaluates, strict=True)
        ]
        self.td: TensorDictBase | None = None
        self.steps = self.updates = 0
        self.episodes = torch.zeros(n, dtype=torch.long)
        self.ep_return = torch.zeros(n, self.b)
        self.ep_turns = torch.zeros(n, self.b, dtype=torch.long)
        self.windows: list[dict[str, list[float]]] = [
            {"return": [], "success": [], "turns": [], "loss": []} for _ in range(n)
        ]
        #: per seed: the (network, episodes) snapshots waiting for their evaluation
        self.pending: list[list[tuple[HelQNetwork, int]]] = [[] for _ in range(n)]

    # -- learning ---------------------------------------------------------------------------
    def update(self) -> torch.Tensor:
        """One update of every seed; returns each seed's loss ``(N,)``."""
        batch = self.rb.sample()
        losses = double_dqn_loss(self.net, self.target, batch, self.cfg.gamma, self.cfg.double_dqn)
        self.opt.zero_grad()
        losses.sum().backward()  # seeds share no parameter: each gets its own loss's gradient
        clip_grad_norm_per_seed(self.params, self.cfg.max_grad_norm)
        self.opt.step()
        self.updates += 1
        return losses.detach()

    def _eps(self) -> torch.Tensor:
        c = self.cfg
        frac = (self.episodes.double() / c.eps_decay_episodes).clamp(max=1.0)
        return c.eps_start + frac * (c.eps_end - c.eps_start)

    @torch.no_grad()
    def _act(self, td: TensorDictBase) -> TensorDictBase:
        obs = td.get("observation").view(self.n, self.b, -1)
        self.net.eval()
        q = self.net(obs)
        mask = td.get("action_mask").view(self.n, self.b, -1) if self.masked else None
        if mask is not None:
            q = q.masked_fill(~mask, torch.finfo(q.dtype).min)
        greedy = q.argmax(-1)
        # EGreedyModule's draws in its order: which rows explore, then their random actions
        explore = torch.rand(self.n, self.b) < self._eps().to(torch.float32)[:, None]
        if mask is None:
            random = torch.randint(self.net.n_actions, (self.n, self.b))
        else:  # uniform over the allowed actions
            random = torch.rand(q.shape).masked_fill(~mask, -1.0).argmax(-1)
        td.set("action", torch.where(explore, random, greedy).reshape(-1))
        return td

    def _store(self, out: TensorDictBase) -> None:
        nxt = out.get("next")
        items = {
            "observation": out.get("observation"),
            "action": out.get("action"),
            "next_observation": nxt.get("observation"),
            "next_reward": nxt.get("reward"),
            "next_terminated": nxt.get("terminated"),
        }
        if self.masked:
            items["next_action_mask"] = nxt.get("action_mask")
        self.rb.extend({k: v.reshape(self.n, self.b, *v.shape[1:]) for k, v in items.items()})

    # -- the loop ---------------------------------------------------------------------------
    def run(self) -> list[Path]:
        """Train until every seed has ``cfg.episodes`` episodes; returns each seed's best.pt.

        Seed ``i`` ends (final evaluation, ``final.pt``, curves) at the step its own count
        reaches ``cfg.episodes``, as its single run would; its rows go on stepping with the
        others, and nothing after that is written for it.
        """
        cfg, env = self.cfg, self.env
        if self.td is None:
            self.td = env.reset()
        t0, steps0 = time.perf_counter(), self.steps
        if cfg.eval_at_start and self.steps == 0:  # each seed's starting network (episode 0)
            for i in range(self.n):
                self._evaluate(i)
        bar = progress_bar(cfg.episodes * self.n, f"dqn x{self.n}", "episode")
        while not all(s.finished for s in self.slots):
            # -- 1. act; 2. step and store ----------------------------------------------------
            td = self._act(self.td)
            out, self.td = env.step_and_maybe_reset(td)
            self._store(out)
            self.steps += 1
            before = self.episodes.clone()
            self._count_episodes(out)
            bar.update(
                int(
                    self.episodes.clamp(max=cfg.episodes).sum()
                    - before.clamp(max=cfg.episodes).sum()
                )
            )
            # -- 3. learn (every seed at once) ----------------------------------------------
            self.net.train()
            if len(self.rb) >= cfg.learning_starts:
                for _ in range(cfg.updates_per_step):
                    losses = self.update().tolist()
                    for w, v in zip(self.windows, losses, strict=True):
                        w["loss"].append(v)
                    if self.updates % cfg.target_update_interval == 0:
                        self.target.load_state_dict(self.net.state_dict())
            self.net.eval()
            # -- 4. per seed: log, evaluate, end ------------------------------------------------
            for i, slot in enumerate(self.slots):
                if slot.finished:
                    continue
                now, was = int(self.episodes[i]), int(before[i])
                slot.episodes = now
                if now // cfg.log_every > was // cfg.log_every:
                    self._log_window(i, t0, steps0)
                if now // cfg.eval_every > was // cfg.eval_every:
                    self._evaluate(i)
                if now >= cfg.episodes:
                    self._finish(i)
        bar.close()
        self._flush(force=True)
        for slot in self.slots:
            slot.metrics.rows.sort(key=lambda r: r["step"])  # deferred evaluations in order
            slot.metrics.write_csv()
            slot.metrics.close()
        self._plot()
        return [s.out_dir / "best.pt" for s in self.slots]

    def _count_episodes(self, out: TensorDictBase) -> None:
        nxt = out.get("next")
        self.ep_return += nxt.get("reward").view(self.n, self.b)
        self.ep_turns += 1
        done = nxt.get("done").view(self.n, self.b)
        if not done.any():
            return
        success = nxt.get("terminated").view(self.n, self.b)
        for i in done.any(1).nonzero().flatten().tolist():
            d, w = done[i], self.windows[i]
            w["return"] += self.ep_return[i][d].tolist()
            w["turns"] += self.ep_turns[i][d].float().tolist()
            w["success"] += success[i][d].float().tolist()
        self.episodes += done.sum(1)
        self.ep_return[done] = 0.0
        self.ep_turns[done] = 0

    def _log_window(self, i: int, t0: float, steps0: int) -> None:
        w, slot = self.windows[i], self.slots[i]
        row = {
            **episode_window_means(w),
            "train/eps": float(self._eps()[i]),
            "train/updates": float(self.updates),
        }
        slot.metrics.log(slot.episodes, row)
        rate = (self.steps - steps0) * self.env.batch_size[0] / max(time.perf_counter() - t0, 1e-9)
        log.debug(
            "dqn seed %d episode %d/%d %s (%.0f moves/s, all seeds)",
            slot.seed,
            slot.episodes,
            self.cfg.episodes,
            fmt(row),
            rate,
        )
        for k in w:
            w[k] = []

    def _evaluate(self, i: int) -> None:
        """Snapshot seed ``i``'s network for an evaluation: at once with its own evaluator;
        with :class:`BatchedEvaluation` when every seed has one waiting (or at the end).
        Training does not read the result, so the deferral changes nothing but when."""
        self.pending[i].append((self.net.network(i), self.slots[i].episodes))
        self._flush(force=False)

    def _flush(self, force: bool) -> None:
        while True:
            ready = [i for i in range(self.n) if self.pending[i]]
            batched = self.batched_eval is not None
            if not ready or (batched and not force and len(ready) < self.n):
                return
            items = {i: self.pending[i].pop(0) for i in ready}
            results: dict[int, dict[str, float] | None] = {}
            if batched:
                assert self.batched_eval is not None
                # seeds with nothing waiting take a stand-in network; their result is dropped
                nets = [items.get(i, items[ready[0]])[0] for i in range(self.n)]
                every = self.batched_eval(nets, self.masked)
                results = {i: every[i] for i in ready}
            else:
                for i in ready:
                    ev = self.slots[i].evaluate
                    results[i] = ev(items[i][0]) if ev is not None else None
            for i in ready:
                self._keep(i, *items[i], results[i])

    def _keep(self, i: int, net: HelQNetwork, episodes: int, res: dict[str, float] | None):
        slot = self.slots[i]
        if res is not None:
            slot.metrics.log(episodes, res)
            slot.best = keep_best(replace(slot, net=net, episodes=episodes), res, "dqn")
        elif slot.best is None:  # no evaluator: best.pt is the first checkpoint
            save_qnet(slot.out_dir / "best.pt", net, self.pairs, self.task.name, stage="dqn")
            slot.best = -math.inf

    def _finish(self, i: int) -> None:
        slot = self.slots[i]
        self._evaluate(i)  # the final evaluation
        save_qnet(
            slot.out_dir / "final.pt",
            self.net.network(i),
            self.pairs,
            self.task.name,
            stage="dqn",
            episodes=slot.episodes,
            seed=slot.seed,
            seeds_batched=self.n,
        )
        slot.finished = True
        log.info("dqn seed %d: done at episode %d (step %d)", slot.seed, slot.episodes, self.steps)

    def _plot(self) -> Path:
        """``dqn_seeds.png`` in the folder above the seeds' (the paper's Fig. 4 panels, one
        line per seed; one figure, not N: a figure costs about a second to draw)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        panels = ["train/loss", "train/avg_reward", "eval/success_rate", "eval/avg_return"]
        fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 3.6), squeeze=False)
        for ax, key in zip(axes[0], panels, strict=True):
            for slot in self.slots:
                xs, ys = slot.metrics.column(key)
                if xs:
                    ax.plot(xs, ys, label=f"seed {slot.seed}", linewidth=1)
            ax.set_xlabel("episode")
            ax.set_title(key, fontsize=9)
        if self.n <= 8:
            axes[0][0].legend(fontsize=7)
        fig.suptitle(f"DQN training (paper Fig. 4), {self.n} seeds batched")
        fig.tight_layout()
        path = self.slots[0].out_dir.parent / "dqn_seeds.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=80))
        plt.close(fig)
        return path
