"""FindEnv throughput: moves per second with a random policy, batched vs one at a time.

For batch sizes 1, 64, 1024 and 8192 it runs the batched TorchRL env (error injection and the
precondition penalty on, the neural user simulator in the loop, auto-reset of finished
episodes) and, in the same process, a one-episode-at-a-time gymnasium loop of the same logic
(``findrl/Find-v0``). Prints the median over repeats, the time of a step and the ratio to the
one-at-a-time loop; then batch 8192 with a smaller simulator, hidden (64, 64), for comparison
(``--no-small`` skips it).

    python bench/env_throughput.py [--repeats 5] [--threads 2] [--no-small]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import time

import numpy as np
import torch

from findrl.corpus.source import CorpusConfig, build_corpus
from findrl.envs import EldOpening, FindEnvConfig
from findrl.envs.make import ErrorConfig, PreconditionConfig, build_env
from findrl.experiment.gym_env import FindGymEnv
from findrl.modules.user_simulator import UserSimulatorConfig
from findrl.policies import RandomPolicy
from findrl.task import load_task
from findrl.trainers import SimulatorTrainer


def batched_rate(env, steps: int) -> float:
    policy = RandomPolicy(env.base_env.n_pairs)
    td = env.reset()
    for _ in range(3):  # warm-up
        _, td = env.step_and_maybe_reset(policy(td))
    t0 = time.perf_counter()
    for _ in range(steps):
        _, td = env.step_and_maybe_reset(policy(td))
    return env.batch_size[0] * steps / (time.perf_counter() - t0)


def gym_rate(env: FindGymEnv, moves: int) -> float:
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(moves):
        _, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
        if term or trunc:
            env.reset()
    return moves / (time.perf_counter() - t0)


def make_env(task, sim, opening, batch: int):
    return build_env(
        task,
        sim,
        opening,
        FindEnvConfig(batch_size=batch),
        ErrorConfig(),
        PreconditionConfig(),
        seed=0,
    )


def report(label: str, env, batch: int, repeats: int, one: float) -> None:
    steps = max(20, min(300, 200_000 // batch))
    rate = statistics.median(batched_rate(env, steps) for _ in range(repeats))
    print(
        f"{label}: {rate:12,.0f} moves/s  ({rate / one:8.1f}x one at a time, "
        f"{batch / rate * 1e3:6.2f} ms a step)"
    )


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--no-small", action="store_true", help="skip the hidden (64, 64) line")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    task = load_task("find_study")
    trials = build_corpus(task, CorpusConfig())
    trainer = SimulatorTrainer(task, trials)
    trainer.fit()
    sim, opening = trainer.model, EldOpening.from_trials(trials, task)
    hidden = sim.cfg.hidden_sizes
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads, simulator hidden {hidden}, "
        f"random policy, error 0.25, precondition penalty; median of {args.repeats}"
    )
    gym = FindGymEnv(task, simulator=sim)
    one = statistics.median(gym_rate(gym, 400) for _ in range(args.repeats))
    print(f"gymnasium one episode at a time: {one:,.0f} moves/s")
    for batch in (1, 64, 1024, 8192):
        report(f"batch {batch:5d}", make_env(task, sim, opening, batch), batch, args.repeats, one)
    if not args.no_small:
        small = SimulatorTrainer(task, trials, UserSimulatorConfig(hidden_sizes=(64, 64)))
        small.fit()
        env = make_env(task, small.model, opening, 8192)
        report(" 8192, hidden (64, 64)", env, 8192, args.repeats, one)


if __name__ == "__main__":
    main()
