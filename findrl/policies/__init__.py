"""HEL policies without learning (random, the corpus expert, HBATN) and :func:`load_policy`."""

from findrl.policies.actor import make_actor
from findrl.policies.hbatn import HBATN_RULES, Explanation, HbatnPolicy, Rule, Subtask
from findrl.policies.load import Baseline, load_policy
from findrl.policies.scripted import (
    CorpusExpertPolicy,
    RandomPolicy,
    expert_lookup,
    expert_ranking,
)

__all__ = [
    "HBATN_RULES",
    "Baseline",
    "CorpusExpertPolicy",
    "Explanation",
    "HbatnPolicy",
    "RandomPolicy",
    "Rule",
    "Subtask",
    "expert_lookup",
    "expert_ranking",
    "load_policy",
    "make_actor",
]
