"""``python -m findrl.train +experiment=dqn_warm``: the whole pipeline, from nothing.

corpus → user simulator → DAgger warm-up → DQN → evaluation, into Hydra's run folder:

* ``simulator.pt``, ``table1.md``: the user simulator and its Table 1,
* ``dagger/iter_NN.pt``, ``warmup.pt``, ``dagger.csv``/``.png``: the warm-up (paper Fig. 3),
* ``best.pt``, ``final.pt``, ``dqn_state.pt``, ``dqn.csv``/``.png``, ``tensorboard/``: DQN
  (paper Fig. 4); ``dqn_state.pt`` lets ``trainer.resume=true`` continue an interrupted run;
  with ``agent=ppo``, PPO instead (``ppo_state.pt``, ``ppo.csv``/``.png``, the same checkpoints),
* ``results.md``, ``results.json``: the trained policy against HBATN, the corpus expert and a
  random policy on the same seeded episodes: on the training participant, then on every
  participant of ``trainer.eval_participants`` (the neural simulator ``corpus`` and the
  held-out personas) and pooled over the held-out ones, each measure with its 95% bootstrap
  interval; policies ranked by :func:`~findrl.evaluation.selection_score`.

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
from findrl.config import (
    AgentKind,
    ErrorConfig,
    ErrorKind,
    PreconditionMode,
    group,
    logger_of,
    register_schemas,
)
from findrl.corpus.expert_table import ExpertTable
from findrl.corpus.schema import Trial
from findrl.entry import hydra_entry, task_of
from findrl.envs import EldOpening, FindEnvConfig
from findrl.envs.observation import observation_dim
from findrl.evaluation import (
    SELECTION_CRITERION,
    EvalResult,
    comparison_table,
    evaluate_policy,
    participant_table,
    pool,
)
from findrl.evaluation.evaluate import CI_LEVEL, N_BOOTSTRAP
from findrl.modules.qnet import HelQNetwork, load_qnet, logits_as_q_values
from findrl.modules.user_simulator import UserSimulator
from findrl.participants import PERSONAS, Persona, participants_of, persona
from findrl.participants.config import CORPUS
from findrl.paths import CONF_DIR
from findrl.policies import CorpusExpertPolicy, HbatnPolicy, RandomPolicy
from findrl.task import FindTask
from findrl.trainers import write_table1
from findrl.trainers.dagger import DaggerTrainer, corpus_examples
from findrl.trainers.dqn import DqnTrainer, make_actor
from findrl.trainers.ppo import PpoTrainer
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger("findrl.train")
register_schemas()

#: The key of the table pooled over the held-out participants.
POOLED = "pooled"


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
    #: The participant training runs against (None: the neural user simulator).
    participant: Persona | None = None
    participant_name: str = CORPUS

    def env(self, batch_size: int, max_turns: int, seed: int):
        """The env of the training participant."""
        return self.env_with(self.participant, batch_size, max_turns, seed)

    def env_with(self, participant: Persona | None, batch_size: int, max_turns: int, seed: int):
        """The env with ``participant`` as ELD (None: the neural user simulator)."""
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
            participant=participant,
        )

    @property
    def masked(self) -> bool:
        return group(self.cfg, "preconditions").mode is PreconditionMode.mask


# -- participants ------------------------------------------------------------------------------
def training_participant(cfg: DictConfig) -> tuple[str, Persona | None]:
    """The ``participant`` group's one participant (default: the neural simulator)."""
    chosen = participants_of(cfg)
    if len(chosen) != 1:
        raise ValueError(
            f"participant = {', '.join(chosen)}: training runs against one participant; "
            "judge on several with trainer.eval_participants"
        )
    return next(iter(chosen.items()))


def eval_participants(cfg: DictConfig) -> dict[str, Persona | None]:
    """The participants results.md evaluates on: the training one first, then those of
    ``trainer.eval_participants`` (``all``: ``corpus`` and every persona, default parameters;
    the training persona keeps its configured ones)."""
    names = group(cfg, "trainer").eval_participants
    names = [CORPUS, *PERSONAS] if names == "all" else [names] if isinstance(names, str) else names
    name, chosen = training_participant(cfg)
    out: dict[str, Persona | None] = {name: chosen}
    for n in names:
        if n not in out:
            out[n] = None if n == CORPUS else persona(n)
    return out


