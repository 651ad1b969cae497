"""The pipeline of ``python -m findrl.train +experiment=dqn_warm``, from nothing (as BenchMARL's
``experiment.py``): an :class:`Experiment` is built from the composed config
(:meth:`Experiment.prepare`: corpus → user simulator) and :meth:`Experiment.run` trains and
judges it, one short method a phase (DAgger warm-up → DQN or PPO → evaluation → results),
into Hydra's run folder:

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

The entry point (:mod:`findrl.cli.train`) only calls :func:`run`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from torch import nn
from torchrl.envs import TransformedEnv

from findrl.config import group, logger_of
from findrl.corpus.expert_table import ExpertTable
from findrl.corpus.schema import Trial
from findrl.corpus.source import build_corpus
from findrl.envs import EldOpening
from findrl.envs.make import ErrorConfig, ErrorKind, PreconditionMode, build_env
from findrl.envs.observation import observation_dim
from findrl.evaluation import (
    SELECTION_CRITERION,
    EvalResult,
    comparison_table,
    evaluate_policy,
    participant_table,
    pool,
)
from findrl.evaluation.regret import references, references_json, regret_markdown
from findrl.evaluation.runner import CI_LEVEL, N_BOOTSTRAP
from findrl.experiment.config import AgentKind
from findrl.modules.qnet import HelQNetwork, load_qnet, logits_as_q_values
from findrl.modules.user_simulator import UserSimulator
from findrl.participants import PERSONAS, Persona, participants_of, persona
from findrl.participants.config import CORPUS
from findrl.policies import CorpusExpertPolicy, HbatnPolicy, RandomPolicy, make_actor
from findrl.task import FindTask
from findrl.task.config import task_of
from findrl.trainers import write_table1
from findrl.trainers.dagger import DaggerTrainer, corpus_examples
from findrl.trainers.dqn import DqnTrainer
from findrl.trainers.ppo import PpoTrainer
from findrl.trainers.simulator import train_simulator
from findrl.utils.atomic import atomic_write_text

#: The run's log lines keep the entry point's name (scripts grep ``findrl.train ... score``).
log = logging.getLogger("findrl.train")

#: The key of the table pooled over the held-out participants.
POOLED = "pooled"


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


@dataclass
class Experiment:
    """One run of the pipeline: what every phase needs (the task, the corpus, the simulated
    user, the expert), built from the config by :meth:`prepare`; :meth:`run` runs the phases."""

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
    #: Seconds per phase (results.md's timings line), filled by :meth:`run`.
    timings: dict[str, float] = field(default_factory=dict)

    def env(self, batch_size: int, max_turns: int, seed: int) -> TransformedEnv:
        """The env of the training participant."""
        return self.env_with(self.participant, batch_size, max_turns, seed)

    def env_with(
        self, participant: Persona | None, batch_size: int, max_turns: int, seed: int
    ) -> TransformedEnv:
        """The env with ``participant`` as ELD (None: the neural user simulator): the ``env``
        group's config (every field of it, the speed devices included) with this
        ``batch_size`` and ``max_turns``."""
        env_cfg = dataclasses.replace(
            group(self.cfg, "env"), batch_size=batch_size, max_turns=max_turns
        )
        return build_env(
            self.task,
            self.simulator,
            self.opening,
            env_cfg,
            group(self.cfg, "error"),
            group(self.cfg, "preconditions"),
            group(self.cfg, "reward"),
            seed=seed,
            participant=participant,
        )

    @property
    def masked(self) -> bool:
        return group(self.cfg, "preconditions").mode is PreconditionMode.mask

    # -- stage 1: corpus and user simulator -----------------------------------------------------
    @classmethod
    def prepare(
        cls, cfg: DictConfig, out: Path, participant: tuple[str, Persona | None] | None = None
    ) -> Experiment:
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
        return cls(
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

    def evaluator(self, seed: int) -> Callable[[nn.Module], dict[str, float]]:
        """Greedy evaluation of a network on fixed seeded episodes (used during training)."""
        run = group(self.cfg, "trainer")
        env = self.env(min(run.eval_episodes, 512), run.eval_max_turns, seed)

        def evaluate(net: nn.Module) -> dict[str, float]:
            net.eval()
            actor = make_actor(net, len(self.pairs), self.masked)
            res = evaluate_policy(
                env, actor, run.eval_episodes, run.eval_max_turns, seed=seed, n_resamples=0
            )
            return res.to_dict()

        return evaluate

    # -- stage 2: DAgger warm-up ----------------------------------------------------------------
    def warm_up(self, net: HelQNetwork, seed: int) -> HelQNetwork:
        agent = group(self.cfg, "agent")
        warm, state = self.out / "warmup.pt", self.out / "dagger_state.pt"
        resume = group(self.cfg, "trainer").resume
        if resume and warm.exists() and not state.exists():
            log.info("resume: warm-up checkpoint %s", warm)  # a run from before dagger_state.pt
        else:
            d = agent.dagger
            env = self.env(d.episodes_per_iteration, d.max_turns, seed)
            expert = CorpusExpertPolicy(self.expert_table, self.task, self.pairs)
            initial = (
                corpus_examples(self.expert_table, self.task, self.pairs) if d.corpus_data else None
            )
            trainer = DaggerTrainer(
                env,
                net,
                expert,
                d,
                self.out,
                task=self.task,
                pairs=self.pairs,
                initial=initial,
                evaluate=self.evaluator(seed + 1),
                seed=seed,
                logger=logger_of(self.cfg),
            )
            if resume and state.exists():
                trainer.load_state(state)
            if trainer.iteration < d.iterations:
                trainer.run()
        loaded, _ = load_qnet(warm, self.pairs, self.task.name, net.obs_dim)
        return loaded

    # -- stage 3: DQN ---------------------------------------------------------------------------
    def train_dqn(self, net: HelQNetwork, seed: int) -> Path:
        agent, run = group(self.cfg, "agent"), group(self.cfg, "trainer")
        env_cfg = group(self.cfg, "env")
        env = self.env(env_cfg.batch_size, env_cfg.max_turns, seed)
        trainer = DqnTrainer(
            env,
            net,
            agent.dqn,
            group(self.cfg, "buffer"),
            self.out,
            task=self.task,
            pairs=self.pairs,
            masked=self.masked,
            evaluate=self.evaluator(seed + 1),
            tensorboard=run.tensorboard,
            logger=logger_of(self.cfg),
        )
        state = self.out / "dqn_state.pt"
        if run.resume and state.exists():
            trainer.load_state(state)  # torch's stream too
        else:  # exploration and dropout draw from torch's stream: independent of what ran before
            torch.manual_seed(seed)
        return trainer.run()

    # -- stage 3 (agent.kind = ppo): PPO --------------------------------------------------------
    def train_ppo(self, net: HelQNetwork, seed: int) -> Path:
        """PPO from ``net`` (DAgger's network for a warm start: its logits are the policy's)."""
        agent, run = group(self.cfg, "agent"), group(self.cfg, "trainer")
        env_cfg = group(self.cfg, "env")
        env = self.env(env_cfg.batch_size, env_cfg.max_turns, seed)
        torch.manual_seed(seed)  # the value network's weights, sampling and minibatch order
        trainer = PpoTrainer(
            env,
            net,
            agent.ppo,
            self.out,
            task=self.task,
            pairs=self.pairs,
            masked=self.masked,
            warm_start=agent.warm_start,
            evaluate=self.evaluator(seed + 1),
            tensorboard=run.tensorboard,
        )
        state = self.out / "ppo_state.pt"
        if run.resume and state.exists():
            trainer.load_state(state)  # torch's stream too
        return trainer.run()

    # -- stage 4: evaluation against the baselines ----------------------------------------------
    def evaluate_on(
        self,
        policies: dict[str, nn.Module],
        seed: int,
        participant: Persona | None,
    ) -> dict[str, EvalResult]:
        """Every policy on the same ``seed``-ed episodes with ``participant`` as ELD.

        A policy with its own generator (``RandomPolicy``) starts each participant's evaluation
        from the generator state it had on entry, so a participant's result does not depend on
        which participants were evaluated before it.
        """
        run = group(self.cfg, "trainer")
        env = self.env_with(participant, min(run.eval_episodes, 1000), run.eval_max_turns, seed)
        refs = {
            "expert": CorpusExpertPolicy(self.expert_table, self.task, self.pairs),
            "hbatn": HbatnPolicy(self.task, self.pairs),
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

    def evaluate_all(self, policies: dict[str, nn.Module], seed: int) -> dict[str, EvalResult]:
        """Every policy on the training participant (the comparison table of results.md)."""
        return self.evaluate_on(policies, seed, self.participant)

    def cross_evaluate(
        self,
        policies: dict[str, nn.Module],
        seed: int,
        participants: dict[str, Persona | None],
    ) -> dict[str, dict[str, EvalResult]]:
        """participant -> policy -> result, on each participant's same seeded episodes, plus
        :data:`POOLED`: every policy pooled over the held-out participants (all but the training
        one; a stratified bootstrap), when there is one."""
        out = {name: self.evaluate_on(policies, seed, p) for name, p in participants.items()}
        held_out = [n for n in out if n != self.participant_name]
        if held_out:
            out[POOLED] = {k: pool([out[n][k] for n in held_out]) for k in policies}
        return out

    def _participant_heading(self, name: str, held_out: list[str]) -> str:
        if name == POOLED:
            return (
                f"### pooled over the {len(held_out)} held-out participants "
                f"({', '.join(held_out)}; equal weight, stratified bootstrap)"
            )
        if name == CORPUS:
            what = "the neural user simulator, trained on the corpus"
        else:
            chosen = self.participant if name == self.participant_name else None
            params = (chosen if chosen is not None else persona(name)).params()
            what = "persona: " + (
                ", ".join(f"{k}={v}" for k, v in params.items() if v is not None) or "defaults"
            )
        role = (
            "the training participant (not held out)"
            if name == self.participant_name
            else "held out (not seen in training)"
        )
        return f"### {name} ({what}): {role}"

    def results_markdown(
        self,
        results: dict[str, EvalResult],
        cross: dict[str, dict[str, EvalResult]] | None,
        title: str,
        timings: dict[str, float] | None = None,
    ) -> str:
        """The results document: ``results`` on the training participant in the paper's layout,
        then ``cross`` (from :meth:`cross_evaluate`) one table per participant and the pooled
        one."""
        cfg = self.cfg
        first = next(iter(results.values()))
        lines = [
            f"# {title}",
            "",
            f"Task `{self.task.name}`, seed {cfg.seed}, error {_error_text(group(cfg, 'error'))}, "
            f"preconditions {cfg.preconditions.mode}, "
            f"observation {cfg.env.observation}. "
            f"Evaluation: {first.n_episodes} seeded episodes (seed {first.seed}) per participant, "
            f"the same for every policy, success within {first.max_turns} turns. "
            f"Trained against: {self.participant_name}.",
            "",
            f"Selection (best.pt) and ranking: {SELECTION_CRITERION}. Cells read "
            f"`mean [low, high]`: a {100 * CI_LEVEL:.0f}% percentile bootstrap interval over "
            f"episodes ({N_BOOTSTRAP:,} resamples, seeded), within this one run (seed "
            f"{cfg.seed}); `python -m findrl.report` gives intervals over seeds.",
            "",
            f"## On the training participant ({self.participant_name})",
            "",
            comparison_table(results),
        ]
        if cross:
            held_out = [n for n in cross if n not in (self.participant_name, POOLED)]
            lines += ["", "## Cross-evaluation"]
            for name, table in cross.items():
                lines += [
                    "",
                    self._participant_heading(name, held_out),
                    "",
                    participant_table(table),
                ]
        tables = cross or {self.participant_name: results}
        if group(self.cfg, "trainer").regret:
            lines += ["", regret_markdown(references(self, first.seed, tables), tables)]
        else:
            lines += ["", "## Regret", "", "Not computed (`trainer.regret=false`)."]
        if timings:
            lines += ["", "Timings (s): " + ", ".join(f"{k} {v:.1f}" for k, v in timings.items())]
        if (self.out / "table1.md").exists():
            lines += ["", (self.out / "table1.md").read_text()]
        return "\n".join(lines) + "\n"

    def results_json(
        self,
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
                    for p, table in (cross or {self.participant_name: results}).items()
                },
                "training_participant": self.participant_name,
                "selection_criterion": SELECTION_CRITERION,
                "eval_seed": first.seed,
                "regret_references": (
                    references_json(self, first.seed, cross or {self.participant_name: results})
                    if group(self.cfg, "trainer").regret
                    else {}
                ),
                "timings_s": timings or {},
                "config": OmegaConf.to_container(self.cfg, resolve=True),
                # as composed, interpolations kept: what python -m findrl.report groups runs by
                "config_unresolved": OmegaConf.to_container(self.cfg, resolve=False),
            },
            indent=2,
            default=str,
        )

    def write_results(
        self,
        results: dict[str, EvalResult],
        timings: dict[str, float],
        cross: dict[str, dict[str, EvalResult]] | None = None,
    ) -> None:
        """results.md and results.json in the run folder (atomically); see
        :func:`results_markdown` and :func:`results_json`."""
        cfg = self.cfg
        title = f"findrl run: agent {cfg.agent.kind}" + (
            " (warm start)" if cfg.agent.kind in ("dqn", "ppo") and cfg.agent.warm_start else ""
        )
        md = self.results_markdown(results, cross, title, timings)
        atomic_write_text(self.out / "results.md", md)
        atomic_write_text(self.out / "results.json", self.results_json(results, cross, timings))

    def train_agent(self) -> dict[str, nn.Module]:
        """The ``agent`` group's trained policy (DAgger warm-up, then DQN or PPO), as a greedy
        actor by its kind's name; none for a baseline (``hbatn``, ``expert``)."""
        cfg, agent = self.cfg, group(self.cfg, "agent")
        obs_dim = observation_dim(len(self.task.dialogue_acts))
        if agent.kind not in (AgentKind.dqn, AgentKind.dagger, AgentKind.ppo):
            return {}
        torch.manual_seed(cfg.seed)  # the initial weights, whether the simulator was trained
        net = HelQNetwork(obs_dim, len(self.pairs), agent.network)
        if agent.kind is AgentKind.dagger or agent.warm_start:
            with self.timed("dagger"):
                net = self.warm_up(net, cfg.seed * 1000 + 1)
        if agent.kind is AgentKind.dqn:
            if agent.warm_start:
                logits_as_q_values(net, agent.dqn.warm_q_scale, agent.dqn.warm_q_offset)
            with self.timed("dqn"):
                best = self.train_dqn(net, cfg.seed * 1000 + 2)
            net, _ = load_qnet(best, self.pairs, self.task.name, obs_dim)
        if agent.kind is AgentKind.ppo:  # best.pt holds the policy's logits: greedy = argmax
            with self.timed("ppo"):
                best = self.train_ppo(net, cfg.seed * 1000 + 2)
            net, _ = load_qnet(best, self.pairs, self.task.name, obs_dim)
        return {str(agent.kind): make_actor(net.eval(), len(self.pairs), self.masked)}

    def baselines(self) -> dict[str, nn.Module]:
        """HBATN, the corpus expert and a random policy (seeded by the run's seed)."""
        return {
            "hbatn": HbatnPolicy(self.task, self.pairs),
            "expert": CorpusExpertPolicy(self.expert_table, self.task, self.pairs),
            "random": RandomPolicy(len(self.pairs), masked=self.masked, seed=self.cfg.seed),
        }

    @contextlib.contextmanager
    def timed(self, phase: str) -> Iterator[None]:
        """Adds the seconds of the ``with`` block to :attr:`timings` under ``phase``."""
        t = time.perf_counter()
        yield
        self.timings[phase] = time.perf_counter() - t

    def run(self) -> dict[str, EvalResult]:
        """Train the agent, judge it against the baselines on every evaluation participant,
        write results.md and results.json; returns the results on the training participant."""
        policies = {**self.train_agent(), **self.baselines()}
        with self.timed("evaluation"):
            cross = self.cross_evaluate(policies, self.cfg.seed + 3, eval_participants(self.cfg))
            results = cross[self.participant_name]
        self.write_results(results, self.timings, cross)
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


def run(cfg: DictConfig, out: Path) -> dict[str, EvalResult]:
    """The whole pipeline of ``cfg`` into the run folder ``out`` (see the module docstring);
    ``trainer.seeds`` > 1 runs :func:`findrl.experiment.multiseed.run_multiseed` instead."""
    if group(cfg, "trainer").seeds > 1:
        from findrl.experiment.multiseed import run_multiseed  # it builds on this module

        return run_multiseed(cfg, out)
    torch.set_num_threads(group(cfg, "trainer").threads)
    torch.manual_seed(cfg.seed)
    t = time.perf_counter()
    experiment = Experiment.prepare(cfg, out)
    experiment.timings["corpus+simulator"] = time.perf_counter() - t
    return experiment.run()


def _error_text(error: ErrorConfig) -> str:
    if error.kind is ErrorKind.perception:
        return f"perception (profile {error.profile})"
    return f"p_ot={error.p_ot} p_l={error.p_l}"
