"""``python -m findrl.train +experiment=dqn_warm``: the whole pipeline, from nothing.

corpus → user simulator → DAgger warm-up → DQN → evaluation, into Hydra's run folder:

* ``simulator.pt``, ``table1.md``: the user simulator and its Table 1,
* ``dagger/iter_NN.pt``, ``warmup.pt``, ``dagger.csv``/``.png``: the warm-up (paper Fig. 3),
* ``best.pt``, ``final.pt``, ``dqn_state.pt``, ``dqn.csv``/``.png``, ``tensorboard/``: DQN
  (paper Fig. 4); ``dqn_state.pt`` lets ``trainer.resume=true`` continue an interrupted run,
* ``results.md``, ``results.json``: the trained policy against HBATN, the corpus expert and a
  random policy on the same seeded episodes.

Every stage is a function below; ``main`` only composes them.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf
from torch import nn

from findrl.build import build_corpus, build_env, train_simulator
from findrl.config import AgentKind, PreconditionMode, group, register_schemas
from findrl.corpus.expert_table import ExpertTable
from findrl.corpus.schema import Trial
from findrl.entry import hydra_entry
from findrl.envs import EldOpening, FindEnvConfig
from findrl.envs.observation import observation_dim
from findrl.evaluation import EvalResult, comparison_table, evaluate_policy
from findrl.modules.qnet import HelQNetwork, load_qnet, logits_as_q_values
from findrl.modules.user_simulator import UserSimulator
from findrl.paths import CONF_DIR
from findrl.policies import CorpusExpertPolicy, HbatnPolicy, RandomPolicy
from findrl.task import FindTask, task_from_dict
from findrl.trainers import write_table1
from findrl.trainers.dagger import DaggerTrainer, corpus_examples
from findrl.trainers.dqn import DqnTrainer, make_actor
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger("findrl.train")
register_schemas()


@dataclass
class Setup:
    """What every stage needs: the task, the corpus and the simulated user."""

    cfg: DictConfig
    out: Path
    task: FindTask
    trials: list[Trial]
    simulator: UserSimulator
    opening: EldOpening
    expert_table: ExpertTable
    pairs: list[tuple[str, str]]

    def env(self, batch_size: int, max_turns: int, seed: int):
        env_cfg = group(self.cfg, "env")
        return build_env(
            self.task,
            self.simulator,
            self.opening,
            FindEnvConfig(
                batch_size=batch_size,
                max_turns=max_turns,
                observation=env_cfg.observation,
                simulator_mode=env_cfg.simulator_mode,
            ),
            group(self.cfg, "error"),
            group(self.cfg, "preconditions"),
            group(self.cfg, "reward"),
            seed=seed,
        )

    @property
    def masked(self) -> bool:
        return group(self.cfg, "preconditions").mode is PreconditionMode.mask


# -- stage 1: corpus and user simulator ------------------------------------------------------
def prepare(cfg: DictConfig, out: Path) -> Setup:
    task = task_from_dict(OmegaConf.to_container(cfg.task, resolve=True), source="task")
    trials = build_corpus(task, group(cfg, "corpus"))
    sim_cfg = group(cfg, "simulator")
    sim_path = out / "simulator.pt"
    if sim_cfg.checkpoint:
        simulator = UserSimulator.load_checkpoint(sim_cfg.checkpoint, task, sim_cfg.model)
    elif group(cfg, "trainer").resume and sim_path.exists():
        simulator = UserSimulator.load_checkpoint(sim_path, task, sim_cfg.model)
        log.info("resume: simulator from %s", sim_path)
    else:
        trainer = train_simulator(task, trials, sim_cfg)
        trainer.save_checkpoint(sim_path)
        write_table1(trainer.test_metrics or {}, out / "table1.md", baseline=trainer.baseline())
        simulator = trainer.model
    opening = EldOpening.from_trials(trials, task)
    pairs = list(task.hel_pairs)
    return Setup(
        cfg, out, task, trials, simulator, opening, ExpertTable.from_trials(trials, task), pairs
    )


def evaluator(setup: Setup, seed: int):
    """Greedy evaluation of a network on fixed seeded episodes (used during training)."""
    run = group(setup.cfg, "trainer")
    env = setup.env(min(run.eval_episodes, 512), run.eval_max_turns, seed)

    def evaluate(net: nn.Module) -> dict[str, float]:
        net.eval()
        actor = make_actor(net, len(setup.pairs), setup.masked)
        res = evaluate_policy(env, actor, run.eval_episodes, run.eval_max_turns, seed=seed)
        return {k: v for k, v in res.to_dict().items() if not k.startswith("eval/non_eligible_")}

    return evaluate


# -- stage 2: DAgger warm-up -------------------------------------------------------------------
def warm_up(setup: Setup, net: HelQNetwork, seed: int) -> HelQNetwork:
    agent = group(setup.cfg, "agent")
    warm, state = setup.out / "warmup.pt", setup.out / "dagger_state.pt"
    resume = group(setup.cfg, "trainer").resume
    if resume and warm.exists() and not state.exists():
        log.info("resume: warm-up checkpoint %s", warm)  # a run from before dagger_state.pt
    else:
        d = agent.dagger
        env = setup.env(d.episodes_per_iteration, d.max_turns, seed)
        expert = CorpusExpertPolicy(setup.expert_table, setup.task, setup.pairs)
        initial = (
            corpus_examples(setup.expert_table, setup.task, setup.pairs) if d.corpus_data else None
        )
        trainer = DaggerTrainer(
            env,
            net,
            expert,
            d,
            setup.out,
            task=setup.task,
            pairs=setup.pairs,
            initial=initial,
            evaluate=evaluator(setup, seed + 1),
            seed=seed,
        )
        if resume and state.exists():
            trainer.load_state(state)
        if trainer.iteration < d.iterations:
            trainer.run()
    loaded, _ = load_qnet(warm, setup.pairs, setup.task.name, net.obs_dim)
    return loaded


# -- stage 3: DQN --------------------------------------------------------------------------------
def train_dqn(setup: Setup, net: HelQNetwork, seed: int) -> Path:
    agent, run = group(setup.cfg, "agent"), group(setup.cfg, "trainer")
    env_cfg = group(setup.cfg, "env")
    env = setup.env(env_cfg.batch_size, env_cfg.max_turns, seed)
    trainer = DqnTrainer(
        env,
        net,
        agent.dqn,
        group(setup.cfg, "buffer"),
        setup.out,
        task=setup.task,
        pairs=setup.pairs,
        masked=setup.masked,
        evaluate=evaluator(setup, seed + 1),
        tensorboard=run.tensorboard,
    )
    state = setup.out / "dqn_state.pt"
    if run.resume and state.exists():
        trainer.load_state(state)  # torch's stream too
    else:  # exploration and dropout draw from torch's stream: independent of what ran before
        torch.manual_seed(seed)
    return trainer.run()


# -- stage 4: evaluation against the baselines -------------------------------------------------
def evaluate_all(setup: Setup, policies: dict[str, nn.Module], seed: int) -> dict[str, EvalResult]:
    run = group(setup.cfg, "trainer")
    env = setup.env(min(run.eval_episodes, 1000), run.eval_max_turns, seed)
    refs = {
        "expert": CorpusExpertPolicy(setup.expert_table, setup.task, setup.pairs),
        "hbatn": HbatnPolicy(setup.task, setup.pairs),
    }
    return {
        name: evaluate_policy(
            env, p, run.eval_episodes, run.eval_max_turns, seed=seed, reference_policies=refs
        )
        for name, p in policies.items()
    }


def write_results(setup: Setup, results: dict[str, EvalResult], timings: dict[str, float]) -> None:
    cfg = setup.cfg
    run = group(cfg, "trainer")
    lines = [
        f"# findrl run: agent {cfg.agent.kind}"
        + (" (warm start)" if cfg.agent.kind == "dqn" and cfg.agent.warm_start else ""),
        "",
        f"Task `{setup.task.name}`, seed {cfg.seed}, error p_ot={cfg.error.p_ot} "
        f"p_l={cfg.error.p_l}, preconditions {cfg.preconditions.mode}, "
        f"observation {cfg.env.observation}. "
        f"Evaluation: {run.eval_episodes} seeded episodes (seed {cfg.seed + 3}), success within "
        f"{run.eval_max_turns} turns.",
        "",
        comparison_table(results),
        "",
        "Timings (s): " + ", ".join(f"{k} {v:.1f}" for k, v in timings.items()),
    ]
    if (setup.out / "table1.md").exists():
        lines += ["", (setup.out / "table1.md").read_text()]
    atomic_write_text(setup.out / "results.md", "\n".join(lines) + "\n")
    atomic_write_text(
        setup.out / "results.json",
        json.dumps(
            {
                "results": {k: r.to_dict() for k, r in results.items()},
                "timings_s": timings,
                "config": OmegaConf.to_container(cfg, resolve=True),
            },
            indent=2,
            default=str,
        ),
    )


def run(cfg: DictConfig, out: Path) -> dict[str, EvalResult]:
    torch.set_num_threads(group(cfg, "trainer").threads)
    torch.manual_seed(cfg.seed)
    timings: dict[str, float] = {}
    t = time.perf_counter()
    setup = prepare(cfg, out)
    timings["corpus+simulator"] = time.perf_counter() - t
    agent = group(cfg, "agent")
    obs_dim = observation_dim(len(setup.task.dialogue_acts))
    policies: dict[str, nn.Module] = {}
    if agent.kind in (AgentKind.dqn, AgentKind.dagger):
        torch.manual_seed(cfg.seed)  # the initial weights, whether the simulator was trained
        net = HelQNetwork(obs_dim, len(setup.pairs), agent.network)
        if agent.kind is AgentKind.dagger or agent.warm_start:
            t = time.perf_counter()
            net = warm_up(setup, net, cfg.seed * 1000 + 1)
            timings["dagger"] = time.perf_counter() - t
        if agent.kind is AgentKind.dqn:
            if agent.warm_start:
                logits_as_q_values(net, agent.dqn.warm_q_scale, agent.dqn.warm_q_offset)
            t = time.perf_counter()
            best = train_dqn(setup, net, cfg.seed * 1000 + 2)
            timings["dqn"] = time.perf_counter() - t
            net, _ = load_qnet(best, setup.pairs, setup.task.name, obs_dim)
        policies[str(agent.kind)] = make_actor(net.eval(), len(setup.pairs), setup.masked)
    policies["hbatn"] = HbatnPolicy(setup.task, setup.pairs)
    policies["expert"] = CorpusExpertPolicy(setup.expert_table, setup.task, setup.pairs)
    policies["random"] = RandomPolicy(len(setup.pairs), masked=setup.masked, seed=cfg.seed)
    t = time.perf_counter()
    results = evaluate_all(setup, policies, cfg.seed + 3)
    timings["evaluation"] = time.perf_counter() - t
    write_results(setup, results, timings)
    for name, r in results.items():
        log.info(
            "%s: success %.3f, turns %.2f, return %.2f",
            name,
            r.success_rate,
            r.avg_turns,
            r.avg_return,
        )
    return results


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
@hydra_entry("findrl.train")
def main(cfg: DictConfig, out: Path) -> float:
    results = run(cfg, out)
    return next(iter(results.values())).success_rate


if __name__ == "__main__":
    main()
