"""findrl's agents against Stable-Baselines3 DQN and PPO on the same env and the same evaluation.

    pip install -e .[bench]        # stable-baselines3
    python bench/vs_sb3.py [--seeds 0 1 2] [--budget 20000] [--out outputs/bench_vs_sb3] [--quick]

The same task for everyone: the ``find_study`` task, the default user simulator (trained on the
default synthetic corpus, cached), error 0.25, the precondition penalty, the paper's reward and
20 turns. findrl's agents (``--agents``: any DQN/PPO experiment of conf/experiment/; by default
``dqn_warm_quick``, the warm start tuned for time to success (3 DAgger iterations of 100
minibatch steps, DQN from ε 0.1, evaluated at its start and every 50 episodes),
``dqn_warm_fast``, dqn_warm's very policy with DAgger stopped at its warm-up checkpoint, and
``ppo_warm``) train on the batched FindEnv through findrl's own trainers (DAgger, then
DqnTrainer / PpoTrainer; they write their CSVs and checkpoints as in a run, but no PNG
figure: ``plot=False``, as SB3 draws none); SB3's learn on
``gymnasium.make("findrl/Find-v0")`` (the same FindEnv logic, one episode at a time, with the
very same simulator object).

The same evaluation for everyone: findrl's ``evaluate_policy`` on the batched env, greedy, on
fixed seeded episodes (the same for every agent and seed):

* **periodic** (``--eval-episodes`` episodes, seed ``PERIODIC_EVAL_SEED``): findrl's trainers
  call it at their own boundaries (every ``agent.dqn.eval_every`` episodes), SB3 through a
  callback whenever ``--eval-interval`` seconds of training CPU time have passed since its
  last evaluation (and at the end): about findrl's spacing, on a quiet or a loaded machine.
  Each agent keeps the evaluated policy with the best
  :func:`~findrl.evaluation.selection_score` (findrl's best.pt rule, applied to SB3 too).
* **final** (the same number of episodes, seed ``FINAL_EVAL_SEED``, not the periodic one):
  the kept policy. Its mean return, success, turns and non-eligible moves per episode
  (findrl's eligibility rules) are the table's figures.

Time to ``--target`` success (0.96): the agent's training time (from its first line of
training: DAgger included for findrl; env construction and the simulator excluded for all)
at the first periodic evaluation that reaches it, as wall time and as this process's CPU time
(one torch thread: the CPU time is what a quiet machine's wall time would be, so compare that
one when other processes share the cores). The time spent evaluating is **excluded** for
every agent (both clocks stop while the evaluation runs). Its resolution is the spacing of the
evaluations, reported per agent (``eval spacing``, CPU s); ``SB3/findrl (CPU, lower)`` takes
each SB3 seed's time at its last evaluation *before* the target instead (the target was reached
after it), so the resolution counts in SB3's favour there.

Over seeds: mean ± 95% t-interval. ``SB3/findrl`` is the mean SB3 time over the best findrl
agent's (the findrl agent with the highest mean final return), by wall and by CPU time. A
seed that never reaches the target counts its whole training time, as a lower bound (the cell
says ``≥``).

One torch thread; agents run one at a time in this process. Writes ``vs_sb3.md`` and
``vs_sb3.json`` (atomically, after every run, so an interrupted one keeps what it did) under
``--out``.

``--resume`` keeps the (agent, seed) runs already in ``--out``'s ``vs_sb3.json`` and runs only
the missing ones, then rebuilds the table from all of them (e.g. SB3's seeds in one process,
findrl's agents later in another; ``--redo AGENT`` drops that agent's kept runs first;
``--also FILE ...`` keeps the runs of more vs_sb3.json files, e.g. seeds run in parallel). The
file must have been written with the same settings (task, error, turns, ``--budget``,
``--target``, ``--eval-episodes``, ``--eval-interval``, the evaluation seeds, and, where it holds
findrl or SB3 runs, the same findrl overrides or SB3 keyword arguments), else it is an error
naming the setting.
"""

from __future__ import annotations

import argparse
import copy
import itertools
import json
import logging
import math
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import torch
from omegaconf import DictConfig
from torch import nn

from findrl.config import compose, group, logger_of
from findrl.corpus.expert_table import ExpertTable
from findrl.corpus.source import build_corpus
from findrl.envs import EldOpening, FindEnvConfig
from findrl.envs.make import build_env
from findrl.envs.observation import observation_dim
from findrl.envs.rewards import RewardConfig
from findrl.evaluation import EvalResult, evaluate_policy, selection_score
from findrl.experiment.config import AgentKind
from findrl.modules.qnet import HelQNetwork, load_qnet, logits_as_q_values
from findrl.paths import CONF_DIR
from findrl.policies import CorpusExpertPolicy
from findrl.task import load_task
from findrl.trainers.dagger import DaggerTrainer, corpus_examples
from findrl.trainers.dqn import DqnTrainer, make_actor
from findrl.trainers.ppo import PpoTrainer
from findrl.trainers.simulator import default_simulator
from findrl.utils.atomic import atomic_write_text

