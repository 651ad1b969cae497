"""``python -m findrl.train trainer.seeds=N``: N seeds of the DQN stage in one process.

The seeds share the first seed's corpus and user simulator (one :class:`Experiment` world);
DAgger warms each seed's network up one after the other; :class:`~findrl.trainers.multiseed.
MultiSeedDqnTrainer` trains all of them at once on one batched env, evaluated by
:class:`BatchedEvaluation`; each seed is then judged against the baselines on every
evaluation participant and written into ``<run folder>/seed_<s>/`` as a single run would be
(``python -m findrl.report <run folder>`` reads them as a multirun).
"""

from __future__ import annotations

import copy
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from torch import nn
from torchrl.envs import TransformedEnv

from findrl.config import group, logger_of
from findrl.envs.observation import observation_dim
from findrl.evaluation.runner import Episodes, EvalResult, evaluate_policy
from findrl.experiment.experiment import Experiment, eval_participants
from findrl.modules.qnet import HelQNetwork, load_qnet, logits_as_q_values
from findrl.policies import CorpusExpertPolicy, HbatnPolicy, RandomPolicy
from findrl.policies.actor import make_actor
from findrl.trainers.multiseed import (
    SEED_FOLDER,
    MultiSeedDqnTrainer,
    StackedGreedyPolicy,
    StackedQNetwork,
)

log = logging.getLogger(__name__)

__all__ = ["BatchedEvaluation", "run_multiseed", "seed_config"]


class BatchedEvaluation:
    """The periodic evaluation of N seeds in one env of N·``rows`` rows: ``episodes`` greedy
    episodes per seed, the first ``episodes`` of its rows in (episode number, row) order, as
    :func:`~findrl.evaluation.evaluate_policy` keeps them on a ``rows``-row env; one call of
    ``evaluate_policy`` for all seeds, then one :class:`~findrl.evaluation.EvalResult` each.

    The env's episodes are one seeded stream (``seed``) split over the seeds' rows, not the
    single run's evaluation env of each seed.
    """

    def __init__(
        self, env: TransformedEnv, n: int, episodes: int, max_turns: int, seed: int
    ) -> None:
        self.env, self.n, self.episodes, self.max_turns, self.seed = (
            env,
            n,
            episodes,
            max_turns,
            seed,
        )
        self.rows = env.batch_size[0] // n
        if self.rows * n != env.batch_size[0]:
            raise ValueError(f"evaluation env batch {env.batch_size[0]} is not N·rows (N = {n})")
        self.rounds = math.ceil(episodes / self.rows)

    def __call__(self, nets: Sequence[HelQNetwork], masked: bool) -> list[dict[str, float]]:
        """Each of the N networks (seed order) evaluated; its ``to_dict()`` measures."""
        policy = StackedGreedyPolicy(StackedQNetwork(nets), masked)
        total = self.n * self.rows
        res = evaluate_policy(
            self.env,
            policy,
            total * self.rounds,
            self.max_turns,
            seed=self.seed,
            n_resamples=0,
        )
        ep = res.episodes
        assert ep is not None
        out = []
        for i in range(self.n):
            idx = torch.tensor(
                [
                    e * total + i * self.rows + r
                    for e in range(self.rounds)
                    for r in range(self.rows)
                ]
            )[: self.episodes]
            sub = Episodes(
                success=ep.success[idx],
                turns=ep.turns[idx],
                returns=ep.returns[idx],
                violations=ep.violations[idx],
                non_eligible=ep.non_eligible[idx],
                misheard=ep.misheard[idx],
                agreement=ep.agreement[idx],
                references=ep.references,
            )
            out.append(EvalResult.from_episodes(sub, self.max_turns, self.seed, 0).to_dict())
        return out


def seed_config(cfg: DictConfig, seed: int) -> DictConfig:
    """``cfg`` for seed ``seed`` of a multi-seed run: ``seed`` set, the corpus's and the
    simulator's seeds pinned to the values the (shared) first seed's world was built with."""
    out = copy.deepcopy(cfg)
    resolved = OmegaConf.to_container(cfg, resolve=True)
    with_flag = OmegaConf.is_struct(out)
    OmegaConf.set_struct(out, False)
    out.seed = seed
    if "corpus" in out and "seed" in out.corpus:
        out.corpus.seed = resolved["corpus"]["seed"]
    if "simulator" in out and "seed" in out.simulator.get("trainer", {}):
        out.simulator.trainer.seed = resolved["simulator"]["trainer"]["seed"]
    OmegaConf.set_struct(out, with_flag)
    return out


