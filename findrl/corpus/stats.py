"""Corpus statistics: size, per-DA and per-action counts, state coverage, vocabulary."""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

from findrl.corpus.schema import Trial

_WORD = re.compile(r"[a-z]+(?:'[a-z]+)?")


def words(text: str) -> list[str]:
    """Lower-case word tokens of an utterance (punctuation and hyphens dropped)."""
    return _WORD.findall(text.lower())


@dataclass
class CorpusStats:
    trials: int = 0
    augmented_trials: int = 0
    successful_trials: int = 0
    moves: int = 0
    moves_by_speaker: Counter[str] = field(default_factory=Counter)
    da_counts: Counter[str] = field(default_factory=Counter)
    action_counts: Counter[str] = field(default_factory=Counter)  # "HEL:verify_o"
    state_counts: Counter[tuple[int, int, int]] = field(default_factory=Counter)
    vocabulary: set[str] = field(default_factory=set)
    utterances: set[str] = field(default_factory=set)
    pointing_moves: int = 0

    @property
    def moves_per_trial(self) -> float:
        return self.moves / self.trials if self.trials else 0.0

    def to_dict(self) -> dict[str, object]:
        return {
            "trials": self.trials,
            "augmented_trials": self.augmented_trials,
            "success_rate": self.successful_trials / self.trials if self.trials else 0.0,
            "moves": self.moves,
            "moves_per_trial": round(self.moves_per_trial, 3),
            "moves_by_speaker": dict(self.moves_by_speaker),
            "vocabulary_size": len(self.vocabulary),
            "distinct_utterances": len(self.utterances),
            "pointing_moves": self.pointing_moves,
            "states_visited": len(self.state_counts),
            "da_counts": dict(self.da_counts.most_common()),
            "action_counts": dict(self.action_counts.most_common()),
            "state_counts": {
                ",".join(map(str, s)): n for s, n in sorted(self.state_counts.items())
            },
        }

    def to_markdown(self) -> str:
        d = self.to_dict()
        lines = ["| figure | value |", "|---|---|"]
        for k in (
            "trials",
            "augmented_trials",
            "success_rate",
            "moves",
            "moves_per_trial",
            "vocabulary_size",
            "distinct_utterances",
            "pointing_moves",
            "states_visited",
        ):
            v = d[k]
            lines.append(
                f"| {k.replace('_', ' ')} | {v:.3f} |"
                if isinstance(v, float)
                else f"| {k.replace('_', ' ')} | {v} |"
            )
        lines += ["", "| dialogue act | moves |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in self.da_counts.most_common()]
        lines += ["", "| action | moves |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in self.action_counts.most_common()]
        lines += ["", "| state (ot, l, o) after the move | moves |", "|---|---|"]
        lines += [f"| {s} | {n} |" for s, n in sorted(self.state_counts.items())]
        return "\n".join(lines) + "\n"


def corpus_stats(trials: Iterable[Trial]) -> CorpusStats:
    s = CorpusStats()
    for t in trials:
        s.trials += 1
        s.augmented_trials += t.augmented
        s.successful_trials += t.success
        for m in t.moves:
            s.moves += 1
            s.moves_by_speaker[m.speaker.value] += 1
            s.da_counts[m.da] += 1
            s.action_counts[f"{m.speaker.value}:{m.action}"] += 1
            s.state_counts[m.belief] += 1
            s.pointing_moves += m.pointing is not None
            if m.text:
                s.utterances.add(m.text)
                s.vocabulary.update(words(m.text))
    return s
