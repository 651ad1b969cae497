"""FindEnv throughput: moves per second with a random policy, batched vs one at a time.

For batch sizes 1, 64, 1024 and 8192 it runs the batched TorchRL env (error injection and the
precondition penalty on, the neural user simulator in the loop, auto-reset of finished
episodes) and, in the same process, a one-episode-at-a-time gymnasium loop of the same logic
(``findrl/Find-v0``). Prints the median over repeats by wall clock and by the process' CPU time
(steadier on a shared machine: a busy machine stretches the wall clock, not the CPU time), the
time of a step and the ratio to the one-at-a-time loop; then batch 8192 with a smaller
simulator, hidden (64, 64), for comparison (``--no-small`` skips it). ``--batches 64,8192``
measures only those batch sizes.

``--devices`` measures instead the speed devices of :class:`~findrl.envs.FindEnvConfig`
(``draw_cache``, ``embedding_shortcut``, ``copy_merge``) at batch 64 and 8192: all on (the
default), each one off, all off, and ``compiled`` on (the C++ kernel, off by default), the
configurations taking turns within each repeat so that a load on the machine falls on all of
them; it prints the median moves/s by wall clock and by the process' CPU time (steadier on a
shared machine) and each one's ratio to the default.

``--compiled`` measures instead, at each of ``--batches``, the default env (the tensor code)
and ``env.compiled=true`` (:mod:`findrl.envs.kernel`) in the same process, taking turns, the
same number of steps each from the same start: median moves/s by wall clock and CPU time, and
the ratio of the compiled env to the tensor code.

    python bench/env_throughput.py [--repeats 5] [--threads 2] [--no-small] [--batches 64,8192]
    python bench/env_throughput.py --devices [--repeats 7] [--threads 1]
    python bench/env_throughput.py --compiled --batches 64,8192 [--repeats 7] [--threads 1]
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

DEVICES = ("draw_cache", "embedding_shortcut", "copy_merge")


def batched_rates(env, steps: int, td=None) -> tuple[float, float, object]:
    """Moves/s by wall clock and by process CPU time over ``steps`` steps, and the last td
    (pass it back in to go on from there)."""
    policy = RandomPolicy(env.base_env.n_pairs)
    if td is None:
        td = env.reset()
        for _ in range(3):  # warm-up
            _, td = env.step_and_maybe_reset(policy(td))
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        _, td = env.step_and_maybe_reset(policy(td))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    moves = env.batch_size[0] * steps
    return moves / wall, moves / cpu, td


def batched_rate(env, steps: int) -> float:
    return batched_rates(env, steps)[0]


def gym_rate(env: FindGymEnv, moves: int) -> float:
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(moves):
        _, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
        if term or trunc:
            env.reset()
    return moves / (time.perf_counter() - t0)


def make_env(task, sim, opening, batch: int, **flags: bool):
    return build_env(
        task,
        sim,
        opening,
        FindEnvConfig(batch_size=batch, **flags),
        ErrorConfig(),
        PreconditionConfig(),
        seed=0,
    )


def report(label: str, env, batch: int, repeats: int, one: float) -> None:
    steps = max(20, min(300, 200_000 // batch))
    *_, td = batched_rates(env, steps)  # past the first resets and the cache's first moves
    wall, cpu = [], []
    for _ in range(repeats):
        w, c, td = batched_rates(env, steps, td)
        wall.append(w)
        cpu.append(c)
    rate, rate_cpu = statistics.median(wall), statistics.median(cpu)
    print(
        f"{label}: {rate:12,.0f} moves/s  ({rate / one:8.1f}x one at a time, "
        f"{batch / rate * 1e3:6.2f} ms a step); by CPU time {rate_cpu:12,.0f} moves/s "
        f"({batch / rate_cpu * 1e3:6.2f} ms a step)"
    )


def taking_turns(envs: dict, steps: int, warm: int, repeats: int) -> dict:
    """Each env's median moves/s (wall, CPU) over ``repeats`` rounds of ``steps`` steps, the
    envs taking turns in each round (so a loaded machine slows them alike), after ``warm``
    steps each (past the first resets and the draw cache's first moves)."""
    tds = {k: batched_rates(env, warm)[2] for k, env in envs.items()}
    wall: dict = {k: [] for k in envs}
    cpu: dict = {k: [] for k in envs}
    for _ in range(repeats):
        for k, env in envs.items():
            w, c, tds[k] = batched_rates(env, steps, tds[k])
            wall[k].append(w)
            cpu[k].append(c)
    return {k: (statistics.median(wall[k]), statistics.median(cpu[k])) for k in envs}


def devices(task, sim, opening, repeats: int) -> None:
    """Each speed device off against all on, at batch 64 and 8192, taking turns."""
    configs = {"all on (default)": {}}
    configs.update({f"{d}=False": {d: False} for d in DEVICES})
    configs["all off"] = dict.fromkeys(DEVICES, False)
    configs["compiled=True"] = {"compiled": True}
    for batch in (64, 8192):
        steps = 300 if batch == 64 else 40
        envs = {k: make_env(task, sim, opening, batch, **f) for k, f in configs.items()}
        rates = taking_turns(envs, steps, 4 * steps, repeats)
        base_w, base_c = rates["all on (default)"]
        for k, (w, c) in rates.items():
            print(
                f"batch {batch:5d} {k:28s} {w:12,.0f} moves/s wall ({w / base_w:5.2f}x)  "
                f"{c:12,.0f} moves/s cpu ({c / base_c:5.2f}x)"
            )


def compiled(task, sim, opening, batches: list[int], repeats: int) -> None:
    """The tensor code against env.compiled at each batch size, taking turns."""
    for batch in batches:
        steps = max(20, min(300, 200_000 // batch))
        envs = {k: make_env(task, sim, opening, batch, compiled=k) for k in (False, True)}
        rates = taking_turns(envs, steps, steps, repeats)
        w0, c0 = rates[False]
        for k, label in ((False, "tensor code (default)"), (True, "compiled=True")):
            w, c = rates[k]
            print(
                f"batch {batch:5d} {label:22s} {w:12,.0f} moves/s wall ({w / w0:5.2f}x)  "
                f"{c:12,.0f} moves/s cpu ({c / c0:5.2f}x, {batch / c * 1e3:6.2f} ms a step)"
            )


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--no-small", action="store_true", help="skip the hidden (64, 64) line")
    p.add_argument("--devices", action="store_true", help="each speed device on and off")
    p.add_argument(
        "--compiled", action="store_true", help="the tensor code against env.compiled=true"
    )
    p.add_argument("--batches", default="1,64,1024,8192", help="comma-separated batch sizes")
    args = p.parse_args()
    try:
        batches = [int(b) for b in args.batches.split(",")]
    except ValueError:
        p.error(f"--batches {args.batches!r}: expected comma-separated integers, e.g. 64,8192")
    if any(b < 1 for b in batches):
        p.error(f"--batches {args.batches!r}: batch sizes must be at least 1")
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    task = load_task("find_study")
    trials = build_corpus(task, CorpusConfig())
    trainer = SimulatorTrainer(task, trials)
    trainer.fit()
    sim, opening = trainer.model, EldOpening.from_trials(trials, task)
    hidden = sim.cfg.hidden_sizes
    if args.devices:
        print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, hidden {hidden}")
        devices(task, sim, opening, args.repeats)
        return
    if args.compiled:
        print(
            f"torch {torch.__version__}, {torch.get_num_threads()} threads, hidden {hidden}, "
            f"random policy, error 0.25, precondition penalty; median of {args.repeats}"
        )
        compiled(task, sim, opening, batches, args.repeats)
        return
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads, simulator hidden {hidden}, "
        f"random policy, error 0.25, precondition penalty; median of {args.repeats}"
    )
    gym = FindGymEnv(task, simulator=sim)
    one = statistics.median(gym_rate(gym, 400) for _ in range(args.repeats))
    print(f"gymnasium one episode at a time: {one:,.0f} moves/s")
    for batch in batches:
        report(f"batch {batch:5d}", make_env(task, sim, opening, batch), batch, args.repeats, one)
    if not args.no_small:
        small = SimulatorTrainer(task, trials, UserSimulatorConfig(hidden_sizes=(64, 64)))
        small.fit()
        env = make_env(task, small.model, opening, 8192)
        report(" 8192, hidden (64, 64)", env, 8192, args.repeats, one)


if __name__ == "__main__":
    main()
