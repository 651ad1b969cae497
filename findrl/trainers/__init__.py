"""Trainers: the user simulator and the DA classifier (supervised); DAgger and DQN live in
:mod:`findrl.trainers.dagger` and :mod:`findrl.trainers.dqn`."""

from findrl.trainers.da_trainer import (
    DaReport,
    DaScore,
    score_predictions,
    sentences_from_trials,
    train_da_classifier,
)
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
    "TABLE1_KEYS",
    "DaReport",
    "DaScore",
    "SimulatorTrainer",
    "SimulatorTrainerConfig",
    "accuracy_metrics",
    "configs_from_dict",
    "majority_baseline",
    "score_predictions",
    "sentences_from_trials",
    "split_trials",
    "train_da_classifier",
    "trial_group",
    "write_table1",
]
