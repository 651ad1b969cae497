"""Where a FindEnv step goes at one batch size (default 8192): the loop of
``bench/env_throughput.py`` (random policy, error injection, precondition penalty, auto-reset),
one torch thread by default.

    python bench/env_profile.py --mode time        # ms a step (wall, CPU), median of repeats
    python bench/env_profile.py --mode cprofile    # Python functions by cumulative time
    python bench/env_profile.py --mode torch       # torch ops by self CPU time
    python bench/env_profile.py --mode lines       # torch calls' CPU time by source line

``--mode lines`` times every torch call (a ``TorchFunctionMode``) in process CPU time and
charges it to the findrl / TorchRL / tensordict line that made it, then sums by function:
where the calls of a step are, and which ones cost more than the few microseconds an op over
the batch takes (``torch.profiler``'s stacks are empty on this build).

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
import collections
import cProfile
import functools
import linecache
import logging
import pstats
import resource
import statistics
import sys
import time

import torch
from torch.overrides import TorchFunctionMode

from findrl.corpus.source import CorpusConfig, build_corpus
from findrl.envs import EldOpening, FindEnvConfig
from findrl.envs.make import ErrorConfig, PreconditionConfig, build_env
from findrl.policies import RandomPolicy
from findrl.task import load_task
from findrl.trainers.simulator import default_simulator

_OURS = ("/findrl/", "/torchrl/", "/tensordict/")


class _LineTimes(TorchFunctionMode):
    """Process CPU time of each outermost torch call, by the (file, line, function) of the
    nearest findrl / TorchRL / tensordict frame that made it."""

    def __init__(self) -> None:
        super().__init__()
        self.time: collections.Counter = collections.Counter()
        self.calls: collections.Counter = collections.Counter()
        self._depth = 0

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        if self._depth:
            return func(*args, **kwargs)
        f = sys._getframe(1)
        while f is not None and not any(o in f.f_code.co_filename for o in _OURS):
            f = f.f_back
        key = (f.f_code.co_filename, f.f_lineno, f.f_code.co_name) if f else ("?", 0, "?")
        self._depth += 1
        t0 = time.process_time_ns()
        try:
            return func(*args, **kwargs)
        finally:
            self.time[key] += time.process_time_ns() - t0
            self.calls[key] += 1
            self._depth -= 1

    def report(self, steps: int, top: int = 40) -> None:
        total = sum(self.time.values())
        print(f"{total / steps / 1e6:.3f} ms a step in torch calls, "
              f"{sum(self.calls.values()) / steps:.0f} calls a step")  # fmt: skip
        for (fn, ln, _), t in self.time.most_common(top):
            short = fn.split("site-packages/")[-1].split("/findrl/")[-1]
            n = self.calls[(fn, ln, _)] / steps
            code = linecache.getline(fn, ln).strip()[:80]
            print(f"{t / steps / 1e3:8.1f} us {t / total:6.1%} {n:4.0f}x  {short}:{ln}  {code}")
        by_fn: collections.Counter = collections.Counter()
        calls: collections.Counter = collections.Counter()
        for key, t in self.time.items():
            by_fn[key[2]] += t
            calls[key[2]] += self.calls[key]
        print("by function:")
        for name, t in by_fn.most_common(25):
            n = calls[name] / steps
            print(f"{t / steps / 1e3:8.1f} us {t / total:6.1%} {n:5.0f} calls  {name}")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument(
        "--mode", choices=("time", "cprofile", "torch", "lines", "steps"), default="time"
    )
    p.add_argument("--batch", type=int, default=8192)
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--warmup", type=int, default=25, help="steps before measuring")
    p.add_argument("--compiled", action="store_true", help="env.compiled (the C++ kernel)")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    task = load_task("find_study")
    trials = build_corpus(task, CorpusConfig())
    sim, opening = default_simulator(task, trials=trials), EldOpening.from_trials(trials, task)
    env_cfg = FindEnvConfig(batch_size=args.batch, compiled=args.compiled)
    env = build_env(
        task, sim, opening, env_cfg, ErrorConfig(), PreconditionConfig(), seed=0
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
    elif args.mode == "lines":
        with _LineTimes() as lines:
            functools.reduce(step, range(args.steps), td)
        lines.report(args.steps)
    else:
        with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as prof:
            functools.reduce(step, range(args.steps), td)
        print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=40))


if __name__ == "__main__":
    main()
