"""Where a FindEnv step goes at one batch size (default 8192): the loop of
``bench/env_throughput.py`` (random policy, error injection, precondition penalty, auto-reset),
one torch thread by default.

    python bench/env_profile.py --mode time        # ms a step (wall, CPU), median of repeats
    python bench/env_profile.py --mode cprofile    # Python functions by cumulative time
    python bench/env_profile.py --mode torch       # torch ops by self CPU time

Wall-clock time swings on a shared machine; instruction counts do not. Under callgrind only
the measured steps count (they run inside ``functools.reduce``)::

    valgrind --tool=callgrind --collect-atstart=no --toggle-collect=functools_reduce \\
        --callgrind-out-file=/tmp/cg.out python bench/env_profile.py --mode steps --steps 5

(the total is the ``Collected`` line of ``callgrind_annotate /tmp/cg.out``). The simulator is
the cached default one (:func:`findrl.trainers.simulator.default_simulator`; the first run
trains it).
"""

from __future__ import annotations

import argparse
import cProfile
import functools
import logging
import pstats
import resource
import statistics
import time

import torch

from findrl.corpus.source import CorpusConfig, build_corpus
from findrl.envs import EldOpening, FindEnvConfig
from findrl.envs.make import ErrorConfig, PreconditionConfig, build_env
from findrl.policies import RandomPolicy
from findrl.task import load_task
from findrl.trainers.simulator import default_simulator


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--mode", choices=("time", "cprofile", "torch", "steps"), default="time")
    p.add_argument("--batch", type=int, default=8192)
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--warmup", type=int, default=25, help="steps before measuring")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    task = load_task("find_study")
    trials = build_corpus(task, CorpusConfig())
    sim, opening = default_simulator(task, trials=trials), EldOpening.from_trials(trials, task)
    env = build_env(
        task, sim, opening, FindEnvConfig(batch_size=args.batch), ErrorConfig(),
        PreconditionConfig(), seed=0,
    )  # fmt: skip
    policy = RandomPolicy(env.base_env.n_pairs)

    def step(td, _=None):
        return env.step_and_maybe_reset(policy(td))[1]

    td = env.reset()
    for _ in range(args.warmup):  # past the first resets, into the steady state
        td = step(td)
    if args.mode == "steps":
        functools.reduce(step, range(args.steps), td)
    elif args.mode == "time":
        times, cpu = [], []
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            td = functools.reduce(step, range(args.steps), td)
            times.append((time.perf_counter() - t0) / args.steps * 1e3)
            cpu.append((time.process_time() - c0) / args.steps * 1e3)
        faults = (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults) / len(times)
        print(
            f"batch {args.batch}: {statistics.median(times):.2f} ms a step (min {min(times):.2f}), "
            f"{statistics.median(cpu):.2f} ms of process CPU time a step (steadier on a loaded "
            f"machine), {faults / args.steps:.0f} page faults a step"
        )
    elif args.mode == "cprofile":
        prof = cProfile.Profile()
        prof.enable()
        functools.reduce(step, range(args.steps), td)
        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(45)
    else:
        with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as prof:
            functools.reduce(step, range(args.steps), td)
        print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=40))


if __name__ == "__main__":
    main()
