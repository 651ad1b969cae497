"""The session log: every move of an interactive session, in the corpus schema, as it happens.

After each move the whole session file (the finished trials and the one in progress) is
rewritten atomically (:func:`findrl.utils.atomic.atomic_write`), so at any moment, a Ctrl-C or
a crash included, the file on disk is a complete, valid JSONL corpus up to the last move: it
loads with :func:`findrl.corpus.load_trials` and can be added to a training corpus. Sessions
are short (tens of moves), so rewriting the file costs little.

A session's moves store what the robot perceived (``text`` is the recognised text, ``da`` and
``action`` the classifier's and extractor's output); ``gold`` keeps the typed or scripted text
where it differs, and ``belief`` holds HEL's tracked state (see
:class:`~findrl.interaction.tracker.TrialTracker`), the robot's view of what ELD believes.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from findrl.corpus.io import dumps_trial
from findrl.corpus.schema import Move, Trial, TrialSource
from findrl.utils.atomic import atomic_write_text

__all__ = ["SessionLog"]


class SessionLog:
    """Trials of one session, flushed to ``path`` after every change."""

    def __init__(self, path: str | Path, task_name: str, session_id: str) -> None:
        self.path = Path(path)
        self.task_name, self.session_id = task_name, session_id
        self.trials: list[Trial] = []

    @property
    def current(self) -> Trial:
        if not self.trials:
            raise RuntimeError("SessionLog: no trial started")
        return self.trials[-1]

    def start_trial(
        self, placement: Mapping[str, str], target: str, eld_knows_location: bool = False
    ) -> Trial:
        trial = Trial(
            id=f"{self.session_id}-{len(self.trials):03d}",
            task=self.task_name,
            placement=dict(placement),
            target=target,
            eld_knows_location=eld_knows_location,
            source=TrialSource.session,
        )
        self.trials.append(trial)
        return trial

    def add(self, move: Move) -> None:
        self.current.moves.append(move)
        self.flush()

    def flush(self) -> None:
        # a trial without moves is not a valid corpus line yet: it appears with its first move
        lines = (dumps_trial(t) + "\n" for t in self.trials if t.moves)
        atomic_write_text(self.path, "".join(lines))
