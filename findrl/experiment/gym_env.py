"""``gymnasium.make("findrl/Find-v0")``: one Find episode at a time for other libraries.

The same logic as :class:`~findrl.envs.FindEnv` (it runs one with batch size 1, with the
paper's error injection and precondition penalty by default): a discrete action (HEL's
(DA, action) pair), a vector observation (HEL's state one-hot, ELD's action and DA) and the
preconditions' mask in ``info["action_mask"]``.

Without a ``simulator`` the default one is trained on the default synthetic corpus (seeded)
and cached on disk (see :func:`findrl.trainers.simulator.default_simulator`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch

from findrl.corpus.source import CorpusConfig, build_corpus
from findrl.envs.find_env import EldOpening, FindEnvConfig
from findrl.envs.make import ErrorConfig, PreconditionConfig, PreconditionMode, build_env
from findrl.envs.rewards import RewardConfig
from findrl.modules.user_simulator import UserSimulator
from findrl.task import FindTask, load_task
from findrl.trainers.simulator import default_simulator


class FindGymEnv(gym.Env):
    """A gymnasium view of one FindEnv episode (see the module docstring)."""

    metadata = {"render_modes": ["ansi"]}  # noqa: RUF012 - gymnasium's convention

    def __init__(
        self,
        task: FindTask | str = "find_study",
        simulator: UserSimulator | None = None,
        max_turns: int = 20,
        error: float = 0.25,
        preconditions: PreconditionMode | str = PreconditionMode.penalty,
        observation: str = "paper",
        render_mode: str | None = None,
    ) -> None:
        self.task = load_task(task) if isinstance(task, str) else task
        corpus = CorpusConfig()
        trials = build_corpus(self.task, corpus)
        sim = simulator or default_simulator(self.task, corpus, trials=trials)
        self._env = build_env(
            self.task,
            sim,
            EldOpening.from_trials(trials, self.task),
            FindEnvConfig(batch_size=1, max_turns=max_turns, observation=observation),
            ErrorConfig(p_ot=error, p_l=error),
            PreconditionConfig(mode=preconditions),
            RewardConfig(),
        )
        base = self._env.base_env
        self.pairs = base.pairs
        self.observation_space = gym.spaces.Box(0.0, 1.0, (base.obs_dim,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(base.n_pairs)
        self.render_mode = render_mode
        self._td = None

    def _info(self) -> dict[str, Any]:
        td = self._td
        return {
            "action_mask": td["action_mask"][0].numpy().copy(),
            "hel_state": td["hel_state"][0].numpy().copy(),
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._env.set_seed(seed)
        self._td = self._env.reset()
        return self._td["observation"][0].numpy().copy(), self._info()

    def step(self, action: int):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is outside Discrete({self.action_space.n})")
        self._td.set("action", torch.tensor([int(action)]))
        out = self._env.step(self._td)["next"]
        self._td = out
        info = self._info()
        if "precondition_violation" in out.keys():  # noqa: SIM118 - TensorDict has no `in`
            info["precondition_violation"] = bool(out["precondition_violation"].item())
        return (
            out["observation"][0].numpy().copy(),
            float(out["reward"].item()),
            bool(out["terminated"].item()),
            bool(out["truncated"].item()),
            info,
        )

    def render(self) -> str | None:
        if self.render_mode != "ansi" or self._td is None:
            return None
        ot, l, o = self._td["hel_state"][0].tolist()
        return f"HEL state O_T={ot} L={l} O={o}"