# -- stage 1: corpus and user simulator ------------------------------------------------------
def prepare(
    cfg: DictConfig, out: Path, participant: tuple[str, Persona | None] | None = None
) -> Setup:
    """The task, corpus, simulator and expert of ``cfg``; ``participant`` (name, persona) is
    the training participant (default: the ``participant`` group's one)."""
    task = task_of(cfg)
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
    name, chosen = participant if participant is not None else training_participant(cfg)
    return Setup(
        cfg,
        out,
        task,
        trials,
        simulator,
        opening,
        ExpertTable.from_trials(trials, task),
        pairs,
        participant=chosen,
        participant_name=name,
    )


def evaluator(setup: Setup, seed: int):
    """Greedy evaluation of a network on fixed seeded episodes (used during training)."""
    run = group(setup.cfg, "trainer")
    env = setup.env(min(run.eval_episodes, 512), run.eval_max_turns, seed)

    def evaluate(net: nn.Module) -> dict[str, float]:
        net.eval()
        actor = make_actor(net, len(setup.pairs), setup.masked)
        res = evaluate_policy(
            env, actor, run.eval_episodes, run.eval_max_turns, seed=seed, n_resamples=0
        )
        return res.to_dict()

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
            logger=logger_of(setup.cfg),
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
        logger=logger_of(setup.cfg),
    )
    state = setup.out / "dqn_state.pt"
    if run.resume and state.exists():
        trainer.load_state(state)  # torch's stream too
    else:  # exploration and dropout draw from torch's stream: independent of what ran before
        torch.manual_seed(seed)
    return trainer.run()


# -- stage 3 (agent.kind = ppo): PPO -------------------------------------------------------------
def train_ppo(setup: Setup, net: HelQNetwork, seed: int) -> Path:
    """PPO from ``net`` (DAgger's network for a warm start: its logits are the policy's)."""
    agent, run = group(setup.cfg, "agent"), group(setup.cfg, "trainer")
    env_cfg = group(setup.cfg, "env")
    env = setup.env(env_cfg.batch_size, env_cfg.max_turns, seed)
    torch.manual_seed(seed)  # the value network's weights, sampling and minibatch order
    trainer = PpoTrainer(
        env,
        net,
        agent.ppo,
        setup.out,
        task=setup.task,
        pairs=setup.pairs,
        masked=setup.masked,
        warm_start=agent.warm_start,
        evaluate=evaluator(setup, seed + 1),
        tensorboard=run.tensorboard,
    )
    state = setup.out / "ppo_state.pt"
    if run.resume and state.exists():
        trainer.load_state(state)  # torch's stream too
    return trainer.run()


# -- stage 4: evaluation against the baselines -------------------------------------------------
def evaluate_on(
    setup: Setup,
    policies: dict[str, nn.Module],
    seed: int,
    participant: Persona | None,
) -> dict[str, EvalResult]:
    """Every policy on the same ``seed``-ed episodes with ``participant`` as ELD.

    A policy with its own generator (``RandomPolicy``) starts each participant's evaluation
    from the generator state it had on entry, so a participant's result does not depend on
    which participants were evaluated before it.
    """
    run = group(setup.cfg, "trainer")
    env = setup.env_with(participant, min(run.eval_episodes, 1000), run.eval_max_turns, seed)
    refs = {
        "expert": CorpusExpertPolicy(setup.expert_table, setup.task, setup.pairs),
        "hbatn": HbatnPolicy(setup.task, setup.pairs),
    }
    out = {}
    for name, p in policies.items():
        gen = getattr(p, "generator", None)
        state = gen.get_state() if isinstance(gen, torch.Generator) else None
        out[name] = evaluate_policy(
            env, p, run.eval_episodes, run.eval_max_turns, seed=seed, reference_policies=refs
        )
        if state is not None:
            gen.set_state(state)
    return out


