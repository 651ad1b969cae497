"""Evaluation: the paper's measures of a HEL policy in simulation, and its comparison tables."""

from findrl.envs.eligibility import NonEligibleRule, non_eligible_rule
from findrl.evaluation.runner import (
    Episodes,
    EvalResult,
    Policy,
    comparison_table,
    evaluate_policy,
    participant_table,
    pool,
)
from findrl.trainers.selection import SELECTION_CRITERION, selection_score

__all__ = [
    "SELECTION_CRITERION",
    "Episodes",
    "EvalResult",
    "NonEligibleRule",
    "Policy",
    "comparison_table",
    "evaluate_policy",
    "non_eligible_rule",
    "participant_table",
    "pool",
    "selection_score",
]
