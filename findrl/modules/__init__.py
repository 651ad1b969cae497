"""Neural modules: the user simulator (ELD) and its input features."""

from findrl.modules.features import (
    BELIEF_HEADS,
    HEAD_NAMES,
    HO_CODE,
    Match,
    OtCode,
    PointingKind,
    Seen,
    SimulatorFeatures,
    examples_from_trials,
)
from findrl.modules.user_simulator import (
    CHECKPOINT_FORMAT,
    UserSimulator,
    UserSimulatorConfig,
    task_inventory,
)

__all__ = [
    "BELIEF_HEADS",
    "CHECKPOINT_FORMAT",
    "HEAD_NAMES",
    "HO_CODE",
    "Match",
    "OtCode",
    "PointingKind",
    "Seen",
    "SimulatorFeatures",
    "UserSimulator",
    "UserSimulatorConfig",
    "examples_from_trials",
    "task_inventory",
]