def evaluate_all(setup: Setup, policies: dict[str, nn.Module], seed: int) -> dict[str, EvalResult]:
    """Every policy on the training participant (the comparison table of results.md)."""
    return evaluate_on(setup, policies, seed, setup.participant)


def cross_evaluate(
    setup: Setup,
    policies: dict[str, nn.Module],
    seed: int,
    participants: dict[str, Persona | None],
) -> dict[str, dict[str, EvalResult]]:
    """participant -> policy -> result, on each participant's same seeded episodes, plus
    :data:`POOLED`: every policy pooled over the held-out participants (all but the training
    one; a stratified bootstrap), when there is one."""
    out = {name: evaluate_on(setup, policies, seed, p) for name, p in participants.items()}
    held_out = [n for n in out if n != setup.participant_name]
    if held_out:
        out[POOLED] = {k: pool([out[n][k] for n in held_out]) for k in policies}
    return out


def _participant_heading(setup: Setup, name: str, held_out: list[str]) -> str:
    if name == POOLED:
        return (
            f"### pooled over the {len(held_out)} held-out participants "
            f"({', '.join(held_out)}; equal weight, stratified bootstrap)"
        )
    if name == CORPUS:
        what = "the neural user simulator, trained on the corpus"
    else:
        chosen = setup.participant if name == setup.participant_name else None
        params = (chosen if chosen is not None else persona(name)).params()
        what = "persona: " + (
            ", ".join(f"{k}={v}" for k, v in params.items() if v is not None) or "defaults"
        )
    role = (
        "the training participant (not held out)"
        if name == setup.participant_name
        else "held out (not seen in training)"
    )
    return f"### {name} ({what}): {role}"


def results_markdown(
    setup: Setup,
    results: dict[str, EvalResult],
    cross: dict[str, dict[str, EvalResult]] | None,
    title: str,
    timings: dict[str, float] | None = None,
) -> str:
    """The results document: ``results`` on the training participant in the paper's layout,
    then ``cross`` (from :func:`cross_evaluate`) one table per participant and the pooled one."""
    cfg = setup.cfg
    first = next(iter(results.values()))
    lines = [
        f"# {title}",
        "",
        f"Task `{setup.task.name}`, seed {cfg.seed}, error {_error_text(group(cfg, 'error'))}, "
        f"preconditions {cfg.preconditions.mode}, "
        f"observation {cfg.env.observation}. "
        f"Evaluation: {first.n_episodes} seeded episodes (seed {first.seed}) per participant, "
        f"the same for every policy, success within {first.max_turns} turns. "
        f"Trained against: {setup.participant_name}.",
        "",
        f"Selection (best.pt) and ranking: {SELECTION_CRITERION}. Cells read "
        f"`mean [low, high]`: a {100 * CI_LEVEL:.0f}% percentile bootstrap interval over "
        f"episodes ({N_BOOTSTRAP:,} resamples, seeded), within this one run (seed "
        f"{cfg.seed}); `python -m findrl.report` gives intervals over seeds.",
        "",
        f"## On the training participant ({setup.participant_name})",
        "",
        comparison_table(results),
    ]
    if cross:
        held_out = [n for n in cross if n not in (setup.participant_name, POOLED)]
        lines += ["", "## Cross-evaluation"]
        for name, table in cross.items():
            lines += ["", _participant_heading(setup, name, held_out), "", participant_table(table)]
    if timings:
        lines += ["", "Timings (s): " + ", ".join(f"{k} {v:.1f}" for k, v in timings.items())]
    if (setup.out / "table1.md").exists():
        lines += ["", (setup.out / "table1.md").read_text()]
    return "\n".join(lines) + "\n"


