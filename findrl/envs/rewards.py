"""Reward functions (the ``reward`` config group).

The paper's (§4.3): −r per HEL move, −2r for the move that reaches M turns without success,
+2r for the successful move (r = 1). The precondition penalty −Z is not part of the reward
function: it belongs to the ``preconditions`` group
(:class:`~findrl.envs.transforms.PreconditionPenalty`).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class RewardConfig:
    """Reward of a HEL move: ``step`` for an ordinary move, ``success`` for the move that
    finds the object, ``failure`` for the move that reaches the turn limit without it.

    The defaults are the paper's; ``conf/reward/*.yaml`` holds the named alternatives.
    """

    step: float = -1.0
    success: float = 2.0
    failure: float = -2.0
