"""A Q-network as a greedy TorchRL actor (:class:`~torchrl.modules.QValueActor`): what DQN
explores around, what evaluation and the entry points run, what a checkpoint loads into."""

from __future__ import annotations

from torchrl.data import Categorical
from torchrl.modules import QValueActor

from findrl.modules.qnet import HelQNetwork


def make_actor(net: HelQNetwork, n_pairs: int, masked: bool) -> QValueActor:
    # a batched env with categorical actions: the actor takes the unbatched action spec
    return QValueActor(
        net,
        in_keys=["observation"],
        spec=Categorical(n_pairs),
        action_mask_key="action_mask" if masked else None,
    )
