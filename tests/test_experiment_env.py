"""Experiment.env_with builds its env from the composed ``env`` group: every FindEnvConfig
field reaches the env (not only the few it used to copy), with the caller's batch and turns."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch

from findrl.config import compose, group
from findrl.corpus.expert_table import ExpertTable
from findrl.corpus.source import CorpusConfig, build_corpus
from findrl.envs import EldOpening, FindEnvConfig
from findrl.experiment.experiment import Experiment
from findrl.modules.features import SimulatorFeatures
from findrl.modules.user_simulator import UserSimulator, UserSimulatorConfig
from findrl.task.config import task_of


def _experiment(overrides: list[str], tmp_path: Path) -> Experiment:
    cfg = compose(overrides)
    task = task_of(cfg)
    trials = build_corpus(task, CorpusConfig(n_trials=4))
    torch.manual_seed(0)
    simulator = UserSimulator(SimulatorFeatures(task), UserSimulatorConfig())
    return Experiment(
        cfg,
        tmp_path,
        task,
        trials,
        simulator,
        EldOpening.from_trials(trials, task),
        ExpertTable.from_trials(trials, task),
        list(task.hel_pairs),
    )


FLAGS = [
    "env.draw_cache=false",
    "env.embedding_shortcut=false",
    "env.copy_merge=false",
    "env.simulator_mode=argmax",
    "observation=realistic",
]


def test_every_env_field_reaches_the_env(tmp_path):
    exp = _experiment(FLAGS, tmp_path)
    env = exp.env(batch_size=3, max_turns=7, seed=0).base_env
    composed = group(exp.cfg, "env")
    assert env.cfg == dataclasses.replace(composed, batch_size=3, max_turns=7)
    assert env.cfg != FindEnvConfig(batch_size=3, max_turns=7)
    assert (env.cfg.draw_cache, env.cfg.embedding_shortcut, env.cfg.copy_merge) == (
        False,
        False,
        False,
    )
    assert env.cfg.simulator_mode.value == "argmax" and env.cfg.observation.value == "realistic"
    assert env._copy_merge() is False


@pytest.mark.parametrize("flag", FLAGS[:3])
def test_a_speed_flag_changes_nothing_but_itself(tmp_path, flag):
    """The speed devices give the same roll-out on or off, through Experiment too."""

    def rollout(overrides: list[str]) -> torch.Tensor:
        env = _experiment(overrides, tmp_path).env(batch_size=8, max_turns=6, seed=3)
        torch.manual_seed(1)
        td = env.rollout(12, break_when_any_done=False)
        return torch.cat([td["next", "reward"].flatten(), td["observation"].flatten()])

    assert torch.equal(rollout([]), rollout([flag]))


def test_the_env_observes_through_the_one_encoder(tmp_path):
    """FindEnv's observation table is encode_observation's: every observation of a roll-out is
    encode_observation of the step's HEL state and ELD move (findrl/envs/observation.py)."""
    from findrl.envs.observation import encode_observation, observation_table

    exp = _experiment(["observation=realistic"], tmp_path)
    env = exp.env(batch_size=16, max_turns=8, seed=5)
    torch.manual_seed(2)
    td = env.rollout(10, break_when_any_done=False).reshape(-1)
    n_da = len(exp.task.dialogue_acts)
    want = encode_observation(td["hel_state"], td["eld_move"][:, 0], td["eld_move"][:, 1], n_da)
    assert torch.equal(td["observation"], want)
    table = observation_table(n_da)
    assert table.shape == (27 * (want.shape[1] - 9 - n_da) * n_da, want.shape[1])
    assert torch.equal(table.sum(1), torch.full((len(table),), 5.0))  # five one-hots a row
