"""Scripted HEL policies: random, and the corpus expert."""

from findrl.policies.hbatn import HBATN_RULES, Explanation, HbatnPolicy, Rule, Subtask
from findrl.policies.scripted import CorpusExpertPolicy, RandomPolicy, expert_lookup

__all__ = [
    "HBATN_RULES",
    "CorpusExpertPolicy",
    "Explanation",
    "HbatnPolicy",
    "RandomPolicy",
    "Rule",
    "Subtask",
    "expert_lookup",
]
