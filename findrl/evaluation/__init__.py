"""Evaluation: the paper's measures of a HEL policy in simulation, and its comparison tables."""

from findrl.evaluation.eligibility import NonEligibleRule, non_eligible_rule
from findrl.evaluation.evaluate import EvalResult, Policy, comparison_table, evaluate_policy

__all__ = [
    "EvalResult",
    "NonEligibleRule",
    "Policy",
    "comparison_table",
    "evaluate_policy",
    "non_eligible_rule",
]
