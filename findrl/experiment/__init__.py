"""The pipeline of a run: :class:`Experiment` (corpus → simulator → DAgger → DQN/PPO →
evaluation → results), the schemas of its ``agent`` and ``trainer`` groups, and the gymnasium
view of one episode (:mod:`findrl.experiment.gym_env`, which builds the default simulator)."""

from findrl.experiment.config import AgentConfig, AgentKind, TrainerConfig
from findrl.experiment.experiment import (
    POOLED,
    Experiment,
    eval_participants,
    run,
    training_participant,
)

__all__ = [
    "POOLED",
    "AgentConfig",
    "AgentKind",
    "Experiment",
    "TrainerConfig",
    "eval_participants",
    "run",
    "training_participant",
]
