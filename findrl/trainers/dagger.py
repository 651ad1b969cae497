"""DaggerTrainer: the paper's warm-up (§4.2) by DAgger (Ross et al., 2011).

Each iteration *i* of N:

1. **Run** the current mixture policy in FindEnv: at every move HEL follows the corpus expert
   with probability β_i and the learner (the Q-network's argmax) otherwise. β follows DAgger's
   schedule β_i = p^(i-1), so iteration 1 is the expert's own roll-outs (β_1 = 1).
   This is one batch of TorchRL's ``Collector`` running
   :class:`~findrl.policies.mixture.MixturePolicy` (the "DAgger collector"): ``max_turns``
   steps of the batched env from a reset; each row's first episode is kept.
2. **Record** the expert's action at every state visited, without executing it (the
   mixture writes it as ``expert_action``).
3. **Aggregate** the new (observation, expert action) pairs with everything collected before
   (and, at the start, the corpus' own HEL moves: the paper's roll-outs of the human data).
4. **Retrain** the network by cross-entropy on the aggregate (its outputs read as logits).

The weights are saved after every iteration, with everything the loop carries (the aggregate,
the optimiser, the random streams) in ``dagger_state.pt``: :meth:`DaggerTrainer.load_state`
continues an interrupted warm-up exactly where it stopped. The paper's choice (iteration 10, "a good
mid-point where the loss is not minimised and the success rate is not maximised yet") is
copied to ``warmup.pt`` to initialise DQN. Curves: training loss, success rate and average turns
per iteration (the paper's Fig. 3), as CSV and PNG.
"""

from __future__ import annotations

import logging
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import EnvBase, ExplorationType

from findrl.corpus.expert_table import ExpertTable
from findrl.envs.observation import encode_observation
from findrl.modules.qnet import HelQNetwork, save_qnet
from findrl.policies.actor import make_actor
from findrl.policies.mixture import MixturePolicy
from findrl.policies.scripted import CorpusExpertPolicy
from findrl.task import FindTask, HelAction, typical_pairs
from findrl.utils.atomic import atomic_write
from findrl.utils.metrics import LoggerConfig, MetricsRecorder, fmt
from findrl.utils.progress import progress_iter

log = logging.getLogger(__name__)

Evaluate = Callable[[nn.Module], dict[str, float]]

STATE_FORMAT = "findrl.dagger_state/1"


