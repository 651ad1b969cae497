"""DqnTrainer: the paper's deep Q-learning stage (§4.3) with TorchRL's DQNLoss.

The loop, top to bottom (one iteration = one step of every env in the batch):

1. **Act**: the policy network picks HEL's (DA, action) pair, ε-greedy.
2. **Step** FindEnv (finished episodes reset themselves) and store the transitions in the
   replay buffer (FIFO storage: once full, the oldest transitions go, which is how the paper's
   catastrophic forgetting happens). Steps 1-2 are one batch of TorchRL's ``Collector``
   (``frames_per_batch`` = the env batch: one step of every env), extended into the buffer.
3. **Learn**, on one of two schedules:
   * ``paper``: every C finished episodes (C = 500) run a block of MSE updates on minibatches
     of the memory; every m·C episodes (m = 4) copy the policy network into the target.
   * ``online``: a few updates after every step; a hard target copy every N updates.
4. **Evaluate** the greedy policy every ``eval_every`` episodes; keep the best checkpoint (the
   paper keeps the policy from before forgetting sets in) and write a resume checkpoint.

Selection: ``best.pt`` is the evaluated policy with the highest
:func:`~findrl.evaluation.selection_score`: mean return − 1 × non-eligible moves per episode
(precondition violations included), on the evaluation's fixed seeded episodes; the first
evaluation wins a tie. Never success alone: a policy that always plays ``verify_o`` reaches 0.90
success with 27% precondition violations, and (success, −turns) would keep it.

Curves (the paper's Fig. 4): loss, average reward, success rate and average turns, as CSV,
PNG and TensorBoard. ``resume`` continues from the last resume checkpoint; a resumed seeded
run ends with exactly the policy an uninterrupted one does (every RNG state is saved).
"""

from __future__ import annotations

import enum
import functools
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Categorical, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers import RandomSampler, SamplerWithoutReplacement
from torchrl.envs import ExplorationType, TransformedEnv
from torchrl.modules import EGreedyModule
from torchrl.objectives import DQNLoss, HardUpdate

from findrl.modules.qnet import HelQNetwork, save_qnet
from findrl.policies.actor import make_actor
from findrl.task import FindTask
from findrl.trainers.dqn_analytic import AnalyticDqnUpdate, DropoutDraws
from findrl.trainers.dqn_compiled import CompiledDqnUpdate
from findrl.trainers.dqn_update import FusedDqnUpdate
from findrl.trainers.selection import selection_score
from findrl.utils.atomic import atomic_write
from findrl.utils.metrics import LoggerConfig, MetricsRecorder, episode_window_means, fmt
from findrl.utils.progress import progress_bar

log = logging.getLogger(__name__)

Evaluate = Callable[[nn.Module], dict[str, float]]
STATE_FORMAT = "findrl.dqn_state/1"


class Schedule(enum.StrEnum):
    paper = "paper"
    online = "online"


class UpdateImpl(enum.StrEnum):
    """How :meth:`DqnTrainer.update` runs TorchRL's DQNLoss (``agent.dqn.update``)."""

    #: ``rb.sample()`` and ``DQNLoss.forward`` on its tensordict (the reference; ~2 ms)
    torchrl = "torchrl"
    #: the same ops on the loss module's parameters and the storage's tensors, without
    #: tensordicts (findrl.trainers.dqn_update; bit-identical to ``torchrl`` on CPU)
    fused = "fused"
    #: ``fused``'s update without autograd: a hand-written backward pass for the
    #: Linear/ReLU/Dropout network, one flat gradient, fused Adam (findrl.trainers.dqn_analytic;
    #: the same random draws as ``fused``, equal to it up to float rounding)
    analytic = "analytic"
    #: ``analytic``'s update with everything but its random draws one ``torch.compile``'d
    #: graph (inductor, CPU; needs a C++ compiler; findrl.trainers.dqn_compiled): the same
    #: draws as ``analytic``, equal to it up to float rounding; compiles at the first update
    compiled = "compiled"


class BufferSampler(enum.StrEnum):
    uniform = "uniform"  # with replacement (TorchRL RandomSampler)
    without_replacement = "without_replacement"  # each stored transition once per pass


