"""Many seeds at once: wall time of the DQN stage for 1 seed (the single run's DqnTrainer) and
for N seeds in one process (findrl.trainers.multiseed.MultiSeedDqnTrainer), and the ratio.

Both run the default DQN config (online schedule, 64 envs per seed, 4 updates per step, batch
128) for ``--episodes`` episodes per seed, with the single run's periodic evaluation (1,000
greedy episodes every 500, on a 512-row env, per seed). Repeats alternate the two so that load
on a shared machine falls on both; the medians and their ratio are printed, and the time the
evaluations took inside each.

    python bench/multiseed.py [--seeds 16] [--episodes 1000] [--repeats 3] [--threads 1]
                              [--eval batched|per_seed]

``--eval batched`` (the default, what ``trainer.seeds=N`` runs): the N seeds' evaluations in one
env of N·512 rows (:class:`~findrl.trainers.multiseed.BatchedEvaluation`); ``per_seed``: the
single run's evaluator once per seed.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import tempfile
import time
from pathlib import Path

import torch

from findrl.corpus.source import CorpusConfig, build_corpus
from findrl.envs import EldOpening, FindEnvConfig
from findrl.envs.make import ErrorConfig, PreconditionConfig, build_env
from findrl.evaluation import evaluate_policy
from findrl.experiment.multiseed import BatchedEvaluation
from findrl.modules.qnet import HelQNetwork
from findrl.task import load_task
from findrl.trainers import SimulatorTrainer
from findrl.trainers.dqn import BufferConfig, DqnConfig, DqnTrainer, make_actor
from findrl.trainers.multiseed import MultiSeedDqnTrainer


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", type=int, default=16)
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--eval", choices=["batched", "per_seed"], default="batched")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    torch.manual_seed(0)
    task = load_task("find_study")
    trials = build_corpus(task, CorpusConfig())
    st = SimulatorTrainer(task, trials)
    st.fit()
    opening = EldOpening.from_trials(trials, task)
    pairs = list(task.hel_pairs)

    def env(rows: int, seed: int):
        return build_env(
            task,
            st.model,
            opening,
            FindEnvConfig(batch_size=rows),
            ErrorConfig(),
            PreconditionConfig(),
            seed=seed,
        )

    eval_time = [0.0]

    def evaluator(seed: int):
        e = env(512, seed)

        def evaluate(net):
            t = time.perf_counter()
            actor = make_actor(net.eval(), len(pairs), False)
            res = evaluate_policy(e, actor, 1000, 20, seed=seed, n_resamples=0).to_dict()
            eval_time[0] += time.perf_counter() - t
            return res

        return evaluate

    cfg = DqnConfig(episodes=args.episodes)
    obs_dim = env(1, 0).base_env.obs_dim

    def net(seed: int) -> HelQNetwork:
        torch.manual_seed(seed)
        return HelQNetwork(obs_dim, len(pairs))

    def single() -> tuple[float, float]:
        with tempfile.TemporaryDirectory() as out:
            tr = DqnTrainer(
                env(64, 2),
                net(0),
                cfg,
                BufferConfig(),
                out,
                task=task,
                pairs=pairs,
                masked=False,
                evaluate=evaluator(3),
                tensorboard=False,
            )
            eval_time[0] = 0.0
            torch.manual_seed(2)
            t = time.perf_counter()
            tr.run()
            return time.perf_counter() - t, eval_time[0]

    def multi(n: int) -> tuple[float, float]:
        with tempfile.TemporaryDirectory() as out:
            seeds = list(range(n))
            batched = None
            if args.eval == "batched":
                be = BatchedEvaluation(env(512 * n, 3), n, 1000, 20, seed=3)

                def batched(nets, masked):
                    t = time.perf_counter()
                    res = be(nets, masked)
                    eval_time[0] += time.perf_counter() - t
                    return res

            tr = MultiSeedDqnTrainer(
                env(64 * n, 2),
                [net(s) for s in seeds],
                cfg,
                BufferConfig(),
                [Path(out) / str(s) for s in seeds],
                seeds=seeds,
                task=task,
                pairs=pairs,
                masked=False,
                evaluates=None if batched else [evaluator(s * 1000 + 3) for s in seeds],
                batched_eval=batched,
                tensorboard=False,
            )
            eval_time[0] = 0.0
            torch.manual_seed(2)
            t = time.perf_counter()
            tr.run()
            return time.perf_counter() - t, eval_time[0]

    runs: dict[str, list[tuple[float, float]]] = {"1 seed (DqnTrainer)": [], "N": []}
    label = f"{args.seeds} seeds (MultiSeedDqnTrainer)"
    for _ in range(args.repeats):
        runs["1 seed (DqnTrainer)"].append(single())
        runs["N"].append(multi(args.seeds))
    runs[label] = runs.pop("N")
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} thread(s); DQN stage, "
        f"{args.episodes} episodes per seed, 64 envs per seed, evaluation 1,000 episodes every "
        f"500 per seed ({args.eval}); median of {args.repeats} (alternating)"
    )
    med = {}
    for name, vals in runs.items():
        wall = statistics.median(v[0] for v in vals)
        ev = statistics.median(v[1] for v in vals)
        med[name] = wall
        print(
            f"{name:34s} wall {wall:7.1f} s (runs {', '.join(f'{v[0]:.1f}' for v in vals)}), "
            f"of which evaluation {ev:.1f} s"
        )
    one, many = med["1 seed (DqnTrainer)"], med[label]
    print(f"ratio {args.seeds} seeds / 1 seed: {many / one:.2f} (target < 3)")
    print(f"per seed: {many / args.seeds:.2f} s vs {one:.2f} s ({one * args.seeds / many:.1f}x)")


if __name__ == "__main__":
    main()
