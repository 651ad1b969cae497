"""Cross-evaluation: HEL policies (HBATN, the corpus expert, random; or any +policy spec) against
the neural simulator and each persona (findrl.participants), with the run's config.

The config is composed from ``conf/`` (Hydra overrides on the command line; the default
``participant=all``); the simulator is trained on the configured corpus (as ``findrl.train``
does), every policy runs ``trainer.eval_episodes`` seeded episodes (seed + 3, as the run's final
evaluation) with success within ``trainer.eval_max_turns`` turns. Prints one markdown table a
participant: success, turns, mean return, precondition violations, non-eligible moves.

    python bench/persona_crosseval.py                     # error 0.25 (conf default)
    python bench/persona_crosseval.py error=none participant=impatient participant.patience=5
    python bench/persona_crosseval.py --policies hbatn outputs/RUN/best.pt
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
from pathlib import Path

import torch

from findrl.config import compose, group
from findrl.envs import FindEnvConfig
from findrl.envs.make import build_env
from findrl.evaluation import evaluate_policy
from findrl.experiment import Experiment
from findrl.participants import participants_of
from findrl.policies.load import load_policy


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("overrides", nargs="*", help="Hydra overrides (default participant=all)")
    p.add_argument("--policies", nargs="+", default=["hbatn", "expert", "random"])
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    logging.basicConfig(level=logging.WARNING)
    overrides = list(args.overrides)
    if not any(o.startswith("participant=") for o in overrides):
        overrides.insert(0, "participant=all")
    cfg = compose(overrides)
    who = participants_of(cfg)  # the validation pass: a bad persona parameter fails here
    run, env_cfg = group(cfg, "trainer"), group(cfg, "env")
    seed = int(cfg.seed) + 3
    with tempfile.TemporaryDirectory() as out:
        setup = Experiment.prepare(cfg, Path(out))
    print(
        f"task {setup.task.name}, error p_ot={cfg.error.p_ot} p_l={cfg.error.p_l}, "
        f"preconditions {cfg.preconditions.mode}, observation {env_cfg.observation}; "
        f"{run.eval_episodes} episodes (seed {seed}), success within {run.eval_max_turns} turns"
    )
    header = "| participant | policy | success | turns | return | precond. viol. | non-elig. |"
    print("\n" + header + "\n|" + "---|" * 7)
    for name, persona in who.items():
        env = build_env(
            setup.task,
            setup.simulator,
            setup.opening,
            FindEnvConfig(
                batch_size=min(run.eval_episodes, 1000),
                max_turns=run.eval_max_turns,
                observation=env_cfg.observation,
                simulator_mode=env_cfg.simulator_mode,
            ),
            group(cfg, "error"),
            group(cfg, "preconditions"),
            group(cfg, "reward"),
            seed=seed,
            participant=persona,
        )
        for spec in args.policies:
            policy = load_policy(
                spec,
                setup.task,
                setup.pairs,
                expert_table=setup.expert_table,
                masked=setup.masked,
                seed=int(cfg.seed),
            )
            t0 = time.perf_counter()
            r = evaluate_policy(env, policy, run.eval_episodes, run.eval_max_turns, seed=seed)
            logging.info("%s / %s: %.1f s", name, spec, time.perf_counter() - t0)
            label = spec if spec in ("hbatn", "expert", "random") else Path(spec).stem
            print(
                f"| {name} | {label} | {r.success_rate:.3f} | {r.avg_turns:.2f} | "
                f"{r.avg_return:.2f} | {r.precondition_violations:.3f} | {r.non_eligible:.3f} |"
            )


if __name__ == "__main__":
    main()
