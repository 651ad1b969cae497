"""The schemas of the run's own config groups: ``agent`` (:class:`AgentConfig`: DQN, PPO,
DAgger or a baseline) and ``trainer`` (:class:`TrainerConfig`: resume, evaluation, logging)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

from findrl.modules.qnet import HelQNetworkConfig
from findrl.participants import PERSONAS
from findrl.trainers.dagger import DaggerConfig
from findrl.trainers.dqn import DqnConfig
from findrl.trainers.ppo import PpoConfig


class AgentKind(enum.StrEnum):
    dqn = "dqn"  # DAgger warm-up (unless warm_start is false), then DQN
    dagger = "dagger"  # DAgger only
    ppo = "ppo"  # DAgger warm-up (unless warm_start is false), then PPO
    hbatn = "hbatn"  # the hand-crafted HBATN-style baseline (nothing to train)
    expert = "expert"  # the corpus expert (nothing to train)


@dataclass
class AgentConfig:
    """HEL's agent (the ``agent`` group)."""

    kind: AgentKind = AgentKind.dqn
    #: Initialise DQN (or PPO) from the DAgger warm-up checkpoint (false: the cold ablation).
    warm_start: bool = True
    network: HelQNetworkConfig = field(default_factory=HelQNetworkConfig)
    dagger: DaggerConfig = field(default_factory=DaggerConfig)
    dqn: DqnConfig = field(default_factory=DqnConfig)
    ppo: PpoConfig = field(default_factory=PpoConfig)

    def __post_init__(self) -> None:
        self.kind = AgentKind(self.kind)


@dataclass
class TrainerConfig:
    """The run (the ``trainer`` group): resume, evaluation, logging."""

    #: Continue an interrupted run from the checkpoints in its run folder.
    resume: bool = False
    #: Episodes of the final evaluation (and of each periodic one).
    eval_episodes: int = 1000
    #: The success criterion of the evaluation: within this many turns (the paper: 20).
    eval_max_turns: int = 20
    tensorboard: bool = True
    #: torch's intra-op threads. 1, the one default (conf/trainer/default.yaml leaves it to
    #: this): the networks are small, and 2 threads collapse when anything else uses the
    #: cores (on 2 busy cores, +experiment=hbatn: 137 s with 1 thread, 858 s with 2; the
    #: simulator's training 15 s against 474 s; identical results).
    threads: int = 1
    #: The participants results.md evaluates every policy on (training stays on the
    #: ``participant`` group's): ``all`` (the neural simulator ``corpus`` and every persona),
    #: or a list of names (``[corpus, terse]``).
    eval_participants: Any = "all"
    #: Seeds trained at once in one process (seed, seed+1, ...; findrl.experiment.multiseed):
    #: 1, a single run; N > 1, N seeds of the DQN stage on one batched env, each into
    #: ``<run folder>/seed_<s>/`` (python -m findrl.report reads them as a multirun).
    seeds: int = 1
    #: results.md's Regret section and results.json's regret_references: each participant's
    #: hindsight upper bound (findrl.evaluation.regret; about 3 s a participant on 2 cores).
    regret: bool = True

    def __post_init__(self) -> None:
        for name in ("eval_episodes", "eval_max_turns", "threads", "seeds"):
            if getattr(self, name) < 1:
                raise ValueError(f"trainer.{name} = {getattr(self, name)!r}: expected >= 1")
        allowed = ["all", "corpus", *PERSONAS]
        names = self.eval_participants
        if isinstance(names, str):
            names = [names]
        if (
            not isinstance(names, list | tuple)
            or not names
            or any(n not in allowed for n in names)
            or ("all" in names and len(names) > 1)
        ):
            raise ValueError(
                f"trainer.eval_participants = {self.eval_participants!r}: expected 'all' or a "
                f"non-empty list of names among {', '.join(allowed[1:])}"
            )
