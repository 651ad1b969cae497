"""The one criterion checkpoints are selected (``best.pt``, by the trainers) and policies
ranked (by :mod:`findrl.evaluation` and the reports) by: :func:`selection_score`."""

from __future__ import annotations

from collections.abc import Mapping

#: What one non-eligible HEL move costs in :func:`selection_score`, in reward units: one more
#: wasted turn under the paper's reward (−1 a move). Precondition violations are non-eligible
#: moves too, so they pay this on top of the env's precondition penalty (−Z).
NON_ELIGIBLE_COST = 1.0

#: The selection criterion in words (the DQN docstring and every results.md header say it).
SELECTION_CRITERION = (
    f"mean return − {NON_ELIGIBLE_COST:g} × non-eligible moves per episode "
    "(precondition violations included); never success alone"
)


def selection_score(metrics: Mapping[str, float]) -> float:
    """The criterion checkpoints are selected and policies ranked by (higher is better).

    ``metrics`` is an :meth:`EvalResult.to_dict` (``eval/avg_return``, ``eval/non_eligible``
    per HEL move, ``eval/avg_turns``): mean return − :data:`NON_ELIGIBLE_COST` × non-eligible
    moves per episode. The return already pays the precondition penalty (with
    ``preconditions=penalty``) and every wasted turn; the extra cost keeps a policy that makes
    senseless moves from being chosen where the reward does not charge them (``mask``,
    ``none``, a sparse reward).
    """
    try:
        ret, ne, turns = (metrics[f"eval/{k}"] for k in ("avg_return", "non_eligible", "avg_turns"))
    except KeyError as e:
        raise KeyError(f"selection_score needs {e.args[0]!r} (an EvalResult.to_dict())") from e
    return float(ret) - NON_ELIGIBLE_COST * float(ne) * float(turns)