def run_multiseed(cfg: DictConfig, out: Path) -> dict[str, Any]:
    """``python -m findrl.train trainer.seeds=N``: seeds ``seed .. seed+N-1``, each into
    ``out/seed_<s>/`` with the best.pt, final.pt, dqn.csv/png, results.md and results.json a
    single run writes (``python -m findrl.report out`` reads them as a multirun). Returns the
    first seed's results."""
    run_cfg = group(cfg, "trainer")
    n = run_cfg.seeds
    torch.set_num_threads(run_cfg.threads)
    seeds = [cfg.seed + i for i in range(n)]
    timings: dict[str, float] = {}
    t = time.perf_counter()
    torch.manual_seed(cfg.seed)
    world = Experiment.prepare(
        cfg, out
    )  # the first seed's corpus and simulator, shared by all seeds
    timings["corpus+simulator"] = time.perf_counter() - t
    agent, env_cfg = group(cfg, "agent"), group(cfg, "env")
    obs_dim = observation_dim(len(world.task.dialogue_acts))
    setups, nets = [], []
    t = time.perf_counter()
    for s in seeds:
        folder = out / SEED_FOLDER.format(seed=s)
        folder.mkdir(parents=True, exist_ok=True)
        setup = replace(world, cfg=seed_config(cfg, s), out=folder)
        torch.manual_seed(s)  # the initial weights, as the single run of seed s
        net = HelQNetwork(obs_dim, len(world.pairs), agent.network)
        if agent.warm_start:  # DAgger, one seed after the other (not batched)
            net = setup.warm_up(net, s * 1000 + 1)
            logits_as_q_values(net, agent.dqn.warm_q_scale, agent.dqn.warm_q_offset)
        setups.append(setup)
        nets.append(net)
    if agent.warm_start:
        timings["dagger (all seeds, one after the other)"] = time.perf_counter() - t
    t = time.perf_counter()
    env = world.env(env_cfg.batch_size * n, env_cfg.max_turns, cfg.seed * 1000 + 2)
    trainer = MultiSeedDqnTrainer(
        env,
        nets,
        agent.dqn,
        group(cfg, "buffer"),
        [st.out for st in setups],
        seeds=seeds,
        task=world.task,
        pairs=world.pairs,
        masked=world.masked,
        batched_eval=BatchedEvaluation(
            world.env(
                min(run_cfg.eval_episodes, 512) * n, run_cfg.eval_max_turns, cfg.seed * 1000 + 3
            ),
            n,
            run_cfg.eval_episodes,
            run_cfg.eval_max_turns,
            cfg.seed * 1000 + 3,
        ),
        tensorboard=run_cfg.tensorboard,
        logger=logger_of(cfg),
    )
    torch.manual_seed(cfg.seed * 1000 + 2)  # exploration, dropout, minibatches: all seeds
    bests = trainer.run()
    timings[f"dqn (all {n} seeds, batched)"] = time.perf_counter() - t
    first: dict[str, Any] | None = None
    for setup, s, best in zip(setups, seeds, bests, strict=True):
        t = time.perf_counter()
        net, _ = load_qnet(best, setup.pairs, setup.task.name, obs_dim)
        policies: dict[str, nn.Module] = {
            "dqn": make_actor(net.eval(), len(setup.pairs), setup.masked),
            "hbatn": HbatnPolicy(setup.task, setup.pairs),
            "expert": CorpusExpertPolicy(setup.expert_table, setup.task, setup.pairs),
            "random": RandomPolicy(len(setup.pairs), masked=setup.masked, seed=s),
        }
        cross = setup.cross_evaluate(policies, s + 3, eval_participants(setup.cfg))
        results = cross[setup.participant_name]
        setup.write_results(results, {**timings, "evaluation": time.perf_counter() - t}, cross)
        r = results["dqn"]
        log.info(
            "seed %d dqn: score %.2f, success %.3f, turns %.2f, return %.2f",
            s,
            r.score,
            r.success_rate,
            r.avg_turns,
            r.avg_return,
        )
        first = first if first is not None else results
    assert first is not None
    return first
