"""Scripted HEL policies: random, and the corpus expert."""

from findrl.policies.scripted import CorpusExpertPolicy, RandomPolicy, expert_lookup

__all__ = ["CorpusExpertPolicy", "RandomPolicy", "expert_lookup"]