log = logging.getLogger("bench.vs_sb3")

Sb3Agent = Literal["sb3_dqn", "sb3_ppo"]
SB3_AGENTS: tuple[str, ...] = ("sb3_dqn", "sb3_ppo")
DEFAULT_AGENTS = ("dqn_warm_quick", "dqn_warm_fast", "ppo_warm", "sb3_dqn", "sb3_ppo")

TASK = "find_study"
ERROR = 0.25
MAX_TURNS = 20
PERIODIC_EVAL_SEED = 10_001
FINAL_EVAL_SEED = 10_003
#: --quick: small budgets everywhere (a smoke run of a minute or two).
QUICK_FINDRL = [
    "agent.dagger.iterations=2",
    "agent.dagger.warmup_iteration=2",
    "agent.dqn.episodes=300",
    "agent.dqn.eval_every=100",
    "agent.dqn.learning_starts=256",
    "agent.dqn.eps_decay_episodes=150",
    "agent.ppo.episodes=300",
    "agent.ppo.eval_every=100",
]
QUICK_BUDGET = 1500

SB3_MISSING = (
    "bench/vs_sb3.py needs stable-baselines3: install findrl's `bench` extra "
    "(pip install -e .[bench])"
)


def findrl_agents() -> tuple[str, ...]:
    """findrl's agents: the DQN and PPO experiments of conf/experiment/ (+experiment=NAME)."""
    return tuple(
        sorted(
            p.stem
            for p in (CONF_DIR / "experiment").glob("*.yaml")
            if p.stem.startswith(("dqn_", "ppo_")) and p.stem != "dqn_perception"
        )
    )


def sb3_available() -> bool:
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        return False
    return True


# -- the shared world ------------------------------------------------------------------------------
@dataclass
class World:
    """The task, corpus, simulator and evaluation env every agent shares."""

    cfg: DictConfig  # the composed root config (defaults); the env groups come from it
    task: Any
    trials: list
    simulator: Any
    opening: EldOpening
    eval_env: Any
    eval_episodes: int

    def env(self, cfg: DictConfig, batch_size: int, max_turns: int, seed: int):
        env_cfg = group(cfg, "env")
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
            group(cfg, "error"),
            group(cfg, "preconditions"),
            group(cfg, "reward"),
            seed=seed,
        )


def make_world(eval_episodes: int, simulator: Any = None) -> World:
    """The shared world; ``simulator`` (default: findrl's default one, cached) for tests."""
    cfg = compose([])
    _check_same_task(cfg)
    task = load_task(TASK)
    corpus_cfg = group(cfg, "corpus")
    trials = build_corpus(task, corpus_cfg)
    sim = simulator or default_simulator(task, corpus_cfg, group(cfg, "simulator"), trials=trials)
    opening = EldOpening.from_trials(trials, task)
    w = World(cfg, task, trials, sim, opening, None, eval_episodes)
    w.eval_env = w.env(cfg, min(eval_episodes, 1000), MAX_TURNS, 0)
    return w


def _check_same_task(cfg: DictConfig) -> None:
    """findrl's default config is the gym env's: same task, error, preconditions, reward."""
    err, pre = group(cfg, "error"), group(cfg, "preconditions")
    checks = {
        "task": (cfg.task.name, TASK),
        "error.p_ot": (err.p_ot, ERROR),
        "error.p_l": (err.p_l, ERROR),
        "preconditions.mode": (str(pre.mode), "penalty"),
        "reward": (group(cfg, "reward"), RewardConfig()),
        "env.max_turns": (cfg.env.max_turns, MAX_TURNS),
        "trainer.eval_max_turns": (cfg.trainer.eval_max_turns, MAX_TURNS),
        "env.observation": (cfg.env.observation, "paper"),
    }
    bad = {k: v for k, v in checks.items() if v[0] != v[1]}
    if bad:
        raise RuntimeError(f"findrl's defaults differ from the gym env's: {bad}")


