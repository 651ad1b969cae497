"""DQN update throughput: TorchRL DQNLoss updates per second (sample + loss + backward + Adam).

Runs the real DqnTrainer.update on a replay buffer filled from FindEnv, for batch sizes 64, 128
(the default) and 256 and each ``agent.dqn.update`` implementation (``torchrl``: the replay
buffer's sample() and DQNLoss.forward; ``fused``: the same ops without tensordicts, see
findrl.trainers.dqn_update; ``analytic``: fused's update with a hand-written backward pass and
fused Adam, see findrl.trainers.dqn_analytic; ``analytic+packed``: the same with
``agent.dqn.dropout_draws: packed``, 16 random bits per dropout mask entry; ``compiled`` and
``compiled+packed``: analytic's update as one inductor graph, see
findrl.trainers.dqn_compiled; ``compiled+packed/4``: the same with
``agent.dqn.updates_per_call: 4``, four updates per graph call), in one process with the
implementations' repeats interleaved (so a loaded machine slows them alike). Prints, per
batch and implementation, the median and the best repeat (wall clock, and process CPU time,
which a busy machine inflates less), the ratios of the medians for every pair of
implementations, and the compiled variants' compile time (their first update, before the
timed repeats: not in the rates).

    python bench/dqn_updates.py [--repeats 7] [--updates 200] [--threads 1]
        [--update torchrl fused analytic compiled analytic+packed compiled+packed
         compiled+packed/4]
        [--batches 64 128 256]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import tempfile
import time

import torch

from findrl.corpus.source import CorpusConfig, build_corpus
from findrl.envs import EldOpening, FindEnvConfig
from findrl.envs.make import ErrorConfig, PreconditionConfig, build_env
from findrl.modules.qnet import HelQNetwork
from findrl.policies import RandomPolicy
from findrl.task import load_task
from findrl.trainers import SimulatorTrainer
from findrl.trainers.dqn import BufferConfig, DqnConfig, DqnTrainer, DropoutDraws, UpdateImpl

#: the rows: name -> (agent.dqn.update, agent.dqn.dropout_draws, agent.dqn.updates_per_call)
VARIANTS: dict[str, tuple[UpdateImpl, DropoutDraws, int]] = {
    **{u.value: (u, DropoutDraws.exact, 1) for u in UpdateImpl},
    "analytic+packed": (UpdateImpl.analytic, DropoutDraws.packed, 1),
    "compiled+packed": (UpdateImpl.compiled, DropoutDraws.packed, 1),
    "compiled+packed/4": (UpdateImpl.compiled, DropoutDraws.packed, 4),
    "compiled+packed/8": (UpdateImpl.compiled, DropoutDraws.packed, 8),
}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--updates", type=int, default=200)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--update", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument("--batches", type=int, nargs="+", default=[64, 128, 256])
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    torch.manual_seed(0)
    task = load_task("find_study")
    trials = build_corpus(task, CorpusConfig())
    st = SimulatorTrainer(task, trials)
    st.fit()
    env = build_env(
        task,
        st.model,
        EldOpening.from_trials(trials, task),
        FindEnvConfig(batch_size=256),
        ErrorConfig(),
        PreconditionConfig(),
    )
    pairs = env.base_env.pairs
    impls = list(args.update)
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), Q-network hidden "
        f"(64, 64), dropout 0.1, double DQN, MSE, Adam, grad clipping; {args.repeats} repeats x "
        f"{args.updates} updates, interleaved; updates/s: median (best) of the repeats"
    )
    medians: dict[tuple[int, str], float] = {}
    cpu_medians: dict[tuple[int, str], float] = {}
    for batch in args.batches:
        with tempfile.TemporaryDirectory() as out:
            trainers = {}
            policy, td = RandomPolicy(len(pairs)), env.reset()
            steps = []
            for _ in range(40):  # 10,240 transitions
                out_td, td = env.step_and_maybe_reset(policy(td))
                steps.append(out_td)
            for impl in impls:
                update, draws, k = VARIANTS[impl]
                # (a block of k updates must divide the target copy interval; the bench makes
                # no target copies)
                trainer = DqnTrainer(
                    env,
                    HelQNetwork(env.base_env.obs_dim, len(pairs)),
                    DqnConfig(
                        update=update,
                        dropout_draws=draws,
                        updates_per_call=k,
                        updates_per_step=max(4, k),
                        target_update_interval=200,
                    ),
                    BufferConfig(batch_size=batch),
                    f"{out}/{impl.replace('+', '_')}",
                    task=task,
                    pairs=pairs,
                    masked=False,
                    tensorboard=False,
                )
                for o in steps:
                    trainer.rb.extend(o.select(*trainer.keys).clone())
                step = trainer.update if k == 1 else trainer.learn
                t0 = time.perf_counter()
                step()  # a compiled update compiles here
                if update is UpdateImpl.compiled:
                    print(
                        f"batch {batch:4d} {impl:17s}: first update (tracing and compiling) "
                        f"{time.perf_counter() - t0:.1f} s"
                    )
                for _ in range(20 // k):  # the first samples of a new buffer are slow
                    step()
                trainers[impl] = (step, k)
            wall: dict[str, list[float]] = {i: [] for i in impls}
            cpu: dict[str, list[float]] = {i: [] for i in impls}
            for _ in range(args.repeats):
                for impl, (step, k) in trainers.items():
                    t0, c0 = time.perf_counter(), time.process_time()
                    for _ in range(args.updates // k):
                        step()
                    n = args.updates // k * k
                    wall[impl].append(n / (time.perf_counter() - t0))
                    cpu[impl].append(n / max(time.process_time() - c0, 1e-9))
        for impl in impls:
            medians[batch, impl] = statistics.median(wall[impl])
            cpu_medians[batch, impl] = statistics.median(cpu[impl])
            print(
                f"batch {batch:4d} {impl:17s}: {medians[batch, impl]:7.0f} ({max(wall[impl]):.0f})"
                f" updates/s wall, {1e3 / medians[batch, impl]:.2f} ms/update; CPU time "
                f"{cpu_medians[batch, impl]:7.0f} ({max(cpu[impl]):.0f}) updates/s"
            )
    # every pair of implementations, the later one over the earlier (the order of VARIANTS:
    # torchrl, fused, analytic, compiled, analytic+packed, compiled+packed, compiled+packed/4)
    for batch in args.batches:
        for i, base in enumerate(impls):
            for impl in impls[i + 1 :]:
                r = medians[batch, impl] / medians[batch, base]
                rc = cpu_medians[batch, impl] / cpu_medians[batch, base]
                print(
                    f"batch {batch:4d}: {impl} / {base} (median updates/s) wall {r:.2f}, "
                    f"CPU time {rc:.2f}"
                )


if __name__ == "__main__":
    main()