def results_json(
    setup: Setup,
    results: dict[str, EvalResult],
    cross: dict[str, dict[str, EvalResult]] | None,
    timings: dict[str, float] | None = None,
) -> str:
    """results.json: ``results`` (policy -> measures on the training participant),
    ``participants`` (participant -> policy -> measures, :data:`POOLED` included), what
    was selected by, the evaluation's seed, the timings and the composed config (resolved, and
    as composed: ``${seed}`` kept, so runs that differ only by the seed have the same one)."""
    first = next(iter(results.values()))
    return json.dumps(
        {
            "results": {k: r.to_dict() for k, r in results.items()},
            "participants": {
                p: {k: r.to_dict() for k, r in table.items()}
                for p, table in (cross or {setup.participant_name: results}).items()
            },
            "training_participant": setup.participant_name,
            "selection_criterion": SELECTION_CRITERION,
            "eval_seed": first.seed,
            "timings_s": timings or {},
            "config": OmegaConf.to_container(setup.cfg, resolve=True),
            # as composed, interpolations kept: what python -m findrl.report groups runs by
            "config_unresolved": OmegaConf.to_container(setup.cfg, resolve=False),
        },
        indent=2,
        default=str,
    )


def _error_text(error: ErrorConfig) -> str:
    if error.kind is ErrorKind.perception:
        return f"perception (profile {error.profile})"
    return f"p_ot={error.p_ot} p_l={error.p_l}"


def write_results(
    setup: Setup,
    results: dict[str, EvalResult],
    timings: dict[str, float],
    cross: dict[str, dict[str, EvalResult]] | None = None,
) -> None:
    """results.md and results.json in the run folder (atomically); see
    :func:`results_markdown` and :func:`results_json`."""
    cfg = setup.cfg
    title = f"findrl run: agent {cfg.agent.kind}" + (
        " (warm start)" if cfg.agent.kind in ("dqn", "ppo") and cfg.agent.warm_start else ""
    )
    md = results_markdown(setup, results, cross, title, timings)
    atomic_write_text(setup.out / "results.md", md)
    atomic_write_text(setup.out / "results.json", results_json(setup, results, cross, timings))


def run(cfg: DictConfig, out: Path) -> dict[str, EvalResult]:
    if group(cfg, "trainer").seeds > 1:  # trainer.seeds=N: N seeds at once (multiseed)
        from findrl.trainers.multiseed import run_multiseed

        return run_multiseed(cfg, out)
    torch.set_num_threads(group(cfg, "trainer").threads)
    torch.manual_seed(cfg.seed)
    timings: dict[str, float] = {}
    t = time.perf_counter()
    setup = prepare(cfg, out)
    timings["corpus+simulator"] = time.perf_counter() - t
    agent = group(cfg, "agent")
    obs_dim = observation_dim(len(setup.task.dialogue_acts))
    policies: dict[str, nn.Module] = {}
    if agent.kind in (AgentKind.dqn, AgentKind.dagger, AgentKind.ppo):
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
        if agent.kind is AgentKind.ppo:  # best.pt holds the policy's logits: greedy = argmax
            t = time.perf_counter()
            best = train_ppo(setup, net, cfg.seed * 1000 + 2)
            timings["ppo"] = time.perf_counter() - t
            net, _ = load_qnet(best, setup.pairs, setup.task.name, obs_dim)
        policies[str(agent.kind)] = make_actor(net.eval(), len(setup.pairs), setup.masked)
    policies["hbatn"] = HbatnPolicy(setup.task, setup.pairs)
    policies["expert"] = CorpusExpertPolicy(setup.expert_table, setup.task, setup.pairs)
    policies["random"] = RandomPolicy(len(setup.pairs), masked=setup.masked, seed=cfg.seed)
    t = time.perf_counter()
    cross = cross_evaluate(setup, policies, cfg.seed + 3, eval_participants(cfg))
    results = cross[setup.participant_name]
    timings["evaluation"] = time.perf_counter() - t
    write_results(setup, results, timings, cross)
    for name, r in results.items():
        log.info(
            "%s: score %.2f, success %.3f, turns %.2f, return %.2f",
            name,
            r.score,
            r.success_rate,
            r.avg_turns,
            r.avg_return,
        )
    return results


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base=None)
@hydra_entry("findrl.train")  # the whole config is checked before the corpus is generated
def main(cfg: DictConfig, out: Path) -> float:
    """Returns the trained (first) policy's selection score, for Hydra sweepers."""
    results = run(cfg, out)
    return next(iter(results.values())).score


if __name__ == "__main__":
    main()