# -- the clock and the evaluations -------------------------------------------------------------
class Clock:
    """Training wall time and this process's CPU time: the evaluations are excluded
    (``paused``). With one torch thread the CPU time is the wall time a quiet machine would
    show, so it is the figure to compare when other processes share the cores."""

    def __init__(self) -> None:
        self.t0, self.c0 = time.perf_counter(), time.process_time()
        self.excluded = self.cpu_excluded = 0.0

    def train_time(self) -> float:
        return time.perf_counter() - self.t0 - self.excluded

    def cpu_time(self) -> float:
        return time.process_time() - self.c0 - self.cpu_excluded

    def paused(self):
        clock = self

        class _Pause:
            def __enter__(self):
                self.t, self.c = time.perf_counter(), time.process_time()

            def __exit__(self, *exc):
                clock.excluded += time.perf_counter() - self.t
                clock.cpu_excluded += time.process_time() - self.c

        return _Pause()


@dataclass
class Point:
    train_s: float
    cpu_s: float
    success: float
    avg_return: float
    avg_turns: float
    score: float


@dataclass
class RunResult:
    agent: str
    seed: int
    train_s: float  # whole training time, evaluations excluded
    eval_s: float  # time spent in the periodic evaluations
    time_to_target: float | None
    cpu_s: float = math.nan  # whole training CPU time, evaluations excluded
    cpu_to_target: float | None = None
    points: list[Point] = field(default_factory=list)
    final: dict[str, float] = field(default_factory=dict)

    def cpu_before_target(self, target: float) -> float:
        """The CPU time of the last evaluation before the first one that reached ``target``
        (0 where the first did; the whole training CPU time where none did): the target was
        reached after it, so this bounds the time to target from below (its resolution)."""
        before = 0.0
        for p in self.points:
            if p.success >= target:
                return before
            before = p.cpu_s
        return self.cpu_s

    @property
    def eval_spacing(self) -> float:
        ts = [p.cpu_s for p in self.points]  # CPU s between evaluations
        gaps = [b - a for a, b in itertools.pairwise(ts)]
        return statistics.median(gaps) if gaps else math.nan


class Tracker:
    """The periodic evaluation of one run: records points, time to target, keeps the best."""

    def __init__(self, world: World, clock: Clock, target: float) -> None:
        self.world, self.clock, self.target = world, clock, target
        self.points: list[Point] = []
        self.time_to_target: float | None = None
        self.cpu_to_target: float | None = None
        self.best_score: float | None = None
        self.best_state: dict[str, torch.Tensor] | None = None

    def evaluate(self, policy: Callable, state: Callable[[], dict] | None = None) -> dict:
        t, c = self.clock.train_time(), self.clock.cpu_time()
        with self.clock.paused():
            res = evaluate_policy(
                self.world.eval_env,
                policy,
                self.world.eval_episodes,
                MAX_TURNS,
                seed=PERIODIC_EVAL_SEED,
                n_resamples=0,
            ).to_dict()
            score = selection_score(res)
            self.points.append(
                Point(
                    t,
                    c,
                    res["eval/success_rate"],
                    res["eval/avg_return"],
                    res["eval/avg_turns"],
                    score,
                )
            )
            if self.time_to_target is None and res["eval/success_rate"] >= self.target:
                self.time_to_target, self.cpu_to_target = t, c
            log.info(
                "eval at %.1f s (CPU %.1f s) of training: success %.3f, return %.3f, turns %.2f",
                t,
                c,
                res["eval/success_rate"],
                res["eval/avg_return"],
                res["eval/avg_turns"],
            )
            if state is not None and (self.best_score is None or score > self.best_score):
                self.best_score, self.best_state = score, copy.deepcopy(state())
        return res


def final_figures(world: World, policy: Callable) -> dict[str, float]:
    r: EvalResult = evaluate_policy(
        world.eval_env,
        policy,
        world.eval_episodes,
        MAX_TURNS,
        seed=FINAL_EVAL_SEED,
        n_resamples=0,
    )
    return {
        "return": r.avg_return,
        "success": r.success_rate,
        "turns": r.avg_turns,
        "non_eligible_per_episode": r.non_eligible * r.avg_turns,
        "precondition_violations_per_episode": r.precondition_violations * r.avg_turns,
        "score": r.score,
    }


