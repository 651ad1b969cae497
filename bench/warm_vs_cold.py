"""dqn_warm against dqn_cold at equal episodes, and the train pipeline's wall time.

Runs the full pipeline (python -m findrl.train) for +experiment=dqn_warm and dqn_cold over
seeds, and prints each run's greedy evaluation success rate and average turns (1,000 seeded
episodes, success within 20 turns, error 0.25) at every evaluation point, the final table of
the best policies with HBATN and the corpus expert, and the wall time of each run; for
dqn_warm also whether the warm start is kept: DAgger's evaluation of the warm-up checkpoint
(the weights DQN starts from, iteration ``agent.dagger.warmup_iteration``) against DQN's
first evaluation (success rate and mean return).

    python bench/warm_vs_cold.py [--seeds 0 1 2] [--out outputs/bench_warm_vs_cold]
        [--experiments dqn_warm dqn_cold] [OVERRIDE ...]

OVERRIDEs go to every run (e.g. ``agent.dqn.eps_start=0.1 agent.dqn.episodes=1000``).
"""

from __future__ import annotations

import argparse
import csv
import logging
import statistics
import time
from pathlib import Path

from findrl.cli import train
from findrl.config import compose


def curve(run_dir: Path) -> dict[int, tuple[float, float]]:
    """Evaluation points: rounded episode -> (success rate, average turns)."""
    out = {}
    for r in csv.DictReader((run_dir / "dqn.csv").open()):
        if r.get("eval/success_rate"):
            ep = int(round(float(r["step"]) / 500) * 500)
            out[ep] = (float(r["eval/success_rate"]), float(r["eval/avg_turns"]))
    return out


def warm_start(run_dir: Path, warmup_iteration: int) -> tuple[dict[str, float], dict[str, float]]:
    """(DAgger's evaluation of the warm-up checkpoint, DQN's first evaluation): success rate
    and mean return of each."""
    keys = ("success_rate", "avg_return")
    dagger = next(
        r
        for r in csv.DictReader((run_dir / "dagger.csv").open())
        if int(float(r["step"])) == warmup_iteration
    )
    rows = csv.DictReader((run_dir / "dqn.csv").open())
    dqn = next(r for r in rows if r.get("eval/success_rate"))
    return (
        {k: float(dagger[f"warmup/eval_{k}"]) for k in keys},
        {"episode": float(dqn["step"]), **{k: float(dqn[f"eval/{k}"]) for k in keys}},
    )


def table(curves: dict[str, list[dict[int, tuple[float, float]]]], seeds: list[int]) -> None:
    """dqn_warm against dqn_cold at equal episodes, per seed."""
    points = sorted(set().union(*[c.keys() for c in curves["dqn_warm"]]))
    print("\nGreedy evaluation success rate (avg turns) at equal episodes, per seed:")
    heads = " | ".join(f"warm s{s} | cold s{s}" for s in seeds)
    print(f"| episodes | {heads} | warm wins |")
    print("|---:|" + "---:|---:|" * len(seeds) + "---:|")
    for ep in points:
        cells, wins = [], 0
        for w, c in zip(curves["dqn_warm"], curves["dqn_cold"], strict=True):
            ws, wt = w.get(ep, (float("nan"), 0))
            cs, ct = c.get(ep, (float("nan"), 0))
            cells += [f"{ws:.3f} ({wt:.1f})", f"{cs:.3f} ({ct:.1f})"]
            wins += ws > cs
        print(f"| {ep} | " + " | ".join(cells) + f" | {wins}/{len(seeds)} |")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--out", type=Path, default=Path("outputs/bench_warm_vs_cold"))
    p.add_argument("--experiments", nargs="+", default=["dqn_warm", "dqn_cold"])
    p.add_argument("overrides", nargs="*", help="Hydra overrides for every run")
    args = p.parse_args()
    logging.basicConfig(level=logging.WARNING)
    exps = args.experiments
    curves: dict[str, list[dict[int, tuple[float, float]]]] = {e: [] for e in exps}
    finals: dict[str, list] = {**{e: [] for e in exps}, "hbatn": [], "expert": []}
    walls: dict[str, list[float]] = {e: [] for e in exps}
    for seed in args.seeds:
        for exp in exps:
            run_dir = args.out / f"{exp}-seed{seed}"
            t0 = time.perf_counter()
            cfg = compose(
                [f"+experiment={exp}", f"seed={seed}", "trainer.tensorboard=false", *args.overrides]
            )
            res = train.run(cfg, run_dir)
            walls[exp].append(time.perf_counter() - t0)
            if cfg.agent.warm_start:
                d, q = warm_start(run_dir, cfg.agent.dagger.warmup_iteration)
                kept = q["success_rate"] >= d["success_rate"] and q["avg_return"] >= d["avg_return"]
                print(
                    f"{exp} seed {seed}: DAgger warm-up eval success {d['success_rate']:.3f} "
                    f"return {d['avg_return']:.2f}; DQN first eval (episode {q['episode']:.0f}) "
                    f"success {q['success_rate']:.3f} return {q['avg_return']:.2f}: warm start "
                    + ("kept" if kept else "LOST"),
                    flush=True,
                )
            curves[exp].append(curve(run_dir))
            finals[exp].append(res["dqn"])
            if exp == exps[0]:
                finals["hbatn"].append(res["hbatn"])
                finals["expert"].append(res["expert"])
            print(
                f"{exp} seed {seed}: success {res['dqn'].success_rate:.3f}, turns "
                f"{res['dqn'].avg_turns:.2f}, wall {walls[exp][-1]:.1f} s",
                flush=True,
            )
    if {"dqn_warm", "dqn_cold"} <= set(exps):
        table(curves, args.seeds)
    print("\nBest policies (mean over seeds):")
    for name, rs in finals.items():
        print(
            f"  {name:9s} success {statistics.mean(r.success_rate for r in rs):.3f}  turns "
            f"{statistics.mean(r.avg_turns for r in rs):.2f}  moves "
            f"{statistics.mean(r.avg_moves for r in rs):.1f}"
        )
    for exp, w in walls.items():
        print(
            f"wall time of python -m findrl.train +experiment={exp}: median "
            f"{statistics.median(w):.1f} s over {len(w)} runs"
        )


if __name__ == "__main__":
    main()
