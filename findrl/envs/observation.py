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


def observation_table(n_dialogue_acts: int) -> torch.Tensor:
    """:func:`encode_observation` of every (HEL state, ELD action, ELD DA), a lookup table
    (27·|EldAction|·n_dialogue_acts, obs_dim): row ``((ot·3 + l)·3 + o)·|EldAction|·n_da +
    action·n_da + da`` (the env reads its observations from it instead of scattering)."""
    n_act, n_da = len(EldAction), n_dialogue_acts
    i = torch.arange(27 * n_act * n_da)
    hel_state = torch.stack(
        [i // (9 * n_act * n_da), i // (3 * n_act * n_da) % 3, i // (n_act * n_da) % 3], -1
    )
    return encode_observation(hel_state, i // n_da % n_act, i % n_da, n_da)