# -- findrl ------------------------------------------------------------------------------------
def run_findrl(
    world: World,
    experiment: str,
    seed: int,
    out: Path,
    target: float,
    overrides: Sequence[str] = (),
) -> RunResult:
    """``+experiment=<experiment>`` through findrl's trainers (train.py's stages, with the
    periodic evaluation timed and recorded here instead of findrl.train's evaluator)."""
    cfg = compose(
        [f"+experiment={experiment}", f"seed={seed}", "trainer.tensorboard=false", *overrides]
    )
    agent = group(cfg, "agent")
    masked = str(cfg.preconditions.mode) == "mask"
    task, pairs = world.task, list(world.task.hel_pairs)
    out.mkdir(parents=True, exist_ok=True)
    obs_dim = observation_dim(len(task.dialogue_acts))
    torch.manual_seed(seed)
    clock = Clock()  # from the first line of training
    tracker = Tracker(world, clock, target)

    def evaluate(net: nn.Module) -> dict[str, float]:
        net.eval()
        return tracker.evaluate(make_actor(net, len(pairs), masked))

    net = HelQNetwork(obs_dim, len(pairs), agent.network)
    if agent.warm_start:
        d = agent.dagger
        s = seed * 1000 + 1
        expert_table = ExpertTable.from_trials(world.trials, task)
        dagger = DaggerTrainer(
            world.env(cfg, d.episodes_per_iteration, d.max_turns, s),
            net,
            CorpusExpertPolicy(expert_table, task, pairs),
            d,
            out,
            task=task,
            pairs=pairs,
            initial=corpus_examples(expert_table, task, pairs) if d.corpus_data else None,
            evaluate=None,  # only logging in the pipeline; warmup.pt is a fixed iteration
            seed=s,
            logger=logger_of(cfg),
            plot=False,
        )
        dagger.run()
        net, _ = load_qnet(out / "warmup.pt", pairs, task.name, obs_dim)
    s = seed * 1000 + 2
    env = world.env(cfg, cfg.env.batch_size, cfg.env.max_turns, s)
    if agent.kind is AgentKind.dqn:
        if agent.warm_start:
            logits_as_q_values(net, agent.dqn.warm_q_scale, agent.dqn.warm_q_offset)
        trainer: Any = DqnTrainer(
            env,
            net,
            agent.dqn,
            group(cfg, "buffer"),
            out,
            task=task,
            pairs=pairs,
            masked=masked,
            evaluate=evaluate,
            tensorboard=False,
            plot=False,
            logger=logger_of(cfg),
        )
        torch.manual_seed(s)
    elif agent.kind is AgentKind.ppo:
        torch.manual_seed(s)
        trainer = PpoTrainer(
            env,
            net,
            agent.ppo,
            out,
            task=task,
            pairs=pairs,
            masked=masked,
            warm_start=agent.warm_start,
            evaluate=evaluate,
            tensorboard=False,
            plot=False,
        )
    else:
        raise ValueError(f"experiment {experiment!r}: agent.kind {agent.kind} is not dqn or ppo")
    best = trainer.run()
    train_s, cpu_s = clock.train_time(), clock.cpu_time()
    kept, _ = load_qnet(best, pairs, task.name, obs_dim)
    final = final_figures(world, make_actor(kept.eval(), len(pairs), masked))
    return RunResult(
        experiment,
        seed,
        train_s,
        clock.excluded,
        tracker.time_to_target,
        cpu_s,
        tracker.cpu_to_target,
        tracker.points,
        final,
    )


# -- SB3 ---------------------------------------------------------------------------------------
class Sb3Policy:
    """An SB3 model as a findrl policy (greedy): reads ``observation``, writes ``action``."""

    def __init__(self, model: Any) -> None:
        self.model = model

    def __call__(self, td):
        pol = self.model.policy
        was = pol.training
        pol.set_training_mode(False)
        with torch.no_grad():
            a = pol._predict(td.get("observation").float(), deterministic=True)
        pol.set_training_mode(was)
        td.set("action", a.reshape(td.batch_size).long())
        return td


#: SB3's hyper-parameters: its defaults, but for DQN's schedule, which a 1M-step default
#: (target copy every 10,000 steps, ε over 10% of the budget) would not fit in this budget.
SB3_KWARGS: dict[str, dict[str, Any]] = {
    "sb3_dqn": {
        "learning_starts": 1000,
        "target_update_interval": 500,
        "exploration_fraction": 0.3,
        "buffer_size": 50_000,
    },
    "sb3_ppo": {},
}


def run_sb3(
    world: World,
    agent: str,
    seed: int,
    budget: int,
    target: float,
    eval_interval: float,
    kwargs: dict[str, Any] | None = None,
) -> RunResult:
    import gymnasium
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.callbacks import BaseCallback

    env = gymnasium.make("findrl/Find-v0", simulator=world.simulator, error=ERROR)
    cls = {"sb3_dqn": DQN, "sb3_ppo": PPO}[agent]
    clock = Clock()
    tracker = Tracker(world, clock, target)
    kw = {**SB3_KWARGS[agent], **(kwargs or {})}
    model = cls("MlpPolicy", env, seed=seed, verbose=0, device="cpu", **kw)
    policy = Sb3Policy(model)

    def evaluate() -> None:
        tracker.evaluate(policy, model.policy.state_dict)

    class Periodic(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.last = 0.0

        def _on_step(self) -> bool:
            if clock.cpu_time() - self.last >= eval_interval:
                evaluate()
                self.last = clock.cpu_time()
            return True

    model.learn(total_timesteps=budget, callback=Periodic())
    evaluate()  # the end of training, as findrl's trainers do
    train_s, cpu_s = clock.train_time(), clock.cpu_time()
    model.policy.load_state_dict(tracker.best_state)
    final = final_figures(world, policy)
    env.close()
    return RunResult(
        agent,
        seed,
        train_s,
        clock.excluded,
        tracker.time_to_target,
        cpu_s,
        tracker.cpu_to_target,
        tracker.points,
        final,
    )


# -- the table ---------------------------------------------------------------------------------
_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306}
_T975 |= {9: 2.262, 10: 2.228, 15: 2.131, 20: 2.086, 30: 2.042}


