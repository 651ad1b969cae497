"""Trainers: the user simulator (supervised; :mod:`findrl.trainers.simulator` builds or loads
a run's), DAgger (:mod:`findrl.trainers.dagger`), DQN (:mod:`findrl.trainers.dqn`) and PPO
(:mod:`findrl.trainers.ppo`). The DA classifier's trainer is perception's
(:mod:`findrl.perception.da_trainer`)."""

from findrl.trainers.selection import SELECTION_CRITERION, selection_score
from findrl.trainers.simulator import SimulatorConfig, default_simulator, train_simulator
from findrl.trainers.simulator_trainer import (
    TABLE1_KEYS,
    SimulatorTrainer,
    SimulatorTrainerConfig,
    accuracy_metrics,
    configs_from_dict,
    majority_baseline,
    split_trials,
    trial_group,
    write_table1,
)

__all__ = [
    "SELECTION_CRITERION",
    "TABLE1_KEYS",
    "SimulatorConfig",
    "SimulatorTrainer",
    "SimulatorTrainerConfig",
    "accuracy_metrics",
    "configs_from_dict",
    "default_simulator",
    "majority_baseline",
    "selection_score",
    "split_trials",
    "train_simulator",
    "trial_group",
    "write_table1",
]
