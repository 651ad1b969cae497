"""FindEnv throughput with a persona answering (findrl.participants) vs the neural simulator.

At each batch size (default 1024 and 8192) it runs the batched TorchRL env (error injection and
the precondition penalty on, auto-reset of finished episodes, a random policy) once with the
neural user simulator and once per persona, in the same process, and prints the median moves
per second over repeats and each persona's ratio to the simulator.

    python bench/persona_throughput.py [--batch 1024 8192] [--repeats 5] [--threads 1]
"""

from __future__ import annotations

import argparse
import logging
import statistics

import torch
from env_throughput import batched_rate  # bench/ is the script's folder

from findrl.corpus.source import CorpusConfig, build_corpus
from findrl.envs import EldOpening, FindEnvConfig
from findrl.envs.make import ErrorConfig, PreconditionConfig, build_env
from findrl.participants import PERSONAS, Persona
from findrl.task import load_task
from findrl.trainers import SimulatorTrainer


def make_env(task, sim, opening, batch: int, participant: Persona | None):
    return build_env(
        task,
        sim,
        opening,
        FindEnvConfig(batch_size=batch),
        ErrorConfig(),
        PreconditionConfig(),
        seed=0,
        participant=participant,
    )


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--batch", type=int, nargs="+", default=[1024, 8192])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    task = load_task("find_study")
    trials = build_corpus(task, CorpusConfig())
    trainer = SimulatorTrainer(task, trials)
    trainer.fit()
    sim, opening = trainer.model, EldOpening.from_trials(trials, task)
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads, random policy, error "
        f"0.25, precondition penalty; moves/s, median of {args.repeats}"
    )
    for batch in args.batch:
        steps = max(20, min(300, 200_000 // batch))
        rates = {}
        for name, who in {"simulator": None, **{n: c() for n, c in PERSONAS.items()}}.items():
            env = make_env(task, sim, opening, batch, who)
            rates[name] = statistics.median(batched_rate(env, steps) for _ in range(args.repeats))
            ratio = rates[name] / rates["simulator"]
            print(
                f"batch {batch:5d} {name:20s} {rates[name]:12,.0f} moves/s  "
                f"({ratio:4.2f}x the simulator, {batch / rates[name] * 1e3:6.2f} ms a step)"
            )


if __name__ == "__main__":
    main()
