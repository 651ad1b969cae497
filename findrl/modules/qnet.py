"""HEL's Q-network (paper §4.1): two fully connected layers, dropout 0.1, an output layer over
HEL's (DA, action) pairs.

The paper puts a ReLU after the output layer. With its reward (−1 per move, +2 on success,
−50 for a broken precondition) the true Q-values are mostly negative, and a ReLU output
cannot represent them (it clips every estimate to ≥ 0, so all bad actions look alike). It is
therefore a flag, ``output_relu``, off by default; turning it on reproduces the paper's network.
The same network is trained by DAgger (its outputs read as logits) and then by DQN (as
Q-values), as the paper copies the warm-up weights into the policy and target networks.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from findrl.utils.atomic import atomic_write


@dataclass
class HelQNetworkConfig:
    """The ``agent.network`` config node."""

    #: The two hidden layers (the paper's network).
    hidden_sizes: tuple[int, int] = (64, 64)
    dropout: float = 0.1
    #: The paper's ReLU after the output layer (off: the Q-values here are mostly negative).
    output_relu: bool = False

    def __post_init__(self) -> None:
        self.hidden_sizes = tuple(self.hidden_sizes)  # type: ignore[assignment]
        if len(self.hidden_sizes) != 2 or not all(
            isinstance(h, int) and h > 0 for h in self.hidden_sizes
        ):
            raise ValueError(
                f"agent.network.hidden_sizes = {self.hidden_sizes!r}: expected two positive "
                "integers (the paper's two fully connected layers)"
            )
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"agent.network.dropout = {self.dropout!r}: expected [0, 1)")


class HelQNetwork(nn.Module):
    """Observation ``(..., obs_dim)`` -> one value per (DA, action) pair ``(..., n_actions)``."""

    def __init__(self, obs_dim: int, n_actions: int, cfg: HelQNetworkConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg or HelQNetworkConfig()
        self.obs_dim, self.n_actions = obs_dim, n_actions
        h1, h2 = self.cfg.hidden_sizes
        layers: list[nn.Module] = [
            nn.Linear(obs_dim, h1),
            nn.ReLU(),
            nn.Linear(h1, h2),
            nn.ReLU(),
            nn.Dropout(self.cfg.dropout),
            nn.Linear(h2, n_actions),
        ]
        if self.cfg.output_relu:
            layers.append(nn.ReLU())
        self.net = nn.Sequential(*layers)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.net(observation)


CHECKPOINT_FORMAT = "findrl.hel_qnet/1"


def qnet_checkpoint(
    net: HelQNetwork, pairs: list[tuple[str, str]], task_name: str, **extra: object
) -> dict[str, object]:
    """What a HEL policy checkpoint holds: weights, network config, action space, task."""
    return {
        "format": CHECKPOINT_FORMAT,
        "state_dict": {k: v.detach().clone() for k, v in net.state_dict().items()},
        "config": {
            "hidden_sizes": list(net.cfg.hidden_sizes),
            "dropout": net.cfg.dropout,
            "output_relu": net.cfg.output_relu,
        },
        "obs_dim": net.obs_dim,
        "pairs": [list(p) for p in pairs],
        "task": task_name,
        **extra,
    }


def save_qnet(
    path: str | Path,
    net: HelQNetwork,
    pairs: list[tuple[str, str]],
    task_name: str,
    **extra: object,
) -> Path:
    obj = qnet_checkpoint(net, pairs, task_name, **extra)
    return atomic_write(path, lambda f: torch.save(obj, f))


class CheckpointError(ValueError):
    """A HEL policy checkpoint cannot be used: names the file and what does not fit."""


#: The header every HEL policy checkpoint holds: key -> the type its value must have.
_HEADER = {
    "format": str,
    "task": str,
    "obs_dim": int,
    "pairs": list,
    "config": dict,
    "state_dict": dict,
}


def load_qnet(
    path: str | Path, pairs: list[tuple[str, str]], task_name: str, obs_dim: int
) -> tuple[HelQNetwork, dict[str, object]]:
    """Load a HEL Q-network checkpoint.

    The header (format, task, observation width, action space, network config) is checked
    before any weight is read into a network, then the tensors' names and shapes, and every
    weight must be finite.

    Raises:
        FileNotFoundError: no file at ``path``.
        CheckpointError: (a ``ValueError``) the file is not a readable findrl HEL policy
            checkpoint, or it does not fit ``task_name``/``obs_dim``/``pairs``; the message
            names the file and every mismatch.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no HEL policy checkpoint at {path}")
    if path.is_dir():
        raise CheckpointError(f"{path}: is a folder; expected a checkpoint file (e.g. best.pt)")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # a truncated or foreign file, or a pickle weights_only refuses
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise CheckpointError(f"{path}: not a readable checkpoint ({first[:200]})") from None
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        found = ck.get("format") if isinstance(ck, dict) else type(ck).__name__
        raise CheckpointError(
            f"{path}: not a findrl HEL policy checkpoint (format {found!r}, "
            f"expected {CHECKPOINT_FORMAT!r})"
        )
    bad = [
        f"{k}: {'missing' if k not in ck else type(ck[k]).__name__}, expected {t.__name__}"
        for k, t in _HEADER.items()
        if not isinstance(ck.get(k), t)
    ]
    if bad:
        raise CheckpointError(f"{path}: a damaged header: " + "; ".join(bad))
    problems = []
    if ck["task"] != task_name:
        problems.append(f"task: checkpoint {ck['task']!r}, given {task_name!r}")
    if ck["obs_dim"] != obs_dim:
        problems.append(f"observation dim: checkpoint {ck['obs_dim']}, given {obs_dim}")
    ck_pairs = [tuple(p) if isinstance(p, list) else p for p in ck["pairs"]]
    if ck_pairs != list(pairs):
        extra = sorted(map(str, set(map(str, ck_pairs)) - set(map(str, pairs))))[:3]
        problems.append(
            f"action pairs: checkpoint {len(ck_pairs)}, given {len(pairs)}"
            + (f" (the checkpoint's {', '.join(extra)} are not the task's)" if extra else "")
            + ("" if extra or len(ck_pairs) != len(pairs) else " (in another order)")
        )
    try:
        cfg = HelQNetworkConfig(**ck["config"])
    except (TypeError, ValueError) as e:
        problems.append(f"network config {ck['config']!r}: {e}")
        cfg = None
    if problems:
        raise CheckpointError(f"{path} does not fit: " + "; ".join(problems))
    net = HelQNetwork(obs_dim, len(pairs), cfg)
    want = {k: tuple(v.shape) for k, v in net.state_dict().items()}
    have = {
        k: tuple(v.shape) if isinstance(v, torch.Tensor) else None
        for k, v in ck["state_dict"].items()
    }
    if have != want:
        diff = [
            f"{k}: checkpoint {have.get(k, 'missing')}, network {want.get(k, 'none')}"
            for k in sorted(set(want) | set(have))
            if have.get(k) != want.get(k)
        ]
        raise CheckpointError(f"{path}: weights do not fit the network: " + "; ".join(diff[:4]))
    nonfinite = [k for k, v in ck["state_dict"].items() if not torch.isfinite(v).all()]
    if nonfinite:
        raise CheckpointError(f"{path}: weights that are not finite (NaN or inf): {nonfinite}")
    net.load_state_dict(ck["state_dict"])
    return net, ck


@torch.no_grad()
def logits_as_q_values(net: HelQNetwork, scale: float, offset: float) -> HelQNetwork:
    """Re-read a network trained by cross-entropy (DAgger) as Q-values: Q = scale·logit + offset.

    Cross-entropy logits are log-probabilities of the imitated policy up to a constant, and
    soft Q-learning relates the two as Q(s, a) = τ·log π(a|s) + V(s): a positive ``scale`` (τ)
    keeps the greedy policy exactly, and ``offset`` puts the values near the returns of the
    task (about −5 with the paper's reward) instead of the logits' arbitrary level. Without it
    the first TD targets (built on logits of ±10) pull the warm-started policy apart.
    """
    if scale <= 0:
        raise ValueError(f"agent.dqn.warm_q_scale = {scale!r}: expected > 0 (keeps the argmax)")
    last = net.net[-1] if isinstance(net.net[-1], nn.Linear) else net.net[-2]
    last.weight.mul_(scale)
    last.bias.mul_(scale).add_(offset)
    return net
