"""The reference optimum of find_study and each policy's regret against it.

For each error rate, the oracle optimum ``V*`` (findrl.evaluation.optimum: backward induction
over the env's state rows, HEL seeing the whole world) of ``--starts`` start states of the
env's seeded reset, with a 95% interval over them; then the mean return of HBATN, the corpus
expert, the random policy and any ``--checkpoint`` (e.g. a dqn_warm run's best.pt) on the
same env, over ``--seeds`` evaluations of ``--episodes`` episodes (95% interval over the
seeds), and the regret ``V* - return``. The env is the run's (``+experiment=dqn_warm`` and
the given overrides) with the simulator's answers in ``--mode`` (argmax: the exact optimum is
tractable; sample, what training and evaluation use: the exact DP is not (some 500 outcomes
per (state, move) in one turn), and the reference is the hindsight bound
``findrl.evaluation.optimum.hindsight_bound`` on ``--bound-episodes`` episodes, an upper bound
of the optimum, as in results.md).

    python bench/optimum.py --checkpoint outputs/RUN/best.pt [--errors 0 0.25] [--starts 64]
    python bench/optimum.py --mode sample --errors 0.25 --checkpoint RUN/best.pt \
        simulator.checkpoint=RUN/simulator.pt [task=kitchen]
"""

from __future__ import annotations

import argparse
import logging
import math
import statistics
import time
from pathlib import Path

import torch

from findrl.config import compose
from findrl.evaluation import evaluate_policy
from findrl.evaluation.optimum import OptimumConfig, hindsight_bound, optimal_value
from findrl.experiment import Experiment
from findrl.policies.load import load_policy


def _ci(xs: list[float]) -> tuple[float, float]:
    m = statistics.fmean(xs)
    h = 1.96 * statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else 0.0
    return m, h


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--errors", type=float, nargs="+", default=[0.0, 0.25])
    p.add_argument("--mode", choices=["argmax", "sample"], default="argmax")
    p.add_argument("--starts", type=int, default=64, help="0: only the policies' returns")
    p.add_argument("--horizons", type=int, nargs="+", default=[4, 6, 8])
    p.add_argument("--eps", type=float, default=1e-4)
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--bound-episodes", type=int, default=1024, help="sample mode's bound")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--checkpoint", type=Path, action="append", default=[])
    p.add_argument("--out", type=Path, default=Path("outputs/bench_optimum"))
    p.add_argument("overrides", nargs="*", help="Hydra overrides of the run's config")
    args = p.parse_args()
    torch.set_num_threads(1)
    logging.basicConfig(level=logging.WARNING)
    logging.getLogger("findrl.evaluation.optimum").setLevel(logging.INFO)
    for err in args.errors:
        cfg = compose(
            [
                "+experiment=dqn_warm",
                f"error.p_ot={err}",
                f"error.p_l={err}",
                f"env.simulator_mode={args.mode}",
                *args.overrides,
            ]
        )
        setup = Experiment.prepare(cfg, args.out)
        M = int(cfg.env.max_turns)
        env = setup.env(64, M, 0)
        t0 = time.perf_counter()
        print(f"\n## error {err}, simulator {args.mode}, M = {M}\n", flush=True)
        lo = hi = c_lo = c_hi = math.nan
        if args.mode == "sample":
            b = hindsight_bound(env, args.bound_episodes, seed=3)
            lo = hi = b.mean()
            c_lo, c_hi = b.ci95()
            print(
                f"hindsight bound E[Z] over {args.bound_episodes} episodes (seed 3): {lo:.3f}, "
                f"95% CI [{c_lo:.3f}, {c_hi:.3f}]; {int(b.open_.sum())} left open at depth "
                f"{b.depth}; first success by depth {b.first_success.bincount().tolist()}; "
                f"nodes per depth {b.nodes}; {b.seconds:.1f} s\n",
                flush=True,
            )
        elif args.starts:
            est = optimal_value(
                env, args.starts, seed=3, cfg=OptimumConfig(eps=args.eps), horizons=args.horizons
            )
            lo, hi = est.mean()
            c_lo, c_hi = est.ci95()
            settled = int(((est.hi - est.lo) <= 1e-4).sum())
            print(
                f"V* over {args.starts} start states (seed 3): [{lo:.3f}, {hi:.3f}], 95% CI "
                f"[{c_lo:.3f}, {c_hi:.3f}]; {settled}/{args.starts} exact; horizons used "
                f"{sorted(set(est.horizon.tolist()))}; states per layer "
                f"{ {h: c for h, c in est.state_counts.items()} }; "
                f"{time.perf_counter() - t0:.0f} s\n",
                flush=True,
            )
        specs = ["hbatn", "expert", "random", *map(str, args.checkpoint)]
        ref = "bound" if args.mode == "sample" else "V*"
        print(f"| Policy | Mean return (95% CI) | Success | Regret {ref} - return (95% CI) |")
        print("|---|---|---|---|")
        for spec in specs:
            rets, succ = [], []
            for s in range(args.seeds):
                policy = load_policy(
                    spec,
                    setup.task,
                    setup.pairs,
                    expert_table=setup.expert_table,
                    masked=setup.masked,
                    seed=s,
                )
                r = evaluate_policy(env, policy, args.episodes, M, seed=100 + s)
                rets.append(r.avg_return)
                succ.append(r.success_rate)
            m, h = _ci(rets)
            name = spec if len(spec) < 20 else Path(spec).parent.name + "/" + Path(spec).name
            print(
                f"| {name} | {m:.2f} ± {h:.2f} | {statistics.fmean(succ):.3f} | "
                f"{(lo + hi) / 2 - m:.2f} (CI [{c_lo - m - h:.2f}, {c_hi - m + h:.2f}]) |",
                flush=True,
            )


if __name__ == "__main__":
    main()