@dataclass
class BufferConfig:
    """The ``buffer`` config group: a FIFO memory of ``size`` transitions."""

    size: int = 50_000
    #: ``uniform`` | ``without_replacement``.
    sampler: BufferSampler = BufferSampler.uniform
    batch_size: int = 128

    def __post_init__(self) -> None:
        self.sampler = BufferSampler(self.sampler)
        for name in ("size", "batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"buffer.{name} = {getattr(self, name)!r}: expected >= 1")


@dataclass
class DqnConfig:
    """The ``agent.dqn`` config node."""

    episodes: int = 3000
    #: ``online`` (updates every env step) | ``paper`` (optimise every C episodes).
    schedule: Schedule = Schedule.online
    #: paper schedule: optimise every C episodes (``optimise_every``), copy to the target
    #: every m·C episodes (``target_every`` = m), ``updates_per_optimisation`` updates each
    optimise_every: int = 500
    target_every: int = 4
    updates_per_optimisation: int = 500
    #: online schedule: updates per env step (env.batch_size transitions), target copy every
    #: ``target_update_interval`` updates, none before ``learning_starts`` transitions
    updates_per_step: int = 4
    target_update_interval: int = 250
    learning_starts: int = 1000
    lr: float = 1e-3
    gamma: float = 0.9
    double_dqn: bool = True
    max_grad_norm: float = 10.0
    eps_start: float = 1.0
    eps_end: float = 0.02
    eps_decay_episodes: int = 1500
    #: A warm start reads DAgger's logits as Q = warm_q_scale·logit + warm_q_offset
    #: (see findrl.modules.qnet.logits_as_q_values).
    warm_q_scale: float = 0.1
    warm_q_offset: float = -5.0
    eval_every: int = 500
    #: Evaluate the starting network too (episode 0, before any update: a warm start's
    #: DAgger policy), as a candidate for best.pt like every other evaluation.
    eval_at_start: bool = False
    log_every: int = 100
    #: how an update runs TorchRL's DQNLoss: fused (plain tensors, ~2x faster; the default)
    #: or torchrl (its tensordict path); both give the same parameters bit for bit
    #: (findrl.trainers.dqn_update); analytic: fused's update with a hand-written backward
    #: pass and fused Adam, the same up to float rounding (findrl.trainers.dqn_analytic);
    #: compiled: analytic's update as one inductor graph (needs a C++ compiler; compiles at
    #: the first update, ~10-20 s; the same draws as analytic; findrl.trainers.dqn_compiled)
    update: UpdateImpl = UpdateImpl.fused
    #: how the analytic update draws its dropout masks: exact (bernoulli_, the numbers fused
    #: draws; the default) or packed (16 random bits per mask entry, one random_ per update:
    #: Bernoulli(p) up to p's 2^-16 quantisation, ~4x cheaper; a different seeded stream).
    #: packed needs update = analytic or compiled (findrl.trainers.dqn_analytic)
    dropout_draws: DropoutDraws = DropoutDraws.exact
    #: updates per call of the compiled update (update = compiled, uniform sampler): K
    #: minibatches and dropout draws drawn first, in the order K single updates draw them,
    #: then K updates in one graph (the same stream as 1; compiles a K-times larger graph).
    #: K must divide updates_per_step and target_update_interval (online schedule) or
    #: updates_per_optimisation (paper schedule)
    updates_per_call: int = 1

    def __post_init__(self) -> None:
        self.schedule = Schedule(self.schedule)
        for name, kind in (("update", UpdateImpl), ("dropout_draws", DropoutDraws)):
            try:
                setattr(self, name, kind(getattr(self, name)))
            except ValueError:
                raise ValueError(
                    f"agent.dqn.{name} = {getattr(self, name)!r}: expected one of "
                    f"{[u.value for u in kind]}"
                ) from None
        if self.dropout_draws is DropoutDraws.packed and self.update not in (
            UpdateImpl.analytic,
            UpdateImpl.compiled,
        ):
            raise ValueError(
                f"agent.dqn.dropout_draws = packed: needs agent.dqn.update = analytic or "
                f"compiled (given {self.update.value}, which draws its dropout masks with "
                "nn.Dropout)"
            )
        for name in (
            "episodes",
            "optimise_every",
            "target_every",
            "updates_per_optimisation",
            "updates_per_step",
            "target_update_interval",
            "eval_every",
            "log_every",
            "eps_decay_episodes",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"agent.dqn.{name} = {getattr(self, name)!r}: expected >= 1")
        k = self.updates_per_call
        if not isinstance(k, int) or isinstance(k, bool) or k < 1:
            raise ValueError(f"agent.dqn.updates_per_call = {k!r}: expected an integer >= 1")
        if k > 1:
            if self.update is not UpdateImpl.compiled:
                raise ValueError(
                    f"agent.dqn.updates_per_call = {k}: needs agent.dqn.update = compiled "
                    f"(given {self.update.value})"
                )
            names = (
                ("updates_per_step", "target_update_interval")
                if self.schedule is Schedule.online
                else ("updates_per_optimisation",)
            )
            for name in names:
                if getattr(self, name) % k:
                    raise ValueError(
                        f"agent.dqn.updates_per_call = {k}: must divide agent.dqn.{name} "
                        f"= {getattr(self, name)} (a block of updates runs whole)"
                    )
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"agent.dqn.gamma = {self.gamma!r}: expected [0, 1]")
        for name in ("lr", "max_grad_norm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"agent.dqn.{name} = {getattr(self, name)!r}: expected > 0")
        if self.learning_starts < 0:
            raise ValueError(f"agent.dqn.learning_starts = {self.learning_starts!r}: expected >= 0")
        if not 0.0 <= self.eps_end <= self.eps_start <= 1.0:
            raise ValueError(
                f"agent.dqn.eps_start/eps_end = {self.eps_start!r}/{self.eps_end!r}:"
                " expected 0 <= eps_end <= eps_start <= 1"
            )


def keep_best(trainer: Any, res: dict[str, float], stage: str) -> float:
    """The best selection score so far after evaluation ``res``; where ``res`` beats
    ``trainer.best`` (None: nothing kept yet), ``trainer.net`` is written to ``best.pt`` with
    the measures (shared by :class:`DqnTrainer` and :class:`~findrl.trainers.ppo.PpoTrainer`,
    which have ``net``, ``pairs``, ``task``, ``out_dir``, ``episodes`` and ``best``)."""
    score = selection_score(res)
    if trainer.best is not None and score <= trainer.best:
        return trainer.best
    save_qnet(
        trainer.out_dir / "best.pt",
        trainer.net,
        trainer.pairs,
        trainer.task.name,
        stage=stage,
        episodes=trainer.episodes,
        **{k.replace("/", "_"): v for k, v in res.items()},
    )
    log.info(
        "%s: new best (score %.3f) at episode %d: %s",
        stage,
        score,
        trainer.episodes,
        fmt(res),
    )
    return score


class DqnTrainer:
    """Deep Q-learning of a HEL policy in FindEnv (see the module docstring).

    ``evaluate`` (a network -> an :meth:`~findrl.evaluation.EvalResult.to_dict`) runs every
    ``eval_every`` episodes; ``best.pt`` keeps the network with the highest
    :func:`~findrl.evaluation.selection_score` of it (mean return − 1 × non-eligible moves per
    episode, precondition violations included; never success alone). Without ``evaluate``,
    ``best.pt`` is the first checkpoint.
    """

    def __init__(
        self,
        env: TransformedEnv,
        net: HelQNetwork,
        cfg: DqnConfig,
        buffer: BufferConfig,
        out_dir: str | Path,
        *,
        task: FindTask,
        pairs: list[tuple[str, str]],
        masked: bool,
        evaluate: Evaluate | None = None,
        tensorboard: bool = True,
        plot: bool = True,
        logger: LoggerConfig | None = None,
    ) -> None:
        self.env, self.net, self.cfg, self.buffer_cfg = env, net, cfg, buffer
        self.out_dir, self.task, self.pairs = Path(out_dir), task, pairs
        self.evaluate = evaluate
        self.masked = masked
        n = len(pairs)
        self.actor = make_actor(net, n, masked)
        self.explore = EGreedyModule(
            Categorical(n),
            eps_init=cfg.eps_start,
            eps_end=cfg.eps_end,
            action_mask_key="action_mask" if masked else None,
        )
        self.policy = TensorDictSequential(self.actor, self.explore)
        self.loss = DQNLoss(
            self.actor, loss_function="l2", delay_value=True, double_dqn=cfg.double_dqn
        )
        self.loss.make_value_estimator(gamma=cfg.gamma)
        self.target_copy = HardUpdate(self.loss, value_network_update_interval=1)
        # foreach (multi-tensor) Adam for the fused update: the same arithmetic in fewer calls;
        # the analytic update calls the fused kernel on this optimiser's state
        self.opt = torch.optim.Adam(
            self.loss.parameters(),
            lr=cfg.lr,
            foreach=cfg.update is UpdateImpl.fused,
            fused=True if cfg.update in (UpdateImpl.analytic, UpdateImpl.compiled) else None,
        )
        sampler = (
            RandomSampler()
            if buffer.sampler is BufferSampler.uniform
            else SamplerWithoutReplacement()
        )
        self.rb = TensorDictReplayBuffer(
            storage=LazyTensorStorage(buffer.size), sampler=sampler, batch_size=buffer.batch_size
        )
        self.keys = [
            "observation",
            "action",
            ("next", "observation"),
            ("next", "reward"),
            ("next", "done"),
            ("next", "terminated"),
        ]
        if masked:
            self.keys += ["action_mask", ("next", "action_mask")]
        # the update on plain tensors (fused or analytic); None: TorchRL's tensordict path
        self.fused: FusedDqnUpdate | None = None
        if cfg.update is not UpdateImpl.torchrl:
            impl: Callable[..., FusedDqnUpdate] = FusedDqnUpdate
            if cfg.update is UpdateImpl.analytic:
                impl = functools.partial(AnalyticDqnUpdate, dropout_draws=cfg.dropout_draws)
            elif cfg.update is UpdateImpl.compiled:
                impl = functools.partial(
                    CompiledDqnUpdate,
                    dropout_draws=cfg.dropout_draws,
                    updates_per_call=cfg.updates_per_call,
                )
            self.fused = impl(
                self.loss,
                net.net,
                self.rb,
                self.opt,
                batch_size=buffer.batch_size,
                max_grad_norm=cfg.max_grad_norm,
                masked=masked,
            )
        self.metrics = MetricsRecorder(
            self.out_dir, "dqn", tensorboard=tensorboard, logger=logger, plot=plot
        )
        B = env.batch_size[0]
        # the loop's state (all of it goes into the resume checkpoint)
        self.td: TensorDictBase | None = None
        self._rollouts: Collector | None = None  # the act/step collector (see _collector)
        self._collector_state: dict[str, Any] | None = None  # its counters, from a resume
        self.episodes = self.steps = self.updates = 0
        self.ep_return = torch.zeros(B)
        self.ep_turns = torch.zeros(B, dtype=torch.long)
        self.window: dict[str, list[float]] = {"return": [], "success": [], "turns": [], "loss": []}
        self.best: float | None = None  # the best selection_score so far

    # -- learning ---------------------------------------------------------------------------
    def update(self) -> float:
        """One minibatch update of the online network; returns its loss."""
        if self.fused is not None:
            loss = self.fused()
        else:
            batch = self.rb.sample()
            loss = self.loss(batch)["loss"]
            self.opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(self.loss.parameters(), self.cfg.max_grad_norm)
            self.opt.step()
        self.updates += 1
        return loss.item()

    def learn(self) -> list[float]:
        """``agent.dqn.updates_per_call`` updates (one :meth:`update` where that is 1);
        returns their losses."""
        k = self.cfg.updates_per_call
        if k == 1:
            return [self.update()]
        assert isinstance(self.fused, CompiledDqnUpdate)
        losses = self.fused.block().tolist()
        self.updates += k
        return losses

    def _eps(self) -> float:
        frac = min(1.0, self.episodes / self.cfg.eps_decay_episodes)
        return self.cfg.eps_start + frac * (self.cfg.eps_end - self.cfg.eps_start)

    # -- the loop ---------------------------------------------------------------------------
    def _collector(self) -> Collector:
        """TorchRL's :class:`Collector` of the act/step loop: the ε-greedy policy, one step of
        every env per batch (``frames_per_batch`` = the env batch), finished episodes reset by
        ``step_and_maybe_reset`` as before, under ``ExplorationType.RANDOM``.

        Built at the first :meth:`run`, where the hand-written loop reset the env: the
        collector's construction does that reset (the same env draws at the same point) and
        runs the policy once to find its output keys; torch's stream is put back after it, so
        that probe draws nothing the loop would see. After a resume (:attr:`td` restored by
        :meth:`load_state`) the env's stream is put back too and the collector carries on
        from the restored tensordict instead of its reset.
        """
        if self._rollouts is not None:
            return self._rollouts
        base = self.env.base_env
        torch_rng, env_rng = torch.get_rng_state(), base._rng.get_state()
        self.net.eval()
        self._rollouts = Collector(
            self.env,
            self.policy,
            frames_per_batch=self.env.batch_size[0],
            total_frames=-1,
            track_traj_ids=False,
            auto_register_policy_transforms=False,
            exploration_type=ExplorationType.RANDOM,
            # the batch is read (episode counts) and copied (replay buffer) before the next
            return_same_td=True,
        )
        torch.set_rng_state(torch_rng)
        if self.td is not None:  # resumed: the loop's tensordict, not a fresh reset
            base._rng.set_state(env_rng)
            self._rollouts._carrier = self.td
            if self._collector_state is not None:
                self._rollouts.load_state_dict(self._collector_state, strict=False)
        self.td = self._rollouts._carrier
        return self._rollouts

    def run(self, stop_after_episodes: int | None = None) -> Path:
        """Train until ``cfg.episodes``; returns the best checkpoint's path.

        ``stop_after_episodes`` stops early at the first evaluation boundary past it (as an
        interruption would, after the resume checkpoint is written); used by tests.
        """
        cfg = self.cfg
        collector = self._collector()
        t0, steps0 = time.perf_counter(), self.steps
        if cfg.eval_at_start and self.steps == 0:  # not again after a resume
            self._evaluate_and_checkpoint()
        bar = progress_bar(cfg.episodes, "dqn", "episode", initial=self.episodes)
        while self.episodes < cfg.episodes:
            # -- 1.-2. act (ε-greedy), step and store: one batch of the collector --------------
            self.explore.eps.fill_(self._eps())
            self.net.eval()
            out = collector.next()[:, 0]  # (B, 1): one step of every env
            self.td = collector._carrier  # the next step's input (what a resume restores)
            self.rb.extend(out.select(*self.keys))
            self.steps += 1
            before = self.episodes
            self._count_episodes(out)
            bar.update(self.episodes - before)
            # -- 3. learn ------------------------------------------------------------------
            self.net.train()
            if cfg.schedule is Schedule.paper:
                if self.episodes // cfg.optimise_every > before // cfg.optimise_every:
                    k = cfg.updates_per_call
                    losses = [
                        x for _ in range(cfg.updates_per_optimisation // k) for x in self.learn()
                    ]
                    self.window["loss"].append(sum(losses) / len(losses))
                period = cfg.optimise_every * cfg.target_every
                if self.episodes // period > before // period:
                    self.target_copy.step()
            elif len(self.rb) >= cfg.learning_starts:
                for _ in range(cfg.updates_per_step // cfg.updates_per_call):
                    self.window["loss"] += self.learn()
                    if self.updates % cfg.target_update_interval == 0:
                        self.target_copy.step()
            self.net.eval()
            # -- 4. log, evaluate, checkpoint ---------------------------------------------------
            if self.episodes // cfg.log_every > before // cfg.log_every:
                self._log_window(t0, steps0)
            if self.episodes // cfg.eval_every > before // cfg.eval_every:
                self._evaluate_and_checkpoint()
                if stop_after_episodes is not None and self.episodes >= stop_after_episodes:
                    log.info("dqn: stopping at episode %d as asked", self.episodes)
                    bar.close()
                    return self.out_dir / "best.pt"
        bar.close()
        self._evaluate_and_checkpoint()
        save_qnet(
            self.out_dir / "final.pt",
            self.net,
            self.pairs,
            self.task.name,
            stage="dqn",
            episodes=self.episodes,
        )
        self.metrics.write_csv()
        self.metrics.plot(
            [
                ["train/loss"],
                ["train/avg_reward"],
                ["train/success_rate", "eval/success_rate"],
                ["train/avg_turns", "eval/avg_turns"],
            ],
            xlabel="episode",
            title="DQN training (paper Fig. 4)",
        )
        self.metrics.close()
        return self.out_dir / "best.pt"

    def _count_episodes(self, out: TensorDictBase) -> None:
        nxt = out.get("next")
        self.ep_return += nxt.get("reward").squeeze(-1)
        self.ep_turns += 1
        done = nxt.get("done").squeeze(-1)
        if done.any():
            self.window["return"] += self.ep_return[done].tolist()
            self.window["turns"] += self.ep_turns[done].float().tolist()
            self.window["success"] += nxt.get("terminated").squeeze(-1)[done].float().tolist()
            self.episodes += int(done.sum())
            self.ep_return[done] = 0.0
            self.ep_turns[done] = 0

    def _log_window(self, t0: float, steps0: int) -> None:
        w = self.window
        row = {
            **episode_window_means(w),
            "train/eps": self._eps(),
            "train/updates": float(self.updates),
        }
        self.metrics.log(self.episodes, row)
        rate = (self.steps - steps0) * self.env.batch_size[0] / max(time.perf_counter() - t0, 1e-9)
        log.info(
            "dqn episode %d/%d %s (%.0f moves/s)", self.episodes, self.cfg.episodes, fmt(row), rate
        )
        for k in w:
            w[k] = []

    def _evaluate_and_checkpoint(self) -> None:
        if self.evaluate is not None:
            res = self.evaluate(self.net)
            self.metrics.log(self.episodes, res)
            self.best = keep_best(self, res, "dqn")
        elif self.best is None:
            save_qnet(self.out_dir / "best.pt", self.net, self.pairs, self.task.name, stage="dqn")
        self.save_state(self.out_dir / "dqn_state.pt")
        self.metrics.write_csv()

    # -- resume -----------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        base = self.env.base_env
        return {
            "format": STATE_FORMAT,
            "loss": self.loss.state_dict(),
            "opt": self.opt.state_dict(),
            "explore": self.explore.state_dict(),
            "rb": self.rb.state_dict(),
            "td": self.td.to_dict() if self.td is not None else None,
            # the collector's counters (its carried tensordict is "td"; env and policy
            # states are saved above)
            "collector": (
                {"frames": self._rollouts._frames, "iter": self._rollouts._iter}
                if self._rollouts is not None
                else None
            ),
            "env_rng": base._rng.get_state(),
            "torch_rng": torch.get_rng_state(),
            "counters": [self.episodes, self.steps, self.updates],
            "ep_return": self.ep_return.clone(),
            "ep_turns": self.ep_turns.clone(),
            "window": {k: list(v) for k, v in self.window.items()},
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
            raise ValueError(f"{path}: not a readable DQN resume checkpoint ({e})") from e
        if not isinstance(st, dict) or st.get("format") != STATE_FORMAT:
            raise ValueError(
                f"{path}: not a findrl DQN resume checkpoint (expected {STATE_FORMAT})"
            )
        self.loss.load_state_dict(st["loss"])
        self.opt.load_state_dict(st["opt"])
        self.explore.load_state_dict(st["explore"])
        self.rb.load_state_dict(st["rb"])
        B = self.env.batch_size
        if st["td"] is not None:
            self.td = TensorDict(st["td"], batch_size=B)
        self._collector_state = st.get("collector")
        self._rollouts = None  # rebuilt by run() around the restored tensordict
        self.env.base_env._rng.set_state(st["env_rng"])
        torch.set_rng_state(st["torch_rng"])
        self.episodes, self.steps, self.updates = st["counters"]
        self.ep_return, self.ep_turns = st["ep_return"], st["ep_turns"]
        self.window = {k: list(v) for k, v in st["window"].items()}
        if "best_score" not in st:  # a state written before selection by score
            raise ValueError(
                f"{path}: a DQN resume checkpoint that selected best.pt by (success, -turns); "
                "this version selects by selection_score, so it cannot continue that run"
            )
        self.best = st["best_score"]
        self.metrics.load_state(st["metrics"])
        log.info("dqn: resumed from %s at episode %d", path, self.episodes)
