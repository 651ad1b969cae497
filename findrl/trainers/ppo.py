"""PpoTrainer: HEL's policy by proximal policy optimisation (TorchRL ``ClipPPOLoss`` + GAE).

A second algorithm beside DQN (:mod:`findrl.trainers.dqn`), on the same env, evaluation and
selection. The loop, top to bottom (one iteration = one collected batch):

1. **Collect**: TorchRL's ``Collector`` runs the stochastic policy (a categorical
   distribution over HEL's (DA, action) pairs; ``MaskedCategorical`` when the preconditions
   are a mask, so a masked pair is never drawn) for ``rollout_steps`` moves in every env of
   the batched FindEnv. Each batch starts from fresh episodes (``reset_at_each_iter``): no
   episode carries over from one batch to the next, so the resume state is the networks,
   the optimiser and the random streams; the episodes cut at a batch's end are bootstrapped
   from the value network (``rollout_steps`` >= the env's M turns, so every episode can end
   within a batch).
2. **Advantages**: GAE(γ, λ) from the value network.
3. **Learn**: ``epochs`` passes of shuffled minibatches of the batch through ``ClipPPOLoss``
   (clipped surrogate, value loss, entropy bonus), plus, for a warm start, a penalty
   ``β_t · KL(π_θ ‖ π_warm)`` toward the DAgger policy whose weight β_t decays linearly to 0
   over ``warm_kl_decay_episodes`` (see below).
4. **Evaluate** the greedy policy (argmax of the logits, what a checkpoint loads as) every
   ``eval_every`` episodes, and once before any update; keep ``best.pt`` by
   :func:`~findrl.evaluation.selection_score` (the same selection as DQN's), write the resume
   checkpoint ``ppo_state.pt``.

The warm start. The policy network *is* DAgger's network: its outputs were trained by
cross-entropy as logits of the expert's moves, and PPO reads them as the policy's logits, so
the starting policy is DAgger's (no rescaling, unlike DQN's soft-Q reading). The value network
starts cold, and its first advantages are noise; a clipped surrogate alone then walks the
policy away from DAgger's before the critic is any good. The KL penalty to the frozen warm
policy holds it near DAgger's while the critic learns, and its decay hands the policy over to
the return. A KL penalty rather than an entropy schedule: an entropy bonus pushes toward
*uniform* moves (away from DAgger's), only a divergence to the warm policy keeps it.

How long the KL should hold, and how sharp the start may be, were measured (find_study,
error 0.25, seed 0, 3,000 episodes, return of best.pt on 1,000 episodes; cold PPO -1.55):
decaying β over 1,500 episodes kept the policy within KL 0.05 of DAgger's for half the budget
(return -2.63); over 400, -1.97; DAgger's cross-entropy logits are sharp (entropy 0.47 nats),
so PPO samples little besides DAgger's moves and learns slower than from scratch.
``warm_temperature`` divides DAgger's logits once at the start (the greedy policy, and so
the first evaluation, unchanged; the KL's target is the softened policy): with decay 400,
T = 3 gave -1.88 and T = 5 -1.64, :class:`PpoConfig`'s defaults (decay 400, T 5; the unit tests
pin the older 1,500 and 1 in their own config).

Eligibility-aware training (``non_eligible_penalty``, off by default): the simulated ELD
answers some moves no person would make as if they were fine (a "No" to its request gets a
location), so the return alone rewards them. The option subtracts a penalty from the reward
of each move that a non-eligible rule past ``precondition`` flags
(:func:`~findrl.envs.eligibility.non_eligible_rule`, on the env's true state: shaping
may use what the simulator knows; the policy still sees only its observation). It shapes the
advantages only; the returns logged, evaluated and selected on are the env's.

The networks stay in eval mode (no dropout) throughout: dropout would make the new/old
probability ratio differ from 1 on the very data it was sampled with, which PPO's clip
assumes it does not.

Checkpoints (``best.pt``, ``final.pt``) are HEL Q-network checkpoints of the policy network
(:func:`~findrl.modules.qnet.save_qnet`): greedy = argmax of the logits, so
:func:`~findrl.modules.qnet.load_qnet`, ``python -m findrl.evaluate +policy=RUN/best.pt`` and
``findrl.interact`` load them as they load DQN's. Curves: ``ppo.csv``/``ppo.png``.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Categorical
from torchrl.envs import ExplorationType, TransformedEnv
from torchrl.modules import MLP, MaskedCategorical, ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from findrl.envs.eligibility import non_eligible_rule
from findrl.modules.qnet import HelQNetwork, save_qnet
from findrl.task import FindTask
from findrl.trainers.dqn import keep_best
from findrl.utils.atomic import atomic_write
from findrl.utils.metrics import MetricsRecorder, episode_window_means, fmt, window_mean

log = logging.getLogger(__name__)

Evaluate = Callable[[nn.Module], dict[str, float]]
STATE_FORMAT = "findrl.ppo_state/1"


@dataclass
class PpoConfig:
    """The ``agent.ppo`` config node."""

    #: The budget: finished training episodes (as DQN's ``agent.dqn.episodes``).
    episodes: int = 3000
    #: Moves per env per collected batch (a batch is env.batch_size × rollout_steps moves).
    rollout_steps: int = 32
    epochs: int = 10
    minibatch_size: int = 256
    lr: float = 1e-3
    gamma: float = 0.9
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    entropy_coeff: float = 0.01
    critic_coeff: float = 0.5
    max_grad_norm: float = 0.5
    normalize_advantage: bool = True
    #: The value network's hidden layers.
    value_hidden_sizes: tuple[int, ...] = (64, 64)
    #: Warm start: the weight of KL(π_θ ‖ π_warm) at the start, decaying linearly to 0.
    warm_kl_coeff: float = 1.0
    #: (seed 0, error 0.25, best.pt's return: 1500 and T 1: -2.63; 400 and T 1: -1.97; 400 and
    #: T 3: -1.88; 400 and T 5: -1.64; ppo_cold -1.55)
    warm_kl_decay_episodes: int = 400
    #: Warm start: DAgger's logits are divided by this before PPO starts (1: as trained). A
    #: temperature keeps DAgger's ranking of the moves (its greedy policy) but gives PPO's
    #: sampling the exploration cross-entropy training took away (see the module docstring).
    warm_temperature: float = 5.0
    #: Eligibility-aware training: a move that a non-eligible rule other than the
    #: precondition flags (:mod:`findrl.envs.eligibility`) is rewarded this much less in
    #: PPO's advantages (0: off). Reward shaping for the simulator's blind spots; see the
    #: module docstring. The logged and evaluated returns stay the env's.
    non_eligible_penalty: float = 0.0
    eval_every: int = 500
    log_every: int = 100

    def __post_init__(self) -> None:
        self.value_hidden_sizes = tuple(self.value_hidden_sizes)
        for name in (
            "episodes",
            "rollout_steps",
            "epochs",
            "minibatch_size",
            "warm_kl_decay_episodes",
            "eval_every",
            "log_every",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"agent.ppo.{name} = {getattr(self, name)!r}: expected >= 1")
        for name in ("gamma", "gae_lambda"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"agent.ppo.{name} = {getattr(self, name)!r}: expected [0, 1]")
        for name in ("lr", "clip_epsilon", "max_grad_norm", "warm_temperature"):
            if not getattr(self, name) > 0:
                raise ValueError(f"agent.ppo.{name} = {getattr(self, name)!r}: expected > 0")
        for name in ("entropy_coeff", "critic_coeff", "warm_kl_coeff", "non_eligible_penalty"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"agent.ppo.{name} = {getattr(self, name)!r}: expected >= 0")
        if not self.value_hidden_sizes or not all(
            isinstance(h, int) and h > 0 for h in self.value_hidden_sizes
        ):
            raise ValueError(
                f"agent.ppo.value_hidden_sizes = {self.value_hidden_sizes!r}: expected a "
                "non-empty list of positive integers"
            )


def make_policy(net: HelQNetwork, n_pairs: int, masked: bool) -> ProbabilisticActor:
    """The stochastic policy: ``net``'s outputs as the logits of a categorical over the pairs
    (masked by ``action_mask`` when ``masked``)."""
    logits = TensorDictModule(net, in_keys=["observation"], out_keys=["logits"])
    if masked:
        in_keys: Any = {"logits": "logits", "mask": "action_mask"}
        dist: type = MaskedCategorical
    else:
        in_keys, dist = ["logits"], torch.distributions.Categorical
    # a batched env with categorical actions: the actor takes the unbatched action spec
    return ProbabilisticActor(
        logits,
        in_keys=in_keys,
        out_keys=["action"],
        spec=Categorical(n_pairs),
        distribution_class=dist,
        return_log_prob=True,
    )


@torch.no_grad()
def soften_logits(net: HelQNetwork, temperature: float) -> HelQNetwork:
    """Divide ``net``'s outputs (logits) by ``temperature`` in place: its output layer's
    weights and bias; the argmax (the greedy policy) is unchanged."""
    if not temperature > 0:
        raise ValueError(f"agent.ppo.warm_temperature = {temperature!r}: expected > 0")
    last = next(m for m in reversed(list(net.modules())) if isinstance(m, nn.Linear))
    last.weight.div_(temperature)
    last.bias.div_(temperature)
    return net


def make_value(obs_dim: int, hidden_sizes: tuple[int, ...]) -> ValueOperator:
    """The value network: observation -> ``state_value``."""
    mlp = MLP(in_features=obs_dim, out_features=1, num_cells=list(hidden_sizes))
    return ValueOperator(mlp, in_keys=["observation"])


class PpoTrainer:
    """PPO of a HEL policy in FindEnv (see the module docstring).

    ``net`` is the policy network (its outputs are logits; DAgger's for a warm start);
    ``warm_start`` adds the decaying KL penalty toward ``net``'s starting policy.
    ``evaluate`` (a network -> an :meth:`~findrl.evaluation.EvalResult.to_dict`) runs before
    the first update and every ``eval_every`` episodes; ``best.pt`` keeps the network with the
    highest :func:`~findrl.evaluation.selection_score` of it (the first evaluation wins a tie).
    Without ``evaluate``, ``best.pt`` is the first checkpoint.
    """

    def __init__(
        self,
        env: TransformedEnv,
        net: HelQNetwork,
        cfg: PpoConfig,
        out_dir: str | Path,
        *,
        task: FindTask,
        pairs: list[tuple[str, str]],
        masked: bool,
        warm_start: bool,
        evaluate: Evaluate | None = None,
        tensorboard: bool = True,
        plot: bool = True,
    ) -> None:
        self.env, self.net, self.cfg = env, net.eval(), cfg
        self.out_dir, self.task, self.pairs = Path(out_dir), task, pairs
        self.masked, self.warm_start, self.evaluate = masked, warm_start, evaluate
        max_turns = env.base_env.cfg.max_turns
        if cfg.rollout_steps < max_turns:  # a batch starts fresh episodes (see the docstring)
            raise ValueError(
                f"agent.ppo.rollout_steps = {cfg.rollout_steps}: expected >= env.max_turns "
                f"({max_turns}); each batch starts new episodes, so a longer one never ends"
            )
        n = len(pairs)
        if warm_start and cfg.warm_temperature != 1.0:
            soften_logits(self.net, cfg.warm_temperature)
        self.policy = make_policy(self.net, n, masked)
        self.value = make_value(net.obs_dim, cfg.value_hidden_sizes).eval()
        # the warm policy the KL penalty pulls toward: a frozen copy of the starting network
        self.warm = copy.deepcopy(self.net).requires_grad_(False) if warm_start else None
        self.gae = GAE(
            gamma=cfg.gamma, lmbda=cfg.gae_lambda, value_network=self.value, average_gae=False
        )
        self.loss = ClipPPOLoss(
            self.policy,
            self.value,
            clip_epsilon=cfg.clip_epsilon,
            entropy_coeff=cfg.entropy_coeff,
            critic_coeff=cfg.critic_coeff,
            normalize_advantage=cfg.normalize_advantage,
            loss_critic_type="smooth_l1",
        )
        self.opt = torch.optim.Adam(self.loss.parameters(), lr=cfg.lr)
        B = env.batch_size[0]
        self.collector = Collector(
            env,
            self.policy,
            frames_per_batch=B * cfg.rollout_steps,
            total_frames=-1,
            reset_at_each_iter=True,
            auto_register_policy_transforms=False,
            exploration_type=ExplorationType.RANDOM,
        )
        self._batches: Iterator[TensorDictBase] | None = None
        self.metrics = MetricsRecorder(self.out_dir, "ppo", tensorboard=tensorboard, plot=plot)
        # the loop's state (all of it goes into the resume checkpoint)
        self.episodes = self.batches = self.updates = 0
        self.window: dict[str, list[float]] = {
            k: [] for k in ("return", "success", "turns", "loss", "kl_warm", "entropy")
        }
        self.evaluated = False  # the evaluation before any update is done
        self.best: float | None = None  # the best selection_score so far

    # -- learning ---------------------------------------------------------------------------
    def kl_weight(self) -> float:
        """β_t of the KL penalty to the warm policy: warm_kl_coeff, linearly to 0."""
        if self.warm is None:
            return 0.0
        frac = min(1.0, self.episodes / self.cfg.warm_kl_decay_episodes)
        return self.cfg.warm_kl_coeff * (1.0 - frac)

    def _log_probs(self, net: nn.Module, mb: TensorDictBase) -> torch.Tensor:
        logits = net(mb.get("observation"))
        if self.masked:  # masked pairs get probability 0 under both policies
            logits = logits.masked_fill(~mb.get("action_mask"), -1e9)
        return F.log_softmax(logits, -1)

    def update(self, mb: TensorDictBase) -> tuple[float, float, float]:
        """One gradient step on minibatch ``mb``: (loss, KL to the warm policy, entropy)."""
        out = self.loss(mb)
        loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
        kl = torch.zeros(())
        beta = self.kl_weight()
        if self.warm is not None:
            logp = self._log_probs(self.net, mb)
            with torch.no_grad():
                logq = self._log_probs(self.warm, mb)
            kl = (logp.exp() * (logp - logq)).sum(-1).mean()
            if beta > 0:
                loss = loss + beta * kl
        self.opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(self.loss.parameters(), self.cfg.max_grad_norm)
        self.opt.step()
        self.updates += 1
        return loss.item(), kl.item(), out["entropy"].item()

    def shape(self, batch: TensorDictBase) -> None:
        """Eligibility-aware training: ``non_eligible_penalty`` off the reward of every move of
        ``batch`` that a non-eligible rule past ``precondition`` flags (the env's own −Z
        already prices a broken precondition)."""
        pen = self.cfg.non_eligible_penalty
        if pen <= 0:
            return
        with torch.no_grad():
            action = batch.get("action")
            allowed = batch.get("action_mask").gather(-1, action.unsqueeze(-1)).squeeze(-1)
            hel_act = self.env.base_env.pairs_of_action()[action]
            rule = non_eligible_rule(batch.get("state"), hel_act, allowed, self.task)
            flagged = (rule > 1).to(batch.get(("next", "reward")).dtype).unsqueeze(-1)
            batch.set(("next", "reward"), batch.get(("next", "reward")) - pen * flagged)

    def learn(self, batch: TensorDictBase) -> None:
        """GAE on ``batch`` (B × T), then ``epochs`` passes of shuffled minibatches."""
        self.shape(batch)
        with torch.no_grad():
            self.gae(batch)
        flat = batch.reshape(-1)
        n, size = flat.shape[0], min(self.cfg.minibatch_size, flat.shape[0])
        for _ in range(self.cfg.epochs):
            order = torch.randperm(n)
            for start in range(0, n - size + 1, size):
                loss, kl, entropy = self.update(flat[order[start : start + size]])
                self.window["loss"].append(loss)
                self.window["kl_warm"].append(kl)
                self.window["entropy"].append(entropy)

    # -- the loop ---------------------------------------------------------------------------
    def run(self, stop_after_episodes: int | None = None) -> Path:
        """Train until ``cfg.episodes``; returns the best checkpoint's path.

        ``stop_after_episodes`` stops early at the first evaluation boundary past it (as an
        interruption would, after the resume checkpoint is written); used by tests.
        """
        cfg = self.cfg
        if not self.evaluated:  # the starting policy (DAgger's, for a warm start)
            self._evaluate_and_checkpoint()
            self.evaluated = True
        if self._batches is None:
            self._batches = iter(self.collector)
        t0, batches0 = time.perf_counter(), self.batches
        while self.episodes < cfg.episodes:
            # -- 1. collect ----------------------------------------------------------------
            batch = next(self._batches)
            self.batches += 1
            before = self.episodes
            self._count_episodes(batch)
            # -- 2.-3. advantages and learning ------------------------------------------------
            self.learn(batch)
            # -- 4. log, evaluate, checkpoint ---------------------------------------------------
            if self.episodes // cfg.log_every > before // cfg.log_every:
                self._log_window(t0, batches0)
            if self.episodes // cfg.eval_every > before // cfg.eval_every:
                self._evaluate_and_checkpoint()
                if stop_after_episodes is not None and self.episodes >= stop_after_episodes:
                    log.info("ppo: stopping at episode %d as asked", self.episodes)
                    return self.out_dir / "best.pt"
        self._evaluate_and_checkpoint()
        save_qnet(
            self.out_dir / "final.pt",
            self.net,
            self.pairs,
            self.task.name,
            stage="ppo",
            episodes=self.episodes,
        )
        self.metrics.write_csv()
        self.metrics.plot(
            [
                ["train/loss"],
                ["train/avg_reward", "eval/avg_return"],
                ["train/success_rate", "eval/success_rate"],
                ["train/kl_warm", "train/entropy"],
            ],
            xlabel="episode",
            title="PPO training",
        )
        self.metrics.close()
        return self.out_dir / "best.pt"

    def _count_episodes(self, batch: TensorDictBase) -> None:
        """The episodes that finished in ``batch``: their return, turns and success.

        A batch starts with fresh episodes, so an episode that finishes in it began in it:
        its return is the sum of the rewards since the row's previous episode ended."""
        nxt = batch.get("next")
        reward = nxt.get("reward").squeeze(-1)  # (B, T)
        done = nxt.get("done").squeeze(-1)
        success = nxt.get("terminated").squeeze(-1)
        B, T = done.shape
        ret = torch.zeros(B)
        turns = torch.zeros(B)
        for t in range(T):
            ret += reward[:, t]
            turns += 1
            d = done[:, t]
            if d.any():
                self.window["return"] += ret[d].tolist()
                self.window["turns"] += turns[d].tolist()
                self.window["success"] += success[d, t].float().tolist()
                self.episodes += int(d.sum())
                ret[d] = 0.0
                turns[d] = 0.0

    def _log_window(self, t0: float, batches0: int) -> None:
        w = self.window

        def mean(k: str) -> float:
            return window_mean(w[k])

        row = {
            **episode_window_means(w),
            "train/kl_warm": mean("kl_warm"),
            "train/entropy": mean("entropy"),
            "train/kl_weight": self.kl_weight(),
            "train/updates": float(self.updates),
        }
        self.metrics.log(self.episodes, row)
        moves = (self.batches - batches0) * self.env.batch_size[0] * self.cfg.rollout_steps
        rate = moves / max(time.perf_counter() - t0, 1e-9)
        log.info(
            "ppo episode %d/%d %s (%.0f moves/s)", self.episodes, self.cfg.episodes, fmt(row), rate
        )
        for k in w:
            w[k] = []

    def _evaluate_and_checkpoint(self) -> None:
        if self.evaluate is not None:
            res = self.evaluate(self.net)
            self.net.eval()
            self.metrics.log(self.episodes, res)
            self.best = keep_best(self, res, "ppo")
        elif self.best is None:
            save_qnet(self.out_dir / "best.pt", self.net, self.pairs, self.task.name, stage="ppo")
            self.best = -math.inf
        self.save_state(self.out_dir / "ppo_state.pt")
        self.metrics.write_csv()

    # -- resume -----------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        return {
            "format": STATE_FORMAT,
            "loss": self.loss.state_dict(),
            "opt": self.opt.state_dict(),
            "warm": None if self.warm is None else self.warm.state_dict(),
            "env_rng": self.env.base_env._rng.get_state(),
            "torch_rng": torch.get_rng_state(),
            "counters": [self.episodes, self.batches, self.updates],
            "window": {k: list(v) for k, v in self.window.items()},
            "evaluated": self.evaluated,
            "best_score": self.best,
            "metrics": self.metrics.state(),
        }

    def save_state(self, path: Path) -> Path:
        obj = self.state()
        return atomic_write(path, lambda f: torch.save(obj, f))

    def load_state(self, path: Path) -> None:
        try:
            st = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as e:
            raise ValueError(f"{path}: not a readable PPO resume checkpoint ({e})") from e
        if not isinstance(st, dict) or st.get("format") != STATE_FORMAT:
            raise ValueError(
                f"{path}: not a findrl PPO resume checkpoint (expected {STATE_FORMAT})"
            )
        if (st["warm"] is None) != (self.warm is None):
            raise ValueError(
                f"{path}: a PPO resume checkpoint of a "
                f"{'cold' if st['warm'] is None else 'warm'} start; this run is "
                f"{'warm' if self.warm is not None else 'cold'} (agent.warm_start)"
            )
        self.loss.load_state_dict(st["loss"])
        self.opt.load_state_dict(st["opt"])
        if self.warm is not None:
            self.warm.load_state_dict(st["warm"])
        # every batch starts from fresh episodes: the env's stream is all the env carries
        self.env.base_env._rng.set_state(st["env_rng"])
        torch.set_rng_state(st["torch_rng"])
        self.episodes, self.batches, self.updates = st["counters"]
        self.window = {k: list(v) for k, v in st["window"].items()}
        self.evaluated, self.best = st["evaluated"], st["best_score"]
        self.metrics.load_state(st["metrics"])
        log.info("ppo: resumed from %s at episode %d", path, self.episodes)
