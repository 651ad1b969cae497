"""Trainers: supervised training of the user simulator (more to come)."""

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
    "SimulatorTrainer",
    "SimulatorTrainerConfig",
    "accuracy_metrics",
    "configs_from_dict",
    "majority_baseline",
    "split_trials",
    "trial_group",
    "write_table1",
]