@dataclass
class DaggerConfig:
    """The ``agent.dagger`` config node (paper: N = 25, M = 25, warm-up at 10)."""

    #: N, the DAgger iterations.
    iterations: int = 25
    #: Episodes run (in parallel) per iteration; the paper ran one.
    episodes_per_iteration: int = 16
    #: M for DAgger: the turns of a roll-out.
    max_turns: int = 25
    #: β_i = beta_decay^(i-1) (DAgger's exponentially decaying mixture).
    beta_decay: float = 0.5
    #: Retraining per iteration: ``epochs`` full passes over the aggregate (the paper's
    #: re-fit; its cost grows with the aggregate), unless ``steps_per_iteration`` > 0.
    epochs: int = 10
    #: > 0: instead of ``epochs``, exactly this many minibatch steps per iteration, whatever
    #: the aggregate's size (minibatches of successive random permutations of it); 0: epochs.
    steps_per_iteration: int = 0
    batch_size: int = 64
    lr: float = 1e-3
    #: The paper's warm-up checkpoint: the iteration whose policy warm-starts DQN (or PPO).
    warmup_iteration: int = 10
    #: Start the aggregate with the corpus' HEL moves.
    corpus_data: bool = True

    def __post_init__(self) -> None:
        for name in ("iterations", "episodes_per_iteration", "max_turns", "epochs", "batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"agent.dagger.{name} = {getattr(self, name)!r}: expected >= 1")
        if self.steps_per_iteration < 0:
            raise ValueError(
                f"agent.dagger.steps_per_iteration = {self.steps_per_iteration!r}: expected >= 0 "
                "(0: agent.dagger.epochs full passes)"
            )
        if not 1 <= self.warmup_iteration <= self.iterations:
            raise ValueError(
                f"agent.dagger.warmup_iteration = {self.warmup_iteration!r}: "
                f"expected 1..{self.iterations} (agent.dagger.iterations)"
            )
        if not 0.0 <= self.beta_decay <= 1.0:
            raise ValueError(f"agent.dagger.beta_decay = {self.beta_decay!r}: expected [0, 1]")
        if not self.lr > 0:
            raise ValueError(f"agent.dagger.lr = {self.lr!r}: expected > 0")


def corpus_examples(
    table: ExpertTable, task: FindTask, pairs: list[tuple[str, str]]
) -> tuple[torch.Tensor, torch.Tensor]:
    """The corpus' HEL moves as (observation, pair index) examples, one per move."""
    first_pair = typical_pairs(pairs)
    ctx, labels = [], []
    for (da, ea, ot, l, o), counts in sorted(table.counts.items()):
        if da < 0 or ea < 0:
            continue  # the source marks the ELD move unknown
        for a, n in sorted(counts.items()):
            name = HelAction(a).name
            if name in first_pair:
                ctx += [(da, ea, ot, l, o)] * n
                labels += [first_pair[name]] * n
    if not ctx:
        return torch.zeros(0, 0), torch.zeros(0, dtype=torch.long)
    c = torch.tensor(ctx, dtype=torch.long)
    obs = encode_observation(c[:, 2:5], c[:, 1], c[:, 0], len(task.dialogue_acts))
    return obs, torch.tensor(labels, dtype=torch.long)


class DaggerTrainer:
    """Warm-up of a :class:`HelQNetwork` from the corpus expert (see the module docstring)."""

    def __init__(
        self,
        env: EnvBase,
        net: HelQNetwork,
        expert: CorpusExpertPolicy,
        cfg: DaggerConfig,
        out_dir: str | Path,
        *,
        task: FindTask,
        pairs: list[tuple[str, str]],
        initial: tuple[torch.Tensor, torch.Tensor] | None = None,
        evaluate: Evaluate | None = None,
        seed: int = 0,
        logger: LoggerConfig | None = None,
        plot: bool = True,
    ) -> None:
        self.env, self.net, self.expert, self.cfg = env, net, expert, cfg
        self.out_dir = Path(out_dir)
        self.task, self.pairs, self.evaluate = task, pairs, evaluate
        self.gen = torch.Generator().manual_seed(seed)
        self.seed = seed
        self.iteration = 0  # iterations done
        self.data_obs: list[torch.Tensor] = []
        self.data_act: list[torch.Tensor] = []
        if initial is not None and initial[0].numel():
            self.data_obs.append(initial[0])
            self.data_act.append(initial[1])
        self.opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
        self.metrics = MetricsRecorder(self.out_dir, "dagger", logger=logger, plot=plot)
        self.checkpoints: list[Path] = []
        self._rollouts: Collector | None = None  # the DAgger collector (see _collector)
        self.mixture: MixturePolicy | None = None

    def _collector(self) -> Collector:
        """The DAgger collector: TorchRL's :class:`Collector` over the batched env with the
        β-:class:`~findrl.policies.mixture.MixturePolicy`; one batch = one roll-out of
        ``max_turns`` steps from a fresh reset (``reset_at_each_iter``).

        Built at the first roll-out. Its construction resets the env and runs the policy once
        (to find the policy's output keys); the random streams (the mixture's, torch's, the
        env's) are put back as they were, so it draws nothing a roll-out would see. It carries
        nothing from one roll-out to the next (each starts with a reset), so the resume state
        needs nothing of it.
        """
        if self._rollouts is None:
            base = getattr(self.env, "base_env", self.env)
            gen, env_rng = self.gen.get_state(), base._rng.get_state()
            torch_rng = torch.get_rng_state()
            learner = make_actor(self.net, len(self.pairs), masked=False)
            self.mixture = MixturePolicy(self.expert, learner, 1.0, self.gen)
            self.net.eval()
            self._rollouts = Collector(
                self.env,
                self.mixture,
                frames_per_batch=self.env.batch_size[0] * self.cfg.max_turns,
                total_frames=-1,
                reset_at_each_iter=True,
                track_traj_ids=False,
                auto_register_policy_transforms=False,
                exploration_type=ExplorationType.DETERMINISTIC,
                return_same_td=True,  # the roll-out copies what it keeps
            )
            self.gen.set_state(gen)
            torch.set_rng_state(torch_rng)
            base._rng.set_state(env_rng)
        return self._rollouts

    @torch.no_grad()
    def rollout(self, beta: float) -> dict[str, float]:
        """One episode per env under the β-mixture; the expert's labels are aggregated.

        The collector's batch is (B, max_turns) from a reset; a row's first episode is its
        steps up to and including its first ``done`` (the collector resets finished rows and
        goes on: what follows is another episode, not used). The aggregate gets, step by step,
        the (observation, expert action) of the rows still in their first episode.
        """
        collector = self._collector()
        self.mixture.beta = beta
        self.net.eval()
        batch = collector.next()
        done = batch.get(("next", "done")).squeeze(-1)  # (B, T)
        # alive[b, t]: row b is still in its first episode at step t (no done before t)
        alive = (done.long().cumsum(1) - done.long()) == 0
        # time-major, as the aggregate was built step by step
        alive_t = alive.transpose(0, 1)
        # (boolean indexing copies: the collector reuses its batch)
        self.data_obs.append(batch.get("observation").transpose(0, 1)[alive_t])
        self.data_act.append(batch.get("expert_action").transpose(0, 1)[alive_t])
        terminated = batch.get(("next", "terminated")).squeeze(-1)
        return {
            "warmup/success_rate": (alive & terminated).any(1).float().mean().item(),
            "warmup/avg_turns": alive.sum(1).float().mean().item(),
        }

    def fit_aggregate(self) -> float:
        """Cross-entropy on the aggregate: ``epochs`` full passes (returns the last epoch's
        mean loss) or, with ``steps_per_iteration`` > 0, that many minibatch steps over
        successive random permutations of it (returns their mean loss)."""
        x, y = torch.cat(self.data_obs), torch.cat(self.data_act)
        n, bs = x.shape[0], self.cfg.batch_size
        self.net.train()
        loss_fn = nn.CrossEntropyLoss()

        def step(idx: torch.Tensor) -> float:
            loss = loss_fn(self.net(x[idx]), y[idx])
            self.opt.zero_grad()
            loss.backward()
            self.opt.step()
            return loss.item() * idx.numel()

        result = 0.0
        if self.cfg.steps_per_iteration > 0:
            total, seen, perm, at = 0.0, 0, torch.randperm(n, generator=self.gen), 0
            for _ in range(self.cfg.steps_per_iteration):
                if at >= n:
                    perm, at = torch.randperm(n, generator=self.gen), 0
                idx = perm[at : at + bs]
                at += bs
                total += step(idx)
                seen += idx.numel()
            result = total / seen
        else:
            for _ in range(self.cfg.epochs):
                perm = torch.randperm(n, generator=self.gen)
                total = sum(step(perm[i : i + bs]) for i in range(0, n, bs))
                result = total / n
        self.net.eval()
        return result

    def run(self) -> Path:
        """All iterations (from the one after :attr:`iteration`, after a resume); returns the
        warm-up checkpoint's path."""
        cfg = self.cfg
        ck_dir = self.out_dir / "dagger"
        t0 = time.perf_counter()
        if self.iteration == 0:
            # dropout draws from torch's global stream: seeded here, the warm-up does not
            # depend on what ran before it in the process (a simulator trained or loaded)
            torch.manual_seed(self.seed)
        iterations = range(self.iteration + 1, cfg.iterations + 1)
        for i in progress_iter(
            iterations, "dagger", "it", total=cfg.iterations, initial=self.iteration
        ):
            # -- 1-2. run the mixture, record the expert ------------------------------------
            beta = cfg.beta_decay ** (i - 1)
            row = self.rollout(beta)
            # -- 3-4. aggregate and retrain -------------------------------------------------
            row["warmup/loss"] = self.fit_aggregate()
            row["warmup/beta"] = beta
            row["warmup/dataset_size"] = float(sum(t.shape[0] for t in self.data_act))
            if self.evaluate is not None:
                row.update(
                    {
                        k.replace("eval/", "warmup/eval_"): v
                        for k, v in self.evaluate(self.net).items()
                    }
                )
            self.metrics.log(i, row)
            path = save_qnet(
                ck_dir / f"iter_{i:02d}.pt",
                self.net,
                self.pairs,
                self.task.name,
                stage="dagger",
                iteration=i,
            )
            self.checkpoints.append(path)
            if i == cfg.warmup_iteration:
                shutil.copyfile(path, self.out_dir / "warmup.pt")
            self.iteration = i
            self.save_state(self.out_dir / "dagger_state.pt")
            log.info(
                "dagger iteration %d/%d %s (%.1f s)",
                i,
                cfg.iterations,
                fmt(row),
                time.perf_counter() - t0,
            )
        self.metrics.write_csv()
        self.metrics.plot(
            [
                ["warmup/loss"],
                ["warmup/success_rate", "warmup/eval_success_rate"],
                ["warmup/avg_turns", "warmup/eval_avg_turns"],
            ],
            xlabel="DAgger iteration",
            title="DAgger warm-up (paper Fig. 3)",
        )
        self.metrics.close()
        return self.out_dir / "warmup.pt"

    # -- resume -----------------------------------------------------------------------------
    def state(self) -> dict[str, object]:
        """Everything the loop carries from one iteration to the next."""
        base = getattr(self.env, "base_env", self.env)
        return {
            "format": STATE_FORMAT,
            "iteration": self.iteration,
            "net": {k: v.detach().clone() for k, v in self.net.state_dict().items()},
            "opt": self.opt.state_dict(),
            "gen": self.gen.get_state(),
            "torch_rng": torch.get_rng_state(),
            "env_rng": base._rng.get_state(),
            "data_obs": torch.cat(self.data_obs) if self.data_obs else torch.zeros(0),
            "data_act": torch.cat(self.data_act) if self.data_act else torch.zeros(0),
            "metrics": self.metrics.state(),
            "checkpoints": [str(p) for p in self.checkpoints],
        }

    def save_state(self, path: Path) -> Path:
        obj = self.state()
        return atomic_write(path, lambda f: torch.save(obj, f))

    def load_state(self, path: Path) -> None:
        """Continue from ``path`` (written by :meth:`save_state` after an iteration).

        Raises:
            ValueError: the file is not a DAgger resume checkpoint of this configuration.
        """
        try:
            st = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as e:
            raise ValueError(f"{path}: not a readable DAgger resume checkpoint ({e})") from None
        if not isinstance(st, dict) or st.get("format") != STATE_FORMAT:
            raise ValueError(f"{path}: not a findrl DAgger resume checkpoint ({STATE_FORMAT})")
        if not 0 <= st["iteration"] <= self.cfg.iterations:
            raise ValueError(
                f"{path}: iteration {st['iteration']} of agent.dagger.iterations = "
                f"{self.cfg.iterations}"
            )
        self.net.load_state_dict(st["net"])
        self.opt.load_state_dict(st["opt"])
        self.gen.set_state(st["gen"])
        torch.set_rng_state(st["torch_rng"])
        getattr(self.env, "base_env", self.env)._rng.set_state(st["env_rng"])
        # the aggregate as one block: torch.cat of it is the same tensor as of its parts
        self.data_obs = [st["data_obs"]] if st["data_obs"].numel() else []
        self.data_act = [st["data_act"]] if st["data_act"].numel() else []
        self.metrics.load_state(st["metrics"])
        self.checkpoints = [Path(p) for p in st["checkpoints"]]
        self.iteration = st["iteration"]
        log.info("dagger: resumed after iteration %d from %s", self.iteration, path)
