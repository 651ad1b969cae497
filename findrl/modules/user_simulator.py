"""The user simulator (ELD): the paper's supervised network (§3.4).

Three dense layers, as in the paper: two hidden layers with ReLU, one dropout layer (ratio 0.2)
and a single output layer whose units are the concatenated logits of five heads: ELD's next
beliefs of HEL's O_T, L and O (3 ways each), ELD's dialogue act and ELD's action. One output
matmul for all heads keeps the forward a handful of tensor ops for the batched environment.

Example::

    >>> import torch
    >>> from findrl.task import load_task
    >>> from findrl.modules import SimulatorFeatures, UserSimulator
    >>> feats = SimulatorFeatures(load_task("find_study"))
    >>> sim = UserSimulator(feats)
    >>> out = sim.predict(torch.zeros(4, feats.dim), sample=False)
    >>> sorted(out), tuple(out["da"].shape)
    (['action', 'belief_l', 'belief_o', 'belief_ot', 'da'], (4,))
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import torch
from torch import nn

from findrl.modules.features import HEAD_NAMES, SimulatorFeatures
from findrl.task import EldAction, FindTask
from findrl.utils.atomic import atomic_write

#: Version tag of the checkpoint layout written by :meth:`UserSimulator.checkpoint`.
CHECKPOINT_FORMAT = "findrl.user_simulator/1"


@dataclass
class UserSimulatorConfig:
    """Network sizes (the ``simulator.model`` config node)."""

    #: The paper's three dense layers (§3.4): two hidden ones of these sizes and the output.
    hidden_sizes: tuple[int, int] = (128, 128)
    #: Dropout after each hidden layer (paper: 0.2).
    dropout: float = 0.2

    def __post_init__(self) -> None:
        # YAML and checkpoints give lists; the field is a tuple so configs compare equal.
        self.hidden_sizes = tuple(self.hidden_sizes)  # type: ignore[assignment]
        if len(self.hidden_sizes) != 2 or not all(
            isinstance(h, int) and h > 0 for h in self.hidden_sizes
        ):
            raise ValueError(
                f"simulator.model.hidden_sizes = {self.hidden_sizes!r}: expected two positive "
                "integers (the paper's three dense layers are two hidden ones and the output)"
            )
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"simulator.model.dropout = {self.dropout!r}: expected [0, 1)")


def task_inventory(task: FindTask) -> dict[str, Any]:
    """The task facts a checkpoint must agree with: its name and inventory sizes."""
    return {
        "name": task.name,
        "n_locations": len(task.locations),
        "n_objects": len(task.objects),
        "n_dialogue_acts": len(task.dialogue_acts),
        "n_hel_actions": len(task.hel_actions),
        "n_eld_actions": len(task.eld_actions),
    }


class UserSimulator(nn.Module):
    """ELD's network: features ``(..., dim)`` -> logits of each head."""

    def __init__(
        self,
        features: SimulatorFeatures,
        cfg: UserSimulatorConfig | None = None,
    ) -> None:
        super().__init__()
        self.cfg = cfg or UserSimulatorConfig()
        self.features = features
        n_da = features.n_dialogue_acts
        self.head_sizes: dict[str, int] = {
            "belief_ot": 3,
            "belief_l": 3,
            "belief_o": 3,
            "da": n_da,
            "action": len(EldAction),
        }
        self._split = [self.head_sizes[h] for h in HEAD_NAMES]
        h1, h2 = self.cfg.hidden_sizes
        self.net = nn.Sequential(
            nn.Linear(features.dim, h1),
            nn.ReLU(),
            nn.Linear(h1, h2),
            nn.ReLU(),
            nn.Dropout(self.cfg.dropout),
            nn.Linear(h2, sum(self._split)),
        )

    @property
    def n_outputs(self) -> int:
        return sum(self._split)

    def logits(self, features: torch.Tensor) -> torch.Tensor:
        """All heads' logits concatenated in :data:`HEAD_NAMES` order, ``(..., n_outputs)``."""
        return self.net(features)

    def split(self, flat: torch.Tensor) -> dict[str, torch.Tensor]:
        """Flat logits -> ``{head: (..., size)}`` (views, no copy)."""
        return dict(zip(HEAD_NAMES, flat.split(self._split, dim=-1), strict=True))

    def forward(self, features: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.split(self.net(features))

    @torch.no_grad()
    def predict(
        self,
        features: torch.Tensor,
        sample: bool = False,
        generator: torch.Generator | None = None,
    ) -> dict[str, torch.Tensor]:
        """Indices per head: the argmax, or (``sample``) a draw from each head's softmax.

        Dropout is off here whatever the module's mode (a prediction is not a training step).
        Sampling is Gumbel-max with one ``torch.rand`` for all heads, so a ``generator`` makes
        it reproducible and a batch costs no Python loop.
        """
        was_training = self.training
        self.train(False)
        try:
            flat = self.net(features)
        finally:
            self.train(was_training)
        if sample:
            u = torch.rand(flat.shape, generator=generator, dtype=flat.dtype, device=flat.device)
            tiny = torch.finfo(flat.dtype).tiny
            flat = flat - torch.log(-torch.log(u.clamp_min(tiny)))
        return {h: x.argmax(-1) for h, x in self.split(flat).items()}

    # -- checkpoints ------------------------------------------------------------------------
    def checkpoint(self, task: FindTask) -> dict[str, Any]:
        """Everything :meth:`load_checkpoint` checks, as plain data (``weights_only``-safe)."""
        if task.name != self.features.task_name:
            raise ValueError(
                f"the simulator was built for task {self.features.task_name!r}, not {task.name!r}"
            )
        cfg = asdict(self.cfg)
        cfg["hidden_sizes"] = list(cfg["hidden_sizes"])
        return {
            "format": CHECKPOINT_FORMAT,
            "state_dict": {k: v.detach().clone() for k, v in self.state_dict().items()},
            "model_config": cfg,
            "feature_dim": self.features.dim,
            "feature_blocks": self.features.describe(),
            "head_sizes": dict(self.head_sizes),
            "task": task_inventory(task),
        }

    def save_checkpoint(self, path: str | Path, task: FindTask) -> Path:
        """Write :meth:`checkpoint` to ``path`` atomically."""
        obj = self.checkpoint(task)
        return atomic_write(path, lambda f: torch.save(obj, f))

    @classmethod
    def load_checkpoint(
        cls, path: str | Path, task: FindTask, cfg: UserSimulatorConfig | None = None
    ) -> UserSimulator:
        """Load a checkpoint for ``task`` (and ``cfg``; ``None`` takes the checkpoint's).

        Raises:
            ValueError: naming every difference between the checkpoint and what was asked
                for (task name or inventory size, feature dim or block, a head's size, a
                config field).
        """
        ck = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"{path}: not a user-simulator checkpoint ({CHECKPOINT_FORMAT})")
        try:
            saved_cfg = UserSimulatorConfig(**ck["model_config"])
        except TypeError as e:
            raise ValueError(f"{path}: checkpoint model_config does not fit: {e}") from None
        cfg = cfg or saved_cfg
        model = cls(SimulatorFeatures(task), cfg)
        diffs: list[str] = []
        for k, want in task_inventory(task).items():
            have = ck["task"].get(k)
            if have != want:
                label = "task name" if k == "name" else f"task {k}"
                diffs.append(f"{label}: checkpoint {have!r}, given {want!r}")
        if ck["feature_dim"] != model.features.dim:
            diffs.append(f"feature dim: checkpoint {ck['feature_dim']}, given {model.features.dim}")
        saved_blocks = {n: s for n, s in ck["feature_blocks"]}
        for n, s in model.features.blocks:
            if saved_blocks.get(n) != s:
                diffs.append(f"feature block {n!r}: checkpoint {saved_blocks.get(n)}, given {s}")
        for n in saved_blocks.keys() - set(model.features.names):
            diffs.append(f"feature block {n!r}: in the checkpoint, unknown here")
        for h, s in model.head_sizes.items():
            if ck["head_sizes"].get(h) != s:
                diffs.append(f"head {h!r} size: checkpoint {ck['head_sizes'].get(h)}, given {s}")
        for f in fields(UserSimulatorConfig):
            a, b = getattr(saved_cfg, f.name), getattr(cfg, f.name)
            if a != b:
                diffs.append(f"config field {f.name}: checkpoint {a!r}, given {b!r}")
        if diffs:
            raise ValueError(f"{path}: checkpoint does not fit: " + "; ".join(diffs))
        model.load_state_dict(ck["state_dict"])
        model.eval()
        return model
