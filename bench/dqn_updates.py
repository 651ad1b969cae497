"""DQN update throughput: TorchRL DQNLoss updates per second (sample + loss + backward + Adam).

Runs the real DqnTrainer.update on a replay buffer filled from FindEnv, for batch sizes 64, 128
(the default) and 256; prints the median over repeats and the ratio to batch 128.

    python bench/dqn_updates.py [--repeats 5] [--updates 300] [--threads 2]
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
from findrl.trainers.dqn import BufferConfig, DqnConfig, DqnTrainer


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--updates", type=int, default=300)
    p.add_argument("--threads", type=int, default=2)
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
    rates = {}
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads, Q-network hidden "
        f"(64, 64), double DQN, MSE; median of {args.repeats} x {args.updates} updates"
    )
    for batch in (64, 128, 256):
        with tempfile.TemporaryDirectory() as out:
            trainer = DqnTrainer(
                env,
                HelQNetwork(env.base_env.obs_dim, len(pairs)),
                DqnConfig(),
                BufferConfig(batch_size=batch),
                out,
                task=task,
                pairs=pairs,
                masked=False,
                tensorboard=False,
            )
            policy, td = RandomPolicy(len(pairs)), env.reset()
            for _ in range(40):  # 10,240 transitions
                out_td, td = env.step_and_maybe_reset(policy(td))
                trainer.rb.extend(out_td.select(*trainer.keys).clone())
            for _ in range(20):  # the first samples of a new buffer are slow
                trainer.update()
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                for _ in range(args.updates):
                    trainer.update()
                times.append((time.perf_counter() - t0) / args.updates)
            rates[batch] = 1.0 / statistics.median(times)
        ms = 1e3 / rates[batch]
        print(f"batch {batch:4d}: {rates[batch]:8.0f} updates/s ({ms:.2f} ms/update)")
    print(f"ratio batch 256 / batch 128 (updates/s): {rates[256] / rates[128]:.2f}")


if __name__ == "__main__":
    main()
