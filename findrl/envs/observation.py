"""The agent's observation vector: HEL's state one-hot, ELD's last action and DA (one-hot).

One function for the env and for anything that builds observations from a corpus (DAgger's
initial data), so the layout is written once.
"""

from __future__ import annotations

import torch

from findrl.task import EldAction

#: Offsets of the three slots' one-hots (each 3 wide) at the start of the vector.
_SLOT_OFFSETS = torch.tensor([0, 3, 6])


def observation_dim(n_dialogue_acts: int) -> int:
    return 9 + len(EldAction) + n_dialogue_acts


def encode_observation(
    hel_state: torch.Tensor, eld_action: torch.Tensor, eld_da: torch.Tensor, n_dialogue_acts: int
) -> torch.Tensor:
    """``hel_state`` (B, 3) in {0,1,2}, ``eld_action`` (B,), ``eld_da`` (B,) -> (B, obs_dim)."""
    B = hel_state.shape[0]
    obs = torch.zeros(B, observation_dim(n_dialogue_acts))
    obs.scatter_(1, hel_state + _SLOT_OFFSETS, 1.0)
    obs.scatter_(1, (9 + eld_action).unsqueeze(1), 1.0)
    obs.scatter_(1, (9 + len(EldAction) + eld_da).unsqueeze(1), 1.0)
    return obs