def mean_ci(xs: Sequence[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95% t-interval (nan with one value)."""
    m = statistics.fmean(xs)
    if len(xs) < 2:
        return m, math.nan
    df = len(xs) - 1
    t = 1.96 if df > 30 else _T975[max(k for k in _T975 if k <= df)]
    return m, t * statistics.stdev(xs) / math.sqrt(len(xs))


def summarise(runs: Sequence[RunResult], target: float) -> dict[str, Any]:
    """Per agent: the seeds' figures, mean and 95% half-width, time to target (censored)."""
    agents: dict[str, list[RunResult]] = {}
    for r in runs:
        agents.setdefault(r.agent, []).append(r)
    out: dict[str, Any] = {}
    for name, rs in agents.items():
        times = [r.time_to_target if r.time_to_target is not None else r.train_s for r in rs]
        cpus = [r.cpu_to_target if r.cpu_to_target is not None else r.cpu_s for r in rs]
        row: dict[str, Any] = {
            "seeds": [r.seed for r in rs],
            "reached": sum(r.time_to_target is not None for r in rs),
            "time_to_target_s": mean_ci(times),
            "time_to_target_per_seed": [r.time_to_target for r in rs],
            "cpu_to_target_s": mean_ci(cpus),
            "cpu_to_target_per_seed": [r.cpu_to_target for r in rs],
            "cpu_s": mean_ci([r.cpu_s for r in rs]),
            "train_s": mean_ci([r.train_s for r in rs]),
            "eval_spacing_s": statistics.median(r.eval_spacing for r in rs),
            "cpu_before_target_s": mean_ci([r.cpu_before_target(target) for r in rs]),
        }
        for k in rs[0].final:
            row[k] = mean_ci([r.final[k] for r in rs])
            row[f"{k}_per_seed"] = [r.final[k] for r in rs]
        out[name] = row
    findrl = [a for a in out if a not in SB3_AGENTS]
    best = max(findrl, key=lambda a: out[a]["return"][0]) if findrl else None
    for name, row in out.items():
        for key, clock in (("ratio_vs_best_findrl", "time"), ("cpu_ratio_vs_best_findrl", "cpu")):
            row[key] = (
                row[f"{clock}_to_target_s"][0] / out[best][f"{clock}_to_target_s"][0]
                if best and name in SB3_AGENTS
                else None
            )
        # the resolution taken out in SB3's favour: its last evaluation before the target over
        # findrl's time to it
        row["cpu_ratio_vs_best_findrl_lower"] = (
            row["cpu_before_target_s"][0] / out[best]["cpu_to_target_s"][0]
            if best and name in SB3_AGENTS
            else None
        )
    sb3 = [a for a in out if a in SB3_AGENTS]
    verdict = None
    if best and sb3:
        verdict = {
            "best_findrl": best,
            "higher_return_than_every_sb3": all(
                out[best]["return"][0] > out[a]["return"][0] for a in sb3
            ),
            "at_least_5x_faster_than_every_sb3": all(
                out[best]["reached"] == len(out[best]["seeds"])
                and (out[a]["ratio_vs_best_findrl"] or 0) >= 5.0
                and (out[a]["cpu_ratio_vs_best_findrl"] or 0) >= 5.0
                for a in sb3
            ),
            # CPU time alone (the clock to compare on a loaded machine), and with SB3's time
            # taken at its last evaluation before the target (the resolution in its favour)
            "at_least_5x_faster_by_cpu_than_every_sb3": all(
                out[best]["reached"] == len(out[best]["seeds"])
                and (out[a]["cpu_ratio_vs_best_findrl"] or 0) >= 5.0
                for a in sb3
            ),
            "at_least_5x_faster_by_cpu_lower_bound_than_every_sb3": all(
                out[best]["reached"] == len(out[best]["seeds"])
                and (out[a]["cpu_ratio_vs_best_findrl_lower"] or 0) >= 5.0
                for a in sb3
            ),
        }
    return {"target": target, "agents": out, "verdict": verdict}


def markdown(summary: dict[str, Any], runs: Sequence[RunResult], meta: dict[str, Any]) -> str:
    tgt = summary["target"]
    agents = summary["agents"]
    n = len(next(iter(agents.values()))["seeds"]) if agents else 0
    lines = [
        f"# findrl vs Stable-Baselines3 on findrl/Find-v0 ({n} seeds)",
        "",
        f"Task {TASK}, error {ERROR}, preconditions penalty, paper reward, {MAX_TURNS} turns. "
        f"Final figures: the kept policy (best periodic selection score) on "
        f"{meta['eval_episodes']} fixed episodes (seed {FINAL_EVAL_SEED}); periodic evaluation "
        f"on {meta['eval_episodes']} other fixed episodes (seed {PERIODIC_EVAL_SEED}). "
        f"Cells: mean ± 95% t-interval over seeds. Times are training time (wall, and this "
        f"process's CPU: the one to compare on a loaded machine), evaluation excluded for every "
        f"agent; `≥`: a seed did not reach {tgt} (its whole training time counts). "
        f"SB3 budget {meta['budget']} steps; findrl: the experiment's own budget. "
        f"torch threads 1, agents one at a time.",
        "",
        f"| Agent | Time to {tgt} (s) | CPU to {tgt} (s) | reached | SB3/findrl | "
        "SB3/findrl (CPU) | SB3/findrl (CPU, lower) | Return | Success | Turns | "
        "Non-elig./ep. | Train (s) | Eval spacing (CPU s) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, row in agents.items():
        censored = row["reached"] < len(row["seeds"])

        def ratio(key: str, censored: bool = censored, row: dict = row) -> str:
            r = row[key]
            return "–" if r is None else ("≥ " if censored else "") + f"{r:.2f}×"

        lines.append(
            "| "
            + " | ".join(
                [
                    name,
                    ("≥ " if censored else "") + _pm_t(row["time_to_target_s"], 1),
                    ("≥ " if censored else "") + _pm_t(row["cpu_to_target_s"], 1),
                    f"{row['reached']}/{len(row['seeds'])}",
                    ratio("ratio_vs_best_findrl"),
                    ratio("cpu_ratio_vs_best_findrl"),
                    ratio("cpu_ratio_vs_best_findrl_lower"),
                    _pm_t(row["return"], 2),
                    _pm_t(row["success"], 1, pct=True),
                    _pm_t(row["turns"], 2),
                    _pm_t(row["non_eligible_per_episode"], 2),
                    _pm_t(row["train_s"], 1),
                    f"{row['eval_spacing_s']:.1f}",
                ]
            )
            + " |"
        )
    v = summary["verdict"]
    if v:
        lines += [
            "",
            f"Best findrl agent (highest mean final return): {v['best_findrl']}. "
            f"Higher final mean return than every SB3 agent: "
            f"{'yes' if v['higher_return_than_every_sb3'] else 'no'}; "
            f"≥ 5× faster to {tgt} than every SB3 agent (wall and CPU): "
            f"{'yes' if v['at_least_5x_faster_than_every_sb3'] else 'no'}; by CPU: "
            f"{'yes' if v['at_least_5x_faster_by_cpu_than_every_sb3'] else 'no'}; by CPU with "
            f"SB3's time at its last evaluation before {tgt} (lower): "
            f"{'yes' if v['at_least_5x_faster_by_cpu_lower_bound_than_every_sb3'] else 'no'}.",
        ]
    lines += ["", "Per seed: time to target (s, CPU s) / final return / success", ""]
    for r in runs:
        t = (
            "not reached"
            if r.time_to_target is None
            else f"{r.time_to_target:.1f} ({r.cpu_to_target:.1f} CPU)"
        )
        lines.append(
            f"- {r.agent} seed {r.seed}: {t} / {r.final['return']:.3f} / "
            f"{100 * r.final['success']:.1f}% (train {r.train_s:.1f} s, {len(r.points)} evals)"
        )
    lines += ["", f"Command: `{meta['command']}`; wall time {meta['wall_s']:.0f} s."]
    return "\n".join(lines) + "\n"


def _pm_t(mc: tuple[float, float], digits: int, pct: bool = False) -> str:
    m, h = mc
    f = 100.0 if pct else 1.0
    s = f"{f * m:.{digits}f}"
    if not math.isnan(h):
        s += f" ± {f * h:.{digits}f}"
    return s + ("%" if pct else "")


# -- resume ------------------------------------------------------------------------------------
#: The settings a kept run must share with this invocation (meta keys of vs_sb3.json).
RESUME_SETTINGS = (
    "task",
    "error",
    "max_turns",
    "budget",
    "target",
    "eval_episodes",
    "eval_interval_s",
    "periodic_eval_seed",
    "final_eval_seed",
    "torch_threads",
)
#: Written by this script from the start, as module constants: a file without them had these.
_CONSTANT_SETTINGS = {"task": TASK, "error": ERROR, "max_turns": MAX_TURNS}


def run_from_dict(d: dict[str, Any]) -> RunResult:
    """A :class:`RunResult` from its ``asdict`` form in vs_sb3.json."""
    d = dict(d)
    d["points"] = [Point(**p) for p in d.get("points", [])]
    return RunResult(**d)


def load_runs(path: Path, meta: dict[str, Any], redo: Sequence[str] = ()) -> list[RunResult]:
    """The runs of an earlier ``vs_sb3.json`` (``--resume``), checked against this
    invocation's ``meta``; those of the agents in ``redo`` are dropped.

    Raises:
        ValueError: the file is not a vs_sb3.json, or a setting differs (named, both values).
    """
    try:
        doc = json.loads(path.read_text())
        old, rows = doc["meta"], doc["runs"]
        old.setdefault("target", doc["summary"]["target"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"--resume: {path} is not a readable vs_sb3.json ({e!r})") from None
    runs = [run_from_dict(r) for r in rows]
    runs = [r for r in runs if r.agent not in redo]
    keys = list(RESUME_SETTINGS)
    if any(r.agent not in SB3_AGENTS for r in runs):
        keys.append("findrl_overrides")
    if any(r.agent in SB3_AGENTS for r in runs):
        keys.append("sb3_kwargs")
    for k in keys:
        was = old.get(k, _CONSTANT_SETTINGS.get(k))
        now = meta[k]
        if json.loads(json.dumps(was)) != json.loads(json.dumps(now)):
            raise ValueError(
                f"--resume: {path} was written with {k} = {was!r}, this run has {now!r}; "
                f"use the same setting or another --out"
            )
    return runs


# -- the run -----------------------------------------------------------------------------------
def run_all(
    agents: Sequence[str],
    seeds: Sequence[int],
    budget: int,
    out: Path,
    *,
    target: float = 0.96,
    eval_episodes: int = 1000,
    eval_interval: float = 2.0,
    findrl_overrides: Sequence[str] = (),
    sb3_kwargs: dict[str, dict[str, Any]] | None = None,
    world: World | None = None,
    on_run: Callable[[list[RunResult]], None] | None = None,
    done: Sequence[RunResult] = (),
) -> tuple[dict[str, Any], list[RunResult]]:
    """Every agent on every seed, one at a time; the summary (see :func:`summarise`).

    ``done``: runs kept from an earlier invocation (``--resume``, :func:`load_runs`): an
    (agent, seed) among them is not run again, and the summary covers them and the new ones.

    ``sb3_kwargs``: per SB3 agent, keyword arguments over :data:`SB3_KWARGS`; ``world``:
    a prepared :func:`make_world` (default: built here with ``eval_episodes``); ``on_run``:
    called with the runs so far after each one (the script writes its files there, so an
    interrupted run keeps what it did).
    """
    known = findrl_agents() + SB3_AGENTS
    runs: list[RunResult] = list(done)
    kept = {(r.agent, r.seed) for r in runs}
    for a in agents:
        if a not in known:
            raise ValueError(f"agent {a!r}: expected one of {known}")
    if any(a in SB3_AGENTS for a in agents) and not sb3_available():
        raise ImportError(SB3_MISSING)
    if budget < 1 or eval_episodes < 1 or eval_interval <= 0:
        raise ValueError(
            f"budget={budget}, eval_episodes={eval_episodes}, eval_interval={eval_interval}: "
            "expected >= 1, >= 1, > 0"
        )
    todo = [(seed, a) for seed in seeds for a in agents if (a, seed) not in kept]
    torch.set_num_threads(1)
    if todo:
        world = world or make_world(eval_episodes)
    for seed, a in todo:
        if a not in SB3_AGENTS:
            r = run_findrl(
                world, a, seed, out / "runs" / f"{a}-seed{seed}", target, findrl_overrides
            )
        else:
            r = run_sb3(world, a, seed, budget, target, eval_interval, (sb3_kwargs or {}).get(a))
        runs.append(r)
        if on_run is not None:
            on_run(runs)
        t = "not reached" if r.time_to_target is None else f"{r.time_to_target:.1f} s"
        log.warning(
            "%s seed %d: to %.2f %s, return %.3f, success %.3f, turns %.2f, train %.1f s",
            a,
            seed,
            target,
            t,
            r.final["return"],
            r.final["success"],
            r.final["turns"],
            r.train_s,
        )
    return summarise(selected(runs, agents, seeds), target), runs


def selected(runs: Sequence[RunResult], agents: Sequence[str], seeds: Sequence[int]) -> list:
    """The runs of these agents and seeds, by agent in ``agents``' order then seed (the
    table's; runs kept by ``--resume`` for other agents or seeds stay in vs_sb3.json's runs)."""
    rank = {a: i for i, a in enumerate(agents)}
    keep = [r for r in runs if r.agent in rank and r.seed in seeds]
    return sorted(keep, key=lambda r: (rank[r.agent], list(seeds).index(r.seed)))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--budget", type=int, default=None, help="SB3 timesteps (default 20000)")
    p.add_argument("--agents", nargs="+", default=list(DEFAULT_AGENTS))
    p.add_argument("--target", type=float, default=0.96)
    p.add_argument("--eval-episodes", type=int, default=1000)
    p.add_argument("--eval-interval", type=float, default=2.0, help="SB3: CPU s of training")
    p.add_argument(
        "--findrl-override", action="append", default=[], help="a Hydra override for findrl"
    )
    p.add_argument("--quick", action="store_true", help="small budgets: a smoke run")
    p.add_argument("--out", type=Path, default=Path("outputs/bench_vs_sb3"))
    p.add_argument(
        "--resume",
        action="store_true",
        help="keep the (agent, seed) runs already in --out's vs_sb3.json; run the others",
    )
    p.add_argument(
        "--redo", nargs="+", default=[], help="with --resume: run these agents' seeds again"
    )
    p.add_argument(
        "--also",
        nargs="+",
        type=Path,
        default=[],
        help="with --resume: more vs_sb3.json files (e.g. seeds run in another process) whose "
        "runs are kept too (same settings; an (agent, seed) in two files is an error)",
    )
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s: %(message)s")
    log.setLevel(logging.INFO)
    if any(a in SB3_AGENTS for a in args.agents) and not sb3_available():
        print(SB3_MISSING, file=sys.stderr)
        return 2
    budget = args.budget or (QUICK_BUDGET if args.quick else 20_000)
    overrides = [*(QUICK_FINDRL if args.quick else []), *args.findrl_override]
    t0 = time.perf_counter()
    meta: dict[str, Any] = {
        "command": "python bench/vs_sb3.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "wall_s": math.nan,
        "task": TASK,
        "error": ERROR,
        "max_turns": MAX_TURNS,
        "target": args.target,
        "budget": budget,
        "eval_episodes": args.eval_episodes,
        "eval_interval_s": args.eval_interval,
        "findrl_overrides": overrides,
        "sb3_kwargs": SB3_KWARGS,
        "periodic_eval_seed": PERIODIC_EVAL_SEED,
        "final_eval_seed": FINAL_EVAL_SEED,
        "torch_threads": 1,
    }
    done: list[RunResult] = []
    json_path = args.out / "vs_sb3.json"
    if (args.redo or args.also) and not args.resume:
        print("--redo and --also need --resume", file=sys.stderr)
        return 2
    if args.resume:
        sources = [json_path] if json_path.exists() else []
        sources += args.also
        try:
            for src in sources:
                more = load_runs(src, meta, args.redo)
                twice = {(r.agent, r.seed) for r in more} & {(r.agent, r.seed) for r in done}
                if twice:
                    raise ValueError(f"--resume: {src} repeats the runs {sorted(twice)}")
                done += more
                previous = json.loads(src.read_text())["meta"]
                meta["earlier_commands"] = [
                    *meta.get("earlier_commands", []),
                    *previous.get("earlier_commands", []),
                    previous["command"],
                ]
        except ValueError as e:
            print(e, file=sys.stderr)
            return 2
        log.warning("--resume: %d runs kept from %s", len(done), ", ".join(map(str, sources)))

    def write(runs: list[RunResult], done: bool = False) -> str:
        meta["wall_s"] = time.perf_counter() - t0
        meta["complete"] = done
        table = selected(runs, args.agents, args.seeds)
        md = markdown(summarise(table, args.target), table, meta)
        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.out / "vs_sb3.md", md)
        doc = {"meta": meta, "summary": summarise(table, args.target)}
        doc["runs"] = [asdict(r) for r in runs]
        atomic_write_text(args.out / "vs_sb3.json", json.dumps(doc, indent=2, default=str))
        return md

    _, runs = run_all(
        args.agents,
        args.seeds,
        budget,
        args.out,
        target=args.target,
        eval_episodes=args.eval_episodes,
        eval_interval=args.eval_interval,
        findrl_overrides=overrides,
        on_run=write,
        done=done,
    )
    print(write(runs, done=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
